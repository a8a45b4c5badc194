//! The physics core: the floating-base multibody of the model crate, driven
//! by SEAs or geared motors, touching the terrain at its feet, held by the
//! harness and pushed by disturbances. One [`Simulator::step`] advances one
//! physics step and touches no heap.
//!
//! A geared joint's reflected rotor inertia is the model's armature (set by
//! `RobotConfig::bind`), so ABA integrates it with the multibody; the
//! actuator adds only its torque (see [`crate::geared`]).
//!
//! External forces enter the articulated-body algorithm as joint-space
//! torques `Jᵀ f`, computed per point force by walking the support chain
//! (cheaper than a full frame Jacobian).

use nalgebra::{UnitQuaternion, Vector3};
use pointfoot_model::config::Robot;
use pointfoot_model::configuration::{check_configuration, check_vector, integrate};
use pointfoot_model::dynamics::{self as dynamics, forward_kinematics_velocity, frame_velocity};
use pointfoot_model::spatial::{Force, log_so3};
use pointfoot_model::{Data, JointKind, Model};

use crate::config::{BridgeConfig, HarnessMode, Integrator};
use crate::contact::{ContactModel, ContactState, HuntCrossleyCoulomb};
use crate::drive::Drive;
use crate::error::BridgeError;
use crate::sea::{JointTarget, quantize};
use crate::terrain::Terrain;
use crate::wire::FootTruth;
use crate::wire::HarnessAction;

/// Most pushes active at once.
pub const MAX_PUSHES: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Push {
    joint: usize,
    /// Point in the joint's frame.
    point: Vector3<f64>,
    force: Vector3<f64>,
    remaining: f64,
}

/// Ground truth and contact memory of one foot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Foot {
    pub truth: FootTruth,
    pub contact: ContactState,
}

/// The simulated robot.
#[derive(Debug)]
pub struct Simulator {
    robot: Robot,
    data: Data,
    q: Vec<f64>,
    v: Vec<f64>,
    tau: Vec<f64>,
    acc: Vec<f64>,
    q_stage: Vec<f64>,
    v_stage: Vec<f64>,
    v_sum: Vec<f64>,
    a_sum: Vec<f64>,
    drives: Vec<Drive>,
    targets: Vec<JointTarget>,
    damping: bool,
    ideal: bool,
    dt: f64,
    integrator: Integrator,
    joint_stops: bool,
    stop_stiffness: f64,
    stop_damping: f64,
    loop_every: u64,
    safe_damping: f64,
    link_resolution: f64,
    deflection_resolution: f64,
    terrain: Terrain,
    contact_model: Box<dyn ContactModel>,
    feet: [Foot; 2],
    foot_radius: f64,
    harness: HarnessMode,
    harness_cfg: crate::config::HarnessConfig,
    harness_force: Vector3<f64>,
    /// Where the held harness pulls the base now (moves when lowering or raising).
    harness_anchor: Vector3<f64>,
    /// Yaw of the held orientation, rad (upright).
    harness_yaw: f64,
    /// Anchor height the harness is moving to (`None`: still).
    harness_target: Option<f64>,
    /// Time left of a release's fade-out.
    harness_fade: Option<f64>,
    fallen: bool,
    pushes: [Option<Push>; MAX_PUSHES],
    t: f64,
    steps: u64,
}

impl Simulator {
    /// A simulator for `robot` with the physics, contact, terrain, actuator
    /// and harness sections of `cfg`, at the configured initial state.
    pub fn new(robot: Robot, cfg: &BridgeConfig) -> Result<Simulator, BridgeError> {
        cfg.validate()?;
        let na = robot.config.actuators.len();
        let offsets = cfg.sensors.joint_offsets.len();
        if offsets != 0 && offsets != na {
            return Err(BridgeError::config(
                "sensors.joint_offsets",
                format!("expected {na} entries (actuator order), got {offsets}"),
            ));
        }
        if !cfg.initial.joints.is_empty() && cfg.initial.joints.len() != na {
            return Err(BridgeError::config(
                "initial.joints",
                format!("expected {na} entries (actuator order), got {}", cfg.initial.joints.len()),
            ));
        }
        let drives = robot.config.actuators.iter().map(|a| Drive::new(a, &cfg.actuators)).collect();
        let (nq, nv) = (robot.model.nq, robot.model.nv);
        let data = Data::new(&robot.model);
        let foot_radius = robot.config.feet.radius;
        let mut sim = Simulator {
            data,
            q: vec![0.0; nq],
            v: vec![0.0; nv],
            tau: vec![0.0; nv],
            acc: vec![0.0; nv],
            q_stage: vec![0.0; nq],
            v_stage: vec![0.0; nv],
            v_sum: vec![0.0; nv],
            a_sum: vec![0.0; nv],
            drives,
            targets: vec![JointTarget::default(); na],
            damping: false,
            ideal: cfg.actuators.ideal,
            dt: cfg.physics.dt,
            integrator: cfg.physics.integrator,
            joint_stops: cfg.physics.joint_stops,
            stop_stiffness: cfg.physics.stop_stiffness,
            stop_damping: cfg.physics.stop_damping,
            loop_every: (1.0 / (cfg.actuators.loop_rate * cfg.physics.dt)).round() as u64,
            safe_damping: cfg.actuators.safe_damping,
            link_resolution: cfg.sensors.link_encoder_resolution,
            deflection_resolution: cfg.sensors.motor_encoder_resolution,
            terrain: Terrain::new(&cfg.terrain),
            contact_model: Box::new(HuntCrossleyCoulomb::new(&cfg.contact)),
            feet: [Foot::default(); 2],
            foot_radius,
            harness: cfg.harness.mode,
            harness_cfg: cfg.harness.clone(),
            harness_force: Vector3::zeros(),
            harness_anchor: Vector3::from(cfg.harness.anchor),
            harness_yaw: 0.0,
            harness_target: None,
            harness_fade: None,
            fallen: false,
            pushes: [None; MAX_PUSHES],
            t: 0.0,
            steps: 0,
            robot,
        };
        let q0 = sim.initial_configuration(cfg);
        let v0 = vec![0.0; nv];
        sim.reset(&q0, &v0)?;
        Ok(sim)
    }

    /// The configured initial state as a full `q`.
    pub fn initial_configuration(&self, cfg: &BridgeConfig) -> Vec<f64> {
        let mut q = pointfoot_model::configuration::neutral(&self.robot.model);
        q[..3].copy_from_slice(&cfg.initial.base_position);
        q[3..7].copy_from_slice(&cfg.initial.base_orientation);
        for (k, &qk) in cfg.initial.joints.iter().enumerate() {
            q[self.robot.q_index[k]] = qk;
        }
        q
    }

    /// Puts the robot at `(q, v)` with relaxed springs, no contact memory and `t = 0`.
    pub fn reset(&mut self, q: &[f64], v: &[f64]) -> Result<(), BridgeError> {
        check_configuration(&self.robot.model, q)?;
        check_vector("v", v, self.robot.model.nv)?;
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        for (k, drive) in self.drives.iter_mut().enumerate() {
            drive.reset(q[self.robot.q_index[k]], v[self.robot.v_index[k]]);
        }
        self.feet = [Foot::default(); 2];
        self.pushes = [None; MAX_PUSHES];
        self.fallen = false;
        self.harness_force = Vector3::zeros();
        self.reset_harness_anchor();
        self.acc.fill(0.0);
        self.t = 0.0;
        self.steps = 0;
        Ok(())
    }

    /// Replaces the contact law (e.g. with a stiffer one).
    pub fn set_contact_model(&mut self, model: Box<dyn ContactModel>) {
        self.contact_model = model;
    }

    /// Replaces the terrain.
    pub fn set_terrain(&mut self, terrain: Terrain) {
        self.terrain = terrain;
    }

    pub fn terrain_mut(&mut self) -> &mut Terrain {
        &mut self.terrain
    }

    /// Sets the joint targets (actuator order); copied, no allocation.
    pub fn set_targets(&mut self, targets: &[JointTarget]) {
        self.targets.copy_from_slice(targets);
    }

    /// Damping mode: every joint tracks `τd = −b q̇` whatever the targets.
    pub fn set_damping(&mut self, on: bool) {
        self.damping = on;
    }

    /// Switches the harness mode; `held` puts the anchor back at its configured pose.
    pub fn set_harness(&mut self, mode: HarnessMode) {
        self.harness = mode;
        self.fallen = false;
        if mode == HarnessMode::Held {
            self.reset_harness_anchor();
        }
    }

    fn reset_harness_anchor(&mut self) {
        self.harness_anchor = Vector3::from(self.harness_cfg.anchor);
        self.harness_yaw = 0.0;
        self.harness_target = None;
        self.harness_fade = None;
    }

    /// One of the harness's moves (see [`HarnessAction`]).
    pub fn harness_action(&mut self, action: HarnessAction) {
        let held = |s: &mut Self| {
            if s.harness != HarnessMode::Held {
                s.harness = HarnessMode::Held;
                s.fallen = false;
            }
            s.harness_fade = None;
        };
        match action {
            HarnessAction::Lower => {
                held(self);
                self.harness_target = Some(f64::NEG_INFINITY);
            }
            HarnessAction::Freeze => {
                held(self);
                self.harness_target = None;
            }
            HarnessAction::Raise => {
                held(self);
                self.harness_target = Some(self.harness_cfg.anchor[2]);
            }
            HarnessAction::HoldHere => {
                held(self);
                let base = self.base_position();
                self.harness_anchor = base;
                let r = self.base_orientation().to_rotation_matrix();
                self.harness_yaw = r[(1, 0)].atan2(r[(0, 0)]);
                self.harness_target = None;
            }
            HarnessAction::Release => {
                if self.harness == HarnessMode::Held {
                    self.harness_target = None;
                    self.harness_fade = Some(self.harness_cfg.release_time);
                }
            }
        }
    }

    /// Where the held harness pulls the base to now.
    pub fn harness_anchor(&self) -> Vector3<f64> {
        self.harness_anchor
    }

    /// Base position (world).
    pub fn base_position(&self) -> Vector3<f64> {
        Vector3::new(self.q[0], self.q[1], self.q[2])
    }

    pub fn harness(&self) -> HarnessMode {
        self.harness
    }

    /// The held harness is still lowering or raising the robot.
    pub fn harness_moving(&self) -> bool {
        self.harness == HarnessMode::Held && self.harness_target.is_some()
    }

    /// Starts a push on `link` (URDF link name) at `point` (link frame).
    pub fn push(
        &mut self,
        link: &str,
        point: [f64; 3],
        force: [f64; 3],
        duration: f64,
    ) -> Result<(), BridgeError> {
        let id = self.robot.model.frame_id(link).ok_or_else(|| {
            BridgeError::message("link", format!("no link \"{link}\" in the model"))
        })?;
        if !(duration.is_finite()
            && duration > 0.0
            && point.iter().chain(&force).all(|x| x.is_finite()))
        {
            return Err(BridgeError::message(
                "push",
                "point, force and duration must be finite, duration > 0",
            ));
        }
        let frame = &self.robot.model.frames[id];
        let p = frame.placement.transform_point(&Vector3::from(point));
        let slot = self.pushes.iter_mut().find(|p| p.is_none()).ok_or_else(|| {
            BridgeError::message("push", format!("at most {MAX_PUSHES} pushes at once"))
        })?;
        *slot = Some(Push {
            joint: frame.parent_joint,
            point: p,
            force: Vector3::from(force),
            remaining: duration,
        });
        Ok(())
    }

    /// The desired torque the loop would take for actuator `k` at the current
    /// state (targets, or damping), with the link encoder quantization.
    pub fn desired_torque_now(&self, k: usize) -> f64 {
        let (iq, iv) = (self.robot.q_index[k], self.robot.v_index[k]);
        self.desired_torque(k, quantize(self.q[iq], self.link_resolution), self.v[iv])
    }

    /// Desired joint torque of actuator `k` at measured link state.
    #[inline]
    fn desired_torque(&self, k: usize, q_measured: f64, qd: f64) -> f64 {
        if self.damping {
            return -self.safe_damping * qd;
        }
        let t = &self.targets[k];
        t.tau + t.kp * (t.q - q_measured) + t.kd * (t.qd - qd)
    }

    /// Advances one physics step.
    pub fn step(&mut self) {
        let dt = self.dt;
        let model = &self.robot.model;
        let na = self.drives.len();
        // Embedded loop at its own rate, against the link encoders: a SEA's
        // torque loop, a geared motor's new torque.
        if !self.ideal && self.steps.is_multiple_of(self.loop_every) {
            let dt_loop = dt * self.loop_every as f64;
            for k in 0..na {
                let (iq, iv) = (self.robot.q_index[k], self.robot.v_index[k]);
                let q_meas = quantize(self.q[iq], self.link_resolution);
                let tau_d = self.desired_torque(k, q_meas, self.v[iv]);
                let sched = self.targets[k].schedule;
                let resolution = self.deflection_resolution;
                match &mut self.drives[k] {
                    Drive::Sea(sea) => sea.control(tau_d, sched, q_meas, resolution, dt_loop),
                    Drive::Geared(geared) => geared.control(tau_d),
                }
            }
        }
        self.tau.fill(0.0);
        forward_kinematics_velocity(model, &mut self.data, &self.q, &self.v);
        for k in 0..na {
            let (iq, iv) = (self.robot.q_index[k], self.robot.v_index[k]);
            let (qk, qdk) = (self.q[iq], self.v[iv]);
            let joint_torque = if self.ideal {
                self.desired_torque(k, qk, qdk)
            } else {
                match &mut self.drives[k] {
                    Drive::Sea(sea) => sea.step(qk, qdk, dt),
                    Drive::Geared(geared) => geared.step(qdk),
                }
            };
            let mut stop = 0.0;
            if self.joint_stops {
                let [lo, hi] = self.robot.config.actuators[k].position_limits;
                if qk < lo {
                    stop = (self.stop_stiffness * (lo - qk) - self.stop_damping * qdk).max(0.0);
                } else if qk > hi {
                    stop = (self.stop_stiffness * (hi - qk) - self.stop_damping * qdk).min(0.0);
                }
            }
            self.tau[iv] += joint_torque + stop;
        }
        self.contacts(dt);
        self.harness_wrench(dt);
        self.apply_pushes(dt);
        let model = &self.robot.model;
        match self.integrator {
            Integrator::SemiImplicitEuler => {
                let ddq = dynamics::aba(model, &mut self.data, &self.q, &self.v, &self.tau);
                self.acc.copy_from_slice(ddq.as_slice());
                for (vi, ai) in self.v.iter_mut().zip(&self.acc) {
                    *vi += ai * dt;
                }
                integrate(model, &self.q, &self.v, dt, &mut self.q_stage);
                std::mem::swap(&mut self.q, &mut self.q_stage);
            }
            Integrator::Rk4 => self.rk4(dt),
        }
        self.t += dt;
        self.steps += 1;
    }

    /// RK4 on SE(3) × Rⁿ with the forces of this step held: stages at
    /// `q ⊕ c·dt·v_s`, the final update along the weighted mean velocity.
    fn rk4(&mut self, dt: f64) {
        let model = &self.robot.model;
        let weights = [1.0, 2.0, 2.0, 1.0];
        let offsets = [0.0, 0.5, 0.5, 1.0];
        self.v_sum.fill(0.0);
        self.a_sum.fill(0.0);
        self.q_stage.copy_from_slice(&self.q);
        self.v_stage.copy_from_slice(&self.v);
        for s in 0..4 {
            if s > 0 {
                let h = offsets[s] * dt;
                // Stage state from the previous stage's velocity and acceleration.
                integrate(model, &self.q, &self.v_stage, h, &mut self.q_stage);
                for i in 0..self.v.len() {
                    self.v_stage[i] = self.v[i] + h * self.acc[i];
                }
            }
            let ddq = dynamics::aba(model, &mut self.data, &self.q_stage, &self.v_stage, &self.tau);
            self.acc.copy_from_slice(ddq.as_slice());
            for i in 0..self.v.len() {
                self.v_sum[i] += weights[s] * self.v_stage[i];
                self.a_sum[i] += weights[s] * self.acc[i];
            }
        }
        for i in 0..self.v.len() {
            self.v_sum[i] /= 6.0;
            self.v[i] += dt * self.a_sum[i] / 6.0;
        }
        integrate(model, &self.q, &self.v_sum, dt, &mut self.q_stage);
        std::mem::swap(&mut self.q, &mut self.q_stage);
        for i in 0..self.acc.len() {
            self.acc[i] = self.a_sum[i] / 6.0;
        }
    }

    /// Contact forces at both feet, added to `tau` as `Jᵀ f`.
    fn contacts(&mut self, dt: f64) {
        let model = &self.robot.model;
        for side in 0..2 {
            let frame_id = self.robot.foot_frames[side];
            let frame = &model.frames[frame_id];
            let placement = self.data.o_m_i[frame.parent_joint].compose(&frame.placement);
            let centre = placement.translation;
            let twist = frame_velocity(model, &self.data, frame_id);
            let foot = &mut self.feet[side];
            foot.truth.position = centre.into();
            foot.truth.velocity = twist.linear.into();
            match self.terrain.contact(&centre, self.foot_radius) {
                Some(g) => {
                    let vel = twist.linear + twist.angular.cross(&(g.point - centre));
                    let f = self.contact_model.force(&g, &vel, &mut foot.contact);
                    let vt = vel - g.normal * g.normal.dot(&vel);
                    if f.slipping {
                        foot.truth.slip_distance += vt.norm() * dt;
                    }
                    foot.truth.force = f.force.into();
                    foot.truth.normal_force = f.normal_force;
                    foot.truth.in_contact = f.normal_force > 0.0;
                    foot.truth.slipping = f.slipping;
                    foot.truth.penetration = g.depth;
                    add_point_force(
                        model,
                        &self.data,
                        frame.parent_joint,
                        &g.point,
                        &f.force,
                        &mut self.tau,
                    );
                }
                None => {
                    foot.contact.anchor = None;
                    foot.truth.force = [0.0; 3];
                    foot.truth.normal_force = 0.0;
                    foot.truth.in_contact = false;
                    foot.truth.slipping = false;
                    foot.truth.penetration = 0.0;
                }
            }
        }
    }

    /// The harness's wrench on the base (world), added to the base rows of
    /// `tau`; moves the held anchor and the fade of a release by `dt`.
    fn harness_wrench(&mut self, dt: f64) {
        let h = &self.harness_cfg;
        if let Some(target) = self.harness_target {
            let step = h.lower_speed * dt;
            let z = &mut self.harness_anchor.z;
            *z = if target < *z { (*z - step).max(target) } else { (*z + step).min(target) };
            if *z == target {
                self.harness_target = None;
            }
        }
        let mut hold = 1.0;
        if let Some(left) = self.harness_fade {
            let left = left - dt;
            if left <= 0.0 {
                self.harness_fade = None;
                self.harness = HarnessMode::Rope;
                self.fallen = false;
            } else {
                self.harness_fade = Some(left);
                hold = if h.release_time > 0.0 { left / h.release_time } else { 0.0 };
            }
        }
        let base = &self.data.o_m_i[1];
        let r = base.rotation;
        let p = base.translation;
        let v_world = r * Vector3::new(self.v[0], self.v[1], self.v[2]);
        let w_world = r * Vector3::new(self.v[3], self.v[4], self.v[5]);
        let (f, torque) = match self.harness {
            HarnessMode::Free => (Vector3::zeros(), Vector3::zeros()),
            HarnessMode::Held => {
                let f = (self.harness_anchor - p) * h.held_stiffness - v_world * h.held_damping;
                let upright =
                    nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), self.harness_yaw);
                let t = -log_so3(&(r * upright.matrix().transpose())) * h.held_rotational_stiffness
                    - w_world * h.held_rotational_damping;
                (f * hold, t * hold)
            }
            HarnessMode::Rope => {
                if p.z < h.rope_height {
                    self.fallen = true;
                    let fz = (h.rope_stiffness * (h.rope_height - p.z)
                        - h.rope_damping * v_world.z)
                        .max(0.0);
                    (Vector3::new(0.0, 0.0, fz), Vector3::zeros())
                } else {
                    (Vector3::zeros(), Vector3::zeros())
                }
            }
        };
        self.harness_force = f;
        let (fb, tb) = (r.transpose() * f, r.transpose() * torque);
        for i in 0..3 {
            self.tau[i] += fb[i];
            self.tau[3 + i] += tb[i];
        }
    }

    fn apply_pushes(&mut self, dt: f64) {
        let model = &self.robot.model;
        for slot in self.pushes.iter_mut() {
            if let Some(p) = slot {
                let world = self.data.o_m_i[p.joint].transform_point(&p.point);
                add_point_force(model, &self.data, p.joint, &world, &p.force, &mut self.tau);
                p.remaining -= dt;
                if p.remaining <= 0.5 * dt {
                    *slot = None;
                }
            }
        }
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn model(&self) -> &Model {
        &self.robot.model
    }

    pub fn q(&self) -> &[f64] {
        &self.q
    }

    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// `v̇` of the last step (for the IMU).
    pub fn acceleration(&self) -> &[f64] {
        &self.acc
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The actuators' drives, in actuator order.
    pub fn drives(&self) -> &[Drive] {
        &self.drives
    }

    pub fn feet(&self) -> &[Foot; 2] {
        &self.feet
    }

    pub fn harness_force(&self) -> Vector3<f64> {
        self.harness_force
    }

    pub fn fallen(&self) -> bool {
        self.fallen
    }

    pub fn is_ideal(&self) -> bool {
        self.ideal
    }

    /// Multibody energy: kinetic (with the geared rotors, the armature) +
    /// gravity potential (SEA and contact energy excluded), J.
    pub fn mechanical_energy(&mut self) -> f64 {
        let model = &self.robot.model;
        dynamics::kinetic_energy(model, &mut self.data, &self.q, &self.v)
            + dynamics::potential_energy(model, &mut self.data, &self.q)
    }

    /// Kinetic energy of the multibody, J.
    pub fn kinetic_energy(&mut self) -> f64 {
        dynamics::kinetic_energy(&self.robot.model, &mut self.data, &self.q, &self.v)
    }

    /// Energy stored in the SEAs: motor kinetic and spring potential, J. (A
    /// geared rotor's kinetic energy is the multibody's, through the armature.)
    pub fn actuator_energy(&self) -> f64 {
        self.drives
            .iter()
            .enumerate()
            .filter_map(|(k, drive)| drive.as_sea().map(|s| (k, s)))
            .map(|(k, s)| {
                let d = s.theta - self.q[self.robot.q_index[k]];
                0.5 * s.rotor_inertia * s.omega * s.omega + 0.5 * s.stiffness * d * d
            })
            .sum()
    }

    /// Linear momentum and angular momentum about the CoM, world frame.
    pub fn momentum(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let model = &self.robot.model;
        forward_kinematics_velocity(model, &mut self.data, &self.q, &self.v);
        let mut total = Force::zero();
        for i in 1..model.njoints() {
            let h = model.inertias[i].mul_motion(&self.data.v[i]);
            total += self.data.o_m_i[i].act_force(&h);
        }
        let com = dynamics::center_of_mass(model, &mut self.data);
        (total.linear, total.angular - com.cross(&total.linear))
    }

    /// Centre of mass and its velocity, world frame.
    pub fn com(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let (lin, _) = self.momentum();
        let model = &self.robot.model;
        let com = dynamics::center_of_mass(model, &mut self.data);
        (com, lin / model.total_mass())
    }

    /// Base orientation as a unit quaternion.
    pub fn base_orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            self.q[6], self.q[3], self.q[4], self.q[5],
        ))
    }
}

/// Adds `Jᵀ f` of a world force `f` at world point `p` on the body of `joint`.
#[inline]
fn add_point_force(
    model: &Model,
    data: &Data,
    joint: usize,
    p: &Vector3<f64>,
    f: &Vector3<f64>,
    tau: &mut [f64],
) {
    for &i in &model.supports[joint] {
        let j = &model.joints[i];
        let x = &data.o_m_i[i];
        let iv = j.idx_v;
        match j.kind {
            JointKind::FreeFlyer => {
                let rt = x.rotation.transpose();
                let fl = rt * f;
                let tq = rt * (p - x.translation).cross(f);
                for r in 0..3 {
                    tau[iv + r] += fl[r];
                    tau[iv + 3 + r] += tq[r];
                }
            }
            JointKind::Revolute { axis } => {
                let w = x.rotation * axis;
                tau[iv] += w.dot(&(p - x.translation).cross(f));
            }
            JointKind::Prismatic { axis } => {
                tau[iv] += (x.rotation * axis).dot(f);
            }
        }
    }
}
