//! Zenoh's own round trip on this machine, as the reference for the
//! bridge ↔ server link: two processes on loopback, the same QoS as the 1 kHz
//! link (priority `RealTime`, express, congestion control `Drop`), the same
//! session config as the bridge ([`zenoh_config`]: peer, explicit loopback
//! endpoints, multicast and gossip scouting off), payloads the size of a real
//! `HardwareState` (ping) and `CommandMsg` (pong) JSON message of Hume.
//!
//! ```text
//! cargo run --release -p pointfoot-bridge-node --example zenoh_pingpong -- pong --listen tcp/127.0.0.1:17470 --seconds 90
//! cargo run --release -p pointfoot-bridge-node --example zenoh_pingpong -- ping --connect tcp/127.0.0.1:17470 --seconds 60 --rate 1000
//! ```
//!
//! `ping` puts a sample every period from a paced thread (like the bridge's
//! physics thread); `pong` answers from its subscriber callback (like
//! `z_pong`); `ping` records now − send time in its subscriber callback in an
//! HDR histogram and prints one JSON line on stdout at the end:
//! `{"pingpong":{"count","sent","lost","p50_us","p90_us","p99_us","p999_us","max_us","mean_us","ping_bytes","pong_bytes","rate_hz","seconds"}}`.
//! `sizes` prints the two payload sizes and exits. Both sides stop on their
//! own after `--seconds` (default 60; pong: 90).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::{BridgeConfig, NetworkConfig};
use pointfoot_bridge::wire::{CommandMsg, GainSchedule, JointCommand, WIRE_VERSION};
use pointfoot_bridge_node::zenoh_config;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

const PING_KEY: &str = "pointfoot_bench/pingpong/ping";
const PONG_KEY: &str = "pointfoot_bench/pingpong/pong";

/// JSON sizes of one Hume `HardwareState` (a real sample of the simulated
/// bridge, a few seconds in) and of a server `CommandMsg` (six joints,
/// full-precision torques).
fn message_sizes() -> (usize, usize) {
    let cfg = BridgeConfig {
        robot: concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml").into(),
        ..Default::default()
    };
    let mut bridge = Bridge::from_config(&cfg).expect("the Hume bridge config loads");
    let mut state = Vec::new();
    for _ in 0..2000 {
        if let Some(s) = bridge.advance() {
            state = serde_json::to_vec(s).expect("serializes");
        }
    }
    let joints = (0..bridge.actuators())
        .map(|k| JointCommand {
            tau: -3.215_041_836_561_274 * (k as f64 + 1.0),
            schedule: GainSchedule::Stance,
            ..Default::default()
        })
        .collect();
    let cmd = CommandMsg { version: WIRE_VERSION, seq: 60_123, state_seq: 60_122, joints };
    (state.len(), serde_json::to_vec(&cmd).expect("serializes").len())
}

struct Args {
    role: String,
    listen: Vec<String>,
    connect: Vec<String>,
    seconds: f64,
    rate: f64,
    ping_bytes: Option<usize>,
    pong_bytes: Option<usize>,
}

fn parse_args() -> Args {
    let mut it = std::env::args().skip(1);
    let role = it.next().unwrap_or_default();
    let mut a = Args {
        seconds: if role == "pong" { 90.0 } else { 60.0 },
        role,
        listen: vec![],
        connect: vec![],
        rate: 1000.0,
        ping_bytes: None,
        pong_bytes: None,
    };
    while let Some(flag) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--listen" => a.listen.push(value()),
            "--connect" => a.connect.push(value()),
            "--seconds" => a.seconds = value().parse().expect("--seconds: a number"),
            "--rate" => a.rate = value().parse().expect("--rate: a number"),
            "--ping-bytes" => a.ping_bytes = Some(value().parse().expect("--ping-bytes: a size")),
            "--pong-bytes" => a.pong_bytes = Some(value().parse().expect("--pong-bytes: a size")),
            _ => panic!("unknown argument {flag}"),
        }
    }
    for e in a.listen.iter().chain(&a.connect) {
        assert!(
            e.starts_with("tcp/127.0.0.1:") || e.starts_with("unixsock-stream/"),
            "{e}: this benchmark only runs on loopback"
        );
    }
    a
}

fn session(a: &Args) -> zenoh::Session {
    let net = NetworkConfig {
        namespace: String::new(),
        mode: "peer".into(),
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        ..Default::default()
    };
    zenoh::open(zenoh_config(&net).expect("valid config")).wait().expect("opening the session")
}

fn publisher(s: &zenoh::Session, key: &'static str) -> zenoh::pubsub::Publisher<'static> {
    s.declare_publisher(key)
        .priority(Priority::RealTime)
        .express(true)
        .congestion_control(CongestionControl::Drop)
        .wait()
        .expect("declaring a publisher")
}

fn pong(a: &Args, pong_bytes: usize) {
    let s = session(a);
    let reply = publisher(&s, PONG_KEY);
    let answered = Arc::new(AtomicU64::new(0));
    let n = answered.clone();
    let _sub = s
        .declare_subscriber(PING_KEY)
        .callback(move |sample| {
            // Echo the 16-byte header (seq, send time) in a command-sized payload.
            let mut out = vec![b' '; pong_bytes.max(16)];
            let p = sample.payload().to_bytes();
            let h = p.len().min(16);
            out[..h].copy_from_slice(&p[..h]);
            let _ = reply.put(out).wait();
            n.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .expect("subscribing");
    eprintln!("pong: listening on {:?}, {pong_bytes} B replies, for {} s", a.listen, a.seconds);
    std::thread::sleep(Duration::from_secs_f64(a.seconds));
    eprintln!("pong: answered {}", answered.load(Ordering::Relaxed));
}

fn ping(a: &Args, ping_bytes: usize, pong_bytes: usize) {
    let s = session(a);
    let epoch = Instant::now();
    let now_ns = move || epoch.elapsed().as_nanos() as u64;
    let hist = Arc::new(Mutex::new(
        Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds"),
    ));
    let h = hist.clone();
    let _sub = s
        .declare_subscriber(PONG_KEY)
        .callback(move |sample| {
            let now = now_ns();
            let p = sample.payload().to_bytes();
            if p.len() >= 16 {
                let sent = u64::from_le_bytes(p[8..16].try_into().expect("8 bytes"));
                if sent <= now {
                    h.lock().unwrap_or_else(|e| e.into_inner()).saturating_record(now - sent);
                }
            }
        })
        .wait()
        .expect("subscribing");
    let out = publisher(&s, PING_KEY);
    let mut buf = vec![b' '; ping_bytes.max(16)];
    let mut put = |seq: u64| {
        buf[..8].copy_from_slice(&seq.to_le_bytes());
        buf[8..16].copy_from_slice(&now_ns().to_le_bytes());
        let _ = out.put(buf.clone()).wait();
    };
    // Warm up until pongs come back (routes settle, the pong may start later), then 1 s more.
    let give_up = Instant::now() + Duration::from_secs(30);
    let mut seq = 0;
    while hist.lock().unwrap_or_else(|e| e.into_inner()).is_empty() {
        assert!(Instant::now() < give_up, "no pong within 30 s on {:?}", a.connect);
        seq += 1;
        put(seq);
        std::thread::sleep(Duration::from_millis(10));
    }
    let period = Duration::from_secs_f64(1.0 / a.rate);
    let pace = |until: Instant, put: &mut dyn FnMut(u64), seq: &mut u64| -> u64 {
        let mut sent = 0;
        let mut next = Instant::now();
        while Instant::now() < until {
            *seq += 1;
            put(*seq);
            sent += 1;
            next += period;
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
            } else if now - next > 10 * period {
                next = now;
            }
        }
        sent
    };
    pace(Instant::now() + Duration::from_secs(1), &mut put, &mut seq);
    std::thread::sleep(Duration::from_millis(20));
    hist.lock().unwrap_or_else(|e| e.into_inner()).reset();
    eprintln!("ping: {ping_bytes} B at {} Hz for {} s to {:?}", a.rate, a.seconds, a.connect);
    let sent = pace(Instant::now() + Duration::from_secs_f64(a.seconds), &mut put, &mut seq);
    std::thread::sleep(Duration::from_millis(100));
    let h = hist.lock().unwrap_or_else(|e| e.into_inner());
    let us = |ns: u64| ns as f64 / 1e3;
    let summary = serde_json::json!({"pingpong": {
        "count": h.len(),
        "sent": sent,
        "lost": sent.saturating_sub(h.len()),
        "p50_us": us(h.value_at_quantile(0.5)),
        "p90_us": us(h.value_at_quantile(0.9)),
        "p99_us": us(h.value_at_quantile(0.99)),
        "p999_us": us(h.value_at_quantile(0.999)),
        "max_us": us(h.max()),
        "mean_us": h.mean() / 1e3,
        "ping_bytes": ping_bytes,
        "pong_bytes": pong_bytes,
        "rate_hz": a.rate,
        "seconds": a.seconds,
    }});
    println!("{summary}");
}

fn main() {
    let a = parse_args();
    let (state, command) = message_sizes();
    let ping_bytes = a.ping_bytes.unwrap_or(state);
    let pong_bytes = a.pong_bytes.unwrap_or(command);
    match a.role.as_str() {
        "sizes" => println!("{{\"state_bytes\":{state},\"command_bytes\":{command}}}"),
        "pong" => pong(&a, pong_bytes),
        "ping" => ping(&a, ping_bytes, pong_bytes),
        _ => {
            eprintln!(
                "usage: zenoh_pingpong pong --listen tcp/127.0.0.1:PORT [--seconds S]\n       \
                 zenoh_pingpong ping --connect tcp/127.0.0.1:PORT [--seconds S] [--rate HZ]\n       \
                 zenoh_pingpong sizes"
            );
            std::process::exit(2);
        }
    }
}
