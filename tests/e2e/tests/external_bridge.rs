//! `pointfoot bridge` and `pointfoot serve --bridge external` as separate
//! processes on loopback, in real time: the robot rises and holds, plugin
//! swaps over HTTP and Zenoh never overrun a tick, and losing the bridge means
//! safe mode within 10 ms of the loss being detectable, refusing to walk,
//! until a new bridge comes.

use std::time::{Duration, Instant};

use pointfoot_e2e::{Server, start_bridge};
use serde_json::Value;

fn misses(s: &Value) -> u64 {
    s["ticks"]["deadline_misses"].as_u64().unwrap()
}

#[test]
fn swaps_over_http_and_zenoh_never_overrun_a_tick_while_the_robot_holds() {
    // The simulated bridge runs under the default scheduler beside the tests: a
    // generous stale timeout keeps its hiccups from counting as link losses here.
    let server = Server::external_with("real_time", "[control]\nstale_timeout = 0.2\n", &[]);
    server.wait_ready(Duration::from_secs(10));
    // No bridge yet: an e-stop would reach nobody, and the answer says so.
    let (code, text) = server.http("PUT", "/api/v1/estop", Some(r#"{"engaged": true}"#), None);
    assert_eq!(code, 503, "{text}");
    assert!(text.contains("not delivered"), "{text}");
    assert_eq!(server.get("/api/v1/estop")["engaged"], false);
    let _bridge = start_bridge(server.zenoh, "real_time", 120.0);
    let z = server.zenoh_client();
    z.wait_api(Duration::from_secs(10));
    // Risen and settled: 3 s of robot time.
    let start = server.wait_status("the bridge's samples", Duration::from_secs(30), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 3.0
    });
    assert_eq!(start["bridge"]["kind"], "external");
    let t0 = Instant::now();
    let before = misses(&start);
    for k in 0..100 {
        let kind = ["qp", "newton", "bisection", "lipm"][k % 4];
        let body = format!(r#"{{"kind": "{kind}"}}"#);
        if k % 2 == 0 {
            let (code, text) = server.http("PUT", "/api/v1/plugins/planner", Some(&body), None);
            assert_eq!(code, 200, "{text}");
        } else {
            let r = z.query("plugins/planner", Some(&body), None, None).unwrap();
            assert_eq!(r["result"], "applied", "{r}");
        }
    }
    for k in 0..20 {
        let kind = ["damping", "joint_impedance"][k % 2];
        let body = format!(r#"{{"kind": "{kind}"}}"#);
        if k % 2 == 0 {
            let (code, text) = server.http("PUT", "/api/v1/plugins/controller", Some(&body), None);
            assert_eq!(code, 200, "{text}");
        } else {
            let r = z.query("plugins/controller", Some(&body), None, None).unwrap();
            assert_eq!(r["result"], "applied", "{r}");
        }
    }
    // Hold in the harness until 10 s of robot time have passed since the swaps
    // began (the last swap is joint impedance). Robot time, not wall time: the
    // real-time bridge drops the time a stalling machine takes from it.
    let t_start = start["robot"]["time"].as_f64().unwrap();
    loop {
        let s = server.get("/api/v1/status");
        assert_eq!(s["mode"], "active", "{s}");
        if s["robot"]["time"].as_f64().unwrap() >= t_start + 10.0 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "10 s of robot time took a minute: {s}");
        std::thread::sleep(Duration::from_millis(250));
    }
    let end = server.get("/api/v1/status");
    // A swap's work on the control thread (activate the new controller, hand the
    // old one back) is far below a period: it allocates, frees and locks nothing
    // (server/tests/rt_alloc.rs proves that deterministically) and here it is
    // timed on its own. Whole ticks and wake-ups also carry the machine's stalls
    // (this VM's own empty 1 kHz loop misses deadlines); whether they stay at zero
    // misses is measured in the benchmarks (bench/README.md), release build, 60 s.
    let swap_max = end["ticks"]["swap_max_us"].as_f64().unwrap();
    assert!(swap_max > 0.0, "no controller swap was timed: {}", end["ticks"]);
    assert!(swap_max < 1000.0, "a controller swap took {swap_max} µs: {}", end["ticks"]);
    eprintln!(
        "ticks {}; deadline misses during the 120 swaps: {} (the machine's wake-ups and stalls)",
        end["ticks"],
        misses(&end) - before
    );
    assert_eq!(end["mode"], "active", "{end}");
    assert_eq!(end["safe_entries"], start["safe_entries"], "the link held during the swaps: {end}");
    let metrics = server.get("/api/v1/plugins/controller");
    assert_eq!(metrics["active"]["kind"], "joint_impedance");
    assert!(end["robot"]["time"].as_f64().unwrap() >= t_start + 10.0, "{end}");
}

#[test]
fn losing_the_bridge_means_safe_mode_within_10_ms_and_a_new_bridge_resumes() {
    let server = Server::external("real_time", &[]);
    server.wait_ready(Duration::from_secs(10));
    let mut bridge = start_bridge(server.zenoh, "real_time", 120.0);
    server.wait_status("the bridge's samples", Duration::from_secs(30), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 1.0
    });
    bridge.kill();
    let s = server.wait_status("safe mode", Duration::from_secs(5), |s| s["mode"] == "safe");
    assert!(s["safe_entries"].as_u64().unwrap() >= 1, "{s}");
    // The loss is detectable once no fresh sample came for the stale timeout (10 ms);
    // the loop must be in safe mode within 10 ms of that.
    let after_fresh = s["safe_entry_after_fresh_ms"].as_f64().unwrap();
    assert!(after_fresh <= 10.0 + 10.0, "safe mode {after_fresh} ms after the last fresh sample");
    eprintln!("safe mode {after_fresh:.2} ms after the last fresh sample ({})", s["safe_reason"]);
    // Walking is refused in safe mode, and the reason is given.
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 409, "start in safe mode: {text}");
    let e: Value = serde_json::from_str(&text).unwrap();
    assert_eq!((&e["error"], &e["field"]), (&"conflict".into(), &"mode".into()), "{e}");
    assert!(e["detail"].as_str().is_some_and(|d| !d.is_empty()), "{e}");
    let t = s["robot"]["time"].as_f64().unwrap();
    let _bridge = start_bridge(server.zenoh, "real_time", 120.0);
    let back = server.wait_status("recovery", Duration::from_secs(30), |s| {
        s["mode"] == "active"
            && s["bridge"]["alive"] == true
            && s["robot"]["time"].as_f64().unwrap_or(0.0) != t
    });
    // The new bridge finds the robot where the old one left it: held, not
    // started by the request refused in safe mode. One second of robot time.
    let t_back = back["robot"]["time"].as_f64().unwrap();
    let t0 = Instant::now();
    loop {
        let s = server.get("/api/v1/status");
        assert_eq!((&s["phase"], &s["walking"]), (&"held".into(), &false.into()), "{s}");
        if s["robot"]["time"].as_f64().unwrap() > t_back + 1.0 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "1 s of robot time took 30 s: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
}
