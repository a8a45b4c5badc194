//! The real server walks: `pointfoot serve` with the simulated robot embedded
//! in real time, or `pointfoot bridge` as a separate process over Zenoh in
//! lockstep, through `mode start`; and a fall is detected, reported in
//! status and metrics, and caught.

use std::time::Duration;

use pointfoot_e2e::{Server, start_bridge};
use serde_json::Value;

fn robot_time(s: &Value) -> f64 {
    s["robot"]["time"].as_f64().unwrap_or(0.0)
}

fn start_walking(server: &Server) -> Value {
    let held = server.wait_status("the posture", Duration::from_secs(60), |s| {
        s["mode"] == "active" && robot_time(s) > 2.5
    });
    assert_eq!(held["phase"], "held", "{held}");
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 200, "{text}");
    held
}

/// Server and bridge as two processes over Zenoh, lockstep: 50 steps without
/// a fall, every harness move carried to the bridge.
#[test]
fn over_zenoh_in_lockstep_the_robot_walks_fifty_steps() {
    let server = Server::external("lockstep", &[]);
    server.wait_ready(Duration::from_secs(10));
    let _bridge = start_bridge(server.zenoh, "lockstep", 600.0);
    start_walking(&server);
    let s = server.wait_status("50 steps", Duration::from_secs(300), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 50 || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "the robot fell: {s}");
    assert_eq!(s["walking"], true, "{s}");
    assert_eq!(s["footsteps"].as_array().map(Vec::len), Some(32), "{s}");
    // Every footstep landed near its target.
    for f in s["footsteps"].as_array().unwrap() {
        let (t, p) = (&f["target"], &f["position"]);
        let miss = ((t[0].as_f64().unwrap() - p[0].as_f64().unwrap()).powi(2)
            + (t[1].as_f64().unwrap() - p[1].as_f64().unwrap()).powi(2))
        .sqrt();
        assert!(miss < 0.05, "a foot landed {miss} m from its target: {f}");
    }
    let metrics = server.http("GET", "/metrics", None, None).1;
    assert!(metrics.contains("pointfoot_falls_total 0"), "{metrics}");
    assert!(metrics.contains("pointfoot_walking 1"), "{metrics}");
}

/// The default server (embedded robot, real time): `mode start` lowers it,
/// hands it over, lets go, and it walks; 20 s of robot time without a fall,
/// then `stop` keeps it stepping in place and `hold` catches it again.
#[test]
fn in_real_time_the_default_server_walks_for_twenty_seconds() {
    let server = Server::start(&[]);
    server.wait_ready(Duration::from_secs(10));
    let held = start_walking(&server);
    let t_start = robot_time(&held);
    let walking = server.wait_status("walking", Duration::from_secs(30), |s| {
        s["walking"] == true || s["fall"].is_object()
    });
    assert!(walking["fall"].is_null(), "{walking}");
    let t_walk = robot_time(&walking);
    assert!(t_walk - t_start < 5.0, "took {} s of robot time to start", t_walk - t_start);
    // Robot time, not wall time: a stalling machine slows the embedded robot with it.
    let s = server.wait_status("20 s of walking", Duration::from_secs(120), |s| {
        robot_time(s) >= t_walk + 20.0 || s["fall"].is_object()
    });
    assert!(s["fall"].is_null(), "the robot fell: {s}");
    assert_eq!(s["walking"], true, "{s}");
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps >= 40, "{steps} steps in 20 s");
    assert_eq!(s["bridge"]["kind"], "embedded");
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "stop"}"#), None);
    assert_eq!(code, 200, "{text}");
    let goal = server.get("/api/v1/goal");
    assert!(goal["point"].is_array(), "stop set the goal to where the robot is: {goal}");
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "hold"}"#), None);
    assert_eq!(code, 200, "{text}");
    let caught =
        server.wait_status("held again", Duration::from_secs(30), |s| s["phase"] == "held");
    assert!(caught["fall"].is_null(), "{caught}");
}

/// A gait that cannot balance (t′ far below half a step: the steps grow,
/// paper §III.1): the fall is detected with its time and reason, reported in
/// status and metrics, the server leaves walking for damping, `start` is
/// refused until `hold`, and `hold` brings it back to the harness. (That the
/// rope catches the falling robot is checked on ground truth in
/// `server/tests/walk.rs`.)
#[test]
fn a_fall_is_detected_reported_and_caught() {
    let server = Server::start(&["--config", &lockstep_config()]);
    server.wait_ready(Duration::from_secs(10));
    let mut gait = server.get("/api/v1/params");
    gait["t_reversal"] = serde_json::json!([0.1, 0.25]);
    let (code, text) = server.http("PUT", "/api/v1/params", Some(&gait.to_string()), None);
    assert_eq!(code, 200, "{text}");
    start_walking(&server);
    let s = server.wait_status("a fall", Duration::from_secs(120), |s| s["fall"].is_object());
    let fall = &s["fall"];
    assert!(["tilt", "height", "lean"].contains(&fall["reason"].as_str().unwrap()), "{fall}");
    assert!(fall["time"].as_f64().unwrap() > 2.5, "{fall}");
    let s = server.wait_status("fallen", Duration::from_secs(10), |s| s["phase"] == "fallen");
    assert_eq!(s["walking"], false);
    let metrics = server.http("GET", "/metrics", None, None).1;
    assert!(metrics.contains("pointfoot_falls_total 1"), "{metrics}");
    assert!(metrics.contains("pointfoot_walking 0"), "{metrics}");
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 409, "{text}");
    assert!(text.contains("fallen"), "{text}");
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "hold"}"#), None);
    assert_eq!(code, 200, "{text}");
    server.wait_status("held", Duration::from_secs(10), |s| s["phase"] == "held");
}

/// While the robot walks (embedded, lockstep), 100 swaps between `wbosc` and
/// the QP controller `wbic` over HTTP, 40-160 ms apart, land in every
/// phase; it keeps walking, and a swap's own time on the control thread
/// stays far below a period.
#[test]
fn a_walking_robot_takes_100_swaps_between_wbosc_and_the_qp_controller() {
    let server = Server::start(&["--config", &lockstep_config()]);
    server.wait_ready(Duration::from_secs(10));
    start_walking(&server);
    server.wait_status("walking", Duration::from_secs(120), |s| s["steps"].as_u64() > Some(3));
    let mut phases = std::collections::BTreeSet::new();
    let mut wait = 0x9e37_79b9_u64;
    for k in 0..100 {
        let kind = ["wbic", "wbosc"][k % 2];
        let (code, text) = server.http(
            "PUT",
            "/api/v1/plugins/controller",
            Some(&format!(r#"{{"kind": "{kind}"}}"#)),
            None,
        );
        assert_eq!(code, 200, "swap {k}: {text}");
        let s = server.get("/api/v1/status");
        assert!(s["fall"].is_null(), "fell after {k} swaps: {s}");
        phases.insert(s["phase"].as_str().unwrap_or_default().to_owned());
        wait = wait.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        std::thread::sleep(Duration::from_millis(40 + (wait >> 33) % 120));
    }
    let end = server.get("/api/v1/status");
    assert!(end["fall"].is_null(), "{end}");
    assert_eq!(end["walking"], true, "{end}");
    assert!(phases.len() >= 4, "swaps in {phases:?} only");
    let swap_max = end["ticks"]["swap_max_us"].as_f64().unwrap();
    eprintln!("100 swaps in {phases:?}; ticks {}", end["ticks"]);
    assert!(swap_max > 0.0 && swap_max < 1000.0, "swap {swap_max} µs: {}", end["ticks"]);
    assert_eq!(end["controller_fallbacks"], 0, "{end}");
}

/// A server config with the embedded robot in lockstep (as fast as it computes).
fn lockstep_config() -> String {
    let dir = pointfoot_e2e::scratch(&format!("fall-{}", pointfoot_e2e::free_port()));
    let cfg = dir.join("server.toml");
    std::fs::write(&cfg, "[bridge]\ntiming = \"lockstep\"\n").unwrap();
    cfg.to_str().unwrap().to_owned()
}
