//! The machine's own 1 kHz baseline: an empty loop paced exactly like the
//! control loop (sleep until the tick is due, SCHED_FIFO if asked), counting
//! the ticks that start more than one period late. Run beside a benchmark, it
//! tells the misses the machine causes (scheduler, hypervisor) from the ones
//! the control loop causes: an empty loop can only miss because it was not
//! run. Prints one JSON line on stdout:
//! `{"pacer":{"seconds","period_us","priority","ticks","deadline_misses","stalled_ms","jitter_p99_us","jitter_max_us"}}`.
//!
//! ```text
//! cargo run --release -p pointfoot --example pacer -- --seconds 60 --priority 80
//! ```
//!
//! `stalled_ms` sums the lateness of the missed ticks: time the thread was
//! due to run and did not. At most a day (86 400 s), the longest soak.

use std::time::{Duration, Instant};

use pointfoot_server::rt::{TickStats, set_fifo_priority};

fn main() {
    let mut seconds = 60.0_f64;
    let mut period_us = 1000_u64;
    let mut priority = 0_u8;
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().unwrap_or_else(|| fail(&format!("{flag} needs a value")));
        match flag.as_str() {
            "--seconds" => seconds = value.parse().unwrap_or_else(|_| fail("--seconds: a number")),
            "--period-us" => {
                period_us = value.parse().unwrap_or_else(|_| fail("--period-us: an integer"))
            }
            "--priority" => {
                priority = value.parse().unwrap_or_else(|_| fail("--priority: 0-99"));
            }
            _ => fail(&format!("unknown flag {flag} (--seconds, --period-us, --priority)")),
        }
    }
    if !(seconds > 0.0 && seconds <= 86_400.0) {
        fail("--seconds must be in (0, 86400]");
    }
    if !(100..=1_000_000).contains(&period_us) || priority > 99 {
        fail("--period-us must be in [100, 1e6] and --priority in [0, 99]");
    }
    let applied = if priority > 0 {
        match set_fifo_priority(priority) {
            Ok(()) => priority,
            Err(e) => {
                eprintln!("pacer: SCHED_FIFO {priority} refused ({e}); default scheduler");
                0
            }
        }
    } else {
        0
    };
    let period = Duration::from_micros(period_us);
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut stats = TickStats::new();
    let mut stalled = Duration::ZERO;
    let mut next = Instant::now() + period;
    while Instant::now() < end {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        let late = Instant::now().saturating_duration_since(next);
        let missed = late > period;
        if missed {
            stalled += late;
        }
        stats.record(1, late.as_nanos() as u64, missed);
        next += period;
        // As the control loop: after a long stall, restart the schedule.
        if Instant::now() > next + period * 10 {
            next = Instant::now();
        }
    }
    let s = stats.summary();
    println!(
        "{}",
        serde_json::json!({"pacer": {
            "seconds": seconds,
            "period_us": period_us,
            "priority": applied,
            "ticks": s.ticks,
            "deadline_misses": s.deadline_misses,
            "stalled_ms": stalled.as_secs_f64() * 1e3,
            "jitter_p99_us": s.jitter_p99_us,
            "jitter_max_us": s.jitter_max_us,
        }})
    );
}

fn fail(msg: &str) -> ! {
    eprintln!("pacer: {msg}");
    std::process::exit(2)
}
