//! Sensor models: quantized encoders, a noisy biased IMU, foot switches.
//! Noise comes from one ChaCha stream seeded by the config, so a run is
//! reproducible bit for bit.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::SensorConfig;
use crate::drive::Drive;
use crate::sea::quantize;
use crate::sim::Simulator;
use crate::wire::HardwareState;

/// The sensor suite with its noise generator and drawn biases.
#[derive(Debug, Clone)]
pub struct Sensors {
    cfg: SensorConfig,
    rng: ChaCha8Rng,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
}

impl Sensors {
    pub fn new(cfg: &SensorConfig) -> Sensors {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let (mut gyro_bias, mut accel_bias) = (Vector3::zeros(), Vector3::zeros());
        if cfg.noise {
            gyro_bias = gaussian3(&mut rng) * cfg.gyro_bias;
            accel_bias = gaussian3(&mut rng) * cfg.accel_bias;
        }
        Sensors { cfg: cfg.clone(), rng, gyro_bias, accel_bias }
    }

    /// A preallocated sample for a robot with `actuators` joints.
    pub fn empty_state(actuators: usize) -> HardwareState {
        HardwareState {
            version: crate::wire::WIRE_VERSION,
            joint_position: vec![0.0; actuators],
            joint_velocity: vec![0.0; actuators],
            motor_position: vec![0.0; actuators],
            motor_velocity: vec![0.0; actuators],
            spring_torque: vec![0.0; actuators],
            motor_torque: vec![0.0; actuators],
            ..HardwareState::default()
        }
    }

    #[inline]
    fn noise(&mut self, std: f64) -> f64 {
        if self.cfg.noise && std > 0.0 { std * gaussian(&mut self.rng) } else { 0.0 }
    }

    /// Samples every sensor into `out` (no allocation). Time stamp, mode and
    /// sequence numbers are the caller's.
    pub fn sample(&mut self, sim: &Simulator, out: &mut HardwareState) {
        let robot = sim.robot();
        let (q, v) = (sim.q(), sim.v());
        for (k, drive) in sim.drives().iter().enumerate() {
            let (iq, iv) = (robot.q_index[k], robot.v_index[k]);
            let offset = self.cfg.joint_offsets.get(k).copied().unwrap_or(0.0);
            out.joint_position[k] = quantize(q[iq] + offset, self.cfg.link_encoder_resolution);
            out.joint_velocity[k] = v[iv] + self.noise(self.cfg.velocity_noise);
            if sim.is_ideal() {
                out.motor_position[k] = out.joint_position[k];
                out.motor_velocity[k] = out.joint_velocity[k];
                out.spring_torque[k] = 0.0;
                out.motor_torque[k] = 0.0;
                continue;
            }
            match drive {
                Drive::Sea(sea) => {
                    out.motor_position[k] = quantize(sea.theta, self.cfg.motor_encoder_resolution);
                    out.motor_velocity[k] = sea.omega + self.noise(self.cfg.velocity_noise);
                    out.spring_torque[k] = sea.spring_torque + self.noise(self.cfg.torque_noise);
                    out.motor_torque[k] = sea.motor_torque;
                }
                // The rotor turns with the joint: its encoder reads the joint
                // angle (joint side, no link-encoder offset); the torque
                // sensed is the one applied to the joint.
                Drive::Geared(geared) => {
                    out.motor_position[k] = quantize(q[iq], self.cfg.motor_encoder_resolution);
                    out.motor_velocity[k] = v[iv] + self.noise(self.cfg.velocity_noise);
                    out.spring_torque[k] =
                        geared.applied_torque + self.noise(self.cfg.torque_noise);
                    out.motor_torque[k] = geared.motor_torque;
                }
            }
        }
        // IMU at the base origin, base axes.
        let orientation = sim.base_orientation();
        let tilt = Vector3::new(
            self.noise(self.cfg.orientation_noise),
            self.noise(self.cfg.orientation_noise),
            self.noise(self.cfg.orientation_noise),
        );
        let bias = Vector3::from(self.cfg.orientation_bias);
        let measured = orientation
            * UnitQuaternion::from_scaled_axis(bias)
            * UnitQuaternion::from_scaled_axis(tilt);
        let c = measured.quaternion().coords;
        out.imu.orientation = [c.x, c.y, c.z, c.w];
        let w = Vector3::new(v[3], v[4], v[5]);
        let vl = Vector3::new(v[0], v[1], v[2]);
        let a = sim.acceleration();
        // Specific force: classical acceleration of the origin minus gravity, base frame.
        let classical = Vector3::new(a[0], a[1], a[2]) + w.cross(&vl);
        let specific = classical - orientation.inverse_transform_vector(&sim.model().gravity);
        for i in 0..3 {
            out.imu.angular_velocity[i] =
                w[i] + self.gyro_bias[i] + self.noise(self.cfg.gyro_noise);
            out.imu.linear_acceleration[i] =
                specific[i] + self.accel_bias[i] + self.noise(self.cfg.accel_noise);
        }
        for (side, foot) in sim.feet().iter().enumerate() {
            out.contact[side] = foot.truth.normal_force > self.cfg.contact_threshold;
        }
        out.fallen = sim.fallen();
        out.harness = Some(sim.harness());
        out.harness_moving = sim.harness_moving();
    }
}

/// Standard normal by Box-Muller (one value per call; the pair's twin is discarded
/// so the stream position depends only on the number of calls).
#[inline]
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng))
}
