//! `pointfoot`: the control server and its tools, one binary with subcommands.

use clap::{Parser, Subcommand};

mod cli;

#[derive(Debug, Parser)]
#[command(
    name = "pointfoot",
    version,
    about = "Point-foot biped control stack: server, simulator and tools"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The control server: 1 kHz loop, plugins, HTTP API; with no flags, Hume on the embedded simulated bridge.
    Serve(cli::serve::ServeArgs),
    /// Rigid-body dynamics of a URDF at given states (mass matrix, RNEA, ABA, Jacobians, CoM), as JSON lines.
    Dynamics(cli::dynamics::DynamicsArgs),
    /// Plan one footstep (CTVR, BRIEF §2) from a JSON request; prints the plan as JSON.
    Plan(cli::plan::PlanArgs),
    /// Step-to-step walking simulation of the PIP alone with a planner plugin in the loop, from a TOML scenario.
    Pipwalk(cli::pipwalk::PipwalkArgs),
    /// The whole robot walking in lockstep (simulated bridge, control stack, planner), from a TOML scenario; prints a JSON summary.
    Walk(cli::walk::WalkArgs),
    /// Many lockstep walks of one scenario over seeds and a parameter grid, on a pool of threads; a JSON line per run and a summary table.
    Fleet(cli::fleet::FleetArgs),
    /// The figures of `walk --plot` from a run log (`--record FILE.mcap` of `walk` or `serve`).
    Plot(cli::plot::PlotArgs),
    /// Open-loop simulation of the bridge's physics (no networking), as JSON lines {t, q, v}.
    Simulate(cli::simulate::SimulateArgs),
    /// The simulated SEA hardware as a Zenoh node (lockstep or real time).
    Bridge(cli::bridge::BridgeArgs),
    /// Robot descriptions: `generate` point-foot bipeds as URDF + TOML with a walking scenario.
    Robot(cli::robot::RobotArgs),
}

/// Logs go to stderr (stdout carries the tools' JSON); `RUST_LOG` overrides the filter.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("warn,pointfoot=info,pointfoot_server=info")
    });
    let _ =
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

fn main() -> std::process::ExitCode {
    init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => cli::serve::run(args),
        Command::Dynamics(args) => cli::dynamics::run(args),
        Command::Plan(args) => cli::plan::run(args),
        Command::Pipwalk(args) => cli::pipwalk::run(args),
        Command::Walk(args) => cli::walk::run(args),
        Command::Fleet(args) => cli::fleet::run(args),
        Command::Plot(args) => cli::plot::run(args),
        Command::Simulate(args) => cli::simulate::run(args),
        Command::Bridge(args) => cli::bridge::run(args),
        Command::Robot(args) => cli::robot::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
