//! The `wbic` controller plugin: WBOSC's tasks with a contact-force QP that
//! knows friction and torque limits (Kim et al., whole-body impulse control;
//! BRIEF §4, "a QP alternative").
//!
//! Each tick:
//! 1. The task accelerations `v̇_cmd` and the reactions `F*` that realize
//!    them come from the WBOSC projection of the same task sets, gains and
//!    integral terms ([`WboscController::solve`]). Its prioritized,
//!    dynamically consistent null spaces are the kinematic WBC of WBIC with
//!    one difference that matters on point feet: the directions no task
//!    drives (CoM x, y and yaw in single support) follow the natural
//!    dynamics, so `v̇_cmd` is one the floating base can have. A purely
//!    kinematic fill (minimum norm) is not, with one point contact, and the
//!    relaxation would be non-zero on every tick.
//! 2. The QP of [`qp`] finds the reactions and a floating-base acceleration
//!    relaxation `δ` under the floating-base rows of the dynamics, normal
//!    force bounds, an inscribed friction pyramid and the torque limits,
//!    pulled towards `F*`. The foot that lifts or lands has its normal force
//!    bounded by its blended share (the WBIC way of blending phases).
//! 3. `τ = S_a (A (v̇_cmd + [δ; 0]) + h − Jcᵀ F)`.
//!
//! With no inequality active the answer is `δ = 0`, `F = F*`: exactly
//! WBOSC's torques (`tests/wbic.rs`), so a swap between the two is bumpless.
//! A failed solve falls back to WBOSC's torques for that tick and is counted.

pub mod qp;

use nalgebra::Vector3;
use pointfoot_model::config::Robot;
use pointfoot_plugins::PluginError;
use pointfoot_plugins::params::{
    ParamKind, ParamSpec, PluginParams, as_object, parse_subset, reject_unknown, schema_of,
};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::controller::{ControlError, JointCommand, WholeBodyController};
use crate::estimator::Estimate;
use crate::reference::{Reference, Support, foot_index};
use crate::wbosc::{WboscController, WboscParams};
use qp::{ContactQp, QpInput, QpOutput, QpShape};

pub const NAME: &str = "wbic";
pub const SUMMARY: &str = "WBOSC's tasks with a Clarabel QP for the contact forces: friction pyramid, normal force bounds and torque limits, WBOSC's torques when it fails";

/// The QP's own parameters (the task gains are [`WboscParams`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpParams {
    /// Friction coefficient the controller assumes: below the ground's,
    /// the margin against slip.
    pub friction: f64,
    /// Faces of the friction pyramid inscribed in the cone: 4 or 8.
    pub pyramid_faces: u64,
    /// Least normal force on a stance foot, as a share of the robot's weight.
    pub min_normal_force: f64,
    /// Cost of the floating-base relaxation: linear (per g) and angular
    /// (per g/m); and of moving a reaction away from WBOSC's (per mg).
    pub linear_relaxation_weight: f64,
    pub angular_relaxation_weight: f64,
    pub force_weight: f64,
}

impl Default for QpParams {
    fn default() -> Self {
        QpParams {
            friction: 0.5,
            pyramid_faces: 4,
            min_normal_force: 0.02,
            linear_relaxation_weight: 1e3,
            angular_relaxation_weight: 1e3,
            force_weight: 1.0,
        }
    }
}

impl PluginParams for QpParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new(
            "friction",
            ParamKind::Number,
            "friction coefficient the QP assumes (keep it below the ground's)",
        )
        .positive_range(0.0, 3.0),
        ParamSpec::new("pyramid_faces", ParamKind::Integer, "faces of the friction pyramid: 4 or 8")
            .range(4.0, 8.0),
        ParamSpec::new(
            "min_normal_force",
            ParamKind::Number,
            "least normal force on a stance foot, share of the robot's weight",
        )
        .range(0.0, 0.5),
        ParamSpec::new(
            "linear_relaxation_weight",
            ParamKind::Number,
            "QP cost of relaxing the floating base's linear acceleration (per g)",
        )
        .positive_range(0.0, 1e6),
        ParamSpec::new(
            "angular_relaxation_weight",
            ParamKind::Number,
            "QP cost of relaxing the floating base's angular acceleration (per g/m)",
        )
        .positive_range(0.0, 1e6),
        ParamSpec::new(
            "force_weight",
            ParamKind::Number,
            "QP cost of moving a reaction away from WBOSC's (per mg)",
        )
        .positive_range(0.0, 1e6),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        if self.pyramid_faces != 4 && self.pyramid_faces != 8 {
            return Err(PluginError::InvalidParam {
                plugin,
                field: "pyramid_faces".into(),
                reason: format!("{} faces: 4 or 8", self.pyramid_faces),
            });
        }
        Ok(())
    }
}

/// Parameters: the task gains of `wbosc` and the QP's, in one flat object.
pub fn parse(value: &Value) -> Result<(WboscParams, QpParams), PluginError> {
    let obj = as_object(NAME, value)?;
    reject_unknown(NAME, &obj, &[WboscParams::SPECS, QpParams::SPECS])?;
    Ok((parse_subset(NAME, &obj)?, parse_subset(NAME, &obj)?))
}

pub fn schema() -> Value {
    let tasks = serde_json::to_value(WboscParams::default()).unwrap_or_default();
    let qp = serde_json::to_value(QpParams::default()).unwrap_or_default();
    schema_of(NAME, SUMMARY, &[(WboscParams::SPECS, tasks), (QpParams::SPECS, qp)])
}

/// Counters since configure, for status and metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct QpCounters {
    pub solves: u64,
    /// Ticks that took WBOSC's torques because the QP failed.
    pub fallbacks: u64,
    pub max_iterations: u32,
}

/// What the last tick commanded, for tests and telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WbicOutput {
    /// The QP's answer (`None` on a fallback tick).
    pub qp: Option<QpOutput>,
    /// The normal force bounds it was given, `[right, left]`, N.
    pub normal_min: [f64; 2],
    pub normal_max: [f64; 2],
    /// WBOSC's reactions of the same tick, N.
    pub wbosc_reactions: [Vector3<f64>; 2],
}

#[derive(Debug)]
pub struct Wbic {
    wbosc: WboscController,
    params: QpParams,
    tasks: WboscParams,
    bound: Option<Bound>,
    counters: QpCounters,
    output: WbicOutput,
}

#[derive(Debug)]
struct Bound {
    qp: ContactQp,
    weight: f64,
    torque_limit: Vec<f64>,
    actuated: Vec<usize>,
}

impl Wbic {
    pub fn new(tasks: WboscParams, params: QpParams) -> Self {
        Wbic {
            wbosc: WboscController::new(tasks.clone()),
            params,
            tasks,
            bound: None,
            counters: QpCounters::default(),
            output: WbicOutput::default(),
        }
    }

    pub fn counters(&self) -> QpCounters {
        self.counters
    }

    pub fn output(&self) -> &WbicOutput {
        &self.output
    }

    pub fn qp_params(&self) -> &QpParams {
        &self.params
    }
}

impl WholeBodyController for Wbic {
    fn name(&self) -> &'static str {
        NAME
    }

    fn params(&self) -> Value {
        let mut m = match serde_json::to_value(&self.tasks) {
            Ok(Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        };
        if let Ok(Value::Object(q)) = serde_json::to_value(&self.params) {
            m.extend(q);
        }
        Value::Object(m)
    }

    fn balances(&self) -> bool {
        true
    }

    fn fallbacks(&self) -> u64 {
        self.counters.fallbacks
    }

    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        self.wbosc.configure(robot)?;
        let mass = robot
            .dimensions()
            .map_err(|e| ControlError::Param { field: "robot".into(), reason: e.to_string() })?
            .mass;
        let gravity = robot.model.gravity.norm();
        let shape = QpShape { faces: self.params.pyramid_faces as usize, mass, gravity };
        let n = robot.config.actuators.len();
        let qp = ContactQp::new(shape, robot.model.nv, n)
            .map_err(|reason| ControlError::Param { field: "pyramid_faces".into(), reason })?;
        self.bound = Some(Bound {
            qp,
            weight: mass * gravity,
            torque_limit: robot.config.actuators.iter().map(|a| a.torque_limit).collect(),
            actuated: robot.v_index.clone(),
        });
        self.counters = QpCounters::default();
        Ok(())
    }

    fn activate(&mut self, estimate: &Estimate) {
        self.wbosc.activate(estimate);
    }

    fn update(
        &mut self,
        estimate: &Estimate,
        reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        let b = self.bound.as_mut().ok_or(ControlError::NotConfigured)?;
        self.wbosc.solve(estimate, reference)?;
        let terms = self.wbosc.terms().ok_or(ControlError::NotConfigured)?;
        let p = &self.params;
        let stance_min = p.min_normal_force * b.weight;
        // Generous: the weight many times over; a stance foot is bounded by the pyramid and torques.
        let open = 10.0 * b.weight;
        let (normal_min, normal_max) = match reference.support {
            Support::Dual => ([stance_min; 2], [open; 2]),
            Support::Single { stance } => {
                let (s, f) = (foot_index(stance), 1 - foot_index(stance));
                let mut lo = [0.0; 2];
                let mut hi = [0.0; 2];
                lo[s] = stance_min;
                hi[s] = open;
                // The foot that lifts or lands: at most its blended share,
                // plus a stance minimum's worth so that WBOSC's answer (on
                // the share itself) is inside, not on, the bound: an
                // interior point converges slowly to an optimum on a bound
                // whose multiplier is zero.
                let load = reference.free_foot_load.clamp(0.0, 1.0);
                hi[f] = load * (terms.dual_reactions[f].z.max(0.0) + stance_min.max(1e-3 * b.weight));
                (lo, hi)
            }
        };
        let input = QpInput {
            mass_matrix: terms.mass_matrix,
            nle: terms.nle,
            vdot: terms.vdot,
            feet: terms.feet,
            actuated: &b.actuated,
            torque_limit: &b.torque_limit,
            reference: terms.reactions,
            normal_min,
            normal_max,
            friction: p.friction,
            weights: [p.linear_relaxation_weight, p.angular_relaxation_weight, p.force_weight],
        };
        self.counters.solves += 1;
        let solved = b.qp.solve(&input);
        self.output = WbicOutput {
            qp: solved.ok(),
            normal_min,
            normal_max,
            wbosc_reactions: terms.reactions,
        };
        let torque = match solved {
            Ok(out) => {
                self.counters.max_iterations = self.counters.max_iterations.max(out.iterations);
                out.torque
            }
            Err(_) => {
                self.counters.fallbacks += 1;
                *terms.torque
            }
        };
        for (k, &limit) in b.torque_limit.iter().enumerate() {
            let tau = torque[k];
            if !tau.is_finite() {
                return Err(ControlError::NonFinite { actuator: k });
            }
            command.torque[k] = tau.clamp(-limit, limit);
        }
        command.schedule = reference.schedule;
        Ok(())
    }
}
