//! A client holds Hume in the `held` harness over Zenoh loopback for 10 s of
//! simulated time (lockstep, 10 000 exchanges), closing joint PD loops on
//! the published hardware state. Bounded: at most 120 s of wall time.

// Scenarios start from the defaults and change the few keys they are about.
#![allow(clippy::field_reassign_with_default)]

use std::sync::mpsc;
use std::time::{Duration, Instant};

use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::{BridgeConfig, HarnessMode, NetworkConfig, TimingMode};
use pointfoot_bridge::keys::Keys;
use pointfoot_bridge::wire::{
    ActuatorMode, CommandMsg, EstopMsg, GainSchedule, GroundTruth, HardwareState, JointCommand,
};
use pointfoot_bridge_node::{BridgeNode, zenoh_config};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

const PORT: u16 = 17_461;

#[test]
fn client_holds_the_robot_in_the_harness_for_ten_seconds() {
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut cfg = BridgeConfig::default();
    cfg.robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml").into();
    cfg.harness.mode = HarnessMode::Held;
    cfg.timing.mode = TimingMode::Lockstep;
    cfg.network = NetworkConfig {
        namespace: "loopback_test".into(),
        mode: "peer".into(),
        listen: vec![format!("tcp/127.0.0.1:{PORT}")],
        connect: vec![],
        ..Default::default()
    };
    let bridge = Bridge::from_config(&cfg).unwrap();
    let node = BridgeNode::start(bridge, &cfg, "loopback_test").unwrap();

    let client_net = NetworkConfig {
        namespace: String::new(),
        mode: "peer".into(),
        listen: vec![],
        connect: vec![format!("tcp/127.0.0.1:{PORT}")],
        ..Default::default()
    };
    let session = zenoh::open(zenoh_config(&client_net).unwrap()).wait().unwrap();
    let keys = Keys::new("loopback_test");
    let (tx, rx) = mpsc::channel::<HardwareState>();
    let _state_sub = session
        .declare_subscriber(keys.state.clone())
        .callback(move |s| {
            if let Ok(st) = serde_json::from_slice::<HardwareState>(&s.payload().to_bytes()) {
                let _ = tx.send(st);
            }
        })
        .wait()
        .unwrap();
    let (ttx, trx) = mpsc::channel::<GroundTruth>();
    let _truth_sub = session
        .declare_subscriber(keys.ground_truth.clone())
        .callback(move |s| {
            if let Ok(t) = serde_json::from_slice::<GroundTruth>(&s.payload().to_bytes()) {
                let _ = ttx.send(t);
            }
        })
        .wait()
        .unwrap();
    let command_pub = session
        .declare_publisher(keys.command.clone())
        .priority(Priority::RealTime)
        .express(true)
        .congestion_control(CongestionControl::Drop)
        .wait()
        .unwrap();
    // Wait for the bridge's liveliness token.
    loop {
        assert!(Instant::now() < deadline, "bridge never became alive");
        let replies = session
            .liveliness()
            .get(keys.bridge_alive.clone())
            .timeout(Duration::from_millis(500))
            .wait()
            .unwrap();
        if replies.recv_timeout(Duration::from_millis(500)).ok().flatten().is_some() {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(200));

    let nominal = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    let command = |seq: u64, state: Option<&HardwareState>| CommandMsg {
        version: 1,
        seq,
        state_seq: state.map_or(0, |s| s.seq),
        joints: (0..6)
            .map(|k| {
                // Client-side PD on the link encoders; the bridge's loop tracks the torque.
                let (q, qd) =
                    state.map_or((nominal[k], 0.0), |s| (s.joint_position[k], s.joint_velocity[k]));
                JointCommand {
                    tau: 200.0 * (nominal[k] - q) - 6.0 * qd,
                    schedule: GainSchedule::Swing,
                    ..JointCommand::default()
                }
            })
            .collect(),
    };
    let mut last: Option<HardwareState> = None;
    let mut resent = 0;
    let mut seq = 0;
    let start = Instant::now();
    while last.as_ref().is_none_or(|s| s.t < 10.0 - 1e-9) {
        assert!(Instant::now() < deadline, "timed out at t = {:?}", last.map(|s| s.t));
        seq += 1;
        command_pub.put(serde_json::to_vec(&command(seq, last.as_ref())).unwrap()).wait().unwrap();
        match rx.recv_timeout(Duration::from_millis(500)) {
            Ok(s) => {
                if s.seq > 1 {
                    assert_eq!(s.mode, ActuatorMode::Active, "period {}", s.seq);
                    assert_eq!(s.command_seq, seq, "the state answers the command just sent");
                }
                last = Some(s);
            }
            Err(_) => resent += 1, // a lost first command before the routes settled
        }
        assert!(resent < 10, "too many lost exchanges");
    }
    let wall = start.elapsed();
    let state = last.unwrap();
    // A PD without gravity compensation sags by τ_g / kp (≈ 0.16 rad at the
    // knees); the point is that the loop holds and stays active.
    for k in 0..6 {
        assert!(
            (state.joint_position[k] - nominal[k]).abs() < 0.2,
            "joint {k} at {} after 10 s",
            state.joint_position[k]
        );
    }
    // Ground truth: base still at the harness anchor (the held spring sags by m g / k ≈ 1.1 cm).
    let mut truth = None;
    while let Ok(t) = trx.recv_timeout(Duration::from_millis(200)) {
        truth = Some(t);
    }
    let truth = truth.expect("ground truth published");
    assert!((truth.q[2] - cfg.harness.anchor[2]).abs() < 0.03, "base height {}", truth.q[2]);
    assert!(!truth.fallen);
    println!(
        "10 s held over zenoh: {seq} exchanges in {:.2} s wall ({:.1} µs per lockstep round trip)",
        wall.as_secs_f64(),
        wall.as_secs_f64() / seq as f64 * 1e6
    );

    // E-stop over zenoh: damping from the next period on.
    let estop_pub = session
        .declare_publisher(keys.estop.clone())
        .priority(Priority::RealTime)
        .congestion_control(CongestionControl::Block)
        .wait()
        .unwrap();
    estop_pub
        .put(serde_json::to_vec(&EstopMsg { version: 1, engaged: true }).unwrap())
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    seq += 1;
    command_pub.put(serde_json::to_vec(&command(seq, Some(&state))).unwrap()).wait().unwrap();
    let s = rx.recv_timeout(Duration::from_secs(2)).expect("state after e-stop");
    assert_eq!(s.mode, ActuatorMode::DampingEstop);
    assert_eq!(node.stats.rejected.load(std::sync::atomic::Ordering::Relaxed), 0);
    node.stop().unwrap();
    session.close().wait().unwrap();
}
