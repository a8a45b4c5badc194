//! Zenoh payload fuzzing while the robot walks: random and mutated payloads
//! (truncated, wrong version, wrong sizes, out-of-range numbers, wrong
//! types, unknown fields, random bytes, huge) on every key the server and
//! the bridge subscribe to. Each is dropped and counted, the loop never
//! enters safe mode (valid samples keep arriving between the bad ones),
//! and the robot keeps walking.
//!
//! `POINTFOOT_FUZZ_PER_KEY` sets the payloads per key (default 1500; the
//! documented run in `docs/reliability.md` uses 10 000).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pointfoot_e2e::{Server, free_port, metric as sample, start_bridge_with};
use serde_json::{Value, json};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

/// splitmix64: a seeded generator without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A copy of `v` with one value somewhere inside replaced by `f(old)`.
fn replace_one(v: &Value, rng: &mut Rng, f: &dyn Fn(&Value) -> Option<Value>) -> Value {
    // Every path to a leaf or array, in a fixed order.
    fn paths(v: &Value, at: Vec<Value>, out: &mut Vec<Vec<Value>>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let mut p = at.clone();
                    p.push(Value::String(k.clone()));
                    paths(x, p, out);
                }
            }
            Value::Array(a) => {
                out.push(at.clone());
                for (i, x) in a.iter().enumerate() {
                    let mut p = at.clone();
                    p.push(json!(i));
                    paths(x, p, out);
                }
            }
            _ => out.push(at),
        }
    }
    let mut all = Vec::new();
    paths(v, Vec::new(), &mut all);
    let mut out = v.clone();
    for _ in 0..all.len() {
        let path = &all[rng.below(all.len())];
        let mut node = &mut out;
        for p in path {
            node = match p {
                Value::String(k) => &mut node[k.as_str()],
                Value::Number(i) => &mut node[i.as_u64().unwrap() as usize],
                _ => unreachable!(),
            };
        }
        if let Some(new) = f(node) {
            *node = new;
            return out;
        }
    }
    out
}

/// One payload that a receiver must refuse, made from a valid `template`.
/// `sized` lists the template's arrays whose length the receiver checks.
fn bad_payload(template: &Value, sized: &[&str], rng: &mut Rng) -> Vec<u8> {
    let text = template.to_string();
    let payload = mutate(template, &text, sized, rng);
    // A mutation that found nothing to change falls back to truncation.
    if serde_json::from_slice::<Value>(&payload).is_ok_and(|v| &v == template) {
        return text.as_bytes()[..rng.below(text.len())].to_vec();
    }
    payload
}

fn mutate(template: &Value, text: &str, sized: &[&str], rng: &mut Rng) -> Vec<u8> {
    // One in 64 is huge, the rest pick a kind evenly.
    let kind = if rng.below(64) == 0 { 7 } else { rng.below(7) };
    match kind {
        // Truncated: a proper prefix of an object is never valid JSON.
        0 => text.as_bytes()[..rng.below(text.len())].to_vec(),
        // Another wire version.
        1 => {
            let mut v = template.clone();
            let bad =
                [json!(0), json!(2), json!(-1), json!(4_294_967_296u64), json!("1"), json!(null)];
            v["version"] = bad[rng.below(bad.len())].clone();
            v.to_string().into_bytes()
        }
        // An array of the wrong length.
        2 if !sized.is_empty() => {
            let mut v = template.clone();
            let a = v[sized[rng.below(sized.len())]].as_array_mut().unwrap();
            if rng.below(2) == 0 || a.is_empty() {
                a.push(json!(0.0));
            } else {
                a.pop();
            }
            v.to_string().into_bytes()
        }
        // A number out of f64's range (no JSON for NaN: 1e999 is the non-finite one can send).
        3 => replace_one(template, rng, &|x| x.is_f64().then(|| json!("1e999")))
            .to_string()
            .replace("\"1e999\"", "1e999")
            .into_bytes(),
        // A value of the wrong type.
        4 => replace_one(template, rng, &|x| {
            Some(if x.is_string() { json!({"nested": [1, 2]}) } else { json!("text") })
        })
        .to_string()
        .into_bytes(),
        // An unknown field where none is allowed, or a missing required one.
        5 => {
            let mut v = template.clone();
            let m = v.as_object_mut().unwrap();
            if sized.is_empty() || rng.below(2) == 0 {
                m.insert("surprise".into(), json!(1));
            } else {
                m.remove(sized[rng.below(sized.len())]);
            }
            v.to_string().into_bytes()
        }
        // Random bytes.
        6 => (0..rng.below(2048)).map(|_| rng.next() as u8).collect(),
        // Huge: nesting past the parser's depth limit, or a 256 kB string.
        _ => {
            if rng.below(2) == 0 {
                "[".repeat(64 * 1024).into_bytes()
            } else {
                format!("{{\"version\":1,\"x\":\"{}\"", "a".repeat(256 * 1024)).into_bytes()
            }
        }
    }
}

/// The first sample published on `key` (a template for the mutations).
fn first_sample(session: &zenoh::Session, key: &str) -> Value {
    let got: Arc<Mutex<Option<Value>>> = Arc::default();
    let g = got.clone();
    let _sub = session
        .declare_subscriber(key)
        .callback(move |s| {
            let mut g = g.lock().unwrap();
            if g.is_none() {
                *g = serde_json::from_slice(&s.payload().to_bytes()).ok();
            }
        })
        .wait()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(v) = got.lock().unwrap().clone() {
            return v;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "nothing on {key}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn malformed_zenoh_payloads_are_dropped_and_counted_while_the_robot_walks() {
    let per_key: usize =
        std::env::var("POINTFOOT_FUZZ_PER_KEY").ok().and_then(|v| v.parse().ok()).unwrap_or(1500);
    // A 50 ms stale timeout: the machine's own stalls are not what this tests
    // (docs/reliability.md); a bad sample among good ones must not count at all.
    let server = Server::external_with("real_time", "[control]\nstale_timeout = 0.05\n", &[]);
    server.wait_ready(Duration::from_secs(10));
    let bport = free_port();
    let _bridge = start_bridge_with(server.zenoh, "real_time", 600.0, Some(bport), "");
    // One peer connected to both: its puts reach the server's and the bridge's subscribers.
    let connect = [format!("tcp/127.0.0.1:{}", server.zenoh), format!("tcp/127.0.0.1:{bport}")];
    let spec = pointfoot_net::SessionSpec::peer(&[], &connect);
    let session = zenoh::open(pointfoot_net::zenoh_config(&spec).unwrap()).wait().unwrap();
    let state = first_sample(&session, "hume/data/hw/state");
    let command = first_sample(&session, "hume/data/hw/command");
    server.wait_status("the posture", Duration::from_secs(60), |s| {
        s["mode"] == "active" && s["phase"] == "held" && s["robot"]["time"].as_f64().unwrap() > 2.5
    });
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 200, "{text}");
    let before = server.wait_status("5 steps", Duration::from_secs(60), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 5 || s["fall"].is_object()
    });
    assert!(before["fall"].is_null(), "{before}");
    std::thread::sleep(Duration::from_millis(1200));
    let m0 = server.http("GET", "/metrics", None, None).1;

    let arrays = [
        "joint_position",
        "joint_velocity",
        "motor_position",
        "motor_velocity",
        "spring_torque",
        "motor_torque",
    ];
    let keys: [(&str, Value, &[&str]); 7] = [
        ("hume/data/hw/state", state, &arrays),
        ("hume/data/hw/command", command, &["joints"]),
        ("hume/ctl/hw/estop", json!({"version": 1, "engaged": false}), &[]),
        ("hume/ctl/sim/harness", json!({"version": 1, "action": "freeze"}), &[]),
        (
            "hume/ctl/sim/disturbance",
            json!({"version": 1, "disturbance":
            {"kind": "friction_scale", "scale": 1.0}}),
            &[],
        ),
        ("hume/ctl/server/goal", json!({"point": [0.0, 0.0]}), &[]),
        ("hume/ctl/server/mode", json!({"mode": "start"}), &[]),
    ];
    let mut rng = Rng(0x5eed);
    let t0 = Instant::now();
    let publishers: Vec<_> = keys
        .iter()
        .map(|(k, _, _)| {
            session
                .declare_publisher(k.to_string())
                .congestion_control(CongestionControl::Block)
                .wait()
                .unwrap()
        })
        .collect();
    let mut sent = [0usize; 7];
    for n in 0..per_key * keys.len() {
        let i = n % keys.len();
        let (_, template, sized) = &keys[i];
        let mut payload = bad_payload(template, sized, &mut rng);
        if i >= 5 && payload.len() > 1 && serde_json::from_slice::<Value>(&payload).is_ok() {
            // The API's bodies: a version field means nothing there, so keep only
            // what no route accepts (truncated JSON).
            payload.truncate(payload.len() - 1);
        }
        publishers[i].put(payload).wait().unwrap();
        sent[i] += 1;
        // About 2000 payloads a second: a burst, not a flood of the loopback.
        if n % 20 == 19 {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let fuzz_s = t0.elapsed().as_secs_f64();
    // Until every count has caught up (the bridge reports once a second).
    let total = |m: &str| {
        [
            r#"pointfoot_link_states_rejected_total{reason="malformed"}"#,
            r#"pointfoot_link_states_rejected_total{reason="stale"}"#,
            r#"pointfoot_bridge_commands_total{outcome="malformed"}"#,
            "pointfoot_bridge_control_rejected_total",
            "pointfoot_zenoh_rejected_total",
        ]
        .iter()
        .map(|n| sample(m, n) - sample(&m0, n))
        .sum::<f64>()
    };
    let mut m1 = String::new();
    let waited = Instant::now();
    while waited.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(1100));
        m1 = server.http("GET", "/metrics", None, None).1;
        if total(&m1) >= sent.iter().sum::<usize>() as f64 {
            break;
        }
    }
    let after = server.get("/api/v1/status");
    let delta = |name: &str| sample(&m1, name) - sample(&m0, name);
    let states = delta(r#"pointfoot_link_states_rejected_total{reason="malformed"}"#)
        + delta(r#"pointfoot_link_states_rejected_total{reason="stale"}"#);
    assert_eq!(states, sent[0] as f64, "every bad state is refused and counted");
    let commands = delta(r#"pointfoot_bridge_commands_total{outcome="malformed"}"#);
    assert_eq!(commands, sent[1] as f64, "every bad command is refused and counted");
    let control = delta("pointfoot_bridge_control_rejected_total");
    assert_eq!(control, (sent[2] + sent[3] + sent[4]) as f64, "every bad control message");
    let api = delta("pointfoot_zenoh_rejected_total");
    assert_eq!(api, (sent[5] + sent[6]) as f64, "every bad API request is refused and counted");
    assert!(after["fall"].is_null(), "the robot fell: {after}");
    assert_eq!(after["walking"], true, "{after}");
    assert_eq!(after["safe_entries"], before["safe_entries"], "no safe mode: {after}");
    assert_eq!(after["estop"], false);
    let misses = after["ticks"]["deadline_misses"].as_u64().unwrap()
        - before["ticks"]["deadline_misses"].as_u64().unwrap();
    eprintln!(
        "{} payloads in {fuzz_s:.1} s ({per_key} per key); deadline misses {misses}; steps {} → {}",
        sent.iter().sum::<usize>(),
        before["steps"],
        after["steps"]
    );
}
