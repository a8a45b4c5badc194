//! The HTTP API on the router itself (no socket), over a running control
//! loop with the mock robot: every route, its errors, auth and limits; bad
//! input never changes state.

mod common;

use std::sync::Arc;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use common::app;
use pointfoot_server::app::App;
use pointfoot_server::http::{BODY_LIMIT, router};
use serde_json::{Value, json};
use tower::ServiceExt;

struct Reply {
    status: StatusCode,
    body: Value,
    text: String,
}

async fn call(
    app: &Arc<App>,
    method: &str,
    uri: &str,
    body: Option<&str>,
    token: Option<&str>,
) -> Reply {
    let mut req = Request::builder().method(method).uri(uri);
    if body.is_some() {
        req = req.header("content-type", "application/json");
    }
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    let req = req.body(body.map_or_else(Body::empty, |b| Body::from(b.to_owned()))).unwrap();
    let resp = router(app.clone()).oneshot(req).await.unwrap();
    let status = resp.status();
    let bytes = axum::body::to_bytes(resp.into_body(), 1 << 24).await.unwrap();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    Reply { status, body: serde_json::from_str(&text).unwrap_or(Value::Null), text }
}

/// A robot with no figures of its own (a generated one: its TOML has no
/// `[walking]`) is served with figures scaled from its model: the gait,
/// its schema's defaults, a planner's goal saturation and a surface's
/// height, where a request leaves them out. Oracle: the dimensionless table
/// (`pointfoot_control::tuning`) times the robot's leg length and √(L/g).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_without_figures_is_served_with_its_scaled_ones() {
    use pointfoot_server::generate::{ActuatorSpec, BipedSpec};
    let spec = BipedSpec {
        name: "served".into(),
        mass: 5.0,
        leg_length: 0.5,
        hip_width: 0.16,
        actuator: ActuatorSpec::Geared { gear_ratio: 30.0 },
        ..BipedSpec::default()
    };
    let dir = std::env::temp_dir().join(format!("pointfoot-served-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot = pointfoot_model::config::Robot::load(spec.write(&dir, 10).unwrap()).unwrap();
    let l = robot.dimensions().unwrap().leg_length;
    let t = (l / 9.81f64).sqrt();
    let (app, _) = common::app_for(robot, None);
    let close =
        |what: &str, a: f64, b: f64| assert!((a - b).abs() < 1e-9, "{what}: {a} against {b}");
    let r = call(&app, "GET", "/api/v1/params", None, None).await;
    close("lift_height", r.body["lift_height"].as_f64().unwrap(), 0.0557 * l);
    close("lift", r.body["lift"].as_f64().unwrap(), 0.496 * t);
    let r = call(&app, "GET", "/api/v1/params/schema", None, None).await;
    close(
        "schema default",
        r.body["properties"]["lift_height"]["default"].as_f64().unwrap(),
        0.0557 * l,
    );
    // A partial gait: the rest stays the robot's.
    let r = call(&app, "PUT", "/api/v1/params", Some(r#"{"lift": 0.2}"#), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    close("lift", r.body["lift"].as_f64().unwrap(), 0.2);
    close("lift_height", r.body["lift_height"].as_f64().unwrap(), 0.0557 * l);
    let r = call(&app, "PUT", "/api/v1/plugins/planner", Some(r#"{"kind": "qp"}"#), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    let sat = &r.body["active"]["params"]["goal_saturation"];
    close("goal_saturation", sat[0].as_f64().unwrap(), 0.0891 * l);
    let r = call(
        &app,
        "PUT",
        "/api/v1/plugins/surface",
        Some(r#"{"kind": "plane", "params": {"slope_x": 0.1}}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    close("z0", r.body["active"]["params"]["z0"].as_f64().unwrap(), 0.947 * l);
    // The posture controller rises to the robot's posture at its pace.
    let r = call(
        &app,
        "PUT",
        "/api/v1/plugins/controller",
        Some(r#"{"kind": "joint_impedance"}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    close("rise_time", r.body["active"]["params"]["rise_time"].as_f64().unwrap(), 6.61 * t);
    // Given parameters win.
    let r = call(
        &app,
        "PUT",
        "/api/v1/plugins/surface",
        Some(r#"{"kind": "flat", "params": {"z0": 0.3}}"#),
        None,
    )
    .await;
    close("z0", r.body["active"]["params"]["z0"].as_f64().unwrap(), 0.3);
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_plugins_and_swaps() {
    let (app, _) = app(None);
    let r = call(&app, "GET", "/api/v1/status", None, None).await;
    assert_eq!(r.status, 200);
    for key in ["mode", "phase", "ticks", "plugins", "robot", "bridge"] {
        assert!(r.body.get(key).is_some(), "status lacks {key}: {}", r.text);
    }
    assert_eq!(r.body["bridge"]["alive"], true);
    assert_eq!(r.body["robot"]["joint_names"][0], "r_abduction");

    let r = call(&app, "GET", "/api/v1/plugins", None, None).await;
    assert_eq!(r.status, 200);
    let slots: Vec<&str> =
        r.body.as_array().unwrap().iter().map(|s| s["slot"].as_str().unwrap()).collect();
    assert_eq!(slots, ["surface", "planner", "controller"]);

    let r = call(&app, "GET", "/api/v1/plugins/planner", None, None).await;
    assert_eq!(r.body["active"]["kind"], "newton");
    let names: Vec<&str> = r.body["available"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"qp") && names.contains(&"bisection"), "{names:?}");

    let r =
        call(&app, "PUT", "/api/v1/plugins/planner", Some(r#"{"kind": "bisection"}"#), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(r.body["result"], "applied");
    // Omitted parameters come back with their defaults.
    assert!(r.body["active"]["params"].as_object().is_some_and(|m| !m.is_empty()), "{}", r.text);

    let r = call(
        &app,
        "PUT",
        "/api/v1/plugins/surface",
        Some(r#"{"kind": "plane", "params": {"z0": 0.85, "slope_x": 0.1}}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(r.body["active"]["params"]["slope_x"], 0.1);

    let r = call(
        &app,
        "PUT",
        "/api/v1/plugins/controller",
        Some(r#"{"kind": "damping", "params": {"kd": 3.0}}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(app.loop_status().controller, "damping");
    let r = call(&app, "GET", "/api/v1/status", None, None).await;
    assert!(
        r.body["plugins"].as_array().unwrap().iter().any(|p| p["kind"] == "controller:damping"),
        "{}",
        r.text
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_a_4xx_and_changes_nothing() {
    let (app, _) = app(None);
    let before = call(&app, "GET", "/api/v1/plugins", None, None).await.body;
    let cases: &[(&str, &str, &str, u16, Option<&str>)] = &[
        ("PUT", "/api/v1/plugins/planner", "{\"kind\": ", 400, None),
        ("PUT", "/api/v1/plugins/planner", r#"{"kind": "simplex"}"#, 404, Some("kind")),
        ("PUT", "/api/v1/plugins/warp", r#"{"kind": "newton"}"#, 404, Some("slot")),
        (
            "PUT",
            "/api/v1/plugins/planner",
            r#"{"kind": "newton", "params": {"tolerence": 1e-6}}"#,
            422,
            Some("params.tolerence"),
        ),
        (
            "PUT",
            "/api/v1/plugins/surface",
            r#"{"kind": "flat", "params": {"z0": 1e9}}"#,
            422,
            Some("params.z0"),
        ),
        ("PUT", "/api/v1/plugins/surface", r#"{"kind": "flat", "params": {"z0": NaN}}"#, 400, None),
        ("PUT", "/api/v1/plugins/surface", r#"{"kind": "flat", "extra": 1}"#, 422, None),
        (
            "PUT",
            "/api/v1/plugins/controller",
            r#"{"kind": "joint_impedance", "params": {"knee": 3.5}}"#,
            422,
            Some("params"),
        ),
        (
            "PUT",
            "/api/v1/plugins/controller",
            r#"{"kind": "damping", "params": {"kd": "high"}}"#,
            422,
            Some("params.kd"),
        ),
        ("PUT", "/api/v1/goal", r#"{"point": [1.0]}"#, 422, Some("point")),
        ("PUT", "/api/v1/goal", r#"{"point": [1e308, 0]}"#, 422, Some("point[0]")),
        (
            "PUT",
            "/api/v1/goal",
            r#"{"waypoints": [{"t": 0, "point": [0, 0]}, {"t": 1, "point": [0, -2e4]}]}"#,
            422,
            Some("waypoints[1].point[1]"),
        ),
        ("POST", "/api/v1/plan", r#"{"stance": [0, 0, 0]}"#, 422, Some("state")),
        (
            "POST",
            "/api/v1/plan",
            r#"{"state": {"x": 0, "xd": 0, "y": 0}, "stance": [0, 0, 0], "time_to_switch": 0.1, "swing_side": "left"}"#,
            422,
            Some("state.yd"),
        ),
        (
            "PUT",
            "/api/v1/goal",
            r#"{"waypoints": [{"t": 2, "point": [0, 0]}, {"t": 1, "point": [1, 1]}]}"#,
            422,
            Some("waypoints[1].t"),
        ),
        ("PUT", "/api/v1/params", r#"{"lift": 9.0}"#, 422, Some("lift")),
        ("PUT", "/api/v1/params", r#"{"swing_duration": 0.3}"#, 422, Some("swing_duration")),
        ("PUT", "/api/v1/params", r#"{"t_reversal": [0.2]}"#, 422, Some("t_reversal")),
        ("PUT", "/api/v1/mode", r#"{"mode": "start"}"#, 409, Some("mode")),
        ("PUT", "/api/v1/mode", r#"{"mode": "run"}"#, 422, None),
        ("POST", "/api/v1/push", r#"{"force": [10, 0, 0], "duration": 0}"#, 422, Some("duration")),
        ("POST", "/api/v1/push", r#"{"force": [10, 0], "duration": 0.1}"#, 422, None),
        (
            "POST",
            "/api/v1/push",
            r#"{"force": [1, 0, 0], "duration": 0.1, "body": "wing"}"#,
            422,
            Some("body"),
        ),
        ("POST", "/api/v1/push", r#"{"force": [1, 0, 0], "duration": 9}"#, 422, Some("duration")),
        ("GET", "/api/v1/telemetry?rate_hz=1000", "", 422, Some("rate_hz")),
        ("GET", "/api/v1/telemetry?rate=5", "", 400, Some("rate")),
        ("GET", "/api/v1/telemetry?rate_hz=fast", "", 400, Some("rate_hz")),
        ("GET", "/api/v1/nowhere", "", 404, None),
        ("POST", "/api/v1/status", "", 405, None),
        ("DELETE", "/api/v1/plugins/planner", "", 405, None),
    ];
    for &(method, uri, body, code, field) in cases {
        let r = call(&app, method, uri, (!body.is_empty()).then_some(body), None).await;
        assert_eq!(r.status.as_u16(), code, "{method} {uri} {body}: {}", r.text);
        assert!(r.body["error"].is_string() && r.body["detail"].is_string(), "{uri}: {}", r.text);
        if let Some(f) = field {
            let got = r.body["field"].as_str().unwrap_or("");
            assert!(got.starts_with(f), "{uri} {body}: field {got:?}, wanted {f:?}: {}", r.text);
        }
    }
    // A wrong method still says which ones the route takes.
    let req = Request::builder().method("DELETE").uri("/api/v1/estop").body(Body::empty()).unwrap();
    let resp = router(app.clone()).oneshot(req).await.unwrap();
    assert_eq!(resp.status(), 405);
    assert_eq!(resp.headers()["allow"], "GET,HEAD,PUT,POST");
    // Oversized body and wrong media type.
    let huge = format!(
        "{{\"kind\": \"flat\", \"params\": {{\"z0\": 0.8}}, \"pad\": \"{}\"}}",
        "x".repeat(BODY_LIMIT)
    );
    let r = call(&app, "PUT", "/api/v1/plugins/surface", Some(&huge), None).await;
    assert_eq!(r.status, 413, "{}", r.text);
    let req = Request::builder()
        .method("PUT")
        .uri("/api/v1/goal")
        .header("content-type", "text/plain")
        .body(Body::from("{\"point\": [0, 0]}"))
        .unwrap();
    assert_eq!(router(app.clone()).oneshot(req).await.unwrap().status(), 415);
    let after = call(&app, "GET", "/api/v1/plugins", None, None).await.body;
    assert_eq!(before, after, "a bad request changed the plugins");
    let goal = call(&app, "GET", "/api/v1/goal", None, None).await;
    assert_eq!((goal.status.as_u16(), goal.body), (200, Value::Null), "no goal is `null`");
    assert_eq!(app.loop_status().controller, "joint_impedance");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goal_params_mode_estop_metrics_openapi() {
    let (app, estop) = app(None);
    let r = call(
        &app,
        "PUT",
        "/api/v1/goal",
        Some(r#"{"point": [1.0, -0.5], "velocity": [0.1, 0.0]}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(
        call(&app, "GET", "/api/v1/goal", None, None).await.body["point"],
        json!([1.0, -0.5])
    );
    assert_eq!(call(&app, "DELETE", "/api/v1/goal", None, None).await.status, 204);
    assert_eq!(call(&app, "GET", "/api/v1/goal", None, None).await.body, Value::Null);

    let r =
        call(&app, "PUT", "/api/v1/params", Some(r#"{"t_reversal": [0.21, 0.19]}"#), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(
        call(&app, "GET", "/api/v1/params", None, None).await.body["t_reversal"],
        json!([0.21, 0.19])
    );

    assert_eq!(
        call(&app, "PUT", "/api/v1/mode", Some(r#"{"mode": "stop"}"#), None).await.status,
        200
    );
    let r = call(&app, "POST", "/api/v1/estop", Some(r#"{"engaged": true}"#), None).await;
    assert_eq!(r.status, 200);
    assert_eq!(*estop.calls.lock().unwrap(), [true]);
    assert_eq!(call(&app, "GET", "/api/v1/estop", None, None).await.body["engaged"], true);

    // A push goes to the bridge with its link named (the floating base's by default).
    let r = call(
        &app,
        "POST",
        "/api/v1/push",
        Some(r#"{"force": [30, -10, 0], "duration": 0.1}"#),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    assert_eq!(r.body["body"], "torso", "{}", r.text);
    assert_eq!(
        *estop.disturbances.lock().unwrap(),
        [pointfoot_bridge::wire::Disturbance::Push {
            link: "torso".into(),
            point: [0.0; 3],
            force: [30.0, -10.0, 0.0],
            duration: 0.1
        }]
    );

    let r = call(&app, "GET", "/metrics", None, None).await;
    for name in [
        "pointfoot_ticks_total",
        "pointfoot_deadline_misses_total",
        "pointfoot_tick_compute_p99_seconds",
        "pointfoot_safe_mode",
        "pointfoot_pushes_total",
    ] {
        assert!(
            r.text.contains(&format!("\n{name} "))
                || r.text.starts_with(&format!("{name} "))
                || r.text.contains(&format!("# TYPE {name} ")),
            "metrics lack {name}"
        );
    }
    let r = call(&app, "GET", "/openapi.json", None, None).await;
    let paths = r.body["paths"].as_object().unwrap();
    for p in [
        "/api/v1/status",
        "/api/v1/plugins/surface",
        "/api/v1/plugins/planner",
        "/api/v1/plugins/controller",
        "/api/v1/goal",
        "/api/v1/estop",
        "/api/v1/push",
        "/api/v1/telemetry",
    ] {
        assert!(paths.contains_key(p), "openapi lacks {p}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_every_mutating_route() {
    let (app, estop) = app(Some("s3cret"));
    for (method, uri, body) in [
        ("PUT", "/api/v1/plugins/planner", r#"{"kind": "qp"}"#),
        ("PUT", "/api/v1/goal", r#"{"point": [0, 0]}"#),
        ("DELETE", "/api/v1/goal", ""),
        ("PUT", "/api/v1/params", "{}"),
        ("PUT", "/api/v1/mode", r#"{"mode": "stop"}"#),
        ("POST", "/api/v1/estop", r#"{"engaged": true}"#),
        ("POST", "/api/v1/push", r#"{"force": [10, 0, 0], "duration": 0.1}"#),
    ] {
        let b = (!body.is_empty()).then_some(body);
        assert_eq!(
            call(&app, method, uri, b, None).await.status,
            401,
            "{method} {uri} without a token"
        );
        assert_eq!(
            call(&app, method, uri, b, Some("guess")).await.status,
            401,
            "{method} {uri} with a wrong token"
        );
        let ok = call(&app, method, uri, b, Some("s3cret")).await;
        assert!(ok.status.is_success(), "{method} {uri} with the token: {}", ok.text);
    }
    assert_eq!(call(&app, "GET", "/api/v1/status", None, None).await.status, 200);
    assert_eq!(*estop.calls.lock().unwrap(), [true]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plans_use_the_active_plugins_and_match_the_lipm_closed_form_on_flat_ground() {
    let (app, _) = app(None);
    let body = r#"{"state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18}, "stance": [0.0, -0.1, 0.0],
                   "time_to_switch": 0.12, "t_reversal": [0.2, 0.17], "swing_side": "left"}"#;
    let newton = call(&app, "POST", "/api/v1/plan", Some(body), None).await;
    assert_eq!(newton.status, 200, "{}", newton.text);
    assert_eq!(newton.body["source"], "planner");
    assert_eq!(newton.body["planner"], "newton");
    let r = call(&app, "PUT", "/api/v1/plugins/planner", Some(r#"{"kind": "lipm"}"#), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    let lipm = call(&app, "POST", "/api/v1/plan", Some(body), None).await;
    assert_eq!(lipm.body["planner"], "lipm", "{}", lipm.text);
    for k in 0..2 {
        let (a, b) = (
            newton.body["plan"]["footstep"][k].as_f64().unwrap(),
            lipm.body["plan"]["footstep"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-6, "footstep[{k}]: newton {a} vs lipm {b}");
    }
    let bad = body.replace("0.12", "20.0");
    let r = call(&app, "POST", "/api/v1/plan", Some(&bad), None).await;
    assert_eq!(r.status, 422, "{}", r.text);
    assert_eq!(r.body["field"], "time_to_switch");
    let r =
        call(&app, "POST", "/api/v1/plan", Some(&body.replace("\"stance\"", "\"stanse\"")), None)
            .await;
    assert_eq!(r.status, 422, "{}", r.text);
}

/// The dashboard's routes: the page at `/` and its files under
/// `/dashboard/` (no path outside them), the terrain grid (its shape, the
/// ground's heights, its bounds named by field), and the status fields the
/// page draws: the stick figure (rigid: the thigh and shank keep their
/// lengths from the URDF) and the CoM height target.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_and_what_it_reads() {
    let (app, _) = app(None);
    let page = call(&app, "GET", "/", None, None).await;
    assert_eq!(page.status, 200);
    assert!(page.text.contains("<html") && page.text.contains("dashboard/app.js"));
    let js = call(&app, "GET", "/dashboard/app.js", None, None).await;
    assert_eq!(js.status, 200);
    assert!(js.text.contains("EventSource"));
    for bad in ["/dashboard/../Cargo.toml", "/dashboard/nope.js", "/dashboard/vendor/README.md"] {
        assert_eq!(call(&app, "GET", bad, None, None).await.status, 404, "{bad}");
    }

    let grid = call(&app, "GET", "/api/v1/terrain?x0=-1&x1=1&y0=0&y1=2&n=5", None, None).await;
    assert_eq!(grid.status, 200, "{}", grid.text);
    assert_eq!((grid.body["nx"].as_u64(), grid.body["ny"].as_u64()), (Some(5), Some(5)));
    let heights = grid.body["heights"].as_array().unwrap();
    assert_eq!(heights.len(), 25);
    assert!(heights.iter().all(|h| h.as_f64() == Some(0.0)), "the default ground is flat at 0");
    for (query, field) in [("n=1", "n"), ("n=201", "n"), ("x0=-2e4", "x0"), ("y0=0&y1=1e5", "y1")] {
        let r = call(&app, "GET", &format!("/api/v1/terrain?{query}"), None, None).await;
        assert_eq!(r.status, 422, "{query}: {}", r.text);
        assert_eq!(r.body["field"], field, "{query}: {}", r.text);
    }
    assert_eq!(call(&app, "GET", "/api/v1/terrain?n=abc", None, None).await.status, 400);
    let spec = call(&app, "GET", "/openapi.json", None, None).await;
    assert!(spec.body["paths"]["/api/v1/terrain"]["get"].is_object());

    let s = call(&app, "GET", "/api/v1/status", None, None).await.body;
    let skeleton = s["robot"]["skeleton"].as_array().unwrap();
    let length = |seg: &Value| {
        let p = |k: usize| {
            seg[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>()
        };
        let (a, b) = (p(0), p(1));
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    // Hume: per leg abduction→hip, hip→knee, knee (→ foot): 6 joint segments and 2 feet.
    assert_eq!(skeleton.len(), 8, "{skeleton:?}");
    let lengths: Vec<f64> = skeleton.iter().map(length).collect();
    assert!(lengths.iter().all(|l| *l > 0.01), "{lengths:?}");
    // Left and right legs are mirror images.
    for k in 0..3 {
        assert!((lengths[k] - lengths[k + 3]).abs() < 1e-9, "{lengths:?}");
    }
    assert!((lengths[6] - lengths[7]).abs() < 1e-9, "{lengths:?}");
    assert!(s["robot"]["com_height_target"].as_f64().is_some());
}

/// `/openapi.json` states the server's own rules (tests/python/test_http_fuzz.py
/// fuzzes the server against it): one path per plugin slot listing its
/// plugins, the goal's bounds, the gait parameters' schema, 401 and the
/// bearer scheme only with a token.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_states_the_rules_the_server_enforces() {
    use pointfoot_server::api::{GOAL_RANGE, MAX_PUSH_FORCE};
    for token in [None, Some("tok")] {
        let (app, _estop) = app(token);
        let spec = call(&app, "GET", "/openapi.json", None, None).await.body;
        let paths = spec["paths"].as_object().unwrap();
        assert!(!paths.contains_key("/api/v1/plugins/{slot}"));
        for view in app.slots() {
            let put = &paths[&format!("/api/v1/plugins/{}", view.slot)]["put"];
            let kinds: Vec<&str> =
                put["requestBody"]["content"]["application/json"]["schema"]["oneOf"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|k| k["properties"]["kind"]["const"].as_str().unwrap())
                    .collect();
            let names: Vec<&str> = view.available.iter().map(|p| p.name.as_str()).collect();
            assert_eq!(kinds, names, "{}", view.slot);
            assert_eq!(put["responses"].get("401").is_some(), token.is_some());
            assert_eq!(put.get("security").is_some(), token.is_some());
        }
        let goal = &spec["components"]["schemas"]["Goal"]["oneOf"];
        let point = &goal[0]["properties"]["point"];
        assert_eq!((point["minItems"].as_u64(), point["maxItems"].as_u64()), (Some(2), Some(2)));
        assert_eq!(point["items"]["maximum"].as_f64(), Some(GOAL_RANGE));
        let force = &spec["components"]["schemas"]["PushBody"]["properties"]["force"];
        assert_eq!(force["items"]["minimum"].as_f64(), Some(-MAX_PUSH_FORCE));
        let mut gait = app.gait_schema();
        gait.as_object_mut().unwrap().remove("$schema");
        let params = &paths["/api/v1/params"];
        assert_eq!(
            params["get"]["responses"]["200"]["content"]["application/json"]["schema"],
            gait
        );
        for (path, op) in
            [("/api/v1/goal", "put"), ("/api/v1/plan", "post"), ("/api/v1/push", "post")]
        {
            let r = &paths[path][op]["responses"];
            for code in ["400", "413", "415", "422"] {
                assert!(r.get(code).is_some(), "{op} {path} lacks {code}");
            }
        }
        assert!(paths["/api/v1/estop"]["post"].is_object(), "POST /estop is served, so documented");
    }
}

/// The observer: with a read token, reads need it or the API token (a
/// header, or `access_token` in the query for an `EventSource`), its
/// mutations are 403 and change nothing; the page and the document stay open.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_read_token_reads_and_changes_nothing() {
    let (app, _estop) = common::app_with(common::hume(), Some("write"), Some("read"));
    for path in ["/api/v1/status", "/api/v1/plugins", "/api/v1/goal", "/metrics"] {
        assert_eq!(call(&app, "GET", path, None, None).await.status, 401, "{path}");
        assert_eq!(call(&app, "GET", path, None, Some("wrong")).await.status, 401, "{path}");
        assert_eq!(call(&app, "GET", path, None, Some("read")).await.status, 200, "{path}");
        assert_eq!(call(&app, "GET", path, None, Some("write")).await.status, 200, "{path}");
    }
    for path in ["/", "/openapi.json"] {
        assert_eq!(call(&app, "GET", path, None, None).await.status, 200, "{path}");
    }
    let q = "/api/v1/terrain?n=4&access_token=read";
    assert_eq!(call(&app, "GET", q, None, None).await.status, 200);
    let q = "/api/v1/terrain?n=4&access_token=nope";
    assert_eq!(call(&app, "GET", q, None, None).await.status, 401);
    let goal = Some(r#"{"point": [1.0, 0.0]}"#);
    let r = call(&app, "PUT", "/api/v1/goal", goal, Some("read")).await;
    assert_eq!(
        (r.status.as_u16(), r.body["error"].as_str()),
        (403, Some("forbidden")),
        "{}",
        r.text
    );
    // A token in the query never authorizes a mutation.
    let r = call(&app, "PUT", "/api/v1/goal?access_token=write", goal, None).await;
    assert_eq!(r.status, 401, "{}", r.text);
    assert_eq!(call(&app, "GET", "/api/v1/goal", None, Some("read")).await.body, Value::Null);
    assert_eq!(call(&app, "PUT", "/api/v1/goal", goal, Some("write")).await.status, 200);
    let spec = call(&app, "GET", "/openapi.json", None, None).await.body;
    let status = &spec["paths"]["/api/v1/status"]["get"];
    assert!(status["responses"]["401"].is_object() && status["security"].is_array(), "{status}");
    assert!(spec["paths"]["/api/v1/goal"]["put"]["responses"]["403"].is_object());
}
