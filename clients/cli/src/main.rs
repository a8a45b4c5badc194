//! `pointfootctl`: the command-line client of `pointfoot serve`, over its
//! HTTP API or its Zenoh API (the same resources, `docs/zenoh-api.md`).
//!
//! Exit codes: 0 success, 1 the server refused (its error and detail on
//! stderr), 2 a usage error, 3 a transport failure (connection refused, no
//! reply within `--timeout`).

mod commands;
mod http;
mod output;
mod transport;
mod zenoh;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand, ValueEnum};

use crate::transport::{ClientError, Transport};

/// Where `pointfoot serve` answers HTTP by default.
const DEFAULT_URL: &str = "http://127.0.0.1:8080";

#[derive(Debug, Parser)]
#[command(
    name = "pointfootctl",
    version,
    about = "Drive a pointfoot control server: status, walking, goals, plugins, gait parameters, e-stop",
    after_help = "Exit codes: 0 ok, 1 the server refused the request, 2 usage, 3 transport failure."
)]
pub struct Cli {
    /// Which API to talk to.
    #[arg(long, value_enum, default_value_t = Via::Http, global = true, help_heading = "Global options")]
    via: Via,
    /// The server's HTTP address.
    #[arg(long, env = "POINTFOOT_URL", default_value = DEFAULT_URL, global = true, help_heading = "Global options")]
    url: String,
    /// A Zenoh JSON5 config for the client's session (multicast scouting and gossip are forced off).
    #[arg(long, value_name = "FILE", global = true, help_heading = "Global options")]
    zenoh_config: Option<PathBuf>,
    /// The Zenoh endpoint to connect to [default: tcp/127.0.0.1:7447, or the config file's].
    #[arg(long, value_name = "ENDPOINT", global = true, help_heading = "Global options")]
    connect: Option<String>,
    /// The robot: over HTTP one of the server's robots (`pointfootctl robots`;
    /// default: the server's first), over Zenoh its key namespace [default: hume].
    #[arg(long, value_name = "NAME", global = true, help_heading = "Global options")]
    robot: Option<String>,
    /// API token for mutating requests (HTTP `Authorization: Bearer`, Zenoh attachment `Bearer TOKEN`).
    #[arg(
        long,
        env = "POINTFOOT_API_TOKEN",
        hide_env_values = true,
        global = true,
        help_heading = "Global options"
    )]
    token: Option<String>,
    /// Seconds to wait for a connection and for each answer.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 5.0,
        global = true,
        help_heading = "Global options"
    )]
    timeout: f64,
    /// Print the server's JSON answer (one document; `watch`: one line per refresh).
    #[arg(long, global = true, help_heading = "Global options")]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Via {
    Http,
    Zenoh,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The server's status: mode, phase, CoM, ticks, bridge, plugins, goal.
    Status,
    /// The robots: the server's (HTTP), or every robot server on the Zenoh network.
    Robots,
    /// A live status view, redrawn in place.
    Watch {
        /// Stop after this many refreshes.
        #[arg(long, value_name = "N")]
        count: Option<u64>,
        /// Seconds between refreshes.
        #[arg(long, value_name = "SECONDS", default_value_t = 0.5)]
        interval: f64,
    },
    /// The footstep planner's goal.
    #[command(subcommand)]
    Goal(GoalCommand),
    /// The plugin slots (surface, planner, controller).
    #[command(subcommand)]
    Plugins(PluginsCommand),
    /// The gait parameters of the walking state machine.
    #[command(subcommand)]
    Params(ParamsCommand),
    /// Walking: `start` (lower from the harness, balance, let go, step), `stop`
    /// (step in place where the robot is), `hold` (catch it in the harness);
    /// `status` when omitted.
    Mode {
        #[arg(value_enum)]
        action: Option<ModeAction>,
    },
    /// The e-stop: engage (`on`), release (`off`) or show (`status`, when omitted).
    Estop {
        #[arg(value_enum)]
        action: Option<EstopAction>,
    },
    /// Push the simulated robot now: a force on a link for a while (the
    /// embedded bridge, or an external simulated one over Zenoh).
    #[command(allow_negative_numbers = true)]
    Push {
        /// Force in the world frame, N: FX FY FZ.
        #[arg(num_args = 3, value_names = ["FX", "FY", "FZ"], required = true)]
        force: Vec<f64>,
        /// How long, s (at most 5).
        #[arg(long, value_name = "SECONDS", default_value_t = 0.1)]
        duration: f64,
        /// The link pushed (default: the floating base's).
        #[arg(long, value_name = "LINK")]
        body: Option<String>,
        /// Where on the link, in its frame, m.
        #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"])]
        point: Option<Vec<f64>>,
    },
    /// The server's Prometheus metrics (`--json`: an object name → value).
    Metrics,
}

#[derive(Debug, Subcommand)]
pub enum GoalCommand {
    /// Show the goal.
    Get,
    /// Set a goal: a point X Y (optionally moving at --velocity), or --waypoints FILE.
    #[command(allow_negative_numbers = true)]
    Set {
        /// Goal x, m (world frame).
        #[arg(required_unless_present = "waypoints", conflicts_with = "waypoints")]
        x: Option<f64>,
        /// Goal y, m (world frame).
        #[arg(required_unless_present = "waypoints", conflicts_with = "waypoints")]
        y: Option<f64>,
        /// The goal moves at this velocity, m/s, from now.
        #[arg(long, num_args = 2, value_names = ["VX", "VY"], conflicts_with = "waypoints")]
        velocity: Option<Vec<f64>>,
        /// A JSON file with the waypoint list: [{"t": 0.0, "point": [0.0, 0.0]}, ...] (times in s from now).
        #[arg(long, value_name = "FILE")]
        waypoints: Option<PathBuf>,
    },
    /// Clear the goal.
    Clear,
}

#[derive(Debug, Subcommand)]
pub enum PluginsCommand {
    /// Every slot's plugins, the active one marked, and the active parameters.
    List,
    /// A plugin's parameters: default, range, description.
    Describe { slot: String, name: String },
    /// Swap a slot's plugin (omitted parameters take their defaults).
    Set {
        slot: String,
        name: String,
        /// A parameter, KEY=VALUE; VALUE is JSON when it parses (1.5, true, [0.2,0.17]), else a string.
        #[arg(long = "param", value_name = "KEY=VALUE", conflicts_with = "params")]
        param: Vec<String>,
        /// A JSON file with the parameters object.
        #[arg(long, value_name = "FILE")]
        params: Option<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
pub enum ParamsCommand {
    /// Show the gait parameters.
    Get,
    /// Every gait parameter: type, default, range, description (HTTP only: the
    /// Zenoh API has no schema resource).
    Describe,
    /// Change some gait parameters (the others keep their values).
    Set {
        /// KEY=VALUE; VALUE is JSON when it parses, else a string.
        #[arg(required = true, value_name = "KEY=VALUE")]
        assignments: Vec<String>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeAction {
    /// Lower the robot from the harness, hand it to the balancing controller, let go, step.
    Start,
    /// Step in place where the robot is (the goal becomes its position).
    Stop,
    /// Catch the robot in the harness again.
    Hold,
    /// Show the phase, whether it walks and whether it can.
    Status,
}

impl ModeAction {
    /// The `mode` member of `PUT mode`; `None` for a read.
    pub fn request(self) -> Option<&'static str> {
        match self {
            ModeAction::Start => Some("start"),
            ModeAction::Stop => Some("stop"),
            ModeAction::Hold => Some("hold"),
            ModeAction::Status => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EstopAction {
    On,
    Off,
    Status,
}

fn connect(cli: &Cli) -> Result<Box<dyn Transport>, ClientError> {
    if !(cli.timeout.is_finite() && cli.timeout > 0.0) {
        return Err(ClientError::Usage(format!(
            "--timeout {}: give a positive number of seconds",
            cli.timeout
        )));
    }
    let timeout = Duration::from_secs_f64(cli.timeout);
    // An empty variable in the environment counts as unset.
    let token = cli.token.clone().filter(|t| !t.is_empty());
    let url = if cli.url.is_empty() { DEFAULT_URL } else { cli.url.as_str() };
    Ok(match cli.via {
        Via::Http => Box::new(http::HttpTransport::new(url, cli.robot.as_deref(), token, timeout)?),
        Via::Zenoh => {
            let config =
                zenoh::client_config(cli.zenoh_config.as_deref(), cli.connect.as_deref(), timeout)?;
            let ns = cli.robot.as_deref().unwrap_or("hume");
            Box::new(zenoh::ZenohTransport::open(config, ns, token, timeout)?)
        }
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = connect(&cli).and_then(|t| commands::run(t.as_ref(), &cli.command, cli.json));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
