//! Geared actuators: closed-form joint acceleration with the reflected rotor
//! inertia, friction and damping, the torque limit, what the sensors report,
//! the ignored gain schedule, and a robot mixing geared joints with SEAs.

// Scenarios start from the defaults and change the few keys they are about.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::*;
use nalgebra::Vector3;
use pointfoot_bridge::config::{BridgeConfig, GroundConfig, HarnessMode, Integrator};
use pointfoot_bridge::drive::Drive;
use pointfoot_bridge::sea::JointTarget;
use pointfoot_bridge::sensors::Sensors;
use pointfoot_bridge::wire::{CommandMsg, GainSchedule, JointCommand};
use pointfoot_bridge::{Bridge, Simulator};
use pointfoot_model::config::{Robot, RobotConfig};
use pointfoot_model::model_from_urdf_str;

/// Izz of the wheel and of the base, kg·m². The base is 10⁸ times the
/// wheel's, so it stands still to 1e-8 and the joint sees the fixed-base
/// inertia `I_link + N² J`.
const WHEEL_IZZ: f64 = 0.02;
const BASE_IZZ: f64 = 2.0e6;
const GEAR_RATIO: f64 = 40.0;
const ROTOR_INERTIA: f64 = 5.0e-5;
const TORQUE_LIMIT: f64 = 10.0;

/// A wheel on a free base, spinning about the z axis through both centres
/// of mass, both bodies symmetric about it: the mass matrix is constant and
/// the wheel's joint couples to the base's yaw alone.
fn wheel(friction: f64, damping: f64) -> Robot {
    let urdf = format!(
        r#"<robot name="wheel">
      <link name="base"><inertial><origin xyz="0 0 0"/><mass value="100.0"/>
        <inertia ixx="1.0" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="{BASE_IZZ}"/></inertial></link>
      <joint name="spin" type="continuous"><parent link="base"/><child link="rim"/>
        <origin xyz="0 0 0"/><axis xyz="0 0 1"/></joint>
      <link name="rim"><inertial><origin xyz="0 0 0"/><mass value="1.0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{WHEEL_IZZ}"/></inertial></link>
    </robot>"#
    );
    let toml = format!(
        r#"name = "wheel"
urdf = "wheel.urdf"
feet = {{ right = "base", left = "rim" }}
[[actuators]]
joint = "spin"
position_limits = [-1000.0, 1000.0]
velocity_limit = 100.0
torque_limit = {TORQUE_LIMIT:?}
geared = {{ gear_ratio = {GEAR_RATIO:?}, rotor_inertia = {ROTOR_INERTIA:?}, friction = {friction:?}, damping = {damping:?} }}
"#
    );
    let mut robot = RobotConfig::from_toml_str(&toml, "wheel.toml")
        .unwrap()
        .bind(model_from_urdf_str(&urdf, "wheel.urdf").unwrap(), "wheel.toml")
        .unwrap();
    robot.model.gravity = Vector3::zeros();
    robot
}

/// The joint's inertia with the base free: the Schur complement of the
/// 2×2 mass matrix `[[Ib + Iw, Iw], [Iw, Iw + N² J]]` on (base yaw, joint).
fn wheel_inertia() -> f64 {
    let armature = GEAR_RATIO * GEAR_RATIO * ROTOR_INERTIA;
    WHEEL_IZZ + armature - WHEEL_IZZ * WHEEL_IZZ / (BASE_IZZ + WHEEL_IZZ)
}

/// No ground, no harness, no noise, no stops: the wheel alone.
fn wheel_config() -> BridgeConfig {
    let mut cfg = BridgeConfig::default();
    cfg.terrain.ground = GroundConfig::None;
    cfg.harness.mode = HarnessMode::Free;
    cfg.sensors.noise = false;
    cfg.physics.joint_stops = false;
    cfg.initial.joints = vec![0.0];
    cfg
}

fn torque(tau: f64) -> [JointTarget; 1] {
    [JointTarget { tau, ..JointTarget::default() }]
}

/// Oracle: `q̈ = τ / (I_link + N² J)` (closed form). Every step's joint
/// acceleration is the exact two-body value to 1e-12 relative, which is the
/// fixed-base `τ / (I_link + N² J)` to 1e-8; the joint angle after n steps is
/// semi-implicit Euler's `a dt² n (n + 1) / 2` to 1e-10. Without the armature
/// the acceleration would be 5× larger. Ideal actuators keep the armature.
#[test]
fn a_geared_joint_accelerates_at_torque_over_link_plus_reflected_inertia() {
    let tau = 3.0;
    let fixed_base = tau / (WHEEL_IZZ + GEAR_RATIO * GEAR_RATIO * ROTOR_INERTIA);
    let expected = tau / wheel_inertia();
    assert!((expected - fixed_base).abs() <= 1e-8 * fixed_base);
    for ideal in [false, true] {
        let mut cfg = wheel_config();
        cfg.actuators.ideal = ideal;
        let robot = wheel(0.0, 0.0);
        let (iq, iv) = (robot.q_index[0], robot.v_index[0]);
        assert_eq!(robot.model.armature()[iv], GEAR_RATIO * GEAR_RATIO * ROTOR_INERTIA);
        let mut sim = Simulator::new(robot, &cfg).unwrap();
        sim.set_targets(&torque(tau));
        let n = 5000;
        for _ in 0..n {
            sim.step();
            let a = sim.acceleration()[iv];
            assert!((a - expected).abs() <= 1e-12 * expected, "ideal {ideal}: {a} vs {expected}");
        }
        let dt = sim.dt();
        let q_expected = expected * dt * dt * (n * (n + 1)) as f64 / 2.0;
        let q = sim.q()[iq];
        assert!((q - q_expected).abs() <= 1e-10 * q_expected, "ideal {ideal}: {q} vs {q_expected}");
        println!("ideal {ideal}: q̈ = {expected:.9} rad/s², q(0.5 s) = {q:.9} rad");
    }
}

/// Oracle: under a constant torque τ the joint follows
/// `I q̈ = τ − fc sign(q̇) − d q̇`, i.e. `q̇(t) = v∞ (1 − e^(−t/T))` with
/// `v∞ = (τ − fc)/d` and `T = I/d`. Tolerances: q̇(T)/v∞ within 1e-3 of
/// `1 − 1/e` (semi-implicit Euler, dt/T = 5e-4, and the smoothed friction of
/// the first milliseconds); after 20 T, q̇ = v∞ to 1e-6 and the torque on the
/// joint has vanished. All along, the torque the sensors report on the joint
/// is `I q̈` to 1e-12, and the motor torque is τ.
#[test]
fn friction_and_damping_act_at_the_joint_as_stated() {
    let (friction, damping) = (0.4, 0.5);
    let inertia = wheel_inertia();
    let time_constant = inertia / damping;
    for tau in [3.0, -3.0] {
        let robot = wheel(friction, damping);
        let iv = robot.v_index[0];
        let mut sim = Simulator::new(robot, &wheel_config()).unwrap();
        let mut sensors = Sensors::new(&wheel_config().sensors);
        let mut state = Sensors::empty_state(1);
        sim.set_targets(&torque(tau));
        let v_inf = (tau - friction * tau.signum()) / damping;
        let steps_per_t = (time_constant / sim.dt()).round() as usize;
        for k in 1..=20 * steps_per_t {
            sim.step();
            sensors.sample(&sim, &mut state);
            let applied = inertia * sim.acceleration()[iv];
            assert!((state.spring_torque[0] - applied).abs() <= 1e-12 * tau.abs());
            assert_eq!(state.motor_torque[0], tau);
            if k == steps_per_t {
                let ratio = sim.v()[iv] / v_inf;
                let expected = 1.0 - (-1.0f64).exp();
                println!("τ {tau}: q̇(T)/v∞ = {ratio:.6} (1 − 1/e = {expected:.6})");
                assert!((ratio - expected).abs() <= 1e-3, "{ratio} vs {expected}");
            }
        }
        let v = sim.v()[iv];
        println!("τ {tau}: q̇(20 T) = {v:.9}, v∞ = {v_inf}");
        assert!((v - v_inf).abs() <= 1e-6 * v_inf.abs(), "{v} vs {v_inf}");
        assert!(state.spring_torque[0].abs() <= 1e-5, "{}", state.spring_torque[0]);
    }
}

/// Oracle: a command beyond the torque limit accelerates the joint at
/// `τmax / I` (1e-12); the motor reports τmax and keeps the command as its
/// desired torque. Torque sources (`actuators.ideal`) have no limit.
#[test]
fn the_torque_limit_clamps_the_joint_torque() {
    for tau in [2.5 * TORQUE_LIMIT, -2.5 * TORQUE_LIMIT] {
        let robot = wheel(0.0, 0.0);
        let iv = robot.v_index[0];
        let mut sim = Simulator::new(robot, &wheel_config()).unwrap();
        sim.set_targets(&torque(tau));
        for _ in 0..100 {
            sim.step();
        }
        let expected = TORQUE_LIMIT * tau.signum() / wheel_inertia();
        let a = sim.acceleration()[iv];
        assert!((a - expected).abs() <= 1e-12 * expected.abs(), "{a} vs {expected}");
        let Drive::Geared(g) = &sim.drives()[0] else { panic!("the wheel is geared") };
        assert_eq!((g.desired_torque, g.motor_torque), (tau, TORQUE_LIMIT * tau.signum()));
        let mut ideal = wheel_config();
        ideal.actuators.ideal = true;
        let mut sim = Simulator::new(wheel(0.0, 0.0), &ideal).unwrap();
        sim.set_targets(&torque(tau));
        sim.step();
        let a = sim.acceleration()[iv];
        assert!((a - tau / wheel_inertia()).abs() <= 1e-12 * a.abs(), "ideal: {a}");
    }
}

/// Hume with the actuators `which` picks (actuator order) geared as `geared`
/// (the inside of a `geared = { … }` table), the others its SEAs.
fn hume_geared(which: impl Fn(usize) -> bool, geared: &str) -> Robot {
    let text = std::fs::read_to_string(hume_toml()).unwrap();
    let mut out = String::new();
    let mut k = 0;
    for line in text.lines() {
        if line.starts_with("sea = ") {
            if which(k) {
                out.push_str(&format!("geared = {{ {geared} }}"));
            } else {
                out.push_str(line);
            }
            k += 1;
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    assert_eq!(k, 6, "hume.toml has six `sea = ` lines");
    let cfg = RobotConfig::from_toml_str(&out, "hume-geared.toml").unwrap();
    let model = pointfoot_model::model_from_urdf_file(hume_toml().with_file_name("hume.urdf"));
    cfg.bind(model.unwrap(), "hume-geared.toml").unwrap()
}

const KNEE_GEARS: &str = "gear_ratio = 50.0, rotor_inertia = 6.0e-5, friction = 0.5, damping = 1.0";

fn is_knee(k: usize) -> bool {
    k % 3 == 2
}

fn hold(seq: u64, schedule: GainSchedule) -> CommandMsg {
    let nominal = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    CommandMsg {
        version: 1,
        seq,
        state_seq: 0,
        joints: nominal
            .iter()
            .enumerate()
            .map(|(k, &q)| JointCommand {
                q,
                kp: 300.0,
                kd: 8.0,
                tau: 2.0 * (seq as f64 * 0.01 + k as f64).sin(),
                schedule,
                ..JointCommand::default()
            })
            .collect(),
    }
}

/// One second held in the harness under a joint PD with a wavering torque;
/// returns the serialized states.
fn held_trace(robot: &Robot, schedule: GainSchedule) -> Vec<String> {
    let mut cfg = BridgeConfig::default();
    cfg.harness.mode = HarnessMode::Held;
    cfg.sensors.noise = false;
    let mut bridge = Bridge::new(robot.clone(), &cfg).unwrap();
    (1..=1000)
        .map(|seq| {
            bridge.submit(&hold(seq, schedule)).unwrap();
            serde_json::to_string(bridge.advance().unwrap()).unwrap()
        })
        .collect()
}

/// A robot with geared knees and SEA hips and abductions, held in the
/// harness under a joint PD for 1 s: every joint settles within 0.05 rad of
/// its target; the knees' armature is `N² J`, their motor encoders read the
/// joint angle (to half the motor encoder's resolution), their velocity is
/// the joint's, their torque is the one applied over the last physics step
/// (motor torque less friction and damping at the rate the step started
/// from, to 1e-12), while the SEAs report their springs (noise off).
/// The gain schedule selects SEA loop gains only: on an all-geared Hume,
/// stance and swing give bit-identical traces; on the mixed robot they differ.
#[test]
fn a_mixed_robot_holds_its_pose_and_reports_each_kind() {
    let robot = hume_geared(is_knee, KNEE_GEARS);
    for (k, a) in robot.config.actuators.iter().enumerate() {
        let arm = robot.model.armature()[robot.v_index[k]];
        assert_eq!(arm, if is_knee(k) { 50.0 * 50.0 * 6.0e-5 } else { 0.0 }, "{}", a.joint);
    }
    let mut cfg = BridgeConfig::default();
    cfg.harness.mode = HarnessMode::Held;
    cfg.sensors.noise = false;
    let mut bridge = Bridge::new(robot.clone(), &cfg).unwrap();
    for seq in 1..=1000 {
        bridge.submit(&hold(seq, GainSchedule::Stance)).unwrap();
        bridge.advance().unwrap();
    }
    let state = bridge.latest_state().clone();
    let sim = bridge.simulator();
    let nominal = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    for (k, drive) in sim.drives().iter().enumerate() {
        let (iq, iv) = (robot.q_index[k], robot.v_index[k]);
        let (q, qd) = (sim.q()[iq], sim.v()[iv]);
        assert!((q - nominal[k]).abs() <= 0.05, "joint {k}: {q} vs {}", nominal[k]);
        match drive {
            Drive::Geared(g) => {
                assert!(is_knee(k));
                let res = cfg.sensors.motor_encoder_resolution;
                assert!((state.motor_position[k] - q).abs() <= 0.5 * res * (1.0 + 1e-9));
                assert_eq!(state.motor_velocity[k], qd);
                // The torque of the last step, at the rate it started from.
                let qd0 = qd - sim.dt() * sim.acceleration()[iv];
                let applied = g.motor_torque - 0.5 * (qd0 / 0.01).tanh() - 1.0 * qd0;
                let err = (state.spring_torque[k] - applied).abs();
                assert!(err <= 1e-12 * (1.0 + applied.abs()), "joint {k}: {err}");
                assert_eq!(state.motor_torque[k], g.motor_torque);
            }
            Drive::Sea(s) => {
                assert!(!is_knee(k));
                assert_eq!(state.spring_torque[k], s.spring_torque);
                assert_eq!(state.motor_torque[k], s.motor_torque);
            }
        }
    }
    let all_geared = hume_geared(|_| true, KNEE_GEARS);
    assert_eq!(
        held_trace(&all_geared, GainSchedule::Stance),
        held_trace(&all_geared, GainSchedule::Swing)
    );
    assert_ne!(held_trace(&robot, GainSchedule::Stance), held_trace(&robot, GainSchedule::Swing));
}

/// Oracle: energy conservation. An all-geared Hume in free flight with no
/// gravity and no torques (ideal actuators, RK4, from a tumbling state): the
/// multibody energy, whose kinetic part includes the rotors through the
/// armature, stays within 1e-6 of the initial kinetic energy over 1 s.
#[test]
fn a_geared_robot_conserves_energy_with_its_rotors() {
    let mut robot = hume_geared(|_| true, "gear_ratio = 50.0, rotor_inertia = 6.0e-5");
    robot.model.gravity = Vector3::zeros();
    let mut cfg = free_flight_config();
    cfg.physics.integrator = Integrator::Rk4;
    let mut sim = Simulator::new(robot, &cfg).unwrap();
    let mut q = sim.q().to_vec();
    let mut v = vec![0.0; sim.model().nv];
    for (k, (&iq, &iv)) in sim.robot().q_index.iter().zip(&sim.robot().v_index).enumerate() {
        q[iq] = 0.3 * (k as f64 + 1.0).sin();
        v[iv] = 2.0 * (k as f64 * 1.7).cos();
    }
    v[3..6].copy_from_slice(&[0.3, -0.2, 0.5]);
    sim.reset(&q, &v).unwrap();
    let (e0, ke0) = (sim.mechanical_energy(), sim.kinetic_energy());
    let rotors: f64 = sim.robot().v_index.iter().map(|&iv| 0.5 * 0.15 * v[iv] * v[iv]).sum();
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step();
        worst = worst.max((sim.mechanical_energy() - e0).abs());
    }
    println!(
        "max |E − E0| / KE0 = {:.3e} (KE0 {ke0:.3} J, of which rotors {rotors:.3} J)",
        worst / ke0
    );
    assert!(worst <= 1e-6 * ke0);
}
