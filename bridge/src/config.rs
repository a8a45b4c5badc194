//! The bridge config (TOML). Every key has a default; `deploy/bridge.toml`
//! lists them all with their meaning. [`BridgeConfig::validate`] checks
//! ranges and names the offending key.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::BridgeError;
use pointfoot_model::config::Robot;

/// Merges `over` into `base`: tables recursively, anything else replaced.
pub fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Everything the simulated hardware needs besides the robot description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Robot config (TOML, model crate format), relative to the bridge config file.
    pub robot: PathBuf,
    pub physics: PhysicsConfig,
    pub contact: ContactConfig,
    pub terrain: TerrainConfig,
    pub actuators: ActuatorConfig,
    pub sensors: SensorConfig,
    pub harness: HarnessConfig,
    pub faults: FaultConfig,
    pub watchdog: WatchdogConfig,
    pub timing: TimingConfig,
    pub initial: InitialConfig,
    pub network: NetworkConfig,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            robot: PathBuf::from("robots/hume/hume.toml"),
            physics: PhysicsConfig::default(),
            contact: ContactConfig::default(),
            terrain: TerrainConfig::default(),
            actuators: ActuatorConfig::default(),
            sensors: SensorConfig::default(),
            harness: HarnessConfig::default(),
            faults: FaultConfig::default(),
            watchdog: WatchdogConfig::default(),
            timing: TimingConfig::default(),
            initial: InitialConfig::default(),
            network: NetworkConfig::default(),
        }
    }
}

/// Time integration of the multibody.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Physics step, s (10 kHz by default).
    pub dt: f64,
    pub integrator: Integrator,
    /// Hard stops at the joint position limits (a one-sided spring-damper).
    pub joint_stops: bool,
    /// Stiffness of a joint stop, N·m/rad.
    pub stop_stiffness: f64,
    /// Damping of a joint stop, N·m·s/rad (acts only while in the stop).
    pub stop_damping: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt: 1e-4,
            integrator: Integrator::SemiImplicitEuler,
            joint_stops: true,
            stop_stiffness: 2000.0,
            stop_damping: 20.0,
        }
    }
}

/// How a step advances `(q, v)` on SE(3) × Rⁿ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// `v ← v + a dt`, then `q ← q ⊕ v dt` (SE(3) exponential): symplectic,
    /// one ABA per step, bounded energy error. The default.
    SemiImplicitEuler,
    /// Classical RK4 with the SE(3) exponential at each stage; four ABAs per
    /// step, for cross-checks and energy audits. Contacts and actuators are
    /// held constant over the step.
    Rk4,
}

/// Compliant point contact (Hunt-Crossley normal, anchored Coulomb friction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Normal stiffness k in `f = k δⁿ (1 + 3/2 α δ̇)`, N/mⁿ.
    pub stiffness: f64,
    /// Exponent n (1.5 is Hertz for a sphere).
    pub exponent: f64,
    /// Hunt-Crossley dissipation α, s/m.
    pub dissipation: f64,
    /// Stiffness of the tangential anchor spring that models sticking, N/m.
    pub tangential_stiffness: f64,
    /// Damping of the anchor spring, N·s/m.
    pub tangential_damping: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            stiffness: 5.0e6,
            exponent: 1.5,
            dissipation: 3.0,
            tangential_stiffness: 1.0e5,
            tangential_damping: 300.0,
        }
    }
}

/// The ground under the robot: a plane or heightmap, plus boxes on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    pub ground: GroundConfig,
    /// Coulomb friction coefficient of the ground.
    pub friction: f64,
    /// Axis-aligned boxes standing on the ground (the paper's platform).
    pub boxes: Vec<BoxConfig>,
    /// Regions of the ground with their own friction coefficient (a wet or
    /// polished patch); the ground's shape is unchanged. The last patch
    /// containing a point wins.
    #[serde(default)]
    pub patches: Vec<PatchConfig>,
}

/// A friction patch: an axis-aligned rectangle of the ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchConfig {
    /// Centre (x, y), m.
    pub center: [f64; 2],
    /// Size (x, y), m.
    pub size: [f64; 2],
    /// Coulomb friction coefficient inside it.
    pub friction: f64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            ground: GroundConfig::Plane { height: 0.0, slope: [0.0, 0.0] },
            friction: 0.8,
            boxes: Vec::new(),
            patches: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GroundConfig {
    /// No ground at all (free flight).
    None,
    /// `z = height + slope[0] x + slope[1] y`.
    Plane { height: f64, slope: [f64; 2] },
    /// Heights on a regular grid, bilinear between nodes.
    /// `heights[i][j]` is at `(origin[0] + j·spacing, origin[1] + i·spacing)`.
    Heightmap { origin: [f64; 2], spacing: f64, heights: Vec<Vec<f64>> },
}

impl GroundConfig {
    /// The heightmap of `height(x, y)` on `rows × cols` nodes from `origin`:
    /// how a ground described as a function (a height surface) becomes
    /// terrain the feet touch. Bilinear between nodes, so a C² function is
    /// met within max(|hxx| + |hyy|)·spacing²/8.
    pub fn sampled(
        origin: [f64; 2],
        spacing: f64,
        rows: usize,
        cols: usize,
        height: impl Fn(f64, f64) -> f64,
    ) -> GroundConfig {
        let heights = (0..rows)
            .map(|i| {
                let y = origin[1] + i as f64 * spacing;
                (0..cols).map(|j| height(origin[0] + j as f64 * spacing, y)).collect()
            })
            .collect();
        GroundConfig::Heightmap { origin, spacing, heights }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxConfig {
    /// Centre of the footprint (x, y), m.
    pub center: [f64; 2],
    /// Footprint size (x, y), m.
    pub size: [f64; 2],
    /// Height of the top face above z = 0, m.
    pub height: f64,
    /// Friction coefficient of the top face.
    #[serde(default = "default_friction")]
    pub friction: f64,
}

fn default_friction() -> f64 {
    0.8
}

/// The actuators and the embedded torque loop of the series elastic ones
/// (BRIEF §5). Which joint has which drive is the robot config's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// Apply the commanded torque at the joint directly (no motor, spring or
    /// loop, no drive friction or torque limit): torque sources. The joint
    /// stops are the mechanism's and stay (`physics.joint_stops`), and so does
    /// a geared joint's reflected rotor inertia, part of the multibody.
    pub ideal: bool,
    /// Rate of the embedded joint loop (a SEA's torque loop, a geared motor's
    /// torque update), Hz; the physics rate must be a multiple.
    pub loop_rate: f64,
    /// Gains for SEA joints commanded as stance (low torque gains).
    pub stance: TorqueGains,
    /// Gains for SEA joints commanded as swing (high torque gains). A geared
    /// joint has no torque loop and ignores the schedule.
    pub swing: TorqueGains,
    /// Link damping applied in damping mode (watchdog, e-stop), N·m·s/rad.
    pub safe_damping: f64,
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        Self {
            ideal: false,
            loop_rate: 10_000.0,
            stance: TorqueGains { kp: 2.0, damping_ratio: 0.7, ki_fraction: 0.05 },
            swing: TorqueGains { kp: 8.0, damping_ratio: 0.7, ki_fraction: 0.05 },
            safe_damping: 8.0,
        }
    }
}

/// Torque-loop gains in passivity-safe form: the motor-velocity damping and
/// the integral gain follow from these and the actuator's figures, so no
/// setting can make the loop active (Vallery et al. 2007; see [`crate::sea`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueGains {
    /// Proportional gain on the spring-torque error (dimensionless, ≥ 0).
    pub kp: f64,
    /// Damping ratio of the closed torque loop with the link locked (> 0).
    pub damping_ratio: f64,
    /// Integral gain as a fraction of the passivity bound `(1 + kp) B / Jm`, in [0, 1].
    pub ki_fraction: f64,
}

/// Sensor models. Noise is drawn from a ChaCha generator seeded with `seed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    pub seed: u64,
    /// Master switch for every noise and bias below (quantization stays).
    pub noise: bool,
    /// Link-side encoder resolution, rad per count.
    pub link_encoder_resolution: f64,
    /// Motor-side encoder resolution (joint side), rad per count.
    pub motor_encoder_resolution: f64,
    /// Standard deviation of the IMU orientation error, rad (per axis).
    pub orientation_noise: f64,
    /// Gyro white noise, rad/s (std).
    pub gyro_noise: f64,
    /// Gyro constant bias, rad/s (std of the bias drawn at start).
    pub gyro_bias: f64,
    /// Accelerometer white noise, m/s² (std).
    pub accel_noise: f64,
    /// Accelerometer constant bias, m/s² (std of the bias drawn at start).
    pub accel_bias: f64,
    /// Joint and motor velocity noise, rad/s (std).
    pub velocity_noise: f64,
    /// Spring-torque sensing noise, N·m (std).
    pub torque_noise: f64,
    /// Foot switch threshold on the normal force, N.
    pub contact_threshold: f64,
    /// A fixed IMU orientation error (a mounting or calibration error,
    /// base frame, rotation vector), rad; applied with or without `noise`.
    pub orientation_bias: [f64; 3],
    /// Fixed link-encoder offsets in actuator order (a calibration error),
    /// rad; empty: none. Applied with or without `noise`.
    pub joint_offsets: Vec<f64>,
}

impl Default for SensorConfig {
    fn default() -> Self {
        use std::f64::consts::TAU;
        Self {
            seed: 0,
            noise: true,
            link_encoder_resolution: TAU / f64::from(1u32 << 14),
            motor_encoder_resolution: TAU / f64::from(1u32 << 17),
            orientation_noise: 0.002,
            gyro_noise: 0.005,
            gyro_bias: 0.002,
            accel_noise: 0.05,
            accel_bias: 0.02,
            velocity_noise: 0.01,
            torque_noise: 0.05,
            contact_threshold: 20.0,
            orientation_bias: [0.0; 3],
            joint_offsets: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HarnessMode {
    /// Stiff 6-DoF spring-damper holding the torso at its anchor pose.
    Held,
    /// Slack until the base drops below `rope_height`, then catches (a fall).
    Rope,
    /// Nothing attached.
    Free,
}

/// The paper's harness; the mode can be switched at run time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HarnessConfig {
    pub mode: HarnessMode,
    /// Held anchor position of the base (world), m; the orientation anchor is upright, yaw 0.
    pub anchor: [f64; 3],
    pub held_stiffness: f64,
    pub held_damping: f64,
    pub held_rotational_stiffness: f64,
    pub held_rotational_damping: f64,
    /// Base height below which the rope catches, m.
    pub rope_height: f64,
    pub rope_stiffness: f64,
    pub rope_damping: f64,
    /// Speed of the held anchor when lowering or raising the robot, m/s.
    pub lower_speed: f64,
    /// A release fades the hold out over this time, then the rope is slack, s.
    pub release_time: f64,
}

impl Default for HarnessConfig {
    fn default() -> Self {
        Self {
            mode: HarnessMode::Held,
            anchor: [0.0, 0.0, 1.0],
            held_stiffness: 20_000.0,
            held_damping: 1_000.0,
            held_rotational_stiffness: 2_000.0,
            held_rotational_damping: 100.0,
            rope_height: 0.6,
            rope_stiffness: 5_000.0,
            rope_damping: 400.0,
            lower_speed: 0.1,
            release_time: 0.1,
        }
    }
}

/// Faults active from the start; all can be changed at run time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Sensor delay, in control periods.
    pub sensor_delay: usize,
    /// Probability that a state sample is dropped, in [0, 1).
    pub drop_probability: f64,
    /// Command latency, in control periods.
    pub command_latency: usize,
    /// Faults of the Zenoh link between the bridge node and the server
    /// (`pointfoot bridge` only: an embedded bridge has no link).
    pub link: LinkFaults,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            sensor_delay: 0,
            drop_probability: 0.0,
            command_latency: 0,
            link: LinkFaults::default(),
        }
    }
}

/// What goes wrong on a lossy link, per direction (`[faults.link.state]`,
/// `[faults.link.command]`), as the bridge node applies it to the messages
/// it sends (states) and receives (commands). All zero is a perfect link.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkFaults {
    pub state: DirectionFaults,
    pub command: DirectionFaults,
    /// Seed of the fault draws (a run is reproducible up to thread timing).
    pub seed: u64,
}

/// Faults of one direction of the link. Each message draws independently.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DirectionFaults {
    /// Probability that a message is lost, in [0, 1).
    pub drop: f64,
    /// Probability that a message arrives twice, in [0, 1].
    pub duplicate: f64,
    /// Probability that a message is held back `reorder_ms`, so that the
    /// ones after it overtake it, in [0, 1].
    pub reorder: f64,
    /// How long a reordered message is held, ms.
    pub reorder_ms: f64,
    /// Delay of every message, ms.
    pub delay_ms: f64,
    /// Probability, per message, that the link stalls for `spike_ms`: that
    /// message and every one after it until the stall ends wait, in order
    /// (a latency spike, as a congested or retransmitting link gives).
    pub spike_probability: f64,
    /// Length of a stall, ms.
    pub spike_ms: f64,
}

/// Longest delay, stall or hold the link faults accept, ms.
pub const MAX_LINK_DELAY_MS: f64 = 1000.0;

impl DirectionFaults {
    /// Whether this direction passes every message untouched.
    pub fn is_perfect(&self) -> bool {
        self.drop == 0.0
            && self.duplicate == 0.0
            && self.reorder == 0.0
            && self.delay_ms == 0.0
            && self.spike_probability == 0.0
    }

    fn validate(&self, field: &str) -> Result<(), BridgeError> {
        for (name, p, below_one) in [
            ("drop", self.drop, true),
            ("duplicate", self.duplicate, false),
            ("reorder", self.reorder, false),
            ("spike_probability", self.spike_probability, false),
        ] {
            let ok = p.is_finite() && p >= 0.0 && if below_one { p < 1.0 } else { p <= 1.0 };
            if !ok {
                let range = if below_one { "[0, 1)" } else { "[0, 1]" };
                return Err(BridgeError::config(
                    format!("{field}.{name}"),
                    format!("{p} must be in {range}"),
                ));
            }
        }
        for (name, ms) in [
            ("reorder_ms", self.reorder_ms),
            ("delay_ms", self.delay_ms),
            ("spike_ms", self.spike_ms),
        ] {
            if !(ms.is_finite() && (0.0..=MAX_LINK_DELAY_MS).contains(&ms)) {
                return Err(BridgeError::config(
                    format!("{field}.{name}"),
                    format!("{ms} must be in [0, {MAX_LINK_DELAY_MS}] ms"),
                ));
            }
        }
        Ok(())
    }
}

impl LinkFaults {
    /// Whether both directions are perfect.
    pub fn is_perfect(&self) -> bool {
        self.state.is_perfect() && self.command.is_perfect()
    }

    /// Checks every probability and duration; `field` prefixes the names
    /// (`faults.link` in a config file, `disturbance` on the wire).
    pub fn validate(&self, field: &str) -> Result<(), BridgeError> {
        self.state.validate(&format!("{field}.state"))?;
        self.command.validate(&format!("{field}.command"))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// No fresh command for this long (simulated time) → damping, s.
    pub timeout: f64,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self { timeout: 0.020 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimingMode {
    /// One control period per command: deterministic, as fast as the client.
    Lockstep,
    /// Paced to the wall clock. `real_time` is accepted too, as the server spells it.
    #[serde(alias = "real_time")]
    Realtime,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    pub mode: TimingMode,
    /// Control period (state published, command consumed), s.
    pub control_period: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self { mode: TimingMode::Lockstep, control_period: 0.001 }
    }
}

/// The state at start (and after a reset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialConfig {
    /// Base position, m.
    pub base_position: [f64; 3],
    /// Base orientation quaternion (x, y, z, w).
    pub base_orientation: [f64; 4],
    /// Joint positions in actuator order, rad (empty: all zero).
    pub joints: Vec<f64>,
}

impl Default for InitialConfig {
    fn default() -> Self {
        Self {
            base_position: [0.0, 0.0, 1.0],
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            joints: vec![0.0, -0.436, 0.96, 0.0, -0.436, 0.96],
        }
    }
}

/// Where the Zenoh node listens and connects (plain data: this crate has no
/// Zenoh dependency). Multicast scouting is always off; endpoints must be
/// explicit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// Key-expression namespace; empty means the robot config's name.
    pub namespace: String,
    /// Zenoh mode: "peer" or "client".
    pub mode: String,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Endpoints to connect to (the server listens on tcp/127.0.0.1:7447).
    pub connect: Vec<String>,
    /// A Zenoh JSON5 config replacing `mode`, `listen` and `connect` (for TLS,
    /// user/password auth, routers); multicast scouting is forced off. Relative
    /// to this file. Empty: the three keys above.
    pub zenoh_config: PathBuf,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        Self {
            namespace: String::new(),
            mode: "peer".into(),
            listen: vec!["tcp/127.0.0.1:7448".into()],
            connect: vec!["tcp/127.0.0.1:7447".into()],
            zenoh_config: PathBuf::new(),
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), BridgeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(BridgeError::config(field, format!("{v} must be finite and > 0")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), BridgeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(BridgeError::config(field, format!("{v} must be finite and ≥ 0")))
    }
}

impl TorqueGains {
    pub fn validate(&self, field: &str) -> Result<(), BridgeError> {
        non_negative(&format!("{field}.kp"), self.kp)?;
        positive(&format!("{field}.damping_ratio"), self.damping_ratio)?;
        if !(0.0..=1.0).contains(&self.ki_fraction) {
            return Err(BridgeError::config(
                format!("{field}.ki_fraction"),
                format!("{} must be in [0, 1] (above 1 the loop is not passive)", self.ki_fraction),
            ));
        }
        Ok(())
    }
}

/// Hume's [`Robot::rotor_to_link_inertia`] (its knees), rounded up: at or
/// below it a robot's swing keeps the default gain.
const HUME_ROTOR_TO_LINK: f64 = 3.71;

impl BridgeConfig {
    /// The defaults for `robot`: what depends on the robot's size (the
    /// harness, the first pose, the foot's contact stiffness and switch
    /// threshold, the joint stops and damping, the torque sensor's noise,
    /// the SEAs' swing gain)
    /// scaled from its model, as Hume's rig in Hume's units (lengths in leg
    /// lengths L, forces in Mg, times in √(L/g)), then the robot config's
    /// own `[simulation]` table over them.
    pub fn for_robot(robot: &Robot) -> Result<BridgeConfig, BridgeError> {
        let d = robot.dimensions()?;
        let (l, m) = (d.leg_length, d.mass);
        let (mg, tq, rate, v) = (d.force(), d.torque(), 1.0 / d.time(), d.velocity());
        let ml2 = m * l * l;
        let mut cfg = BridgeConfig::default();
        let h = &mut cfg.harness;
        h.anchor = [0.0, 0.0, 1.114 * l];
        h.rope_height = 0.669 * l;
        h.held_stiffness = 78.3 * mg / l;
        h.held_damping = 12.94 * m * rate;
        h.held_rotational_stiffness = 9.72 * tq;
        h.held_rotational_damping = 1.607 * ml2 * rate;
        h.rope_stiffness = 19.57 * mg / l;
        h.rope_damping = 5.18 * m * rate;
        h.lower_speed = 0.0337 * v;
        cfg.initial.base_position = [0.0, 0.0, 1.114 * l];
        cfg.initial.joints = robot.posture_joints();
        cfg.sensors.contact_threshold = 0.0872 * mg;
        cfg.sensors.torque_noise = 2.43e-4 * tq;
        cfg.actuators.safe_damping = 0.1286 * ml2 * rate;
        cfg.physics.stop_stiffness = 9.72 * tq;
        cfg.physics.stop_damping = 0.3215 * ml2 * rate;
        // Hunt-Crossley: the same penetration under the robot's weight, in L.
        cfg.contact.stiffness = 18535.0 * mg / l.powf(1.5);
        cfg.contact.tangential_stiffness = 391.0 * mg / l;
        cfg.contact.tangential_damping = 3.88 * m * rate;
        // The swing gain makes the rotors look as light against the leg as
        // Hume's do at its 8 (its knees' rotors are 3.71 times the shank's
        // inertia): with Hume's gain a leg lighter against its rotors lags
        // its swing, and the robot falls in a few steps where torque
        // sources or geared drives of the same rotors walk (docs/walking.md,
        // "Generated robots").
        if let Some(ratio) = robot.rotor_to_link_inertia() {
            let swing = &mut cfg.actuators.swing;
            swing.kp = ((1.0 + swing.kp) * ratio / HUME_ROTOR_TO_LINK - 1.0).max(swing.kp);
        }
        let name = format!("robot {} [simulation]", robot.config.name);
        cfg.merged(&robot.config.simulation, &name)
    }

    /// This config with the keys of `over` replaced (tables merged
    /// recursively), validated; `what` names `over` in errors.
    pub fn merged(&self, over: &toml::Table, what: &str) -> Result<BridgeConfig, BridgeError> {
        let parse = |e: &dyn std::fmt::Display| BridgeError::Parse {
            file: what.to_owned(),
            reason: e.to_string(),
        };
        let mut base = toml::Table::try_from(self).map_err(|e| parse(&e))?;
        merge(&mut base, over);
        let cfg: BridgeConfig = toml::Value::Table(base).try_into().map_err(|e| parse(&e))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parses a TOML file; the robot path is made relative to the file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<BridgeConfig, BridgeError> {
        Self::from_file_over(path, &BridgeConfig::default())
    }

    /// Parses a TOML file over `base` (a robot's defaults, from
    /// [`BridgeConfig::for_robot`]); the robot path is made relative to the file.
    pub fn from_file_over(
        path: impl AsRef<Path>,
        base: &BridgeConfig,
    ) -> Result<BridgeConfig, BridgeError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| BridgeError::Parse { file: file.clone(), reason: e.to_string() })?;
        let table: toml::Table = toml::from_str(&text)
            .map_err(|e| BridgeError::Parse { file: file.clone(), reason: e.to_string() })?;
        let mut cfg = base.merged(&table, &file)?;
        if let Some(dir) = path.parent() {
            if cfg.robot.is_relative() {
                cfg.robot = dir.join(&cfg.robot);
            }
            let z = &mut cfg.network.zenoh_config;
            if !z.as_os_str().is_empty() && z.is_relative() {
                *z = dir.join(&*z);
            }
        }
        Ok(cfg)
    }

    /// The robot config the file names (`robot`), before the rest is read:
    /// its defaults are the base the file goes over.
    pub fn robot_path(path: impl AsRef<Path>) -> Result<PathBuf, BridgeError> {
        Ok(Self::from_file(path)?.robot)
    }

    pub fn from_toml_str(text: &str, file: &str) -> Result<BridgeConfig, BridgeError> {
        let cfg: BridgeConfig = toml::from_str(text)
            .map_err(|e| BridgeError::Parse { file: file.into(), reason: e.to_string() })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Range checks that do not need the robot.
    pub fn validate(&self) -> Result<(), BridgeError> {
        let p = &self.physics;
        positive("physics.dt", p.dt)?;
        if p.dt > 0.002 {
            return Err(BridgeError::config(
                "physics.dt",
                format!("{} s is too coarse for the SEA springs (≤ 0.002)", p.dt),
            ));
        }
        non_negative("physics.stop_stiffness", p.stop_stiffness)?;
        non_negative("physics.stop_damping", p.stop_damping)?;
        let c = &self.contact;
        positive("contact.stiffness", c.stiffness)?;
        if !(c.exponent.is_finite() && (1.0..=2.0).contains(&c.exponent)) {
            return Err(BridgeError::config(
                "contact.exponent",
                format!("{} must be in [1, 2]", c.exponent),
            ));
        }
        non_negative("contact.dissipation", c.dissipation)?;
        positive("contact.tangential_stiffness", c.tangential_stiffness)?;
        non_negative("contact.tangential_damping", c.tangential_damping)?;
        let t = &self.terrain;
        non_negative("terrain.friction", t.friction)?;
        match &t.ground {
            GroundConfig::None => {}
            GroundConfig::Plane { height, slope } => {
                if !(height.is_finite() && slope.iter().all(|s| s.is_finite())) {
                    return Err(BridgeError::config(
                        "terrain.ground",
                        "height and slope must be finite",
                    ));
                }
            }
            GroundConfig::Heightmap { origin, spacing, heights } => {
                positive("terrain.ground.spacing", *spacing)?;
                if !origin.iter().all(|o| o.is_finite()) {
                    return Err(BridgeError::config("terrain.ground.origin", "must be finite"));
                }
                let cols = heights.first().map_or(0, Vec::len);
                if heights.len() < 2 || cols < 2 {
                    return Err(BridgeError::config(
                        "terrain.ground.heights",
                        "needs at least 2×2 nodes",
                    ));
                }
                for (i, row) in heights.iter().enumerate() {
                    if row.len() != cols || !row.iter().all(|h| h.is_finite()) {
                        return Err(BridgeError::config(
                            format!("terrain.ground.heights[{i}]"),
                            format!("every row needs {cols} finite heights"),
                        ));
                    }
                }
            }
        }
        for (i, q) in t.patches.iter().enumerate() {
            positive(&format!("terrain.patches[{i}].size[0]"), q.size[0])?;
            positive(&format!("terrain.patches[{i}].size[1]"), q.size[1])?;
            non_negative(&format!("terrain.patches[{i}].friction"), q.friction)?;
            if !q.center.iter().all(|x| x.is_finite()) {
                return Err(BridgeError::config(
                    format!("terrain.patches[{i}].center"),
                    "must be finite",
                ));
            }
        }
        for (i, b) in t.boxes.iter().enumerate() {
            positive(&format!("terrain.boxes[{i}].size[0]"), b.size[0])?;
            positive(&format!("terrain.boxes[{i}].size[1]"), b.size[1])?;
            non_negative(&format!("terrain.boxes[{i}].friction"), b.friction)?;
            if !(b.height.is_finite() && b.center.iter().all(|x| x.is_finite())) {
                return Err(BridgeError::config(
                    format!("terrain.boxes[{i}]"),
                    "center and height must be finite",
                ));
            }
        }
        let a = &self.actuators;
        positive("actuators.loop_rate", a.loop_rate)?;
        let ratio = 1.0 / (a.loop_rate * p.dt);
        if a.loop_rate < 5000.0 || (ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0 {
            return Err(BridgeError::config(
                "actuators.loop_rate",
                format!(
                    "{} Hz must be ≥ 5000 and divide the physics rate {} Hz",
                    a.loop_rate,
                    1.0 / p.dt
                ),
            ));
        }
        a.stance.validate("actuators.stance")?;
        a.swing.validate("actuators.swing")?;
        non_negative("actuators.safe_damping", a.safe_damping)?;
        let s = &self.sensors;
        positive("sensors.link_encoder_resolution", s.link_encoder_resolution)?;
        positive("sensors.motor_encoder_resolution", s.motor_encoder_resolution)?;
        for (f, v) in [
            ("sensors.orientation_noise", s.orientation_noise),
            ("sensors.gyro_noise", s.gyro_noise),
            ("sensors.gyro_bias", s.gyro_bias),
            ("sensors.accel_noise", s.accel_noise),
            ("sensors.accel_bias", s.accel_bias),
            ("sensors.velocity_noise", s.velocity_noise),
            ("sensors.torque_noise", s.torque_noise),
            ("sensors.contact_threshold", s.contact_threshold),
        ] {
            non_negative(f, v)?;
        }
        let bias = s.orientation_bias.iter().chain(&s.joint_offsets);
        if !bias.clone().all(|b| b.is_finite()) || bias.map(|b| b.abs()).fold(0.0, f64::max) > 0.5 {
            return Err(BridgeError::config(
                "sensors.orientation_bias / joint_offsets",
                "must be finite and within ±0.5 rad",
            ));
        }
        let h = &self.harness;
        for (f, v) in [
            ("harness.held_stiffness", h.held_stiffness),
            ("harness.held_damping", h.held_damping),
            ("harness.held_rotational_stiffness", h.held_rotational_stiffness),
            ("harness.held_rotational_damping", h.held_rotational_damping),
            ("harness.rope_stiffness", h.rope_stiffness),
            ("harness.rope_damping", h.rope_damping),
            ("harness.lower_speed", h.lower_speed),
            ("harness.release_time", h.release_time),
        ] {
            non_negative(f, v)?;
        }
        if !(h.rope_height.is_finite() && h.anchor.iter().all(|x| x.is_finite())) {
            return Err(BridgeError::config("harness", "anchor and rope_height must be finite"));
        }
        let f = &self.faults;
        if !(0.0..1.0).contains(&f.drop_probability) {
            return Err(BridgeError::config(
                "faults.drop_probability",
                format!("{} must be in [0, 1)", f.drop_probability),
            ));
        }
        f.link.validate("faults.link")?;
        if f.sensor_delay > crate::bridge::MAX_DELAY || f.command_latency > crate::bridge::MAX_DELAY
        {
            return Err(BridgeError::config(
                "faults",
                format!("delays are limited to {} periods", crate::bridge::MAX_DELAY),
            ));
        }
        positive("watchdog.timeout", self.watchdog.timeout)?;
        positive("timing.control_period", self.timing.control_period)?;
        let steps = self.timing.control_period / p.dt;
        if (steps - steps.round()).abs() > 1e-6 || steps.round() < 1.0 {
            return Err(BridgeError::config(
                "timing.control_period",
                format!(
                    "{} s must be a whole number of physics steps ({} s)",
                    self.timing.control_period, p.dt
                ),
            ));
        }
        let n = &self.network;
        if n.mode != "peer" && n.mode != "client" {
            return Err(BridgeError::config(
                "network.mode",
                format!("\"{}\" must be \"peer\" or \"client\"", n.mode),
            ));
        }
        for (i, e) in n.listen.iter().chain(&n.connect).enumerate() {
            if !e.contains('/') {
                return Err(BridgeError::config(
                    format!("network endpoint {i}"),
                    format!("\"{e}\" is not a Zenoh endpoint (e.g. tcp/127.0.0.1:7448)"),
                ));
            }
        }
        let q = self.initial.base_orientation;
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm - 1.0).abs().lt(&1e-6) {
            return Err(BridgeError::config(
                "initial.base_orientation",
                format!("quaternion norm {norm} must be 1"),
            ));
        }
        Ok(())
    }
}
