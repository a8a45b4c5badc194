//! A bounded HTTP/1.1 load generator for the control server's status route:
//! `--clients` keep-alive connections to a loopback address, each sending
//! `GET --path` as soon as the previous answer is in, for `--seconds`; and
//! `--sse` telemetry streams (`GET /api/v1/telemetry?rate_hz=--rate-hz`),
//! the first `--stalled` of which never read a byte (the slow readers the
//! server must not buffer for). Prints one JSON line on stdout:
//! `{"http_load":{"clients","seconds","requests","errors","non_200","rps","p50_us","p90_us","p99_us","max_us","mean_us",
//! "sse":{"streams","stalled","events","min_events","errors"}}}`.
//!
//! ```text
//! cargo run --release -p pointfoot --example http_load -- --addr 127.0.0.1:18080 --clients 200 --sse 50 --stalled 10 --seconds 60
//! ```
//!
//! Only 127.0.0.1 is accepted; at most 1000 clients, 1000 streams and 600 s.

use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use tokio::net::TcpStream;

struct Args {
    addr: String,
    clients: usize,
    seconds: f64,
    path: String,
    threads: usize,
    sse: usize,
    stalled: usize,
    rate_hz: f64,
}

fn parse_args() -> Args {
    let mut a = Args {
        addr: "127.0.0.1:8080".into(),
        clients: 50,
        seconds: 60.0,
        path: "/api/v1/status".into(),
        threads: 1,
        sse: 0,
        stalled: 0,
        rate_hz: 20.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--addr" => a.addr = value(),
            "--clients" => a.clients = value().parse().expect("--clients: a count"),
            "--seconds" => a.seconds = value().parse().expect("--seconds: a number"),
            "--path" => a.path = value(),
            "--threads" => a.threads = value().parse().expect("--threads: a count"),
            "--sse" => a.sse = value().parse().expect("--sse: a count"),
            "--stalled" => a.stalled = value().parse().expect("--stalled: a count"),
            "--rate-hz" => a.rate_hz = value().parse().expect("--rate-hz: a number"),
            _ => panic!("unknown argument {flag}"),
        }
    }
    assert!(a.addr.starts_with("127.0.0.1:"), "--addr: loopback (127.0.0.1:PORT) only");
    assert!((1..=1000).contains(&a.clients), "--clients: 1 to 1000");
    assert!(a.sse <= 1000 && a.stalled <= a.sse, "--sse: up to 1000, --stalled: up to --sse");
    assert!((1.0..=200.0).contains(&a.rate_hz), "--rate-hz: 1 to 200");
    assert!(a.seconds > 0.0 && a.seconds <= 600.0, "--seconds: up to 600");
    assert!(a.path.starts_with('/') && !a.path.contains(['\r', '\n', ' ']), "--path: a path");
    a
}

#[derive(Default)]
struct ClientResult {
    requests: u64,
    errors: u64,
    non_200: u64,
}

async fn write_all(s: &TcpStream, mut b: &[u8]) -> std::io::Result<()> {
    while !b.is_empty() {
        s.writable().await?;
        match s.try_write(b) {
            Ok(n) => b = &b[n..],
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Reads one response with a `Content-Length` body; returns its status code.
async fn read_response(s: &TcpStream, buf: &mut Vec<u8>) -> std::io::Result<u16> {
    buf.clear();
    let mut chunk = [0u8; 16 * 1024];
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_owned());
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = std::str::from_utf8(&buf[..end]).map_err(|_| bad("head not UTF-8"))?;
            let status = head
                .split_whitespace()
                .nth(1)
                .and_then(|c| c.parse().ok())
                .ok_or_else(|| bad("no status"))?;
            let len: usize = head
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length").then(|| v.trim().parse().ok())?
                })
                .ok_or_else(|| bad("no content-length"))?;
            let total = end + 4 + len;
            while buf.len() < total {
                s.readable().await?;
                match s.try_read(&mut chunk) {
                    Ok(0) => return Err(bad("closed mid-body")),
                    Ok(n) => buf.extend_from_slice(&chunk[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                    Err(e) => return Err(e),
                }
            }
            return Ok(status);
        }
        s.readable().await?;
        match s.try_read(&mut chunk) {
            Ok(0) => return Err(bad("closed")),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(e),
        }
    }
}

async fn client(addr: String, path: String, until: Instant) -> (ClientResult, Histogram<u64>) {
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
    let mut r = ClientResult::default();
    let req = format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: application/json\r\n\r\n");
    let mut buf = Vec::with_capacity(64 * 1024);
    let mut conn: Option<TcpStream> = None;
    while Instant::now() < until {
        if conn.is_none() {
            match TcpStream::connect(&addr).await {
                Ok(s) => {
                    let _ = s.set_nodelay(true);
                    conn = Some(s);
                }
                Err(_) => {
                    r.errors += 1;
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            }
        }
        let s = conn.as_ref().expect("connected above");
        let t0 = Instant::now();
        let answer = match write_all(s, req.as_bytes()).await {
            Ok(()) => read_response(s, &mut buf).await,
            Err(e) => Err(e),
        };
        match answer {
            Ok(code) => {
                h.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
                r.requests += 1;
                r.non_200 += u64::from(code != 200);
            }
            Err(_) => {
                r.errors += 1;
                conn = None;
            }
        }
    }
    (r, h)
}

/// One telemetry stream until `until`: the events read (none when `stalled`,
/// which holds the connection without reading), or an error.
async fn stream(addr: String, rate_hz: f64, stalled: bool, until: Instant) -> Result<u64, String> {
    let s = TcpStream::connect(&addr).await.map_err(|e| e.to_string())?;
    let req = format!(
        "GET /api/v1/telemetry?rate_hz={rate_hz} HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: text/event-stream\r\n\r\n"
    );
    write_all(&s, req.as_bytes()).await.map_err(|e| e.to_string())?;
    if stalled {
        tokio::time::sleep_until(until.into()).await;
        return Ok(0);
    }
    let needle = b"event: status";
    let (mut events, mut tail, mut chunk) = (0u64, Vec::new(), [0u8; 16 * 1024]);
    while Instant::now() < until {
        match tokio::time::timeout_at(until.into(), s.readable()).await {
            Err(_) => break,
            Ok(r) => r.map_err(|e| e.to_string())?,
        }
        match s.try_read(&mut chunk) {
            Ok(0) => return Err("the server closed the stream".into()),
            Ok(n) => {
                tail.extend_from_slice(&chunk[..n]);
                events += tail.windows(needle.len()).filter(|w| w == needle).count() as u64;
                let keep = tail.len().min(needle.len() - 1);
                tail.drain(..tail.len() - keep);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(events)
}

fn main() {
    let a = parse_args();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(a.threads.max(1))
        .enable_all()
        .build()
        .expect("a tokio runtime");
    let start = Instant::now();
    let until = start + Duration::from_secs_f64(a.seconds);
    let (results, streams) = rt.block_on(async {
        let streams: Vec<_> = (0..a.sse)
            .map(|k| tokio::spawn(stream(a.addr.clone(), a.rate_hz, k < a.stalled, until)))
            .collect();
        let tasks: Vec<_> = (0..a.clients)
            .map(|_| tokio::spawn(client(a.addr.clone(), a.path.clone(), until)))
            .collect();
        let mut out = Vec::new();
        for t in tasks {
            out.push(t.await.expect("a client task"));
        }
        let mut sse = Vec::new();
        for t in streams {
            sse.push(t.await.expect("a stream task"));
        }
        (out, sse)
    });
    let reading = &streams[a.stalled..];
    let events: Vec<u64> = reading.iter().filter_map(|r| r.as_ref().ok().copied()).collect();
    let sse_errors = streams.iter().filter(|r| r.is_err()).count();
    let wall = start.elapsed().as_secs_f64();
    let mut all = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("static bounds");
    let mut total = ClientResult::default();
    for (r, h) in &results {
        all.add(h).expect("same bounds");
        total.requests += r.requests;
        total.errors += r.errors;
        total.non_200 += r.non_200;
    }
    let us = |ns: u64| ns as f64 / 1e3;
    let summary = serde_json::json!({"http_load": {
        "clients": a.clients,
        "seconds": wall,
        "requests": total.requests,
        "errors": total.errors,
        "non_200": total.non_200,
        "rps": total.requests as f64 / wall,
        "p50_us": us(all.value_at_quantile(0.5)),
        "p90_us": us(all.value_at_quantile(0.9)),
        "p99_us": us(all.value_at_quantile(0.99)),
        "max_us": us(all.max()),
        "mean_us": all.mean() / 1e3,
        "sse": {
            "streams": a.sse,
            "stalled": a.stalled,
            "rate_hz": a.rate_hz,
            "events": events.iter().sum::<u64>(),
            "min_events": events.iter().min().copied().unwrap_or(0),
            "errors": sse_errors,
        },
    }});
    println!("{summary}");
}
