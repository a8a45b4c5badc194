//! Load while walking (issue 14): HTTP clients polling the status and SSE
//! telemetry streams, a third of which never read, against a server whose
//! robot walks in real time on the embedded bridge. CI-sized here (24
//! clients, 12 streams, 15 s); `bench/http/walking.sh` is the documented
//! 200 clients and 50 streams for 60 s, with the empty paced loop beside it
//! (timing is judged there, never here).
//!
//! A stream that is not read must cost the server nothing beyond the
//! kernel's socket buffers: each event is made when the socket can take it
//! and the ticks in between are skipped, so the server's resident memory
//! stays flat however long the reader stalls.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use pointfoot_e2e::{Server, http, metric, scratch};

const CLIENTS: usize = 24;
const STREAMS: usize = 12;
const STALLED: usize = 4;
const SECONDS: f64 = 15.0;
/// Events per second each stream asks for.
const RATE_HZ: u32 = 50;

/// The server's resident set, KiB (Linux `/proc`).
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).expect("VmRSS");
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// One telemetry stream; counts the events it reads, or reads nothing at
/// all while `stalled`, until `stop`.
fn stream(port: u16, stalled: bool, stop: Arc<AtomicBool>, events: Arc<AtomicU64>) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(s, "GET /api/v1/telemetry?rate_hz={RATE_HZ} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .unwrap();
    if stalled {
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
        }
        return;
    }
    s.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    let mut buf = vec![0u8; 64 * 1024];
    let needle = b"event: status";
    let mut tail: Vec<u8> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match s.read(&mut buf) {
            Ok(0) => panic!("the server closed a telemetry stream"),
            Ok(n) => {
                tail.extend_from_slice(&buf[..n]);
                let found = tail.windows(needle.len()).filter(|w| w == needle).count();
                events.fetch_add(found as u64, Ordering::Relaxed);
                // Keep only what could be the start of a split needle.
                let keep = tail.len().min(needle.len() - 1);
                tail.drain(..tail.len() - keep);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("telemetry stream: {e}"),
        }
    }
}

#[test]
fn under_http_and_sse_load_the_robot_keeps_walking_and_memory_stays_flat() {
    let dir = scratch("load");
    let cfg = dir.join("server.toml");
    // As in the fault tests: the VM's own stalls must not end the walk.
    std::fs::write(&cfg, "[control]\nstale_timeout = 0.05\n").unwrap();
    let server = Server::start(&["--config", cfg.to_str().unwrap()]);
    server.wait_status("the posture", Duration::from_secs(60), |s| {
        s["mode"] == "active" && s["robot"]["time"].as_f64().unwrap_or(0.0) > 2.5
    });
    let (code, text) = server.http("PUT", "/api/v1/mode", Some(r#"{"mode": "start"}"#), None);
    assert_eq!(code, 200, "{text}");
    let s0 = server.wait_status("three steps", Duration::from_secs(90), |s| {
        s["steps"].as_u64().unwrap_or(0) >= 3 || s["fall"].is_object()
    });
    assert!(s0["fall"].is_null(), "fell before the load: {s0}");
    let falls0 = metric(&server.http("GET", "/metrics", None, None).1, "pointfoot_falls_total");
    let pid = server.proc.0.id();

    let stop = Arc::new(AtomicBool::new(false));
    let events: Vec<Arc<AtomicU64>> = (0..STREAMS).map(|_| Arc::default()).collect();
    let streams: Vec<_> = (0..STREAMS)
        .map(|k| {
            let (stop, events, port) = (stop.clone(), events[k].clone(), server.http);
            std::thread::spawn(move || stream(port, k < STALLED, stop, events))
        })
        .collect();
    let until = Instant::now() + Duration::from_secs_f64(SECONDS);
    let clients: Vec<_> = (0..CLIENTS)
        .map(|_| {
            let port = server.http;
            std::thread::spawn(move || {
                let (mut ok, mut bad) = (0u64, Vec::new());
                while Instant::now() < until {
                    match http(port, "GET", "/api/v1/status", None, None) {
                        Ok((200, _)) => ok += 1,
                        Ok((code, body)) => bad.push(format!("{code}: {body}")),
                        Err(e) => bad.push(e.to_string()),
                    }
                }
                (ok, bad)
            })
        })
        .collect();
    // Resident memory once the streams are open, then every second.
    std::thread::sleep(Duration::from_secs(2));
    let mut rss = vec![rss_kib(pid)];
    while Instant::now() < until {
        std::thread::sleep(Duration::from_secs(1));
        rss.push(rss_kib(pid));
    }
    let (mut served, mut errors) = (0, Vec::new());
    for c in clients {
        let (ok, bad) = c.join().unwrap();
        served += ok;
        errors.extend(bad);
    }
    stop.store(true, Ordering::Relaxed);
    for s in streams {
        s.join().unwrap();
    }

    let s = server.get("/api/v1/status");
    eprintln!(
        "load: {served} status requests, {} errors; events per reading stream {:?}; RSS KiB {rss:?}; steps {} -> {}",
        errors.len(),
        events[STALLED..].iter().map(|e| e.load(Ordering::Relaxed)).collect::<Vec<_>>(),
        s0["steps"],
        s["steps"]
    );
    assert!(errors.is_empty(), "{} failed requests, first: {}", errors.len(), errors[0]);
    assert!(served > 0);
    for (k, e) in events.iter().enumerate().skip(STALLED) {
        // At least one event per second on a reading stream, whatever the load.
        assert!(e.load(Ordering::Relaxed) as f64 >= SECONDS - 3.0, "stream {k}: {e:?}");
    }
    assert!(s["fall"].is_null(), "fell under load: {s}");
    assert_eq!(s["walking"], true, "{s}");
    assert!(s["steps"].as_u64() > s0["steps"].as_u64(), "{s}");
    assert_eq!(
        metric(&server.http("GET", "/metrics", None, None).1, "pointfoot_falls_total"),
        falls0
    );
    // Flat: the stalled streams' events are skipped, not queued. 8 MiB is
    // far below what four stalled streams at 50 Hz would pile up in 13 s
    // (several MiB each) and above the allocator's own drift.
    let growth = rss.iter().max().unwrap() - rss[0];
    assert!(growth < 8 * 1024, "resident memory grew {growth} KiB: {rss:?}");
}
