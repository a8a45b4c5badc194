//! `qp`: regularized Gauss-Newton where each step is a small QP solved with
//! Clarabel (BRIEF §2 step 3):
//!
//! ```text
//! min_Δ |F + J Δ|²_W + ρ |p + Δ − p_pref|² + μ |Δ|²
//! s.t.  p + Δ in the reachable box (kinematic limits and no-overlap),
//!       |Δ|∞ ≤ r (trust region)
//! ```
//!
//! Each step is accepted on the actual-versus-predicted reduction of the
//! merit |F|²_W + ρ|p − p_pref|², and the trust radius adapts. With ρ = 0 and
//! a reachable root it converges to the same root as `newton`; when the root
//! is unreachable it stops at the reachable step of least weighted reversal
//! error, which beats clamping the Newton root (experiment e). `p_pref` is the
//! LIPM guess. A step whose unconstrained minimizer is feasible is taken in
//! closed form; Clarabel solves the steps with an active constraint (it
//! allocates per solve and has no warm start, PITFALLS).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use serde::{Deserialize, Serialize};

use super::{
    CommonParams, FootstepPlan, FootstepPlanner, PlanError, PlanFailure, PlanRequest,
    PlannerPlugin, Problem, norm_inf,
};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};
use crate::surface::HeightSurface;

/// QP-specific parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpParams {
    /// ρ: weight of the preference term (1/s²).
    pub rho: f64,
    /// μ: Levenberg damping of the step (1/s²).
    pub mu: f64,
    /// W = diag(weights) on the reversal residual.
    pub weights: [f64; 2],
    /// Initial trust radius (m).
    pub trust_radius: f64,
    /// Largest trust radius (m).
    pub max_trust_radius: f64,
    /// Central-difference step of the Jacobian (m).
    pub fd_step: f64,
    /// Step size (m) below which the iterate is stationary.
    pub step_tolerance: f64,
}

impl Default for QpParams {
    fn default() -> Self {
        Self {
            rho: 0.0,
            mu: 1e-9,
            weights: [1.0, 1.0],
            trust_radius: 0.1,
            max_trust_radius: 1.0,
            fd_step: 1e-6,
            step_tolerance: 1e-10,
        }
    }
}

impl PluginParams for QpParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("rho", ParamKind::Number, "weight of the preference term |p - p_pref|^2")
            .range(0.0, 1e6),
        ParamSpec::new("mu", ParamKind::Number, "Levenberg damping of the step").range(0.0, 1e6),
        ParamSpec::new("weights", ParamKind::Pair, "weights of the x and y reversal residuals")
            .positive_range(0.0, 1e6),
        ParamSpec::new("trust_radius", ParamKind::Number, "initial trust radius (m)")
            .positive_range(0.0, 10.0),
        ParamSpec::new("max_trust_radius", ParamKind::Number, "largest trust radius (m)")
            .positive_range(0.0, 10.0),
        ParamSpec::new("fd_step", ParamKind::Number, "central-difference step of the Jacobian (m)")
            .positive_range(0.0, 0.01),
        ParamSpec::new(
            "step_tolerance",
            ParamKind::Number,
            "step size at which the iterate is stationary (m)",
        )
        .positive_range(0.0, 1.0),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        if self.trust_radius > self.max_trust_radius {
            return Err(PluginError::invalid(
                plugin,
                "trust_radius",
                format!("{} exceeds max_trust_radius {}", self.trust_radius, self.max_trust_radius),
            ));
        }
        Ok(())
    }
}

/// Gauss-Newton/QP planner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Qp {
    pub common: CommonParams,
    pub params: QpParams,
}

impl PlannerPlugin for Qp {
    const NAME: &'static str = "qp";
    const SUMMARY: &'static str = "regularized Gauss-Newton, each step a Clarabel QP with the reachable region, no-overlap and a trust region";
    type Own = QpParams;
    fn from_params(common: CommonParams, params: QpParams) -> Result<Self, PluginError> {
        Ok(Self { common, params })
    }
}

impl Qp {
    fn merit(&self, r: [f64; 2], p: [f64; 2], pref: [f64; 2]) -> f64 {
        let w = self.params.weights;
        let (dx, dy) = (p[0] - pref[0], p[1] - pref[1]);
        w[0] * r[0] * r[0] + w[1] * r[1] * r[1] + self.params.rho * (dx * dx + dy * dy)
    }

    /// Solve the step QP; `None` if Clarabel fails.
    fn step(
        &self,
        pr: &Problem,
        p: [f64; 2],
        r: [f64; 2],
        j: &[[f64; 2]; 2],
        pref: [f64; 2],
        radius: f64,
    ) -> Option<[f64; 2]> {
        let w = self.params.weights;
        let reg = self.params.rho + self.params.mu;
        // JᵀWJ + (ρ+μ)I, and JᵀW r + ρ (p − p_pref); Clarabel minimizes ½ΔᵀPΔ + qᵀΔ.
        let h00 = w[0] * j[0][0] * j[0][0] + w[1] * j[1][0] * j[1][0] + reg;
        let h01 = w[0] * j[0][0] * j[0][1] + w[1] * j[1][0] * j[1][1];
        let h11 = w[0] * j[0][1] * j[0][1] + w[1] * j[1][1] * j[1][1] + reg;
        let g0 = w[0] * j[0][0] * r[0] + w[1] * j[1][0] * r[1] + self.params.rho * (p[0] - pref[0]);
        let g1 = w[0] * j[0][1] * r[0] + w[1] * j[1][1] * r[1] + self.params.rho * (p[1] - pref[1]);
        // The unconstrained minimizer first: when it satisfies every
        // constraint it is the QP's solution, exact to rounding (Clarabel's
        // interior-point answer is only accurate to ~1e-8). Otherwise a
        // constraint is active and Clarabel solves the QP.
        let det = h00 * h11 - h01 * h01;
        if det > 1e-300 {
            let d = [-(h11 * g0 - h01 * g1) / det, -(-h01 * g0 + h00 * g1) / det];
            let [bx, by] = pr.bounds;
            let (x, y) = (p[0] + d[0], p[1] + d[1]);
            if d[0].abs() < radius
                && d[1].abs() < radius
                && x > bx[0]
                && x < bx[1]
                && y > by[0]
                && y < by[1]
            {
                return Some(d);
            }
        }
        let pm = CscMatrix::new(
            2,
            2,
            vec![0, 1, 3],
            vec![0, 0, 1],
            vec![2.0 * h00, 2.0 * h01, 2.0 * h11],
        );
        let q = [2.0 * g0, 2.0 * g1];
        // Rows: reachable box (G p ≤ h as G Δ ≤ h − G p), then the trust region.
        let am = CscMatrix::new(
            8,
            2,
            vec![0, 4, 8],
            vec![0, 2, 4, 6, 1, 3, 5, 7],
            vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
        );
        let [bx, by] = pr.bounds;
        let b = [
            bx[1] - p[0],
            by[1] - p[1],
            p[0] - bx[0],
            p[1] - by[0],
            radius,
            radius,
            radius,
            radius,
        ];
        let settings = DefaultSettings { verbose: false, ..DefaultSettings::default() };
        let mut solver =
            DefaultSolver::new(&pm, &q, &am, &b, &[NonnegativeConeT(8)], settings).ok()?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let x = &solver.solution.x;
                (x[0].is_finite() && x[1].is_finite()).then(|| [x[0], x[1]])
            }
            _ => None,
        }
    }
}

impl FootstepPlanner for Qp {
    fn name(&self) -> &'static str {
        "qp"
    }
    fn common(&self) -> &CommonParams {
        &self.common
    }

    fn plan(
        &self,
        request: &PlanRequest,
        surface: &dyn HeightSurface,
        terrain: &dyn HeightSurface,
    ) -> Result<FootstepPlan, PlanError> {
        let pr = Problem::new(&self.common, request, surface, terrain)?;
        let pref = pr.lipm_guess();
        let mut p = pr.clamp(pref);
        let Ok(mut r) = pr.residual(p) else {
            return Ok(pr.finish(
                &self.common,
                request.goal,
                p,
                0,
                Some(PlanFailure::InfeasibleSurface),
            ));
        };
        let mut m = self.merit(r, p, pref);
        let mut radius = self.params.trust_radius;
        let mut iterations = 0;
        let mut jacobian = None;
        let failure = loop {
            if self.params.rho == 0.0 && norm_inf(r) <= pr.tolerance {
                break None;
            }
            if iterations >= pr.max_iterations {
                break Some(PlanFailure::NotConverged);
            }
            let j = match jacobian {
                Some(j) => j,
                None => match pr.jacobian(p, self.params.fd_step) {
                    Ok(j) => j,
                    Err(_) => break Some(PlanFailure::InfeasibleSurface),
                },
            };
            jacobian = Some(j);
            iterations += 1;
            let Some(d) = self.step(&pr, p, r, &j, pref, radius) else {
                break Some(PlanFailure::NotConverged);
            };
            if norm_inf(d) <= self.params.step_tolerance {
                // Stationary: the constrained minimum of the merit.
                break self.stationary_verdict(&pr, p, r);
            }
            let trial = snap_to_bounds(&pr, [p[0] + d[0], p[1] + d[1]]);
            let predicted_r =
                [r[0] + j[0][0] * d[0] + j[0][1] * d[1], r[1] + j[1][0] * d[0] + j[1][1] * d[1]];
            let predicted = m - self.merit(predicted_r, trial, pref);
            let actual = pr.residual(trial).ok().map(|rt| (rt, self.merit(rt, trial, pref)));
            match actual {
                Some((rt, mt)) if predicted > 0.0 && (m - mt) > 0.1 * predicted => {
                    if (m - mt) > 0.75 * predicted && norm_inf(d) > 0.9 * radius {
                        radius = (2.0 * radius).min(self.params.max_trust_radius);
                    }
                    p = trial;
                    r = rt;
                    m = mt;
                    jacobian = None;
                }
                _ if predicted <= 0.0 => break self.stationary_verdict(&pr, p, r),
                _ => {
                    radius *= 0.25;
                    if radius < self.params.step_tolerance {
                        break self.stationary_verdict(&pr, p, r);
                    }
                }
            }
        };
        Ok(pr.finish(&self.common, request.goal, p, iterations, failure))
    }
}

/// Clamp to the box and put coordinates within 1e-8 m of a bound on it:
/// Clarabel's interior-point answer stops just short of active constraints.
fn snap_to_bounds(pr: &Problem, p: [f64; 2]) -> [f64; 2] {
    let mut q = pr.clamp(p);
    for (v, b) in q.iter_mut().zip(pr.bounds.iter()) {
        for &edge in b {
            if (*v - edge).abs() < 1e-8 {
                *v = edge;
            }
        }
    }
    q
}

impl Qp {
    /// At a stationary point: converged if the residual is within tolerance
    /// (or ρ > 0 trades it off on purpose), unreachable if the box binds.
    fn stationary_verdict(&self, pr: &Problem, p: [f64; 2], r: [f64; 2]) -> Option<PlanFailure> {
        if norm_inf(r) <= pr.tolerance || self.params.rho > 0.0 {
            return None;
        }
        // Interior-point solutions approach an active bound only to ~1e-8 m.
        let e = 1e-6;
        let [bx, by] = pr.bounds;
        let on_boundary =
            p[0] <= bx[0] + e || p[0] >= bx[1] - e || p[1] <= by[0] + e || p[1] >= by[1] - e;
        Some(if on_boundary { PlanFailure::Unreachable } else { PlanFailure::NotConverged })
    }
}
