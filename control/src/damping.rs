//! Joint damping, τ = −kd q̇: what the robot does when nothing else should
//! act (a safe controller to swap to, and the reference for safe mode).

use pointfoot_model::config::Robot;
use pointfoot_plugins::params::{ParamKind, ParamSpec, PluginParams};
use serde::{Deserialize, Serialize};

use crate::controller::{ControlError, GainSchedule, JointCommand, WholeBodyController};
use crate::estimator::Estimate;
use crate::reference::Reference;

pub const NAME: &str = "damping";
pub const SUMMARY: &str = "joint damping τ = −kd·q̇, clamped to the torque limits";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DampingParams {
    /// Velocity gain, N·m·s/rad.
    pub kd: f64,
}

impl Default for DampingParams {
    fn default() -> Self {
        DampingParams { kd: 5.0 }
    }
}

impl PluginParams for DampingParams {
    const SPECS: &'static [ParamSpec] =
        &[ParamSpec::new("kd", ParamKind::Number, "velocity gain (N·m·s/rad)").range(0.0, 1e3)];
}

#[derive(Debug)]
pub struct Damping {
    params: DampingParams,
    joints: Vec<(usize, f64)>,
}

impl Damping {
    pub fn new(params: DampingParams) -> Self {
        Damping { params, joints: Vec::new() }
    }
}

impl WholeBodyController for Damping {
    fn name(&self) -> &'static str {
        NAME
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).unwrap_or_default()
    }

    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        self.joints = robot
            .v_index
            .iter()
            .zip(&robot.config.actuators)
            .map(|(&iv, a)| (iv, a.torque_limit))
            .collect();
        Ok(())
    }

    fn activate(&mut self, _estimate: &Estimate) {}

    fn update(
        &mut self,
        estimate: &Estimate,
        _reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        if self.joints.is_empty() {
            return Err(ControlError::NotConfigured);
        }
        for (k, &(iv, limit)) in self.joints.iter().enumerate() {
            command.torque[k] = (-self.params.kd * estimate.v[iv]).clamp(-limit, limit);
        }
        command.schedule = [GainSchedule::Stance; 2];
        Ok(())
    }
}
