//! The step-to-step map of the CTVR walk on the PIP alone (paper §III.1,
//! BRIEF §2 item 6), used by `pointfoot pipwalk` and by the t′ stability
//! analysis.
//!
//! One step runs from a foot switch to the next: the CoM evolves with the
//! stance foot for `plan_fraction · step_time`, the planner runs with
//! `time_to_switch` = the rest of the step, the CoM evolves to the switch, and
//! the feet swap instantly (the planning model).
//!
//! On flat ground the map, in coordinates relative to the stance foot, is
//! linear with eigenvalues {μx, μy, 0, 0}, where per axis
//!
//! ```text
//! μ = cosh ωT − sinh ωT / tanh ωt′ = −sinh(ω(T − t′)) / sinh(ωt′)
//! ```
//!
//! (derivation: the planner resets x − p1 = −ẋs/(ω tanh ωt′); the LIPM then
//! runs for T). |μ| < 1 ⇔ t′ > T/2: smaller t′ makes steps grow until the
//! limits, larger t′ makes the velocity at the switch (and so the steps) decay,
//! the feet converge, exactly the two regimes paper §III.1 describes.

use nalgebra::Matrix4;

use crate::pip::{self, PipError, PipState};
use crate::planner::{FootstepPlan, FootstepPlanner, PlanError, PlanRequest, Side};
use crate::surface::HeightSurface;

/// Timing of the PIP-only walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkTiming {
    /// Time from one foot switch to the next (s).
    pub step_time: f64,
    /// Fraction of the step after which the planner runs (paper: 60-70 % of the lift).
    pub plan_fraction: f64,
    /// RK4 step of the simulation (s).
    pub dt: f64,
}

/// Why a walk step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WalkError {
    #[error("planner failed: {0}")]
    Plan(#[from] PlanError),
    #[error("PIP: {0}")]
    Pip(#[from] PipError),
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The plan made during the step.
    pub plan: FootstepPlan,
    /// CoM state at the end of the step (the actual switch).
    pub switch_state: PipState,
    /// Wall time of the planner call alone (s).
    pub plan_seconds: f64,
}

/// One step of the walk from the CoM state `start` right after a switch onto
/// `stance`; `observe(t, state, stance)` sees every integration step. The new
/// stance foot is `plan.footstep` (plus any noise the caller adds).
pub fn walk_step(
    planner: &dyn FootstepPlanner,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
    stance: [f64; 3],
    start: PipState,
    swing_side: Side,
    goal: Option<[f64; 2]>,
    timing: &WalkTiming,
    t0: f64,
    mut observe: impl FnMut(f64, &PipState),
) -> Result<StepOutcome, WalkError> {
    let t_plan = timing.plan_fraction * timing.step_time;
    let at_plan =
        pip::integrate_observed(surface, &stance, &start, t0, t_plan, timing.dt, &mut observe)?;
    let request = PlanRequest {
        state: at_plan,
        stance,
        time_to_switch: timing.step_time - t_plan,
        t_reversal: None,
        swing_side,
        limits: None,
        goal,
        heading: 0.0,
    };
    let clock = std::time::Instant::now();
    let plan = planner.plan(&request, surface, terrain)?;
    let plan_seconds = clock.elapsed().as_secs_f64();
    let end = pip::integrate_observed(
        surface,
        &stance,
        &at_plan,
        t0 + t_plan,
        timing.step_time - t_plan,
        timing.dt,
        &mut observe,
    )?;
    Ok(StepOutcome { plan, switch_state: end, plan_seconds })
}

/// Per-axis eigenvalue of the flat-ground step-to-step map (module docs).
pub fn lipm_step_eigenvalue(omega: f64, step_time: f64, t_reversal: f64) -> f64 {
    -(omega * (step_time - t_reversal)).sinh() / (omega * t_reversal).sinh()
}

/// The linearized step-to-step map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMap {
    /// ∂z_{k+1}/∂z_k with z = (x − px, ẋ, y − py, ẏ) at a switch.
    pub jacobian: Matrix4<f64>,
    /// Its eigenvalues as (re, im).
    pub eigenvalues: [(f64, f64); 4],
}

/// Jacobian of the step-to-step map at a switch, in coordinates relative to
/// the stance foot z = (x − px, ẋ, y − py, ẏ), by central differences, and its
/// eigenvalues (re, im). The planner must not be clamping at this state.
pub fn step_map_linearization(
    planner: &dyn FootstepPlanner,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
    stance: [f64; 3],
    relative: [f64; 4],
    swing_side: Side,
    timing: &WalkTiming,
) -> Result<StepMap, WalkError> {
    let map = |z: [f64; 4]| -> Result<[f64; 4], WalkError> {
        let start = PipState::new(stance[0] + z[0], z[1], stance[1] + z[2], z[3]);
        let out = walk_step(
            planner,
            surface,
            terrain,
            stance,
            start,
            swing_side,
            None,
            timing,
            0.0,
            |_, _| {},
        )?;
        let f = out.plan.footstep;
        let s = out.switch_state;
        Ok([s.x - f[0], s.xd, s.y - f[1], s.yd])
    };
    let h = 1e-6;
    let mut jac = Matrix4::zeros();
    for c in 0..4 {
        let mut zp = relative;
        let mut zm = relative;
        zp[c] += h;
        zm[c] -= h;
        let (fp, fm) = (map(zp)?, map(zm)?);
        for r in 0..4 {
            jac[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    let ev = jac.complex_eigenvalues();
    let mut out = [(0.0, 0.0); 4];
    for (i, e) in ev.iter().enumerate() {
        out[i] = (e.re, e.im);
    }
    Ok(StepMap { jacobian: jac, eigenvalues: out })
}
