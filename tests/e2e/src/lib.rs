//! The end-to-end harness: `pointfoot serve` and `pointfoot bridge` as child
//! processes on loopback, a minimal HTTP/1.1 client and a Zenoh client of the
//! server's API. Every wait has a deadline; children die with their guards.
//!
//! The binary is the workspace's `pointfoot`, found next to the test
//! executable's directory (`target/<profile>/pointfoot`); build the
//! workspace first (`cargo build --workspace`, which `cargo nextest run
//! --workspace` does).

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use zenoh::Wait;

/// The `pointfoot` binary of this build.
pub fn bin() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    // target/<profile>/deps/<test> → target/<profile>/pointfoot
    let dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>");
    let bin = dir.join(format!("pointfoot{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: build the workspace first (cargo build --workspace)",
        bin.display()
    );
    bin
}

/// A loopback port nobody listens on (now).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A scratch directory for config files, unique per test process and tag.
pub fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pointfoot-e2e-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A child process killed when dropped.
#[derive(Debug)]
pub struct Proc(pub Child);

impl Proc {
    pub fn kill(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

fn spawn(args: &[&str]) -> Proc {
    let quiet = std::env::var_os("POINTFOOT_E2E_VERBOSE").is_none();
    let out = || if quiet { Stdio::null() } else { Stdio::inherit() };
    Proc(
        Command::new(bin())
            .args(args)
            .env_remove("POINTFOOT_API_TOKEN")
            .stdout(out())
            .stderr(out())
            .spawn()
            .expect("spawning pointfoot"),
    )
}

/// A running `pointfoot serve`: its process, HTTP port and Zenoh port.
#[derive(Debug)]
pub struct Server {
    pub proc: Proc,
    pub http: u16,
    pub zenoh: u16,
}

impl Server {
    /// `pointfoot serve` on free loopback ports, with extra arguments.
    pub fn start(extra: &[&str]) -> Server {
        Server::start_on(free_port(), free_port(), extra)
    }

    /// `pointfoot serve` on the given loopback ports (a restart on the same ones).
    pub fn start_on(http: u16, zenoh: u16, extra: &[&str]) -> Server {
        let bind = format!("127.0.0.1:{http}");
        let listen = format!("tcp/127.0.0.1:{zenoh}");
        let mut args = vec!["serve", "--http", &bind, "--zenoh-listen", &listen];
        args.extend_from_slice(extra);
        Server { proc: spawn(&args), http, zenoh }
    }

    /// `pointfoot serve --bridge external` with the given timing.
    pub fn external(timing: &str, extra: &[&str]) -> Server {
        Server::external_with(timing, "", extra)
    }

    /// The same, with more server config (TOML) appended.
    pub fn external_with(timing: &str, more_toml: &str, extra: &[&str]) -> Server {
        let dir = scratch(&format!("serve-{}", free_port()));
        let cfg = dir.join("server.toml");
        std::fs::write(
            &cfg,
            format!("[bridge]\nmode = \"external\"\ntiming = \"{timing}\"\n{more_toml}"),
        )
        .unwrap();
        let cfg = cfg.to_str().unwrap().to_owned();
        let mut args = vec!["--config", cfg.as_str()];
        args.extend_from_slice(extra);
        Server::start(&args)
    }

    pub fn http(
        &self,
        method: &str,
        path: &str,
        body: Option<&str>,
        token: Option<&str>,
    ) -> (u16, String) {
        http(self.http, method, path, body, token)
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }

    /// GET returning 200 and JSON.
    pub fn get(&self, path: &str) -> Value {
        let (code, body) = self.http("GET", path, None, None);
        assert_eq!(code, 200, "{path}: {body}");
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"))
    }

    /// Waits until `/api/v1/status` answers; returns how long it took.
    pub fn wait_ready(&self, within: Duration) -> Duration {
        let t0 = Instant::now();
        while t0.elapsed() < within {
            if let Ok((200, _)) = http(self.http, "GET", "/api/v1/status", None, None) {
                return t0.elapsed();
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("pointfoot serve did not answer /api/v1/status within {within:?}");
    }

    /// Polls the status until `cond` holds; returns that status.
    pub fn wait_status(
        &self,
        what: &str,
        within: Duration,
        cond: impl Fn(&Value) -> bool,
    ) -> Value {
        self.wait_on("/api/v1/status", what, within, cond)
    }

    /// Polls GET `path` until its JSON answer makes `cond` hold; returns it.
    pub fn wait_on(
        &self,
        path: &str,
        what: &str,
        within: Duration,
        cond: impl Fn(&Value) -> bool,
    ) -> Value {
        let t0 = Instant::now();
        let mut last = Value::Null;
        while t0.elapsed() < within {
            if let Ok((200, body)) = http(self.http, "GET", path, None, None) {
                last = serde_json::from_str(&body).unwrap();
                if cond(&last) {
                    return last;
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("waited {within:?} for {what}; last {path}: {last}");
    }

    /// A Zenoh client of this server's API.
    pub fn zenoh_client(&self) -> ZenohClient {
        ZenohClient::connect(self.zenoh, "hume")
    }
}

/// `pointfoot bridge` connected to a server's Zenoh port, for `seconds`.
pub fn start_bridge(zenoh_port: u16, timing: &str, seconds: f64) -> Proc {
    start_bridge_with(zenoh_port, timing, seconds, None, "")
}

/// The same, also listening on loopback port `listen` (for a client of the
/// bridge itself), with more bridge config (TOML tables) appended.
pub fn start_bridge_with(
    zenoh_port: u16,
    timing: &str,
    seconds: f64,
    listen: Option<u16>,
    more_toml: &str,
) -> Proc {
    start_bridge_of("hume", zenoh_port, timing, seconds, listen, more_toml)
}

/// The same, for the robot of Zenoh namespace `namespace`.
pub fn start_bridge_of(
    namespace: &str,
    zenoh_port: u16,
    timing: &str,
    seconds: f64,
    listen: Option<u16>,
    more_toml: &str,
) -> Proc {
    let dir = scratch(&format!("bridge-{zenoh_port}-{}", free_port()));
    let cfg = dir.join("bridge.toml");
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/robots/hume/hume.toml");
    let listen = listen.map(|p| format!("\"tcp/127.0.0.1:{p}\"")).unwrap_or_default();
    std::fs::write(
        &cfg,
        format!(
            "robot = \"{robot}\"\n{more_toml}\n[timing]\nmode = \"{timing}\"\n[network]\nnamespace = \"{namespace}\"\nlisten = [{listen}]\nconnect = [\"tcp/127.0.0.1:{zenoh_port}\"]\n"
        ),
    )
    .unwrap();
    spawn(&["bridge", "--config", cfg.to_str().unwrap(), "--run-for", &seconds.to_string()])
}

/// `pointfoot bridge --config FILE` for `seconds`.
pub fn start_bridge_file(config: &std::path::Path, seconds: f64) -> Proc {
    spawn(&["bridge", "--config", config.to_str().unwrap(), "--run-for", &seconds.to_string()])
}

/// An empty loop paced at 1 kHz on a thread of the test, counting the ticks
/// this machine fails to run on time (more than a period late), as
/// `server/examples/pacer.rs` does: the machine's own misses over a window,
/// beside which a control loop's are judged. It stops when dropped.
#[derive(Debug)]
pub struct Pacer {
    misses: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Pacer {
    pub fn start() -> Pacer {
        let (misses, stop) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicBool::new(false)));
        let (m, s) = (misses.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let period = Duration::from_millis(1);
            let mut next = Instant::now() + period;
            while !s.load(Ordering::Relaxed) {
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
                if Instant::now().saturating_duration_since(next) > period {
                    m.fetch_add(1, Ordering::Relaxed);
                }
                next += period;
                if Instant::now() > next + period * 10 {
                    next = Instant::now();
                }
            }
        });
        Pacer { misses, stop, thread: Some(thread) }
    }

    /// Ticks missed so far.
    pub fn misses(&self) -> u64 {
        self.misses.load(Ordering::Relaxed)
    }
}

impl Drop for Pacer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One sample of a Prometheus text exposition, by its full name with labels.
pub fn metric(metrics: &str, name: &str) -> f64 {
    metrics
        .lines()
        .find_map(|l| l.strip_prefix(name).and_then(|r| r.strip_prefix(' ')))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{name} is not in /metrics:\n{metrics}"))
}

/// A minimal HTTP/1.1 exchange on loopback: (status, body).
pub fn http(
    port: u16,
    method: &str,
    path: &str,
    body: Option<&str>,
    token: Option<&str>,
) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect(("127.0.0.1", port))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    let body = body.unwrap_or("");
    let auth = token.map(|t| format!("Authorization: Bearer {t}\r\n")).unwrap_or_default();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Type: application/json\r\n{auth}Content-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut out = Vec::new();
    s.read_to_end(&mut out)?;
    let out = String::from_utf8_lossy(&out).into_owned();
    let status = out.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = out.split_once("\r\n\r\n").map(|(_, b)| b.to_owned()).unwrap_or_default();
    Ok((status, body))
}

/// A Zenoh peer connected to the server's session (multicast off, loopback only).
#[derive(Debug)]
pub struct ZenohClient {
    pub session: zenoh::Session,
    pub ns: String,
}

impl ZenohClient {
    pub fn connect(port: u16, ns: &str) -> ZenohClient {
        let connect = [format!("tcp/127.0.0.1:{port}")];
        let spec = pointfoot_net::SessionSpec::peer(&[], &connect);
        let c = pointfoot_net::zenoh_config(&spec).expect("a loopback peer config");
        let session = zenoh::open(c).wait().expect("opening the client session");
        ZenohClient { session, ns: ns.to_owned() }
    }

    /// One query on `<ns>/ctl/server/<route>`: Ok(reply) or Err(error body with `status`).
    pub fn query(
        &self,
        route: &str,
        payload: Option<&str>,
        method: Option<&str>,
        token: Option<&str>,
    ) -> Result<Value, Value> {
        let key = match method {
            Some(m) => format!("{}/ctl/server/{route}?method={m}", self.ns),
            None => format!("{}/ctl/server/{route}", self.ns),
        };
        let mut get = self.session.get(&key).timeout(Duration::from_secs(5));
        if let Some(p) = payload {
            get = get.payload(p.to_owned());
        }
        if let Some(t) = token {
            get = get.attachment(format!("Bearer {t}"));
        }
        let replies = get.wait().unwrap();
        let Some(reply) = replies.recv_timeout(Duration::from_secs(6)).ok().flatten() else {
            return Err(json!({"status": 0, "error": "no reply", "detail": key}));
        };
        match reply.result() {
            Ok(sample) => {
                let bytes = sample.payload().to_bytes();
                Ok(serde_json::from_slice(&bytes).unwrap_or_else(|_| {
                    Value::String(String::from_utf8_lossy(&bytes).into_owned())
                }))
            }
            Err(e) => Err(serde_json::from_slice(&e.payload().to_bytes())
                .unwrap_or_else(|_| json!({"status": 0, "error": "unparsable error"}))),
        }
    }

    /// Waits until the API answers a status query (declarations propagate asynchronously).
    pub fn wait_api(&self, within: Duration) {
        let t0 = Instant::now();
        while self.query("status", None, None, None).is_err() {
            assert!(t0.elapsed() < within, "the Zenoh API did not answer within {within:?}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}
