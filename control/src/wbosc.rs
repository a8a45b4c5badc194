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
//! Sizes: up to 6 actuators, up to 6 contact rows, up to 6 rows per task;
//! smaller ones are zero-padded into fixed 6×6 blocks, whose pseudo-inverse
//! is the padded pseudo-inverse. Everything is preallocated: no heap use per
//! solve.

use nalgebra::{DMatrix, DVector, Matrix6, Matrix6xX, MatrixXx6, SymmetricEigen, Vector6};

/// Largest actuator count, contact rows and task rows.
pub const MAX_ROWS: usize = 6;

/// Eigenvalues below this fraction of the largest are treated as zero in pseudo-inverses.
const PINV_RTOL: f64 = 1e-10;

/// Pseudo-inverse of a symmetric positive semi-definite 6×6 matrix.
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
    js_t: MatrixXx6<f64>,
    a_inv_js_t: MatrixXx6<f64>,
    lambda_s: Matrix6<f64>,
    jbar_s: MatrixXx6<f64>,
    ns: DMatrix<f64>,
    ns_a_inv: DMatrix<f64>,
    uns_t: MatrixXx6<f64>,
    t2: MatrixXx6<f64>,
    phi: Matrix6<f64>,
    uns_bar: MatrixXx6<f64>,
    vdot0: DVector<f64>,
    tmp_nv: DVector<f64>,
    null: Matrix6<f64>,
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
            js_t: MatrixXx6::zeros(nv),
            a_inv_js_t: MatrixXx6::zeros(nv),
            lambda_s: Matrix6::zeros(),
            jbar_s: MatrixXx6::zeros(nv),
            ns: DMatrix::zeros(nv, nv),
            ns_a_inv: DMatrix::zeros(nv, nv),
            uns_t: MatrixXx6::zeros(nv),
            t2: MatrixXx6::zeros(nv),
            phi: Matrix6::zeros(),
            uns_bar: MatrixXx6::zeros(nv),
            vdot0: DVector::zeros(nv),
            tmp_nv: DVector::zeros(nv),
            null: Matrix6::identity(),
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

    /// Projections for the current state: `a_inv` = A⁻¹, `h` = b + g, `v` the velocity.
    pub fn update_dynamics(&mut self, a_inv: &DMatrix<f64>, h: &DVector<f64>) {
        let nv = a_inv.nrows();
        // Λs = (Js A⁻¹ Jsᵀ)⁺, J̄s = A⁻¹ Jsᵀ Λs, Ns = I − J̄s Js.
        self.js.transpose_to(&mut self.js_t);
        a_inv.mul_to(&self.js_t, &mut self.a_inv_js_t);
        let mut jaj = Matrix6::zeros();
        self.js.mul_to(&self.a_inv_js_t, &mut jaj);
        self.lambda_s = pinv_psd(&jaj);
        self.a_inv_js_t.mul_to(&self.lambda_s, &mut self.jbar_s);
        self.ns.fill_with_identity();
        self.ns.gemm(-1.0, &self.jbar_s, &self.js, 1.0);
        self.ns.mul_to(a_inv, &mut self.ns_a_inv);
        // U Ns as its transpose (nv × 6): columns are rows of Ns at the actuated indices.
        self.uns_t.fill(0.0);
        for (c, &i) in self.actuated.iter().enumerate() {
            for r in 0..nv {
                self.uns_t[(r, c)] = self.ns[(i, r)];
            }
        }
        // T2 = A⁻¹ (U Ns)ᵀ = Ns A⁻¹ Uᵀ; Φ* = U Ns T2; (U Ns)‾ = T2 Φ*⁺.
        a_inv.mul_to(&self.uns_t, &mut self.t2);
        self.uns_t.tr_mul_to(&self.t2, &mut self.phi);
        let phi_pinv = pinv_psd(&self.phi);
        self.t2.mul_to(&phi_pinv, &mut self.uns_bar);
        // v̇₀ = −Ns A⁻¹ h − J̄s J̇s v.
        self.ns_a_inv.mul_to(h, &mut self.vdot0);
        self.vdot0.neg_mut();
        self.vdot0.gemv(-1.0, &self.jbar_s, &self.js_dot_v, 1.0);
    }

    /// Torques for tasks in priority order (after [`Wbosc::update_dynamics`]).
    pub fn solve(&mut self, tasks: &[Task]) -> &Vector6<f64> {
        let mut gamma = Vector6::zeros();
        self.null = Matrix6::identity();
        let mut j_star = Matrix6::zeros();
        for task in tasks {
            // J* = J (U Ns)‾, padded rows beyond `task.rows` are zero.
            task.jacobian.mul_to(&self.uns_bar, &mut j_star);
            for r in task.rows..MAX_ROWS {
                j_star.row_mut(r).fill(0.0);
            }
            let j_prio = j_star * self.null;
            let lambda = pinv_psd(&(j_prio * self.phi * j_prio.transpose()));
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
    pub fn reaction_forces(&mut self, h: &DVector<f64>, gamma: &Vector6<f64>) -> Vector6<f64> {
        self.tmp_nv.copy_from(h);
        self.tmp_nv.neg_mut();
        for (c, &i) in self.actuated.iter().enumerate() {
            self.tmp_nv[i] += gamma[c];
        }
        let rhs = self.a_inv_js_t.tr_mul(&self.tmp_nv) + self.js_dot_v;
        -(self.lambda_s * rhs)
    }
}
