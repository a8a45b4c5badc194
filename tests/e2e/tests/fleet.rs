//! Several robots on one server, walking in real time: what happens to one
//! never touches another. Robots `a` and `c` are simulated in the server's
//! process, `b` is a bridge process over Zenoh; `a` is e-stopped and `b`'s
//! bridge killed while all three walk, and `c` walks on.

use std::time::Duration;

use pointfoot_e2e::{Pacer, Server, metric, scratch, start_bridge_of};
use serde_json::Value;

const FLEET: &str = r#"
[control]
# Real-time walking over Zenoh on a machine that stalls now and then.
stale_timeout = 0.05

[[robots]]
name = "a"

[[robots]]
name = "b"
bridge = { mode = "external" }

[[robots]]
name = "c"
"#;

fn status(server: &Server, robot: &str) -> Value {
    server.get(&format!("/api/v1/robots/{robot}/status"))
}

fn wait(
    server: &Server,
    robot: &str,
    what: &str,
    within: Duration,
    cond: impl Fn(&Value) -> bool,
) -> Value {
    server.wait_on(
        &format!("/api/v1/robots/{robot}/status"),
        &format!("robot {robot}: {what}"),
        within,
        cond,
    )
}

fn misses(s: &Value) -> u64 {
    s["ticks"]["deadline_misses"].as_u64().unwrap()
}

#[test]
fn an_estop_and_a_dead_bridge_do_not_touch_the_robot_beside_them() {
    let dir = scratch("fleet");
    let cfg = dir.join("server.toml");
    std::fs::write(&cfg, FLEET).unwrap();
    let server = Server::start(&["--config", cfg.to_str().unwrap()]);
    server.wait_ready(Duration::from_secs(10));
    let mut bridge = start_bridge_of("b", server.zenoh, "real_time", 300.0, None, "");
    let list = server.get("/api/v1/robots");
    let names: Vec<&str> =
        list.as_array().unwrap().iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["a", "b", "c"], "{list}");
    // The single-robot routes are the first robot's.
    assert_eq!(
        server.get("/api/v1/status")["robot"]["name"],
        status(&server, "a")["robot"]["name"]
    );
    for robot in ["a", "b", "c"] {
        wait(&server, robot, "held", Duration::from_secs(60), |s| {
            s["mode"] == "active"
                && s["phase"] == "held"
                && s["robot"]["time"].as_f64().unwrap() > 2.5
        });
        let (code, text) = server.http(
            "PUT",
            &format!("/api/v1/robots/{robot}/mode"),
            Some(r#"{"mode": "start"}"#),
            None,
        );
        assert_eq!(code, 200, "{robot}: {text}");
    }
    for robot in ["a", "b", "c"] {
        let s = wait(&server, robot, "4 steps", Duration::from_secs(60), |s| {
            s["steps"].as_u64().unwrap() >= 4 || s["fall"].is_object()
        });
        assert!(s["fall"].is_null(), "robot {robot} fell: {s}");
    }
    // c's misses over a window with all three walking, then over one as long
    // while a is e-stopped and b loses its bridge, each beside the empty
    // paced loop's.
    let window = Duration::from_secs(4);
    let pacer = Pacer::start();
    let before = status(&server, "c");
    let pacer_before = pacer.misses();
    std::thread::sleep(window);
    let calm = status(&server, "c");
    let pacer_calm = pacer.misses();
    let (code, text) =
        server.http("PUT", "/api/v1/robots/a/estop", Some(r#"{"engaged": true}"#), None);
    assert_eq!(code, 200, "{text}");
    bridge.kill();
    let b = wait(&server, "b", "safe mode", Duration::from_secs(5), |s| s["mode"] == "safe");
    assert!(b["safe_reason"].is_string(), "{b}");
    std::thread::sleep(window);
    let after = status(&server, "c");
    let pacer_after = pacer.misses();
    assert!(after["fall"].is_null(), "c fell beside the faults: {after}");
    assert_eq!(
        (&after["mode"], &after["walking"], &after["estop"]),
        (&"active".into(), &true.into(), &false.into()),
        "{after}"
    );
    let steps = after["steps"].as_u64().unwrap() - calm["steps"].as_u64().unwrap();
    assert!(steps >= 6, "c made {steps} steps in {window:?} beside the faults");
    let (calm_misses, fault_misses) =
        (misses(&calm) - misses(&before), misses(&after) - misses(&calm));
    let machine = pacer_after - pacer_calm;
    eprintln!(
        "c: {calm_misses} misses with all walking, {fault_misses} beside the faults, {steps} steps; \
         the empty paced loop: {} and {machine}",
        pacer_calm - pacer_before
    );
    // A stall of the machine is a miss of every loop, the empty one's too
    // (a busy machine, such as a test run, stalls them for tens of ms); the
    // faults add none of their own (a margin of 3).
    assert!(
        fault_misses <= calm_misses + machine + 3,
        "{fault_misses} misses beside the faults, {calm_misses} before, {machine} of the \
         empty paced loop's in the same window"
    );
    let a = status(&server, "a");
    assert_eq!(a["estop"], true, "{a}");
    assert_eq!(status(&server, "b")["mode"], "safe");
    assert_eq!(after["safe_entries"], before["safe_entries"], "{after}");
    // The metrics carry each robot under its label.
    let m = server.http("GET", "/metrics", None, None).1;
    assert_eq!(metric(&m, r#"pointfoot_falls_total{robot="c"}"#), 0.0);
    assert!(metric(&m, r#"pointfoot_ticks_total{robot="b"}"#) > 0.0);
    // Over Zenoh, each robot's API is under its own namespace.
    let zc = pointfoot_e2e::ZenohClient::connect(server.zenoh, "c");
    zc.wait_api(Duration::from_secs(10));
    let s = zc.query("status", None, None, None).unwrap();
    assert_eq!((&s["walking"], &s["estop"]), (&true.into(), &false.into()), "{s}");
    let a = pointfoot_e2e::ZenohClient::connect(server.zenoh, "a");
    a.wait_api(Duration::from_secs(10));
    assert_eq!(a.query("status", None, None, None).unwrap()["estop"], true);
}
