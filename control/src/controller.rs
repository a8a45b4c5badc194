//! The whole-body controller slot: a lifecycle in the style of ros2_control
//! (configure off the real-time thread, activate from the measured state so
//! the switch is bumpless, update every tick without allocating, deactivate).

use pointfoot_model::config::Robot;

use crate::estimator::Estimate;
use crate::reference::Reference;

/// Joint-level gain set the bridge's SEA loop uses for a leg (BRIEF §3, §5):
/// stance legs want low torque gains and high position gains, swing legs high
/// torque gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GainSchedule {
    #[default]
    Stance,
    Swing,
}

/// What a controller asks of the actuators, in actuator order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointCommand {
    /// Desired joint torque, N·m (already within the torque limits).
    pub torque: Vec<f64>,
    /// Gain schedule of the right and left leg.
    pub schedule: [GainSchedule; 2],
}

impl JointCommand {
    pub fn zeros(n: usize) -> Self {
        JointCommand { torque: vec![0.0; n], schedule: [GainSchedule::Stance; 2] }
    }
}

/// Why a controller refused to configure or failed a tick.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    #[error("{field}: {reason}")]
    Param { field: String, reason: String },
    #[error("the controller is not configured")]
    NotConfigured,
    #[error("non-finite command on actuator {actuator}")]
    NonFinite { actuator: usize },
}

/// A whole-body controller: from the estimate to joint torques, every tick.
pub trait WholeBodyController: Send + std::fmt::Debug {
    /// The registry name of this controller.
    fn name(&self) -> &'static str;

    /// Its parameters, every default filled in (for status and introspection).
    fn params(&self) -> serde_json::Value;

    /// Off the real-time thread: bind to the robot, size buffers, check the
    /// parameters against it (e.g. a posture within the joint limits).
    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError>;

    /// At a tick boundary, before the first `update`: start from the measured
    /// state so that the first command continues the previous one.
    fn activate(&mut self, estimate: &Estimate);

    /// Every tick: torques for the reference the state machine set (a
    /// posture controller may ignore it). Must not allocate, block or log.
    fn update(
        &mut self,
        estimate: &Estimate,
        reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError>;

    /// Whether it balances the robot on its feet from a [`Reference`] (and so
    /// can walk), as opposed to holding a posture.
    fn balances(&self) -> bool {
        false
    }

    /// The ground reactions on the `[right, left]` foot its last command
    /// asks for (world, N), if it plans them.
    fn commanded_reactions(&self) -> Option<[nalgebra::Vector3<f64>; 2]> {
        None
    }

    /// Ticks on which it fell back to a simpler law (a QP that failed to
    /// solve), since configure.
    fn fallbacks(&self) -> u64 {
        0
    }

    /// When replaced or stopped.
    fn deactivate(&mut self) {}
}
