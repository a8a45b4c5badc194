//! `lipm`: the analytic LIPM planner (BRIEF §2 step 3), flat ground only.
//!
//! Switching state from the cosh/sinh closed form with ω0 = √(g/(z0 − p0z));
//! footstep px = xs + ẋs/(ω tanh ωt′) per axis with ω = √(g/(z0 − terrain)).
//! It is the oracle the numerical planners are tested against and refuses
//! any non-flat CoM surface or terrain.

use super::{
    CommonParams, FootstepPlan, FootstepPlanner, NoParams, PlanError, PlanFailure, PlanRequest,
    PlannerPlugin, Problem,
};
use crate::error::PluginError;
use crate::pip::{GRAVITY, PipError, PipState};
use crate::surface::{Flat, HeightSurface};

/// The closed-form planner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Lipm {
    pub common: CommonParams,
}

impl PlannerPlugin for Lipm {
    const NAME: &'static str = "lipm";
    const SUMMARY: &'static str =
        "closed-form LIPM velocity-reversal footstep; flat surface and terrain only";
    type Own = NoParams;
    fn from_params(common: CommonParams, _own: NoParams) -> Result<Self, PluginError> {
        Ok(Self { common })
    }
}

/// One axis of the LIPM closed form: (position, velocity) after `t`.
#[inline]
fn lipm_axis(x0: f64, v0: f64, p: f64, w: f64, t: f64) -> (f64, f64) {
    let (c, s) = ((w * t).cosh(), (w * t).sinh());
    (p + (x0 - p) * c + v0 / w * s, w * (x0 - p) * s + v0 * c)
}

/// The LIPM over the point `foot` (x, y) at frequency `w` = √(g/h): the
/// state after `t` from `s`.
pub fn lipm_propagate(s: &PipState, foot: [f64; 2], w: f64, t: f64) -> PipState {
    let (x, xd) = lipm_axis(s.x, s.xd, foot[0], w, t);
    let (y, yd) = lipm_axis(s.y, s.yd, foot[1], w, t);
    PipState::new(x, xd, y, yd)
}

impl FootstepPlanner for Lipm {
    fn name(&self) -> &'static str {
        "lipm"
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
        request.validate()?;
        let z0 = surface
            .flat_height()
            .ok_or(PlanError::NonFlatSurface { planner: "lipm", which: "CoM height surface" })?;
        let ground = terrain
            .flat_height()
            .ok_or(PlanError::NonFlatSurface { planner: "lipm", which: "terrain" })?;
        let s = request.state;
        let p0 = request.stance;
        let dz0 = z0 - p0[2];
        if dz0.is_nan() || dz0 <= crate::pip::MIN_DENOMINATOR {
            return Err(PlanError::Switching(PipError::Infeasible { time: 0.0, denominator: dz0 }));
        }
        let w0 = (GRAVITY / dz0).sqrt();
        let t = request.time_to_switch;
        let (xs, xds) = lipm_axis(s.x, s.xd, p0[0], w0, t);
        let (ys, yds) = lipm_axis(s.y, s.yd, p0[1], w0, t);
        let switch_state = PipState::new(xs, xds, ys, yds);
        let problem =
            Problem::from_switch_state(&self.common, request, switch_state, surface, terrain);
        let dz1 = z0 - ground;
        let [tx, ty] = problem.t_reversal;
        let plan = if dz1 > crate::pip::MIN_DENOMINATOR {
            let w = (GRAVITY / dz1).sqrt();
            let root = [xs + xds / (w * (w * tx).tanh()), ys + yds / (w * (w * ty).tanh())];
            // The closed-form residual: this planner is the oracle, no RK4 here.
            problem.finish_with(&self.common, request.goal, root, 0, None, |p| {
                Ok([lipm_axis(xs, xds, p[0], w, tx).1, lipm_axis(ys, yds, p[1], w, ty).1])
            })
        } else {
            problem.finish(
                &self.common,
                request.goal,
                [xs, ys],
                0,
                Some(PlanFailure::InfeasibleSurface),
            )
        };
        Ok(plan)
    }
}

/// The fallback when a planner is late or fails (BRIEF §3: the plan must be
/// there before the lift ends): the LIPM closed form on the flat surface at
/// the CoM's current height and flat ground at the stance foot, with
/// `common`'s limits and t′. Allocation-free, so the real-time loop may call
/// it at the end of a lift.
pub fn lipm_fallback(
    request: &PlanRequest,
    surface: &dyn HeightSurface,
    common: &CommonParams,
) -> Result<FootstepPlan, PlanError> {
    let lipm = Lipm { common: *common };
    let com_surface = Flat { z0: surface.height(request.state.x, request.state.y) };
    let ground = Flat { z0: request.stance[2] };
    lipm.plan(request, &com_surface, &ground)
}
