//! Footstep planners: the constant-time-to-velocity-reversal (CTVR) search of
//! BRIEF §2 and paper §III, one plugin per solver.
//!
//! All planners share [`CommonParams`] and the [`Problem`] built from a
//! request: switching-state prediction, the reversal residual
//! F(p1) = [ẋ(t′x; p1), ẏ(t′y; p1)], the reachable box (kinematic limits and
//! no-overlap, BRIEF §2 item 4), and the goal bias (item 5). They differ only
//! in how they find the root of F.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::PluginError;
use crate::params::{
    ParamKind, ParamSpec, PluginParams, as_object, parse_subset, reject_unknown, schema_of,
};
use crate::pip::{self, PipError, PipState};
use crate::registry::{PluginEntry, Registry};
use crate::surface::{HeightSurface, LANES};

mod bisection;
mod lipm;
mod newton;
mod qp;

pub use bisection::Bisection;
pub use lipm::{Lipm, lipm_fallback, lipm_propagate};
pub use newton::{Newton, NewtonParams};
pub use qp::{Qp, QpParams};

/// The foot about to land.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// +1 when the swing foot lands on the +y side of the stance foot.
    pub fn lateral_sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
    /// The other foot.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// Kinematic limits relative to the stance foot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepLimits {
    /// [min, max] of p1x − p0x (m).
    pub step_x: [f64; 2],
    /// [min, max] of the lateral distance from the stance foot towards the swing side (m).
    pub step_y: [f64; 2],
}

/// One planning problem (BRIEF §2 "Inputs at planning time").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRequest {
    /// The CoM now.
    pub state: PipState,
    /// The stance foot now.
    pub stance: [f64; 3],
    /// Seconds until the nominal foot switch.
    pub time_to_switch: f64,
    /// [t′x, t′y] after the switch; the planner's defaults when `None`.
    pub t_reversal: Option<[f64; 2]>,
    /// The foot about to land.
    pub swing_side: Side,
    /// Kinematic limits; the planner's defaults when `None`.
    pub limits: Option<StepLimits>,
    /// Goal point for the bias of BRIEF §2 item 5.
    pub goal: Option<[f64; 2]>,
    /// Where the robot faces: the yaw (rad, world frame) of its sagittal
    /// axis. `t_reversal`, `limits` and the residuals are per axis of this
    /// frame (sagittal, lateral); [`plan_facing`] plans in it. Planners
    /// themselves see 0 (their x axis is the sagittal one).
    pub heading: f64,
}

/// A surface seen from a frame turned by `heading` about the vertical
/// through `origin`: (x, y) in that frame is `origin + R(heading)·(x, y)` in
/// the world; heights are the world's, gradients and Hessians turn with it.
#[derive(Debug, Clone, Copy)]
pub struct Turned<'a> {
    inner: &'a dyn HeightSurface,
    sin: f64,
    cos: f64,
    origin: [f64; 2],
}

impl<'a> Turned<'a> {
    pub fn new(inner: &'a dyn HeightSurface, heading: f64, origin: [f64; 2]) -> Self {
        let (sin, cos) = heading.sin_cos();
        Turned { inner, sin, cos, origin }
    }

    /// A point of the turned frame in the world.
    pub fn to_world(&self, x: f64, y: f64) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [self.origin[0] + c * x - s * y, self.origin[1] + s * x + c * y]
    }

    /// A world point in the turned frame.
    pub fn from_world(&self, x: f64, y: f64) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// A world vector (a velocity, an offset) in the turned frame, and back.
    pub fn vector_from_world(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
    }
    pub fn vector_to_world(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }
}

impl HeightSurface for Turned<'_> {
    fn eval(&self, x: f64, y: f64) -> crate::surface::SurfacePoint {
        let [wx, wy] = self.to_world(x, y);
        let p = self.inner.eval(wx, wy);
        let (s, c) = (self.sin, self.cos);
        crate::surface::SurfacePoint {
            h: p.h,
            hx: c * p.hx + s * p.hy,
            hy: -s * p.hx + c * p.hy,
            hxx: c * c * p.hxx + 2.0 * c * s * p.hxy + s * s * p.hyy,
            hxy: -c * s * p.hxx + (c * c - s * s) * p.hxy + c * s * p.hyy,
            hyy: s * s * p.hxx - 2.0 * c * s * p.hxy + c * c * p.hyy,
        }
    }

    fn flat_height(&self) -> Option<f64> {
        self.inner.flat_height()
    }
}

/// Plans `request` in the frame the robot faces (`request.heading`): the
/// state, stance, goal and surfaces turned about the stance foot so that x
/// is sagittal, `plan` called there (with heading 0), and the footstep,
/// the switch state and the goal offset turned back. Residuals stay per
/// axis of the heading frame. Heading 0 calls `plan` as it is. Every host
/// of a planner (the server's planning worker, its fallback, the state
/// machine's own fallback) plans through this.
pub fn plan_facing(
    request: &PlanRequest,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
    plan: impl FnOnce(
        &PlanRequest,
        &dyn HeightSurface,
        &dyn HeightSurface,
    ) -> Result<FootstepPlan, PlanError>,
) -> Result<FootstepPlan, PlanError> {
    if request.heading == 0.0 {
        return plan(request, surface, terrain);
    }
    if !request.heading.is_finite() {
        return Err(PlanError::InvalidRequest {
            field: "heading",
            reason: format!("{} is not a finite yaw", request.heading),
        });
    }
    let origin = [request.stance[0], request.stance[1]];
    let (s, t) = (
        Turned::new(surface, request.heading, origin),
        Turned::new(terrain, request.heading, origin),
    );
    let st = request.state;
    let [x, y] = s.from_world(st.x, st.y);
    let [xd, yd] = s.vector_from_world([st.xd, st.yd]);
    let local = PlanRequest {
        state: PipState::new(x, xd, y, yd),
        stance: [0.0, 0.0, request.stance[2]],
        goal: request.goal.map(|g| s.from_world(g[0], g[1])),
        heading: 0.0,
        ..*request
    };
    let mut out = plan(&local, &s, &t)?;
    let [fx, fy] = s.to_world(out.footstep[0], out.footstep[1]);
    out.footstep = [fx, fy, out.footstep[2]];
    let w = out.switch_state;
    let [x, y] = s.to_world(w.x, w.y);
    let [xd, yd] = s.vector_to_world([w.xd, w.yd]);
    out.switch_state = PipState::new(x, xd, y, yd);
    out.goal_offset = s.vector_to_world(out.goal_offset);
    Ok(out)
}

/// Why a planner's answer is not a converged reachable root. The plan still
/// carries the best step found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanFailure {
    /// The root lies outside the reachable region; the step returned is the
    /// reachable one the solver picked (clamped, or least reversal error for `qp`).
    Unreachable,
    /// The iteration limit was hit, or the Jacobian was singular.
    NotConverged,
    /// Candidate steps made the PIP infeasible (non-positive leg denominator).
    InfeasibleSurface,
}

/// A planner's answer (BRIEF §2 and issue 3 item 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FootstepPlan {
    /// [x, y, z], z from the terrain.
    pub footstep: [f64; 3],
    /// ◇: the predicted CoM state at the switch.
    pub switch_state: PipState,
    /// [ẋ(t′x), ẏ(t′y)] with the returned footstep (m/s).
    pub residual: [f64; 2],
    /// Solver iterations (Newton/Gauss-Newton updates, bisection evaluations).
    pub iterations: u32,
    /// The root was found within tolerance and is reachable.
    pub converged: bool,
    /// Why not, when not.
    pub failure: Option<PlanFailure>,
    /// Goal-bias offset added after the root search (zero without a goal).
    pub goal_offset: [f64; 2],
    /// [ẋ(t′x), ẏ(t′y)] at the solver's own answer before the goal offset and
    /// clamping: how well the search itself did (equals `residual` when
    /// neither applies).
    pub root_residual: [f64; 2],
}

/// A request no planner can answer at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A request field is out of range.
    #[error("request field `{field}`: {reason}")]
    InvalidRequest { field: &'static str, reason: String },
    /// The closed-form planner needs flat surfaces.
    #[error(
        "planner `{planner}` needs a flat {which}; use a numerical planner (bisection, newton, qp)"
    )]
    NonFlatSurface { planner: &'static str, which: &'static str },
    /// The switching state itself cannot be predicted (BRIEF §1: infeasible).
    #[error("cannot predict the switching state: {0}")]
    Switching(PipError),
}

/// The planner trait. Plugins are immutable after build and allocation-free
/// per call where practical (`qp` allocates inside Clarabel).
pub trait FootstepPlanner: Send + Sync + std::fmt::Debug {
    /// The registry name.
    fn name(&self) -> &'static str;
    /// The shared parameters (limits, t′, tolerances).
    fn common(&self) -> &CommonParams;
    /// Plan the next footstep. `surface` is the CoM height surface, `terrain`
    /// the ground height at footsteps.
    fn plan(
        &self,
        request: &PlanRequest,
        surface: &dyn HeightSurface,
        terrain: &dyn HeightSurface,
    ) -> Result<FootstepPlan, PlanError>;
}

/// Parameters every planner shares (issue 3 item 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommonParams {
    /// Default [t′x, t′y] (s) when a request gives none.
    pub t_reversal: [f64; 2],
    /// RK4 step (s).
    pub dt: f64,
    /// |residual| (m/s) at which the search stops.
    pub tolerance: f64,
    pub max_iterations: u32,
    /// Default kinematic limits when a request gives none.
    pub step_x: [f64; 2],
    pub step_y: [f64; 2],
    /// No-overlap: the least lateral distance to the stance foot towards the swing side.
    pub min_width: f64,
    /// κ of the goal bias (BRIEF §2 item 5), ≤ 0.
    pub goal_gain: f64,
    /// Saturation of the goal offset on [x, y] (m). Laterally a footstep
    /// biased towards the CoM's inside shortens the sway's margin before the
    /// CoM would cross the stance foot, which on a point-foot walk is a few
    /// centimetres: hence the smaller lateral default.
    pub goal_saturation: [f64; 2],
}

impl Default for CommonParams {
    fn default() -> Self {
        Self {
            t_reversal: [0.2, 0.2],
            dt: 0.005,
            tolerance: 1e-8,
            max_iterations: 50,
            step_x: [-1.0, 1.0],
            step_y: [0.0, 1.0],
            min_width: 0.0,
            goal_gain: -0.2,
            goal_saturation: [0.08, 0.02],
        }
    }
}

impl PluginParams for CommonParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("t_reversal", ParamKind::Pair, "default [t'x, t'y] after the switch (s)")
            .positive_range(0.0, 5.0),
        ParamSpec::new("dt", ParamKind::Number, "RK4 step (s)").positive_range(0.0, 0.05),
        ParamSpec::new("tolerance", ParamKind::Number, "residual velocity tolerance (m/s)")
            .positive_range(0.0, 1.0),
        ParamSpec::new("max_iterations", ParamKind::Integer, "iteration limit").range(1.0, 10000.0),
        ParamSpec::new("step_x", ParamKind::Pair, "default [min, max] of p1x - p0x (m)")
            .range(-10.0, 10.0),
        ParamSpec::new(
            "step_y",
            ParamKind::Pair,
            "default [min, max] lateral distance towards the swing side (m)",
        )
        .range(-10.0, 10.0),
        ParamSpec::new(
            "min_width",
            ParamKind::Number,
            "no-overlap: least lateral distance towards the swing side (m)",
        )
        .range(0.0, 10.0),
        ParamSpec::new("goal_gain", ParamKind::Number, "goal bias gain kappa (<= 0)")
            .range(-10.0, 0.0),
        ParamSpec::new(
            "goal_saturation",
            ParamKind::Pair,
            "saturation of the goal offset on [x, y] (m)",
        )
        .range(0.0, 10.0),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        check_limits(plugin, "step_x", self.step_x)?;
        check_limits(plugin, "step_y", self.step_y)?;
        if self.min_width > self.step_y[1] {
            return Err(PluginError::invalid(
                plugin,
                "min_width",
                format!("{} exceeds step_y max {}", self.min_width, self.step_y[1]),
            ));
        }
        Ok(())
    }
}

fn check_limits(plugin: &'static str, field: &'static str, v: [f64; 2]) -> Result<(), PluginError> {
    if v[0] > v[1] {
        return Err(PluginError::invalid(
            plugin,
            field,
            format!("min {} exceeds max {}", v[0], v[1]),
        ));
    }
    Ok(())
}

/// The prepared CTVR problem: switching state, horizon, reachable box.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    pub surface: &'a dyn HeightSurface,
    pub terrain: &'a dyn HeightSurface,
    pub switch_state: PipState,
    pub stance: [f64; 3],
    pub t_reversal: [f64; 2],
    pub dt: f64,
    /// Reachable box in world coordinates: [[xmin, xmax], [ymin, ymax]].
    pub bounds: [[f64; 2]; 2],
    pub tolerance: f64,
    pub max_iterations: u32,
}

/// Largest |coordinate| of a request's CoM, stance foot and goal, m: beyond
/// it a request is a unit error, not a place a robot walks to.
pub const MAX_REQUEST_POSITION: f64 = 1e4;
/// Largest |CoM velocity| of a request, m/s: a biped that fast has fallen.
pub const MAX_REQUEST_SPEED: f64 = 10.0;
/// Largest |bound| of a request's kinematic limits, m (as the planners' own `step_x`, `step_y`).
pub const MAX_REQUEST_STEP: f64 = 10.0;

fn finite(field: &'static str, v: f64) -> Result<(), PlanError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(PlanError::InvalidRequest { field, reason: format!("must be finite, got {v}") })
    }
}

/// Finite and within ±`bound` (`unit` names it in the error).
fn within(field: &'static str, v: f64, bound: f64, unit: &str) -> Result<(), PlanError> {
    finite(field, v)?;
    if v.abs() > bound {
        return Err(PlanError::InvalidRequest {
            field,
            reason: format!("{v} is outside ±{bound} {unit}"),
        });
    }
    Ok(())
}

impl PlanRequest {
    /// Check ranges that serde cannot (finite numbers, positive times, ordered limits).
    pub fn validate(&self) -> Result<(), PlanError> {
        for (f, v) in [
            ("state.x", self.state.x),
            ("state.y", self.state.y),
            ("stance[0]", self.stance[0]),
            ("stance[1]", self.stance[1]),
            ("stance[2]", self.stance[2]),
        ] {
            within(f, v, MAX_REQUEST_POSITION, "m")?;
        }
        for (f, v) in [("state.xd", self.state.xd), ("state.yd", self.state.yd)] {
            within(f, v, MAX_REQUEST_SPEED, "m/s")?;
        }
        if !(0.0..=10.0).contains(&self.time_to_switch) {
            return Err(PlanError::InvalidRequest {
                field: "time_to_switch",
                reason: format!("{} is outside [0, 10] s", self.time_to_switch),
            });
        }
        if let Some(t) = self.t_reversal {
            for (f, v) in [("t_reversal[0]", t[0]), ("t_reversal[1]", t[1])] {
                if !(v > 0.0 && v <= 5.0) {
                    return Err(PlanError::InvalidRequest {
                        field: f,
                        reason: format!("{v} is outside (0, 5] s"),
                    });
                }
            }
        }
        if let Some(l) = self.limits {
            for (f, v) in [("limits.step_x", l.step_x), ("limits.step_y", l.step_y)] {
                within(f, v[0], MAX_REQUEST_STEP, "m")?;
                within(f, v[1], MAX_REQUEST_STEP, "m")?;
                if v[0] > v[1] {
                    return Err(PlanError::InvalidRequest {
                        field: f,
                        reason: format!("min {} exceeds max {}", v[0], v[1]),
                    });
                }
            }
        }
        if let Some(g) = self.goal {
            within("goal[0]", g[0], MAX_REQUEST_POSITION, "m")?;
            within("goal[1]", g[1], MAX_REQUEST_POSITION, "m")?;
        }
        Ok(())
    }
}

impl<'a> Problem<'a> {
    /// Validate the request and predict the switching state (BRIEF §2 step 1).
    pub fn new(
        common: &CommonParams,
        request: &PlanRequest,
        surface: &'a dyn HeightSurface,
        terrain: &'a dyn HeightSurface,
    ) -> Result<Self, PlanError> {
        request.validate()?;
        let switch_state = pip::switching_state(
            surface,
            &request.stance,
            &request.state,
            request.time_to_switch,
            common.dt,
        )
        .map_err(PlanError::Switching)?;
        Ok(Self::from_switch_state(common, request, switch_state, surface, terrain))
    }

    /// A problem whose switching state is already known.
    pub fn from_switch_state(
        common: &CommonParams,
        request: &PlanRequest,
        switch_state: PipState,
        surface: &'a dyn HeightSurface,
        terrain: &'a dyn HeightSurface,
    ) -> Self {
        let limits =
            request.limits.unwrap_or(StepLimits { step_x: common.step_x, step_y: common.step_y });
        let sign = request.swing_side.lateral_sign();
        let lat_lo = limits.step_y[0].max(common.min_width);
        let lat_hi = limits.step_y[1].max(lat_lo);
        let (p0x, p0y) = (request.stance[0], request.stance[1]);
        let ys = [p0y + sign * lat_lo, p0y + sign * lat_hi];
        Self {
            surface,
            terrain,
            switch_state,
            stance: request.stance,
            t_reversal: request.t_reversal.unwrap_or(common.t_reversal),
            dt: common.dt,
            bounds: [
                [p0x + limits.step_x[0], p0x + limits.step_x[1]],
                [ys[0].min(ys[1]), ys[0].max(ys[1])],
            ],
            tolerance: common.tolerance,
            max_iterations: common.max_iterations,
        }
    }

    /// The 3-D foot at horizontal position `p`, z from the terrain.
    #[inline]
    pub fn foot(&self, p: [f64; 2]) -> [f64; 3] {
        [p[0], p[1], self.terrain.height(p[0], p[1])]
    }

    /// F(p) = [ẋ(t′x), ẏ(t′y)] after the switch with stance at `p`.
    #[inline]
    pub fn residual(&self, p: [f64; 2]) -> Result<[f64; 2], PipError> {
        pip::reversal_velocities(
            self.surface,
            &self.foot(p),
            &self.switch_state,
            self.t_reversal,
            self.dt,
        )
    }

    /// F at `M ≤ LANES` points, integrated together in lockstep
    /// ([`pip::reversal_velocities_batch`]); each result is bit for bit what
    /// [`Problem::residual`] gives for its point. Unused lanes repeat the
    /// first point. Fails if any point is infeasible.
    #[inline]
    pub fn residuals<const M: usize>(
        &self,
        points: [[f64; 2]; M],
    ) -> Result<[[f64; 2]; M], PipError> {
        const { assert!(M >= 1 && M <= LANES) };
        let mut feet = [self.foot(points[0]); LANES];
        for i in 1..M {
            feet[i] = self.foot(points[i]);
        }
        let out = pip::reversal_velocities_batch(
            self.surface,
            &feet,
            &self.switch_state,
            self.t_reversal,
            self.dt,
        )?;
        Ok(std::array::from_fn(|i| out[i]))
    }

    /// Central-difference Jacobian of F at `p`, step `h` (m), from the four
    /// perturbed trajectories integrated together ([`Problem::residuals`]).
    #[inline]
    pub fn jacobian(&self, p: [f64; 2], h: f64) -> Result<[[f64; 2]; 2], PipError> {
        let [fxp, fxm, fyp, fym] = self.residuals(Self::stencil(p, h))?;
        Ok(Self::central_difference(h, fxp, fxm, fyp, fym))
    }

    /// F(p) and the Jacobian at `p` in one lockstep batch of five
    /// trajectories: the same values as [`Problem::residual`] and
    /// [`Problem::jacobian`], for the latency of about one.
    #[inline]
    pub fn residual_and_jacobian(
        &self,
        p: [f64; 2],
        h: f64,
    ) -> Result<([f64; 2], [[f64; 2]; 2]), PipError> {
        let [xp, xm, yp, ym] = Self::stencil(p, h);
        let [r, fxp, fxm, fyp, fym] = self.residuals([p, xp, xm, yp, ym])?;
        Ok((r, Self::central_difference(h, fxp, fxm, fyp, fym)))
    }

    #[inline(always)]
    fn stencil(p: [f64; 2], h: f64) -> [[f64; 2]; 4] {
        [[p[0] + h, p[1]], [p[0] - h, p[1]], [p[0], p[1] + h], [p[0], p[1] - h]]
    }

    #[inline(always)]
    fn central_difference(
        h: f64,
        fxp: [f64; 2],
        fxm: [f64; 2],
        fyp: [f64; 2],
        fym: [f64; 2],
    ) -> [[f64; 2]; 2] {
        let s = 0.5 / h;
        [
            [(fxp[0] - fxm[0]) * s, (fyp[0] - fym[0]) * s],
            [(fxp[1] - fxm[1]) * s, (fyp[1] - fym[1]) * s],
        ]
    }

    /// The nearest point of the reachable box (the "closest reachable step" of paper §III).
    #[inline]
    pub fn clamp(&self, p: [f64; 2]) -> [f64; 2] {
        [
            p[0].clamp(self.bounds[0][0], self.bounds[0][1]),
            p[1].clamp(self.bounds[1][0], self.bounds[1][1]),
        ]
    }

    /// Whether `p` is reachable (with a 1e-12 m allowance for rounding).
    #[inline]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let e = 1e-12;
        p[0] >= self.bounds[0][0] - e
            && p[0] <= self.bounds[0][1] + e
            && p[1] >= self.bounds[1][0] - e
            && p[1] <= self.bounds[1][1] + e
    }

    /// The LIPM root with the height above the guessed foot, as a fixed-point
    /// iteration so ω uses h(p) − terrain(p) at the guess. On a plane with
    /// flat or parallel terrain this is the PIP's root up to RK4 error
    /// (λ = g / (h(p) − pz) is constant for a fixed foot there).
    pub fn lipm_guess(&self) -> [f64; 2] {
        let s = &self.switch_state;
        let mut p = [s.x, s.y];
        for _ in 0..12 {
            let dz = self.surface.height(p[0], p[1]) - self.terrain.height(p[0], p[1]);
            if dz.is_nan() || dz <= pip::MIN_DENOMINATOR {
                return [s.x, s.y];
            }
            let w = (pip::GRAVITY / dz).sqrt();
            let next = [
                s.x + s.xd / (w * (w * self.t_reversal[0]).tanh()),
                s.y + s.yd / (w * (w * self.t_reversal[1]).tanh()),
            ];
            if !(next[0].is_finite() && next[1].is_finite()) {
                break;
            }
            let change = norm_inf([next[0] - p[0], next[1] - p[1]]);
            p = next;
            if change < 1e-13 {
                break;
            }
        }
        p
    }

    /// Apply the goal bias (BRIEF §2 item 5), clamp, evaluate the residual and
    /// assemble the plan. `root_ok` says whether the search converged to a
    /// root inside the box; `failure` is the solver's own verdict.
    pub fn finish(
        &self,
        common: &CommonParams,
        goal: Option<[f64; 2]>,
        root: [f64; 2],
        iterations: u32,
        failure: Option<PlanFailure>,
    ) -> FootstepPlan {
        self.finish_with(common, goal, root, iterations, failure, |p| self.residual(p))
    }

    /// [`Problem::finish`] when the solver already knows F at `root`
    /// (`known`): that value is reused instead of integrating again, which
    /// gives the same plan (F is a deterministic function of the foot).
    pub fn finish_known(
        &self,
        common: &CommonParams,
        goal: Option<[f64; 2]>,
        root: [f64; 2],
        known: Option<[f64; 2]>,
        iterations: u32,
        failure: Option<PlanFailure>,
    ) -> FootstepPlan {
        self.finish_with(common, goal, root, iterations, failure, |p| match known {
            Some(r) if p[0] == root[0] && p[1] == root[1] => Ok(r),
            _ => self.residual(p),
        })
    }

    /// [`Problem::finish`] with another residual (the closed form for `lipm`).
    pub fn finish_with(
        &self,
        common: &CommonParams,
        goal: Option<[f64; 2]>,
        root: [f64; 2],
        iterations: u32,
        failure: Option<PlanFailure>,
        residual: impl Fn([f64; 2]) -> Result<[f64; 2], PipError>,
    ) -> FootstepPlan {
        let offset = goal.map_or([0.0, 0.0], |g| {
            let [sx, sy] = common.goal_saturation;
            [
                (common.goal_gain * (g[0] - self.switch_state.x)).clamp(-sx, sx),
                (common.goal_gain * (g[1] - self.switch_state.y)).clamp(-sy, sy),
            ]
        });
        let wanted = [root[0] + offset[0], root[1] + offset[1]];
        let p = self.clamp(wanted);
        let clamped = (p[0] - wanted[0]).abs() > 1e-12 || (p[1] - wanted[1]).abs() > 1e-12;
        let mut failure = failure;
        if clamped && failure.is_none() {
            failure = Some(PlanFailure::Unreachable);
        }
        let residual_at = residual;
        let residual = match residual_at(p) {
            Ok(r) => r,
            Err(_) => {
                failure = Some(PlanFailure::InfeasibleSurface);
                [f64::INFINITY, f64::INFINITY]
            }
        };
        let root_residual = if !clamped && goal.is_none() {
            residual
        } else {
            residual_at(root).unwrap_or([f64::INFINITY, f64::INFINITY])
        };
        // Never let a NaN leave a planner: an infeasible residual is reported as ∞.
        let clean = |v: [f64; 2]| v.map(|r| if r.is_nan() { f64::INFINITY } else { r });
        let (residual, root_residual) = (clean(residual), clean(root_residual));
        FootstepPlan {
            footstep: self.foot(p),
            switch_state: self.switch_state,
            residual,
            iterations,
            converged: failure.is_none(),
            failure,
            goal_offset: offset,
            root_residual,
        }
    }
}

/// ∞-norm of a 2-vector.
#[inline]
pub(crate) fn norm_inf(v: [f64; 2]) -> f64 {
    v[0].abs().max(v[1].abs())
}

/// A planner plugin whose parameters are the common ones plus its own.
pub(crate) trait PlannerPlugin: FootstepPlanner + Sized + 'static {
    const NAME: &'static str;
    const SUMMARY: &'static str;
    type Own: PluginParams;
    fn from_params(common: CommonParams, own: Self::Own) -> Result<Self, PluginError>;
}

/// Parameters with no planner-specific part.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

impl PluginParams for NoParams {
    const SPECS: &'static [ParamSpec] = &[];
}

pub(crate) const fn entry<P: PlannerPlugin>() -> PluginEntry<dyn FootstepPlanner> {
    PluginEntry {
        name: P::NAME,
        summary: P::SUMMARY,
        schema: || {
            let c = serde_json::to_value(CommonParams::default()).unwrap_or(Value::Null);
            let o = serde_json::to_value(P::Own::default()).unwrap_or(Value::Null);
            schema_of(P::NAME, P::SUMMARY, &[(CommonParams::SPECS, c), (P::Own::SPECS, o)])
        },
        build: |v: &Value| {
            let obj = as_object(P::NAME, v)?;
            reject_unknown(P::NAME, &obj, &[CommonParams::SPECS, P::Own::SPECS])?;
            let common: CommonParams = parse_subset(P::NAME, &obj)?;
            let own: P::Own = parse_subset(P::NAME, &obj)?;
            Ok(Box::new(P::from_params(common, own)?) as Box<dyn FootstepPlanner>)
        },
    }
}

static ENTRIES: [PluginEntry<dyn FootstepPlanner>; 4] =
    [entry::<Lipm>(), entry::<Bisection>(), entry::<Newton>(), entry::<Qp>()];

/// Every footstep planner, by name.
pub static PLANNERS: Registry<dyn FootstepPlanner> = Registry::new("planner", &ENTRIES);
