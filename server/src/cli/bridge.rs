//! `pointfoot bridge`: the simulated SEA hardware as a Zenoh node.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::{BridgeConfig, TimingMode};
use pointfoot_bridge_node::{BridgeNode, namespace};
use pointfoot_model::config::Robot;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    Lockstep,
    Realtime,
}

#[derive(Debug, Args)]
pub struct BridgeArgs {
    /// Bridge config (TOML; every key documented in deploy/bridge.toml). Defaults when omitted.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Zenoh namespace (default: the config's, else the robot name).
    #[arg(long, value_name = "NAME")]
    robot: Option<String>,
    /// Override the timing mode.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Stop after this many seconds of wall time (default: until Ctrl-C).
    #[arg(long, value_name = "SECONDS")]
    run_for: Option<f64>,
}

pub fn run(args: BridgeArgs) -> anyhow::Result<()> {
    // The robot's simulation figures (its `[simulation]`, or scaled from
    // its model), under the file's.
    let mut cfg = match &args.config {
        Some(p) => {
            let path = BridgeConfig::robot_path(p)?;
            let robot = Robot::load(&path).with_context(|| format!("robot {}", path.display()))?;
            BridgeConfig::from_file_over(p, &BridgeConfig::for_robot(&robot)?)?
        }
        None => {
            let path = PathBuf::from("deploy/robots/hume/hume.toml");
            let robot = Robot::load(&path).with_context(|| format!("robot {}", path.display()))?;
            BridgeConfig { robot: path, ..BridgeConfig::for_robot(&robot)? }
        }
    };
    if let Some(m) = args.mode {
        cfg.timing.mode = match m {
            ModeArg::Lockstep => TimingMode::Lockstep,
            ModeArg::Realtime => TimingMode::Realtime,
        };
    }
    if let Some(ns) = &args.robot {
        cfg.network.namespace = ns.clone();
    }
    let bridge =
        Bridge::from_config(&cfg).with_context(|| format!("robot {}", cfg.robot.display()))?;
    let ns = namespace(&cfg, &bridge);
    let node = BridgeNode::start(bridge, &cfg, &ns)?;
    eprintln!(
        "bridge: namespace {ns}, {:?} mode, listening on {:?}, connecting to {:?}",
        cfg.timing.mode, cfg.network.listen, cfg.network.connect
    );
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    rt.block_on(async {
        match args.run_for {
            Some(s) => {
                tokio::select! {
                    _ = tokio::time::sleep(std::time::Duration::from_secs_f64(s.max(0.0))) => {}
                    _ = tokio::signal::ctrl_c() => {}
                }
            }
            None => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    });
    node.stop()?;
    Ok(())
}
