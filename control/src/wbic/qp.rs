//! The contact-force QP of the `wbic` controller, on Clarabel.
//!
//! Unknowns, scaled to order one: the acceleration relaxation `z` (nv, in
//! units of g) and the ground reactions `F = [F_right; F_left]` (6, in units
//! of the robot's weight `mg`). The accelerations are `v̇ = v̇_cmd + N z`,
//! with `N` the null space of the stance contacts: a relaxation never moves
//! a stance foot, so the reactions the QP returns are the ones the model's
//! contacts produce with its torques (a relaxation of the floating base
//! alone cannot change a point foot's reaction: with one stance foot, the
//! six floating-base rows and the three contact rows fix all nine unknowns).
//!
//! - equality: the floating-base rows of `A v̇ + h − Jcᵀ F = Sᵀ τ`, that is
//!   `(A N)_b z − Jc,bᵀ F = −S_f (A v̇_cmd + h)`;
//! - per foot: `f_min ≤ F_z ≤ f_max` and an inscribed friction pyramid of 4
//!   or 8 faces, `c_k F_x + s_k F_y ≤ μ cos(π/faces) F_z`;
//! - per actuator: `|τ| ≤ τ_max`, `τ = S_a (A v̇ + h − Jcᵀ F)`;
//! - cost `½ zᵀ H z + ½ w_F ‖F − F_ref‖²`, `H` the weighted task errors
//!   the relaxation makes (`Σ w_k (J_k N)ᵀ (J_k N)`) plus a small ridge.
//!
//! The sparsity is fixed when the solver is built: a foot that is in the air
//! keeps its columns, bounded to zero force (`f_min = f_max = 0`, so the
//! pyramid pins its tangential force too). Each tick only values change.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use nalgebra::{DMatrix, DVector, SVector, Vector3, Vector6};

use super::active_set::{ActiveSet, ActiveSetError, M as AM_ROWS, N as AN};

const AM: usize = AN;

/// Velocities of a biped with three joints per leg and a floating base.
pub const NV: usize = 12;
/// Variables: z (nv), then 3 per foot.
pub const VARIABLES: usize = NV + 6;
const EQUALITIES: usize = 6;
const F0: usize = NV;
/// The right-hand side of a row that must not bind (scaled units: a
/// hundred times the robot's weight).
const OPEN: f64 = 100.0;

/// Which solver runs the QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// The dense dual active-set method of [`super::active_set`]: ~10× faster
    /// here, allocation-free.
    #[default]
    ActiveSet,
    /// Clarabel's interior point: the reference.
    Clarabel,
}

/// What is fixed for the life of the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpShape {
    pub solver: QpSolver,
    /// Faces of each foot's friction pyramid: 4 or 8.
    pub faces: usize,
    /// Total mass, kg, and gravity, m/s²: the scales.
    pub mass: f64,
    pub gravity: f64,
}

/// One tick's data.
#[derive(Debug, Clone)]
pub struct QpInput<'a> {
    pub mass_matrix: &'a DMatrix<f64>,
    /// `S_a (A v̇_cmd + h)` is formed from these.
    pub nle: &'a DVector<f64>,
    pub vdot: &'a DVector<f64>,
    /// `N`, nv × nv: the directions a relaxation may take.
    pub null_space: &'a DMatrix<f64>,
    /// `H`, nv × nv, symmetric positive definite: the relaxation's cost (scaled, z in g).
    pub cost: &'a DMatrix<f64>,
    /// World Jacobians of the `[right, left]` foot (linear rows 0..3 used).
    pub feet: [&'a nalgebra::Matrix6xX<f64>; 2],
    /// `v` index of each actuator.
    pub actuated: &'a [usize],
    pub torque_limit: &'a [f64],
    /// The reactions the cost pulls towards, N.
    pub reference: [Vector3<f64>; 2],
    /// Bounds on each foot's normal force, N.
    pub normal_min: [f64; 2],
    pub normal_max: [f64; 2],
    /// Friction coefficient the pyramid is built for.
    pub friction: f64,
    /// Cost weight on F (in mg).
    pub force_weight: f64,
}

/// The solution of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpOutput {
    /// The relaxation `N z` of the accelerations.
    pub relaxation: SVector<f64, NV>,
    /// Ground reactions, N.
    pub reactions: [Vector3<f64>; 2],
    /// Torques, actuator order.
    pub torque: Vector6<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Why a tick has no QP answer (the caller falls back).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum QpError {
    #[error("the QP did not solve ({0:?})")]
    NotSolved(SolverStatus),
    #[error("the QP did not solve: {0}")]
    ActiveSet(#[from] ActiveSetError),
    #[error("the QP's data were rejected")]
    Data,
}

pub struct ContactQp {
    shape: QpShape,
    solver: DefaultSolver<f64>,
    dense: Box<Dense>,
    /// The last solution, scaled.
    x: [f64; VARIABLES],
    /// The constraint matrix, dense (rows × 12), and the CSC order of its entries.
    a: DMatrix<f64>,
    pattern: Vec<(usize, usize)>,
    nz: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// `A v̇_cmd + h`, and `A N`.
    bias: DVector<f64>,
    an: DMatrix<f64>,
}

/// The active-set solver's copy of the problem (fixed arrays).
#[derive(Debug, Clone)]
struct Dense {
    solver: ActiveSet,
    g: [[f64; AN]; AN],
    q: [f64; AN],
    a: [[f64; AM]; AM_ROWS],
    b: [f64; AM_ROWS],
    rows: usize,
}

impl std::fmt::Debug for ContactQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactQp").field("shape", &self.shape).finish_non_exhaustive()
    }
}

impl ContactQp {
    /// Rows per foot: the two normal bounds and the pyramid.
    fn foot_rows(faces: usize) -> usize {
        2 + faces
    }

    pub fn rows(faces: usize, actuators: usize) -> usize {
        EQUALITIES + 2 * Self::foot_rows(faces) + 2 * actuators
    }

    /// Builds the solver for `actuators` actuators over `nv` velocities.
    pub fn new(shape: QpShape, nv: usize, actuators: usize) -> Result<Self, String> {
        if shape.faces != 4 && shape.faces != 8 {
            return Err(format!("{} faces: a pyramid has 4 or 8", shape.faces));
        }
        let rows = Self::rows(shape.faces, actuators);
        let fr = Self::foot_rows(shape.faces);
        let torque_row0 = EQUALITIES + 2 * fr;
        if nv != NV {
            return Err(format!("{nv} velocities: the QP is sized for {NV}"));
        }
        // Which entries exist: every z column in the equality and torque
        // rows, every force column in those and its own foot's rows.
        let mut pattern = Vec::new();
        for col in 0..VARIABLES {
            for row in 0..rows {
                let foot_row = row >= EQUALITIES && row < torque_row0;
                let used = if col < F0 {
                    !foot_row
                } else {
                    let foot = (col - F0) / 3;
                    !foot_row || (row - EQUALITIES) / fr == foot
                };
                if used {
                    pattern.push((row, col));
                }
            }
        }
        let mut colptr = vec![0usize; VARIABLES + 1];
        for &(_, c) in &pattern {
            colptr[c + 1] += 1;
        }
        for c in 0..VARIABLES {
            colptr[c + 1] += colptr[c];
        }
        let rowval: Vec<usize> = pattern.iter().map(|&(r, _)| r).collect();
        // Non-zero values for the first build, so no structure is mistaken for zeros.
        let nz = vec![1.0; pattern.len()];
        let a_csc = CscMatrix::new(rows, VARIABLES, colptr, rowval, nz.clone());
        // P: the upper triangle of the dense z block, the diagonal for F.
        let mut p_col = vec![0usize; VARIABLES + 1];
        let mut p_row = Vec::new();
        for c in 0..VARIABLES {
            let rows = if c < F0 { 0..c + 1 } else { c..c + 1 };
            p_row.extend(rows);
            p_col[c + 1] = p_row.len();
        }
        let p = vec![1.0; p_row.len()];
        let p_csc = CscMatrix::new(VARIABLES, VARIABLES, p_col, p_row, p.clone());
        let q = vec![0.0; VARIABLES];
        let b = vec![1.0; rows];
        let cones: [SupportedConeT<f64>; 2] =
            [ZeroConeT(EQUALITIES), NonnegativeConeT(rows - EQUALITIES)];
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            equilibrate_enable: false,
            input_sparse_dropzeros: false,
            max_iter: 50,
            // The optimum with no bound active has a cost of zero: the
            // default gap tolerance (1e-8) leaves the reactions ~1e-4 of the
            // weight off WBOSC's, these bring them within 1e-6.
            tol_gap_abs: 1e-10,
            tol_gap_rel: 1e-10,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p_csc, &q, &a_csc, &b, &cones, settings)
            .map_err(|e| format!("the QP solver refused the problem: {e}"))?;
        if rows > AM_ROWS || VARIABLES > AN {
            return Err(format!("{rows} rows: the active-set solver holds {AM_ROWS}"));
        }
        Ok(ContactQp {
            shape,
            solver,
            dense: Box::new(Dense {
                solver: ActiveSet::default(),
                g: [[0.0; AN]; AN],
                q: [0.0; AN],
                a: [[0.0; AM]; AM_ROWS],
                b: [0.0; AM_ROWS],
                rows,
            }),
            x: [0.0; VARIABLES],
            a: DMatrix::zeros(rows, VARIABLES),
            pattern,
            nz,
            p,
            q,
            b,
            bias: DVector::zeros(nv),
            an: DMatrix::zeros(nv, nv),
        })
    }

    /// The last problem in scaled form, for offline solvers and benchmarks:
    /// `min ½ xᵀPx + qᵀx` s.t. the first `equalities` rows of `A x = b`,
    /// the rest `A x ≤ b`. `P` and `A` dense, row-major.
    pub fn problem_json(&self) -> serde_json::Value {
        let n = VARIABLES;
        let mut p = vec![vec![0.0; n]; n];
        let mut k = 0;
        for c in 0..n {
            let rows = if c < F0 { 0..c + 1 } else { c..c + 1 };
            for r in rows {
                p[r][c] = self.p[k];
                p[c][r] = self.p[k];
                k += 1;
            }
        }
        let a: Vec<Vec<f64>> =
            (0..self.a.nrows()).map(|r| (0..n).map(|c| self.a[(r, c)]).collect()).collect();
        serde_json::json!({
            "P": p, "q": self.q, "A": a, "b": self.b, "equalities": EQUALITIES,
            "x": self.x.to_vec(),
        })
    }

    /// Solves the last problem again as it stands (no refill) with `solver`:
    /// a solver's own time, for benchmarks. The solution, scaled.
    pub fn resolve(&mut self, solver: QpSolver) -> Option<[f64; VARIABLES]> {
        match solver {
            QpSolver::Clarabel => {
                let s = &mut self.solver;
                let ok = s.update_P(&self.p).is_ok()
                    && s.update_q(&self.q).is_ok()
                    && s.update_A(&self.nz).is_ok()
                    && s.update_b(&self.b).is_ok();
                if !ok {
                    return None;
                }
                s.solve();
                let s = &self.solver.solution;
                matches!(s.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
                    .then(|| std::array::from_fn(|i| s.x[i]))
            }
            QpSolver::ActiveSet => {
                let d = &mut *self.dense;
                let s = d.solver.solve(VARIABLES, &d.g, &d.q, d.rows, &d.a, &d.b, EQUALITIES);
                s.ok().map(|s| std::array::from_fn(|i| s.x[i]))
            }
        }
    }

    /// Fills the problem for this tick and solves it. Allocates nothing.
    pub fn solve(&mut self, input: &QpInput<'_>) -> Result<QpOutput, QpError> {
        let QpShape { faces, mass, gravity, .. } = self.shape;
        let (g, mg) = (gravity, mass * gravity);
        let fr = Self::foot_rows(faces);
        let torque_row0 = EQUALITIES + 2 * fr;
        let am = input.mass_matrix;
        let n = input.null_space;
        // bias = A v̇_cmd + h; AN = A N (by hand: a dynamic product packs through the heap).
        for i in 0..NV {
            let mut s = input.nle[i];
            for k in 0..NV {
                s += am[(i, k)] * input.vdot[k];
            }
            self.bias[i] = s;
            for j in 0..NV {
                let mut s = 0.0;
                for k in 0..NV {
                    s += am[(i, k)] * n[(k, j)];
                }
                self.an[(i, j)] = s;
            }
        }
        let an = &self.an;

        self.a.fill(0.0);
        // A foot with no normal force allowed is in the air. Its force is
        // not pinned by its bounds (a box of zero width has no interior, and
        // an interior point crawls there): its columns are zeroed in every
        // coupled row and its own rows opened, so the force is decoupled and
        // the cost puts it at exactly zero.
        let airborne = input.normal_max.map(|m| m <= 0.0);
        // Equalities, divided by mg: (A N)_b (g / mg) x_z − Jc,bᵀ x_F = −bias_b / mg.
        for r in 0..EQUALITIES {
            for c in 0..NV {
                self.a[(r, c)] = an[(r, c)] * g / mg;
            }
            for foot in (0..2).filter(|&f| !airborne[f]) {
                for k in 0..3 {
                    self.a[(r, F0 + 3 * foot + k)] = -input.feet[foot][(k, r)];
                }
            }
            self.b[r] = -self.bias[r] / mg;
        }
        // Feet: −F_z ≤ −f_min, F_z ≤ f_max, the pyramid.
        let slope = input.friction * (std::f64::consts::PI / faces as f64).cos();
        for foot in 0..2 {
            let row = EQUALITIES + fr * foot;
            let col = F0 + 3 * foot;
            self.a[(row, col + 2)] = -1.0;
            self.b[row] = -input.normal_min[foot] / mg;
            self.a[(row + 1, col + 2)] = 1.0;
            self.b[row + 1] = input.normal_max[foot] / mg;
            for k in 0..faces {
                let th = std::f64::consts::TAU * k as f64 / faces as f64;
                let r = row + 2 + k;
                self.a[(r, col)] = th.cos();
                self.a[(r, col + 1)] = th.sin();
                self.a[(r, col + 2)] = -slope;
                self.b[r] = 0.0;
            }
            if airborne[foot] {
                for r in row..row + fr {
                    self.b[r] = OPEN;
                }
            }
        }
        // Torques, divided by the limit: τ = τ0 + g (A N)_a x_z − mg Jc,aᵀ x_F.
        for (j, &iv) in input.actuated.iter().enumerate() {
            let limit = input.torque_limit[j];
            let (up, down) = (torque_row0 + 2 * j, torque_row0 + 2 * j + 1);
            for c in 0..NV {
                let v = an[(iv, c)] * g / limit;
                self.a[(up, c)] = v;
                self.a[(down, c)] = -v;
            }
            for foot in (0..2).filter(|&f| !airborne[f]) {
                for k in 0..3 {
                    let v = -input.feet[foot][(k, iv)] * mg / limit;
                    self.a[(up, F0 + 3 * foot + k)] = v;
                    self.a[(down, F0 + 3 * foot + k)] = -v;
                }
            }
            let tau0 = self.bias[iv];
            self.b[up] = (limit - tau0) / limit;
            self.b[down] = (limit + tau0) / limit;
        }
        for (k, &(r, c)) in self.pattern.iter().enumerate() {
            self.nz[k] = self.a[(r, c)];
        }
        // Cost: H on z (in g), w_F on F (in mg); P's entries in CSC order.
        let mut k = 0;
        for c in 0..F0 {
            for r in 0..=c {
                self.p[k] = 0.5 * (input.cost[(r, c)] + input.cost[(c, r)]);
                k += 1;
            }
            self.q[c] = 0.0;
        }
        let w_f = input.force_weight;
        for foot in 0..2 {
            for j in 0..3 {
                self.p[k] = w_f;
                k += 1;
                let reference = if airborne[foot] { 0.0 } else { input.reference[foot][j] };
                self.q[F0 + 3 * foot + j] = -w_f * reference / mg;
            }
        }
        let iterations = match self.shape.solver {
            QpSolver::Clarabel => {
                let s = &mut self.solver;
                s.update_P(&self.p).map_err(|_| QpError::Data)?;
                s.update_q(&self.q).map_err(|_| QpError::Data)?;
                s.update_A(&self.nz).map_err(|_| QpError::Data)?;
                s.update_b(&self.b).map_err(|_| QpError::Data)?;
                s.solve();
                let status = s.solution.status;
                if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
                    || s.solution.x.iter().any(|v| !v.is_finite())
                {
                    return Err(QpError::NotSolved(status));
                }
                self.x.copy_from_slice(&s.solution.x);
                s.solution.iterations
            }
            QpSolver::ActiveSet => {
                let d = &mut *self.dense;
                for c in 0..VARIABLES {
                    for r in 0..VARIABLES {
                        d.g[r][c] = if c < F0 && r < F0 { input.cost[(r, c)] } else { 0.0 };
                    }
                    d.q[c] = self.q[c];
                }
                for c in F0..VARIABLES {
                    d.g[c][c] = input.force_weight;
                }
                for r in 0..d.rows {
                    for c in 0..VARIABLES {
                        d.a[r][c] = self.a[(r, c)];
                    }
                    d.b[r] = self.b[r];
                }
                let s = d.solver.solve(VARIABLES, &d.g, &d.q, d.rows, &d.a, &d.b, EQUALITIES)?;
                self.x.copy_from_slice(&s.x[..VARIABLES]);
                s.iterations as u32
            }
        };
        let x = &self.x;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(QpError::Data);
        }
        let mut out = QpOutput { iterations, ..QpOutput::default() };
        for i in 0..NV {
            out.relaxation[i] = (0..NV).map(|c| n[(i, c)] * x[c]).sum::<f64>() * g;
        }
        for foot in (0..2).filter(|&f| !airborne[f]) {
            let c = F0 + 3 * foot;
            out.reactions[foot] = Vector3::new(x[c], x[c + 1], x[c + 2]) * mg;
        }
        // τ = S_a (A (v̇_cmd + N z) + h − Jcᵀ F).
        for (j, &iv) in input.actuated.iter().enumerate() {
            let mut tau = self.bias[iv];
            for c in 0..NV {
                tau += an[(iv, c)] * x[c] * g;
            }
            for foot in (0..2).filter(|&f| !airborne[f]) {
                for k in 0..3 {
                    tau -= input.feet[foot][(k, iv)] * out.reactions[foot][k];
                }
            }
            out.torque[j] = tau;
        }
        Ok(out)
    }
}

/// Whether `f` is inside the inscribed pyramid of `faces` faces for `mu`,
/// with normal force in `[min, max]`, to `tol` (N).
pub fn in_pyramid(f: &Vector3<f64>, mu: f64, faces: usize, min: f64, max: f64, tol: f64) -> bool {
    let slope = mu * (std::f64::consts::PI / faces as f64).cos();
    f.z >= min - tol
        && f.z <= max + tol
        && (0..faces).all(|k| {
            let th = std::f64::consts::TAU * k as f64 / faces as f64;
            th.cos() * f.x + th.sin() * f.y <= slope * f.z + tol
        })
}
