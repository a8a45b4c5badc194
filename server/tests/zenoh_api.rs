//! The Zenoh API over real sessions on loopback: a server session (the
//! [`App`] over the mock robot) and a client session connected to it. Every
//! resource round-trips; errors come back as `reply_err` with the HTTP code;
//! puts and deletes act; the token guards mutations; the status is published
//! and the server's liveliness token is visible.

mod common;

use std::net::TcpListener;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use common::app;
use pointfoot_server::app::App;
use pointfoot_server::zenoh_api::{self, ZenohApi};
use serde_json::{Value, json};
use zenoh::Wait;

const NS: &str = "hume";

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn config(listen: Option<u16>, connect: Option<u16>) -> zenoh::Config {
    let ep = |p: Option<u16>| p.map(|p| vec![format!("tcp/127.0.0.1:{p}")]).unwrap_or_default();
    let (listen, connect) = (ep(listen), ep(connect));
    pointfoot_net::zenoh_config(&pointfoot_net::SessionSpec::peer(&listen, &connect)).unwrap()
}

struct Fixture {
    app: Arc<App>,
    estop: Arc<common::RecordingSink>,
    client: zenoh::Session,
    _api: ZenohApi,
    _server: zenoh::Session,
    _runtime: tokio::runtime::Runtime,
}

fn fixture(token: Option<&str>) -> Fixture {
    let (app, estop) = app(token);
    let runtime =
        tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let port = free_port();
    let server = zenoh::open(config(Some(port), None)).wait().unwrap();
    let api = zenoh_api::serve(
        &server,
        NS,
        app.clone(),
        runtime.handle(),
        Some(Duration::from_millis(20)),
    )
    .unwrap();
    let client = zenoh::open(config(None, Some(port))).wait().unwrap();
    // The client learns the queryable's declaration asynchronously: wait for a first answer.
    let t0 = std::time::Instant::now();
    while query(&client, "status", None, None, None).is_err() {
        assert!(t0.elapsed() < Duration::from_secs(10), "the API never answered");
        std::thread::sleep(Duration::from_millis(20));
    }
    Fixture { app, estop, client, _api: api, _server: server, _runtime: runtime }
}

/// One query on `<ns>/ctl/server/<route>`: Ok(reply JSON or text) or Err(error JSON).
fn query(
    s: &zenoh::Session,
    route: &str,
    payload: Option<&str>,
    method: Option<&str>,
    token: Option<&str>,
) -> Result<Value, Value> {
    let key = match method {
        Some(m) => format!("{NS}/ctl/server/{route}?method={m}"),
        None => format!("{NS}/ctl/server/{route}"),
    };
    let mut get = s.get(&key).timeout(Duration::from_secs(5));
    if let Some(p) = payload {
        get = get.payload(p.to_owned());
    }
    if let Some(t) = token {
        get = get.attachment(format!("Bearer {t}"));
    }
    let replies = get.wait().unwrap();
    let reply = replies.recv_timeout(Duration::from_secs(6)).ok().flatten();
    let Some(reply) = reply else { return Err(json!({"error": "no reply"})) };
    match reply.result() {
        Ok(sample) => {
            let bytes = sample.payload().to_bytes();
            Ok(serde_json::from_slice(&bytes)
                .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into_owned())))
        }
        Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes()).unwrap()),
    }
}

fn wait_until(what: &str, cond: impl Fn() -> bool) {
    let t0 = std::time::Instant::now();
    while !cond() {
        assert!(t0.elapsed() < Duration::from_secs(5), "waited 5 s for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn every_resource_round_trips() {
    let f = fixture(None);
    let c = &f.client;
    let status = query(c, "status", None, None, None).unwrap();
    assert_eq!(status["robot"]["name"], "hume", "{status}");
    assert!(status["ticks"]["ticks"].as_u64().is_some(), "{status}");

    let slots = query(c, "plugins", None, None, None).unwrap();
    assert_eq!(slots.as_array().unwrap().len(), 3, "{slots}");
    let planner = query(c, "plugins/planner", None, None, None).unwrap();
    assert_eq!(planner["active"]["kind"], "newton", "{planner}");

    let swap =
        query(c, "plugins/planner", Some(r#"{"kind": "qp", "params": {"rho": 0.0}}"#), None, None)
            .unwrap();
    assert_eq!(swap["result"], "applied", "{swap}");
    assert_eq!(query(c, "plugins/planner", None, None, None).unwrap()["active"]["kind"], "qp");
    let swap = query(c, "plugins/controller", Some(r#"{"kind": "damping"}"#), None, None).unwrap();
    assert_eq!(swap["active"]["kind"], "damping", "{swap}");
    let swap = query(
        c,
        "plugins/surface",
        Some(r#"{"kind": "plane", "params": {"z0": 0.85, "slope_x": 0.05}}"#),
        None,
        None,
    )
    .unwrap();
    assert_eq!(swap["active"]["params"]["slope_x"], 0.05, "{swap}");

    assert_eq!(query(c, "goal", None, None, None).unwrap(), Value::Null, "no goal is `null`");
    let goal = query(c, "goal", Some(r#"{"point": [1.0, 0.5]}"#), None, None).unwrap();
    assert_eq!(query(c, "goal", None, None, None).unwrap(), goal);
    assert_eq!(query(c, "goal", None, Some("DELETE"), None).unwrap(), Value::Null);
    assert!(f.app.goal().is_none());

    let mut params = query(c, "params", None, None, None).unwrap();
    params["t_reversal"] = json!([0.25, 0.18]);
    let set = query(c, "params", Some(&params.to_string()), None, None).unwrap();
    assert_eq!(set["t_reversal"], json!([0.25, 0.18]));
    assert_eq!(f.app.gait().t_reversal, [0.25, 0.18]);

    let plan = query(
        c,
        "plan",
        Some(
            r#"{"state": {"x": 0.02, "xd": 0.35, "y": -0.04, "yd": 0.18}, "stance": [0.0, -0.1, 0.0],
                "time_to_switch": 0.12, "swing_side": "left"}"#,
        ),
        None,
        None,
    )
    .unwrap();
    assert!(plan["plan"]["footstep"].as_array().is_some_and(|f| f.len() == 3), "{plan}");

    assert_eq!(
        query(c, "mode", None, None, None).unwrap(),
        json!({"phase": "held", "walking": false, "can_walk": false})
    );
    // The fixture's controller holds a posture: `start` is refused, and says why.
    let e = query(c, "mode", Some(r#"{"mode": "start"}"#), None, None).unwrap_err();
    assert_eq!(e["status"], 409, "{e}");
    assert!(e["detail"].as_str().unwrap().contains("cannot balance"), "{e}");
    assert_eq!(
        query(c, "mode", Some(r#"{"mode": "stop"}"#), None, None).unwrap()["walking"],
        false
    );

    assert_eq!(query(c, "estop", None, None, None).unwrap(), json!({"engaged": false}));
    assert_eq!(
        query(c, "estop", Some(r#"{"engaged": true}"#), None, None).unwrap()["engaged"],
        true
    );
    assert_eq!(query(c, "estop", None, None, None).unwrap()["engaged"], true);
    assert_eq!(*f.estop.calls.lock().unwrap(), vec![true]);
    let push =
        query(c, "push", Some(r#"{"force": [0.0, 20.0, 0.0], "duration": 0.2}"#), None, None)
            .unwrap();
    assert_eq!(push["body"], "torso", "{push}");
    assert_eq!(f.estop.disturbances.lock().unwrap().len(), 1);
    let e = query(c, "push", Some(r#"{"force": [0.0, 20.0, 0.0], "duration": -1}"#), None, None)
        .unwrap_err();
    assert_eq!((e["status"].as_u64(), e["field"].as_str()), (Some(422), Some("duration")), "{e}");

    let metrics = query(c, "metrics", None, None, None).unwrap();
    let text = metrics.as_str().unwrap();
    assert!(text.contains("pointfoot_zenoh_requests_total"), "{text}");
}

#[test]
fn bad_requests_are_errors_with_the_http_code_and_change_nothing() {
    let f = fixture(None);
    let c = &f.client;
    let before = query(c, "plugins", None, None, None).unwrap();
    let params = f.app.gait();
    let cases: &[(&str, Option<&str>, Option<&str>, u16, Option<&str>)] = &[
        ("plugins/planner", Some("{not json"), None, 400, None),
        ("plugins/planner", Some(r#"{"kind": "nope"}"#), None, 404, Some("kind")),
        (
            "plugins/planner",
            Some(r#"{"kind": "newton", "params": {"bogus": 1}}"#),
            None,
            422,
            Some("params.bogus"),
        ),
        (
            "plugins/planner",
            Some(r#"{"kind": "newton", "params": {"tolerance": -1}}"#),
            None,
            422,
            Some("params.tolerance"),
        ),
        (
            "plugins/surface",
            Some(r#"{"kind": "flat", "params": {"z0": "NaN"}}"#),
            None,
            422,
            Some("params.z0"),
        ),
        ("plugins/wheels", Some(r#"{"kind": "newton"}"#), None, 404, Some("slot")),
        (
            "plugins/controller",
            Some(r#"{"kind": "joint_impedance", "params": {"frequency": 1e9}}"#),
            None,
            422,
            Some("params.frequency"),
        ),
        ("goal", Some(r#"{"point": [1.0]}"#), None, 422, Some("point")),
        ("params", Some(r#"{"t_reversal": [0.0, 0.2]}"#), None, 422, Some("t_reversal[0]")),
        ("status", Some("{}"), None, 405, Some("method")),
        ("goal", None, Some("PATCH"), 400, Some("method")),
        ("teleport", None, None, 404, Some("key")),
        ("params", None, Some("PUT"), 400, None),
    ];
    for (route, payload, method, code, field) in cases {
        let e = query(c, route, *payload, *method, None).unwrap_err();
        assert_eq!(e["status"], *code, "{route} {payload:?}: {e}");
        if let Some(field) = field {
            assert_eq!(e["field"], *field, "{route} {payload:?}: {e}");
        }
        assert!(!e["detail"].as_str().unwrap().is_empty(), "{e}");
    }
    let big =
        format!(r#"{{"kind": "flat", "params": {{"z0": 0.85, "x": "{}"}}}}"#, "a".repeat(70_000));
    assert_eq!(query(c, "plugins/surface", Some(&big), None, None).unwrap_err()["status"], 413);
    assert_eq!(query(c, "plugins", None, None, None).unwrap(), before);
    assert_eq!(f.app.gait(), params);
    assert!(f.estop.calls.lock().unwrap().is_empty());
}

#[test]
fn puts_and_deletes_act_and_rejected_ones_are_counted() {
    let f = fixture(None);
    let c = &f.client;
    c.put(format!("{NS}/ctl/server/goal"), r#"{"point": [2.0, -1.0]}"#).wait().unwrap();
    wait_until("the goal put", || f.app.goal().is_some());
    c.delete(format!("{NS}/ctl/server/goal")).wait().unwrap();
    wait_until("the goal delete", || f.app.goal().is_none());
    c.put(format!("{NS}/ctl/server/estop"), r#"{"engaged": true}"#).wait().unwrap();
    wait_until("the e-stop put", || f.app.estop_engaged());
    let rejected = f.app.counters.zenoh_rejected.load(Ordering::Relaxed);
    c.put(format!("{NS}/ctl/server/goal"), r#"{"point": "here"}"#).wait().unwrap();
    wait_until("the rejection count", || {
        f.app.counters.zenoh_rejected.load(Ordering::Relaxed) > rejected
    });
    assert!(f.app.goal().is_none());
}

#[test]
fn a_token_guards_every_mutation() {
    let f = fixture(Some("s3cret"));
    let c = &f.client;
    assert!(query(c, "status", None, None, None).is_ok(), "reads need no token");
    for (route, payload, method) in [
        ("plugins/planner", Some(r#"{"kind": "qp"}"#), None),
        ("goal", Some(r#"{"point": [1.0, 0.0]}"#), None),
        ("goal", None, Some("DELETE")),
        ("params", Some("{}"), None),
        ("estop", Some(r#"{"engaged": true}"#), None),
        ("mode", Some(r#"{"walking": false}"#), None),
    ] {
        let e = query(c, route, payload, method, None).unwrap_err();
        assert_eq!(e["status"], 401, "{route}: {e}");
        let e = query(c, route, payload, method, Some("wrong")).unwrap_err();
        assert_eq!(e["status"], 401, "{route}: {e}");
    }
    assert!(f.estop.calls.lock().unwrap().is_empty());
    let ok = query(c, "plugins/planner", Some(r#"{"kind": "qp"}"#), None, Some("s3cret")).unwrap();
    assert_eq!(ok["result"], "applied");
    // A put without the token is dropped (and counted).
    c.put(format!("{NS}/ctl/server/estop"), r#"{"engaged": true}"#).wait().unwrap();
    wait_until("the rejected put", || f.app.counters.zenoh_rejected.load(Ordering::Relaxed) >= 13);
    assert!(!f.app.estop_engaged());
}

#[test]
fn status_is_published_and_the_server_is_alive() {
    let f = fixture(None);
    let (tx, rx) = std::sync::mpsc::channel();
    let _sub = f
        .client
        .declare_subscriber(format!("{NS}/data/server/status"))
        .callback(move |s| {
            let _ = tx.send(s.payload().to_bytes().into_owned());
        })
        .wait()
        .unwrap();
    for _ in 0..3 {
        let bytes = rx.recv_timeout(Duration::from_secs(5)).expect("a status publication");
        let v: Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(v["robot"]["name"], "hume");
    }
    let alive = f.client.liveliness().get(format!("{NS}/alive/server")).wait().unwrap();
    let token =
        alive.recv_timeout(Duration::from_secs(5)).ok().flatten().expect("a liveliness reply");
    assert_eq!(token.result().unwrap().key_expr().as_str(), "hume/alive/server");
}
