//! `bisection`: two separate 1-D searches (BRIEF §2 step 3, the earlier
//! paper's method): x with p1y held at the LIPM guess, then y with the found
//! p1x. Exact on flat and planar surfaces where x and y decouple; biased on
//! coupled surfaces (paper §V), which is what experiment (c) measures.

use super::{
    CommonParams, FootstepPlan, FootstepPlanner, NoParams, PlanError, PlanFailure, PlanRequest,
    PlannerPlugin, Problem,
};
use crate::error::PluginError;
use crate::surface::HeightSurface;

/// Decoupled bisection.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bisection {
    pub common: CommonParams,
}

impl PlannerPlugin for Bisection {
    const NAME: &'static str = "bisection";
    const SUMMARY: &'static str =
        "two separate 1-D bisections (x, then y); exact only where x and y decouple";
    type Own = NoParams;
    fn from_params(common: CommonParams, _own: NoParams) -> Result<Self, PluginError> {
        Ok(Self { common })
    }
}

/// Outcome of one 1-D search.
struct Search {
    at: f64,
    evaluations: u32,
    failure: Option<PlanFailure>,
}

/// Bisection for g(u) = 0 on [lo, hi]; an infeasible g counts as no answer.
/// Without a sign change the endpoint with the smaller |g| is returned
/// (closest reachable step, paper §III).
fn bisect(
    mut g: impl FnMut(f64) -> Option<f64>,
    lo: f64,
    hi: f64,
    tol: f64,
    max_iter: u32,
) -> Search {
    let mut evaluations = 2;
    let (ga, gb) = (g(lo), g(hi));
    let (Some(mut ga), Some(gb)) = (ga, gb) else {
        // An endpoint is infeasible: fall back to the feasible one, or to the middle.
        let at = match (ga, gb) {
            (Some(_), None) => lo,
            (None, Some(_)) => hi,
            _ => 0.5 * (lo + hi),
        };
        return Search { at, evaluations, failure: Some(PlanFailure::InfeasibleSurface) };
    };
    if ga.abs() <= tol {
        return Search { at: lo, evaluations, failure: None };
    }
    if gb.abs() <= tol {
        return Search { at: hi, evaluations, failure: None };
    }
    if ga.signum() == gb.signum() {
        let at = if ga.abs() < gb.abs() { lo } else { hi };
        return Search { at, evaluations, failure: Some(PlanFailure::Unreachable) };
    }
    let (mut a, mut b) = (lo, hi);
    while evaluations < max_iter + 2 {
        let m = 0.5 * (a + b);
        evaluations += 1;
        let Some(gm) = g(m) else {
            return Search { at: m, evaluations, failure: Some(PlanFailure::InfeasibleSurface) };
        };
        if gm.abs() <= tol || (b - a) <= 1e-13 {
            return Search { at: m, evaluations, failure: None };
        }
        if gm.signum() == ga.signum() {
            a = m;
            ga = gm;
        } else {
            b = m;
        }
    }
    Search { at: 0.5 * (a + b), evaluations, failure: Some(PlanFailure::NotConverged) }
}

impl FootstepPlanner for Bisection {
    fn name(&self) -> &'static str {
        "bisection"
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
        let guess = pr.clamp(pr.lipm_guess());
        let [bx, by] = pr.bounds;
        let sx = bisect(
            |u| pr.residual([u, guess[1]]).ok().map(|r| r[0]),
            bx[0],
            bx[1],
            pr.tolerance,
            pr.max_iterations,
        );
        let sy = bisect(
            |u| pr.residual([sx.at, u]).ok().map(|r| r[1]),
            by[0],
            by[1],
            pr.tolerance,
            pr.max_iterations,
        );
        let root = [sx.at, sy.at];
        let mut failure = sx.failure.or(sy.failure);
        // Each 1-D search met its own tolerance; on a coupled surface the pair
        // need not meet it jointly. Say so rather than claim convergence.
        if failure.is_none()
            && pr.residual(root).map_or(true, |r| super::norm_inf(r) > pr.tolerance)
        {
            failure = Some(PlanFailure::NotConverged);
        }
        Ok(pr.finish(&self.common, request.goal, root, sx.evaluations + sy.evaluations, failure))
    }
}
