//! Faults while walking, with the server and the bridge as separate
//! processes over Zenoh in real time: a lossy link (the bridge node's fault
//! layer), the bridge killed mid-step, the server killed mid-step.
//! `docs/reliability.md` has the longer runs these are the CI-sized versions of.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pointfoot_e2e::{Proc, Server, free_port, metric as sample, start_bridge_with};
use serde_json::{Value, json};
use zenoh::Wait;

/// The server's stale timeout for these tests: 50 ms instead of 10. This VM
/// stalls now and then for more than 10 ms, and a real-time walk on a
/// perfect link ends at such a gap as often as on a lossy one
/// (`docs/reliability.md`); these tests are about the faults they inject.
/// A killed bridge is caught by its liveliness token, not by this timeout.
const TOLERANT: &str = "[control]\nstale_timeout = 0.05\n";

fn robot_time(s: &Value) -> f64 {
    s["robot"]["time"].as_f64().unwrap_or(0.0)
}

/// Waits for the held posture, then `mode start`.
fn start_walking(server: &Server) {
    server.wait_status("the posture", Duration::from_secs(60), |s| {
        s["mode"] == "active" && s["phase"] == "held" && robot_time(s) > 2.5
    });
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 200, "{text}");
}

/// 5 % loss and 2 ms stalls on both directions from the bridge's config, then
/// duplicates and reordering added at run time over Zenoh: the robot keeps
/// walking, the loop never enters safe mode, stale commands and states are
/// refused by their sequence numbers, and every fault kind is counted in
/// the server's `/metrics`.
#[test]
fn a_lossy_link_keeps_the_robot_walking_and_every_fault_is_counted() {
    let server = Server::external_with("real_time", TOLERANT, &[]);
    server.wait_ready(Duration::from_secs(10));
    let faults = "[faults.link]\nseed = 11\n\
        [faults.link.state]\ndrop = 0.05\nspike_probability = 0.01\nspike_ms = 2.0\n\
        [faults.link.command]\ndrop = 0.05\nspike_probability = 0.01\nspike_ms = 2.0\n";
    let bport = free_port();
    let _bridge = start_bridge_with(server.zenoh, "real_time", 300.0, Some(bport), faults);
    start_walking(&server);
    // The bridge's own keys: a client of the bridge (peers do not route for others).
    let client = pointfoot_e2e::ZenohClient::connect(bport, "hume");
    let walking = server.wait_status("walking", Duration::from_secs(30), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 5 || s["fall"].is_object()
    });
    assert!(walking["fall"].is_null(), "{walking}");
    let safe_before = walking["safe_entries"].clone();
    // Run time: duplicates and reordering on top of the loss and the stalls.
    let both = json!({"drop": 0.05, "spike_probability": 0.01, "spike_ms": 2.0,
                      "duplicate": 0.02, "reorder": 0.02, "reorder_ms": 1.5});
    let msg = json!({"version": 1, "disturbance":
        {"kind": "link_faults", "seed": 12, "state": both, "command": both}});
    client.session.put("hume/ctl/sim/disturbance", msg.to_string()).wait().unwrap();
    let s = server.wait_status("40 steps", Duration::from_secs(120), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 40 || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "the robot fell on a lossy link: {s}");
    assert_eq!((&s["walking"], &s["safe_entries"]), (&true.into(), &safe_before), "{s}");
    // The bridge reports its counts once a second.
    std::thread::sleep(Duration::from_millis(1500));
    let m = server.http("GET", "/metrics", None, None).1;
    for dir in ["state", "command"] {
        for fault in ["drop", "duplicate", "reorder", "delay", "spike"] {
            let name = format!(
                "pointfoot_bridge_link_faults_total{{direction=\"{dir}\",fault=\"{fault}\"}}"
            );
            assert!(sample(&m, &name) > 0.0, "{name} is 0");
        }
    }
    let accepted = sample(&m, r#"pointfoot_bridge_commands_total{outcome="accepted"}"#);
    let stale = sample(&m, r#"pointfoot_bridge_commands_total{outcome="stale"}"#);
    let dropped =
        sample(&m, r#"pointfoot_bridge_link_faults_total{direction="command",fault="drop"}"#);
    assert!(stale > 0.0, "duplicated and overtaken commands are refused");
    // About 5 % lost: within a factor of two either way.
    let loss = dropped / (accepted + stale + dropped);
    assert!((0.025..0.1).contains(&loss), "command loss {loss}");
    assert!(sample(&m, r#"pointfoot_link_states_rejected_total{reason="stale"}"#) > 0.0);
    assert!(sample(&m, "pointfoot_link_states_lost_total") > 0.0);
    assert_eq!(sample(&m, r#"pointfoot_link_states_rejected_total{reason="malformed"}"#), 0.0);
    eprintln!(
        "{} steps, {accepted} commands accepted, {stale} stale, {dropped} dropped; ticks {}",
        s["steps"], s["ticks"]
    );
}

/// The bridge killed mid-step: safe mode within 10 ms of the last fresh
/// sample's timeout; a new bridge finds the robot held, and the server
/// catches it (it does not resume the walk on its own).
#[test]
fn killing_the_bridge_mid_step_means_safe_mode_and_a_new_bridge_finds_it_held() {
    let server = Server::external_with("real_time", TOLERANT, &[]);
    server.wait_ready(Duration::from_secs(10));
    let mut bridge = start_bridge_with(server.zenoh, "real_time", 300.0, None, "");
    start_walking(&server);
    let s = server.wait_status("a lift after 5 steps", Duration::from_secs(60), |s| {
        (s["steps"].as_u64().unwrap_or(0) >= 5 && s["phase"] == "lift") || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "{s}");
    bridge.kill();
    let safe = server.wait_status("safe mode", Duration::from_secs(5), |s| s["mode"] == "safe");
    let after_fresh = safe["safe_entry_after_fresh_ms"].as_f64().unwrap();
    // Detectable once no fresh sample came for the stale timeout (10 ms).
    assert!(after_fresh <= 20.0, "safe mode {after_fresh} ms after the last fresh sample");
    let _bridge = start_bridge_with(server.zenoh, "real_time", 300.0, None, "");
    let back = server.wait_status("held again", Duration::from_secs(30), |s| {
        s["mode"] == "active" && s["bridge"]["alive"] == true && s["phase"] == "held"
    });
    assert_eq!(back["walking"], false, "{back}");
    // It stays held: 1 s of the new bridge's robot time.
    let t0 = robot_time(&back);
    let deadline = Instant::now() + Duration::from_secs(30);
    while robot_time(&server.get("/api/v1/status")) < t0 + 1.0 {
        let s = server.get("/api/v1/status");
        assert_eq!((&s["phase"], &s["mode"]), (&"held".into(), &"active".into()), "{s}");
        assert!(Instant::now() < deadline, "{s}");
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("safe mode {after_fresh:.2} ms after the last fresh sample");
}

/// A state sample as the bridge publishes it: (time, actuator mode, command seq).
type Trace = Arc<Mutex<Vec<(f64, String, u64)>>>;

/// The server killed mid-step: the bridge's watchdog damps the joints
/// within its 20 ms timeout of the first missing command, stays damping, and the
/// rope catches the robot; a restarted server raises it out of the rope in
/// the harness, refuses `start` until it hangs there, then walks again.
#[test]
fn killing_the_server_mid_step_means_damping_within_20_ms_and_a_new_server_takes_over() {
    let (http, zport, bport) = (free_port(), free_port(), free_port());
    let server = || -> Server {
        let dir = pointfoot_e2e::scratch(&format!("serve-kill-{http}"));
        let cfg = dir.join("server.toml");
        let text = format!("[bridge]\nmode = \"external\"\ntiming = \"real_time\"\n{TOLERANT}");
        std::fs::write(&cfg, text).unwrap();
        Server::start_on(http, zport, &["--config", cfg.to_str().unwrap()])
    };
    let mut first = server();
    first.wait_ready(Duration::from_secs(10));
    let _bridge: Proc = start_bridge_with(zport, "real_time", 300.0, Some(bport), "");
    // A client of the bridge itself records every state sample.
    let watcher = pointfoot_e2e::ZenohClient::connect(bport, "hume");
    let trace: Trace = Arc::default();
    let t2 = trace.clone();
    let _sub = watcher
        .session
        .declare_subscriber("hume/data/hw/state")
        .callback(move |s| {
            if let Ok(v) = serde_json::from_slice::<Value>(&s.payload().to_bytes()) {
                let mode = v["mode"].as_str().unwrap_or("").to_owned();
                let seq = v["command_seq"].as_u64().unwrap_or(0);
                t2.lock().unwrap().push((v["t"].as_f64().unwrap_or(0.0), mode, seq));
            }
        })
        .wait()
        .unwrap();
    let truth: Arc<Mutex<Vec<Value>>> = Arc::default();
    let t3 = truth.clone();
    let _truth_sub = watcher
        .session
        .declare_subscriber("hume/data/sim/ground_truth")
        .callback(move |s| {
            if let Ok(v) = serde_json::from_slice::<Value>(&s.payload().to_bytes()) {
                t3.lock().unwrap().push(v);
            }
        })
        .wait()
        .unwrap();
    start_walking(&first);
    let s = first.wait_status("a lift after 5 steps", Duration::from_secs(60), |s| {
        (s["steps"].as_u64().unwrap_or(0) >= 5 && s["phase"] == "lift") || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "{s}");
    first.proc.kill();
    std::thread::sleep(Duration::from_secs(3));
    let samples = trace.lock().unwrap().clone();
    // The last command: the newest `command_seq` in force, and when it came in.
    let last_seq = samples.iter().map(|s| s.2).max().unwrap();
    let t_last = samples.iter().find(|s| s.2 == last_seq).unwrap().0;
    let first_damp = samples
        .iter()
        .find(|s| s.0 > t_last && s.1 == "damping_watchdog")
        .unwrap_or_else(|| panic!("no damping after the last command at {t_last}"));
    // The first command missing was due one period (1 ms) after the last one.
    let delay_ms = (first_damp.0 - t_last - 1e-3) * 1e3;
    assert!(delay_ms <= 20.0 + 1e-6, "damping {delay_ms} ms after the first missing command");
    // Damping from then on, never active again.
    let after: Vec<_> = samples.iter().filter(|s| s.0 >= first_damp.0).collect();
    assert!(after.len() > 2000, "{} samples after the watchdog", after.len());
    assert!(after.iter().all(|s| s.1 == "damping_watchdog"), "the bridge left damping");
    // The rope takes the robot: the harness pulls on the base.
    let pulled = truth.lock().unwrap().iter().rev().take(500).any(|v| {
        v["harness_force"].as_array().is_some_and(|f| {
            f.iter().map(|x| x.as_f64().unwrap_or(0.0).powi(2)).sum::<f64>().sqrt() > 1.0
        })
    });
    assert!(pulled, "the rope does not hold the robot");
    // A new server on the same ports: held where it hangs, raised, and kept there.
    let second = server();
    second.wait_ready(Duration::from_secs(10));
    let held = second.wait_status("held by the new server", Duration::from_secs(30), |s| {
        s["mode"] == "active" && s["phase"] == "held" && robot_time(s) > 0.0
    });
    let t_held = robot_time(&held);
    let settled =
        second.wait_status("2 s held", Duration::from_secs(30), |s| robot_time(s) > t_held + 2.0);
    assert_eq!((&settled["phase"], &settled["mode"]), (&"held".into(), &"active".into()));
    assert_eq!(settled["walking"], false, "{settled}");
    // Walking again: `start` is refused while the harness raises the robot
    // out of the rope, then it walks, in whatever heading the fall left it.
    let t0 = Instant::now();
    let refusals = loop {
        let (code, text) = second.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
        if code == 200 {
            break t0.elapsed();
        }
        assert_eq!(code, 409, "{text}");
        assert!(text.contains("harness"), "{text}");
        assert!(t0.elapsed() < Duration::from_secs(30), "start still refused: {text}");
        std::thread::sleep(Duration::from_millis(100));
    };
    let again = second.wait_status("10 steps after the restart", Duration::from_secs(120), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 10 || s["fall"].is_object() || s["mode"] != "active"
    });
    assert!(again["fall"].is_null(), "fell after the restart: {}", again["fall"]);
    assert_eq!(again["mode"], "active", "{}", again["mode"]);
    eprintln!(
        "damping {delay_ms:.1} ms after the first missing command; start refused for {refusals:?}"
    );
}

/// A remote planner process that dies mid-walk: every later plan is late,
/// the LIPM fallback lands each step, and the walk goes on (lockstep, so
/// the count of steps is the machine's speed, not the wall clock's).
#[test]
fn a_remote_planner_that_dies_mid_walk_leaves_the_lipm_fallback_walking() {
    let dir = pointfoot_e2e::scratch(&format!("remote-dies-{}", free_port()));
    let cfg = dir.join("server.toml");
    std::fs::write(&cfg, "[bridge]\ntiming = \"lockstep\"\n").unwrap();
    let server = Server::start(&["--config", cfg.to_str().unwrap()]);
    server.wait_ready(Duration::from_secs(10));
    let connect = format!("tcp/127.0.0.1:{}", server.zenoh);
    let mut planner = Proc(
        std::process::Command::new(pointfoot_e2e::bin())
            .args(["plan", "--serve", "hume/planner/newton", "--connect", &connect])
            .args(["--run-for", "600"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let body = json!({"kind": "remote", "params": {"key": "hume/planner/newton", "timeout": 0.02}});
    let (code, text) = server.http("PUT", "/api/v1/plugins/planner", Some(&body.to_string()), None);
    assert_eq!(code, 200, "{text}");
    start_walking(&server);
    let s = server.wait_status("20 steps", Duration::from_secs(120), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 20 || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "{s}");
    assert_eq!(s["last_plan"]["source"], "planner", "the remote planner answers: {s}");
    let fallbacks = s["planner_fallbacks"].as_u64().unwrap();
    planner.kill();
    let end = server.wait_status("200 steps", Duration::from_secs(600), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 200 || s["fall"].is_object()
    });
    assert!(end["fall"].is_null(), "the robot fell on the fallback: {end}");
    assert_eq!(end["walking"], true, "{end}");
    let after = end["planner_fallbacks"].as_u64().unwrap() - fallbacks;
    // Every plan after the death is a fallback (one or more per step).
    let steps = end["steps"].as_u64().unwrap() - s["steps"].as_u64().unwrap();
    assert!(after + 2 >= steps, "{after} fallbacks in {steps} steps");
    assert_ne!(end["last_plan"]["source"], "planner", "{end}");
    eprintln!("{fallbacks} fallbacks while the planner lived, {after} in {steps} steps after");
}
