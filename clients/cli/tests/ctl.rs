//! `pointfootctl` against a running `pointfoot serve` (a child process on
//! loopback, HTTP and Zenoh on free ports): every subcommand over both
//! transports, with `--json` and without, and the error paths (server
//! refusals → exit 1, usage → 2, transport → 3).
//!
//! The server binary is the workspace's `pointfoot`, next to `pointfootctl`
//! in the target directory: build it first (`cargo build -p pointfoot`).
//! Every wait is bounded and the server is killed when its guard drops.

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

const CTL: &str = env!("CARGO_BIN_EXE_pointfootctl");

fn server_binary() -> PathBuf {
    let bin = PathBuf::from(CTL).parent().expect("the target directory").join("pointfoot");
    assert!(
        bin.is_file(),
        "the server binary {} is missing: build the workspace first \
         (`cargo build -p pointfoot -p pointfootctl`), then run these tests",
        bin.display()
    );
    bin
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pointfootctl-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A `pointfoot serve` child, killed on drop.
struct Server {
    child: Child,
    http: u16,
    zenoh: u16,
    log: PathBuf,
    /// The robot whose Zenoh API tells the server is up (`None`: hume).
    robot: Option<String>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        // The scratch directory of this server's test (its log, the test's files).
        if let Some(dir) = self.log.parent() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Via {
    Http,
    Zenoh,
}

impl Server {
    fn start(tag: &str, extra: &[&str]) -> Server {
        let (http, zenoh) = (free_port(), free_port());
        let log = scratch_dir(tag).join("server.log");
        let child = Command::new(server_binary())
            .args(["serve", "--http", &format!("127.0.0.1:{http}")])
            .args(["--zenoh-listen", &format!("tcp/127.0.0.1:{zenoh}")])
            .args(extra)
            .env_remove("POINTFOOT_API_TOKEN")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let robot = extra
            .iter()
            .position(|a| *a == "--robots")
            .and_then(|i| extra.get(i + 1))
            .map(|names| names.split(',').next().unwrap_or_default().to_owned());
        let server = Server { child, http, zenoh, log, robot };
        server.wait_ready(Duration::from_secs(30));
        server
    }

    fn wait_ready(&self, within: Duration) {
        let t0 = Instant::now();
        // The Zenoh API is the default robot's namespace, or the first of `--robots`.
        let robot = self.robot.clone().unwrap_or_else(|| "hume".into());
        for via in [Via::Http, Via::Zenoh] {
            loop {
                if self.ctl(via, &["--robot", &robot, "--timeout", "1", "--json", "status"]).code
                    == 0
                {
                    break;
                }
                let log = std::fs::read_to_string(&self.log).unwrap_or_default();
                assert!(
                    t0.elapsed() < within,
                    "pointfoot serve did not answer over {via:?} within {within:?}; its log:\n{log}"
                );
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    }

    /// The transport options for this server.
    fn via_args(&self, via: Via) -> Vec<String> {
        match via {
            Via::Http => vec!["--url".into(), format!("http://127.0.0.1:{}", self.http)],
            Via::Zenoh => vec![
                "--via".into(),
                "zenoh".into(),
                "--connect".into(),
                format!("tcp/127.0.0.1:{}", self.zenoh),
            ],
        }
    }

    fn ctl(&self, via: Via, args: &[&str]) -> Out {
        let mut all = self.via_args(via);
        all.extend(args.iter().map(|s| s.to_string()));
        ctl(&all, &[])
    }
}

#[derive(Debug)]
struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

impl Out {
    fn ok(self, what: &str) -> Out {
        assert_eq!(
            self.code, 0,
            "{what}: exit {}\nstdout: {}\nstderr: {}",
            self.code, self.stdout, self.stderr
        );
        self
    }
    fn json(self, what: &str) -> Value {
        let out = self.ok(what);
        serde_json::from_str(&out.stdout).unwrap_or_else(|e| {
            panic!("{what}: stdout is not one JSON document ({e}): {}", out.stdout)
        })
    }
    fn fails(self, code: i32, what: &str, needle: &str) -> Out {
        assert_eq!(
            self.code, code,
            "{what}: exit {}\nstdout: {}\nstderr: {}",
            self.code, self.stdout, self.stderr
        );
        assert!(self.stderr.contains(needle), "{what}: stderr lacks {needle:?}: {}", self.stderr);
        assert!(self.stderr.starts_with("error: "), "{what}: {}", self.stderr);
        self
    }
}

/// Runs `pointfootctl` with a clean environment (no URL or token from the caller), bounded in time.
fn ctl(args: &[String], env: &[(&str, &str)]) -> Out {
    let mut cmd = Command::new(CTL);
    cmd.args(args)
        .env_remove("POINTFOOT_API_TOKEN")
        .env_remove("POINTFOOT_URL")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let child = cmd.spawn().unwrap();
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let output = match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(o) => o.unwrap(),
        Err(_) => {
            // Only this child, by its id.
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("pointfootctl {args:?} did not finish within 60 s");
        }
    };
    Out {
        code: output.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
    }
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

fn every_subcommand(s: &Server, via: Via, dir: &std::path::Path) {
    let c = |args: &[&str]| s.ctl(via, args);
    let tag = |what: &str| format!("{via:?}: {what}");

    // status
    let st = c(&["--json", "status"]).json(&tag("status --json"));
    assert_eq!(st["robot"]["name"], "hume", "{st}");
    assert!(st["ticks"]["ticks"].as_u64().is_some(), "{st}");
    let human = c(&["status"]).ok(&tag("status")).stdout;
    assert_eq!(st["phase"], "held", "{st}");
    assert_eq!(st["can_walk"], true, "the default controller balances: {st}");
    assert_eq!(st["footsteps"], json!([]), "{st}");
    for key in [
        "mode",
        "phase",
        "walking",
        "can walk",
        "stance",
        "steps",
        "CoM velocity",
        "tick compute",
        "bridge",
        "plugins",
    ] {
        assert!(
            human.lines().any(|l| l.starts_with(key)),
            "{}: no {key:?} line:\n{human}",
            tag("status")
        );
    }
    assert!(human.contains("embedded"), "{human}");

    // watch
    let w = c(&["--json", "watch", "--count", "3", "--interval", "0.1"]).ok(&tag("watch --json"));
    let docs: Vec<Value> = w.stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(docs.len(), 3, "{}", w.stdout);
    assert!(docs.iter().all(|d| d["mode"].is_string()), "{}", w.stdout);
    let w = c(&["watch", "--count", "3", "--interval", "0.1"]).ok(&tag("watch")).stdout;
    assert_eq!(w.matches("refresh ").count(), 3, "{w}");
    assert!(w.contains("refresh 3 of 3"), "{w}");
    assert!(w.contains("\x1b[2K") && w.contains('A'), "no cursor moves: {w:?}");
    assert!(w.contains("CoM"), "{w}");

    // goal
    c(&["goal", "clear"]).ok(&tag("goal clear"));
    let none = c(&["goal", "get"]).ok(&tag("goal get without a goal")).stdout;
    assert!(none.contains("none"), "{none}");
    assert_eq!(c(&["--json", "goal", "get"]).json(&tag("goal get without a goal")), Value::Null);
    let g = c(&["--json", "goal", "set", "1.5", "-0.5"]).json(&tag("goal set"));
    assert_eq!(g["point"], json!([1.5, -0.5]), "{g}");
    assert_eq!(c(&["--json", "goal", "get"]).json(&tag("goal get")), g);
    let h = c(&["goal", "set", "1", "2", "--velocity", "0.1", "-0.2"])
        .ok(&tag("goal set --velocity"))
        .stdout;
    assert!(h.contains("point (1, 2) moving at (0.1, -0.2) m/s"), "{h}");
    let h = c(&["goal", "get"]).ok(&tag("goal get")).stdout;
    assert!(h.contains("point (1, 2) moving at (0.1, -0.2) m/s"), "{h}");
    assert_eq!(
        c(&["--json", "goal", "get"]).json(&tag("goal get"))["velocity"],
        json!([0.1, -0.2])
    );
    let wp = dir.join("waypoints.json");
    let list = json!([{"t": 0.0, "point": [0.0, 0.0]}, {"t": 2.0, "point": [1.0, 0.5]}]);
    std::fs::write(&wp, list.to_string()).unwrap();
    let wps = wp.to_str().unwrap();
    let g = c(&["--json", "goal", "set", "--waypoints", wps]).json(&tag("goal set --waypoints"));
    assert_eq!(g["waypoints"], list, "{g}");
    assert_eq!(c(&["--json", "goal", "get"]).json(&tag("goal get"))["waypoints"], list);
    let h = c(&["goal", "get"]).ok(&tag("goal get waypoints")).stdout;
    assert!(h.contains("2 waypoints") && h.contains("[1]"), "{h}");
    let st = c(&["--json", "status"]).json(&tag("status with a goal"));
    assert_eq!(st["goal"]["waypoints"], list, "{st}");
    c(&["goal", "set", "0", "0", "--velocity", "5", "0"]).fails(
        1,
        &tag("goal too fast"),
        "error: invalid_field: 5 m/s is outside ±2 m/s (field velocity[0])",
    );
    assert_eq!(c(&["--json", "goal", "get"]).json(&tag("goal kept"))["waypoints"], list);
    assert_eq!(c(&["--json", "goal", "clear"]).json(&tag("goal clear --json")), Value::Null);
    c(&["goal", "set", "1", "1"]).ok(&tag("goal set"));
    assert!(c(&["goal", "clear"]).ok(&tag("goal clear")).stdout.contains("goal cleared"));
    assert!(c(&["goal", "get"]).ok(&tag("goal cleared")).stdout.contains("none"));

    // plugins
    let slots = c(&["--json", "plugins", "list"]).json(&tag("plugins list"));
    let names: Vec<&str> =
        slots.as_array().unwrap().iter().map(|s| s["slot"].as_str().unwrap()).collect();
    assert_eq!(names, ["surface", "planner", "controller"]);
    let sw = c(&[
        "--json",
        "plugins",
        "set",
        "planner",
        "qp",
        "--param",
        "rho=0.0",
        "--param",
        "step_y=[0.0,0.9]",
    ])
    .json(&tag("plugins set planner qp"));
    assert_eq!(sw["result"], "applied", "{sw}");
    assert_eq!(sw["active"]["kind"], "qp", "{sw}");
    assert_eq!(sw["active"]["params"]["step_y"], json!([0.0, 0.9]), "{sw}");
    assert_eq!(sw["active"]["params"]["trust_radius"], json!(0.1), "defaults filled: {sw}");
    let list = c(&["plugins", "list"]).ok(&tag("plugins list")).stdout;
    let qp = list.lines().find(|l| l.starts_with("planner") && l.contains(" qp ")).unwrap_or("");
    assert!(qp.contains('*'), "qp not marked active:\n{list}");
    let newton =
        list.lines().find(|l| l.starts_with("planner") && l.contains(" newton ")).unwrap_or("");
    assert!(!newton.is_empty() && !newton.contains('*'), "{list}");
    assert!(list.lines().next().unwrap().starts_with("SLOT"), "{list}");
    assert!(list.contains("planner = qp"), "{list}");
    let view = c(&["--json", "plugins", "list"]).json(&tag("plugins list"));
    assert_eq!(view[1]["active"]["kind"], "qp", "{view}");
    let pf = dir.join("params.json");
    std::fs::write(&pf, r#"{"max_iterations": 40, "tolerance": 1e-9}"#).unwrap();
    let h = c(&["plugins", "set", "planner", "newton", "--params", pf.to_str().unwrap()])
        .ok(&tag("plugins set --params"))
        .stdout;
    assert!(h.starts_with("planner applied: newton"), "{h}");
    assert!(
        h.lines().any(|l| l.trim_start().starts_with("max_iterations") && l.ends_with("40")),
        "{h}"
    );
    let st = c(&["--json", "status"]).json(&tag("status"));
    assert!(
        st["plugins"].as_array().unwrap().iter().any(|p| p["kind"] == "planner:newton"),
        "{st}"
    );
    c(&["plugins", "set", "planner", "nope"]).fails(
        1,
        &tag("unknown plugin"),
        "error: unknown_plugin: ",
    );
    let e = c(&["plugins", "set", "planner", "nope"]).stderr;
    assert!(e.contains("nope") && e.contains("(field kind)"), "{e}");
    c(&["plugins", "set", "planner", "qp", "--param", "trust_radius=-1"]).fails(
        1,
        &tag("out-of-range parameter"),
        "(field params.trust_radius)",
    );
    c(&["plugins", "set", "nowhere", "qp"]).fails(1, &tag("unknown slot"), "error: unknown_slot: ");
    c(&["plugins", "set", "planner", "qp", "--param", "novalue"]).fails(
        2,
        &tag("bad --param"),
        "KEY=VALUE",
    );
    let d = c(&["--json", "plugins", "describe", "planner", "qp"])
        .json(&tag("plugins describe --json"));
    assert_eq!(d["name"], "qp", "{d}");
    assert!(d["params"]["properties"]["trust_radius"].is_object(), "{d}");
    let d = c(&["plugins", "describe", "planner", "qp"]).ok(&tag("plugins describe")).stdout;
    let header = d.lines().nth(1).unwrap_or("");
    assert!(
        header.starts_with("PARAMETER") && header.contains("DEFAULT") && header.contains("RANGE"),
        "{d}"
    );
    let tr = d.lines().find(|l| l.starts_with("trust_radius")).unwrap_or("");
    assert!(tr.contains("0.1") && tr.contains("(0, 10]"), "{d}");
    let sx = d.lines().find(|l| l.starts_with("step_x")).unwrap_or("");
    assert!(sx.contains("[-1.0,1.0]") && sx.contains("2 × [-10, 10]"), "{d}");
    let d =
        c(&["plugins", "describe", "controller", "damping"]).ok(&tag("describe damping")).stdout;
    assert!(d.lines().any(|l| l.starts_with("kd") && l.contains("[0, 1000]")), "{d}");
    c(&["plugins", "describe", "planner", "nope"]).fails(
        1,
        &tag("describe unknown"),
        "error: unknown_plugin: ",
    );

    // params: the gait parameters (a flat object; PUT replaces the whole set,
    // `params set` merges over the current one)
    let p = c(&["--json", "params", "get"]).json(&tag("params get"));
    assert!(p["lift"].is_number() && p["step_y"].is_array(), "{p}");
    let set = c(&["--json", "params", "set", "lift_height=0.07", "t_reversal=[0.21,0.17]"])
        .json(&tag("params set"));
    assert_eq!(set["lift_height"], json!(0.07), "{set}");
    assert_eq!(set["t_reversal"], json!([0.21, 0.17]), "{set}");
    let mut want = p.clone();
    want["lift_height"] = json!(0.07);
    want["t_reversal"] = json!([0.21, 0.17]);
    assert_eq!(set, want, "only the keys given change");
    assert_eq!(c(&["--json", "params", "get"]).json(&tag("params get")), set);
    let h = c(&["params", "get"]).ok(&tag("params get")).stdout;
    assert!(h.lines().any(|l| l.starts_with("lift_height") && l.ends_with("0.07")), "{h}");
    let h = c(&["params", "set", "lift_height=0.06"]).ok(&tag("params set")).stdout;
    assert!(h.lines().any(|l| l.starts_with("lift_height") && l.ends_with("0.06")), "{h}");
    c(&["params", "set", "lift=5"]).fails(
        1,
        &tag("params out of range"),
        "error: invalid_field: gait: parameter `lift`: 5 is outside (0, 2] (field lift)",
    );
    c(&["params", "set", "step_x=[0.3,-0.3]"]).fails(
        1,
        &tag("params min over max"),
        "(field step_x)",
    );
    c(&["params", "set", "bogus=1"]).fails(
        1,
        &tag("params unknown key"),
        "error: unknown_field: gait: unknown parameter `bogus`",
    );
    assert_eq!(
        c(&["--json", "params", "get"]).json(&tag("params kept"))["lift_height"],
        json!(0.06)
    );
    let schema = c(&["--json", "params", "describe"]).json(&tag("params describe --json"));
    let props = schema["properties"].as_object().unwrap();
    let keys: Vec<&String> = props.keys().collect();
    let mut got: Vec<&String> = p.as_object().unwrap().keys().collect();
    got.sort();
    assert_eq!(keys, got, "the schema documents every parameter: {schema}");
    assert_eq!(props["lift"]["default"], json!(0.15), "{schema}");
    let d = c(&["params", "describe"]).ok(&tag("params describe")).stdout;
    assert!(d.starts_with("gait parameters: "), "{d}");
    assert!(d.lines().nth(1).unwrap_or("").starts_with("PARAMETER"), "{d}");
    let lift = d.lines().find(|l| l.starts_with("lift ")).unwrap_or("");
    assert!(lift.contains("0.15") && lift.contains("(0, 2]"), "{d}");
    let sy = d.lines().find(|l| l.starts_with("step_y")).unwrap_or("");
    assert!(sy.contains("[0.08,0.6]") && sy.contains("2 × [-2, 2]"), "{d}");

    // mode: held in the harness, the default controller (wbosc) can walk. No
    // test here starts walking: `start` is checked where it is refused.
    let held = json!({"phase": "held", "walking": false, "can_walk": true});
    assert_eq!(c(&["--json", "mode"]).json(&tag("mode")), held);
    assert_eq!(c(&["--json", "mode", "status"]).json(&tag("mode status")), held);
    let h = c(&["mode", "status"]).ok(&tag("mode status")).stdout;
    assert_eq!(h, "phase     held\nwalking   no\ncan walk  yes\n", "{h}");
    assert_eq!(c(&["--json", "mode", "stop"]).json(&tag("mode stop while held")), held);
    assert_eq!(c(&["--json", "mode", "hold"]).json(&tag("mode hold while held")), held);
    assert!(c(&["mode", "hold"]).ok(&tag("mode hold")).stdout.starts_with("phase     held"));
    // `start` with the e-stop engaged: refused, with the reason.
    c(&["estop", "on"]).ok(&tag("estop on"));
    let m = c(&["mode", "start"]).fails(
        1,
        &tag("mode start with the e-stop engaged"),
        "error: conflict: the e-stop is engaged",
    );
    assert!(m.stderr.contains("(field mode)"), "{}", m.stderr);
    c(&["--json", "mode", "start"]).fails(1, &tag("mode start --json"), "conflict");
    c(&["estop", "off"]).ok(&tag("estop off"));
    // `start` with a posture controller in the slot: it cannot balance.
    c(&["plugins", "set", "controller", "joint_impedance"]).ok(&tag("posture controller"));
    let m = c(&["--json", "mode"]).json(&tag("mode with joint_impedance"));
    assert_eq!(m, json!({"phase": "held", "walking": false, "can_walk": false}));
    assert!(c(&["mode"]).ok(&tag("mode")).stdout.contains("can walk  no"));
    let st = c(&["--json", "status"]).json(&tag("status with joint_impedance"));
    assert_eq!(st["can_walk"], false, "{st}");
    c(&["mode", "start"]).fails(
        1,
        &tag("mode start with joint_impedance"),
        "cannot balance the robot",
    );
    c(&["plugins", "set", "controller", "wbosc"]).ok(&tag("balancing controller"));
    assert_eq!(c(&["--json", "mode"]).json(&tag("mode with wbosc")), held);
    let st = c(&["--json", "status"]).json(&tag("status after the mode checks"));
    assert_eq!(
        (&st["phase"], &st["walking"], &st["steps"]),
        (&json!("held"), &json!(false), &json!(0))
    );

    // estop
    assert_eq!(c(&["--json", "estop", "on"]).json(&tag("estop on")), json!({"engaged": true}));
    assert_eq!(
        c(&["--json", "estop", "status"]).json(&tag("estop status")),
        json!({"engaged": true})
    );
    assert!(c(&["estop"]).ok(&tag("estop")).stdout.contains("ENGAGED"));
    assert_eq!(c(&["--json", "status"]).json(&tag("status"))["estop"], true);
    assert!(c(&["estop", "off"]).ok(&tag("estop off")).stdout.contains("released"));
    assert_eq!(c(&["--json", "estop"]).json(&tag("estop")), json!({"engaged": false}));

    // push (the robot is held in its harness)
    let p = c(&["--json", "push", "15", "-5", "0", "--duration", "0.05"]).json(&tag("push"));
    assert_eq!(
        p,
        json!({"force": [15.0, -5.0, 0.0], "duration": 0.05, "body": "torso", "point": [0.0, 0.0, 0.0]})
    );
    assert!(c(&["push", "0", "10", "0"]).ok(&tag("push")).stdout.contains("pushed torso"));
    c(&["push", "1", "0", "0", "--duration", "6"]).fails(1, &tag("push too long"), "duration");

    // metrics
    let m = c(&["metrics"]).ok(&tag("metrics")).stdout;
    assert!(m.contains("# TYPE pointfoot_ticks_total counter"), "{m}");
    let m = c(&["--json", "metrics"]).json(&tag("metrics --json"));
    assert!(m["pointfoot_ticks_total"].as_f64().unwrap() > 0.0, "{m}");
    assert!(m["pointfoot_plugin_swaps_total"].as_f64().unwrap() >= 2.0, "{m}");
}

#[test]
fn every_subcommand_over_both_transports() {
    let server = Server::start("all", &[]);
    let dir = scratch_dir("all");
    for via in [Via::Http, Via::Zenoh] {
        every_subcommand(&server, via, &dir);
    }
    // A Zenoh config file naming the endpoint (scouting off there too) instead of --connect.
    let cfg = dir.join("client.json5");
    std::fs::write(
        &cfg,
        format!(
            "{{ mode: \"peer\", connect: {{ endpoints: [\"tcp/127.0.0.1:{}\"] }}, listen: {{ endpoints: [] }},\n  \
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}\n",
            server.zenoh
        ),
    )
    .unwrap();
    let st = ctl(
        &strings(&["--via", "zenoh", "--zenoh-config", cfg.to_str().unwrap(), "--json", "status"]),
        &[],
    )
    .json("status with --zenoh-config");
    assert_eq!(st["robot"]["name"], "hume");
    // Connected, but nobody serves that namespace: no reply within the timeout.
    server.ctl(Via::Zenoh, &["--robot", "nobody", "--timeout", "1", "status"]).fails(
        3,
        "another namespace",
        "error: transport: no reply",
    );
    // The URL from the environment.
    let url = format!("http://127.0.0.1:{}", server.http);
    let st = ctl(&strings(&["--json", "status"]), &[("POINTFOOT_URL", &url)]).json("POINTFOOT_URL");
    assert_eq!(st["robot"]["name"], "hume");
}

#[test]
fn a_token_guards_mutations_over_both_transports() {
    let server = Server::start("auth", &["--api-token", "s3cret"]);
    for via in [Via::Http, Via::Zenoh] {
        let tag = |what: &str| format!("{via:?}: {what}");
        server.ctl(via, &["goal", "set", "1", "2"]).fails(
            1,
            &tag("no token"),
            "error: unauthorized: ",
        );
        server.ctl(via, &["--token", "wrong", "estop", "on"]).fails(
            1,
            &tag("wrong token"),
            "error: unauthorized: ",
        );
        server.ctl(via, &["plugins", "set", "planner", "qp"]).fails(
            1,
            &tag("swap without a token"),
            "unauthorized",
        );
        server.ctl(via, &["params", "set", "lift_height=0.07"]).fails(
            1,
            &tag("params"),
            "unauthorized",
        );
        for action in ["start", "stop", "hold"] {
            server.ctl(via, &["mode", action]).fails(1, &tag("mode"), "error: unauthorized: ");
        }
        // Reads need none.
        server.ctl(via, &["--json", "status"]).json(&tag("status"));
        server.ctl(via, &["params", "get"]).ok(&tag("params get"));
        let g = server
            .ctl(via, &["--token", "s3cret", "--json", "goal", "set", "1", "2"])
            .json(&tag("token"));
        assert_eq!(g["point"], json!([1.0, 2.0]));
        let mut args = server.via_args(via);
        args.extend(strings(&["--json", "plugins", "set", "planner", "qp"]));
        let sw = ctl(&args, &[("POINTFOOT_API_TOKEN", "s3cret")])
            .json(&tag("token from the environment"));
        assert_eq!(sw["active"]["kind"], "qp");
        server.ctl(via, &["--token", "s3cret", "goal", "clear"]).ok(&tag("goal clear"));
        server
            .ctl(via, &["--token", "s3cret", "params", "set", "lift_height=0.06"])
            .ok(&tag("params"));
        let m = server
            .ctl(via, &["--token", "s3cret", "--json", "mode", "stop"])
            .json(&tag("mode stop with the token"));
        assert_eq!(m["phase"], "held", "{m}");
    }
}

#[test]
fn dead_endpoints_are_transport_failures_and_bad_usage_is_2() {
    let port = free_port(); // nothing listens there
    let url = format!("http://127.0.0.1:{port}");
    for args in [vec!["status"], vec!["goal", "set", "1", "2"], vec!["watch", "--count", "1"]] {
        let mut a = strings(&["--url", &url, "--timeout", "2"]);
        a.extend(strings(&args));
        ctl(&a, &[]).fails(3, &format!("http {args:?}"), "error: transport: ");
    }
    let ep = format!("tcp/127.0.0.1:{port}");
    for args in [vec!["status"], vec!["estop", "on"], vec!["watch", "--count", "1"]] {
        let mut a = strings(&["--via", "zenoh", "--connect", &ep, "--timeout", "1"]);
        a.extend(strings(&args));
        let t0 = Instant::now();
        ctl(&a, &[]).fails(3, &format!("zenoh {args:?}"), "error: transport: ");
        assert!(t0.elapsed() < Duration::from_secs(20), "{args:?} took {:?}", t0.elapsed());
    }
    for (args, needle) in [
        (vec!["goal", "set"], "required"),
        (vec!["goal", "set", "1", "2", "--waypoints", "w.json"], "cannot be used with"),
        (vec!["--via", "carrier-pigeon", "status"], "invalid value"),
        (vec!["estop", "maybe"], "invalid value"),
        (vec!["mode", "walk"], "invalid value"),
        (vec!["frobnicate"], "unrecognized subcommand"),
        (vec!["params", "set"], "required"),
        (vec!["--url", "127.0.0.1:8080", "status"], "give an http:// URL"),
        (vec!["--timeout", "0", "status"], "--timeout"),
    ] {
        let out = ctl(&strings(&args), &[]);
        assert_eq!(out.code, 2, "{args:?}: {out:?}");
        assert!(out.stderr.contains(needle), "{args:?}: {}", out.stderr);
    }
    let missing = scratch_dir("usage").join("missing.json");
    let mut a = strings(&["--url", &url, "goal", "set", "--waypoints"]);
    a.push(missing.to_str().unwrap().into());
    ctl(&a, &[]).fails(2, "missing waypoints file", "missing.json");
    let _ = std::fs::remove_dir_all(missing.parent().unwrap());
}

/// A server with two robots: `--robot` picks one over either transport,
/// `robots` lists them (HTTP: the server's list; Zenoh: every robot's
/// liveliness token), and an unknown name is the server's 404 naming it.
#[test]
fn robot_picks_one_of_a_servers_robots_over_both_transports() {
    let server = Server::start("robots", &["--robots", "left,right"]);
    let list = server.ctl(Via::Http, &["--json", "robots"]).json("robots over HTTP");
    let names: Vec<&str> =
        list.as_array().unwrap().iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["left", "right"], "{list}");
    let human = server.ctl(Via::Http, &["robots"]).ok("robots").stdout;
    assert!(human.lines().count() == 2 && human.contains("right"), "{human}");
    let list = server.ctl(Via::Zenoh, &["--json", "robots"]).json("robots over Zenoh");
    assert_eq!(list, serde_json::json!([{"namespace": "left"}, {"namespace": "right"}]));
    for via in [Via::Http, Via::Zenoh] {
        server.ctl(via, &["--robot", "right", "estop", "on"]).ok("estop on right");
        let right = server.ctl(via, &["--robot", "right", "--json", "estop"]).json("right's estop");
        let left = server.ctl(via, &["--robot", "left", "--json", "estop"]).json("left's estop");
        assert_eq!((&right["engaged"], &left["engaged"]), (&true.into(), &false.into()), "{via:?}");
        server.ctl(via, &["--robot", "right", "estop", "off"]).ok("estop off right");
    }
    // Without --robot, HTTP is the first robot's.
    let st = server.ctl(Via::Http, &["--json", "estop"]).json("default estop");
    assert_eq!(st["engaged"], false);
    server.ctl(Via::Http, &["--robot", "nobody", "status"]).fails(
        1,
        "an unknown robot",
        "no robot `nobody`",
    );
}
