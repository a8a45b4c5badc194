//! `pointfoot serve` as a user starts it: a separate process with the
//! embedded simulated bridge in real time, talked to over HTTP on loopback.
//! Bounded: every wait has a deadline and the server is killed at the end.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

struct Server(Child, u16);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn start(extra: &[&str]) -> Server {
    let port = free_port();
    let child = Command::new(env!("CARGO_BIN_EXE_pointfoot"))
        .args(["serve", "--http", &format!("127.0.0.1:{port}")])
        .args(extra)
        .env_remove("POINTFOOT_API_TOKEN")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    Server(child, port)
}

/// A minimal HTTP/1.1 exchange on loopback: (status, body).
fn http(
    port: u16,
    method: &str,
    path: &str,
    body: Option<&str>,
    token: Option<&str>,
) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect(("127.0.0.1", port))?;
    s.set_read_timeout(Some(Duration::from_secs(5)))?;
    let body = body.unwrap_or("");
    let auth = token.map(|t| format!("Authorization: Bearer {t}\r\n")).unwrap_or_default();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Type: application/json\r\n{auth}Content-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut out = String::new();
    s.read_to_string(&mut out)?;
    let status = out.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = out.split_once("\r\n\r\n").map(|(_, b)| b.to_owned()).unwrap_or_default();
    Ok((status, body))
}

fn json(port: u16, path: &str) -> Value {
    let (code, body) = http(port, "GET", path, None, None).unwrap();
    assert_eq!(code, 200, "{path}: {body}");
    serde_json::from_str(&body).unwrap()
}

fn wait_ready(server: &Server, within: Duration) -> Duration {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        if let Ok((200, _)) = http(server.1, "GET", "/api/v1/status", None, None) {
            return t0.elapsed();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("pointfoot serve did not answer /api/v1/status within {within:?}");
}

#[test]
fn the_default_server_rises_and_holds_in_the_harness() {
    let server = start(&[]);
    let ready = wait_ready(&server, Duration::from_secs(10));
    eprintln!("status answered {ready:?} after start");
    // Let it rise (2 s minimum-jerk profile) and hold.
    let t0 = Instant::now();
    let mut last = Value::Null;
    while t0.elapsed() < Duration::from_secs(4) {
        last = json(server.1, "/api/v1/status");
        assert_eq!(last["mode"], "active", "{last}");
        std::thread::sleep(Duration::from_millis(200));
    }
    let posture = [0.0, (-25f64).to_radians(), 55f64.to_radians()].repeat(2);
    let q: Vec<f64> = last["robot"]["joint_position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let err = q.iter().zip(&posture).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    // The SEAs and the 1 kHz joint loop track to a few hundredths of a radian.
    assert!(err < 0.05, "posture error {err} rad: {q:?}");
    assert!(last["robot"]["time"].as_f64().unwrap() > 3.0, "{last}");
    assert_eq!(last["bridge"]["kind"], "embedded");
    let metrics = http(server.1, "GET", "/metrics", None, None).unwrap().1;
    assert!(metrics.contains("pointfoot_ticks_total"), "{metrics}");
}

#[test]
fn swaps_and_auth_against_the_running_server() {
    let server = start(&["--api-token", "tok"]);
    wait_ready(&server, Duration::from_secs(10));
    let put = |path: &str, body: &str, token: Option<&str>| {
        http(server.1, "PUT", path, Some(body), token).unwrap()
    };
    assert_eq!(put("/api/v1/plugins/planner", r#"{"kind": "qp"}"#, None).0, 401);
    for k in 0..10 {
        let kind = ["qp", "newton", "bisection", "lipm"][k % 4];
        let (code, body) =
            put("/api/v1/plugins/planner", &format!("{{\"kind\": \"{kind}\"}}"), Some("tok"));
        assert_eq!(code, 200, "{body}");
    }
    for k in 0..4 {
        let kind = ["damping", "joint_impedance"][k % 2];
        let (code, body) =
            put("/api/v1/plugins/controller", &format!("{{\"kind\": \"{kind}\"}}"), Some("tok"));
        assert_eq!(code, 200, "{body}");
    }
    let status = json(server.1, "/api/v1/status");
    assert_eq!(status["mode"], "active", "{status}");
    let (code, body) = put("/api/v1/plugins/controller", r#"{"kind": "nope"}"#, Some("tok"));
    assert_eq!(code, 404, "{body}");
    let (code, _) =
        http(server.1, "POST", "/api/v1/estop", Some(r#"{"engaged": true}"#), Some("tok")).unwrap();
    assert_eq!(code, 200);
    assert_eq!(json(server.1, "/api/v1/estop")["engaged"], true);
}

/// A bridge as its own process, in lockstep.
fn start_bridge(zenoh_port: u16, seconds: f64) -> Child {
    let dir =
        std::env::temp_dir().join(format!("pointfoot-e2e-{}-{zenoh_port}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bridge.toml");
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml");
    std::fs::write(
        &cfg,
        format!(
            "robot = \"{robot}\"\n[timing]\nmode = \"lockstep\"\n[network]\nlisten = []\nconnect = [\"tcp/127.0.0.1:{zenoh_port}\"]\n"
        ),
    )
    .unwrap();
    Command::new(env!("CARGO_BIN_EXE_pointfoot"))
        .args(["bridge", "--config", cfg.to_str().unwrap(), "--run-for", &seconds.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_status(port: u16, what: &str, within: Duration, cond: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    let mut last = Value::Null;
    while t0.elapsed() < within {
        if let Ok((200, body)) = http(port, "GET", "/api/v1/status", None, None) {
            last = serde_json::from_str(&body).unwrap();
            if cond(&last) {
                return last;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("waited {within:?} for {what}; last status {last}");
}

#[test]
fn an_external_bridge_over_zenoh_drives_the_loop_and_its_loss_means_safe_mode() {
    let zport = free_port();
    let dir =
        std::env::temp_dir().join(format!("pointfoot-e2e-serve-{}-{zport}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("server.toml");
    std::fs::write(
        &cfg,
        format!("[bridge]\nmode = \"external\"\ntiming = \"lockstep\"\n[zenoh]\nlisten = [\"tcp/127.0.0.1:{zport}\"]\n"),
    )
    .unwrap();
    let server = start(&["--config", cfg.to_str().unwrap()]);
    wait_ready(&server, Duration::from_secs(10));
    let mut bridge = start_bridge(zport, 60.0);
    let s = wait_status(server.1, "the bridge's samples", Duration::from_secs(30), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 0.3
    });
    assert_eq!(s["bridge"]["kind"], "external");
    assert_eq!(s["bridge"]["alive"], true, "{s}");
    // Kill the bridge: the loop goes to safe mode.
    let _ = bridge.kill();
    let _ = bridge.wait();
    let s = wait_status(server.1, "safe mode", Duration::from_secs(10), |s| s["mode"] == "safe");
    assert!(s["safe_entries"].as_u64().unwrap() >= 1, "{s}");
    // A new bridge: the loop resumes from the measured state.
    let mut bridge = start_bridge(zport, 60.0);
    let t = s["robot"]["time"].as_f64().unwrap();
    wait_status(server.1, "recovery", Duration::from_secs(30), |s| {
        s["mode"] == "active"
            && s["bridge"]["alive"] == true
            && s["robot"]["time"].as_f64().unwrap_or(0.0) != t
    });
    let _ = bridge.kill();
    let _ = bridge.wait();
}
