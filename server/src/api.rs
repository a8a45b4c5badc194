//! The server's API types: the JSON bodies of the HTTP routes and of the
//! Zenoh queryables (the same types serve both). Inputs validate themselves
//! and name the offending field.

use pointfoot_bridge::wire::Disturbance;
use pointfoot_model::FrameKind;
use pointfoot_model::config::Robot;
use pointfoot_plugins::Registry;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

/// Every error body: `{error, detail, field?}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ErrorBody {
    /// A short machine-readable kind: `bad_request`, `invalid_field`, `unknown_plugin`, `refused`, `conflict`, `unauthorized`, ...
    pub error: String,
    /// What went wrong, for a person.
    pub detail: String,
    /// The offending field (a JSON path such as `params.kp`), when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// A plugin named with its parameters, the same form as in `pointfoot plan` requests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PluginSpecBody {
    pub kind: String,
    /// Omitted parameters take their documented defaults.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub params: Value,
}

impl PluginSpecBody {
    /// The parameters with every omitted one at its schema default, so that
    /// what is reported (or derived from) is what the plugin runs with.
    pub fn with_defaults<T: ?Sized>(&self, registry: &Registry<T>) -> Value {
        let mut out = match &self.params {
            Value::Object(m) => m.clone(),
            _ => serde_json::Map::new(),
        };
        if let Ok(entry) = registry.entry(&self.kind)
            && let Some(props) = (entry.schema)().get("properties").and_then(Value::as_object)
        {
            for (k, p) in props {
                if let Some(d) = p.get("default") {
                    out.entry(k.clone()).or_insert_with(|| d.clone());
                }
            }
        }
        Value::Object(out)
    }

    /// This spec with the robot's figures (`defaults`, from its
    /// [`Tuning`](pointfoot_control::tuning::Tuning)) filled in where the
    /// plugin takes them and the spec does not set them.
    pub fn with_robot_defaults<T: ?Sized>(
        &self,
        registry: &Registry<T>,
        defaults: &serde_json::Map<String, Value>,
    ) -> PluginSpecBody {
        let Ok(entry) = registry.entry(&self.kind) else {
            return self.clone();
        };
        let params =
            pointfoot_control::tuning::Tuning::fill(defaults, &(entry.schema)(), &self.params);
        PluginSpecBody { kind: self.kind.clone(), params }
    }
}

/// One available plugin of a slot.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct PluginInfo {
    pub name: String,
    pub summary: String,
    /// JSON schema of the parameters, with their defaults.
    #[schema(value_type = Object)]
    pub params: Value,
}

/// A plugin slot: what is active and what could be.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct SlotView {
    pub slot: String,
    pub active: PluginSpecBody,
    pub available: Vec<PluginInfo>,
}

/// The outcome of a plugin swap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SwapResult {
    /// `applied`: the new plugin is active.
    pub result: String,
    pub slot: String,
    pub active: PluginSpecBody,
}

/// A goal for the footstep planner's bias (BRIEF §2.5): a point, a point
/// moving at a constant velocity, or timed waypoints (linear in between, the
/// last one held).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// Goal position [x, y], m, world frame, each within ±10 000 m (with
    /// `waypoints`: unused, may be omitted).
    #[serde(default)]
    pub point: Option<[f64; 2]>,
    /// Velocity of the goal [vx, vy], m/s, each within ±2 m/s, from the time it is set.
    #[serde(default)]
    pub velocity: Option<[f64; 2]>,
    /// Timed waypoints, times in seconds from the time the goal is set, increasing.
    #[serde(default)]
    pub waypoints: Option<Vec<Waypoint>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    pub t: f64,
    pub point: [f64; 2],
}

/// A field that failed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    pub field: String,
    pub reason: String,
}

fn finite(field: &str, v: &[f64]) -> Result<(), FieldError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(FieldError {
            field: format!("{field}[{i}]"),
            reason: "must be a finite number".into(),
        }),
        None => Ok(()),
    }
}

/// How far from the world origin a goal may lie, m: beyond it a goal is a
/// typo or a unit error, not a place to walk to (the planners' own bound).
pub const GOAL_RANGE: f64 = pointfoot_plugins::planner::MAX_REQUEST_POSITION;
/// Largest goal speed on each axis, m/s.
pub const GOAL_SPEED: f64 = 2.0;
/// Most waypoints in one goal (as many as fit in a body, [`BODY_LIMIT`](crate::http::BODY_LIMIT)).
pub const MAX_WAYPOINTS: usize = 1_000;

/// A finite goal position within [`GOAL_RANGE`] of the origin on each axis.
fn position(field: &str, p: &[f64]) -> Result<(), FieldError> {
    bounded(field, p, GOAL_RANGE, "m")
}

impl Goal {
    pub fn validate(&self) -> Result<(), FieldError> {
        match (&self.point, &self.waypoints) {
            (None, None) => {
                return Err(FieldError {
                    field: "point".into(),
                    reason: "give a point or waypoints".into(),
                });
            }
            (Some(_), Some(_)) => {
                return Err(FieldError {
                    field: "waypoints".into(),
                    reason: "give either a point (with an optional velocity) or waypoints".into(),
                });
            }
            _ => {}
        }
        if let Some(p) = &self.point {
            position("point", p)?;
        }
        if let Some(v) = &self.velocity {
            if self.point.is_none() {
                return Err(FieldError {
                    field: "velocity".into(),
                    reason: "a velocity needs a point".into(),
                });
            }
            bounded("velocity", v, GOAL_SPEED, "m/s")?;
        }
        if let Some(w) = &self.waypoints {
            if w.is_empty() {
                return Err(FieldError {
                    field: "waypoints".into(),
                    reason: "at least one waypoint".into(),
                });
            }
            if w.len() > MAX_WAYPOINTS {
                return Err(FieldError {
                    field: "waypoints".into(),
                    reason: format!("at most {MAX_WAYPOINTS} waypoints"),
                });
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in w.iter().enumerate() {
                position(&format!("waypoints[{i}].point"), &p.point)?;
                if !p.t.is_finite() || p.t < 0.0 || p.t <= last {
                    return Err(FieldError {
                        field: format!("waypoints[{i}].t"),
                        reason: "times must be finite, ≥ 0 and increasing".into(),
                    });
                }
                last = p.t;
            }
        }
        Ok(())
    }

    /// Where the goal is `t` seconds after it was set.
    pub fn position_at(&self, t: f64) -> [f64; 2] {
        if let Some(w) = &self.waypoints {
            let first = &w[0];
            if t <= first.t {
                return first.point;
            }
            for pair in w.windows(2) {
                let (a, b) = (&pair[0], &pair[1]);
                if t <= b.t {
                    let s = (t - a.t) / (b.t - a.t);
                    return [
                        a.point[0] + s * (b.point[0] - a.point[0]),
                        a.point[1] + s * (b.point[1] - a.point[1]),
                    ];
                }
            }
            return w[w.len() - 1].point;
        }
        let p = self.point.unwrap_or([0.0, 0.0]);
        let v = self.velocity.unwrap_or([0.0, 0.0]);
        [p[0] + v[0] * t, p[1] + v[1] * t]
    }
}

/// A footstep planning request for the active surface and planner
/// (the same fields as a `pointfoot plan` request, without the plugins).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanBody {
    /// The CoM now: {x, xd, y, yd}.
    #[schema(value_type = Object)]
    pub state: pointfoot_plugins::PipState,
    /// The stance foot now [x, y, z].
    pub stance: [f64; 3],
    /// Seconds until the nominal foot switch.
    pub time_to_switch: f64,
    /// [t′x, t′y]; the walking parameters' when omitted.
    #[serde(default)]
    pub t_reversal: Option<[f64; 2]>,
    /// `left` or `right`: the foot about to land.
    #[schema(value_type = String)]
    pub swing_side: pointfoot_plugins::Side,
    /// Kinematic limits {step_x, step_y}; the planner's when omitted.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub limits: Option<pointfoot_plugins::StepLimits>,
    /// Goal [x, y]; the server's goal when omitted.
    #[serde(default)]
    pub goal: Option<[f64; 2]>,
}

/// A mode change: `start` lowers the robot from the harness, hands it over to
/// balance, lets go and steps (holding its start position when no goal is
/// set); `stop` steps in place where the robot is;
/// `hold` catches it in the harness and returns to the start-up controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ModeRequest {
    pub mode: ModeName,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ModeName {
    Start,
    Stop,
    Hold,
}

/// Where the walk stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ModeView {
    /// The state machine's phase (`held`, `lowering`, `handover`, `releasing`,
    /// a step phase, `fallen`, `catching`).
    pub phase: String,
    /// The robot balances by stepping.
    pub walking: bool,
    /// The controller in the slot can walk.
    pub can_walk: bool,
}

/// A fall the state machine detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FallView {
    /// Robot time, s.
    pub time: f64,
    /// `tilt`, `height` or `lean`.
    pub reason: String,
    /// CoM at the fall (estimator frame), m.
    pub com: [f64; 3],
    /// Torso tilt at the fall, rad.
    pub tilt: f64,
}

/// One touchdown: where the foot was to land and where it did (estimator frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FootstepView {
    pub step: u64,
    /// Robot time, s.
    pub time: f64,
    /// `left` or `right`.
    pub side: String,
    pub target: [f64; 3],
    pub position: [f64; 3],
    /// Contact was sensed (false: the landing timed out).
    pub contact: bool,
}

/// A push on the simulated robot: a force on one of its links for a while,
/// starting now (the bridge's `push` disturbance). The pushes of a walk
/// scenario (`[[push]]`) take the same fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PushBody {
    /// World frame, N, each within ±5000 N.
    pub force: [f64; 3],
    /// s, within (0, 5]: a push is a shove or an impact, not a load.
    pub duration: f64,
    /// The link pushed; default: the floating base's.
    #[serde(default)]
    pub body: Option<String>,
    /// Where on the link, in its frame, m, each within ±10 m.
    #[serde(default)]
    pub point: [f64; 3],
}

/// Longest push, s.
pub const MAX_PUSH_DURATION: f64 = 5.0;
/// Largest push force on each axis, N: well past any shove a biped survives,
/// short of what would blow the simulation up.
pub const MAX_PUSH_FORCE: f64 = 5000.0;
/// Farthest a push's point may lie from its link's origin on each axis, m.
pub const MAX_PUSH_OFFSET: f64 = 10.0;

/// Finite, and within ±`bound` on each component.
fn bounded(field: &str, v: &[f64], bound: f64, unit: &str) -> Result<(), FieldError> {
    finite(field, v)?;
    match v.iter().position(|x| x.abs() > bound) {
        Some(i) => Err(FieldError {
            field: format!("{field}[{i}]"),
            reason: format!("{} {unit} is outside ±{bound} {unit}", v[i]),
        }),
        None => Ok(()),
    }
}

impl PushBody {
    pub fn validate(&self, robot: &Robot) -> Result<(), FieldError> {
        bounded("force", &self.force, MAX_PUSH_FORCE, "N")?;
        bounded("point", &self.point, MAX_PUSH_OFFSET, "m")?;
        if !(self.duration > 0.0 && self.duration <= MAX_PUSH_DURATION) {
            return Err(FieldError {
                field: "duration".into(),
                reason: format!("{} must be within (0, {MAX_PUSH_DURATION}] s", self.duration),
            });
        }
        let body = self.link(robot);
        if robot.model.frame_id(&body).is_none() {
            return Err(FieldError {
                field: "body".into(),
                reason: format!("no link \"{body}\" in {}", robot.config.name),
            });
        }
        Ok(())
    }

    /// The link pushed: `body`, or the floating base's (the body frame on joint 1).
    pub fn link(&self, robot: &Robot) -> String {
        self.body.clone().unwrap_or_else(|| {
            let frames = &robot.model.frames;
            frames
                .iter()
                .find(|f| f.parent_joint == 1 && f.kind == FrameKind::Body)
                .map(|f| f.name.clone())
                .unwrap_or_default()
        })
    }

    /// The bridge's disturbance for it.
    pub fn disturbance(&self, robot: &Robot) -> Disturbance {
        Disturbance::Push {
            link: self.link(robot),
            point: self.point,
            force: self.force,
            duration: self.duration,
        }
    }
}

/// Engage or release the e-stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EstopBody {
    pub engaged: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_validate_and_move() {
        let g = Goal { point: Some([1.0, 2.0]), velocity: Some([0.1, 0.0]), waypoints: None };
        g.validate().unwrap();
        assert_eq!(g.position_at(10.0), [2.0, 2.0]);
        let w = Goal {
            point: None,
            velocity: None,
            waypoints: Some(vec![
                Waypoint { t: 1.0, point: [0.0, 0.0] },
                Waypoint { t: 3.0, point: [2.0, -2.0] },
            ]),
        };
        w.validate().unwrap();
        assert_eq!(w.position_at(0.0), [0.0, 0.0]);
        assert_eq!(w.position_at(2.0), [1.0, -1.0]);
        assert_eq!(w.position_at(9.0), [2.0, -2.0]);
        let bad = Goal {
            point: None,
            velocity: None,
            waypoints: Some(vec![
                Waypoint { t: 1.0, point: [0.0, 0.0] },
                Waypoint { t: 1.0, point: [1.0, 0.0] },
            ]),
        };
        assert_eq!(bad.validate().unwrap_err().field, "waypoints[1].t");
        let nan = Goal { point: Some([f64::NAN, 0.0]), velocity: None, waypoints: None };
        assert_eq!(nan.validate().unwrap_err().field, "point[0]");
    }
}
