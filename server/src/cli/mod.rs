//! One module per subcommand; each owns its clap arguments and its `run`;
//! what several share (the run-log flags, the progress bar) is here.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

pub mod bridge;
pub mod dynamics;
pub mod fleet;
pub mod pipwalk;
pub mod plan;
pub mod plot;
pub mod robot;
pub mod serve;
pub mod simulate;
pub mod walk;

/// Run-log flags, shared by `serve` and `walk`.
#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// Record the run to this MCAP file (every tick, plans, footsteps,
    /// events; Foxglove reads it, `pointfoot plot` draws it).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Start a new file (`FILE.1.mcap`, ...) past this size, MB.
    #[arg(long, value_name = "MB", default_value_t = 1024, requires = "record")]
    pub record_max_mb: u64,
    /// Frames the loop can hand the writer ahead of it; a paced loop drops
    /// (and counts) frames beyond, a lockstep one waits.
    #[arg(long, value_name = "FRAMES", default_value_t = pointfoot_server::record::DEFAULT_QUEUE, requires = "record")]
    pub record_queue: usize,
}

impl RecordArgs {
    /// The recorder and the loop's end of it, when `--record` is given.
    pub fn start(
        &self,
        robot: &pointfoot_model::config::Robot,
        info: pointfoot_server::record::RunInfo,
        lockstep: bool,
    ) -> anyhow::Result<
        Option<(pointfoot_server::record::Recorder, pointfoot_server::record::RecordTx)>,
    > {
        let Some(path) = &self.record else { return Ok(None) };
        if self.record_max_mb == 0 {
            anyhow::bail!("--record-max-mb: must be at least 1");
        }
        let options = pointfoot_server::record::RecordOptions {
            path: path.clone(),
            max_bytes: self.record_max_mb.saturating_mul(1 << 20),
            queue: self.record_queue.max(16),
        };
        let started = pointfoot_server::record::Recorder::start(options, robot, info, lockstep)
            .with_context(|| format!("--record {}", path.display()))?;
        Ok(Some(started))
    }
}

/// A progress bar with rate and ETA on stderr when it is a terminal;
/// hidden otherwise (logs and CI stay quiet). `total`: the run's length in
/// `unit`s, when known.
pub fn progress(total: Option<u64>, unit: &str) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = match total {
        Some(n) => indicatif::ProgressBar::new(n),
        None => indicatif::ProgressBar::new_spinner(),
    };
    let template = if total.is_some() {
        format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}}) {{msg}}"
        )
    } else {
        format!("{{elapsed_precise}} {{spinner}} {{pos}} {unit} ({{per_sec}}) {{msg}}")
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}
