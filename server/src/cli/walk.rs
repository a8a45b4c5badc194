//! `pointfoot walk SCENARIO.toml`: the whole robot in lockstep, one process,
//! no network (`pointfoot_server::walk`); prints one JSON summary and, with
//! `--plot DIR`, the figures.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use pointfoot_server::walk::{self, Scenario};
use serde_json::Value;

#[derive(Debug, Args)]
pub struct WalkArgs {
    /// The scenario (TOML); docs/walking.md lists its keys.
    pub scenario: PathBuf,
    /// Override the scenario's step count.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Override the scenario's duration, s of robot time.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Set a scenario key: a dotted path and a TOML value (`gait.lift=0.2`,
    /// `push.0.force=[60.0, 0.0, 0.0]`, `controller.kind=wbic`); repeatable.
    #[arg(long, value_name = "KEY=VALUE", value_parser = walk::fleet::parse_set)]
    pub set: Vec<(String, toml::Value)>,
    /// Override the scenario's planner (`kind`, default parameters).
    #[arg(long, value_name = "KIND")]
    pub planner: Option<String>,
    /// Override the scenario's whole-body controller (`kind`, the robot's parameters).
    #[arg(long, value_name = "KIND")]
    pub controller: Option<String>,
    /// Torque-source actuators instead of the SEAs (the bridge's `actuators.ideal`).
    #[arg(long)]
    pub ideal_actuators: bool,
    /// Write the figures (phase portraits, footsteps, CoM height, torques) into this directory.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Write one JSON line per step (plan, landing, CoM at the switch, reversal times).
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Pretty-print the summary.
    #[arg(long)]
    pub pretty: bool,
    #[command(flatten)]
    pub record: super::RecordArgs,
}

pub fn run(args: WalkArgs) -> Result<()> {
    let (mut scenario, dir) = Scenario::from_file_with(&args.scenario, &args.set)?;
    if let Some(n) = args.steps {
        scenario.steps = Some(n);
    }
    if let Some(d) = args.duration {
        scenario.duration = Some(d);
    }
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    if let Some(kind) = args.planner {
        scenario.planner = pointfoot_server::api::PluginSpecBody { kind, params: Value::Null };
    }
    if let Some(kind) = args.controller {
        scenario.controller = pointfoot_server::api::PluginSpecBody { kind, params: Value::Null };
    }
    if args.ideal_actuators {
        let bridge = scenario.bridge.get_or_insert_with(toml::Table::new);
        let actuators =
            bridge.entry("actuators").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = actuators {
            t.insert("ideal".into(), toml::Value::Boolean(true));
        }
    }
    let resolved = scenario.resolve(&dir)?;
    // The scenario as written, and what the command line changed.
    let scenario_text = serde_json::json!({
        "file": args.scenario.display().to_string(),
        "text": std::fs::read_to_string(&args.scenario).unwrap_or_default(),
        "seed": resolved.scenario.seed,
        "steps": resolved.scenario.steps,
        "duration": resolved.scenario.duration,
        "planner": &resolved.scenario.planner,
        "controller": &resolved.scenario.controller,
        "ideal_actuators": args.ideal_actuators,
        "set": args.set.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>(),
    });
    let info = pointfoot_server::record::RunInfo {
        source: "walk".into(),
        robot: resolved.robot.config.name.clone(),
        joints: resolved.robot.config.actuators.iter().map(|a| a.joint.clone()).collect(),
        surface: serde_json::to_value(&resolved.surface_spec)?,
        terrain: serde_json::to_value(&resolved.terrain_spec)?,
        t_reversal: resolved.gait.t_reversal,
        config: scenario_text,
    };
    let mut recording = args.record.start(&resolved.robot, info, true)?;
    let bar = super::progress(resolved.scenario.steps, "steps");
    let mut report = |steps: u64, t: f64| {
        bar.set_position(steps);
        bar.set_message(format!("t = {t:.1} s"));
    };
    let hooks =
        walk::Hooks { record: recording.as_mut().map(|(_, tx)| tx), progress: Some(&mut report) };
    let result = walk::run_with(&resolved, hooks)?;
    bar.finish_and_clear();
    if let Some((recorder, _)) = recording {
        let v = recorder.finish()?;
        eprintln!(
            "recorded {} ticks and {} events into {} ({} file(s), {:.1} MB, {} dropped)",
            v.frames,
            v.events,
            v.path,
            v.files,
            v.bytes as f64 / 1e6,
            v.dropped
        );
    }
    if let Some(t) = result.summary.left_ground_map {
        eprintln!(
            "warning: the robot left the terrain's ground map (±{} m) at t = {t:.2} s; past it the simulated ground is the map's edge (scenario `ground_map`)",
            resolved.ground_map.unwrap_or_default()
        );
    }
    if let Some(dir) = &args.plot {
        walk::plot::write(dir, &result.trace, resolved.surface.as_ref(), resolved.world.as_ref())
            .with_context(|| format!("writing the figures into {}", dir.display()))?;
    }
    if let Some(path) = &args.trace {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        );
        for step in &result.trace.steps {
            serde_json::to_writer(&mut out, step)?;
            writeln!(out)?;
        }
    }
    let text = if args.pretty {
        serde_json::to_string_pretty(&result.summary)?
    } else {
        serde_json::to_string(&result.summary)?
    };
    println!("{text}");
    Ok(())
}
