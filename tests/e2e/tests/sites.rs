//! A fleet over two sites (`deploy/zenoh/fleet`), on one machine: each site
//! is its own loopback address (127.0.0.2, 127.0.0.3) with a Zenoh router,
//! a server and a bridge, all from the shipped files with free ports. A
//! client at site A finds both robots by their servers' liveliness tokens,
//! and commands the robot at site B through the two routers.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use pointfoot_e2e::{Server, ZenohClient, free_port, scratch, start_bridge_file};
use zenoh::Wait;

fn fleet_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/zenoh/fleet")
}

/// A port free on `ip` (a loopback address other than 127.0.0.1).
fn free_port_on(ip: &str) -> u16 {
    std::net::TcpListener::bind((ip, 0)).unwrap().local_addr().unwrap().port()
}

/// The shipped file with the sites' ports replaced and the robot path made absolute.
fn site_file(name: &str, ports: (u16, u16), out: &Path) -> PathBuf {
    let text = std::fs::read_to_string(fleet_dir().join(name)).unwrap();
    let robot = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/robots/hume/hume.toml");
    let text = text
        .replace("127.0.0.2:7447", &format!("127.0.0.2:{}", ports.0))
        .replace("127.0.0.3:7447", &format!("127.0.0.3:{}", ports.1))
        .replace("../../robots/hume/hume.toml", robot.to_str().unwrap());
    let path = out.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn open(file: &Path, mode: &str) -> zenoh::Session {
    let spec = pointfoot_net::SessionSpec {
        mode,
        listen: &[],
        connect: &[],
        file: Some(file),
        connect_timeout: None,
    };
    zenoh::open(pointfoot_net::zenoh_config(&spec).unwrap()).wait().unwrap()
}

/// The namespaces of every robot server the session sees.
fn robots(session: &zenoh::Session) -> Vec<String> {
    let replies =
        session.liveliness().get("**/alive/server").timeout(Duration::from_secs(1)).wait().unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(s) = reply.result() {
            out.extend(s.key_expr().as_str().strip_suffix("/alive/server").map(str::to_owned));
        }
    }
    out.sort();
    out
}

#[test]
fn a_client_at_one_site_finds_and_commands_a_robot_at_the_other() {
    let dir = scratch("sites");
    let ports = (free_port_on("127.0.0.2"), free_port_on("127.0.0.3"));
    let file = |name: &str| site_file(name, ports, &dir);
    // Site A's router first: site B's dials it (and would keep trying).
    let _router_a = open(&file("site-a-router.json5"), "router");
    let _router_b = open(&file("site-b-router.json5"), "router");
    let mut servers = Vec::new();
    for site in ["a", "b"] {
        let (toml, json5) =
            (file(&format!("site-{site}-server.toml")), file(&format!("site-{site}-server.json5")));
        // HTTP on 127.0.0.1 for the test's own client; Zenoh is the sites'.
        let server = Server::start_on(
            free_port(),
            free_port(),
            &["--config", toml.to_str().unwrap(), "--zenoh-config", json5.to_str().unwrap()],
        );
        server.wait_ready(Duration::from_secs(20));
        servers.push(server);
    }
    let _bridges: Vec<_> = ["a", "b"]
        .iter()
        .map(|s| start_bridge_file(&file(&format!("site-{s}-bridge.toml")), 300.0))
        .collect();
    // Each server holds its robot over its own site's router.
    for (server, name) in servers.iter().zip(["hume-a", "hume-b"]) {
        let path = format!("/api/v1/robots/{name}/status");
        server.wait_on(&path, "held over its site", Duration::from_secs(30), |s| {
            s["mode"] == "active" && s["bridge"]["alive"] == true && s["phase"] == "held"
        });
    }
    // A client of site A's router.
    let client = open(&file("site-a-server.json5"), "client");
    let t0 = Instant::now();
    while robots(&client) != ["hume-a", "hume-b"] {
        assert!(t0.elapsed() < Duration::from_secs(20), "the client sees {:?}", robots(&client));
        std::thread::sleep(Duration::from_millis(100));
    }
    let far = ZenohClient { session: client, ns: "hume-b".into() };
    far.wait_api(Duration::from_secs(10));
    let s = far.query("status", None, None, None).unwrap();
    assert_eq!((&s["phase"], &s["estop"]), (&"held".into(), &false.into()), "{s}");
    far.query("estop", Some(r#"{"engaged": true}"#), Some("PUT"), None).unwrap();
    // Site B's server took it, for its robot alone.
    assert_eq!(servers[1].get("/api/v1/robots/hume-b/estop")["engaged"], true);
    assert_eq!(servers[0].get("/api/v1/robots/hume-a/estop")["engaged"], false);
    assert_eq!(far.query("status", None, None, None).unwrap()["estop"], true);
}
