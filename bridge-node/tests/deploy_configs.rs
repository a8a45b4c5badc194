//! The Zenoh configs under `deploy/` (see `deploy/README.md`):
//!
//! - every `deploy/**/*.json5` parses as a zenoh 1.10 config, has multicast
//!   scouting and gossip off and names only loopback or unix-socket
//!   endpoints; so do the bridge TOML configs' `[network]` sections and the
//!   server's `[zenoh] listen`;
//! - the single-machine files are the built-in defaults written out;
//! - the two-machine layout works: router, server and bridge sessions opened
//!   from those files exchange hw/state and hw/command through the router,
//!   and `pointfoot bridge`'s own session (from `two-machine/bridge.toml`)
//!   reaches the server through it too;
//! - the access-control example works, with user/password authentication
//!   and with mutual TLS (certificates made by `make-certs.sh` at test time):
//!   only the bridge's hw/state and the server's hw/command get through.
//!
//! Every session is on 127.0.0.1 (ports picked free at run time and put in
//! with `insert_json5`); every wait is bounded; puts are at most one per
//! 50 ms for at most a few seconds.

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::BridgeConfig;
use pointfoot_bridge::keys::Keys;
use pointfoot_bridge::wire::HardwareState;
use pointfoot_bridge_node::{BridgeNode, zenoh_config};
use serde_json::{Value, json};
use zenoh::{Config, Session, Wait};

/// How long a sample that should arrive may take (puts are repeated meanwhile).
const DELIVER: Duration = Duration::from_secs(5);
/// How long a refused sample is watched for.
const REFUSED: Duration = Duration::from_millis(500);

fn deploy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy")
}

fn zenoh_dir() -> PathBuf {
    deploy().join("zenoh")
}

fn files_with_ext(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files_with_ext(&path, ext, out);
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
}

fn load(rel: &str) -> Config {
    let path = zenoh_dir().join(rel);
    Config::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn get(c: &Config, key: &str) -> Value {
    serde_json::from_str(&c.get_json(key).unwrap_or_else(|e| panic!("{key}: {e}"))).unwrap()
}

fn set(c: &mut Config, key: &str, value: Value) {
    c.insert_json5(key, &value.to_string()).unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
}

/// Every string in a JSON value (endpoint lists may be plain, per mode, or grouped).
fn strings(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        Value::Object(o) => o.values().for_each(|x| strings(x, out)),
        _ => {}
    }
}

/// An endpoint is acceptable if it is tcp or tls on 127.0.0.0/8, or a unix socket.
fn check_endpoint(what: &str, endpoint: &str) {
    let (proto, rest) = endpoint.split_once('/').unwrap_or_else(|| panic!("{what}: {endpoint}"));
    let address = rest.split(['?', '#']).next().unwrap();
    match proto {
        "tcp" | "tls" => {
            let addr: SocketAddr = address
                .parse()
                .unwrap_or_else(|e| panic!("{what}: {endpoint} is not IP:PORT ({e})"));
            assert!(
                matches!(addr, SocketAddr::V4(a) if a.ip().is_loopback()),
                "{what}: {endpoint} is not on 127.0.0.0/8"
            );
        }
        "unixsock-stream" => assert!(!address.is_empty(), "{what}: {endpoint}"),
        _ => panic!("{what}: {endpoint}: only tcp/, tls/ on loopback and unixsock-stream/"),
    }
}

fn check_loopback_only(what: &str, c: &Config) {
    assert_eq!(get(c, "scouting/multicast/enabled"), json!(false), "{what}: multicast scouting");
    assert_eq!(get(c, "scouting/gossip/enabled"), json!(false), "{what}: gossip");
    for key in ["listen/endpoints", "connect/endpoints"] {
        let mut eps = Vec::new();
        strings(&get(c, key), &mut eps);
        for e in &eps {
            check_endpoint(&format!("{what} {key}"), e);
        }
    }
}

#[test]
fn every_deploy_config_parses_and_stays_on_loopback() {
    let mut json5 = Vec::new();
    files_with_ext(&deploy(), "json5", &mut json5);
    json5.sort();
    // single-machine 2, two-machine 3, secure 4, secure/usrpwd 4.
    assert!(json5.len() >= 13, "only {} JSON5 files under deploy/: {json5:?}", json5.len());
    for path in &json5 {
        let what = path.strip_prefix(deploy()).unwrap().display().to_string();
        let c = Config::from_file(path).unwrap_or_else(|e| panic!("{what}: {e}"));
        check_loopback_only(&what, &c);
        let mode = get(&c, "mode");
        assert!(
            mode == json!("peer") || mode == json!("client") || mode == json!("router"),
            "{what}: mode {mode}"
        );
    }
    // The bridge's own configs: `pointfoot bridge` builds its session from `[network]`.
    let mut tomls = vec![deploy().join("bridge.toml")];
    files_with_ext(&zenoh_dir(), "toml", &mut tomls);
    // (The fleet layout's server configs are the server's: its own tests load them.)
    tomls.retain(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains("bridge")));
    assert!(tomls.len() >= 4, "{tomls:?}");
    for path in &tomls {
        let what = path.strip_prefix(deploy()).unwrap().display().to_string();
        let cfg = BridgeConfig::from_file(path).unwrap_or_else(|e| panic!("{what}: {e}"));
        check_loopback_only(&what, &zenoh_config(&cfg.network).unwrap());
    }
    // The server's default listen endpoints.
    let server: toml::Value =
        toml::from_str(&std::fs::read_to_string(deploy().join("server.toml")).unwrap()).unwrap();
    for e in server["zenoh"]["listen"].as_array().unwrap() {
        check_endpoint("server.toml zenoh.listen", e.as_str().unwrap());
    }
}

const SESSION_KEYS: [&str; 7] = [
    "mode",
    "listen/endpoints",
    "connect/endpoints",
    "connect/timeout_ms",
    "connect/exit_on_failure",
    "scouting/multicast/enabled",
    "scouting/gossip/enabled",
];

fn assert_same_session(what: &str, file: &Config, built: &Config) {
    for key in SESSION_KEYS {
        assert_eq!(get(file, key), get(built, key), "{what}: {key}");
    }
}

#[test]
fn json5_files_match_what_the_binaries_build() {
    // The bridge: what `zenoh_config` makes of the TOML `[network]` sections.
    for (json5, toml) in [
        ("single-machine/bridge.json5", deploy().join("bridge.toml")),
        ("two-machine/bridge.json5", zenoh_dir().join("two-machine/bridge.toml")),
    ] {
        let cfg = BridgeConfig::from_file(&toml).unwrap();
        assert_same_session(json5, &load(json5), &zenoh_config(&cfg.network).unwrap());
    }
    let defaults = zenoh_config(&BridgeConfig::default().network).unwrap();
    assert_same_session(
        "single-machine/bridge.json5",
        &load("single-machine/bridge.json5"),
        &defaults,
    );
    // The server: a peer listening on `[zenoh] listen` of deploy/server.toml, connecting nowhere.
    let server: toml::Value =
        toml::from_str(&std::fs::read_to_string(deploy().join("server.toml")).unwrap()).unwrap();
    let listen = serde_json::to_value(server["zenoh"]["listen"].clone()).unwrap();
    assert_eq!(listen, json!(["tcp/127.0.0.1:7447"]));
    let s = load("single-machine/server.json5");
    assert_eq!(get(&s, "mode"), json!("peer"));
    assert_eq!(get(&s, "listen/endpoints"), listen);
    assert_eq!(get(&s, "connect/endpoints"), json!([]));
    // Single machine: the bridge connects where the server listens.
    assert_eq!(get(&load("single-machine/bridge.json5"), "connect/endpoints"), listen);
    // Every layout's clients connect where its router listens.
    for dir in ["two-machine", "secure", "secure/usrpwd"] {
        let router = get(&load(&format!("{dir}/router.json5")), "listen/endpoints");
        for who in ["server", "bridge"] {
            let c = load(&format!("{dir}/{who}.json5"));
            assert_eq!(get(&c, "connect/endpoints"), router, "{dir}/{who}.json5");
            assert_eq!(get(&c, "mode"), json!("client"), "{dir}/{who}.json5");
        }
    }
}

/// A free TCP port on 127.0.0.1 (released again for the router to bind).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Replaces the port of every endpoint in `key` (keeping protocol and address).
fn with_port(c: &mut Config, key: &str, port: u16) {
    let mut eps = Vec::new();
    strings(&get(c, key), &mut eps);
    assert_eq!(eps.len(), 1, "{key}: {eps:?}");
    let (head, _) = eps[0].rsplit_once(':').unwrap();
    set(c, key, json!([format!("{head}:{port}")]));
}

fn router(rel: &str, port: u16) -> Config {
    let mut c = load(rel);
    with_port(&mut c, "listen/endpoints", port);
    c
}

/// A client config from a file, on `port`; connecting is bounded in tests
/// (the files wait for the router forever).
fn client(rel: &str, port: u16) -> Config {
    let mut c = load(rel);
    with_port(&mut c, "connect/endpoints", port);
    set(&mut c, "connect/timeout_ms", json!(5000));
    set(&mut c, "connect/exit_on_failure", json!(true));
    c
}

fn open(what: &str, c: Config) -> Session {
    zenoh::open(c).wait().unwrap_or_else(|e| panic!("opening {what}: {e}"))
}

/// Payloads arriving on `key` at `session`.
fn listen(session: &Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Receiver<Vec<u8>>) {
    let (tx, rx) = mpsc::channel();
    let sub = session
        .declare_subscriber(key.to_owned())
        .callback(move |s| {
            let _ = tx.send(s.payload().to_bytes().into_owned());
        })
        .wait()
        .unwrap();
    (sub, rx)
}

/// Puts `payload` on `key` every 50 ms until it arrives on `rx` or `within` ends.
fn delivered(
    from: &Session,
    key: &str,
    payload: &str,
    rx: &Receiver<Vec<u8>>,
    within: Duration,
) -> bool {
    let end = Instant::now() + within;
    while Instant::now() < end {
        from.put(key, payload).wait().unwrap();
        let step = Instant::now() + Duration::from_millis(50);
        while let Some(left) = step.checked_duration_since(Instant::now()) {
            match rx.recv_timeout(left) {
                Ok(p) if p == payload.as_bytes() => return true,
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    false
}

#[test]
fn two_machine_layout_routes_state_and_commands_through_the_router() {
    let port = free_port();
    let _router = open("two-machine router", router("two-machine/router.json5", port));
    let server = open("two-machine server", client("two-machine/server.json5", port));
    let bridge = open("two-machine bridge", client("two-machine/bridge.json5", port));
    let keys = Keys::new("hume");
    let (_s, state) = listen(&server, &keys.state);
    let (_c, command) = listen(&bridge, &keys.command);
    assert!(
        delivered(&bridge, &keys.state, "state from the bridge", &state, DELIVER),
        "the bridge's hw/state never reached the server through the router"
    );
    assert!(
        delivered(&server, &keys.command, "command from the server", &command, DELIVER),
        "the server's hw/command never reached the bridge through the router"
    );

    // `pointfoot bridge --config two-machine/bridge.toml`: the simulated
    // bridge's own session, through the same router.
    let mut cfg = BridgeConfig::from_file(zenoh_dir().join("two-machine/bridge.toml")).unwrap();
    cfg.network.connect = vec![format!("tcp/127.0.0.1:{port}")];
    let node = BridgeNode::start(Bridge::from_config(&cfg).unwrap(), &cfg, "hume").unwrap();
    let end = Instant::now() + Duration::from_secs(15);
    let got = loop {
        let left = end.checked_duration_since(Instant::now()).unwrap_or_default();
        match state.recv_timeout(left) {
            Ok(p) => {
                if let Ok(s) = serde_json::from_slice::<HardwareState>(&p) {
                    break Some(s);
                }
            }
            Err(_) => break None,
        }
    };
    node.stop().unwrap();
    assert!(got.is_some(), "no HardwareState from `pointfoot bridge`'s session within 15 s");
}

/// The access-control checks, through a running router, on sessions made by
/// `cfg(name)` for the `server`, `bridge` and `client` identities.
fn check_acl(layout: &str, cfg: &dyn Fn(&str) -> Config) {
    let server = open(&format!("{layout} server"), cfg("server"));
    let bridge = open(&format!("{layout} bridge"), cfg("bridge"));
    let other = open(&format!("{layout} client"), cfg("client"));
    let keys = Keys::new("hume");

    let (_s, state) = listen(&server, &keys.state);
    assert!(
        delivered(&bridge, &keys.state, "bridge state", &state, DELIVER),
        "{layout}: the bridge's hw/state was not delivered"
    );
    assert!(
        !delivered(&other, &keys.state, "forged state", &state, REFUSED),
        "{layout}: a client's hw/state got through"
    );
    // A session's own puts reach its own subscribers without the router, so
    // the server's and the bridge's forbidden puts are watched from the
    // client's session (which does receive what the router lets through).
    let (_os, other_state) = listen(&other, &keys.state);
    assert!(
        delivered(&bridge, &keys.state, "bridge state again", &other_state, DELIVER),
        "{layout}: the bridge's hw/state did not reach a client's subscriber"
    );
    assert!(
        !delivered(&server, &keys.state, "server state", &other_state, REFUSED),
        "{layout}: the server's hw/state got through"
    );

    let (_c, command) = listen(&bridge, &keys.command);
    assert!(
        delivered(&server, &keys.command, "server command", &command, DELIVER),
        "{layout}: the server's hw/command was not delivered"
    );
    assert!(
        !delivered(&other, &keys.command, "forged command", &command, REFUSED),
        "{layout}: a client's hw/command got through"
    );
    let (_oc, other_command) = listen(&other, &keys.command);
    assert!(
        delivered(&server, &keys.command, "server command again", &other_command, DELIVER),
        "{layout}: the server's hw/command did not reach a client's subscriber"
    );
    assert!(
        !delivered(&bridge, &keys.command, "bridge command", &other_command, REFUSED),
        "{layout}: the bridge's hw/command got through"
    );

    // The client is connected and may use what it is allowed: the e-stop
    // reaches the bridge, and its query on the API gets the server's reply.
    let (_e, estop) = listen(&bridge, &keys.estop);
    assert!(
        delivered(&other, &keys.estop, "client estop", &estop, DELIVER),
        "{layout}: a client's e-stop was not delivered"
    );
    let status = format!("{}/status", keys.server_ctl);
    let _q = server
        .declare_queryable(format!("{}/**", keys.server_ctl))
        .callback(|q| {
            let _ = q.reply(q.key_expr().clone(), "{\"ok\":true}").wait();
        })
        .wait()
        .unwrap();
    let end = Instant::now() + DELIVER;
    let mut answered = false;
    while !answered && Instant::now() < end {
        let replies = other.get(&status).timeout(Duration::from_millis(500)).wait().unwrap();
        while let Ok(r) = replies.recv() {
            answered |=
                r.result().is_ok_and(|s| s.payload().to_bytes().as_ref() == b"{\"ok\":true}");
        }
        if !answered {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    assert!(answered, "{layout}: a client's query on {status} got no reply from the server");

    // Liveliness: the bridge's token is seen, a client's token on the bridge's key is not.
    let _token = bridge.liveliness().declare_token(keys.bridge_alive.clone()).wait().unwrap();
    let spoof_keys = Keys::new("spoofed");
    let _spoof = other.liveliness().declare_token(spoof_keys.bridge_alive.clone()).wait().unwrap();
    let alive = |key: &str, within: Duration| {
        let end = Instant::now() + within;
        while Instant::now() < end {
            let replies =
                server.liveliness().get(key).timeout(Duration::from_millis(200)).wait().unwrap();
            if replies.recv().is_ok_and(|r| r.result().is_ok()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        false
    };
    assert!(
        alive(&keys.bridge_alive, DELIVER),
        "{layout}: the bridge's liveliness token is not seen"
    );
    assert!(
        !alive(&spoof_keys.bridge_alive, REFUSED),
        "{layout}: a client's token on <ns>/alive/bridge got through"
    );
}

#[test]
fn usrpwd_access_control_lets_only_the_bridge_state_and_the_server_command_through() {
    let port = free_port();
    let users = zenoh_dir().join("secure/usrpwd/users.example");
    let cfg = |who: &str| {
        let rel = format!("secure/usrpwd/{who}.json5");
        if who == "router" {
            let mut c = router(&rel, port);
            set(&mut c, "transport/auth/usrpwd/dictionary_file", json!(users.to_str().unwrap()));
            c
        } else {
            client(&rel, port)
        }
    };
    let _router = open("usrpwd router", cfg("router"));
    check_acl("usrpwd", &cfg);

    // A wrong password, or none, is refused at the handshake (one bounded try).
    let mut wrong = cfg("client");
    set(&mut wrong, "transport/auth/usrpwd/password", json!("not-the-password"));
    set(&mut wrong, "connect/timeout_ms", json!(0));
    assert!(zenoh::open(wrong).wait().is_err(), "a wrong password was accepted");
    let mut anonymous = client("two-machine/bridge.json5", port);
    set(&mut anonymous, "connect/timeout_ms", json!(0));
    assert!(zenoh::open(anonymous).wait().is_err(), "a session without credentials was accepted");
}

/// A directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .subsec_nanos();
        let dir =
            std::env::temp_dir().join(format!("pointfoot-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn mtls_access_control_lets_only_the_bridge_state_and_the_server_command_through() {
    // Certificates from the script the README tells users to run.
    let tmp = TempDir::new("deploy-certs");
    let certs = tmp.0.join("certs");
    let out = Command::new("bash")
        .arg(zenoh_dir().join("secure/make-certs.sh"))
        .arg(&certs)
        .output()
        .expect("running bash deploy/zenoh/secure/make-certs.sh (needs bash and openssl)");
    assert!(
        out.status.success(),
        "make-certs.sh failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let file = |name: &str| json!(certs.join(name).to_str().unwrap());
    let port = free_port();
    let tls = "transport/link/tls";
    let cfg = |who: &str| {
        let rel = format!("secure/{who}.json5");
        let mut c = if who == "router" { router(&rel, port) } else { client(&rel, port) };
        set(&mut c, &format!("{tls}/root_ca_certificate"), file("ca.crt"));
        if who == "router" {
            set(&mut c, &format!("{tls}/listen_certificate"), file("router.crt"));
            set(&mut c, &format!("{tls}/listen_private_key"), file("router.key"));
        } else {
            set(&mut c, &format!("{tls}/connect_certificate"), file(&format!("{who}.crt")));
            set(&mut c, &format!("{tls}/connect_private_key"), file(&format!("{who}.key")));
        }
        c
    };
    let _router = open("mTLS router", cfg("router"));
    check_acl("mTLS", &cfg);

    // Without a client certificate, or over plain TCP, the router refuses the link.
    let mut no_cert = cfg("client");
    set(&mut no_cert, &format!("{tls}/enable_mtls"), json!(false));
    set(&mut no_cert, "connect/timeout_ms", json!(0));
    assert!(zenoh::open(no_cert).wait().is_err(), "a session without a certificate was accepted");
    let mut plain = client("two-machine/bridge.json5", port);
    set(&mut plain, "connect/timeout_ms", json!(0));
    assert!(zenoh::open(plain).wait().is_err(), "a plain TCP session was accepted");
}

/// `network.zenoh_config` in a bridge TOML: the JSON5 file (relative to the
/// TOML) replaces mode/listen/connect, and multicast stays off whatever it says.
#[test]
fn a_bridge_toml_can_name_a_zenoh_json5_file() {
    let dir = std::env::temp_dir().join(format!("pointfoot-bridge-zcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json5 = std::fs::read_to_string(zenoh_dir().join("two-machine/bridge.json5")).unwrap();
    // A file that asks for multicast: the bridge must turn it off.
    let json5 = json5.replacen("multicast: { enabled: false }", "multicast: { enabled: true }", 1);
    assert!(json5.contains("multicast: { enabled: true }"), "the fixture changed: {json5}");
    std::fs::write(dir.join("session.json5"), &json5).unwrap();
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml");
    std::fs::write(
        dir.join("bridge.toml"),
        format!("robot = \"{robot}\"\n[network]\nzenoh_config = \"session.json5\"\n"),
    )
    .unwrap();
    let cfg = BridgeConfig::from_file(dir.join("bridge.toml")).unwrap();
    assert_eq!(cfg.network.zenoh_config, dir.join("session.json5"));
    let c = zenoh_config(&cfg.network).unwrap();
    let reference = Config::from_file(zenoh_dir().join("two-machine/bridge.json5")).unwrap();
    for key in ["mode", "connect/endpoints", "listen/endpoints"] {
        assert_eq!(c.get_json(key).unwrap(), reference.get_json(key).unwrap(), "{key}");
    }
    assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
    // A missing file is an error naming the key and the path.
    std::fs::write(
        dir.join("bad.toml"),
        format!("robot = \"{robot}\"\n[network]\nzenoh_config = \"nope.json5\"\n"),
    )
    .unwrap();
    let bad = BridgeConfig::from_file(dir.join("bad.toml")).unwrap();
    let e = zenoh_config(&bad.network).unwrap_err().to_string();
    assert!(e.contains("network.zenoh_config") && e.contains("nope.json5"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
