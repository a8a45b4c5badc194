//! What the walking state machine asks of a whole-body controller each tick:
//! the contact set, the task set-points of paper §V.B and the blends between
//! phases. Plain `Copy` data, filled in place every tick.

use nalgebra::Vector3;
use pointfoot_plugins::Side;

use crate::controller::GainSchedule;

/// Index of a foot in every `[right, left]` array.
#[inline]
pub fn foot_index(side: Side) -> usize {
    match side {
        Side::Right => 0,
        Side::Left => 1,
    }
}

/// The foot with index `i` in a `[right, left]` array.
#[inline]
pub fn side_of(i: usize) -> Side {
    if i == 0 { Side::Right } else { Side::Left }
}

/// Which feet the controller treats as constrained (BRIEF §4, `Js`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Support {
    /// Both feet: tasks [CoM z, yaw, pitch, roll] plus the internal force.
    Dual,
    /// One foot: tasks [CoM z, pitch, roll, other foot x, y, z].
    Single { stance: Side },
}

impl Support {
    /// The foot that is not constrained, if any.
    pub fn free_foot(self) -> Option<Side> {
        match self {
            Support::Dual => None,
            Support::Single { stance } => Some(stance.other()),
        }
    }
}

/// Position, velocity and acceleration of a scalar set-point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// Position, velocity and acceleration of a point (world).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointSetpoint {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

/// Who drives the joints this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Drive {
    /// The start-up controller alone (held in the harness).
    #[default]
    StartUp,
    /// `(1 − w)` start-up + `w` whole-body controller: the hand-over between
    /// them, either way, with no torque step.
    Blend { weight: f64 },
    /// The whole-body controller alone (balancing, stepping).
    WholeBody,
    /// Joint damping: after a fall, until the robot is caught.
    Damping,
}

/// The reference of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub drive: Drive,
    pub support: Support,
    /// In single support, the share (0..1) of its dual-support reaction force
    /// that the free foot still carries: 1 where support-to-lift starts, 0
    /// from lift to landing, back to 1 at the end of land-to-support. A
    /// whole-body controller blends the contact forces with it, so no phase
    /// change steps the torques.
    pub free_foot_load: f64,
    /// CoM height in the estimator's frame: the height surface, offset by
    /// where the estimator puts the ground under the stance foot.
    pub com_height: Setpoint,
    /// Torso roll and pitch targets, rad.
    pub roll: f64,
    pub pitch: f64,
    /// Torso yaw target, rad; tracked in dual support only (a point foot
    /// cannot resist yaw, paper §V.B).
    pub yaw: f64,
    /// The free foot's set-point (world), in single support.
    pub free_foot: PointSetpoint,
    /// Joint-level gain schedule of the right and left leg (BRIEF §3).
    pub schedule: [GainSchedule; 2],
}

impl Default for Reference {
    fn default() -> Self {
        Reference {
            drive: Drive::StartUp,
            support: Support::Dual,
            free_foot_load: 1.0,
            com_height: Setpoint::default(),
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
            free_foot: PointSetpoint::default(),
            schedule: [GainSchedule::Stance; 2],
        }
    }
}
