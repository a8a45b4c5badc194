//! The default `pointfoot serve` (embedded simulated bridge, real time, held
//! harness) as a user starts it: ready within 10 s, rises and holds, and
//! every route answers the same over HTTP and over Zenoh.

use std::time::{Duration, Instant};

use pointfoot_e2e::Server;
use serde_json::{Value, json};

/// How far the held robot stands from its start-up posture, the weight shift
/// of `control/src/walking/posture.rs`: the knees and the left abduction at
/// hume.toml's standing posture (rad); both feet under the CoM fore and aft,
/// and the first stance foot (right, −y) `start_offset` outside the CoM (m).
/// Returns (joint error in rad, foot placement error in m).
fn posture_error(status: &Value, start_offset: f64) -> (f64, f64) {
    let robot = &status["robot"];
    let q = |i: usize| robot["joint_position"][i].as_f64().unwrap();
    let knee = 55f64.to_radians();
    let joints = [(q(2) - knee).abs(), (q(5) - knee).abs(), q(3).abs()];
    let com = |i: usize| robot["com"][i].as_f64().unwrap();
    let foot = |f: usize, i: usize| robot["feet"][f][i].as_f64().unwrap();
    let feet = [
        (foot(0, 0) - com(0)).abs(),
        (foot(1, 0) - com(0)).abs(),
        (foot(0, 1) - (com(1) - start_offset)).abs(),
    ];
    (joints.into_iter().fold(0.0, f64::max), feet.into_iter().fold(0.0, f64::max))
}

#[test]
fn the_default_server_answers_within_10_s_rises_and_holds_for_10_s() {
    let server = Server::start(&[]);
    let ready = server.wait_ready(Duration::from_secs(10));
    eprintln!("status answered {ready:?} after start");
    let start_offset = server.get("/api/v1/params")["start_offset"].as_f64().unwrap();
    // The start-up profile rises in 2 s; then it holds: every status over 10 s of
    // robot time is active and held. Robot time, not wall time: a real-time
    // simulator on a loaded or stalling machine drops time rather than bursting
    // to catch up.
    let t0 = Instant::now();
    let mut last = Value::Null;
    let robot_time = |s: &Value| s["robot"]["time"].as_f64().unwrap_or(0.0);
    while robot_time(&last) < 10.0 {
        assert!(t0.elapsed() < Duration::from_secs(60), "10 s of robot time took a minute: {last}");
        last = server.get("/api/v1/status");
        assert_eq!(last["mode"], "active", "{last}");
        assert_eq!((&last["phase"], &last["walking"]), (&json!("held"), &json!(false)), "{last}");
        if robot_time(&last) > 3.0 {
            // The SEAs and the 1 kHz joint loop track to a few hundredths of a
            // radian, a centimetre at the feet.
            let (joints, feet) = posture_error(&last, start_offset);
            assert!(joints < 0.05, "joint error {joints} rad: {last}");
            assert!(feet < 0.01, "foot placement error {feet} m: {last}");
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    // Held in the harness at the nominal height: the CoM is 0.85-0.9 m over the feet.
    let com_z = last["robot"]["com"][2].as_f64().unwrap();
    let foot_z = last["robot"]["feet"][0][2].as_f64().unwrap();
    assert!((0.8..0.95).contains(&(com_z - foot_z)), "CoM {com_z} m over feet {foot_z} m");
    assert_eq!(last["bridge"]["kind"], "embedded");
    // The default controller balances: the server could walk, and has not.
    assert_eq!(last["can_walk"], true, "{last}");
    assert_eq!((&last["steps"], &last["footsteps"]), (&json!(0), &json!([])), "{last}");
    assert!(last["plugins"].as_array().unwrap().iter().any(|p| p["kind"] == "controller:wbosc"));
    let (_, metrics) = server.http("GET", "/metrics", None, None);
    for line in ["pointfoot_walking 0", "pointfoot_steps_total 0", "pointfoot_falls_total 0"] {
        assert!(metrics.lines().any(|l| l == line), "no {line:?}: {metrics}");
    }
}

/// Strips what changes between two reads of the same resource.
fn stable(mut v: Value) -> Value {
    if let Some(o) = v.as_object_mut() {
        for k in ["uptime_s", "ticks", "robot", "bridge", "elapsed_us", "solve_time_us"] {
            o.remove(k);
        }
    }
    v
}

#[test]
fn every_route_round_trips_over_http_and_zenoh() {
    let server = Server::start(&[]);
    server.wait_ready(Duration::from_secs(10));
    let z = server.zenoh_client();
    z.wait_api(Duration::from_secs(10));
    let put = |path: &str, body: &str| {
        let (code, text) = server.http("PUT", path, Some(body), None);
        assert_eq!(code, 200, "PUT {path}: {text}");
        serde_json::from_str::<Value>(&text).unwrap()
    };
    let zq = |route: &str, body: Option<&str>, method: Option<&str>| {
        z.query(route, body, method, None).unwrap_or_else(|e| panic!("zenoh {route}: {e}"))
    };

    // Reads agree.
    assert_eq!(stable(server.get("/api/v1/status")), stable(zq("status", None, None)));
    assert_eq!(server.get("/api/v1/plugins"), zq("plugins", None, None));
    for slot in ["surface", "planner", "controller"] {
        assert_eq!(
            server.get(&format!("/api/v1/plugins/{slot}")),
            zq(&format!("plugins/{slot}"), None, None)
        );
    }
    assert_eq!(server.get("/api/v1/params"), zq("params", None, None));
    assert_eq!(server.get("/api/v1/mode"), zq("mode", None, None));
    assert_eq!(server.get("/api/v1/estop"), zq("estop", None, None));

    // A write on one transport is read back on the other.
    let swap = put("/api/v1/plugins/planner", r#"{"kind": "qp"}"#);
    assert_eq!(swap["result"], "applied");
    assert_eq!(zq("plugins/planner", None, None)["active"]["kind"], "qp");
    let swap = zq("plugins/planner", Some(r#"{"kind": "bisection"}"#), None);
    assert_eq!(swap["result"], "applied");
    assert_eq!(server.get("/api/v1/plugins/planner")["active"]["kind"], "bisection");
    let swap = zq("plugins/controller", Some(r#"{"kind": "damping"}"#), None);
    assert_eq!(swap["active"]["kind"], "damping");
    assert_eq!(server.get("/api/v1/plugins/controller")["active"]["kind"], "damping");
    put("/api/v1/plugins/controller", r#"{"kind": "joint_impedance"}"#);
    let surface =
        zq("plugins/surface", Some(r#"{"kind": "waves", "params": {"amplitude": 0.02}}"#), None);
    assert_eq!(server.get("/api/v1/plugins/surface")["active"], surface["active"]);
    put("/api/v1/plugins/surface", r#"{"kind": "flat", "params": {"z0": 0.85}}"#);

    let goal = put("/api/v1/goal", r#"{"point": [1.0, 0.2], "velocity": [0.1, 0.0]}"#);
    assert_eq!(zq("goal", None, None), goal);
    assert_eq!(zq("goal", None, Some("DELETE")), Value::Null);
    assert_eq!(server.get("/api/v1/goal"), Value::Null);
    assert_eq!(zq("goal", None, None), Value::Null);
    let goal = zq(
        "goal",
        Some(
            r#"{"waypoints": [{"t": 0.0, "point": [0.0, 0.0]}, {"t": 5.0, "point": [1.0, 1.0]}]}"#,
        ),
        None,
    );
    assert_eq!(server.get("/api/v1/goal"), goal);
    assert_eq!(server.http("DELETE", "/api/v1/goal", None, None).0, 204);

    // The gait parameters: a whole set each time, omitted members at their defaults.
    let mut params = server.get("/api/v1/params");
    params["lift"] = json!(0.16);
    put("/api/v1/params", &params.to_string());
    assert_eq!(zq("params", None, None), params);
    params["lift"] = json!(0.14);
    zq("params", Some(&params.to_string()), None);
    assert_eq!(server.get("/api/v1/params"), params);
    let defaults = zq("params", Some("{}"), None);
    assert_eq!(server.get("/api/v1/params"), defaults);
    assert_eq!(defaults["lift"], 0.15, "{defaults}");
    // Its schema (HTTP only: the Zenoh API has no schema resource) names every member.
    let schema = server.get("/api/v1/params/schema");
    let documented: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
    let mut members: Vec<&String> = defaults.as_object().unwrap().keys().collect();
    members.sort();
    assert_eq!(documented, members, "{schema}");
    assert_eq!(schema["properties"]["lift"]["default"], 0.15, "{schema}");

    let request = r#"{"state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18}, "stance": [0.0, -0.1, 0.0], "time_to_switch": 0.12, "swing_side": "left"}"#;
    let (code, text) = server.http("POST", "/api/v1/plan", Some(request), None);
    assert_eq!(code, 200, "{text}");
    let over_http: Value = serde_json::from_str(&text).unwrap();
    let over_zenoh = zq("plan", Some(request), None);
    assert_eq!(stable(over_http["plan"].clone()), stable(over_zenoh["plan"].clone()));
    assert_eq!(over_zenoh["source"], "planner");
    let last = &server.get("/api/v1/status")["last_plan"];
    assert_eq!(last["source"], "planner", "{last}");
    assert_eq!(last["planner"], "bisection", "{last}");
    assert_eq!(last["footstep"], over_zenoh["plan"]["footstep"], "{last}");

    // The mode. None of it starts walking: `stop` and `hold` while held leave the
    // robot held, and `start` is asked only where it is refused.
    let held = json!({"phase": "held", "walking": false, "can_walk": true});
    let posture = json!({"phase": "held", "walking": false, "can_walk": false});
    // The last swap above left joint_impedance in the slot: a posture controller.
    assert_eq!(server.get("/api/v1/mode"), posture);
    assert_eq!(put("/api/v1/mode", r#"{"mode": "stop"}"#), posture);
    assert_eq!(zq("mode", Some(r#"{"mode": "hold"}"#), None), posture);
    let refused = |what: &str, needle: &str| {
        let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
        assert_eq!(code, 409, "{what}: {text}");
        let over_http: Value = serde_json::from_str(&text).unwrap();
        let e = z.query("mode", Some(r#"{"mode": "start"}"#), None, None).unwrap_err();
        assert_eq!(e["status"], 409, "{what}: {e}");
        for (k, v) in over_http.as_object().unwrap() {
            assert_eq!(&e[k], v, "{what}: the same error over both: {over_http} {e}");
        }
        assert_eq!((&e["error"], &e["field"]), (&json!("conflict"), &json!("mode")), "{e}");
        let detail = e["detail"].as_str().unwrap();
        assert!(detail.contains(needle), "{what}: {detail:?} lacks {needle:?}");
    };
    refused("a posture controller in the slot", "cannot balance");
    zq("plugins/controller", Some(r#"{"kind": "wbosc"}"#), None);
    assert_eq!(zq("mode", None, None), held);
    assert_eq!(server.get("/api/v1/status")["can_walk"], true);
    put("/api/v1/estop", r#"{"engaged": true}"#);
    refused("the e-stop engaged", "e-stop");
    put("/api/v1/estop", r#"{"engaged": false}"#);
    assert_eq!(zq("mode", Some(r#"{"mode": "stop"}"#), None), held);
    let s = server.get("/api/v1/status");
    assert_eq!(
        (&s["phase"], &s["walking"], &s["steps"]),
        (&json!("held"), &json!(false), &json!(0))
    );

    put("/api/v1/estop", r#"{"engaged": true}"#);
    assert_eq!(zq("estop", None, None)["engaged"], true);
    zq("estop", Some(r#"{"engaged": false}"#), None);
    assert_eq!(server.get("/api/v1/estop")["engaged"], false);

    // A push on the embedded robot (held in its harness), over each transport.
    let push = r#"{"force": [20.0, 0.0, 0.0], "duration": 0.05}"#;
    let (code, text) = server.http("POST", "/api/v1/push", Some(push), None);
    assert_eq!(code, 200, "{text}");
    assert_eq!(serde_json::from_str::<Value>(&text).unwrap(), zq("push", Some(push), None));

    let text = zq("metrics", None, None);
    assert!(text.as_str().unwrap().contains("pointfoot_plugin_swaps_total"), "{text}");
    assert!(text.as_str().unwrap().contains("\npointfoot_pushes_total 2\n"), "{text}");
    let (code, openapi) = server.http("GET", "/openapi.json", None, None);
    assert_eq!(code, 200);
    assert!(openapi.contains("/api/v1/plugins/controller"));
    // Telemetry: server-sent events; read a few and hang up.
    let mut s = std::net::TcpStream::connect(("127.0.0.1", server.http)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    use std::io::{Read, Write};
    write!(s, "GET /api/v1/telemetry?rate_hz=50 HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut buf = vec![0u8; 1 << 16];
    let mut got = String::new();
    let t0 = Instant::now();
    while got.matches("event: status").count() < 3 && t0.elapsed() < Duration::from_secs(5) {
        let n = s.read(&mut buf).unwrap();
        got.push_str(&String::from_utf8_lossy(&buf[..n]));
    }
    assert!(got.matches("event: status").count() >= 3, "{got}");
}

#[test]
fn bad_inputs_are_4xx_change_nothing_and_a_token_guards_mutations() {
    let server = Server::start(&["--api-token", "tok"]);
    server.wait_ready(Duration::from_secs(10));
    let before = server.get("/api/v1/plugins");
    let params = server.get("/api/v1/params");
    let big = format!(r#"{{"kind": "flat", "params": {{"z0": "{}"}}}}"#, "9".repeat(70_000));
    let cases: Vec<(&str, &str, String, u16)> = vec![
        ("PUT", "/api/v1/plugins/planner", "{\"kind\": ".into(), 400),
        ("PUT", "/api/v1/plugins/planner", r#"{"kind": "teleport"}"#.into(), 404),
        (
            "PUT",
            "/api/v1/plugins/planner",
            r#"{"kind": "newton", "params": {"tolerence": 1e-6}}"#.into(),
            422,
        ),
        (
            "PUT",
            "/api/v1/plugins/planner",
            r#"{"kind": "newton", "params": {"dt": 5.0}}"#.into(),
            422,
        ),
        (
            "PUT",
            "/api/v1/plugins/surface",
            r#"{"kind": "flat", "params": {"z0": NaN}}"#.into(),
            400,
        ),
        (
            "PUT",
            "/api/v1/plugins/surface",
            r#"{"kind": "flat", "params": {"z0": "NaN"}}"#.into(),
            422,
        ),
        (
            "PUT",
            "/api/v1/plugins/controller",
            r#"{"kind": "joint_impedance", "params": {"damping_ratio": -1}}"#.into(),
            422,
        ),
        ("PUT", "/api/v1/params", r#"{"t_reversal": [0.2, 1e9]}"#.into(), 422),
        ("PUT", "/api/v1/params", r#"{"swing": 1}"#.into(), 422),
        ("PUT", "/api/v1/params", r#"{"step_y": [0.5, 0.1]}"#.into(), 422),
        ("PUT", "/api/v1/mode", r#"{"mode": "run"}"#.into(), 422),
        ("PUT", "/api/v1/mode", r#"{"mode": "start", "speed": 1}"#.into(), 422),
        ("PUT", "/api/v1/mode", r#"{"walking": true}"#.into(), 422),
        ("PUT", "/api/v1/goal", r#"{"point": [1.0]}"#.into(), 422),
        ("PUT", "/api/v1/plugins/surface", big, 413),
    ];
    for (method, path, body, code) in &cases {
        let (got, text) = server.http(method, path, Some(body), Some("tok"));
        assert_eq!(got, *code, "{method} {path} {}: {text}", &body[..body.len().min(80)]);
        let e: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
        assert!(e["error"].is_string() && e["detail"].is_string(), "{text}");
    }
    assert_eq!(server.get("/api/v1/plugins"), before);
    assert_eq!(server.get("/api/v1/params"), params);
    assert_eq!(server.get("/api/v1/goal"), Value::Null);
    assert_eq!(server.get("/api/v1/mode")["phase"], "held");

    // Without the token (or with a wrong one) every mutation is 401, over both transports.
    let z = server.zenoh_client();
    z.wait_api(Duration::from_secs(10));
    for (method, path, body) in [
        ("PUT", "/api/v1/plugins/planner", r#"{"kind": "qp"}"#),
        ("PUT", "/api/v1/goal", r#"{"point": [1.0, 0.0]}"#),
        ("DELETE", "/api/v1/goal", ""),
        ("PUT", "/api/v1/params", "{}"),
        ("POST", "/api/v1/estop", r#"{"engaged": true}"#),
        ("PUT", "/api/v1/mode", r#"{"mode": "stop"}"#),
        ("PUT", "/api/v1/mode", r#"{"mode": "start"}"#),
        ("POST", "/api/v1/plan", "{}"),
    ] {
        assert_eq!(server.http(method, path, Some(body), None).0, 401, "{method} {path}");
        assert_eq!(server.http(method, path, Some(body), Some("nope")).0, 401, "{method} {path}");
        let route = path.trim_start_matches("/api/v1/");
        let payload = (!body.is_empty()).then_some(body);
        let e = z.query(route, payload, Some(method), None).unwrap_err();
        assert_eq!(e["status"], 401, "zenoh {method} {route}: {e}");
    }
    assert_eq!(server.get("/api/v1/estop")["engaged"], false);
    assert_eq!(server.get("/api/v1/mode")["phase"], "held");
    let (code, text) =
        server.http("PUT", "/api/v1/plugins/planner", Some(r#"{"kind": "qp"}"#), Some("tok"));
    assert_eq!(code, 200, "{text}");
    let ok = z.query("plugins/planner", Some(r#"{"kind": "newton"}"#), None, Some("tok")).unwrap();
    assert_eq!(ok["result"], "applied");
}
