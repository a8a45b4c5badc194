//! `pointfoot simulate`: open-loop simulation of the bridge's physics without
//! networking, for debugging and cross-checks (MuJoCo, Pinocchio).

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use pointfoot_bridge::Simulator;
use pointfoot_bridge::config::{BridgeConfig, GroundConfig, HarnessMode, Integrator};
use pointfoot_bridge::sea::JointTarget;
use pointfoot_model::config::{Actuator, Feet, Robot, RobotConfig, Sea};
use pointfoot_model::{JointKind, model_from_urdf_file};
use serde::Deserialize;

const AFTER_HELP: &str = "\
STATE.json: {\"q\": [nq], \"v\": [nv]} in the conventions of `pointfoot dynamics`
  (q = [base position, base quaternion x y z w, joints], v = [base linear,
  base angular (both base frame), joint rates]; `pointfoot dynamics --describe`
  prints the joint order).

TORQUES.json: a list of {\"t\": start time, \"tau\": [...]}, each held until the
  next start; one entry per actuator in actuator order (with --config), or
  per movable joint in v order (without).

Without --config every movable joint is an ideal actuator and there are no
feet, so --no-ground and --ideal-actuators are implied. --ideal-actuators
applies the torques at the joints directly: no motor, spring, torque loop,
drive friction or joint stops. With --no-ground --ideal-actuators and no
torques file it is the free passive multibody.

OUTPUT: one JSON object per line, {\"t\", \"q\", \"v\"}, at --rate (and at t = 0).";

#[derive(Debug, Clone, Copy, ValueEnum)]
enum IntegratorArg {
    SemiImplicitEuler,
    Rk4,
}

#[derive(Debug, Args)]
#[command(after_long_help = AFTER_HELP)]
pub struct SimulateArgs {
    /// The robot's URDF (its root gets a free-flyer joint).
    #[arg(long, value_name = "FILE")]
    urdf: PathBuf,
    /// Robot config (feet, actuators, SEA figures); its `urdf` key is ignored in favour of --urdf.
    #[arg(long, value_name = "robot.toml")]
    config: Option<PathBuf>,
    /// Bridge config for contact, terrain, actuator and physics settings (defaults otherwise).
    #[arg(long, value_name = "bridge.toml")]
    bridge_config: Option<PathBuf>,
    /// Initial state.
    #[arg(long, value_name = "STATE.json")]
    initial: PathBuf,
    /// Simulated duration, s.
    #[arg(long)]
    duration: f64,
    /// Physics step, s (default: the bridge config's, 1e-4).
    #[arg(long)]
    dt: Option<f64>,
    /// No terrain at all.
    #[arg(long)]
    no_ground: bool,
    /// Torques straight to the joints (see below).
    #[arg(long)]
    ideal_actuators: bool,
    /// Piecewise-constant torques.
    #[arg(long, value_name = "TORQUES.json")]
    torques: Option<PathBuf>,
    /// Output rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    #[arg(long, value_enum, default_value = "semi-implicit-euler")]
    integrator: IntegratorArg,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    v: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TorqueSegment {
    t: f64,
    tau: Vec<f64>,
}

/// Every movable joint as an ideal actuator, no feet: the bare multibody.
fn bare_robot(urdf: &PathBuf) -> anyhow::Result<Robot> {
    let model = model_from_urdf_file(urdf)?;
    let root = model.frames.first().map(|f| f.name.clone()).context("the URDF has no frames")?;
    let actuators = model
        .joints
        .iter()
        .skip(1)
        .filter(|j| !matches!(j.kind, JointKind::FreeFlyer))
        .map(|j| Actuator {
            joint: j.name.clone(),
            position_limits: [f64::NEG_INFINITY, f64::INFINITY],
            velocity_limit: f64::INFINITY,
            torque_limit: f64::INFINITY,
            sea: Some(Sea {
                stiffness: 1.0,
                rotor_inertia: 1.0,
                damping: 0.0,
                friction: 0.0,
                spring_damping: 0.0,
            }),
            geared: None,
        })
        .collect();
    let config = RobotConfig {
        name: model.name.clone(),
        urdf: urdf.clone(),
        feet: Feet { right: root.clone(), left: root, radius: 0.0 },
        actuators,
        walking: Default::default(),
        simulation: Default::default(),
    };
    Ok(config.bind(model, &urdf.display().to_string())?)
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let mut cfg = match &args.bridge_config {
        Some(p) => BridgeConfig::from_file(p)?,
        None => BridgeConfig::default(),
    };
    let robot = match &args.config {
        Some(path) => {
            let rc = RobotConfig::from_file(path)?;
            let model = model_from_urdf_file(&args.urdf)?;
            rc.bind(model, &path.display().to_string())?
        }
        None => bare_robot(&args.urdf)?,
    };
    let bare = args.config.is_none();
    if let Some(dt) = args.dt {
        if !(dt.is_finite() && dt > 0.0) {
            bail!("--dt: {dt} must be finite and > 0");
        }
        cfg.physics.dt = dt;
        // Keep the torque loop at one tick per physics step.
        cfg.actuators.loop_rate = (1.0 / dt).max(5000.0);
        cfg.timing.control_period = dt;
    }
    if !(args.duration.is_finite() && args.duration >= 0.0) {
        bail!("--duration: {} must be finite and ≥ 0", args.duration);
    }
    if !(args.rate.is_finite() && args.rate > 0.0) {
        bail!("--rate: {} must be finite and > 0", args.rate);
    }
    if args.no_ground || bare {
        cfg.terrain.ground = GroundConfig::None;
        cfg.terrain.boxes.clear();
    }
    cfg.actuators.ideal = args.ideal_actuators || bare;
    // The documented torque source of this command has no joint stops either.
    cfg.physics.joint_stops = !cfg.actuators.ideal;
    cfg.harness.mode = HarnessMode::Free;
    cfg.sensors.noise = false;
    cfg.initial.joints.clear();
    cfg.physics.integrator = match args.integrator {
        IntegratorArg::SemiImplicitEuler => Integrator::SemiImplicitEuler,
        IntegratorArg::Rk4 => Integrator::Rk4,
    };
    let text = std::fs::read_to_string(&args.initial)
        .with_context(|| format!("cannot read {}", args.initial.display()))?;
    let state: State =
        serde_json::from_str(&text).with_context(|| format!("{}", args.initial.display()))?;
    let na = robot.config.actuators.len();
    let mut segments: Vec<TorqueSegment> = match &args.torques {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            serde_json::from_str(&text).with_context(|| format!("{}", p.display()))?
        }
        None => Vec::new(),
    };
    for (i, s) in segments.iter().enumerate() {
        if s.tau.len() != na {
            bail!("torques[{i}].tau: expected {na} entries, got {}", s.tau.len());
        }
        if !s.t.is_finite() || s.tau.iter().any(|x| !x.is_finite()) {
            bail!("torques[{i}]: t and tau must be finite");
        }
    }
    segments.sort_by(|a, b| a.t.total_cmp(&b.t));
    let mut sim = Simulator::new(robot, &cfg)?;
    sim.reset(&state.q, &state.v).context("--initial")?;
    let dt = sim.dt();
    let steps = (args.duration / dt).round() as u64;
    let every = ((1.0 / args.rate) / dt).round().max(1.0) as u64;
    let mut targets = vec![JointTarget::default(); na];
    let mut next_segment = 0;
    let out = std::io::stdout();
    let mut out = BufWriter::new(out.lock());
    let emit = |sim: &Simulator, out: &mut BufWriter<_>| -> anyhow::Result<()> {
        serde_json::to_writer(
            &mut *out,
            &serde_json::json!({"t": sim.time(), "q": sim.q(), "v": sim.v()}),
        )?;
        out.write_all(b"\n")?;
        Ok(())
    };
    emit(&sim, &mut out)?;
    for k in 1..=steps {
        while next_segment < segments.len() && segments[next_segment].t <= sim.time() + 0.5 * dt {
            for (t, &tau) in targets.iter_mut().zip(&segments[next_segment].tau) {
                t.tau = tau;
            }
            sim.set_targets(&targets);
            next_segment += 1;
        }
        sim.step();
        if k % every == 0 || k == steps {
            emit(&sim, &mut out)?;
        }
    }
    out.flush()?;
    Ok(())
}
