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
//! 2. The QP of [`qp`] finds the reactions and a relaxation `δ = N z` of
//!    the accelerations in the stance contacts' null space, under the
//!    floating-base rows of the dynamics, normal force bounds, an inscribed
//!    friction pyramid and the torque limits. Its cost is the weighted task
//!    errors the relaxation makes (CoM height first, then the swing foot,
//!    then the torso's orientation) and the reactions' distance from `F*`.
//!    WBIC relaxes the floating base's rows only; on a point foot that
//!    changes nothing physical (see [`qp`]). The foot that lifts or lands has
//!    its normal force bounded by its blended share (the WBIC way of
//!    blending phases).
//! 3. `τ = S_a (A (v̇_cmd + δ) + h − Jcᵀ F)`.
//!
//! With no inequality active the answer is `δ = 0`, `F = F*`: exactly
//! WBOSC's torques (`tests/wbic.rs`), so a swap between the two is bumpless.
//! A failed solve falls back to WBOSC's torques for that tick and is counted.

pub mod active_set;
pub mod qp;

use nalgebra::{DMatrix, Matrix6, Matrix6xX, Vector3};
use pointfoot_model::config::Robot;
use pointfoot_plugins::params::{
    ParamKind, ParamSpec, PluginParams, as_object, parse_subset, reject_unknown, schema_of,
};
use pointfoot_plugins::{PluginError, Side};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::controller::{ControlError, JointCommand, WholeBodyController};
use crate::estimator::Estimate;
use crate::reference::{Reference, Support, foot_index};
use crate::wbosc::{Task, WboscController, WboscParams, inv_psd_block};
use qp::{ContactQp, QpInput, QpOutput, QpShape, QpSolver};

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
    /// Cost of a task error the relaxation makes, per (g)² of task
    /// acceleration: CoM height, torso orientation, free foot.
    pub height_weight: f64,
    pub orientation_weight: f64,
    pub foot_weight: f64,
    /// Cost of the relaxation itself (a ridge: directions no task sees).
    pub relaxation_weight: f64,
    /// Cost of moving a reaction away from WBOSC's, per (mg)².
    pub force_weight: f64,
    /// `active_set` (dense dual active set, the default) or `clarabel`
    /// (interior point, the reference).
    pub solver: QpSolver,
}

impl Default for QpParams {
    fn default() -> Self {
        QpParams {
            friction: 0.5,
            pyramid_faces: 4,
            min_normal_force: 0.02,
            height_weight: 1e4,
            orientation_weight: 1e2,
            foot_weight: 1e3,
            relaxation_weight: 1.0,
            force_weight: 1.0,
            solver: QpSolver::ActiveSet,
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
        ParamSpec::new(
            "pyramid_faces",
            ParamKind::Integer,
            "faces of the friction pyramid: 4 or 8",
        )
        .range(4.0, 8.0),
        ParamSpec::new(
            "min_normal_force",
            ParamKind::Number,
            "least normal force on a stance foot, share of the robot's weight",
        )
        .range(0.0, 0.5),
        ParamSpec::new(
            "height_weight",
            ParamKind::Number,
            "QP cost of a CoM height acceleration error (per g^2)",
        )
        .range(0.0, 1e8),
        ParamSpec::new(
            "orientation_weight",
            ParamKind::Number,
            "QP cost of a torso angular acceleration error (per (g/m)^2)",
        )
        .range(0.0, 1e8),
        ParamSpec::new(
            "foot_weight",
            ParamKind::Number,
            "QP cost of a free-foot acceleration error (per g^2)",
        )
        .range(0.0, 1e8),
        ParamSpec::new(
            "relaxation_weight",
            ParamKind::Number,
            "QP cost of the relaxation itself, in every direction (per g^2)",
        )
        .positive_range(0.0, 1e8),
        ParamSpec::new(
            "force_weight",
            ParamKind::Number,
            "QP cost of moving a reaction away from WBOSC's (per mg)",
        )
        .positive_range(0.0, 1e6),
        ParamSpec::new(
            "solver",
            ParamKind::Text,
            "QP solver: active_set (dense dual active set) or clarabel (interior point, the reference)",
        ),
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
    if let Some(v) = obj.get("solver")
        && serde_json::from_value::<QpSolver>(v.clone()).is_err()
    {
        return Err(PluginError::InvalidParam {
            plugin: NAME,
            field: "solver".into(),
            reason: format!("{v}: one of \"active_set\", \"clarabel\""),
        });
    }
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
    /// The stance contacts' null space and the relaxation's cost, nv × nv.
    null_space: DMatrix<f64>,
    cost: DMatrix<f64>,
}

/// `N = I − Jcᵀ (Jc Jcᵀ)⁻¹ Jc` for the linear rows of the stance feet's
/// Jacobians, into `n` (no allocation).
fn contact_null_space(stance: &[Option<&Matrix6xX<f64>>; 2], n: &mut DMatrix<f64>) {
    let nv = n.nrows();
    let mut rows: [Option<(&Matrix6xX<f64>, usize)>; 6] = [None; 6];
    let mut m = 0;
    for j in stance.iter().flatten() {
        for r in 0..3 {
            rows[m] = Some((j, r));
            m += 1;
        }
    }
    let row = |i: usize, c: usize| rows[i].map_or(0.0, |(j, r)| j[(r, c)]);
    let mut jjt = Matrix6::zeros();
    for a in 0..m {
        for b in 0..=a {
            let s: f64 = (0..nv).map(|c| row(a, c) * row(b, c)).sum();
            jjt[(a, b)] = s;
            jjt[(b, a)] = s;
        }
    }
    let inv = inv_psd_block(&jjt, m);
    // N = I − Jᵀ (inv J): first W = inv J (m × nv).
    let mut w = [[0.0f64; qp::NV]; 6];
    for a in 0..m {
        for c in 0..nv {
            w[a][c] = (0..m).map(|b| inv[(a, b)] * row(b, c)).sum();
        }
    }
    for i in 0..nv {
        for c in 0..nv {
            let s: f64 = (0..m).map(|a| row(a, i) * w[a][c]).sum();
            n[(i, c)] = if i == c { 1.0 } else { 0.0 } - s;
        }
    }
}

/// `H = Σ w_k (J_k N)ᵀ (J_k N) + ridge I` over the task rows (no allocation).
fn relaxation_cost(
    tasks: &[Task],
    weights: &[f64],
    ridge: f64,
    n: &DMatrix<f64>,
    h: &mut DMatrix<f64>,
) {
    let nv = n.nrows();
    h.fill(0.0);
    for i in 0..nv {
        h[(i, i)] = ridge;
    }
    for (t, &w) in tasks.iter().zip(weights) {
        for r in 0..t.rows {
            let mut jn = [0.0f64; qp::NV];
            for (c, v) in jn.iter_mut().enumerate().take(nv) {
                *v = (0..nv).map(|k| t.jacobian[(r, k)] * n[(k, c)]).sum();
            }
            for a in 0..nv {
                for b in 0..nv {
                    h[(a, b)] += w * jn[a] * jn[b];
                }
            }
        }
    }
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

    /// The QP of the last tick (for dumps and benchmarks).
    pub fn qp(&mut self) -> Option<&mut ContactQp> {
        self.bound.as_mut().map(|b| &mut b.qp)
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

    fn commanded_reactions(&self) -> Option<[Vector3<f64>; 2]> {
        Some(self.output.qp.map_or(self.output.wbosc_reactions, |q| q.reactions))
    }

    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        self.wbosc.configure(robot)?;
        let mass = robot
            .dimensions()
            .map_err(|e| ControlError::Param { field: "robot".into(), reason: e.to_string() })?
            .mass;
        let gravity = robot.model.gravity.norm();
        let shape = QpShape {
            solver: self.params.solver,
            faces: self.params.pyramid_faces as usize,
            mass,
            gravity,
        };
        let n = robot.config.actuators.len();
        let qp = ContactQp::new(shape, robot.model.nv, n)
            .map_err(|reason| ControlError::Param { field: "pyramid_faces".into(), reason })?;
        self.bound = Some(Bound {
            qp,
            weight: mass * gravity,
            torque_limit: robot.config.actuators.iter().map(|a| a.torque_limit).collect(),
            actuated: robot.v_index.clone(),
            null_space: DMatrix::zeros(robot.model.nv, robot.model.nv),
            cost: DMatrix::zeros(robot.model.nv, robot.model.nv),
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
                hi[f] =
                    load * (terms.dual_reactions[f].z.max(0.0) + stance_min.max(1e-3 * b.weight));
                (lo, hi)
            }
        };
        let stance = match reference.support {
            Support::Dual => [Some(terms.feet[0]), Some(terms.feet[1])],
            Support::Single { stance: Side::Right } => [Some(terms.feet[0]), None],
            Support::Single { stance: Side::Left } => [None, Some(terms.feet[1])],
        };
        contact_null_space(&stance, &mut b.null_space);
        let weights = [p.height_weight, p.orientation_weight, p.foot_weight];
        relaxation_cost(terms.tasks, &weights, p.relaxation_weight, &b.null_space, &mut b.cost);
        let input = QpInput {
            mass_matrix: terms.mass_matrix,
            nle: terms.nle,
            vdot: terms.vdot,
            null_space: &b.null_space,
            cost: &b.cost,
            feet: terms.feet,
            actuated: &b.actuated,
            torque_limit: &b.torque_limit,
            reference: terms.reactions,
            normal_min,
            normal_max,
            friction: p.friction,
            force_weight: p.force_weight,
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
