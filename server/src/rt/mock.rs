//! A mock robot for tests and for trying the server without a simulator:
//! the legs move by the model's fixed-base dynamics (the base held in the
//! air), 1 ms per exchange in lockstep. Faults are injected through the
//! shared link state; `damp()` calls are counted. It allocates per step and
//! is not meant for timing measurements.

use std::sync::Arc;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::Duration;

use nalgebra::{DMatrix, DVector};
use pointfoot_control::{JointCommand, Measurement};
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};

use super::{Hardware, HardwareError, Link, Timing};

/// Link states of [`HeldLegs`].
pub const HEALTHY: u8 = 0;
pub const STALE: u8 = 1;
pub const NAN: u8 = 2;
pub const DOWN: u8 = 3;

/// Legs of a held robot: M_jj q̈ = τ − h_j, semi-implicit Euler at 0.25 ms, 1 ms per exchange.
#[derive(Debug)]
pub struct HeldLegs {
    robot: Robot,
    data: Data,
    q: Vec<f64>,
    v: Vec<f64>,
    time: f64,
    link: Arc<AtomicU8>,
    damped: Arc<AtomicU64>,
}

impl HeldLegs {
    pub fn new(robot: Robot) -> (Self, Arc<AtomicU8>, Arc<AtomicU64>) {
        let link = Arc::new(AtomicU8::new(HEALTHY));
        let damped = Arc::new(AtomicU64::new(0));
        let mut q = pointfoot_model::configuration::neutral(&robot.model);
        q[2] = 1.0;
        let hw = HeldLegs {
            data: Data::new(&robot.model),
            v: vec![0.0; robot.model.nv],
            q,
            time: 0.0,
            link: link.clone(),
            damped: damped.clone(),
            robot,
        };
        (hw, link, damped)
    }

    fn step(&mut self, torque: &[f64]) {
        let model = &self.robot.model;
        let idx = self.robot.v_index.clone();
        for _ in 0..4 {
            let dt = 2.5e-4;
            let mass = d::crba(model, &mut self.data, &self.q).clone();
            let h = d::nonlinear_effects(model, &mut self.data, &self.q, &self.v).clone();
            let mjj = DMatrix::from_fn(idx.len(), idx.len(), |r, c| mass[(idx[r], idx[c])]);
            let rhs = DVector::from_fn(idx.len(), |r, _| torque[r] - h[idx[r]]);
            let acc = mjj.cholesky().unwrap().solve(&rhs);
            for (k, &iv) in idx.iter().enumerate() {
                self.v[iv] += acc[k] * dt;
                self.q[self.robot.q_index[k]] += self.v[iv] * dt;
            }
        }
        self.time += 1e-3;
    }
}

impl Hardware for HeldLegs {
    fn actuators(&self) -> usize {
        self.robot.config.actuators.len()
    }
    fn timing(&self) -> Timing {
        Timing::Lockstep
    }
    fn exchange(
        &mut self,
        command: &JointCommand,
        m: &mut Measurement,
    ) -> Result<Link, HardwareError> {
        let state = self.link.load(Ordering::Acquire);
        if state == DOWN {
            return Err(HardwareError::Down("unplugged".into()));
        }
        if state == STALE {
            std::thread::sleep(Duration::from_millis(1));
            return Ok(Link::Stale { age: 1.0 });
        }
        self.step(&command.torque);
        m.time = self.time;
        m.foot_contact = [false, false];
        for (k, (&iq, &iv)) in self.robot.q_index.iter().zip(&self.robot.v_index).enumerate() {
            m.joint_position[k] = self.q[iq];
            m.joint_velocity[k] = self.v[iv];
        }
        if state == NAN {
            m.joint_velocity[0] = f64::NAN;
        }
        Ok(Link::Fresh)
    }
    fn damp(&mut self) {
        self.damped.fetch_add(1, Ordering::Relaxed);
    }
}
