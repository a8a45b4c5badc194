//! Shared fixtures: Hume's description, configs for the scenarios, a standing pose.
#![allow(dead_code)]

use std::path::PathBuf;

use nalgebra::{UnitQuaternion, Vector3};
use pointfoot_bridge::config::{BridgeConfig, GroundConfig, HarnessMode};
use pointfoot_model::Data;
use pointfoot_model::config::Robot;
use pointfoot_model::dynamics;

pub fn hume_toml() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume/hume.toml")
}

pub fn hume() -> Robot {
    Robot::load(hume_toml()).expect("Hume loads")
}

/// Free flight: no ground, ideal actuators, no joint stops, no harness, no
/// noise: the passive multibody.
pub fn free_flight_config() -> BridgeConfig {
    let mut cfg = BridgeConfig::default();
    cfg.robot = hume_toml();
    cfg.terrain.ground = GroundConfig::None;
    cfg.actuators.ideal = true;
    cfg.physics.joint_stops = false;
    cfg.harness.mode = HarnessMode::Free;
    cfg.sensors.noise = false;
    cfg
}

/// Standing pose (hip −25°, knee 55°) with the base pitched so that the CoM
/// is over the midpoint of the feet, the feet `clearance` above z = 0.
pub fn standing_q(robot: &Robot, clearance: f64) -> Vec<f64> {
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut q = pointfoot_model::configuration::neutral(model);
    let joints = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    for (k, &j) in joints.iter().enumerate() {
        q[robot.q_index[k]] = j;
    }
    let offset = |q: &mut Vec<f64>, pitch: f64, data: &mut Data| {
        let quat = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
        let c = quat.quaternion().coords;
        q[3..7].copy_from_slice(&[c.x, c.y, c.z, c.w]);
        dynamics::forward_kinematics(model, data, q);
        dynamics::update_frame_placements(model, data);
        let com = dynamics::center_of_mass(model, data);
        let feet: Vec<Vector3<f64>> =
            robot.foot_frames.iter().map(|&f| data.o_m_f[f].translation).collect();
        let mid = (feet[0] + feet[1]) * 0.5;
        (com.x - mid.x, feet[0].z.min(feet[1].z))
    };
    // Bisection on the pitch for a CoM over the feet.
    let (mut lo, mut hi) = (-0.6, 0.6);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        let (dx, _) = offset(&mut q, mid, &mut data);
        let (dlo, _) = offset(&mut q, lo, &mut data);
        if (dx > 0.0) == (dlo > 0.0) { lo = mid } else { hi = mid }
    }
    let (_, lowest) = offset(&mut q, 0.5 * (lo + hi), &mut data);
    q[2] += clearance + robot.config.feet.radius - lowest;
    q
}
