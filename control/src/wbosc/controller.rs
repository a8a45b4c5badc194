//! The `wbosc` controller plugin: the paper's task sets (§V.B) on the WBOSC
//! solver, driven by the walking state machine's [`Reference`].
//!
//! - Dual support: both feet constrained; [CoM z, yaw, pitch, roll]; the
//!   internal force along the line between the feet held at its reference.
//! - Single support: the stance foot constrained; [CoM z, pitch, roll, free
//!   foot x, y, z]. CoM x, y and yaw are left free (they evolve as the PIP).
//! - Phase blends: while the free foot still carries a share `w` of its
//!   dual-support reaction (support-to-lift, land-to-support), the
//!   single-support model carries the known ground force `w·f_dual` on it,
//!   with `f_dual` from the dual-support solution of the same tick. At `w = 1`
//!   that gives the dual-support torques exactly (`tests/wbosc.rs`), so a
//!   phase change never steps the torques.
//!
//! One fused dynamics pass per tick (mass matrix, `b + g`, Jacobians, CoM,
//! the zero-acceleration pass for every `J̇ v`), `M⁻¹` from it, then one or
//! two projections; nothing allocates after `configure`.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Rotation3, Vector3, Vector6};
use pointfoot_model::config::Robot;
use pointfoot_model::spatial::log_so3;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_plugins::params::{ParamKind, ParamSpec, PluginParams};
use serde::{Deserialize, Serialize};

use super::{Task, Wbosc, internal_force_selector};
use crate::controller::{ControlError, JointCommand, WholeBodyController};
use crate::estimator::Estimate;
use crate::kinematics::com_acceleration_bias_from_pass;
use crate::reference::{Reference, Support, foot_index};
use crate::tasks::{Feedback, Gains};

pub const NAME: &str = "wbosc";
pub const SUMMARY: &str = "Whole-Body Operational Space Control under point contacts: the paper's dual- and single-support task sets, internal force, force blends between phases";

/// Gains as natural frequency (Hz) and damping ratio of each task's closed
/// loop, plus the integral gain (s⁻³) and the clamp on the integral's share
/// of the command. The defaults are the brief's (§6) for CoM height, pitch
/// and roll: Kp 130, Kd 10 (1.815 Hz, ζ 0.439), Ki 20 / 20 / 2. The swing
/// foot's are not: the brief's Kp 20, Kd 10 (0.712 Hz, ζ 1.118) leave the
/// foot 5 cm short and 3 cm high of its target at touchdown on the simulated
/// Hume, and foot placement is what a point-foot walk lives on (paper §V.B);
/// 8 Hz, ζ 1 (Kp 2527, Kd 101) lands within a few millimetres (Ki 10 kept).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WboscParams {
    pub height_frequency: f64,
    pub height_damping_ratio: f64,
    pub height_ki: f64,
    pub orientation_frequency: f64,
    pub orientation_damping_ratio: f64,
    pub roll_ki: f64,
    pub pitch_ki: f64,
    /// Yaw is tracked in dual support only, a few tens of milliseconds per
    /// step, and a point foot cannot stop a yaw rate left at its end: the yaw
    /// task has its own gains, critically damped by default (stiffer ones
    /// leave a yaw rate that spins the robot in single support).
    pub yaw_frequency: f64,
    pub yaw_damping_ratio: f64,
    pub yaw_ki: f64,
    pub foot_frequency: f64,
    pub foot_damping_ratio: f64,
    pub foot_ki: f64,
    /// Largest share of a task's command the integral term may take (m/s² or rad/s²).
    pub integral_limit: f64,
    /// Internal force reference in dual support, N (positive pushes the feet
    /// apart); with `balance_friction`, an offset on the balancing value.
    pub internal_force: f64,
    /// Choose the internal force so that both feet use the same share of
    /// their friction along the line between them (tangential force in
    /// proportion to normal load). With a fixed reference of 0 the lateral
    /// force is split equally, and a lightly loaded foot (a weight shift, the
    /// start of dual support) slips.
    pub balance_friction: bool,
}

impl Default for WboscParams {
    fn default() -> Self {
        let f = 130f64.sqrt() / std::f64::consts::TAU;
        let z = 10.0 / (2.0 * 130f64.sqrt());
        WboscParams {
            height_frequency: f,
            height_damping_ratio: z,
            height_ki: 20.0,
            orientation_frequency: f,
            orientation_damping_ratio: z,
            roll_ki: 2.0,
            pitch_ki: 20.0,
            yaw_frequency: f,
            yaw_damping_ratio: 1.0,
            yaw_ki: 2.0,
            foot_frequency: 8.0,
            foot_damping_ratio: 1.0,
            foot_ki: 10.0,
            integral_limit: 2.0,
            internal_force: 0.0,
            balance_friction: true,
        }
    }
}

impl PluginParams for WboscParams {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("height_frequency", ParamKind::Number, "CoM height: natural frequency (Hz)")
            .positive_range(0.0, 20.0),
        ParamSpec::new("height_damping_ratio", ParamKind::Number, "CoM height: damping ratio")
            .range(0.0, 5.0),
        ParamSpec::new("height_ki", ParamKind::Number, "CoM height: integral gain (1/s^3)")
            .range(0.0, 1e4),
        ParamSpec::new(
            "orientation_frequency",
            ParamKind::Number,
            "torso roll, pitch, yaw: natural frequency (Hz)",
        )
        .positive_range(0.0, 20.0),
        ParamSpec::new(
            "orientation_damping_ratio",
            ParamKind::Number,
            "torso roll, pitch, yaw: damping ratio",
        )
        .range(0.0, 5.0),
        ParamSpec::new("roll_ki", ParamKind::Number, "roll: integral gain (1/s^3)").range(0.0, 1e4),
        ParamSpec::new("pitch_ki", ParamKind::Number, "pitch: integral gain (1/s^3)")
            .range(0.0, 1e4),
        ParamSpec::new("yaw_frequency", ParamKind::Number, "yaw: natural frequency (Hz)")
            .positive_range(0.0, 30.0),
        ParamSpec::new("yaw_damping_ratio", ParamKind::Number, "yaw: damping ratio")
            .range(0.0, 5.0),
        ParamSpec::new("yaw_ki", ParamKind::Number, "yaw: integral gain (1/s^3)").range(0.0, 1e4),
        ParamSpec::new("foot_frequency", ParamKind::Number, "swing foot: natural frequency (Hz)")
            .positive_range(0.0, 30.0),
        ParamSpec::new("foot_damping_ratio", ParamKind::Number, "swing foot: damping ratio")
            .range(0.0, 5.0),
        ParamSpec::new("foot_ki", ParamKind::Number, "swing foot: integral gain (1/s^3)")
            .range(0.0, 1e4),
        ParamSpec::new(
            "integral_limit",
            ParamKind::Number,
            "clamp on each integral term's share of the command (m/s^2 or rad/s^2)",
        )
        .range(0.0, 100.0),
        ParamSpec::new(
            "internal_force",
            ParamKind::Number,
            "internal force reference in dual support (N, positive pushes the feet apart); an offset when balance_friction",
        )
        .range(-500.0, 500.0),
        ParamSpec::new(
            "balance_friction",
            ParamKind::Bool,
            "set the internal force so both feet use the same share of friction along the foot line",
        ),
    ];
}

impl WboscParams {
    fn gains(&self, frequency: f64, damping: f64, ki: f64) -> Gains {
        Gains::natural(frequency, damping, ki, self.integral_limit)
    }
}

/// What the last tick computed, for status and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WboscOutput {
    /// Ground reaction forces the model predicts on the `[right, left]` foot, N.
    pub reactions: [Vector3<f64>; 2],
    /// The internal force the torques produce in dual support, N.
    pub internal_force: f64,
    /// Task errors: CoM height (m), roll, pitch, yaw (rad), free foot (m).
    pub height_error: f64,
    pub orientation_error: Vector3<f64>,
    pub foot_error: Vector3<f64>,
}

#[derive(Debug)]
pub struct WboscController {
    params: WboscParams,
    bound: Option<Box<Bound>>,
    output: WboscOutput,
}

#[derive(Debug)]
struct Bound {
    robot: Robot,
    data: Data,
    torso: usize,
    dual: Wbosc,
    single: Wbosc,
    /// World frame Jacobians (6 × nv) of the right foot, left foot and torso.
    jac: [Matrix6xX<f64>; 3],
    /// Their `J̇ v`.
    bias: [Vector6<f64>; 3],
    h: DVector<f64>,
    dual_tasks: [Task; 2],
    single_tasks: [Task; 3],
    height: Feedback,
    /// Roll, pitch, yaw (world x, y, z).
    orientation: [Feedback; 3],
    foot: [Feedback; 3],
    /// The foot the foot task drove last tick (its integral restarts with a new one).
    foot_side: Option<usize>,
    last_time: Option<f64>,
    /// The last solve's torques, before the limits.
    torque: Vector6<f64>,
    dual_reactions: [Vector3<f64>; 2],
}

impl WboscController {
    pub fn new(params: WboscParams) -> Self {
        WboscController { params, bound: None, output: WboscOutput::default() }
    }

    /// What the last tick computed.
    pub fn output(&self) -> &WboscOutput {
        &self.output
    }

    /// The model terms and the solution of the last [`WboscController::solve`],
    /// for a controller that builds on it (the contact-force QP).
    pub fn terms(&self) -> Option<WboscTerms<'_>> {
        let b = self.bound.as_deref()?;
        let single = b.foot_side.is_some();
        Some(WboscTerms {
            mass_matrix: &b.data.mass_matrix,
            nle: &b.data.nle,
            feet: [&b.jac[0], &b.jac[1]],
            vdot: if single { &b.single.predicted_vdot } else { &b.dual.predicted_vdot },
            torque: &b.torque,
            tasks: if single { &b.single_tasks } else { &b.dual_tasks },
            reactions: self.output.reactions,
            dual_reactions: b.dual_reactions,
        })
    }
}

/// What a [`WboscController::solve`] leaves for a controller built on it:
/// the dynamics `A v̇ + h − Σ Jᵢᵀ fᵢ = Uᵀ τ` at this tick and one solution
/// of it, `(vdot, reactions, torque)`, that realizes every task.
#[derive(Debug, Clone, Copy)]
pub struct WboscTerms<'a> {
    /// `A(q)`, nv × nv.
    pub mass_matrix: &'a DMatrix<f64>,
    /// `h = b + g`.
    pub nle: &'a DVector<f64>,
    /// World Jacobians (6 × nv, linear rows first) of the `[right, left]` foot.
    pub feet: [&'a Matrix6xX<f64>; 2],
    /// The accelerations the torques produce (the tasks', and the natural
    /// dynamics in every direction no task drives).
    pub vdot: &'a DVector<f64>,
    /// The torques, actuator order, before the torque limits.
    pub torque: &'a Vector6<f64>,
    /// The task set solved: dual support [CoM z, orientation], single
    /// support [CoM z, roll and pitch, free foot].
    pub tasks: &'a [Task],
    /// The ground reaction on the `[right, left]` foot, N (the free foot's
    /// is its blended share in single support, zero when it is in the air).
    pub reactions: [Vector3<f64>; 2],
    /// Dual support's reactions of the same tick (zero when not computed).
    pub dual_reactions: [Vector3<f64>; 2],
}

/// The internal force (selector `w`, see [`internal_force_selector`]) at
/// which the tangential forces along the foot line are in proportion to the
/// normal loads, for the torques of the last solve: with `u` the foot-line
/// direction, `t = u·f`, `n = f_z`, the ratio `ρ = (t₁ + t₂)/(n₁ + n₂)`
/// makes `w·f = u·(f₂ − f₁) = ρ (n₂ − n₁)`.
fn friction_balanced_internal_force(w: &mut Wbosc, selector: &Vector6<f64>) -> f64 {
    let torque = w.torque;
    let f = w.reaction_forces(&torque);
    // The selector is [−u; u] with u from the second foot to the first.
    let u = Vector3::new(selector[3], selector[4], selector[5]);
    let (f1, f2) = (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]));
    let load = f1.z + f2.z;
    if load <= 1e-6 {
        return 0.0;
    }
    let ratio = (u.dot(&f1) + u.dot(&f2)) / load;
    ratio * (f2.z - f1.z)
}

/// Torso orientation target `Rz(yaw) Ry(pitch) Rx(roll)`.
fn target_rotation(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    *Rotation3::from_euler_angles(roll, pitch, yaw).matrix()
}

/// Yaw of a rotation (about world z, the first of Z-Y-X).
fn yaw_of(r: &Matrix3<f64>) -> f64 {
    r[(1, 0)].atan2(r[(0, 0)])
}

impl WholeBodyController for WboscController {
    fn name(&self) -> &'static str {
        NAME
    }

    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.params).unwrap_or_default()
    }

    fn balances(&self) -> bool {
        true
    }

    fn commanded_reactions(&self) -> Option<[Vector3<f64>; 2]> {
        self.bound.is_some().then_some(self.output.reactions)
    }

    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        let n = robot.config.actuators.len();
        if n != 6 {
            return Err(ControlError::Param {
                field: "robot".into(),
                reason: format!(
                    "the task sets need 3 actuators per leg (6 tasks for 6 actuators), the robot has {n}"
                ),
            });
        }
        let nv = robot.model.nv;
        // The floating base is the torso: the orientation tasks read its frame.
        let torso =
            robot.model.frames.iter().position(|f| f.parent_joint == 1).ok_or_else(|| {
                ControlError::Param {
                    field: "robot".into(),
                    reason: "no frame on the floating base".into(),
                }
            })?;
        let p = &self.params;
        let gains = |f, z, ki| p.gains(f, z, ki);
        self.bound = Some(Box::new(Bound {
            data: Data::new(&robot.model),
            torso,
            dual: Wbosc::new(nv, &robot.v_index),
            single: Wbosc::new(nv, &robot.v_index),
            jac: std::array::from_fn(|_| Matrix6xX::zeros(nv)),
            bias: [Vector6::zeros(); 3],
            h: DVector::zeros(nv),
            dual_tasks: [Task::new(1, nv), Task::new(3, nv)],
            single_tasks: [Task::new(1, nv), Task::new(2, nv), Task::new(3, nv)],
            height: Feedback::new(gains(p.height_frequency, p.height_damping_ratio, p.height_ki)),
            orientation: [
                Feedback::new(gains(
                    p.orientation_frequency,
                    p.orientation_damping_ratio,
                    p.roll_ki,
                )),
                Feedback::new(gains(
                    p.orientation_frequency,
                    p.orientation_damping_ratio,
                    p.pitch_ki,
                )),
                Feedback::new(gains(p.yaw_frequency, p.yaw_damping_ratio, p.yaw_ki)),
            ],
            foot: [Feedback::new(gains(p.foot_frequency, p.foot_damping_ratio, p.foot_ki)); 3],
            foot_side: None,
            last_time: None,
            torque: Vector6::zeros(),
            dual_reactions: [Vector3::zeros(); 2],
            robot: robot.clone(),
        }));
        Ok(())
    }

    fn activate(&mut self, _estimate: &Estimate) {
        if let Some(b) = &mut self.bound {
            b.height.reset();
            b.orientation.iter_mut().for_each(Feedback::reset);
            b.foot.iter_mut().for_each(Feedback::reset);
            b.foot_side = None;
            b.last_time = None;
        }
    }

    fn update(
        &mut self,
        estimate: &Estimate,
        reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        self.solve(estimate, reference)?;
        let b = self.bound.as_deref().ok_or(ControlError::NotConfigured)?;
        for (k, a) in b.robot.config.actuators.iter().enumerate() {
            let tau = b.torque[k];
            if !tau.is_finite() {
                return Err(ControlError::NonFinite { actuator: k });
            }
            command.torque[k] = tau.clamp(-a.torque_limit, a.torque_limit);
        }
        command.schedule = reference.schedule;
        Ok(())
    }
}

impl WboscController {
    /// The torques of this tick before the torque limits (kept with the
    /// model terms, see [`WboscController::terms`]).
    pub fn solve(
        &mut self,
        estimate: &Estimate,
        reference: &Reference,
    ) -> Result<(), ControlError> {
        let b = self.bound.as_deref_mut().ok_or(ControlError::NotConfigured)?;
        let out = &mut self.output;
        let dt = b.last_time.map_or(0.0, |t| (estimate.time - t).clamp(0.0, 0.01));
        b.last_time = Some(estimate.time);
        let model = &b.robot.model;
        let (q, v) = (estimate.q.as_slice(), estimate.v.as_slice());
        d::compute_all_terms(model, &mut b.data, q, v);
        let frames = [b.robot.foot_frames[0], b.robot.foot_frames[1], b.torso];
        for (k, &frame) in frames.iter().enumerate() {
            d::frame_jacobian(model, &b.data, frame, &mut b.jac[k]);
            b.bias[k] = d::frame_acceleration_bias_from_pass(model, &b.data, frame).to_vector();
        }
        let com_bias = com_acceleration_bias_from_pass(model, &b.data);
        let com_z_velocity: f64 =
            (0..model.nv).map(|k| b.data.com_jacobian[(2, k)] * estimate.v[k]).sum();
        let rotation = d::frame_placement(model, &b.data, b.torso).rotation;
        let omega: Vector3<f64> = b.jac[2].fixed_rows::<3>(3) * &estimate.v;
        d::minv_from_mass_matrix(model, &mut b.data);

        // CoM height: the first task of both sets.
        let c = &reference.com_height;
        let e = c.position - b.data.com.z;
        out.height_error = e;
        let a_height = b.height.command(e, c.velocity - com_z_velocity, c.acceleration, dt);
        // Orientation error in the world, yaw held where it is in single support.
        let yaw_target = match reference.support {
            Support::Dual => reference.yaw,
            Support::Single { .. } => yaw_of(&rotation),
        };
        let target = target_rotation(reference.roll, reference.pitch, yaw_target);
        let e_rot = log_so3(&(target * rotation.transpose()));
        out.orientation_error = e_rot;
        let mut a_rot = Vector3::zeros();
        for k in 0..3 {
            a_rot[k] = b.orientation[k].command(e_rot[k], -omega[k], 0.0, dt);
        }

        let fill_height = |t: &mut Task, data: &Data| {
            t.jacobian.row_mut(0).copy_from(&data.com_jacobian.row(2));
            t.jdot_v[0] = com_bias.z;
            t.acceleration[0] = a_height;
        };
        let needs_dual = reference.support == Support::Dual || reference.free_foot_load > 0.0;
        let mut dual_reaction = [Vector3::zeros(); 2];
        if needs_dual {
            for side in 0..2 {
                for r in 0..3 {
                    b.dual.js.row_mut(3 * side + r).copy_from(&b.jac[side].row(r));
                    b.dual.js_dot_v[3 * side + r] = b.bias[side][r];
                }
            }
            b.dual.set_contact_rows(6);
            b.dual.update_dynamics(&b.data.minv, &b.data.nle);
            fill_height(&mut b.dual_tasks[0], &b.data);
            let t = &mut b.dual_tasks[1];
            for r in 0..3 {
                t.jacobian.row_mut(r).copy_from(&b.jac[2].row(3 + r));
                t.jdot_v[r] = b.bias[2][3 + r];
                t.acceleration[r] = a_rot[r];
            }
            b.dual.solve(&b.dual_tasks);
            let selector = internal_force_selector(&estimate.feet[0], &estimate.feet[1]);
            let mut reference_force = self.params.internal_force;
            if self.params.balance_friction {
                reference_force += friction_balanced_internal_force(&mut b.dual, &selector);
            }
            out.internal_force = b.dual.add_internal_force(&selector, reference_force);
            let torque = b.dual.torque;
            let f = b.dual.reaction_forces(&torque);
            dual_reaction = [Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5])];
        }
        let torque = match reference.support {
            Support::Dual => {
                b.foot_side = None;
                out.reactions = dual_reaction;
                out.foot_error = Vector3::zeros();
                b.dual.torque
            }
            Support::Single { stance } => {
                let (s, f) = (foot_index(stance), 1 - foot_index(stance));
                if b.foot_side != Some(f) {
                    b.foot.iter_mut().for_each(Feedback::reset);
                    b.foot_side = Some(f);
                }
                // The known ground force on the free foot: h − J_fᵀ (w f_dual).
                let load = reference.free_foot_load.clamp(0.0, 1.0);
                let f_ext = dual_reaction[f] * load;
                b.h.copy_from(&b.data.nle);
                if load > 0.0 {
                    for col in 0..model.nv {
                        let j = &b.jac[f];
                        b.h[col] -=
                            j[(0, col)] * f_ext.x + j[(1, col)] * f_ext.y + j[(2, col)] * f_ext.z;
                    }
                }
                for r in 0..3 {
                    b.single.js.row_mut(r).copy_from(&b.jac[s].row(r));
                    b.single.js_dot_v[r] = b.bias[s][r];
                }
                b.single.set_contact_rows(3);
                b.single.update_dynamics(&b.data.minv, &b.h);
                fill_height(&mut b.single_tasks[0], &b.data);
                let t = &mut b.single_tasks[1];
                for r in 0..2 {
                    t.jacobian.row_mut(r).copy_from(&b.jac[2].row(3 + r));
                    t.jdot_v[r] = b.bias[2][3 + r];
                    t.acceleration[r] = a_rot[r];
                }
                let sp = &reference.free_foot;
                let foot_pos = estimate.feet[f];
                let foot_vel: Vector3<f64> = b.jac[f].fixed_rows::<3>(0) * &estimate.v;
                let t = &mut b.single_tasks[2];
                for r in 0..3 {
                    let e = sp.position[r] - foot_pos[r];
                    out.foot_error[r] = e;
                    t.jacobian.row_mut(r).copy_from(&b.jac[f].row(r));
                    t.jdot_v[r] = b.bias[f][r];
                    t.acceleration[r] =
                        b.foot[r].command(e, sp.velocity[r] - foot_vel[r], sp.acceleration[r], dt);
                }
                b.single.solve(&b.single_tasks);
                let torque = b.single.torque;
                let fr = b.single.reaction_forces(&torque);
                out.reactions[s] = Vector3::new(fr[0], fr[1], fr[2]);
                out.reactions[f] = f_ext;
                torque
            }
        };
        b.torque = torque;
        b.dual_reactions = dual_reaction;
        Ok(())
    }
}
