//! A walking scenario (TOML): the robot, how long, the simulated bridge's
//! overrides, the plugins, the gait and the goal. Every key is optional but
//! `steps` or `duration`; unknown keys are refused with their name.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use pointfoot_bridge::BridgeConfig;
use pointfoot_control::walking::GaitParams;
use pointfoot_model::config::Robot;
use serde::Deserialize;
use serde_json::Value;

use super::push::PushSpec;
use crate::api::{Goal, PluginSpecBody};

/// The scenario as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A robot name under `deploy/robots/` or a path to a robot TOML
    /// (relative to the scenario file). Default: Hume, built in.
    #[serde(default)]
    pub robot: Option<String>,
    /// Stop after this many steps...
    #[serde(default)]
    pub steps: Option<u64>,
    /// ...or this much robot time, s, whichever comes first.
    #[serde(default)]
    pub duration: Option<f64>,
    /// Seed of the bridge's sensor noise (and every other random draw).
    #[serde(default)]
    pub seed: u64,
    /// Robot time at which `mode start` is sent, s (the start-up controller
    /// has raised the legs to their posture by then).
    #[serde(default = "default_start_time")]
    pub start_time: f64,
    /// Overrides of the bridge config (the keys of `deploy/bridge.toml`).
    #[serde(default)]
    pub bridge: Option<toml::Table>,
    #[serde(default = "default_surface")]
    pub surface: PluginSpecBody,
    /// The ground model of the planner, the state machine and the estimator.
    #[serde(default = "default_terrain")]
    pub terrain: PluginSpecBody,
    #[serde(default = "default_planner")]
    pub planner: PluginSpecBody,
    #[serde(default = "default_controller")]
    pub controller: PluginSpecBody,
    /// Overrides of the gait parameters (the keys of `/api/v1/params`).
    #[serde(default)]
    pub gait: Option<toml::Table>,
    #[serde(default)]
    pub goal: Option<GoalSection>,
    /// `[[push]]` entries: forces on the robot at a time or a step's phase.
    #[serde(default, rename = "push")]
    pub pushes: Vec<PushSpec>,
}

/// A goal as on the API, with the robot time at which it is set.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSection {
    #[serde(default)]
    pub point: Option<[f64; 2]>,
    #[serde(default)]
    pub velocity: Option<[f64; 2]>,
    #[serde(default)]
    pub waypoints: Option<Vec<crate::api::Waypoint>>,
    /// Robot time at which the goal is set, s (default 0: from the start).
    #[serde(default)]
    pub start_time: f64,
}

fn default_start_time() -> f64 {
    2.0
}
fn spec(kind: &str, params: Value) -> PluginSpecBody {
    PluginSpecBody { kind: kind.into(), params }
}
fn default_surface() -> PluginSpecBody {
    spec("flat", serde_json::json!({"z0": 0.85}))
}
fn default_terrain() -> PluginSpecBody {
    spec("flat", serde_json::json!({"z0": 0.0}))
}
fn default_planner() -> PluginSpecBody {
    spec("newton", serde_json::json!({}))
}
fn default_controller() -> PluginSpecBody {
    spec("wbosc", serde_json::json!({}))
}

/// A scenario resolved: configs built and validated, paths found.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub scenario: Scenario,
    pub robot: Robot,
    pub bridge: BridgeConfig,
    pub gait: GaitParams,
    pub goal: Option<(Goal, f64)>,
}

impl Scenario {
    pub fn from_file(path: &Path) -> Result<(Scenario, PathBuf)> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the scenario {}", path.display()))?;
        let scenario: Scenario =
            toml::from_str(&text).with_context(|| format!("scenario {}", path.display()))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((scenario, dir))
    }

    /// Validates it and builds every config; `dir` is where relative paths start.
    pub fn resolve(self, dir: &Path) -> Result<Resolved> {
        if self.steps.is_none() && self.duration.is_none() {
            bail!("scenario: give `steps` or `duration` (or both: the run ends at the first)");
        }
        if let Some(d) = self.duration
            && !(d.is_finite() && d > 0.0)
        {
            bail!("scenario field `duration`: {d} must be a positive number of seconds");
        }
        if !(self.start_time.is_finite() && self.start_time >= 0.0) {
            bail!("scenario field `start_time`: {} must be ≥ 0 s", self.start_time);
        }
        let robot = self.load_robot(dir)?;
        for (k, p) in self.pushes.iter().enumerate() {
            p.validate(k, &robot)?;
        }
        let bridge = self.bridge_config()?;
        let gait = match &self.gait {
            None => GaitParams::default(),
            Some(t) => {
                let v = serde_json::to_value(t).context("scenario [gait]")?;
                GaitParams::from_json(&v).map_err(|e| anyhow::anyhow!("scenario [gait]: {e}"))?
            }
        };
        let goal = match &self.goal {
            None => None,
            Some(g) => {
                let goal =
                    Goal { point: g.point, velocity: g.velocity, waypoints: g.waypoints.clone() };
                goal.validate().map_err(|e| {
                    anyhow::anyhow!("scenario field `goal.{}`: {}", e.field, e.reason)
                })?;
                if !(g.start_time.is_finite() && g.start_time >= 0.0) {
                    bail!("scenario field `goal.start_time`: {} must be ≥ 0 s", g.start_time);
                }
                Some((goal, g.start_time))
            }
        };
        Ok(Resolved { scenario: self, robot, bridge, gait, goal })
    }

    fn load_robot(&self, dir: &Path) -> Result<Robot> {
        let name = match &self.robot {
            None => return crate::config::ServeConfig::default().load_robot().map_err(Into::into),
            Some(n) => n,
        };
        let as_path = dir.join(name);
        if as_path.is_file() {
            return Robot::load(&as_path).with_context(|| format!("robot {}", as_path.display()));
        }
        // A name: deploy/robots/<name>/<name>.toml, from the scenario's
        // directory up, then from the working directory up.
        let rel = PathBuf::from("deploy/robots").join(name).join(format!("{name}.toml"));
        let starts = [dir.to_path_buf(), std::env::current_dir().unwrap_or_default()];
        for start in starts {
            for up in start.ancestors() {
                let candidate = up.join(&rel);
                if candidate.is_file() {
                    return Robot::load(&candidate)
                        .with_context(|| format!("robot {}", candidate.display()));
                }
            }
        }
        if name == "hume" {
            return crate::config::ServeConfig::default().load_robot().map_err(Into::into);
        }
        bail!(
            "scenario field `robot`: no robot TOML `{name}` (not a file, and no {})",
            rel.display()
        )
    }

    /// The bridge's defaults with the scenario's `[bridge]` table merged in
    /// (tables recursively), the seed applied, lockstep timing.
    fn bridge_config(&self) -> Result<BridgeConfig> {
        let mut base = toml::Table::try_from(BridgeConfig::default()).context("bridge defaults")?;
        if let Some(over) = &self.bridge {
            merge(&mut base, over);
        }
        let mut cfg: BridgeConfig = toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| anyhow::anyhow!("scenario [bridge]: {e}"))?;
        cfg.sensors.seed = self.seed;
        cfg.timing.mode = pointfoot_bridge::config::TimingMode::Lockstep;
        cfg.validate().map_err(|e| anyhow::anyhow!("scenario [bridge]: {e}"))?;
        Ok(cfg)
    }
}

/// Merges `over` into `base`: tables recursively, anything else replaced.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_merge_and_errors_name_the_key() {
        let s: Scenario = toml::from_str(
            "steps = 10\n[bridge]\nsensors = { noise = false }\nactuators = { ideal = true }\n[gait]\nlift = 0.2\n",
        )
        .unwrap();
        let r = s.resolve(Path::new(".")).unwrap();
        assert!(!r.bridge.sensors.noise && r.bridge.actuators.ideal);
        assert_eq!(
            r.bridge.sensors.link_encoder_resolution,
            BridgeConfig::default().sensors.link_encoder_resolution
        );
        assert_eq!(r.gait.lift, 0.2);
        let e = toml::from_str::<Scenario>("steps = 1\nstep = 2\n").unwrap_err();
        assert!(e.to_string().contains("unknown field `step`"), "{e}");
        let s: Scenario = toml::from_str("steps = 1\n[gait]\nlift = -1.0\n").unwrap();
        let e = s.resolve(Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("lift"), "{e}");
        let s: Scenario = toml::from_str("steps = 1\n[bridge]\nsensors = { nois = 1 }\n").unwrap();
        let e = s.resolve(Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("nois"), "{e}");
        let s: Scenario = toml::from_str("seed = 3\n").unwrap();
        assert!(s.resolve(Path::new(".")).unwrap_err().to_string().contains("steps"));
    }

    #[test]
    fn bad_pushes_are_refused_with_their_field() {
        let push = |body: &str| {
            let s: Scenario = toml::from_str(&format!(
                "steps = 10\n[[push]]\ntime = 3.0\nforce = [0.0, 0.0, 0.0]\nduration = 0.1\n[[push]]\n{body}"
            ))
            .unwrap();
            s.resolve(Path::new(".")).map(|r| r.scenario.pushes.len())
        };
        assert_eq!(
            push(
                "phase = \"lift\"\nstep = 4\nat = 0.5\nforce = [0.0, 20.0, 0.0]\nduration = 0.1\n"
            )
            .unwrap(),
            2
        );
        for (body, field) in [
            ("force = [1.0, 0.0, 0.0]\nduration = 0.1\n", "push[1].time"),
            (
                "time = 1.0\nphase = \"lift\"\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\n",
                "push[1].time",
            ),
            ("phase = \"lift\"\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\n", "push[1].step"),
            (
                "phase = \"held\"\nstep = 1\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\n",
                "push[1].phase",
            ),
            ("time = 1.0\nforce = [1.0, 0.0, 0.0]\nduration = 0.0\n", "push[1].duration"),
            (
                "time = 1.0\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\nbody = \"wing\"\n",
                "push[1].body",
            ),
            (
                "phase = \"lift\"\nstep = 1\nat = 1.5\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\n",
                "push[1].at",
            ),
        ] {
            let e = push(body).unwrap_err().to_string();
            assert!(e.contains(field), "{body}: {e}");
        }
    }
}
