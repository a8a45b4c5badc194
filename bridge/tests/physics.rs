//! Physics oracles: conservation laws in free flight, a drop onto the ground,
//! stick and slip on an incline at the friction angle.

// Scenarios start from the defaults and change the few keys they are about.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::*;
use nalgebra::Vector3;
use pointfoot_bridge::Simulator;
use pointfoot_bridge::config::{BridgeConfig, GroundConfig, HarnessMode, Integrator};
use pointfoot_bridge::sea::JointTarget;
use pointfoot_model::config::{Feet, RobotConfig};
use pointfoot_model::model_from_urdf_str;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random joint angles and velocities (base and joints), seeded.
fn random_state(sim: &Simulator, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let robot = sim.robot();
    let mut q = sim.q().to_vec();
    for &iq in &robot.q_index {
        q[iq] = rng.random_range(-0.5..0.5);
    }
    let v = (0..robot.model.nv).map(|_| rng.random_range(-1.0..1.0)).collect();
    (q, v)
}

/// Hume with or without gravity.
fn hume_with_gravity(g: f64) -> pointfoot_model::config::Robot {
    let mut robot = hume();
    robot.model.gravity = Vector3::new(0.0, 0.0, -g);
    robot
}

/// Largest |E − E0| / KE0 over 5 s at 10 kHz from a random state. Relative to
/// the initial kinetic energy, the scale of the motion (stricter than relative
/// to E0, whose potential part has an arbitrary zero).
fn energy_drift(integrator: Integrator, g: f64) -> f64 {
    let mut cfg = free_flight_config();
    cfg.physics.integrator = integrator;
    let mut sim = Simulator::new(hume_with_gravity(g), &cfg).unwrap();
    let (q, v) = random_state(&sim, 7);
    sim.reset(&q, &v).unwrap();
    let e0 = sim.mechanical_energy();
    let ke0 = sim.kinetic_energy();
    let mut worst: f64 = 0.0;
    for k in 0..50_000 {
        sim.step();
        if k % 100 == 99 {
            worst = worst.max((sim.mechanical_energy() - e0).abs());
        }
    }
    let rel = worst / ke0;
    println!("{integrator:?}, g = {g}: max |E − E0| / KE0 = {rel:.3e} (KE0 = {ke0:.3} J)");
    rel
}

#[test]
fn energy_is_conserved_in_free_flight() {
    // Issue tolerance: relative drift ≤ 1e-4 over 5 s at 10 kHz.
    // RK4 meets it while falling under gravity (the robot reaches 49 m/s).
    assert!(energy_drift(Integrator::Rk4, 9.81) <= 1e-4);
    // The semi-implicit Euler default (one ABA per step) is first order: with
    // no gravity its error stays near 1.7e-4 of KE0 over 5 s (measured), so it
    // is held to 5e-4 here; under gravity it adds the −½ m g² dt t term of any
    // first-order scheme. Use `physics.integrator = "rk4"` for energy audits.
    assert!(energy_drift(Integrator::SemiImplicitEuler, 0.0) <= 5e-4);
}

/// Largest relative errors of linear momentum (vs p0 + m g t) and of angular
/// momentum about the CoM (vs its initial value) over 1 s.
fn momentum_errors(integrator: Integrator) -> (f64, f64) {
    let mut cfg = free_flight_config();
    cfg.physics.integrator = integrator;
    let mut sim = Simulator::new(hume(), &cfg).unwrap();
    let (q, v) = random_state(&sim, 11);
    sim.reset(&q, &v).unwrap();
    let m = sim.model().total_mass();
    let (l0, k0) = sim.momentum();
    let (mut worst_l, mut worst_k): (f64, f64) = (0.0, 0.0);
    for k in 0..10_000 {
        sim.step();
        if k % 50 == 49 {
            let (l, h) = sim.momentum();
            let expected = l0 + Vector3::new(0.0, 0.0, -9.81 * m * sim.time());
            worst_l = worst_l.max((l - expected).norm() / l0.norm());
            worst_k = worst_k.max((h - k0).norm() / k0.norm());
        }
    }
    println!("{integrator:?}: linear {worst_l:.3e}, angular {worst_k:.3e}");
    (worst_l, worst_k)
}

#[test]
fn momentum_is_conserved_in_free_flight() {
    // RK4: conserved to 1e-8 relative over 1 s.
    let (l, k) = momentum_errors(Integrator::Rk4);
    assert!(l <= 1e-8 && k <= 1e-8, "RK4: linear {l:e}, angular {k:e}");
    // Semi-implicit Euler: first order, O(dt) = 1e-4 per unit of motion; 2e-3 over 1 s.
    let (l, k) = momentum_errors(Integrator::SemiImplicitEuler);
    assert!(l <= 2e-3 && k <= 2e-3, "Euler: linear {l:e}, angular {k:e}");
}

fn hold_targets(sim: &Simulator) -> Vec<JointTarget> {
    let robot = sim.robot();
    robot
        .q_index
        .iter()
        .map(|&iq| JointTarget { q: sim.q()[iq], kp: 300.0, kd: 8.0, ..JointTarget::default() })
        .collect()
}

#[test]
fn drop_onto_flat_ground_settles_without_bounce() {
    // Dropped from 5 cm with the joints held by the SEA loop: penetration
    // never exceeds 3 mm, and after 0.5 s neither foot rises 1 mm above the ground.
    let mut cfg = BridgeConfig::default();
    cfg.robot = hume_toml();
    cfg.harness.mode = HarnessMode::Free;
    cfg.sensors.noise = false;
    let robot = hume();
    let q0 = standing_q(&robot, 0.05);
    let mut sim = Simulator::new(robot, &cfg).unwrap();
    let v0 = vec![0.0; sim.model().nv];
    sim.reset(&q0, &v0).unwrap();
    let targets = hold_targets(&sim);
    sim.set_targets(&targets);
    sim.set_damping(false);
    let r = sim.robot().config.feet.radius;
    let (mut max_pen, mut max_rise_late): (f64, f64) = (0.0, 0.0);
    let mut touched = false;
    for k in 0..10_000 {
        sim.step();
        for foot in sim.feet() {
            max_pen = max_pen.max(foot.truth.penetration);
            touched |= foot.truth.in_contact;
            if k >= 5_000 {
                max_rise_late = max_rise_late.max(foot.truth.position[2] - r);
            }
        }
    }
    // Vertical speed of the base in the world (the robot may lean slowly on its
    // line support; settling is about the vertical).
    let vz = (sim.base_orientation() * Vector3::new(sim.v()[0], sim.v()[1], sim.v()[2])).z;
    println!(
        "max penetration {max_pen:.4e} m, max rise after 0.5 s {max_rise_late:.4e} m, base vertical speed {vz:.3e}"
    );
    assert!(touched);
    assert!(max_pen <= 3e-3, "penetration {max_pen}");
    assert!(max_rise_late <= 1e-3, "bounce {max_rise_late}");
    assert!(vz.abs() < 0.01, "not settled: {vz} m/s");
}

/// A 1 kg puck whose two point feet are level with its centre of mass, so
/// friction exerts no torque: a sliding block for the friction oracle.
fn puck() -> pointfoot_model::config::Robot {
    let urdf = r#"<robot name="puck">
      <link name="body"><inertial><origin xyz="0 0 0"/><mass value="1.0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <joint name="jr" type="fixed"><parent link="body"/><child link="foot_r"/><origin xyz="0 -0.05 0"/></joint>
      <link name="foot_r"/>
      <joint name="jl" type="fixed"><parent link="body"/><child link="foot_l"/><origin xyz="0 0.05 0"/></joint>
      <link name="foot_l"/>
    </robot>"#;
    let model = model_from_urdf_str(urdf, "puck.urdf").unwrap();
    let cfg = RobotConfig {
        name: "puck".into(),
        urdf: "puck.urdf".into(),
        feet: Feet { right: "foot_r".into(), left: "foot_l".into(), radius: 0.0 },
        actuators: vec![],
        walking: Default::default(),
        simulation: Default::default(),
    };
    cfg.bind(model, "puck").unwrap()
}

fn incline_run(angle: f64, mu: f64) -> (f64, f64) {
    let mut cfg = BridgeConfig::default();
    cfg.harness.mode = HarnessMode::Free;
    cfg.initial.joints = vec![];
    cfg.terrain.friction = mu;
    cfg.terrain.ground = GroundConfig::Plane { height: 0.0, slope: [angle.tan(), 0.0] };
    let mut sim = Simulator::new(puck(), &cfg).unwrap();
    // Resting on the plane at its static depth.
    let depth = (9.81 * angle.cos() / 2.0 / 5e6f64).powf(1.0 / 1.5);
    let mut q = sim.q().to_vec();
    q[..3].copy_from_slice(&[0.0, 0.0, -depth / angle.cos()]);
    sim.reset(&q, &[0.0; 6]).unwrap();
    let (mut x_settled, mut v_half) = (0.0, 0.0);
    for k in 1..=10_000 {
        sim.step();
        if k == 2_000 {
            x_settled = sim.q()[0];
        }
        if k == 5_000 {
            v_half = sim.v()[0];
        }
    }
    // Downslope displacement after settling and mean acceleration over the last 0.5 s (base x).
    let q_end = sim.q()[0];
    (q_end - x_settled, (sim.v()[0] - v_half) / 0.5)
}

#[test]
fn incline_sticks_below_and_slips_above_the_friction_angle() {
    let mu: f64 = 0.5;
    let friction_angle = mu.atan();
    // Below (0.9×): the anchor spring holds; no creep beyond 1 µm over 0.8 s.
    let (creep, _) = incline_run(0.9 * friction_angle, mu);
    println!("stick: creep {creep:.3e} m");
    assert!(creep.abs() < 1e-6, "crept {creep} m below the friction angle");
    // Above (1.1×): slides with a = g (sin θ − μ cos θ) down the slope, within 1 %.
    let theta = 1.1 * friction_angle;
    let (slide, acc_x) = incline_run(theta, mu);
    let expected = 9.81 * (theta.sin() - mu * theta.cos());
    // Body-frame x is world-aligned (the puck does not rotate); the slope's x component:
    let along = -acc_x / theta.cos();
    println!("slip: moved {slide:.4} m, acceleration {along:.5} vs {expected:.5} m/s²");
    assert!(slide < -0.01, "did not slide above the friction angle");
    assert!((along - expected).abs() / expected < 0.01, "{along} vs {expected}");
}

/// Fixed sensor biases (`sensor_bias` in a walk scenario): with noise off,
/// each link encoder reads its offset more (to the encoder's resolution) and
/// the IMU reads the true orientation turned by the bias; a wrong count of
/// offsets is refused with its field.
#[test]
fn fixed_sensor_biases_are_what_the_sensors_read() {
    use pointfoot_bridge::sensors::Sensors;
    let robot = hume();
    let mut cfg = BridgeConfig::default();
    cfg.robot = hume_toml();
    cfg.sensors.noise = false;
    let sim = Simulator::new(robot.clone(), &cfg).unwrap();
    let n = robot.config.actuators.len();
    let mut biased = cfg.sensors.clone();
    biased.joint_offsets = (0..n).map(|k| 0.01 * (k as f64 + 1.0)).collect();
    biased.orientation_bias = [0.02, -0.03, 0.01];
    let (mut clean, mut off) = (Sensors::empty_state(n), Sensors::empty_state(n));
    Sensors::new(&cfg.sensors).sample(&sim, &mut clean);
    Sensors::new(&biased).sample(&sim, &mut off);
    let resolution = cfg.sensors.link_encoder_resolution;
    for k in 0..n {
        let d = off.joint_position[k] - clean.joint_position[k];
        assert!((d - biased.joint_offsets[k]).abs() <= resolution, "joint {k}: {d}");
    }
    let q = |o: [f64; 4]| {
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o[3], o[0], o[1], o[2]))
    };
    let turn = (q(clean.imu.orientation).inverse() * q(off.imu.orientation)).scaled_axis();
    assert!((turn - Vector3::from(biased.orientation_bias)).norm() < 1e-12, "{turn}");
    let mut bad = cfg.clone();
    bad.sensors.joint_offsets = vec![0.01; n - 1];
    let e = Simulator::new(robot, &bad).unwrap_err().to_string();
    assert!(e.contains("sensors.joint_offsets"), "{e}");
}
