//! Joint impedance with gravity compensation: the start-up controller. From
//! the posture measured at activation it moves every joint to the nominal
//! posture along a minimum-jerk profile (the paper's "rise to normal height"
//! while the robot is held), then holds it.
//!
//! τ = g_j(q) + M_jj(q) (ωn² (q_d − q) + 2 ζ ωn (q̇_d − q̇)), clamped to the
//! torque limits, where g_j are the actuated rows of the generalized gravity
//! g(q) (the torque that holds the legs still when the base is held) and M_jj
//! the actuated block of the mass matrix. Scaling the gains by the inertia
//! gives every joint the same natural frequency ωn: a light shank and a heavy
//! thigh behave alike, and ωn can stay well below the SEA torque bandwidth
//! (about 20 Hz on Hume), above which the torque lag would destabilise the loop.

use nalgebra::{DVector, Matrix6, Vector6};
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};
use serde::{Deserialize, Serialize};

use pointfoot_plugins::PluginError;
use pointfoot_plugins::params::{ParamKind, ParamSpec, PluginParams};

use crate::controller::{ControlError, GainSchedule, JointCommand, WholeBodyController};
use crate::estimator::Estimate;
use crate::reference::Reference;

/// Parameters; the posture is per leg (abduction, hip, knee), the same for both legs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointImpedanceParams {
    /// Natural frequency of every joint's closed loop, Hz.
    pub frequency: f64,
    /// Damping ratio of every joint's closed loop.
    pub damping_ratio: f64,
    /// Duration of the move to the nominal posture, s.
    pub rise_time: f64,
    /// Nominal abduction angle, rad.
    pub abduction: f64,
    /// Nominal hip flexion, rad (Hume stands at about −25°).
    pub hip: f64,
    /// Nominal knee angle, rad (Hume stands at about 55°).
    pub knee: f64,
    /// Add the gravity torques of the legs.
    pub gravity_compensation: bool,
}

impl Default for JointImpedanceParams {
    fn default() -> Self {
        JointImpedanceParams {
            frequency: 3.0,
            damping_ratio: 1.0,
            rise_time: 2.0,
            abduction: 0.0,
            hip: (-25f64).to_radians(),
            knee: 55f64.to_radians(),
            gravity_compensation: true,
        }
    }
}

impl PluginParams for JointImpedanceParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new(
            "frequency",
            ParamKind::Number,
            "closed-loop natural frequency of each joint (Hz)",
        )
        .range(0.0, 20.0),
        ParamSpec::new(
            "damping_ratio",
            ParamKind::Number,
            "closed-loop damping ratio of each joint",
        )
        .range(0.0, 5.0),
        ParamSpec::new("rise_time", ParamKind::Number, "duration of the move to the posture (s)")
            .positive_range(0.0, 60.0),
        ParamSpec::new("abduction", ParamKind::Number, "nominal abduction (rad)").range(-6.3, 6.3),
        ParamSpec::new("hip", ParamKind::Number, "nominal hip flexion (rad)").range(-6.3, 6.3),
        ParamSpec::new("knee", ParamKind::Number, "nominal knee (rad)").range(-6.3, 6.3),
        ParamSpec::new("gravity_compensation", ParamKind::Bool, "add the legs' gravity torques"),
    ];
}

impl JointImpedanceParams {
    fn check(&self) -> Result<(), ControlError> {
        for spec in Self::SPECS {
            let value = serde_json::to_value(self).ok().and_then(|v| v.get(spec.name).cloned());
            if let Some(v) = value {
                spec.check(NAME, &v).map_err(|e| match e {
                    PluginError::InvalidParam { field, reason, .. } => {
                        ControlError::Param { field, reason }
                    }
                    other => {
                        ControlError::Param { field: spec.name.into(), reason: other.to_string() }
                    }
                })?;
            }
        }
        Ok(())
    }
}

pub const NAME: &str = "joint_impedance";
pub const SUMMARY: &str = "joint impedance with gravity compensation: rise to a posture along a minimum-jerk profile, then hold";

#[derive(Debug)]
pub struct JointImpedance {
    params: JointImpedanceParams,
    bound: Option<Bound>,
}

#[derive(Debug)]
struct Bound {
    robot: Robot,
    data: Data,
    posture: Vec<f64>,
    start: Vec<f64>,
    start_time: f64,
    q: DVector<f64>,
    /// Per-actuator PD acceleration, then M_jj times it.
    accel: Vector6<f64>,
}

impl JointImpedance {
    pub fn new(params: JointImpedanceParams) -> Result<Self, ControlError> {
        params.check()?;
        Ok(JointImpedance { params, bound: None })
    }

    pub fn params(&self) -> &JointImpedanceParams {
        &self.params
    }

    /// Replaces the posture the parameters gave (after `configure`, off the
    /// real-time thread), one angle per actuator; it takes effect at the next
    /// activation. Refused outside the joint limits.
    pub fn set_posture(&mut self, posture: &[f64]) -> Result<(), ControlError> {
        let b = self.bound.as_mut().ok_or(ControlError::NotConfigured)?;
        if posture.len() != b.posture.len() {
            return Err(ControlError::Param {
                field: "posture".into(),
                reason: format!("{} angles for {} actuators", posture.len(), b.posture.len()),
            });
        }
        for (q, a) in posture.iter().zip(&b.robot.config.actuators) {
            let [lo, hi] = a.position_limits;
            if !(lo..=hi).contains(q) {
                return Err(ControlError::Param {
                    field: "posture".into(),
                    reason: format!("{q} rad is outside the limits [{lo}, {hi}] of {}", a.joint),
                });
            }
        }
        b.posture.copy_from_slice(posture);
        Ok(())
    }

    /// The posture it rises to.
    pub fn posture(&self) -> Option<&[f64]> {
        self.bound.as_ref().map(|b| b.posture.as_slice())
    }
}

/// Minimum-jerk progress s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its rate, for τ ∈ [0, 1].
fn min_jerk(t: f64) -> (f64, f64) {
    let t = t.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (t3 * (10.0 - 15.0 * t + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * t + t2))
}

impl WholeBodyController for JointImpedance {
    fn name(&self) -> &'static str {
        NAME
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).unwrap_or_default()
    }

    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        let n = robot.config.actuators.len();
        if n != 6 {
            return Err(ControlError::Param {
                field: "posture".into(),
                reason: format!("a per-leg posture needs 3 actuators per leg, the robot has {n}"),
            });
        }
        let p = &self.params;
        let posture = [p.abduction, p.hip, p.knee].repeat(2);
        for (k, (q, a)) in posture.iter().zip(&robot.config.actuators).enumerate() {
            let [lo, hi] = a.position_limits;
            if !(lo..=hi).contains(q) {
                let field = ["abduction", "hip", "knee"][k % 3];
                return Err(ControlError::Param {
                    field: field.into(),
                    reason: format!("{q} rad is outside the limits [{lo}, {hi}] of {}", a.joint),
                });
            }
        }
        self.bound = Some(Bound {
            data: Data::new(&robot.model),
            q: DVector::zeros(robot.model.nq),
            accel: Vector6::zeros(),
            start: vec![0.0; n],
            start_time: 0.0,
            posture,
            robot: robot.clone(),
        });
        Ok(())
    }

    fn activate(&mut self, estimate: &Estimate) {
        if let Some(b) = &mut self.bound {
            for (k, &iq) in b.robot.q_index.iter().enumerate() {
                b.start[k] = estimate.q[iq];
            }
            b.start_time = estimate.time;
        }
    }

    fn update(
        &mut self,
        estimate: &Estimate,
        _reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        let b = self.bound.as_mut().ok_or(ControlError::NotConfigured)?;
        let p = &self.params;
        let (s, ds) = min_jerk((estimate.time - b.start_time) / p.rise_time);
        let model = &b.robot.model;
        b.q.copy_from(&estimate.q);
        if p.gravity_compensation {
            d::gravity(model, &mut b.data, b.q.as_slice());
        }
        d::crba(model, &mut b.data, b.q.as_slice());
        let wn = std::f64::consts::TAU * p.frequency;
        let (kp, kd) = (wn * wn, 2.0 * p.damping_ratio * wn);
        let n = b.posture.len();
        for k in 0..n {
            let (iq, iv) = (b.robot.q_index[k], b.robot.v_index[k]);
            let span = b.posture[k] - b.start[k];
            let q_des = b.start[k] + s * span;
            let qd_des = ds * span / p.rise_time;
            b.accel[k] = kp * (q_des - estimate.q[iq]) + kd * (qd_des - estimate.v[iv]);
        }
        let idx = &b.robot.v_index;
        let m_jj = Matrix6::from_fn(|r, c| {
            if r < n && c < n { b.data.mass_matrix[(idx[r], idx[c])] } else { 0.0 }
        });
        let inertial = m_jj * b.accel;
        for k in 0..n {
            let gravity = if p.gravity_compensation { b.data.gravity[idx[k]] } else { 0.0 };
            let tau = gravity + inertial[k];
            if !tau.is_finite() {
                return Err(ControlError::NonFinite { actuator: k });
            }
            let limit = b.robot.config.actuators[k].torque_limit;
            command.torque[k] = tau.clamp(-limit, limit);
        }
        command.schedule = [GainSchedule::Stance; 2];
        Ok(())
    }
}
