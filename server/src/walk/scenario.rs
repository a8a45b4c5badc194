//! A walking scenario (TOML): the robot, how long, the simulated bridge's
//! overrides, the plugins, the gait and the goal. Every key is optional but
//! `steps` or `duration`; unknown keys are refused with their name.
//!
//! The world is named once, in `[terrain]`: it is the ground the feet touch
//! in the simulated bridge (sampled into a heightmap unless it is flat), the
//! ground model of the state machine and the planner, and, raised by
//! `com_height`, the CoM height surface unless `[surface]` names another.
//! With `[elevation_map]` the robot knows that ground only as a surface
//! fitted to a noisy map of it (`super::elevation`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use pointfoot_bridge::BridgeConfig;
use pointfoot_bridge::config::{GroundConfig, PatchConfig};
use pointfoot_control::CONTROLLERS;
use pointfoot_control::tuning::Tuning;
use pointfoot_control::walking::GaitParams;
use pointfoot_model::config::Robot;
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::{HeightSurface, PLANNERS, SURFACES};
use serde::Deserialize;
use serde_json::Value;

use super::elevation::{ElevationMap, FitReport};
use super::push::{PushSpec, RandomPushes};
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
    /// has raised the legs to their posture by then). Default: the robot's
    /// (`[walking] start_time`, or scaled from its model).
    #[serde(default)]
    pub start_time: Option<f64>,
    /// Overrides of the bridge config (the keys of `deploy/bridge.toml`).
    #[serde(default)]
    pub bridge: Option<toml::Table>,
    /// The CoM height surface. Default: `[terrain]` raised by `com_height`.
    #[serde(default)]
    pub surface: Option<PluginSpecBody>,
    /// The ground: the simulated ground (unless `[bridge.terrain.ground]`
    /// gives another, to test an unmodelled world) and the ground model of
    /// the planner, the state machine and the estimator. Its `z0` (or a
    /// grid's heights) is the ground's height: `z0` defaults to 0 here, not
    /// to the plugin's CoM-height default.
    #[serde(default = "default_terrain")]
    pub terrain: PluginSpecBody,
    /// CoM height above the terrain, m, for the default `[surface]`.
    /// Default: the robot's (`[walking] com_height`, or scaled from its model).
    #[serde(default)]
    pub com_height: Option<f64>,
    /// Where a non-flat terrain is sampled for the simulated ground.
    #[serde(default)]
    pub ground_map: GroundMap,
    /// The robot's ground model (and default CoM surface) is a surface
    /// fitted to a noisy elevation map of `[terrain]` instead of the terrain
    /// itself.
    #[serde(default)]
    pub elevation_map: Option<ElevationMap>,
    #[serde(default = "default_planner")]
    pub planner: PluginSpecBody,
    #[serde(default = "default_controller")]
    pub controller: PluginSpecBody,
    /// Overrides of the gait parameters (the keys of `/api/v1/params`).
    #[serde(default)]
    pub gait: Option<toml::Table>,
    #[serde(default)]
    pub goal: Option<GoalSection>,
    /// Radius of a random landing error, m: every planned footstep is moved
    /// by an offset drawn uniformly from a disc of this radius (seeded by
    /// `seed`) before the swing goes there, and the controller is not told.
    /// The paper's hardware walk was limited by such errors.
    #[serde(default)]
    pub foot_placement_error: f64,
    /// `[[friction_patch]]` entries: ground regions with their own friction
    /// coefficient (`center`, `size`, `friction`; the bridge's
    /// `terrain.patches`). The robot is not told.
    #[serde(default, rename = "friction_patch")]
    pub friction_patches: Vec<PatchConfig>,
    /// Fixed sensor errors the robot is not told of (the bridge's
    /// `sensors.orientation_bias` and `sensors.joint_offsets`).
    #[serde(default)]
    pub sensor_bias: Option<SensorBias>,
    /// `[[push]]` entries: forces on the robot at a time or a step's phase.
    #[serde(default, rename = "push")]
    pub pushes: Vec<PushSpec>,
    /// Pushes drawn from `seed` at random points of steps, added to `[[push]]`.
    #[serde(default)]
    pub random_pushes: Option<RandomPushes>,
    /// The control stack dies mid-walk and a new one takes the robot back
    /// from the rope (a server killed and restarted).
    #[serde(default)]
    pub restart: Option<Restart>,
}

/// `[restart]`: at the start of the lift of step `step`, the control stack
/// stops sending commands for `down` s of robot time: the bridge's watchdog
/// damps the joints and the rope harness catches the robot, as when the
/// server process dies. Then a new stack, the scenario's plugins with a
/// fresh estimator and state machine, starts up from where the robot hangs
/// and, the scenario's `start_time` later, is told `mode start`. The walk's
/// step count goes on from where it was.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Restart {
    pub step: u64,
    /// s of robot time without a control stack.
    #[serde(default = "default_down")]
    pub down: f64,
}

fn default_down() -> f64 {
    3.0
}

/// `[sensor_bias]`: calibration errors of the simulated sensors.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorBias {
    /// IMU orientation error, base frame, rotation vector, rad.
    pub orientation: [f64; 3],
    /// Link-encoder offsets in actuator order, rad (empty: none).
    pub joints: Vec<f64>,
}

/// The heightmap a non-flat `[terrain]` becomes in the simulated bridge: a
/// square around the origin; beyond it the edge heights continue.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundMap {
    /// Half the side of the square, m.
    pub half_size: f64,
    /// Node spacing, m (bilinear between nodes: the paper's platform ramp
    /// is met within 0.2 mm at 2 cm).
    pub spacing: f64,
}

impl Default for GroundMap {
    fn default() -> Self {
        Self { half_size: 8.0, spacing: 0.02 }
    }
}

impl GroundMap {
    /// The bridge's ground for `terrain`: a plane when it is flat, else its heightmap.
    pub fn ground(&self, terrain: &dyn HeightSurface) -> Result<GroundConfig> {
        if let Some(height) = terrain.flat_height() {
            return Ok(GroundConfig::Plane { height, slope: [0.0, 0.0] });
        }
        let n = square_nodes("ground_map", self.half_size, self.spacing, 4001)?;
        let origin = [-self.half_size, -self.half_size];
        Ok(GroundConfig::sampled(origin, self.spacing, n, n, |x, y| terrain.height(x, y)))
    }
}

/// Nodes a side of a square grid of `spacing` over ±`half_size`, at most
/// `max`; errors name `<table>.half_size` or `<table>.spacing`.
pub(super) fn square_nodes(table: &str, half_size: f64, spacing: f64, max: usize) -> Result<usize> {
    if !(half_size.is_finite() && half_size > 0.0) {
        bail!("scenario field `{table}.half_size`: {half_size} must be > 0 m");
    }
    let nodes = (2.0 * half_size / spacing).round() + 1.0;
    if !(spacing.is_finite() && spacing > 0.0 && nodes <= max as f64) {
        bail!(
            "scenario field `{table}.spacing`: {spacing} m must be > 0 and give at most {max} nodes a side ({nodes} here)"
        );
    }
    Ok(nodes as usize)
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
    /// Go round the `waypoints` this many times (they must end where they
    /// start): a goal that keeps the robot moving over a bounded terrain.
    #[serde(default)]
    pub repeat: Option<u32>,
}

impl GoalSection {
    /// The waypoints, unrolled `repeat` times.
    fn waypoints(&self) -> Result<Option<Vec<crate::api::Waypoint>>> {
        let Some(n) = self.repeat else {
            return Ok(self.waypoints.clone());
        };
        let Some(w) = &self.waypoints else {
            bail!("scenario field `goal.repeat`: needs `goal.waypoints`");
        };
        let (Some(first), Some(last)) = (w.first(), w.last()) else {
            bail!("scenario field `goal.repeat`: needs `goal.waypoints`");
        };
        if n == 0 || first.point != last.point || w.len() < 2 {
            bail!(
                "scenario field `goal.repeat`: {n} must be ≥ 1 and the waypoints must end where they start"
            );
        }
        let period = last.t - first.t;
        let mut out = w.clone();
        for k in 1..n {
            out.extend(
                w[1..].iter().map(|p| crate::api::Waypoint {
                    t: p.t + f64::from(k) * period,
                    point: p.point,
                }),
            );
        }
        Ok(Some(out))
    }
}

fn spec(kind: &str, params: Value) -> PluginSpecBody {
    PluginSpecBody { kind: kind.into(), params }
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
    /// `start_time` and `com_height` as run (the scenario's or the robot's).
    pub start_time: f64,
    pub com_height: f64,
    pub goal: Option<(Goal, f64)>,
    /// The CoM height surface as run (`[surface]`, or the raised terrain) and built.
    pub surface_spec: PluginSpecBody,
    pub surface: Arc<dyn HeightSurface>,
    /// The robot's ground model as run and built: the terrain (its `z0`
    /// filled), or the surface fitted to its `[elevation_map]`.
    pub terrain_spec: PluginSpecBody,
    pub terrain: Arc<dyn HeightSurface>,
    /// The true ground, `[terrain]` (the same as `terrain` without an
    /// elevation map).
    pub world: Arc<dyn HeightSurface>,
    /// How the elevation map's fit compares with the true terrain.
    pub elevation_fit: Option<FitReport>,
    /// Half the side of the heightmap the terrain became, when it did: the
    /// simulated world matches the terrain only inside it.
    pub ground_map: Option<f64>,
}

fn build_surface(spec: &PluginSpecBody, what: &str) -> Result<Arc<dyn HeightSurface>> {
    SURFACES
        .build(&PluginSpec::with_params(&spec.kind, spec.params.clone()))
        .map(Arc::<dyn HeightSurface>::from)
        .with_context(|| format!("scenario [{what}]"))
}

/// `spec` with its ground height (`z0`, or a grid's heights) raised by `dz`:
/// the CoM surface over a terrain.
pub fn raised(spec: &PluginSpecBody, dz: f64) -> Result<PluginSpecBody> {
    let mut params = spec.with_defaults(&SURFACES);
    if let Some(z0) = params.get_mut("z0").filter(|z| z.is_number()) {
        *z0 = (z0.as_f64().unwrap_or(0.0) + dz).into();
    } else if let Some(Value::Array(rows)) = params.get_mut("heights") {
        for h in rows.iter_mut().filter_map(Value::as_array_mut).flatten() {
            *h = (h.as_f64().unwrap_or(f64::NAN) + dz).into();
        }
    } else {
        bail!(
            "a `{}` terrain has no `z0` or `heights` to raise by the CoM height; give the CoM surface ([surface], or plugins.surface)",
            spec.kind
        );
    }
    Ok(PluginSpecBody { kind: spec.kind.clone(), params })
}

impl Scenario {
    pub fn from_file(path: &Path) -> Result<(Scenario, PathBuf)> {
        Self::from_file_with(path, &[])
    }

    /// [`Scenario::from_file`] with dotted keys set over the file's
    /// (`pointfoot walk --set`, a fleet's grid point).
    pub fn from_file_with(
        path: &Path,
        sets: &[(String, toml::Value)],
    ) -> Result<(Scenario, PathBuf)> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the scenario {}", path.display()))?;
        let mut table: toml::Table =
            toml::from_str(&text).with_context(|| format!("scenario {}", path.display()))?;
        for (key, value) in sets {
            super::fleet::set_path(&mut table, key, value.clone())
                .with_context(|| format!("--set {key}"))?;
        }
        let scenario: Scenario = toml::Value::Table(table)
            .try_into()
            .with_context(|| format!("scenario {}", path.display()))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((scenario, dir))
    }

    /// Validates it and builds every config; `dir` is where relative paths start.
    pub fn resolve(mut self, dir: &Path) -> Result<Resolved> {
        if self.steps.is_none() && self.duration.is_none() {
            bail!("scenario: give `steps` or `duration` (or both: the run ends at the first)");
        }
        if let Some(d) = self.duration
            && !(d.is_finite() && d > 0.0)
        {
            bail!("scenario field `duration`: {d} must be a positive number of seconds");
        }
        let robot = self.load_robot(dir)?;
        let tuning = Tuning::for_robot(&robot)?;
        let start_time = self.start_time.unwrap_or(tuning.start_time);
        if !(start_time.is_finite() && start_time >= 0.0) {
            bail!("scenario field `start_time`: {start_time} must be ≥ 0 s");
        }
        let com_height = self.com_height.unwrap_or(tuning.com_height);
        // Omitted plugin parameters take the robot's figures.
        self.planner = self.planner.with_robot_defaults(&PLANNERS, &tuning.planner);
        self.controller = self.controller.with_robot_defaults(&CONTROLLERS, &tuning.controllers());
        if let Some(s) = &self.surface {
            self.surface = Some(s.with_robot_defaults(&SURFACES, &tuning.surface()));
        }
        for (k, p) in self.pushes.iter().enumerate() {
            p.validate(k, &robot)?;
        }
        if !(self.foot_placement_error.is_finite()
            && (0.0..=0.5).contains(&self.foot_placement_error))
        {
            bail!(
                "scenario field `foot_placement_error`: {} must be a radius in [0, 0.5] m",
                self.foot_placement_error
            );
        }
        let n = robot.config.actuators.len();
        if let Some(b) = &self.sensor_bias
            && !b.joints.is_empty()
            && b.joints.len() != n
        {
            bail!(
                "scenario field `sensor_bias.joints`: {} offsets for {n} actuators (actuator order)",
                b.joints.len()
            );
        }
        if !(com_height.is_finite() && com_height > 0.0) {
            bail!("scenario field `com_height`: {com_height} must be > 0 m");
        }
        let mut terrain_spec = self.terrain.clone();
        if terrain_spec.params.is_null() {
            terrain_spec.params = Value::Object(serde_json::Map::new());
        }
        let has_z0 = terrain_spec.with_defaults(&SURFACES).get("z0").is_some();
        if let Value::Object(m) = &mut terrain_spec.params
            && has_z0
        {
            m.entry("z0").or_insert(0.0.into());
        }
        let world = build_surface(&terrain_spec, "terrain")?;
        let (terrain, terrain_spec, surface_spec, surface, elevation_fit) = match &self
            .elevation_map
        {
            None => {
                let surface_spec = match &self.surface {
                    Some(s) => s.clone(),
                    None => raised(&terrain_spec, com_height)?,
                };
                let surface = build_surface(&surface_spec, "surface")?;
                (world.clone(), terrain_spec, surface_spec, surface, None)
            }
            Some(map) => {
                let (ground, report) = map.fit(world.as_ref(), dir, self.seed)?;
                let as_spec = |f: &pointfoot_plugins::surface::Fitted| -> Result<PluginSpecBody> {
                    Ok(spec("fitted", serde_json::to_value(f).context("scenario [elevation_map]")?))
                };
                let (surface_spec, surface): (_, Arc<dyn HeightSurface>) = match &self.surface {
                    Some(s) => (s.clone(), build_surface(s, "surface")?),
                    None => {
                        let mut raised = ground.clone();
                        raised.z0 += com_height;
                        (as_spec(&raised)?, Arc::new(raised))
                    }
                };
                let terrain_spec = as_spec(&ground)?;
                (
                    Arc::new(ground) as Arc<dyn HeightSurface>,
                    terrain_spec,
                    surface_spec,
                    surface,
                    Some(report),
                )
            }
        };
        let ground = match self.bridge_sets("terrain", "ground") {
            true => None,
            false => Some(self.ground_map.ground(world.as_ref())?),
        };
        let ground_map = match ground {
            Some(GroundConfig::Heightmap { .. }) => Some(self.ground_map.half_size),
            _ => None,
        };
        let mut bridge = self.bridge_config(&robot, ground)?;
        if !self.bridge_sets("initial", "base_position") {
            // The robot hangs in its harness above the ground it starts over.
            let [x, y, z] = &mut bridge.initial.base_position;
            *z += world.height(*x, *y);
        }
        let gait = match &self.gait {
            None => tuning.gait,
            Some(t) => {
                let v = serde_json::to_value(t).context("scenario [gait]")?;
                tuning.gait.merged(&v).map_err(|e| anyhow::anyhow!("scenario [gait]: {e}"))?
            }
        };
        if let Some(r) = &self.restart
            && !(r.down.is_finite() && (0.0..=600.0).contains(&r.down))
        {
            bail!("scenario field `restart.down`: {} must be within [0, 600] s", r.down);
        }
        if let Some(random) = &self.random_pushes {
            let drawn = random.expand(self.seed, &gait)?;
            let first = self.pushes.len();
            for (k, p) in drawn.iter().enumerate() {
                p.validate(first + k, &robot)
                    .with_context(|| format!("scenario [random_pushes], push {k}"))?;
            }
            self.pushes.extend(drawn);
            // Drawn once: a resolved scenario resolves again to the same pushes.
            self.random_pushes = None;
        }
        let goal = match &self.goal {
            None => None,
            Some(g) => {
                let goal = Goal { point: g.point, velocity: g.velocity, waypoints: g.waypoints()? };
                goal.validate().map_err(|e| {
                    anyhow::anyhow!("scenario field `goal.{}`: {}", e.field, e.reason)
                })?;
                if !(g.start_time.is_finite() && g.start_time >= 0.0) {
                    bail!("scenario field `goal.start_time`: {} must be ≥ 0 s", g.start_time);
                }
                Some((goal, g.start_time))
            }
        };
        Ok(Resolved {
            scenario: self,
            robot,
            bridge,
            gait,
            start_time,
            com_height,
            goal,
            surface_spec,
            surface,
            terrain_spec,
            terrain,
            world,
            elevation_fit,
            ground_map,
        })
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

    /// Whether `[bridge.<table>.<key>]` is given.
    fn bridge_sets(&self, table: &str, key: &str) -> bool {
        self.bridge
            .as_ref()
            .and_then(|b| b.get(table))
            .and_then(|t| t.as_table())
            .is_some_and(|t| t.contains_key(key))
    }

    /// The bridge's defaults with the scenario's `[bridge]` table merged in
    /// (tables recursively), the terrain's ground (unless the table gives
    /// one), the seed applied, lockstep timing.
    fn bridge_config(&self, robot: &Robot, ground: Option<GroundConfig>) -> Result<BridgeConfig> {
        let base = BridgeConfig::for_robot(robot)?;
        let mut cfg = match &self.bridge {
            Some(over) => base.merged(over, "scenario [bridge]")?,
            None => base,
        };
        if let Some(g) = ground {
            cfg.terrain.ground = g;
        }
        cfg.terrain.patches.extend(self.friction_patches.iter().cloned());
        if let Some(b) = &self.sensor_bias {
            cfg.sensors.orientation_bias = b.orientation;
            cfg.sensors.joint_offsets = b.joints.clone();
        }
        cfg.sensors.seed = self.seed;
        cfg.timing.mode = pointfoot_bridge::config::TimingMode::Lockstep;
        cfg.validate().map_err(|e| anyhow::anyhow!("scenario [bridge]: {e}"))?;
        Ok(cfg)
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

    /// A one-step scenario with `body` appended, resolved.
    fn resolve(body: &str) -> Result<Resolved> {
        toml::from_str::<Scenario>(&format!("steps = 1\n{body}"))?.resolve(Path::new("."))
    }

    const PLATFORM: &str = "[terrain]\nkind = \"platform\"\nparams = { rise = 0.07, start = 0.5, ramp = 0.3, top = 0.6 }\n";

    /// `[terrain]` is named once: its `z0` is the ground (0 unless given),
    /// the CoM surface is it raised by `com_height`, the bridge's ground is
    /// its heightmap (a plane when flat) unless `[bridge.terrain.ground]`
    /// gives another, and the robot starts above it.
    #[test]
    fn the_terrain_is_the_ground_the_surface_and_the_bridge_world() {
        let r = resolve(PLATFORM).unwrap();
        assert_eq!(r.terrain_spec.params["z0"], 0.0);
        assert_eq!(r.surface_spec.params["z0"], 0.85);
        let start = BridgeConfig::default().initial.base_position;
        assert_eq!(r.bridge.initial.base_position, start, "the platform starts at 0.5 m");
        let world = pointfoot_bridge::terrain::Terrain::new(&r.bridge.terrain);
        for x in [-1.0, 0.3, 0.55, 0.65, 0.75, 1.0, 1.5, 1.62, 3.0] {
            let ground = r.terrain.height(x, 0.1);
            assert!((r.surface.height(x, 0.1) - ground - 0.85).abs() < 1e-12, "{x}");
            // Bilinear at 2 cm: the ramp's curvature 3.8 m⁻¹ gives 0.2 mm.
            assert!((world.height(x, 0.1).unwrap() - ground).abs() < 2e-4, "{x}");
        }
        let r = resolve("com_height = 0.5\n").unwrap();
        assert_eq!(r.surface.flat_height(), Some(0.5));
        assert!(matches!(r.bridge.terrain.ground, GroundConfig::Plane { height: 0.0, .. }));
        let r =
            resolve("[terrain]\nkind = \"plane\"\nparams = { z0 = 0.2, slope_x = 0.1 }\n").unwrap();
        assert!((r.bridge.initial.base_position[2] - start[2] - 0.2).abs() < 1e-12);
        assert!(matches!(r.bridge.terrain.ground, GroundConfig::Heightmap { .. }));
        let own = "[bridge.terrain.ground]\nkind = \"plane\"\nheight = 0.0\nslope = [0.0, 0.0]\n";
        let r = resolve(&format!("{PLATFORM}{own}")).unwrap();
        assert!(matches!(r.bridge.terrain.ground, GroundConfig::Plane { .. }));
        assert!(r.terrain.flat_height().is_none());
        let r = resolve("[terrain]\nkind = \"grid\"\nparams = { origin = [0.0, 0.0], spacing = 1.0, heights = [[0.0, 0.1], [0.2, 0.3]] }\n").unwrap();
        assert!((r.surface.height(0.5, 0.5) - r.terrain.height(0.5, 0.5) - 0.85).abs() < 1e-12);
    }

    /// Closed waypoints go round `repeat` times.
    #[test]
    fn a_repeated_goal_goes_round_its_waypoints() {
        let circle = "[goal]\nrepeat = 3\nwaypoints = [{ t = 0.0, point = [0.0, 0.0] }, { t = 2.0, point = [1.0, 0.0] }, { t = 4.0, point = [0.0, 0.0] }]\n";
        let goal = resolve(circle).unwrap().goal.unwrap().0;
        assert_eq!(goal.waypoints.as_ref().unwrap().len(), 7);
        assert_eq!(goal.position_at(10.0), [1.0, 0.0]);
    }

    /// Friction patches and sensor biases land in the bridge's config.
    #[test]
    fn patches_and_sensor_biases_reach_the_bridge() {
        let r = resolve("[[friction_patch]]\ncenter = [1.0, 0.0]\nsize = [1.0, 2.0]\nfriction = 0.2\n[sensor_bias]\norientation = [0.0, 0.02, 0.0]\njoints = [0.01, 0.0, 0.0, 0.0, 0.0, -0.01]\n").unwrap();
        assert_eq!(r.bridge.terrain.patches.len(), 1);
        assert_eq!(r.bridge.terrain.patches[0].friction, 0.2);
        assert_eq!(r.bridge.sensors.orientation_bias, [0.0, 0.02, 0.0]);
        assert_eq!(r.bridge.sensors.joint_offsets[5], -0.01);
    }

    /// With `[elevation_map]` the bridge's feet touch the true waves while the
    /// robot's ground model is the fit to the noisy map, and its CoM surface
    /// that fit raised by `com_height`. Oracle: the waves themselves; 5 mm of
    /// noise on a 5 cm map leaves the fit within 1.5 mm RMS and 5 mm max
    /// (the plugin's own table has the trade-off against λ); the samples'
    /// residual is the noise.
    #[test]
    fn an_elevation_map_is_fitted_and_the_world_stays_true() {
        let waves =
            "[terrain]\nkind = \"waves\"\nparams = { amplitude = 0.03, kx = 3.0, ky = 3.0 }\n";
        let map = "[elevation_map]\nhalf_size = 1.0\nnoise = 0.005\n";
        let r = resolve(&format!("seed = 3\n{waves}{map}")).unwrap();
        let fit = r.elevation_fit.unwrap();
        assert_eq!(fit.samples, 41 * 41);
        assert!(fit.truth_rms < 1.5e-3 && fit.truth_max < 5e-3, "{fit:?}");
        assert!((fit.sample_rms - 0.005).abs() < 0.0008, "{fit:?}");
        assert_eq!(r.terrain_spec.kind, "fitted");
        let (x, y) = (0.3, -0.2);
        let truth = r.world.height(x, y);
        assert!((r.terrain.height(x, y) - truth).abs() < 5e-3);
        assert!((r.surface.height(x, y) - r.terrain.height(x, y) - 0.85).abs() < 1e-12);
        let world = pointfoot_bridge::terrain::Terrain::new(&r.bridge.terrain);
        assert!(
            (world.height(x, y).unwrap() - truth).abs() < 2e-4,
            "the bridge has the true waves"
        );
        // The same map again: the noise is seeded.
        let again = resolve(&format!("seed = 3\n{waves}{map}")).unwrap();
        assert_eq!(again.elevation_fit.unwrap(), fit);
        // Without noise the fit is the penalty's bias only.
        let exact = resolve(&format!("{waves}[elevation_map]\nhalf_size = 1.0\n")).unwrap();
        assert!(exact.elevation_fit.unwrap().truth_rms < fit.truth_rms);
    }

    /// The new scenario entries refuse bad values with the field's name.
    #[test]
    fn bad_world_entries_are_refused_with_their_field() {
        let open = "[goal]\nrepeat = 2\nwaypoints = [{ t = 0.0, point = [0.0, 0.0] }, { t = 2.0, point = [1.0, 0.0] }]\n";
        let small_map = format!("[ground_map]\nspacing = 0.0001\n{PLATFORM}");
        for (body, field) in [
            ("[goal]\nrepeat = 2\npoint = [1.0, 0.0]\n", "goal.repeat"),
            (open, "goal.repeat"),
            ("[sensor_bias]\njoints = [0.01]\n", "sensor_bias.joints"),
            (
                "[[friction_patch]]\ncenter = [0.0, 0.0]\nsize = [0.0, 1.0]\nfriction = 0.2\n",
                "patches[0].size",
            ),
            ("com_height = -1.0\n", "com_height"),
            (small_map.as_str(), "ground_map.spacing"),
            ("foot_placement_error = 0.9\n", "foot_placement_error"),
            ("[elevation_map]\nnoise = 0.5\n", "elevation_map.noise"),
            ("[elevation_map]\nspacing = 0.001\n", "elevation_map.spacing"),
            ("[elevation_map]\nknot_spacing = -1.0\n", "knot_spacing"),
            ("[elevation_map]\nfile = \"no-such-map.txt\"\n", "elevation_map.file"),
        ] {
            let e = format!("{:#}", resolve(body).unwrap_err());
            assert!(e.contains(field), "{body}: {e}");
        }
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
