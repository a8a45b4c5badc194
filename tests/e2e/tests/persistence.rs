//! Nothing lost across a restart: with a state file, a server killed with
//! SIGKILL comes back with its plugins, parameters, gait and goal, holding
//! the robot (never walking by itself); a state file it cannot use stops it
//! with the file, the field and the way out named.

use std::process::Command;
use std::time::{Duration, Instant};

use pointfoot_e2e::{Server, free_port, scratch};
use serde_json::{Value, json};

fn config(dir: &std::path::Path) -> String {
    let cfg = dir.join("server.toml");
    // Lockstep: the embedded robot as fast as the server computes.
    std::fs::write(&cfg, "[bridge]\ntiming = \"lockstep\"\n[state]\nfile = \"state.json\"\n")
        .unwrap();
    cfg.to_str().unwrap().to_owned()
}

fn put(server: &Server, path: &str, body: &Value) -> Value {
    let (code, text) = server.http("PUT", path, Some(&body.to_string()), None);
    assert_eq!(code, 200, "{path}: {text}");
    serde_json::from_str(&text).unwrap()
}

#[test]
fn a_killed_server_comes_back_with_its_plugins_gait_and_goal_holding_the_robot() {
    let dir = scratch(&format!("persist-{}", free_port()));
    let cfg = config(&dir);
    let (http, zenoh) = (free_port(), free_port());
    let mut first = Server::start_on(http, zenoh, &["--config", &cfg]);
    first.wait_ready(Duration::from_secs(10));
    let planner = put(
        &first,
        "/api/v1/plugins/planner",
        &json!({"kind": "bisection", "params": {"tolerance": 1e-7}}),
    );
    let mut gait = first.get("/api/v1/params");
    gait["lift_height"] = json!(gait["lift_height"].as_f64().unwrap() * 1.1);
    put(&first, "/api/v1/params", &gait);
    let goal = put(&first, "/api/v1/goal", &json!({"point": [0.3, -0.2]}));
    // Walking when it dies.
    first.wait_status("the posture", Duration::from_secs(60), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 2.5
    });
    put(&first, "/api/v1/mode", &json!({"mode": "start"}));
    first.wait_status("3 steps", Duration::from_secs(120), |s| s["steps"].as_u64() >= Some(3));
    let plugins = first.get("/api/v1/plugins");
    let gait = first.get("/api/v1/params");
    first.proc.kill();
    let saved: Value =
        serde_json::from_slice(&std::fs::read(dir.join("state.json")).unwrap()).unwrap();
    assert_eq!(saved["planner"], planner["active"], "{saved}");
    assert_eq!(saved["goal"], goal, "{saved}");

    let second = Server::start_on(http, zenoh, &["--config", &cfg]);
    second.wait_ready(Duration::from_secs(10));
    assert_eq!(second.get("/api/v1/plugins"), plugins);
    assert_eq!(second.get("/api/v1/params"), gait);
    assert_eq!(second.get("/api/v1/goal"), goal);
    // Held, and it stays held: 3 s of robot time.
    let t0 = Instant::now();
    loop {
        let s = second.get("/api/v1/status");
        assert_eq!((&s["walking"], &s["steps"]), (&false.into(), &0.into()), "{s}");
        assert!(["held", "catching"].contains(&s["phase"].as_str().unwrap()), "{s}");
        if s["robot"]["time"].as_f64().unwrap_or(0.0) > 3.0 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "{s}");
        std::thread::sleep(Duration::from_millis(50));
    }
    // A change after the restart is kept too.
    let (code, _) = second.http("DELETE", "/api/v1/goal", None, None);
    assert_eq!(code, 204);
    let saved: Value =
        serde_json::from_slice(&std::fs::read(dir.join("state.json")).unwrap()).unwrap();
    assert_eq!(saved["goal"], Value::Null, "{saved}");
}

#[test]
fn a_state_file_the_server_cannot_use_stops_it_with_the_reason() {
    let dir = scratch(&format!("persist-bad-{}", free_port()));
    let cfg = config(&dir);
    let run = |state: &str| {
        std::fs::write(dir.join("state.json"), state).unwrap();
        let out = Command::new(pointfoot_e2e::bin())
            .args(["serve", "--config", &cfg, "--http", &format!("127.0.0.1:{}", free_port())])
            .args(["--zenoh-listen", &format!("tcp/127.0.0.1:{}", free_port())])
            .output()
            .unwrap();
        assert!(!out.status.success(), "it started with {state}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let e = run(r#"{"version": 1, "robot": "hu"#);
    assert!(e.contains("state.json") && e.contains("remove it"), "{e}");
    let mut good = json!({"version": 1, "robot": "hume",
        "surface": {"kind": "flat", "params": {}}, "planner": {"kind": "newton", "params": {}},
        "controller": {"kind": "wbosc", "params": {}}, "gait": {}, "goal": null});
    good["planner"]["params"] = json!({"tolerance": -1.0});
    let e = run(&good.to_string());
    assert!(e.contains("planner.") && e.contains("tolerance"), "{e}");
}
