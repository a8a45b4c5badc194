//! The contact-force QP of the `wbic` controller, on Clarabel.
//!
//! Unknowns, scaled to order one: the floating-base acceleration relaxation
//! `δ` (6, in units of g) and the ground reactions `F = [F_right; F_left]`
//! (6, in units of the robot's weight `mg`). With `v̇ = v̇_cmd + [δ; 0]`:
//!
//! - equality: the floating-base rows of `A v̇ + h − Jcᵀ F = Sᵀ τ`, that is
//!   `A_bb δ − Jc,bᵀ F = −S_f (A v̇_cmd + h)`;
//! - per foot: `f_min ≤ F_z ≤ f_max` and an inscribed friction pyramid of 4
//!   or 8 faces, `c_k F_x + s_k F_y ≤ μ cos(π/faces) F_z`;
//! - per actuator: `|τ| ≤ τ_max`, `τ = S_a (A v̇ + h − Jcᵀ F)`;
//! - cost `½ Σ w δ² + ½ w_F ‖F − F_ref‖²`.
//!
//! The sparsity is fixed when the solver is built: a foot that is in the air
//! keeps its columns, bounded to zero force (`f_min = f_max = 0`, so the
//! pyramid pins its tangential force too). Each tick only values change.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

/// Variables: δ (6), then 3 per foot.
pub const VARIABLES: usize = 12;
const EQUALITIES: usize = 6;

/// What is fixed for the life of the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpShape {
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
    /// Cost weights on δ (linear, angular: in g and g per metre) and on F (in mg).
    pub weights: [f64; 3],
}

/// The solution of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpOutput {
    /// Relaxation of the floating-base acceleration (linear, angular).
    pub relaxation: Vector6<f64>,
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
    #[error("the QP's data were rejected")]
    Data,
}

pub struct ContactQp {
    shape: QpShape,
    solver: DefaultSolver<f64>,
    /// The constraint matrix, dense (rows × 12), and the CSC order of its entries.
    a: DMatrix<f64>,
    pattern: Vec<(usize, usize)>,
    nz: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// `S (A v̇_cmd + h)`, full length.
    bias: DVector<f64>,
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
        // Which entries exist: every δ column in the equality and torque
        // rows, every force column in those and its own foot's rows.
        let mut pattern = Vec::new();
        for col in 0..VARIABLES {
            for row in 0..rows {
                let foot_row = row >= EQUALITIES && row < torque_row0;
                let used = if col < 6 {
                    !foot_row
                } else {
                    let foot = (col - 6) / 3;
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
        let p = vec![1.0; VARIABLES];
        let p_csc = CscMatrix::new(
            VARIABLES,
            VARIABLES,
            (0..=VARIABLES).collect(),
            (0..VARIABLES).collect(),
            p.clone(),
        );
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
        Ok(ContactQp {
            shape,
            solver,
            a: DMatrix::zeros(rows, VARIABLES),
            pattern,
            nz,
            p,
            q,
            b,
            bias: DVector::zeros(nv),
        })
    }

    pub fn shape(&self) -> QpShape {
        self.shape
    }

    /// Fills the problem for this tick and solves it. Allocates nothing.
    pub fn solve(&mut self, input: &QpInput<'_>) -> Result<QpOutput, QpError> {
        let QpShape { faces, mass, gravity } = self.shape;
        let (g, mg) = (gravity, mass * gravity);
        let fr = Self::foot_rows(faces);
        let torque_row0 = EQUALITIES + 2 * fr;
        let am = input.mass_matrix;
        // bias = A v̇_cmd + h.
        self.bias.copy_from(input.nle);
        self.bias.gemv(1.0, am, input.vdot, 1.0);

        self.a.fill(0.0);
        // Equalities, divided by mg: (A_bb g / mg) x_δ − Jc,bᵀ x_F = −bias_b / mg.
        for r in 0..EQUALITIES {
            for c in 0..6 {
                self.a[(r, c)] = am[(r, c)] * g / mg;
            }
            for foot in 0..2 {
                for k in 0..3 {
                    self.a[(r, 6 + 3 * foot + k)] = -input.feet[foot][(k, r)];
                }
            }
            self.b[r] = -self.bias[r] / mg;
        }
        // Feet: −F_z ≤ −f_min, F_z ≤ f_max, the pyramid.
        let slope = input.friction * (std::f64::consts::PI / faces as f64).cos();
        for foot in 0..2 {
            let row = EQUALITIES + fr * foot;
            let col = 6 + 3 * foot;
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
        }
        // Torques, divided by the limit: τ = τ0 + g A_ab x_δ − mg Jc,aᵀ x_F.
        for (j, &iv) in input.actuated.iter().enumerate() {
            let limit = input.torque_limit[j];
            let (up, down) = (torque_row0 + 2 * j, torque_row0 + 2 * j + 1);
            for c in 0..6 {
                let v = am[(iv, c)] * g / limit;
                self.a[(up, c)] = v;
                self.a[(down, c)] = -v;
            }
            for foot in 0..2 {
                for k in 0..3 {
                    let v = -input.feet[foot][(k, iv)] * mg / limit;
                    self.a[(up, 6 + 3 * foot + k)] = v;
                    self.a[(down, 6 + 3 * foot + k)] = -v;
                }
            }
            let tau0 = self.bias[iv];
            self.b[up] = (limit - tau0) / limit;
            self.b[down] = (limit + tau0) / limit;
        }
        for (k, &(r, c)) in self.pattern.iter().enumerate() {
            self.nz[k] = self.a[(r, c)];
        }
        // Cost: δ in g (linear) and g per metre (angular), F in mg.
        let [w_lin, w_ang, w_f] = input.weights;
        for k in 0..3 {
            self.p[k] = w_lin;
            self.p[3 + k] = w_ang;
            self.q[k] = 0.0;
            self.q[3 + k] = 0.0;
        }
        for foot in 0..2 {
            for k in 0..3 {
                self.p[6 + 3 * foot + k] = w_f;
                self.q[6 + 3 * foot + k] = -w_f * input.reference[foot][k] / mg;
            }
        }
        let s = &mut self.solver;
        s.update_P(&self.p).map_err(|_| QpError::Data)?;
        s.update_q(&self.q).map_err(|_| QpError::Data)?;
        s.update_A(&self.nz).map_err(|_| QpError::Data)?;
        s.update_b(&self.b).map_err(|_| QpError::Data)?;
        s.solve();
        let status = s.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(QpError::NotSolved(status));
        }
        let x = &s.solution.x;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(QpError::NotSolved(status));
        }
        let mut out = QpOutput { iterations: s.solution.iterations, ..QpOutput::default() };
        for k in 0..3 {
            out.relaxation[k] = x[k] * g;
            out.relaxation[3 + k] = x[3 + k] * g;
        }
        for foot in 0..2 {
            out.reactions[foot] =
                Vector3::new(x[6 + 3 * foot], x[7 + 3 * foot], x[8 + 3 * foot]) * mg;
        }
        // τ = S_a (A (v̇_cmd + [δ; 0]) + h − Jcᵀ F).
        for (j, &iv) in input.actuated.iter().enumerate() {
            let mut tau = self.bias[iv];
            for c in 0..6 {
                tau += am[(iv, c)] * out.relaxation[c];
            }
            for foot in 0..2 {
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
