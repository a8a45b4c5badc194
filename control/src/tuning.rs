//! A robot's walking figures: its own where its robot TOML gives them
//! (`[walking]`), else scaled from its model.
//!
//! Every figure that depends on the robot (phase durations, lift height,
//! step limits, CoM height, task gains, the start-up, falls) is written here
//! once, as a dimensionless number in the units of [`Dimensions`]: lengths in
//! leg lengths L, times in √(L/g), velocities in √(gL), lateral widths in hip
//! widths, damping in M L² √(g/L). The numbers are those of the walk tuned on
//! the paper's Hume (L 0.8975 m, 23.37 kg, hips 0.279 m apart), whose own
//! figures live in its robot TOML; a biped of the same shape at another
//! size walks with them unchanged (Froude scaling: the inverted pendulum
//! has no other units). `pointfoot robot generate` builds such bipeds, and
//! the test suite walks them.

use pointfoot_model::config::Robot;
use pointfoot_model::{Dimensions, ModelError};
use pointfoot_plugins::PluginError;
use pointfoot_plugins::params::parse_params;
use serde_json::{Map, Value, json};

use crate::damping::DampingParams;
use crate::walking::GaitParams;
use crate::wbosc::WboscParams;

/// What is wrong with a robot's walking figures.
#[derive(Debug, thiserror::Error)]
pub enum TuningError {
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A `[walking.<table>]` entry was refused; `table` names it.
    #[error("robot {robot}: [walking.{table}]: {source}")]
    Params { robot: String, table: &'static str, source: PluginError },
}

/// The walking figures of one robot, every default filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuning {
    pub dimensions: Dimensions,
    /// Nominal CoM height above the ground, m: the CoM height surface's
    /// default offset.
    pub com_height: f64,
    /// Robot time from power-on until walking may start, s.
    pub start_time: f64,
    pub gait: GaitParams,
    /// Parameters of the balancing controller (`wbosc`), all given.
    pub controller: Map<String, Value>,
    /// What the posture controller (`joint_impedance`) takes from the
    /// robot: its posture and rise time.
    pub posture_controller: Map<String, Value>,
    /// Parameters every footstep planner takes (`goal_saturation`): merged
    /// under a planner's own where its schema has them.
    pub planner: Map<String, Value>,
    /// The safe controller's joint damping.
    pub damping: DampingParams,
    /// The start-up controller's rise to the posture while held, s.
    pub rise_time: f64,
}

/// A figure in the robot's units.
struct Units {
    l: f64,
    w: f64,
    t: f64,
    v: f64,
    /// Rates as Hz, 1/t.
    hz: f64,
    /// Rotational damping, M L² / t.
    damping: f64,
}

impl Units {
    fn of(d: &Dimensions) -> Units {
        let t = d.time();
        Units {
            l: d.leg_length,
            w: d.hip_width,
            t,
            v: d.velocity(),
            hz: 1.0 / t,
            damping: d.mass * d.leg_length * d.leg_length / t,
        }
    }
}

/// The gait of a biped of dimensions `d`.
pub fn scaled_gait(d: &Dimensions) -> GaitParams {
    let u = Units::of(d);
    let (l, w, t, v) = (u.l, u.w, u.t, u.v);
    GaitParams {
        t_reversal: [0.793 * t, 0.826 * t],
        switch_time: -1.0,
        dual_support: 0.0661 * t,
        transition: 0.0992 * t,
        lift: 0.496 * t,
        land: 0.595 * t,
        lift_height: 0.0557 * l,
        plan_ratio: 0.65,
        replan_period: 0.0,
        replan_until: 0.198 * t,
        replan_deviation: 0.0674 * v,
        replan_window: 0.0,
        step_time_scale: [1.0, 1.0],
        retime_threshold: 0.01685 * v,
        landing_timeout: 0.264 * t,
        landing_depth: 0.0111 * l,
        touchdown_speed: 0.0169 * v,
        width_bias: 0.0334 * l,
        width_target: 1.074 * w,
        width_gain: 0.03,
        slip_width: 0.0,
        slip_time: 0.0331 * t,
        slip_steps: 20,
        approach_speed: 0.0674 * v,
        step_x: [-0.446 * l, 0.446 * l],
        step_y: [0.286 * w, 0.669 * l],
        handover: 1.653 * t,
        height_rise: 3.306 * t,
        start_offset: 0.2505 * w,
        release: 0.331 * t,
        startup_frequency: 0.9075 * u.hz,
        touch_load: 0.0201 * d.force(),
        max_tilt: 0.5,
        min_height_ratio: 0.7,
        max_lean: 0.669 * l,
    }
}

/// The balancing controller's gains for a biped of dimensions `d`: task
/// frequencies in √(g/L), integral gains in (g/L)^{3/2}.
pub fn scaled_controller(d: &Dimensions) -> WboscParams {
    let u = Units::of(d);
    let k3 = u.hz * u.hz * u.hz;
    WboscParams {
        height_frequency: 0.549 * u.hz,
        orientation_frequency: 0.549 * u.hz,
        yaw_frequency: 0.549 * u.hz,
        foot_frequency: 2.42 * u.hz,
        height_ki: 0.554 * k3,
        pitch_ki: 0.554 * k3,
        roll_ki: 0.0554 * k3,
        yaw_ki: 0.0554 * k3,
        foot_ki: 0.277 * k3,
        ..WboscParams::default()
    }
}

impl Tuning {
    /// The figures of a biped of dimensions `d` with no figures of its own.
    pub fn scaled(d: &Dimensions) -> Tuning {
        let u = Units::of(d);
        let controller = match serde_json::to_value(scaled_controller(d)) {
            Ok(Value::Object(m)) => m,
            _ => Map::new(),
        };
        let planner = match json!({"goal_saturation": [0.0891 * u.l, 0.0223 * u.l]}) {
            Value::Object(m) => m,
            _ => Map::new(),
        };
        Tuning {
            dimensions: *d,
            com_height: 0.947 * u.l,
            start_time: 6.61 * u.t,
            gait: scaled_gait(d),
            controller,
            posture_controller: Map::new(),
            planner,
            damping: DampingParams { kd: 0.0803 * u.damping },
            rise_time: 6.61 * u.t,
        }
    }

    /// The robot's figures: its `[walking]` table over the scaled ones.
    pub fn for_robot(robot: &Robot) -> Result<Tuning, TuningError> {
        let mut tuning = Tuning::scaled(&robot.dimensions()?);
        let own = &robot.config.walking;
        let name = &robot.config.name;
        let err = |table, source| TuningError::Params { robot: name.clone(), table, source };
        if let Some(h) = own.com_height {
            tuning.com_height = h;
        }
        if let Some(t) = own.start_time {
            tuning.start_time = t;
        }
        if let Some(kd) = own.damping {
            tuning.damping.kd = kd;
        }
        if let Some(r) = own.rise_time {
            tuning.rise_time = r;
        }
        tuning.gait = tuning.gait.merged(&to_json(&own.gait)).map_err(|e| err("gait", e))?;
        overlay(&mut tuning.controller, &own.controller);
        let checked: WboscParams =
            parse_params(crate::wbosc::controller::NAME, &Value::Object(tuning.controller.clone()))
                .map_err(|e| err("controller", e))?;
        tuning.controller = match serde_json::to_value(checked) {
            Ok(Value::Object(m)) => m,
            _ => tuning.controller,
        };
        overlay(&mut tuning.planner, &own.planner);
        let [abduction, hip, knee] = robot.posture();
        tuning.posture_controller = match json!({
            "abduction": abduction, "hip": hip, "knee": knee, "rise_time": tuning.rise_time,
        }) {
            Value::Object(m) => m,
            _ => Map::new(),
        };
        Ok(tuning)
    }

    /// The planners' goal-bias saturation, m (for the state machine's own
    /// LIPM fallback).
    pub fn goal_saturation(&self) -> Option<[f64; 2]> {
        serde_json::from_value(self.planner.get("goal_saturation")?.clone()).ok()
    }

    /// What a CoM height surface takes from the robot: `z0`, its height.
    pub fn surface(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("z0".into(), self.com_height.into());
        m
    }

    /// What a controller-slot plugin takes from the robot: the balancing
    /// controller's gains and the posture controller's posture (each
    /// plugin takes the keys its schema has).
    pub fn controllers(&self) -> Map<String, Value> {
        let mut m = self.controller.clone();
        m.extend(self.posture_controller.clone());
        m
    }

    /// `params` of a plugin with the robot's figures filled in where the
    /// plugin takes them and `params` does not set them: `planner` for a
    /// planner, `controllers()` for the controller slot.
    /// `schema` is the plugin's JSON schema (its `properties` name what it takes).
    pub fn fill(defaults: &Map<String, Value>, schema: &Value, params: &Value) -> Value {
        let mut out = match params {
            Value::Object(m) => m.clone(),
            Value::Null => Map::new(),
            other => return other.clone(),
        };
        let takes = |k: &str| schema.get("properties").and_then(|p| p.get(k)).is_some();
        for (k, v) in defaults {
            if takes(k) && !out.contains_key(k) {
                out.insert(k.clone(), v.clone());
            }
        }
        Value::Object(out)
    }
}

fn to_json(t: &toml::Table) -> Value {
    serde_json::to_value(t).unwrap_or(Value::Null)
}

/// `over`'s keys replace `base`'s.
fn overlay(base: &mut Map<String, Value>, over: &toml::Table) {
    if let Value::Object(m) = to_json(over) {
        base.extend(m);
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn hume() -> Robot {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume");
        Robot::load(dir.join("hume.toml")).unwrap()
    }

    /// Hume's own figures (its TOML) are within 0.5 % of the scaled ones:
    /// the dimensionless table is Hume's walk in its units.
    #[test]
    fn at_humes_size_the_scaled_figures_are_humes() {
        let robot = hume();
        let own = Tuning::for_robot(&robot).unwrap();
        let scaled = Tuning::scaled(&robot.dimensions().unwrap());
        let close = |what: &str, a: f64, b: f64| {
            assert!((a - b).abs() <= 5e-3 * b.abs().max(1e-9), "{what}: scaled {a}, Hume's {b}");
        };
        close("com_height", scaled.com_height, own.com_height);
        close("start_time", scaled.start_time, own.start_time);
        close("damping", scaled.damping.kd, own.damping.kd);
        close("rise_time", scaled.rise_time, own.rise_time);
        let (s, o) =
            (serde_json::to_value(scaled.gait).unwrap(), serde_json::to_value(own.gait).unwrap());
        for (k, v) in o.as_object().unwrap() {
            let a = &s[k];
            match (a.as_array(), v.as_array()) {
                (Some(a), Some(b)) => {
                    for (x, y) in a.iter().zip(b) {
                        close(k, x.as_f64().unwrap(), y.as_f64().unwrap());
                    }
                }
                _ => close(k, a.as_f64().unwrap(), v.as_f64().unwrap()),
            }
        }
        for (k, v) in &own.controller {
            if let (Some(a), Some(b)) = (scaled.controller[k].as_f64(), v.as_f64()) {
                close(k, a, b);
            }
        }
        let sat = |t: &Tuning| t.planner["goal_saturation"].as_array().unwrap().clone();
        for (a, b) in sat(&scaled).iter().zip(sat(&own).iter()) {
            close("goal_saturation", a.as_f64().unwrap(), b.as_f64().unwrap());
        }
    }

    /// Lengths scale with the leg, times with √(L/g): a biped twice Hume's
    /// size lifts its foot twice as high and steps √2 times slower.
    #[test]
    fn figures_scale_with_the_pendulum() {
        let d = hume().dimensions().unwrap();
        let big = Dimensions {
            leg_length: 2.0 * d.leg_length,
            hip_width: 2.0 * d.hip_width,
            mass: 8.0 * d.mass,
        };
        let (a, b) = (Tuning::scaled(&d), Tuning::scaled(&big));
        assert!((b.gait.lift_height / a.gait.lift_height - 2.0).abs() < 1e-12);
        assert!((b.gait.step_time() / a.gait.step_time() - 2f64.sqrt()).abs() < 1e-12);
        assert!((b.com_height / a.com_height - 2.0).abs() < 1e-12);
        let f = |t: &Tuning| t.controller["foot_frequency"].as_f64().unwrap();
        assert!((f(&a) / f(&b) - 2f64.sqrt()).abs() < 1e-12);
        // Damping M L² √(g/L): 8 × 4 / √2.
        assert!((b.damping.kd / a.damping.kd - 32.0 / 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn a_bad_walking_entry_names_its_table_and_field() {
        let mut robot = hume();
        robot.config.walking.gait.insert("lift_height".into(), toml::Value::Float(-1.0));
        let e = Tuning::for_robot(&robot).unwrap_err().to_string();
        assert!(e.contains("[walking.gait]") && e.contains("lift_height"), "{e}");
        let mut robot = hume();
        robot.config.walking.controller.insert("foot_frequncy".into(), toml::Value::Float(1.0));
        let e = Tuning::for_robot(&robot).unwrap_err().to_string();
        assert!(e.contains("[walking.controller]") && e.contains("foot_frequncy"), "{e}");
    }

    #[test]
    fn fill_adds_only_what_the_plugin_takes_and_was_not_given() {
        let defaults = match json!({"goal_saturation": [0.1, 0.2], "other": 1}) {
            Value::Object(m) => m,
            _ => unreachable!(),
        };
        let schema = json!({"properties": {"goal_saturation": {}, "t_reversal": {}}});
        let out = Tuning::fill(&defaults, &schema, &json!({"t_reversal": [0.2, 0.2]}));
        assert_eq!(out, json!({"t_reversal": [0.2, 0.2], "goal_saturation": [0.1, 0.2]}));
        let out = Tuning::fill(&defaults, &schema, &json!({"goal_saturation": [0.3, 0.3]}));
        assert_eq!(out, json!({"goal_saturation": [0.3, 0.3]}));
    }
}
