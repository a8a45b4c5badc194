//! The gait's parameters: phase durations, swing profile, planning, start-up
//! and fall detection, with their documented defaults (BRIEF §2.6, §3).

use pointfoot_plugins::PluginError;
use pointfoot_plugins::params::{ParamKind, ParamSpec, PluginParams, parse_params};
use pointfoot_plugins::planner::{CommonParams, StepLimits};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Everything the walking state machine needs besides the robot and the
/// height surface. One step (touchdown to touchdown) lasts
/// `2·transition + dual_support + lift + land`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitParams {
    /// Time to velocity reversal after the switch [t′x, t′y], s.
    pub t_reversal: [f64; 2],
    /// Where the planning model's instantaneous switch sits after a
    /// touchdown, s. Negative: the middle of the weight transfer
    /// (`transition + dual_support / 2`).
    pub switch_time: f64,
    /// Dual support between the two transitions, s.
    pub dual_support: f64,
    /// Each force-blend transition (support-to-lift, land-to-support), s.
    pub transition: f64,
    /// Lift phase: the foot rises with x, y held, s.
    pub lift: f64,
    /// Land phase (nominal): the foot moves to the target and descends, s.
    pub land: f64,
    /// How far the swing foot rises, m.
    pub lift_height: f64,
    /// Share of the lift after which the planner is asked (paper: 0.6-0.7).
    pub plan_ratio: f64,
    /// Re-plan this often during the swing, from the measured state (0: plan
    /// once, as the paper), s.
    pub replan_period: f64,
    /// No re-planning once the nominal landing is this close, s.
    pub replan_until: f64,
    /// Re-plan when the measured CoM velocity leaves the last plan's
    /// prediction (the LIPM from the state it was made from) by more than
    /// this, m/s (0: never). A push after the plan would otherwise land the
    /// foot where the undisturbed CoM needed it; on an undisturbed walk the
    /// prediction holds to a few cm/s and this never fires.
    pub replan_deviation: f64,
    /// When positive, `replan_deviation` compares the measured CoM velocity
    /// with the LIPM from the measured state this long ago, s, instead of
    /// from the plan's state: the PIP's own error, which grows over the
    /// swing (the swing leg's momentum), then no longer hides a push, and
    /// the threshold can sit closer to the sensor noise. At most
    /// [`REPLAN_WINDOW_MAX`].
    pub replan_window: f64,
    /// Step timing adjustment (the lab's LIPM planner scales its switch time
    /// by 0.9 or 1.1 when the switch velocity is out of range): when the
    /// LIPM says the reversal cannot be reached from the step limits at the
    /// nominal timing, the rest of the swing is run faster or slower, by a
    /// factor in [min, max] in tenths, whichever leaves the least reversal
    /// error. A push forward makes the needed step longer as the stance
    /// goes on; landing sooner shortens it. [1, 1]: off.
    pub step_time_scale: [f64; 2],
    /// Retime only when the nominal timing misses the reversal by more than
    /// this, m/s (the lateral sway may sit on the no-overlap limit of an
    /// undisturbed walk, missing it by a few cm/s).
    pub retime_threshold: f64,
    /// After the nominal landing, how long the foot may keep descending
    /// before the landing gives up on contact, s.
    pub landing_timeout: f64,
    /// The landing aims this far below the ground, its descent stretched to
    /// cross the ground at the nominal time, m: the foot lags its set-point,
    /// and aiming at the surface itself makes touchdown late (the step then
    /// lasts longer than the planner assumed).
    pub landing_depth: f64,
    /// Speed at which a foot not yet on the ground is pushed down, m/s (the
    /// lab's 0.05).
    pub touchdown_speed: f64,
    /// Every footstep goes this much further out towards its own side than
    /// the planner's velocity-reversal root, m: it gives the lateral sway an
    /// attracting width instead of contracting onto the no-overlap limit
    /// (see `StateMachine::bias_width`).
    pub width_bias: f64,
    /// Walk width the outward bias is steered to, m (0: the bias stays at
    /// `width_bias`). After each touchdown the bias moves by `width_gain` ×
    /// (target − the step's width), within [−width_bias, 2 width_bias]. The
    /// width a fixed bias gives depends on the step timing (the formula at
    /// `StateMachine::bias_width`, with T the real step time, late
    /// touchdowns included): 0.29 m on the SEA robot, 0.51 m on torque
    /// sources, which hit the reach limit and fell. Steered slowly (a step's
    /// width alternates with the next, and a fast gain excites that), the
    /// same defaults hold both at 0.30 m.
    pub width_target: f64,
    pub width_gain: f64,
    /// Walk width steered to after a stance foot slipped, m (0: off): the
    /// ground's friction is less than the sway at `width_target` needs
    /// (its ratio is about width / (2 × CoM height)). A stance that the
    /// estimator's slip detector flags for `slip_time` sets it for the next
    /// `slip_steps` steps. On dry ground no stance slips (0 in 2000 steps
    /// on Hume); on a μ 0.2 patch, 0.25 m took the QP controller through 8
    /// of 10 walks against 7. Off by default: a push makes the stance slip
    /// too, and a narrower walk after it lost pushes the walk took
    /// (docs/walking.md, "The CoM velocity filter").
    pub slip_width: f64,
    pub slip_time: f64,
    pub slip_steps: u64,
    /// A point goal is approached at this speed at most, m/s: the host tells
    /// the planner of a target that moves from where the CoM was at the
    /// first plan for the goal to the goal at this speed, then stays there.
    /// The goal bias alone saturates while the goal is far and accelerates
    /// the walk to 0.5–0.9 m/s on Hume, and 4 of 32 walks to a goal 2.2 m
    /// away fell stopping from there (none of 32 at 0.2 m/s). Moving goals
    /// (a velocity, waypoints) set their own speed. 0: the goal itself.
    pub approach_speed: f64,
    /// Reachable steps relative to the stance foot: [min, max] forward, m.
    pub step_x: [f64; 2],
    /// [min, max] lateral distance towards the swing side, m; the minimum is
    /// the no-overlap width (BRIEF §2.4; 0.08 m on Hume, the lab's guard).
    /// When a misplaced foot lets the sway die out with the CoM over the
    /// stance foot, the next footstep goes down at this width and the CoM
    /// falls away from it: a wider guard launches it faster (0.1 m: 26 of 30
    /// walks with a 2 cm landing error, 0.08 m: 29 of 30).
    pub step_y: [f64; 2],
    /// Start-up: duration of the hand-over from the start-up controller to
    /// dual-support balance while the harness still holds, s.
    pub handover: f64,
    /// Start-up: time to move the CoM from where the hand-over left it to the
    /// height surface, s.
    pub height_rise: f64,
    /// Start-up: how far outside the CoM the first stance foot stands while
    /// held (the weight shift, see [`super::posture`]), m.
    pub start_offset: f64,
    /// Start-up: dual support after the harness lets go, before the first step, s.
    pub release: f64,
    /// Start-up: natural frequency of the joint-impedance posture hold
    /// that carries the robot onto its feet, Hz (its stiffness is the leg's
    /// joint inertia times ω², so a small robot needs a higher one).
    pub startup_frequency: f64,
    /// Start-up: the harness stops lowering once the joint torques tell of
    /// this much normal force on each foot, N (or both foot switches are
    /// on). A foot switch alone waits for its threshold, and on a slippery
    /// floor a held leg slides before its load gets there.
    pub touch_load: f64,
    /// Fall: torso tilt beyond this, rad.
    pub max_tilt: f64,
    /// Fall: CoM height above the stance foot below this share of the surface's.
    pub min_height_ratio: f64,
    /// Fall: CoM farther than this from the stance foot, horizontally, m.
    pub max_lean: f64,
}

impl GaitParams {
    /// The nominal duration of a phase of a step, s (None: not a step phase).
    pub fn nominal(&self, phase: super::Phase) -> Option<f64> {
        use super::Phase;
        match phase {
            Phase::DualSupport => Some(self.dual_support),
            Phase::SupportToLift | Phase::LandToSupport => Some(self.transition),
            Phase::Lift => Some(self.lift),
            Phase::Land => Some(self.land),
            _ => None,
        }
    }
}

impl Default for GaitParams {
    fn default() -> Self {
        GaitParams {
            t_reversal: [0.24, 0.25],
            switch_time: -1.0,
            dual_support: 0.02,
            transition: 0.03,
            lift: 0.15,
            land: 0.18,
            lift_height: 0.05,
            plan_ratio: 0.65,
            replan_period: 0.0,
            replan_until: 0.06,
            replan_deviation: 0.2,
            replan_window: 0.0,
            step_time_scale: [1.0, 1.0],
            retime_threshold: 0.05,
            landing_timeout: 0.08,
            landing_depth: 0.01,
            touchdown_speed: 0.05,
            width_bias: 0.03,
            width_target: 0.3,
            width_gain: 0.03,
            slip_width: 0.0,
            slip_time: 0.01,
            slip_steps: 20,
            approach_speed: 0.2,
            step_x: [-0.4, 0.4],
            step_y: [0.08, 0.6],
            handover: 0.5,
            height_rise: 1.0,
            start_offset: 0.07,
            release: 0.1,
            startup_frequency: 3.0,
            touch_load: 4.6,
            max_tilt: 0.5,
            min_height_ratio: 0.7,
            max_lean: 0.6,
        }
    }
}

pub const NAME: &str = "gait";
/// Longest `replan_window`, s (the state machine keeps the last 256 ticks).
pub const REPLAN_WINDOW_MAX: f64 = 0.2;
const SUMMARY: &str = "walking state machine: phases, swing, planning, start-up, falls";

impl PluginParams for GaitParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("t_reversal", ParamKind::Pair, "time to velocity reversal [t'x, t'y] (s)")
            .positive_range(0.0, 2.0),
        ParamSpec::new(
            "switch_time",
            ParamKind::Number,
            "the planning model's switch after a touchdown (s); negative: the middle of the weight transfer",
        )
        .range(-1.0, 2.0),
        ParamSpec::new("dual_support", ParamKind::Number, "dual support (s)").range(0.0, 2.0),
        ParamSpec::new("transition", ParamKind::Number, "each force-blend transition (s)")
            .positive_range(0.0, 1.0),
        ParamSpec::new("lift", ParamKind::Number, "lift phase (s)").positive_range(0.0, 2.0),
        ParamSpec::new("land", ParamKind::Number, "land phase, nominal (s)")
            .positive_range(0.0, 2.0),
        ParamSpec::new("lift_height", ParamKind::Number, "swing foot rise (m)").range(0.0, 0.3),
        ParamSpec::new("plan_ratio", ParamKind::Number, "share of the lift before planning")
            .range(0.0, 0.95),
        ParamSpec::new(
            "replan_period",
            ParamKind::Number,
            "re-plan this often during the swing (s); 0 plans once, as the paper",
        )
        .range(0.0, 1.0),
        ParamSpec::new(
            "replan_until",
            ParamKind::Number,
            "no re-planning once the nominal landing is this close (s)",
        )
        .range(0.0, 1.0),
        ParamSpec::new(
            "replan_deviation",
            ParamKind::Number,
            "re-plan when the CoM velocity leaves the plan's prediction by this (m/s); 0: never",
        )
        .range(0.0, 10.0),
        ParamSpec::new(
            "replan_window",
            ParamKind::Number,
            "when positive, replan_deviation is measured against the LIPM from the state this long ago (s); 0: from the plan's state",
        )
        .range(0.0, REPLAN_WINDOW_MAX),
        ParamSpec::new(
            "step_time_scale",
            ParamKind::Pair,
            "[min, max] factor on the swing's remaining time when the nominal timing cannot reach the reversal; [1, 1]: off",
        )
        .positive_range(0.0, 3.0),
        ParamSpec::new(
            "retime_threshold",
            ParamKind::Number,
            "retime only when the nominal timing misses the reversal by more than this (m/s)",
        )
        .range(0.0, 10.0),
        ParamSpec::new(
            "landing_timeout",
            ParamKind::Number,
            "extra descent allowed after the nominal landing (s)",
        )
        .range(0.0, 2.0),
        ParamSpec::new(
            "landing_depth",
            ParamKind::Number,
            "the landing aims this far below the ground (m)",
        )
        .range(0.0, 0.1),
        ParamSpec::new(
            "touchdown_speed",
            ParamKind::Number,
            "speed a foot not yet on the ground is pushed down (m/s)",
        )
        .range(0.0, 1.0),
        ParamSpec::new(
            "width_bias",
            ParamKind::Number,
            "each footstep this much further out towards its own side than the velocity-reversal root (m)",
        )
        .range(0.0, 0.3),
        ParamSpec::new("width_target", ParamKind::Number, "walk width the bias is steered to (m; 0: fixed bias)")
            .range(0.0, 1.0),
        ParamSpec::new("width_gain", ParamKind::Number, "bias change per metre of width error, per step")
            .range(0.0, 2.0),
        ParamSpec::new(
            "slip_width",
            ParamKind::Number,
            "walk width steered to after a stance foot slipped (m; 0: off)",
        )
        .range(0.0, 1.0),
        ParamSpec::new(
            "slip_time",
            ParamKind::Number,
            "a stance slips when the estimator flags its foot this long (s)",
        )
        .range(0.0, 1.0),
        ParamSpec::new("slip_steps", ParamKind::Integer, "steps at slip_width after a slip")
            .range(0.0, 1e6),
        ParamSpec::new(
            "approach_speed",
            ParamKind::Number,
            "a point goal's target moves to it at this speed at most (m/s; 0: the goal itself)",
        )
        .range(0.0, 2.0),
        ParamSpec::new("step_x", ParamKind::Pair, "[min, max] forward step (m)").range(-2.0, 2.0),
        ParamSpec::new(
            "step_y",
            ParamKind::Pair,
            "[min, max] lateral step towards the swing side (m); min is the no-overlap width",
        )
        .range(-2.0, 2.0),
        ParamSpec::new("handover", ParamKind::Number, "start-up hand-over (s)")
            .positive_range(0.0, 10.0),
        ParamSpec::new("height_rise", ParamKind::Number, "start-up move to the surface (s)")
            .positive_range(0.0, 10.0),
        ParamSpec::new(
            "start_offset",
            ParamKind::Number,
            "start-up: the first stance foot stands this far outside the CoM (m)",
        )
        .range(0.0, 0.5),
        ParamSpec::new("release", ParamKind::Number, "start-up: dual support as the harness lets go, before the first step (s)")
            .range(0.0, 10.0),
        ParamSpec::new(
            "startup_frequency",
            ParamKind::Number,
            "start-up: natural frequency of the joint-impedance posture hold (Hz)",
        )
        .positive_range(0.0, 100.0),
        ParamSpec::new(
            "touch_load",
            ParamKind::Number,
            "start-up: stop lowering at this normal force on each foot, from the joint torques (N)",
        )
        .positive_range(0.0, 1e4),
        ParamSpec::new("max_tilt", ParamKind::Number, "fall: torso tilt (rad)")
            .positive_range(0.0, 1.5),
        ParamSpec::new("min_height_ratio", ParamKind::Number, "fall: CoM height share")
            .range(0.0, 1.0),
        ParamSpec::new("max_lean", ParamKind::Number, "fall: CoM to stance foot (m)")
            .positive_range(0.0, 5.0),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        let scale = self.step_time_scale;
        if !(scale[0] <= 1.0 && 1.0 <= scale[1]) {
            return Err(PluginError::invalid(
                plugin,
                "step_time_scale",
                format!("[{}, {}] must contain 1 (the nominal timing)", scale[0], scale[1]),
            ));
        }
        for (field, v) in [("step_x", self.step_x), ("step_y", self.step_y)] {
            if v[0] > v[1] {
                return Err(PluginError::invalid(
                    plugin,
                    field,
                    format!("min {} exceeds max {}", v[0], v[1]),
                ));
            }
        }
        Ok(())
    }
}

impl GaitParams {
    /// These parameters with the members `over` gives replaced (`null` or
    /// `{}`: unchanged), validated.
    pub fn merged(&self, over: &Value) -> Result<GaitParams, PluginError> {
        let mut base = match serde_json::to_value(self) {
            Ok(Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        };
        base.extend(pointfoot_plugins::params::as_object(NAME, over)?);
        parse_params(NAME, &Value::Object(base))
    }

    /// The JSON schema, with these parameters as the defaults (a robot's).
    pub fn schema_with_defaults(&self) -> Value {
        pointfoot_plugins::params::schema_of(
            NAME,
            SUMMARY,
            &[(Self::SPECS, serde_json::to_value(self).unwrap_or(Value::Null))],
        )
    }

    /// Time from a touchdown to the next: one step.
    pub fn step_time(&self) -> f64 {
        2.0 * self.transition + self.dual_support + self.lift + self.land
    }

    /// Where the planning model's instantaneous foot switch sits after a
    /// touchdown: the middle of the weight transfer (land-to-support, dual
    /// support, support-to-lift).
    pub fn switch_after_touchdown(&self) -> f64 {
        if self.switch_time >= 0.0 {
            self.switch_time
        } else {
            self.transition + 0.5 * self.dual_support
        }
    }

    pub fn limits(&self) -> StepLimits {
        StepLimits { step_x: self.step_x, step_y: self.step_y }
    }

    /// The planner parameters the fallback uses: this gait's t′ and limits.
    pub fn fallback_planner(&self) -> CommonParams {
        CommonParams {
            t_reversal: self.t_reversal,
            step_x: self.step_x,
            step_y: self.step_y,
            min_width: self.step_y[0].max(0.0),
            ..CommonParams::default()
        }
    }
}
