//! SEA torque loop (step response against the linear closed-loop model,
//! passivity), determinism, watchdog and e-stop.

// Scenarios start from the defaults and change the few keys they are about.
#![allow(clippy::field_reassign_with_default)]

mod common;

use common::*;
use pointfoot_bridge::config::{BridgeConfig, HarnessMode};
use pointfoot_bridge::sea::{ResolvedGains, Sea};
use pointfoot_bridge::wire::{ActuatorMode, CommandMsg, Disturbance, GainSchedule, JointCommand};
use pointfoot_bridge::{Bridge, BridgeError};
use pointfoot_model::config::{Actuator, ActuatorKind, Sea as SeaSpec};

/// The SEA of one of Hume's actuators (all of them are).
fn sea_of(a: &Actuator) -> &SeaSpec {
    match a.kind() {
        ActuatorKind::Sea(sea) => sea,
        ActuatorKind::Geared(_) => panic!("{} is not a SEA", a.joint),
    }
}

/// Rise time (10 → 90 %) and overshoot (fraction) of a step response sampled every `dt`.
fn step_metrics(y: &[f64], target: f64, dt: f64) -> (f64, f64) {
    let t10 = y.iter().position(|&v| v >= 0.1 * target).unwrap() as f64 * dt;
    let t90 = y.iter().position(|&v| v >= 0.9 * target).unwrap() as f64 * dt;
    let peak = y.iter().cloned().fold(f64::MIN, f64::max);
    (t90 - t10, (peak - target).max(0.0) / target)
}

/// The SEA with the link locked, stepped at the bridge's 10 kHz.
fn simulated_step(a: &Actuator, schedule: GainSchedule, target: f64) -> Vec<f64> {
    let cfg = BridgeConfig::default();
    let mut sea = Sea::new(a, sea_of(a), &cfg.actuators.stance, &cfg.actuators.swing);
    sea.reset(0.0, 0.0);
    let dt = 1e-4;
    (0..3000)
        .map(|_| {
            sea.control(target, schedule, 0.0, cfg.sensors.motor_encoder_resolution, dt);
            sea.step(0.0, 0.0, dt)
        })
        .collect()
}

/// The continuous linear closed loop (no friction, no quantization, no
/// saturation), integrated by RK4 at 1 µs: the oracle for the discrete loop.
fn linear_step(a: &Actuator, g: &ResolvedGains, target: f64) -> Vec<f64> {
    let sea = sea_of(a);
    let (k, jm) = (sea.stiffness, sea.rotor_inertia);
    let b = sea.damping + g.motor_damping;
    // State: θ, ω, ∫e.  τm = τd + Kp e + Ki ∫e − Dm ω,  e = τd − kθ.
    let f = |x: [f64; 3]| {
        let e = target - k * x[0];
        let tm = target + g.kp * e + g.ki * x[2] - g.motor_damping * x[1];
        [x[1], (tm - k * x[0] - (b - g.motor_damping) * x[1]) / jm, e]
    };
    let h = 1e-6;
    let mut x = [0.0; 3];
    let mut out = Vec::new();
    for i in 0..300_000 {
        let k1 = f(x);
        let k2 = f(std::array::from_fn(|j| x[j] + 0.5 * h * k1[j]));
        let k3 = f(std::array::from_fn(|j| x[j] + 0.5 * h * k2[j]));
        let k4 = f(std::array::from_fn(|j| x[j] + h * k3[j]));
        x = std::array::from_fn(|j| x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]));
        if i % 100 == 99 {
            out.push(k * x[0]);
        }
    }
    out
}

#[test]
fn sea_step_response_matches_the_linear_loop_and_documented_figures() {
    let robot = hume();
    let cfg = BridgeConfig::default();
    // Documented in bridge/README.md (Hume, 20 N·m step, link locked, drive friction on).
    let documented = [(GainSchedule::Stance, 0.020, 0.15), (GainSchedule::Swing, 0.014, 0.18)];
    for a in &robot.config.actuators {
        for &(schedule, max_rise, max_overshoot) in &documented {
            let gains = match schedule {
                GainSchedule::Stance => ResolvedGains::resolve(&cfg.actuators.stance, sea_of(a)),
                GainSchedule::Swing => ResolvedGains::resolve(&cfg.actuators.swing, sea_of(a)),
            };
            assert!(gains.passivity_margin(sea_of(a)) >= 0.0);
            let mut frictionless = a.clone();
            frictionless.sea.as_mut().expect("a SEA").friction = 0.0;
            // A small step (4 N·m) keeps the motor out of saturation, where the loop is linear.
            let (rise_lin, os_lin) =
                step_metrics(&linear_step(&frictionless, &gains, 4.0), 4.0, 1e-4);
            let (rise_sim, os_sim) =
                step_metrics(&simulated_step(&frictionless, schedule, 4.0), 4.0, 1e-4);
            // Discrete loop vs continuous model: rise within 5 % (+ one sample), overshoot within 1 point.
            assert!(
                (rise_sim - rise_lin).abs() <= 0.05 * rise_lin + 1e-4,
                "{} {schedule:?}: rise {rise_sim} vs {rise_lin}",
                a.joint
            );
            assert!(
                (os_sim - os_lin).abs() <= 0.01,
                "{} {schedule:?}: overshoot {os_sim} vs {os_lin}",
                a.joint
            );
            let (rise, os) = step_metrics(&simulated_step(a, schedule, 20.0), 20.0, 1e-4);
            println!(
                "{:12} {schedule:?}: rise {:.2} ms (linear {:.2}), overshoot {:.1} % (linear {:.1}), bandwidth {:.1} Hz",
                a.joint,
                rise * 1e3,
                rise_lin * 1e3,
                os * 100.0,
                os_lin * 100.0,
                gains.bandwidth_hz(sea_of(a))
            );
            assert!(
                rise <= max_rise && os <= max_overshoot,
                "{} {schedule:?}: rise {rise}, overshoot {os}",
                a.joint
            );
        }
    }
}

#[test]
fn torque_loop_is_passive_for_every_allowed_setting() {
    // Re Y(jω) ≥ 0 on a log grid for gains at the edge of the allowed range.
    let robot = hume();
    for a in &robot.config.actuators {
        for kp in [0.0, 1.0, 10.0] {
            for zeta in [0.1, 0.8, 3.0] {
                let g = ResolvedGains::resolve(
                    &pointfoot_bridge::config::TorqueGains {
                        kp,
                        damping_ratio: zeta,
                        ki_fraction: 1.0,
                    },
                    sea_of(a),
                );
                let sea = sea_of(a);
                let (k, jm) = (sea.stiffness, sea.rotor_inertia);
                let b = sea.damping + g.motor_damping;
                for i in 0..200 {
                    let w = 10f64.powf(-1.0 + 6.0 * f64::from(i) / 199.0);
                    // Y(jω) = jω/k + ((1+Kp) jω + Ki) / (jω (Jm jω + B))
                    let s = nalgebra::Complex::new(0.0, w);
                    let y = s / k + ((1.0 + g.kp) * s + g.ki) / (s * (s * jm + b));
                    assert!(
                        y.re >= -1e-12 * y.norm(),
                        "{} kp {kp} ζ {zeta} ω {w}: Re Y = {}",
                        a.joint,
                        y.re
                    );
                }
            }
        }
    }
}

fn held_config(seed: u64) -> BridgeConfig {
    let mut cfg = BridgeConfig::default();
    cfg.robot = hume_toml();
    cfg.harness.mode = HarnessMode::Held;
    cfg.sensors.seed = seed;
    cfg
}

fn pd_command(seq: u64, state_q: &[f64], phase: f64) -> CommandMsg {
    let nominal = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    CommandMsg {
        version: 1,
        seq,
        state_seq: 0,
        joints: (0..6)
            .map(|k| JointCommand {
                tau: 5.0 * (phase + k as f64).sin(),
                q: nominal[k],
                kp: 150.0,
                kd: 4.0,
                schedule: if k < 3 { GainSchedule::Stance } else { GainSchedule::Swing },
                ..JointCommand::default()
            })
            .chain(std::iter::empty())
            .map(|mut j| {
                j.tau += 0.01 * state_q.iter().sum::<f64>();
                j
            })
            .collect(),
    }
}

/// Runs 300 periods closing a loop on the noisy state, returns the serialized trace.
fn trace(seed: u64) -> Vec<String> {
    let mut bridge = Bridge::from_config(&held_config(seed)).unwrap();
    bridge
        .disturb(&Disturbance::Push {
            link: "torso".into(),
            point: [0.0, 0.0, 0.3],
            force: [30.0, 0.0, 0.0],
            duration: 0.05,
        })
        .unwrap();
    let mut out = Vec::new();
    let mut q = bridge.latest_state().joint_position.clone();
    for seq in 1..=300 {
        bridge.submit(&pd_command(seq, &q, seq as f64 * 0.01)).unwrap();
        let s = bridge.advance().unwrap().clone();
        q.copy_from_slice(&s.joint_position);
        out.push(serde_json::to_string(&s).unwrap());
        out.push(serde_json::to_string(bridge.ground_truth()).unwrap());
    }
    out
}

#[test]
fn same_seed_and_commands_give_a_bit_identical_trace() {
    // serde_json prints f64 in shortest round-trip form: equal strings ⇔ equal bits.
    let a = trace(42);
    let b = trace(42);
    assert_eq!(a, b);
    let c = trace(43);
    assert_ne!(a, c, "the seed must change the sensor noise");
}

#[test]
fn watchdog_damps_after_the_timeout_and_recovers() {
    let mut bridge = Bridge::from_config(&held_config(1)).unwrap();
    // No command yet: damping.
    assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::DampingWatchdog);
    let q = bridge.latest_state().joint_position.clone();
    for seq in 1..=50 {
        bridge.submit(&pd_command(seq, &q, 0.0)).unwrap();
        assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::Active);
    }
    // Silence: active for the 20 ms timeout (20 periods), damping on the 21st.
    for k in 1..=25 {
        let mode = bridge.advance().unwrap().mode;
        let expected = if k <= 20 { ActuatorMode::Active } else { ActuatorMode::DampingWatchdog };
        assert_eq!(mode, expected, "period {k} after the last command");
    }
    // In damping, the desired torque is −b q̇ on every joint.
    let b = BridgeConfig::default().actuators.safe_damping;
    for _ in 0..5 {
        bridge.advance();
    }
    let robot = bridge.simulator().robot().clone();
    for k in 0..6 {
        let qd = bridge.simulator().v()[robot.v_index[k]];
        let tau = bridge.simulator().desired_torque_now(k);
        assert!((tau + b * qd).abs() <= 1e-12 * (1.0 + (b * qd).abs()), "{tau} vs {}", -b * qd);
    }
    bridge.submit(&pd_command(99, &q, 0.0)).unwrap();
    let s = bridge.advance().unwrap();
    assert_eq!((s.mode, s.command_seq), (ActuatorMode::Active, 99));
}

#[test]
fn estop_damps_at_once_and_latches_until_released() {
    let mut bridge = Bridge::from_config(&held_config(1)).unwrap();
    let q = bridge.latest_state().joint_position.clone();
    bridge.submit(&pd_command(1, &q, 0.0)).unwrap();
    assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::Active);
    bridge.set_estop(true);
    assert_eq!(bridge.mode(), ActuatorMode::DampingEstop);
    for seq in 2..10 {
        bridge.submit(&pd_command(seq, &q, 0.0)).unwrap();
        assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::DampingEstop);
    }
    bridge.set_estop(false);
    bridge.submit(&pd_command(10, &q, 0.0)).unwrap();
    assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::Active);
}

#[test]
fn malformed_commands_are_refused_without_effect() {
    let mut bridge = Bridge::from_config(&held_config(1)).unwrap();
    let q = bridge.latest_state().joint_position.clone();
    let mut bad = pd_command(1, &q, 0.0);
    bad.joints.pop();
    assert_eq!(bridge.submit(&bad).unwrap_err().to_string(), "joints: expected 6 entries, got 5");
    let mut bad = pd_command(1, &q, 0.0);
    bad.joints[2].kp = f64::NAN;
    assert_eq!(bridge.submit(&bad).unwrap_err().to_string(), "joints[2].kp: NaN is not finite");
    let mut bad = pd_command(1, &q, 0.0);
    bad.version = 2;
    assert!(bridge.submit(&bad).unwrap_err().to_string().starts_with("version: 2"));
    assert_eq!(bridge.advance().unwrap().mode, ActuatorMode::DampingWatchdog);
}

#[test]
fn command_latency_and_sensor_delay_shift_by_whole_periods() {
    let mut cfg = held_config(1);
    cfg.faults.command_latency = 3;
    cfg.faults.sensor_delay = 2;
    let mut bridge = Bridge::from_config(&cfg).unwrap();
    let q = bridge.latest_state().joint_position.clone();
    let mut seen = Vec::new();
    for seq in 1..=8 {
        bridge.submit(&pd_command(seq, &q, 0.0)).unwrap();
        let s = bridge.advance().unwrap();
        seen.push((s.seq, s.command_seq));
    }
    // Command n (sent before period n−1) acts from period n+2, so sample n+3
    // carries it; sample s is seen two periods late, at the s+2-th advance.
    assert_eq!(seen, [(0, 0), (0, 0), (1, 0), (2, 0), (3, 0), (4, 1), (5, 2), (6, 3)]);
}

#[test]
fn bad_config_names_the_key() {
    let e = BridgeConfig::from_toml_str("[contact]\nstiffness = -3.0\n", "b.toml").unwrap_err();
    assert_eq!(e.to_string(), "contact.stiffness: -3 must be finite and > 0");
    let e = BridgeConfig::from_toml_str(
        "[actuators.swing]\nkp = 1.0\ndamping_ratio = 0.5\nki_fraction = 1.5\n",
        "b.toml",
    )
    .unwrap_err();
    assert!(e.to_string().starts_with("actuators.swing.ki_fraction: 1.5 must be in [0, 1]"), "{e}");
    let e = BridgeConfig::from_toml_str("[physics]\nbogus = 1\n", "b.toml").unwrap_err();
    assert!(e.to_string().contains("b.toml") && e.to_string().contains("bogus"), "{e}");
}

#[test]
fn deploy_config_documents_exactly_the_defaults() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/bridge.toml");
    let mut cfg = BridgeConfig::from_file(&path).unwrap();
    let mut default = BridgeConfig::default();
    cfg.robot = "x".into();
    default.robot = "x".into();
    assert_eq!(cfg, default);
}

/// Sequence numbers: a duplicated or overtaken command is refused while its
/// stream is live; after the watchdog has fired, a new controller may start
/// again from 1.
#[test]
fn stale_commands_are_refused_until_the_watchdog_ends_their_stream() {
    let cfg = held_config(1);
    let mut bridge = Bridge::from_config(&cfg).unwrap();
    let q = bridge.latest_state().joint_position.clone();
    bridge.submit(&pd_command(5, &q, 0.0)).unwrap();
    assert_eq!(bridge.advance().unwrap().command_seq, 5);
    for seq in [5, 4, 1] {
        match bridge.submit(&pd_command(seq, &q, 0.0)) {
            Err(BridgeError::StaleCommand { seq: s, newest: 5 }) => assert_eq!(s, seq),
            other => panic!("seq {seq}: {other:?}"),
        }
    }
    bridge.submit(&pd_command(6, &q, 0.0)).unwrap();
    assert_eq!(bridge.advance().unwrap().command_seq, 6);
    // The controller goes quiet until the watchdog damps the joints ...
    let periods = (cfg.watchdog.timeout / cfg.timing.control_period).ceil() as usize + 1;
    for _ in 0..periods {
        bridge.advance();
    }
    assert_eq!(bridge.mode(), ActuatorMode::DampingWatchdog);
    // ... and a restarted one counts from 1 again.
    bridge.submit(&pd_command(1, &q, 0.0)).unwrap();
    let s = bridge.advance().unwrap();
    assert_eq!((s.mode, s.command_seq), (ActuatorMode::Active, 1));
}

/// The link's faults travel as a disturbance; the in-process bridge, which
/// has no link, refuses them with the reason.
#[test]
fn link_faults_parse_as_a_disturbance_and_an_embedded_bridge_refuses_them() {
    let d: Disturbance = serde_json::from_str(
        r#"{"kind": "link_faults", "state": {"drop": 0.05, "spike_probability": 0.01, "spike_ms": 2}, "seed": 3}"#,
    )
    .unwrap();
    let Disturbance::LinkFaults(f) = &d else { panic!("{d:?}") };
    assert_eq!((f.state.drop, f.state.spike_ms, f.command.drop, f.seed), (0.05, 2.0, 0.0, 3));
    f.validate("disturbance").unwrap();
    let mut bad = *f;
    bad.command.drop = 1.0;
    assert_eq!(
        bad.validate("disturbance").unwrap_err().to_string(),
        "disturbance.command.drop: 1 must be in [0, 1)"
    );
    bad = *f;
    bad.state.spike_ms = f64::NAN;
    assert!(
        bad.validate("faults.link")
            .unwrap_err()
            .to_string()
            .starts_with("faults.link.state.spike_ms")
    );
    let e: Result<Disturbance, _> = serde_json::from_str(r#"{"kind": "link_faults", "stat": {}}"#);
    assert!(e.unwrap_err().to_string().contains("unknown field `stat`"));
    let mut bridge = Bridge::from_config(&held_config(1)).unwrap();
    assert!(bridge.disturb(&d).unwrap_err().to_string().contains("bridge node's Zenoh link"));
}

/// The swing gain scaled from the model: Hume keeps the default, and a robot
/// whose rotors are heavier against its legs gets the gain that makes them
/// look as light against the leg as Hume's (rotor inertia / (1 + Kp) over the
/// link's); the stance gains stay.
#[test]
fn the_swing_gain_makes_the_rotors_as_light_against_the_leg_as_humes() {
    let defaults = BridgeConfig::default().actuators;
    let humes = BridgeConfig::for_robot(&hume()).unwrap().actuators;
    assert_eq!((humes.swing, humes.stance), (defaults.swing, defaults.stance));
    let mut heavy = hume();
    for a in &mut heavy.config.actuators {
        if let Some(s) = &mut a.sea {
            s.rotor_inertia *= 3.0;
        }
    }
    let ratio = heavy.rotor_to_link_inertia().unwrap();
    assert!((ratio / hume().rotor_to_link_inertia().unwrap() - 3.0).abs() < 1e-12);
    let scaled = BridgeConfig::for_robot(&heavy).unwrap().actuators;
    let apparent = ratio / (1.0 + scaled.swing.kp);
    assert!((apparent - 3.71 / (1.0 + defaults.swing.kp)).abs() < 1e-12, "{scaled:?}");
    assert_eq!(scaled.stance, defaults.stance);
    assert_eq!(
        (scaled.swing.damping_ratio, scaled.swing.ki_fraction),
        (defaults.swing.damping_ratio, defaults.swing.ki_fraction)
    );
}
