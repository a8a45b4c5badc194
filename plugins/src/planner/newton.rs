//! `newton`: coupled 2×2 Newton on F(p1) = [ẋ(t′x), ẏ(t′y)] with a
//! central-difference Jacobian and a backtracking line search (BRIEF §2
//! step 3, paper §III "Newton's method search with numerical derivative
//! approximations"). While the iteration contracts fast the Jacobian is kept
//! for the next step (`reuse_jacobian`, a chord step: one integration instead
//! of five); `reuse_jacobian = false` is plain Newton. The root is sought unconstrained and then clamped to the
//! reachable box ("the planner chooses the closest reachable step").

use serde::{Deserialize, Serialize};

use super::{
    CommonParams, FootstepPlan, FootstepPlanner, PlanError, PlanFailure, PlanRequest,
    PlannerPlugin, Problem, norm_inf,
};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};
use crate::surface::HeightSurface;

/// Newton-specific parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonParams {
    /// Central-difference step of the Jacobian (m).
    pub fd_step: f64,
    /// Largest Newton step per iteration, ∞-norm (m): damps wild first steps.
    pub max_step: f64,
    /// Halvings of the step before the line search gives up.
    pub max_backtracks: u32,
    /// Keep the Jacobian for the next iteration after a full step that cut
    /// |F| at least tenfold (a chord step costs one integration instead of
    /// five); a fresh one is taken as soon as a reused one fails to descend.
    pub reuse_jacobian: bool,
}

impl Default for NewtonParams {
    fn default() -> Self {
        Self { fd_step: 1e-6, max_step: 0.5, max_backtracks: 20, reuse_jacobian: true }
    }
}

impl PluginParams for NewtonParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("fd_step", ParamKind::Number, "central-difference step of the Jacobian (m)")
            .positive_range(0.0, 0.01),
        ParamSpec::new("max_step", ParamKind::Number, "largest Newton step per iteration (m)")
            .positive_range(0.0, 10.0),
        ParamSpec::new("max_backtracks", ParamKind::Integer, "line-search halvings")
            .range(0.0, 60.0),
        ParamSpec::new(
            "reuse_jacobian",
            ParamKind::Bool,
            "keep the Jacobian after a full step that cut |F| tenfold (chord step); refresh when it stops descending",
        ),
    ];
}

/// Coupled Newton planner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Newton {
    pub common: CommonParams,
    pub params: NewtonParams,
}

impl PlannerPlugin for Newton {
    const NAME: &'static str = "newton";
    const SUMMARY: &'static str = "coupled 2x2 Newton, central-difference Jacobian, backtracking line search; clamps to the limits";
    type Own = NewtonParams;
    fn from_params(common: CommonParams, params: NewtonParams) -> Result<Self, PluginError> {
        Ok(Self { common, params })
    }
}

/// Result of the unconstrained root search.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Root {
    pub p: [f64; 2],
    /// F(p), when it was evaluated.
    pub residual: Option<[f64; 2]>,
    pub iterations: u32,
    pub failure: Option<PlanFailure>,
}

/// F at the start, or at the nearest reachable point when the start is
/// infeasible (then `p` moves there); the failed [`Root`] when neither works.
fn start_residual(pr: &Problem, p: &mut [f64; 2]) -> Result<[f64; 2], Root> {
    if let Ok(r) = pr.residual(*p) {
        return Ok(r);
    }
    *p = pr.clamp(*p);
    pr.residual(*p).map_err(|_| Root {
        p: *p,
        residual: None,
        iterations: 0,
        failure: Some(PlanFailure::InfeasibleSurface),
    })
}

/// Damped Newton from `p`.
pub(crate) fn newton_root(pr: &Problem, start: [f64; 2], params: &NewtonParams) -> Root {
    let mut p = start;
    // F and the Jacobian at the start in one batch (the Jacobian goes unused
    // when the start already solves F). If anything in it is infeasible, the
    // scalar path below decides what to do, as without the batch.
    let (mut r, mut first_jacobian) = match pr.residual_and_jacobian(p, params.fd_step) {
        Ok((r, j)) => (r, Some(j)),
        Err(_) => match start_residual(pr, &mut p) {
            Ok(r) => (r, None),
            Err(root) => return root,
        },
    };
    let mut iterations = 0;
    let mut reuse: Option<[[f64; 2]; 2]> = None;
    loop {
        if norm_inf(r) <= pr.tolerance {
            return Root { p, residual: Some(r), iterations, failure: None };
        }
        if iterations >= pr.max_iterations {
            return Root {
                p,
                residual: Some(r),
                iterations,
                failure: Some(PlanFailure::NotConverged),
            };
        }
        let fresh = reuse.is_none();
        let j = match reuse.take().or(first_jacobian.take()) {
            Some(j) => j,
            None => match pr.jacobian(p, params.fd_step) {
                Ok(j) => j,
                Err(_) => {
                    return Root {
                        p,
                        residual: Some(r),
                        iterations,
                        failure: Some(PlanFailure::InfeasibleSurface),
                    };
                }
            },
        };
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det.is_nan() || det.abs() <= 1e-14 {
            return Root {
                p,
                residual: Some(r),
                iterations,
                failure: Some(PlanFailure::NotConverged),
            };
        }
        let mut d =
            [-(j[1][1] * r[0] - j[0][1] * r[1]) / det, -(-j[1][0] * r[0] + j[0][0] * r[1]) / det];
        let big = norm_inf(d);
        if big > params.max_step {
            d = [d[0] * params.max_step / big, d[1] * params.max_step / big];
        }
        iterations += 1;
        let norm = r[0].hypot(r[1]);
        let mut alpha = 1.0;
        let mut accepted = None;
        for halvings in 0..=params.max_backtracks {
            let trial = [p[0] + alpha * d[0], p[1] + alpha * d[1]];
            if let Ok(rt) = pr.residual(trial)
                && rt[0].hypot(rt[1]) < (1.0 - 1e-4 * alpha) * norm
            {
                p = trial;
                r = rt;
                accepted = Some(halvings);
                break;
            }
            alpha *= 0.5;
        }
        match accepted {
            // A reused Jacobian that no longer gives descent: retry with a fresh one.
            None if !fresh => continue,
            None => {
                return Root {
                    p,
                    residual: Some(r),
                    iterations,
                    failure: Some(PlanFailure::NotConverged),
                };
            }
            // Keep the Jacobian while Newton contracts fast (a full step cut |F| tenfold).
            Some(0) if params.reuse_jacobian && r[0].hypot(r[1]) <= 0.1 * norm => reuse = Some(j),
            Some(_) => {}
        }
    }
}

impl FootstepPlanner for Newton {
    fn name(&self) -> &'static str {
        "newton"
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
        let root = newton_root(&pr, pr.lipm_guess(), &self.params);
        Ok(pr.finish_known(
            &self.common,
            request.goal,
            root.p,
            root.residual,
            root.iterations,
            root.failure,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pip::PipState;
    use crate::planner::Side;
    use crate::surface::{Flat, Platform};

    /// Chord steps change the cost, not the answer: the root matches plain
    /// Newton within 1e-8 m on the C¹ platform (both stop at |F| ≤ 1e-8 m/s,
    /// and |∂F/∂p| ≈ 2.5 /s, so their answers may differ by ~4e-9 m).
    #[test]
    fn jacobian_reuse_finds_the_same_root() {
        let surface = Platform::new(0.85, 0.07, [1.0, 0.0], 0.0, 0.3, 0.6).unwrap();
        let ground = Flat { z0: 0.0 };
        let req = PlanRequest {
            state: PipState::new(0.02, 0.35, -0.04, 0.18),
            stance: [0.0, -0.1, 0.0],
            time_to_switch: 0.12,
            t_reversal: Some([0.2, 0.17]),
            swing_side: Side::Left,
            limits: None,
            goal: None,
            heading: 0.0,
        };
        let chord = Newton::default();
        let plain = Newton {
            params: NewtonParams { reuse_jacobian: false, ..NewtonParams::default() },
            ..chord
        };
        let a = chord.plan(&req, &surface, &ground).unwrap();
        let b = plain.plan(&req, &surface, &ground).unwrap();
        assert!(a.converged && b.converged);
        assert!(
            (a.footstep[0] - b.footstep[0]).abs() < 1e-8
                && (a.footstep[1] - b.footstep[1]).abs() < 1e-8
        );
    }
}
