//! `pointfoot fleet FLEET.toml`: many lockstep walks over seeds and a
//! parameter grid (`pointfoot_server::walk::fleet`). One JSON line per run
//! on stdout as it ends; the summary table (Markdown) and the throughput on
//! stderr, or into `--table FILE`.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use pointfoot_server::walk::fleet::{self, Fleet};

#[derive(Debug, Args)]
pub struct FleetArgs {
    /// The fleet (TOML): `scenario`, `seeds`, `[set]`, `[grid]`; docs/fleet/README.md.
    pub fleet: PathBuf,
    /// Threads (default: the fleet's `jobs`, else the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Robots one thread ticks in turn, a control period each per round
    /// (default: the fleet's `batch`, else 1: one after the other).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Set a scenario key in every run (`steps=50`); repeatable; over `[set]`.
    #[arg(long, value_name = "KEY=VALUE", value_parser = fleet::parse_set)]
    pub set: Vec<(String, toml::Value)>,
    /// The seeds, over the fleet's `seeds`: `1..10` (inclusive) or `1,4,9`.
    #[arg(long, value_name = "SEEDS", value_parser = fleet::parse_seeds)]
    pub seeds: Option<fleet::Seeds>,
    /// List the runs and their `pointfoot walk` commands; run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Also write the summary table (Markdown) into this file.
    #[arg(long, value_name = "FILE")]
    pub table: Option<PathBuf>,
    /// Also write the fleet's totals (runs, threads, wall and robot time, steps) as JSON into this file.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

pub fn run(args: FleetArgs) -> Result<()> {
    let mut f = Fleet::from_file(&args.fleet)?;
    for (key, value) in &args.set {
        f.set(key, value.clone()).with_context(|| format!("--set {key}"))?;
    }
    if let Some(seeds) = args.seeds {
        f.spec.seeds = Some(seeds);
    }
    let runs = f.runs()?;
    if args.dry_run {
        for run in &runs {
            println!("{}\t{}", run.label(), f.reproduce(run));
        }
        return Ok(());
    }
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let jobs = args.jobs.or(f.spec.jobs).unwrap_or(cores);
    let batch = args.batch.or(f.spec.batch).unwrap_or(1);
    if jobs == 0 || batch == 0 {
        bail!("--jobs and --batch: at least 1");
    }
    if batch > fleet::MAX_BATCH {
        bail!("--batch {batch}: at most {} robots per thread", fleet::MAX_BATCH);
    }
    let stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    // Ctrl-C ends the fleet with the runs it has: their lines and the table.
    ctrlc_stop(stop);
    let bar = super::progress(Some(runs.len() as u64), "runs");
    let stdout = std::io::stdout();
    let (outcomes, report) = f.run(runs, jobs, batch, stop, |o| {
        let mut out = stdout.lock();
        if let Ok(line) = serde_json::to_string(o) {
            let _ = writeln!(out, "{line}");
            let _ = out.flush();
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    let table = fleet::table(&outcomes);
    eprint!("{table}");
    eprintln!(
        "fleet: {} runs ({} failed) on {} thread(s), {} robot(s) each in turn: {:.1} s of robot time in {:.1} s wall, {:.1}× real time per thread, {:.0} steps/s",
        report.runs,
        report.failed,
        report.jobs,
        report.batch,
        report.robot_s,
        report.wall_s,
        report.real_time_per_thread(),
        report.steps as f64 / report.wall_s.max(1e-9),
    );
    if let Some(path) = &args.table {
        std::fs::write(path, &table).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.report {
        let mut v = serde_json::to_value(report)?;
        v["real_time_per_thread"] = report.real_time_per_thread().into();
        std::fs::write(path, serde_json::to_string_pretty(&v)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if stop.load(Ordering::Relaxed) {
        bail!("stopped by a signal after {} runs", report.runs);
    }
    Ok(())
}

/// SIGINT/SIGTERM set `stop` (the runs then end with what they have).
fn ctrlc_stop(stop: &'static AtomicBool) {
    let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() else { return };
    std::thread::spawn(move || {
        rt.block_on(async {
            let _ = tokio::signal::ctrl_c().await;
            stop.store(true, Ordering::Relaxed);
        });
    });
}
