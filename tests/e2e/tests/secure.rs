//! The secure Zenoh layout (`deploy/zenoh/secure`: mutual TLS, access control
//! by certificate name) against a walking robot. A router opened from the
//! shipped `router.json5`, `pointfoot serve` and `pointfoot bridge` as its
//! clients from the shipped `server.json5` and `bridge.json5`, certificates
//! made at test time by the shipped `make-certs.sh`; the server's API needs
//! its bearer token for changes. The robot walks in lockstep over the router
//! while:
//! - a session without a certificate, with one from another CA, or over
//!   plain TCP cannot connect at all;
//! - a certified client cannot publish the robot's commands or states (its
//!   forged samples reach nobody, the walk goes on);
//! - without the API token it cannot set a goal or the mode; with it, it can;
//! - it can engage the e-stop, which every certified client may.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pointfoot_e2e::{Proc, Server, ZenohClient, bin, free_port, scratch};
use serde_json::Value;
use zenoh::Wait;

const TOKEN: &str = "e2e-secure-token";

fn secure_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/zenoh/secure")
}

/// A shipped JSON5 file with its certificate directory and port replaced.
fn layout_file(name: &str, certs: &Path, port: u16, out: &Path) -> PathBuf {
    let text = std::fs::read_to_string(secure_dir().join(name)).unwrap();
    assert!(text.contains("/etc/pointfoot/certs/"), "{name}: the fixture changed");
    assert!(text.contains("tls/127.0.0.1:7447"), "{name}: the fixture changed");
    let text = text
        .replace("/etc/pointfoot/certs/", &format!("{}/", certs.display()))
        .replace("tls/127.0.0.1:7447", &format!("tls/127.0.0.1:{port}"));
    let path = out.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn make_certs(dir: &Path) {
    let out = Command::new("bash")
        .arg(secure_dir().join("make-certs.sh"))
        .arg(dir)
        .output()
        .expect("running deploy/zenoh/secure/make-certs.sh (needs bash and openssl)");
    assert!(
        out.status.success(),
        "make-certs.sh failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A session from a JSON5 file through the project's one config builder,
/// giving up after `timeout` when it cannot connect.
fn open(file: &Path, mode: &str, timeout: Option<Duration>) -> zenoh::Result<zenoh::Session> {
    let spec = pointfoot_net::SessionSpec {
        mode,
        listen: &[],
        connect: &[],
        file: Some(file),
        connect_timeout: timeout,
    };
    zenoh::open(pointfoot_net::zenoh_config(&spec).unwrap()).wait()
}

/// Payloads seen on `key` by `session`.
fn collect(
    session: &zenoh::Session,
    key: &str,
) -> (zenoh::pubsub::Subscriber<()>, Arc<Mutex<Vec<Vec<u8>>>>) {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let sink = seen.clone();
    let sub = session
        .declare_subscriber(key)
        .callback(move |s| sink.lock().unwrap().push(s.payload().to_bytes().into_owned()))
        .wait()
        .unwrap();
    (sub, seen)
}

fn steps(s: &Value) -> u64 {
    s["steps"].as_u64().unwrap_or(0)
}

#[test]
fn the_secure_layout_lets_only_the_right_parties_drive_a_walking_robot() {
    let dir = scratch("secure");
    let certs = dir.join("certs");
    let rogue = dir.join("rogue");
    make_certs(&certs);
    make_certs(&rogue); // another CA, with the same names
    let port = free_port();

    let router_file = layout_file("router.json5", &certs, port, &dir);
    let _router = open(&router_file, "router", None).expect("opening the router");

    // The server: an external lockstep bridge, its session a client of the
    // router (no listener of its own to bypass the router through), its API
    // guarded by a token.
    let server_file = layout_file("server.json5", &certs, port, &dir);
    let cfg = dir.join("server.toml");
    std::fs::write(
        &cfg,
        format!(
            "[bridge]\nmode = \"external\"\ntiming = \"lockstep\"\n[http]\napi_token = \"{TOKEN}\"\n[zenoh]\nconfig = \"{}\"\nlisten = []\n",
            server_file.display()
        ),
    )
    .unwrap();
    let http = free_port();
    let bind = format!("127.0.0.1:{http}");
    let quiet = std::env::var_os("POINTFOOT_E2E_VERBOSE").is_none();
    let out = || if quiet { Stdio::null() } else { Stdio::inherit() };
    let server = Server {
        proc: Proc(
            Command::new(bin())
                .args(["serve", "--config", cfg.to_str().unwrap(), "--http", &bind])
                .env_remove("POINTFOOT_API_TOKEN")
                .stdout(out())
                .stderr(out())
                .spawn()
                .unwrap(),
        ),
        http,
        zenoh: 0,
    };
    server.wait_ready(Duration::from_secs(20));

    let bridge_file = layout_file("bridge.json5", &certs, port, &dir);
    let robot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/robots/hume/hume.toml");
    let bridge_cfg = dir.join("bridge.toml");
    std::fs::write(
        &bridge_cfg,
        format!(
            "robot = \"{}\"\n[timing]\nmode = \"lockstep\"\n[network]\nzenoh_config = \"{}\"\n",
            robot.display(),
            bridge_file.display()
        ),
    )
    .unwrap();
    let _bridge = Proc(
        Command::new(bin())
            .args(["bridge", "--config", bridge_cfg.to_str().unwrap(), "--run-for", "600"])
            .stdout(out())
            .stderr(out())
            .spawn()
            .unwrap(),
    );

    // A certified API client, and a second one that watches the robot's links.
    let client_file = layout_file("client.json5", &certs, port, &dir);
    let client = ZenohClient {
        session: open(&client_file, "client", Some(Duration::from_secs(10))).unwrap(),
        ns: "hume".into(),
    };
    let watcher = open(&client_file, "client", Some(Duration::from_secs(10))).unwrap();
    client.wait_api(Duration::from_secs(30));

    // Without the token a certified client reads but changes nothing.
    let goal = r#"{"point": [0.1, 0.0]}"#;
    let refused = client.query("goal", Some(goal), None, None).unwrap_err();
    assert_eq!(refused["status"], 401, "{refused}");
    let refused = client.query("mode", Some(r#"{"mode": "start"}"#), None, None).unwrap_err();
    assert_eq!(refused["status"], 401, "{refused}");
    assert!(client.query("status", None, None, None).is_ok());

    // With it, it starts the walk through the router.
    server.wait_status("the posture", Duration::from_secs(120), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 2.5
    });
    client.query("mode", Some(r#"{"mode": "start"}"#), None, Some(TOKEN)).unwrap();
    let walking = server.wait_status("10 steps", Duration::from_secs(300), |s| {
        steps(s) >= 10 || s["fall"].is_object()
    });
    assert!(walking["fall"].is_null(), "the robot fell: {walking}");
    let set = client.query("goal", Some(goal), None, Some(TOKEN)).unwrap();
    assert_eq!(set["point"][0], 0.1, "{set}");

    // Forged commands and states from the certified client reach nobody;
    // the real ones keep flowing to the watcher.
    let (_c, commands) = collect(&watcher, "hume/data/hw/command");
    let (_s, states) = collect(&watcher, "hume/data/hw/state");
    std::thread::sleep(Duration::from_millis(500));
    let forged = b"forged by a client".to_vec();
    for _ in 0..50 {
        client.session.put("hume/data/hw/command", forged.clone()).wait().unwrap();
        client.session.put("hume/data/hw/state", forged.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    for (what, seen) in [("command", &commands), ("state", &states)] {
        let seen = seen.lock().unwrap();
        assert!(!seen.is_empty(), "the watcher saw no real hw/{what}: the check would be empty");
        assert!(!seen.contains(&forged), "a client's forged hw/{what} got through the router");
    }
    let after = server.wait_status("5 more steps", Duration::from_secs(300), |s| {
        steps(s) >= steps(&walking) + 5 || s["fall"].is_object()
    });
    assert!(after["fall"].is_null(), "the robot fell: {after}");
    assert_eq!(after["goal"]["point"][0], 0.1, "{after}");

    // No certificate, another CA's, or plain TCP: no session at all.
    let text = std::fs::read_to_string(&client_file).unwrap();
    let bare: String = text
        .lines()
        .filter(|l| !l.contains("connect_certificate") && !l.contains("connect_private_key"))
        .map(|l| format!("{l}\n"))
        .collect();
    let rogue_text = text
        .replace(&format!("{}/client.", certs.display()), &format!("{}/client.", rogue.display()));
    assert_ne!(rogue_text, text);
    let tcp = text.replace(&format!("tls/127.0.0.1:{port}"), &format!("tcp/127.0.0.1:{port}"));
    for (what, body) in [("no certificate", bare), ("another CA", rogue_text), ("plain TCP", tcp)] {
        let path = dir.join(format!("{}.json5", what.replace(' ', "-")));
        std::fs::write(&path, body).unwrap();
        let t0 = Instant::now();
        let s = open(&path, "client", Some(Duration::from_secs(3)));
        assert!(s.is_err(), "{what}: the router let a session in");
        assert!(t0.elapsed() < Duration::from_secs(30), "{what}: open took {:?}", t0.elapsed());
    }

    // The e-stop: any certified client may engage it, straight to the
    // bridge, whose states then say it damps.
    let (_e, states) = collect(&watcher, "hume/data/hw/state");
    client.session.put("hume/ctl/hw/estop", r#"{"engaged": true}"#).wait().unwrap();
    let t0 = Instant::now();
    let damping = |seen: &Mutex<Vec<Vec<u8>>>| {
        seen.lock()
            .unwrap()
            .iter()
            .any(|p| serde_json::from_slice::<Value>(p).is_ok_and(|s| s["mode"] == "damping_estop"))
    };
    while !damping(&states) {
        assert!(t0.elapsed() < Duration::from_secs(30), "the bridge never reported its e-stop");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
