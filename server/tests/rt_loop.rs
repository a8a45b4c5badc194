//! The real-time loop on its own thread against a mock robot whose legs move
//! by the model's fixed-base dynamics (base held), in lockstep: start-up,
//! bumpless controller swaps, safe mode on a stale or insane link and
//! recovery.

use std::sync::Arc;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector};
use pointfoot_control::{JointCommand, JointImpedance, JointImpedanceParams, Measurement};
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_server::rt::{
    self, Hardware, HardwareError, Link, LoopConfig, LoopMode, SafeReason, Timing,
};

fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

const HEALTHY: u8 = 0;
const STALE: u8 = 1;
const NAN: u8 = 2;
const DOWN: u8 = 3;

/// Legs of a held robot: M_jj q̈ = τ − h_j, semi-implicit Euler at 0.25 ms, 1 ms per exchange.
struct HeldLegs {
    robot: Robot,
    data: Data,
    q: Vec<f64>,
    v: Vec<f64>,
    time: f64,
    link: Arc<AtomicU8>,
    damped: Arc<AtomicU64>,
}

impl HeldLegs {
    fn new(robot: Robot) -> (Self, Arc<AtomicU8>, Arc<AtomicU64>) {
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

fn wait_for(
    handle: &mut rt::LoopHandle,
    what: &str,
    mut cond: impl FnMut(&rt::LoopStatus) -> bool,
) -> rt::LoopStatus {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let s = handle.status();
        if cond(&s) {
            return s;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}; last status {s:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn impedance(rise_time: f64) -> Box<JointImpedance> {
    Box::new(JointImpedance::new(JointImpedanceParams { rise_time, ..Default::default() }).unwrap())
}

#[test]
fn start_up_reaches_the_posture_through_the_loop() {
    let robot = hume();
    let (hw, _, _) = HeldLegs::new(robot.clone());
    let mut handle = rt::spawn(robot, Box::new(hw), impedance(0.5), LoopConfig::default()).unwrap();
    let posture = [0.0, (-25f64).to_radians(), 55f64.to_radians()].repeat(2);
    let s = wait_for(&mut handle, "2 s of robot time", |s| s.time >= 2.0);
    assert_eq!(s.mode, LoopMode::Active);
    let err = s.joint_position.iter().zip(&posture).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(err < 1e-4, "posture error {err} rad after 2 s");
    handle.stop();
}

#[test]
fn swaps_apply_at_a_tick_boundary_without_a_torque_jump() {
    let robot = hume();
    let (hw, _, _) = HeldLegs::new(robot.clone());
    let mut handle = rt::spawn(robot, Box::new(hw), impedance(0.3), LoopConfig::default()).unwrap();
    wait_for(&mut handle, "the posture", |s| s.time >= 1.0);
    for k in 0..20 {
        let before = handle.status();
        handle.swap_controller(impedance(0.3 + 0.01 * k as f64), Duration::from_secs(5)).unwrap();
        // The snapshot that shows the swap is published at the end of the tick that applied it.
        let after = wait_for(&mut handle, "the swap in the status", |s| s.swaps_applied == k + 1);
        // At rest at the posture, the new controller starts where the old one was.
        let jump = before
            .joint_torque
            .iter()
            .zip(&after.joint_torque)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(jump < 0.5, "swap {k}: torque jump {jump} N·m");
    }
    // A controller that cannot configure is refused and the old one keeps running.
    let bad =
        JointImpedance::new(JointImpedanceParams { knee: 3.5, ..Default::default() }).unwrap();
    let err = handle.swap_controller(Box::new(bad), Duration::from_secs(1)).unwrap_err();
    assert_eq!(
        err.to_string(),
        "refused: knee: 3.5 rad is outside the limits [-0.349066, 3.490659] of r_knee"
    );
    assert_eq!(handle.status().swaps_applied, 20);
    assert_eq!(handle.status().mode, LoopMode::Active);
    handle.stop();
}

#[test]
fn safe_mode_on_a_stale_insane_or_lost_link_and_back() {
    let robot = hume();
    let (hw, link, damped) = HeldLegs::new(robot.clone());
    let config = LoopConfig { stale_timeout: Duration::from_millis(10), ..Default::default() };
    let mut handle = rt::spawn(robot, Box::new(hw), impedance(0.3), config).unwrap();
    wait_for(&mut handle, "active", |s| s.mode == LoopMode::Active && s.time > 0.1);
    for (fault, reason) in
        [(STALE, SafeReason::StaleState), (NAN, SafeReason::BadState), (DOWN, SafeReason::LinkDown)]
    {
        let entries = handle.status().safe_entries;
        let damped_before = damped.load(Ordering::Relaxed);
        link.store(fault, Ordering::Release);
        let s = wait_for(&mut handle, "safe mode", |s| s.mode == LoopMode::Safe(reason));
        assert_eq!(s.safe_entries, entries + 1);
        assert!(s.joint_torque.iter().all(|t| *t == 0.0));
        assert!(damped.load(Ordering::Relaxed) > damped_before, "damping was not commanded");
        link.store(HEALTHY, Ordering::Release);
        let t0 = s.time;
        wait_for(&mut handle, "recovery", |s| s.mode == LoopMode::Active && s.time > t0 + 0.05);
    }
    handle.stop();
}
