//! The wire format between the bridge and its clients, version
//! [`WIRE_VERSION`]: serde structs, JSON on the wire (one object per
//! sample). Every message carries `version`; a receiver refuses another
//! version with a clear error. Arrays of joints are in actuator order (Hume:
//! right abduction, hip, knee, then left); feet are `[right, left]`.
//! The same structs are the in-process API, so an embedded bridge and a
//! remote one look alike.

use serde::{Deserialize, Serialize};

use crate::config::{HarnessMode, LinkFaults};
use crate::error::BridgeError;

/// Version of every message in this module.
pub const WIRE_VERSION: u32 = 1;

fn version() -> u32 {
    WIRE_VERSION
}

/// Which torque-loop gains a SEA joint uses (BRIEF §3: stance legs use low
/// torque gains). A geared joint has no torque loop and ignores it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GainSchedule {
    #[default]
    Stance,
    Swing,
}

/// One joint's command: `τd = tau + kp (q − q̂) + kd (qd − q̂̇)`, evaluated by
/// the embedded loop at its own rate against the link encoder, then tracked
/// by the SEA torque loop with the chosen gain schedule, or, on a geared
/// joint, delivered by the motor within its torque limit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointCommand {
    /// Feed-forward joint torque, N·m.
    pub tau: f64,
    /// Position target, rad (used when `kp` ≠ 0).
    pub q: f64,
    /// Velocity target, rad/s (used when `kd` ≠ 0).
    pub qd: f64,
    /// Joint stiffness, N·m/rad (≥ 0).
    pub kp: f64,
    /// Joint damping, N·m·s/rad (≥ 0).
    pub kd: f64,
    pub schedule: GainSchedule,
}

/// Commands for every actuator, sent once per control period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMsg {
    #[serde(default = "version")]
    pub version: u32,
    /// Sender's sequence number, echoed in [`HardwareState::command_seq`].
    pub seq: u64,
    /// `seq` of the newest [`HardwareState`] this command was computed from
    /// (0 = none, e.g. before the first sample or from a client that does not
    /// say). Informational: the bridge uses it only to time the sensor →
    /// command round trip.
    #[serde(default)]
    pub state_seq: u64,
    pub joints: Vec<JointCommand>,
}

impl CommandMsg {
    /// Checks version, length and values against a robot with `actuators` joints.
    pub fn validate(&self, actuators: usize) -> Result<(), BridgeError> {
        if self.version != WIRE_VERSION {
            return Err(BridgeError::message(
                "version",
                format!("{} is not the bridge's wire version {WIRE_VERSION}", self.version),
            ));
        }
        if self.joints.len() != actuators {
            return Err(BridgeError::message(
                "joints",
                format!("expected {actuators} entries, got {}", self.joints.len()),
            ));
        }
        for (i, j) in self.joints.iter().enumerate() {
            for (f, v) in [("tau", j.tau), ("q", j.q), ("qd", j.qd), ("kp", j.kp), ("kd", j.kd)] {
                if !v.is_finite() {
                    return Err(BridgeError::message(
                        format!("joints[{i}].{f}"),
                        format!("{v} is not finite"),
                    ));
                }
            }
            if j.kp < 0.0 || j.kd < 0.0 {
                return Err(BridgeError::message(format!("joints[{i}]"), "kp and kd must be ≥ 0"));
            }
        }
        Ok(())
    }
}

/// Whether the joints follow commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorMode {
    /// Tracking the latest command.
    Active,
    /// Damping: no fresh command within the watchdog timeout (or none yet).
    #[default]
    DampingWatchdog,
    /// Damping: e-stop engaged (latched until released).
    DampingEstop,
}

/// The IMU sample (at the base origin, base axes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Imu {
    /// Base orientation estimate, quaternion (x, y, z, w).
    pub orientation: [f64; 4],
    /// Angular velocity, rad/s, base frame.
    pub angular_velocity: [f64; 3],
    /// Specific force (acceleration minus gravity), m/s², base frame.
    pub linear_acceleration: [f64; 3],
}

/// What a real robot would report, once per control period.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct HardwareState {
    pub version: u32,
    /// Sample number (one per control period since start).
    pub seq: u64,
    /// Time stamp of the sample, s (simulated time).
    pub t: f64,
    pub mode: ActuatorMode,
    /// `seq` of the command in force (0 before the first).
    pub command_seq: u64,
    /// Link-side encoders, rad.
    pub joint_position: Vec<f64>,
    /// Link velocity, rad/s.
    pub joint_velocity: Vec<f64>,
    /// Motor-side encoders (joint side), rad. A geared motor turns with its
    /// joint: the joint angle at the motor encoder's resolution.
    pub motor_position: Vec<f64>,
    /// Motor velocity (joint side), rad/s; a geared joint's rate.
    pub motor_velocity: Vec<f64>,
    /// The joint torque sensed, N·m: a SEA's spring torque from the
    /// deflection; on a geared joint the torque applied to the joint (motor
    /// torque less friction and damping).
    pub spring_torque: Vec<f64>,
    /// Motor torque, N·m (joint side): a SEA's from its embedded loop; a
    /// geared motor's, the commanded torque within the torque limit.
    pub motor_torque: Vec<f64>,
    pub imu: Imu,
    /// Foot switches `[right, left]`.
    pub contact: [bool; 2],
    pub harness: Option<HarnessMode>,
    /// The held harness is still lowering or raising the robot (absent in
    /// older samples and on a robot without a rig: false).
    #[serde(default)]
    pub harness_moving: bool,
    /// The rope caught the robot since the last harness change.
    pub fallen: bool,
}

impl HardwareState {
    /// Checks version, array lengths against a robot with `actuators`
    /// joints, and the time stamp: what a receiver must know before it
    /// copies a sample into fixed-size buffers.
    pub fn validate(&self, actuators: usize) -> Result<(), BridgeError> {
        check_version(self.version)?;
        for (field, v) in [
            ("joint_position", &self.joint_position),
            ("joint_velocity", &self.joint_velocity),
            ("motor_position", &self.motor_position),
            ("motor_velocity", &self.motor_velocity),
            ("spring_torque", &self.spring_torque),
            ("motor_torque", &self.motor_torque),
        ] {
            if v.len() != actuators {
                return Err(BridgeError::message(
                    field,
                    format!("expected {actuators} entries, got {}", v.len()),
                ));
            }
        }
        if !self.t.is_finite() {
            return Err(BridgeError::message("t", format!("{} is not finite", self.t)));
        }
        Ok(())
    }
}

/// Ground truth of one foot, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FootTruth {
    /// Centre of the foot sphere, m.
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// Force of the terrain on the foot, N.
    pub force: [f64; 3],
    pub normal_force: f64,
    pub in_contact: bool,
    pub slipping: bool,
    /// Penetration depth, m.
    pub penetration: f64,
    /// Distance slid since start, m.
    pub slip_distance: f64,
}

/// For evaluation only; a controller must not need it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GroundTruth {
    pub version: u32,
    pub seq: u64,
    pub t: f64,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    /// `[right, left]`.
    pub feet: [FootTruth; 2],
    /// Force of the harness on the base, world, N.
    pub harness_force: [f64; 3],
    pub fallen: bool,
}

/// Run-time disturbances and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// A force (world, N) on `link` at `point` (link frame, m) for `duration` s.
    Push { link: String, point: [f64; 3], force: [f64; 3], duration: f64 },
    /// Sensor delay, control periods.
    SensorDelay { periods: usize },
    /// Probability of dropping a state sample.
    DropProbability { probability: f64 },
    /// Command latency, control periods.
    CommandLatency { periods: usize },
    /// Scale every terrain friction coefficient (1 restores).
    FrictionScale { scale: f64 },
    /// Faults of a bridge node's Zenoh link (drops, delays, duplicates,
    /// reordering), replacing the ones in force; all zero restores a perfect link.
    LinkFaults(LinkFaults),
}

/// What a bridge node counts, published on `<ns>/data/hw/stats` once a
/// second, so that a server reports the robot side's view of the link.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeStats {
    #[serde(default = "version")]
    pub version: u32,
    /// Control periods run.
    pub periods: u64,
    /// Real time: periods that started late.
    pub overruns: u64,
    /// Commands applied.
    pub commands_accepted: u64,
    /// Commands that did not parse or did not fit the robot.
    pub commands_malformed: u64,
    /// Commands refused for a sequence number at or below the newest
    /// accepted one (a duplicate or an overtaken message).
    pub commands_stale: u64,
    /// Control-plane messages (e-stop, harness, disturbance) refused.
    pub control_rejected: u64,
    /// What the link faults did to the states sent.
    pub state_faults: FaultCounts,
    /// What the link faults did to the commands received.
    pub command_faults: FaultCounts,
}

/// Messages of one direction that the link faults touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultCounts {
    pub dropped: u64,
    pub duplicated: u64,
    pub reordered: u64,
    /// Messages held by a fixed delay or a stall.
    pub delayed: u64,
    /// Stalls begun.
    pub spikes: u64,
}

/// A control-plane message with its version, e.g. `{"version":1,"disturbance":{...}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceMsg {
    #[serde(default = "version")]
    pub version: u32,
    pub disturbance: Disturbance,
}

/// `{"version":1,"engaged":true}`: engage (damping at once) or release the e-stop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstopMsg {
    #[serde(default = "version")]
    pub version: u32,
    pub engaged: bool,
}

/// A start-up or catch move of the harness (what an experimenter does by hand).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HarnessAction {
    /// Hold, the anchor moving down at `harness.lower_speed`.
    Lower,
    /// Hold, the anchor stopping where it is.
    Freeze,
    /// Fade the hold out over `harness.release_time`; then the slack rope.
    Release,
    /// Hold the robot where it is now: the anchor at the base and its yaw.
    HoldHere,
    /// Hold, the anchor moving back up to its configured height.
    Raise,
}

/// What a harness message asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HarnessCommand {
    /// Switch the mode (`held` snaps the anchor back to its configured pose).
    Mode(HarnessMode),
    Action(HarnessAction),
}

/// `{"version":1,"mode":"rope"}` switches the harness;
/// `{"version":1,"action":"lower"}` makes one of its moves. Exactly one of the two.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarnessMsg {
    #[serde(default = "version")]
    pub version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<HarnessMode>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action: Option<HarnessAction>,
}

impl HarnessMsg {
    pub fn new(command: HarnessCommand) -> Self {
        let (mode, action) = match command {
            HarnessCommand::Mode(m) => (Some(m), None),
            HarnessCommand::Action(a) => (None, Some(a)),
        };
        HarnessMsg { version: WIRE_VERSION, mode, action }
    }

    /// The command, after the version check; exactly one of `mode`, `action`.
    pub fn command(&self) -> Result<HarnessCommand, BridgeError> {
        check_version(self.version)?;
        match (self.mode, self.action) {
            (Some(m), None) => Ok(HarnessCommand::Mode(m)),
            (None, Some(a)) => Ok(HarnessCommand::Action(a)),
            _ => Err(BridgeError::message("mode", "give exactly one of `mode` and `action`")),
        }
    }
}

/// Refuses a message of another wire version.
pub fn check_version(v: u32) -> Result<(), BridgeError> {
    if v == WIRE_VERSION {
        Ok(())
    } else {
        Err(BridgeError::message(
            "version",
            format!("{v} is not the bridge's wire version {WIRE_VERSION}"),
        ))
    }
}
