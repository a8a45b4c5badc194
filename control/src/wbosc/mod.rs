//! Whole-Body Operational Space Control under point contacts (BRIEF §4;
//! Sentis, Park, Khatib 2010).
//!
//! With contact Jacobian `Js`, constrained dynamics give
//! `v̇ = Ns A⁻¹ Uᵀ Γ + v̇₀`, `v̇₀ = −Ns A⁻¹ (b + g) − J̄s J̇s v`, where
//! `Λs = (Js A⁻¹ Jsᵀ)⁺`, `J̄s = A⁻¹ Jsᵀ Λs`, `Ns = I − J̄s Js`. For a task
//! `ẍ = J v̇ + J̇ v` this is `ẍ = J* Φ* Γ + J v̇₀ + J̇ v` with
//! `Φ* = U Ns A⁻¹ (U Ns)ᵀ`, `(U Ns)‾ = A⁻¹ (U Ns)ᵀ Φ*⁺`, `J* = J (U Ns)‾`.
//! Tasks are stacked in priority order, each in the Φ*-consistent null space
//! of the ones above (`N* = I − Σ J̄*ᵢ J*ᵢ`, `J̄* = Φ* J*ᵀ Λ*`):
//! `Γ += J*ₖ|ₚᵀ Λ*ₖ (ẍₖ,des − J̇ₖ v − Jₖ v̇₀ − J*ₖ Φ* Γ)`.
//! Gravity and Coriolis compensation are inside `v̇₀`, so every task whose
//! `J* Φ* J*ᵀ` is full rank gets exactly its desired acceleration.
//!
//! Internal forces (dual support): torques in the null space of every
//! motion, `L*ᵀ y` with `L* = I − U Ns (U Ns)‾`, change the contact forces
//! and nothing else. [`Wbosc::add_internal_force`] picks the one that sets
//! the internal force `W_int f` to its reference (BRIEF §4).
//!
//! Known external forces (the ground's push on a foot that is not
//! constrained, during the phase blends) enter as `h − Jᵀ f` in
//! [`Wbosc::update_dynamics`]: the caller subtracts them from `b + g`.
//!
//! Sizes: up to 6 actuators, up to 6 contact rows, up to 6 rows per task;
//! smaller ones are zero-padded into fixed 6×6 blocks, whose pseudo-inverse
//! is the padded pseudo-inverse. Everything is preallocated: no heap use per
//! solve.

pub mod controller;

pub use controller::{WboscController, WboscOutput, WboscParams};

use nalgebra::{DMatrix, DVector, Matrix6, Matrix6xX, MatrixXx6, SymmetricEigen, Vector3, Vector6};

/// Largest actuator count, contact rows and task rows.
pub const MAX_ROWS: usize = 6;

/// Eigenvalues below this fraction of the largest are treated as zero in pseudo-inverses.
const PINV_RTOL: f64 = 1e-10;

/// A Cholesky pivot below this fraction of the largest diagonal entry sends
/// [`inv_psd_block`] to the pseudo-inverse, which drops it.
const CHOLESKY_RTOL: f64 = 1e-8;

/// The inverse of the leading `n`×`n` block of a symmetric positive
/// semi-definite matrix (the rest zero), by Cholesky: a few dozen flops
/// where an eigendecomposition takes microseconds. A block that is singular
/// or nearly so (a pivot below `CHOLESKY_RTOL` of the largest diagonal;
/// dual support's Φ* always is) takes the pivoted pseudo-inverse instead, so
/// the result is the padded pseudo-inverse either way.
pub fn inv_psd_block(m: &Matrix6<f64>, n: usize) -> Matrix6<f64> {
    let n = n.min(MAX_ROWS);
    let mut l = [[0.0f64; MAX_ROWS]; MAX_ROWS];
    let top = (0..n).map(|i| m[(i, i)].abs()).fold(0.0f64, f64::max);
    if top == 0.0 {
        return Matrix6::zeros();
    }
    for j in 0..n {
        let mut d = 0.5 * (m[(j, j)] + m[(j, j)]);
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > CHOLESKY_RTOL * top) {
            return pinv_psd_pivoted(m, n);
        }
        let d = d.sqrt();
        l[j][j] = d;
        for i in j + 1..n {
            let mut s = 0.5 * (m[(i, j)] + m[(j, i)]);
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / d;
        }
    }
    // L⁻¹ by forward substitution, then M⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = [[0.0f64; MAX_ROWS]; MAX_ROWS];
    for j in 0..n {
        li[j][j] = 1.0 / l[j][j];
        for i in j + 1..n {
            let mut s = 0.0;
            for k in j..i {
                s -= l[i][k] * li[k][j];
            }
            li[i][j] = s / l[i][i];
        }
    }
    let mut out = Matrix6::zeros();
    for i in 0..n {
        for j in 0..=i {
            let mut s = 0.0;
            for k in i..n {
                s += li[k][i] * li[k][j];
            }
            out[(i, j)] = s;
            out[(j, i)] = s;
        }
    }
    out
}

/// The pseudo-inverse of the leading `n`×`n` block of a symmetric positive
/// semi-definite matrix by Cholesky with symmetric pivoting, stopped at the
/// numerical rank r (a pivot below `CHOLESKY_RTOL` of the largest): with
/// `P M Pᵀ = L Lᵀ`, L n×r of full column rank, `M⁺ = Pᵀ L (LᵀL)⁻² Lᵀ P`.
/// For a matrix whose small eigenvalues are rounding noise (a rank it has by
/// construction) this is [`pinv_psd`], a few times faster.
pub fn pinv_psd_pivoted(m: &Matrix6<f64>, n: usize) -> Matrix6<f64> {
    let n = n.min(MAX_ROWS);
    let mut a = [[0.0f64; MAX_ROWS]; MAX_ROWS];
    let mut perm = [0usize; MAX_ROWS];
    for i in 0..n {
        perm[i] = i;
        for j in 0..n {
            a[i][j] = 0.5 * (m[(i, j)] + m[(j, i)]);
        }
    }
    let top = (0..n).map(|i| a[i][i]).fold(0.0f64, f64::max);
    if !(top > 0.0) {
        return Matrix6::zeros();
    }
    // Outer-product pivoted Cholesky on the permuted copy: L is n×r.
    let mut l = [[0.0f64; MAX_ROWS]; MAX_ROWS];
    let mut rank = 0;
    for k in 0..n {
        let (piv, best) =
            (k..n).map(|i| (i, a[i][i])).fold((k, f64::MIN), |b, c| if c.1 > b.1 { c } else { b });
        if !(best > CHOLESKY_RTOL * top) {
            break;
        }
        a.swap(k, piv);
        for row in a.iter_mut() {
            row.swap(k, piv);
        }
        l.swap(k, piv);
        perm.swap(k, piv);
        let d = a[k][k].sqrt();
        l[k][k] = d;
        for i in k + 1..n {
            l[i][k] = a[i][k] / d;
        }
        for i in k + 1..n {
            for j in k + 1..=i {
                a[i][j] -= l[i][k] * l[j][k];
                a[j][i] = a[i][j];
            }
        }
        rank = k + 1;
    }
    // G = LᵀL (r×r, SPD) and its inverse by plain Cholesky.
    let mut g = Matrix6::zeros();
    for p in 0..rank {
        for q in 0..=p {
            let s: f64 = (0..n).map(|i| l[i][p] * l[i][q]).sum();
            g[(p, q)] = s;
            g[(q, p)] = s;
        }
    }
    let gi = inv_psd_block(&g, rank);
    // B = L G⁻¹ (n×r); M⁺ (permuted) = B Bᵀ; undo the permutation.
    let mut b = [[0.0f64; MAX_ROWS]; MAX_ROWS];
    for i in 0..n {
        for q in 0..rank {
            b[i][q] = (0..rank).map(|p| l[i][p] * gi[(p, q)]).sum();
        }
    }
    let mut out = Matrix6::zeros();
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..rank).map(|q| b[i][q] * b[j][q]).sum();
            out[(perm[i], perm[j])] = s;
            out[(perm[j], perm[i])] = s;
        }
    }
    out
}

/// Pseudo-inverse of a symmetric positive semi-definite 6×6 matrix, by
/// eigendecomposition: the reference the fast paths are tested against.
pub fn pinv_psd(m: &Matrix6<f64>) -> Matrix6<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let top = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    let mut out = Matrix6::zeros();
    if top == 0.0 {
        return out;
    }
    for k in 0..6 {
        let l = eig.eigenvalues[k];
        if l.abs() > PINV_RTOL * top {
            let u = eig.eigenvectors.column(k);
            out += u * u.transpose() / l;
        }
    }
    out
}

/// `Σ aᵢ bᵢ` over two slices of one length, in four independent sums (a
/// single running sum waits on each add's latency).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ac.zip(bc) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// `y += alpha x`.
#[inline]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// Column `k` of a column-major nv × 6 matrix, contiguous.
#[inline]
fn column(m: &MatrixXx6<f64>, k: usize) -> &[f64] {
    let n = m.nrows();
    &m.as_slice()[n * k..n * (k + 1)]
}

#[inline]
fn column_mut(m: &mut MatrixXx6<f64>, k: usize) -> &mut [f64] {
    let n = m.nrows();
    &mut m.as_mut_slice()[n * k..n * (k + 1)]
}

/// `aᵀ b` for two nv × 6 matrices, by contiguous columns. nalgebra's
/// product with a dynamic inner dimension packs through a heap buffer;
/// this one allocates nothing.
fn tr_mul_6(a: &MatrixXx6<f64>, b: &MatrixXx6<f64>, out: &mut Matrix6<f64>) {
    for r in 0..6 {
        for c in 0..6 {
            out[(r, c)] = dot(column(a, r), column(b, c));
        }
    }
}

/// `a b` for a 6 × nv and an nv × 6 matrix, with no allocation (see [`tr_mul_6`]).
fn mul_6(a: &Matrix6xX<f64>, b: &MatrixXx6<f64>, out: &mut Matrix6<f64>) {
    out.fill(0.0);
    for c in 0..6 {
        let bc = column(b, c);
        let mut col = Vector6::zeros();
        for (i, &bic) in bc.iter().enumerate() {
            col += a.fixed_view::<6, 1>(0, i) * bic;
        }
        out.set_column(c, &col);
    }
}

/// One task: `rows` rows of a Jacobian (padded to 6), its `J̇ v` and the desired acceleration.
#[derive(Debug, Clone)]
pub struct Task {
    pub rows: usize,
    pub jacobian: Matrix6xX<f64>,
    pub jdot_v: Vector6<f64>,
    pub acceleration: Vector6<f64>,
}

impl Task {
    pub fn new(rows: usize, nv: usize) -> Task {
        assert!(rows <= MAX_ROWS, "a task has at most {MAX_ROWS} rows");
        Task {
            rows,
            jacobian: Matrix6xX::zeros(nv),
            jdot_v: Vector6::zeros(),
            acceleration: Vector6::zeros(),
        }
    }
}

/// The WBOSC solver for one robot (`nv` velocities, actuated `v` indices).
#[derive(Debug, Clone)]
pub struct Wbosc {
    actuated: Vec<usize>,
    // Contact: Js (rows padded), Jsᵀ, J̇s v.
    pub contact_rows: usize,
    pub js: Matrix6xX<f64>,
    pub js_dot_v: Vector6<f64>,
    a_inv_js_t: MatrixXx6<f64>,
    lambda_s: Matrix6<f64>,
    jbar_s: MatrixXx6<f64>,
    uns_t: MatrixXx6<f64>,
    t2: MatrixXx6<f64>,
    phi: Matrix6<f64>,
    uns_bar: MatrixXx6<f64>,
    vdot0: DVector<f64>,
    tmp_nv: DVector<f64>,
    /// Js row-major (rows × nv), for contiguous dot products.
    js_rows: Vec<f64>,
    null: Matrix6<f64>,
    /// `b + g` (less known external forces) of the last [`Wbosc::update_dynamics`].
    h: DVector<f64>,
    /// The torques of the last solve, actuator order.
    pub torque: Vector6<f64>,
    /// Accelerations `v̇` the model predicts for the last torques.
    pub predicted_vdot: DVector<f64>,
}

impl Wbosc {
    pub fn new(nv: usize, actuated: &[usize]) -> Wbosc {
        assert!(actuated.len() <= MAX_ROWS, "at most {MAX_ROWS} actuators");
        Wbosc {
            actuated: actuated.to_vec(),
            contact_rows: 0,
            js: Matrix6xX::zeros(nv),
            js_dot_v: Vector6::zeros(),
            a_inv_js_t: MatrixXx6::zeros(nv),
            lambda_s: Matrix6::zeros(),
            jbar_s: MatrixXx6::zeros(nv),
            uns_t: MatrixXx6::zeros(nv),
            t2: MatrixXx6::zeros(nv),
            phi: Matrix6::zeros(),
            uns_bar: MatrixXx6::zeros(nv),
            vdot0: DVector::zeros(nv),
            tmp_nv: DVector::zeros(nv),
            js_rows: vec![0.0; MAX_ROWS * nv],
            null: Matrix6::identity(),
            h: DVector::zeros(nv),
            torque: Vector6::zeros(),
            predicted_vdot: DVector::zeros(nv),
        }
    }

    /// Sets the contact constraint (the caller fills `js` rows `0..rows` and `js_dot_v`).
    pub fn set_contact_rows(&mut self, rows: usize) {
        assert!(rows <= MAX_ROWS);
        self.contact_rows = rows;
        for r in rows..MAX_ROWS {
            self.js.row_mut(r).fill(0.0);
            self.js_dot_v[r] = 0.0;
        }
    }

    /// Projections for the current state: `a_inv` = A⁻¹ (symmetric), `h` =
    /// b + g (less known external forces).
    ///
    /// The products run only over the contact rows and the actuated rows
    /// they need, as dot products and `axpy`s over contiguous columns (at 12
    /// velocities and 6 rows a general matrix product's packing costs more
    /// than the arithmetic), and `Ns` is never formed: `U Ns = U − (U J̄s) Js`,
    /// `Ns x = x − J̄s (Js x)`.
    pub fn update_dynamics(&mut self, a_inv: &DMatrix<f64>, h: &DVector<f64>) {
        let nv = a_inv.nrows();
        let rows = self.contact_rows;
        let na = self.actuated.len();
        self.h.copy_from(h);
        let ai = a_inv.as_slice();
        // Row `i` of A⁻¹ is its column `i` (symmetric), contiguous.
        let a_row = |i: usize| &ai[nv * i..nv * (i + 1)];
        // Js rows, contiguous.
        for k in 0..rows {
            for j in 0..nv {
                self.js_rows[nv * k + j] = self.js[(k, j)];
            }
        }
        let js_row = |k: usize| &self.js_rows[nv * k..nv * (k + 1)];
        // A⁻¹ Jsᵀ (nv × rows): column k is A⁻¹ times row k of Js.
        self.a_inv_js_t.fill(0.0);
        for k in 0..rows {
            let col = column_mut(&mut self.a_inv_js_t, k);
            for (i, c) in col.iter_mut().enumerate() {
                *c = dot(a_row(i), js_row(k));
            }
        }
        // Λs = (Js A⁻¹ Jsᵀ)⁺, J̄s = A⁻¹ Jsᵀ Λs.
        let mut jaj = Matrix6::zeros();
        for a in 0..rows {
            for b in 0..=a {
                let s = dot(js_row(a), column(&self.a_inv_js_t, b));
                jaj[(a, b)] = s;
                jaj[(b, a)] = s;
            }
        }
        self.lambda_s = inv_psd_block(&jaj, rows);
        self.jbar_s.fill(0.0);
        for b in 0..rows {
            for a in 0..rows {
                axpy(
                    self.lambda_s[(a, b)],
                    column(&self.a_inv_js_t, a),
                    column_mut(&mut self.jbar_s, b),
                );
            }
        }
        // (U Ns)ᵀ (nv × na): column c is row `actuated[c]` of Ns = I − J̄s Js.
        self.uns_t.fill(0.0);
        for (c, &act) in self.actuated.iter().enumerate() {
            let col = column_mut(&mut self.uns_t, c);
            col[act] = 1.0;
            for k in 0..rows {
                axpy(-self.jbar_s[(act, k)], &self.js_rows[nv * k..nv * (k + 1)], col);
            }
        }
        // T2 = A⁻¹ (U Ns)ᵀ = Ns A⁻¹ Uᵀ; Φ* = U Ns T2; (U Ns)‾ = T2 Φ*⁺.
        self.t2.fill(0.0);
        for c in 0..na {
            for i in 0..nv {
                self.t2[(i, c)] = dot(a_row(i), column(&self.uns_t, c));
            }
        }
        self.phi.fill(0.0);
        for a in 0..na {
            for b in 0..=a {
                let s = dot(column(&self.uns_t, a), column(&self.t2, b));
                self.phi[(a, b)] = s;
                self.phi[(b, a)] = s;
            }
        }
        let phi_pinv = inv_psd_block(&self.phi, na);
        self.uns_bar.fill(0.0);
        for b in 0..na {
            for a in 0..na {
                axpy(phi_pinv[(a, b)], column(&self.t2, a), column_mut(&mut self.uns_bar, b));
            }
        }
        // v̇₀ = −Ns A⁻¹ h − J̄s J̇s v = −y + J̄s (Js y − J̇s v), y = A⁻¹ h.
        for i in 0..nv {
            self.tmp_nv[i] = dot(a_row(i), h.as_slice());
        }
        let mut js_y = Vector6::zeros();
        for k in 0..rows {
            js_y[k] =
                dot(&self.js_rows[nv * k..nv * (k + 1)], self.tmp_nv.as_slice()) - self.js_dot_v[k];
        }
        self.vdot0.copy_from(&self.tmp_nv);
        for k in 0..rows {
            axpy(-js_y[k], column(&self.jbar_s, k), self.vdot0.as_mut_slice());
        }
        self.vdot0.neg_mut();
    }

    /// Torques for tasks in priority order (after [`Wbosc::update_dynamics`]).
    pub fn solve(&mut self, tasks: &[Task]) -> &Vector6<f64> {
        let mut gamma = Vector6::zeros();
        self.null = Matrix6::identity();
        let mut j_star = Matrix6::zeros();
        for task in tasks {
            // J* = J (U Ns)‾, padded rows beyond `task.rows` are zero.
            mul_6(&task.jacobian, &self.uns_bar, &mut j_star);
            for r in task.rows..MAX_ROWS {
                j_star.row_mut(r).fill(0.0);
            }
            let j_prio = j_star * self.null;
            let lambda = inv_psd_block(&(j_prio * self.phi * j_prio.transpose()), task.rows);
            // Acceleration still missing after the tasks above.
            let mut need = task.acceleration - task.jdot_v - j_star * self.phi * gamma;
            let jv0 = &task.jacobian * &self.vdot0;
            for r in 0..MAX_ROWS {
                need[r] -= jv0[r];
            }
            for r in task.rows..MAX_ROWS {
                need[r] = 0.0;
            }
            gamma += j_prio.transpose() * (lambda * need);
            let jbar = self.phi * j_prio.transpose() * lambda;
            self.null -= jbar * j_prio;
        }
        for r in self.actuated.len()..MAX_ROWS {
            gamma[r] = 0.0;
        }
        self.torque = gamma;
        // v̇ = T2 Γ + v̇₀.
        self.predicted_vdot.copy_from(&self.vdot0);
        self.predicted_vdot.gemv(1.0, &self.t2, &gamma, 1.0);
        &self.torque
    }

    /// The ground reaction forces on the robot (world, stacked per contact
    /// row) that the model predicts for torques `gamma`: with
    /// `A v̇ + h + Jsᵀ λ = Uᵀ Γ` and `Js v̇ + J̇s v = 0`,
    /// `λ = Λs (Js A⁻¹ (Uᵀ Γ − h) + J̇s v)` and the reaction is `−λ`.
    /// `h` is the one given to [`Wbosc::update_dynamics`].
    pub fn reaction_forces(&mut self, gamma: &Vector6<f64>) -> Vector6<f64> {
        self.tmp_nv.copy_from(&self.h);
        self.tmp_nv.neg_mut();
        for (c, &i) in self.actuated.iter().enumerate() {
            self.tmp_nv[i] += gamma[c];
        }
        let rhs = self.a_inv_js_t.tr_mul(&self.tmp_nv) + self.js_dot_v;
        -(self.lambda_s * rhs)
    }

    /// After [`Wbosc::solve`]: adds the torque, in the null space of every
    /// motion, that makes the internal force `w · f` equal `reference`, where
    /// `f` are the reaction forces on the robot stacked per contact row and
    /// `w` selects the internal force (BRIEF §4: `W_int = S R [I₃ −I₃]`).
    /// The tasks' accelerations are untouched. Returns the internal force
    /// the torques now produce (`reference` unless the contacts admit no
    /// internal force, e.g. a single point contact).
    ///
    /// The BRIEF writes the correction with `p_int = W_int J̄sᵀ g`; here the
    /// whole bias `b + g` and the `Λs J̇s v` term enter through
    /// [`Wbosc::reaction_forces`], so the result is exact at speed too.
    pub fn add_internal_force(&mut self, w: &Vector6<f64>, reference: f64) -> f64 {
        let na = self.actuated.len();
        // L* = I − U Ns (U Ns)‾ on the actuator rows.
        let mut l_star = Matrix6::identity();
        let mut projector = Matrix6::zeros();
        tr_mul_6(&self.uns_t, &self.uns_bar, &mut projector);
        l_star -= projector;
        // ∂(w·f)/∂Γ = −w J̄sᵀ Uᵀ: the column m = −U J̄s wᵀ, then M = L* m.
        let mut m = Vector6::zeros();
        for (c, &i) in self.actuated.iter().enumerate() {
            m[c] = -(0..MAX_ROWS).map(|r| self.jbar_s[(i, r)] * w[r]).sum::<f64>();
        }
        let big_m = l_star * m;
        let norm2 = big_m.norm_squared();
        let torque = self.torque;
        let now = w.dot(&self.reaction_forces(&torque));
        let scale = (0..na).map(|c| m[c].abs()).fold(0.0, f64::max);
        if norm2 <= (PINV_RTOL * scale.max(1.0)).powi(2) {
            return now;
        }
        // Γ += L*ᵀ (M⁺)ᵀ (F_ref − F_int): y = M (Mᵀ M)⁻¹ ΔF.
        let y = big_m * ((reference - now) / norm2);
        let delta = l_star.transpose() * y;
        self.torque += delta;
        for r in na..MAX_ROWS {
            self.torque[r] = 0.0;
        }
        reference
    }
}

/// The internal-force selector of two point contacts stacked `[first; second]`:
/// `w · f = u · (f_second − f_first)` with `u` the unit vector from the
/// second contact to the first. Positive when the legs push the feet apart
/// (the ground pushes each foot towards the other), negative when they squeeze.
pub fn internal_force_selector(first: &Vector3<f64>, second: &Vector3<f64>) -> Vector6<f64> {
    let d = first - second;
    let n = d.norm();
    let u = if n > 0.0 { d / n } else { Vector3::zeros() };
    // The ground pushes the first foot along −u when the feet are pushed apart.
    Vector6::new(-u.x, -u.y, -u.z, u.x, u.y, u.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cholesky where the block is definite, the eigen pseudo-inverse where
    /// it is not: the same answer as `pinv_psd` on the padded block (1e-10).
    #[test]
    fn the_block_inverse_is_the_padded_pseudo_inverse() {
        let a = Matrix6::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + if i == j { 0.3 } else { 0.0 }
        });
        let spd = a * a.transpose() + Matrix6::identity() * 0.1;
        for n in 1..=6 {
            let mut block = Matrix6::zeros();
            block.view_mut((0, 0), (n, n)).copy_from(&spd.view((0, 0), (n, n)));
            let fast = inv_psd_block(&block, n);
            let slow = pinv_psd(&block);
            assert!((fast - slow).amax() < 1e-10 * slow.amax(), "n = {n}");
        }
        // Rank 2 in a 3-block, and rank 5 of 6 (dual support's Φ*): the
        // pseudo-inverse, not an inverse.
        let u = nalgebra::Vector6::new(1.0, 2.0, 0.5, 0.0, 0.0, 0.0);
        let w = nalgebra::Vector6::new(0.0, 1.0, -1.0, 0.0, 0.0, 0.0);
        let singular = u * u.transpose() + w * w.transpose();
        assert!((inv_psd_block(&singular, 3) - pinv_psd(&singular)).amax() < 1e-10);
        let z = nalgebra::Vector6::new(0.3, -0.2, 0.5, 0.1, -0.7, 0.4).normalize();
        let project = Matrix6::identity() - z * z.transpose();
        let rank5 = project * spd * project;
        let slow = pinv_psd(&rank5);
        assert!((inv_psd_block(&rank5, 6) - slow).amax() < 1e-9 * slow.amax());
    }
}
