//! The real-time loop on its own thread against a mock robot whose legs move
//! by the model's fixed-base dynamics (base held), in lockstep: start-up,
//! bumpless controller swaps, safe mode on a stale or insane link and
//! recovery.

mod common;

use std::sync::atomic::Ordering;
use std::time::Duration;

use common::{hume, wait_for};
use pointfoot_control::{JointImpedance, JointImpedanceParams};
use pointfoot_server::rt::mock::{DOWN, HEALTHY, HeldLegs, NAN, STALE};
use pointfoot_server::rt::{self, LoopConfig, LoopMode, SafeReason};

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
    // One tick per 1 ms exchange of the lockstep mock: the count matches robot time.
    let expected = s.time / 1e-3;
    assert!((s.tick as f64 - expected).abs() <= 2.0, "tick {} after {} s", s.tick, s.time);
    assert_eq!(s.timing.ticks, s.tick);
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
        let back = wait_for(&mut handle, "recovery", |s| s.mode == LoopMode::Active);
        // Left only after `safe_exit_ticks` (500) healthy ticks, 1 ms each.
        assert!(back.time - t0 >= 0.5 - 1e-9, "{fault}: left safe mode {} s after", back.time - t0);
        assert_eq!(back.safe_entries, entries + 1);
    }
    handle.stop();
}
