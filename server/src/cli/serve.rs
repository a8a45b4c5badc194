//! `pointfoot serve`: the control server. With no flags: Hume with the
//! simulated bridge in-process (real time, held harness), HTTP on
//! 127.0.0.1:8080. With `[[robots]]` or `--robots`: several robots, each
//! with its own loop, state machine, plugins, goal and status, their
//! loops sharing `control.threads` control threads.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use pointfoot_bridge::{Bridge, BridgeConfig};
use pointfoot_control::tuning::Tuning;
use pointfoot_control::{CONTROLLERS, ControlStack};
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::{PLANNERS, SURFACES};
use pointfoot_server::app::{App, BridgeSink, LinkMonitor};
use pointfoot_server::config::{BridgeMode, ServeConfig};
use pointfoot_server::hardware::{EmbeddedBridge, EmbeddedMonitor};
use pointfoot_server::{http, rt, zenoh_api, zenoh_link};
use zenoh::Wait;

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Server config (TOML); every key is documented with its default in deploy/server.toml.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// HTTP bind address, overriding `http.bind`.
    #[arg(long, value_name = "ADDR:PORT")]
    http: Option<String>,
    /// Bearer token for mutating routes, overriding `http.api_token`.
    #[arg(long, env = "POINTFOOT_API_TOKEN", value_name = "TOKEN", hide_env_values = true)]
    api_token: Option<String>,
    /// The observer's token (reads only), overriding `http.read_token`.
    #[arg(long, env = "POINTFOOT_READ_TOKEN", value_name = "TOKEN", hide_env_values = true)]
    read_token: Option<String>,
    /// Where the robot is: `embedded` (simulated, in this process) or `external` (over Zenoh).
    #[arg(long, value_enum, value_name = "MODE")]
    bridge: Option<BridgeArg>,
    /// Zenoh key namespace of the robot, overriding `robot.namespace` (default: the robot's name).
    #[arg(long, value_name = "NAME")]
    robot: Option<String>,
    /// Several robots on this server, by name (each its Zenoh namespace):
    /// the config's `[[robots]]` entries of those names, or plain ones
    /// (the top-level sections). The first answers the single-robot routes.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    robots: Vec<String>,
    /// Robot config (TOML, naming its URDF), overriding `robot.config`
    /// (default: Hume, built in).
    #[arg(long, value_name = "FILE")]
    robot_config: Option<PathBuf>,
    /// A Zenoh JSON5 config for the server's session, overriding `zenoh.config`.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Endpoint the server's Zenoh session listens on, overriding `zenoh.listen` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    zenoh_listen: Vec<String>,
    /// Serve the dashboard's files from this directory instead of the ones
    /// built in (to edit the page without a rebuild).
    #[arg(long, value_name = "DIR")]
    dashboard_dir: Option<PathBuf>,
    /// State file kept across restarts (plugins, gait, goal), overriding `state.file`.
    #[arg(long, value_name = "FILE")]
    state_file: Option<PathBuf>,
    #[command(flatten)]
    record: super::RecordArgs,
}

/// Restores the state file, if there is one, then keeps it from now on.
/// The robot comes up holding whatever the file says: the mode is not kept.
fn restore_state(app: &App, path: &std::path::Path) -> anyhow::Result<()> {
    use pointfoot_server::persist::Saved;
    if let Some(saved) = Saved::load(path, &app.robot.config.name)? {
        app.restore(&saved).map_err(|e| {
            anyhow::anyhow!(
                "state file {}: {}: {} (remove it to start from the config alone)",
                path.display(),
                e.body.field.unwrap_or_default(),
                e.body.detail
            )
        })?;
        tracing::info!(path = %path.display(), "state restored");
    }
    app.set_state_file(path.to_owned());
    Ok(())
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum BridgeArg {
    Embedded,
    External,
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let file = args.config.as_ref().map_or("command line".to_owned(), |p| p.display().to_string());
    let mut cfg = match &args.config {
        Some(path) => ServeConfig::from_file(path)?,
        None => ServeConfig::default(),
    };
    if let Some(bind) = args.http {
        cfg.http.bind = bind;
    }
    if let Some(file) = args.state_file {
        cfg.state.file = file;
    }
    if let Some(token) = args.api_token {
        cfg.http.api_token = token;
    }
    if let Some(token) = args.read_token {
        cfg.http.read_token = token;
    }
    if let Some(b) = args.bridge {
        cfg.bridge.mode = match b {
            BridgeArg::Embedded => BridgeMode::Embedded,
            BridgeArg::External => BridgeMode::External,
        };
    }
    if let Some(r) = args.robot_config {
        cfg.robot.config = r;
    }
    if let Some(z) = args.zenoh_config {
        cfg.zenoh.config = z;
    }
    if !args.zenoh_listen.is_empty() {
        cfg.zenoh.listen = args.zenoh_listen;
    }
    if !args.robots.is_empty() {
        if args.robot.is_some() {
            anyhow::bail!(
                "--robot names the one robot's namespace; with --robots each name is its robot's namespace"
            );
        }
        // A name the config lists keeps its entry; another is a plain one.
        let listed = std::mem::take(&mut cfg.robots);
        cfg.robots = args
            .robots
            .iter()
            .map(|name| {
                listed
                    .iter()
                    .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(name))
                    .cloned()
                    .unwrap_or_else(|| {
                        toml::Table::from_iter([(
                            "name".to_owned(),
                            toml::Value::String(name.clone()),
                        )])
                    })
            })
            .collect();
    } else if let Some(ns) = args.robot {
        if !cfg.robots.is_empty() {
            anyhow::bail!("--robot names the one robot's namespace; {file} lists [[robots]]");
        }
        cfg.robot.namespace = ns;
    }
    cfg.validate("command line")?;
    let default_name =
        if cfg.robots.is_empty() { cfg.load_robot()?.config.name } else { String::new() };
    let robots = cfg.robot_configs(&file, &default_name)?;
    let several = robots.len() > 1;
    // One session for the robots' links and their APIs; it listens where
    // bridges and clients connect.
    let zcfg = zenoh_link::server_zenoh_config(&cfg.zenoh.config, &cfg.zenoh.listen)?;
    let session = zenoh::open(zcfg).wait().map_err(|e| {
        anyhow::anyhow!("opening the Zenoh session (zenoh.listen {:?}): {e}", cfg.zenoh.listen)
    })?;
    let mut parts = Vec::new();
    let mut members = Vec::new();
    for (name, rcfg) in robots {
        let what = if several { format!("robot {name}") } else { "robot".to_owned() };
        let (p, m) =
            prepare(name, rcfg, &session, &args.record, several).with_context(|| what.clone())?;
        parts.push(p);
        members.push(m);
    }
    let threads = cfg.control_threads(members.len());
    let handles = rt::spawn_pool(members, threads)?;
    let mut apps = Vec::new();
    for (p, handle) in parts.into_iter().zip(handles) {
        let name = p.name.clone();
        let app = p
            .app(handle, &session, args.dashboard_dir.as_deref())
            .with_context(|| if several { format!("robot {name}") } else { "robot".to_owned() })?;
        apps.push(app);
    }
    let runtime =
        tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let mut zenoh_apis = Vec::new();
    for app in &apps {
        zenoh_apis.push(zenoh_api::serve(
            &session,
            &app.namespace,
            app.clone(),
            runtime.handle(),
            cfg.zenoh.status_period(),
        )?);
    }
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(&cfg.http.bind)
            .await
            .with_context(|| format!("binding HTTP to {}", cfg.http.bind))?;
        let names: Vec<String> =
            apps.iter().map(|a| format!("{} ({}/ctl/server/**)", a.name, a.namespace)).collect();
        eprintln!(
            "pointfoot serve: HTTP and the dashboard on http://{}, Zenoh on {:?}; robots: {} on {threads} control thread(s)",
            listener.local_addr()?,
            cfg.zenoh.listen,
            names.join(", "),
        );
        axum::serve(listener, http::fleet_router(apps.clone()))
            .with_graceful_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await?;
        anyhow::Ok(())
    })?;
    drop(zenoh_apis);
    for app in &apps {
        app.stop();
    }
    Ok(())
}

/// One robot, built up to its control loop: what its `App` is made of once
/// the loop runs.
struct Prepared {
    name: String,
    cfg: ServeConfig,
    robot: pointfoot_model::config::Robot,
    gait: pointfoot_control::walking::GaitParams,
    terrain: (pointfoot_server::api::PluginSpecBody, Arc<dyn pointfoot_plugins::HeightSurface>),
    estop: Arc<dyn BridgeSink>,
    monitor: Arc<dyn LinkMonitor>,
    controller_spec: pointfoot_server::api::PluginSpecBody,
    recorder: Option<pointfoot_server::record::Recorder>,
    lockstep: bool,
}

/// Builds robot `name` from its config: the robot, its link (an embedded
/// bridge or one over `session`), its control stack and run log.
fn prepare(
    name: String,
    mut cfg: ServeConfig,
    session: &zenoh::Session,
    record: &super::RecordArgs,
    several: bool,
) -> anyhow::Result<(Prepared, rt::PoolMember)> {
    let robot = cfg.load_robot()?;
    let tuning = Tuning::for_robot(&robot)?;
    let gait = cfg.gait(&tuning, "server config")?;
    // Omitted plugin parameters take the robot's figures (its CoM height, gains).
    let (terrain_spec, world) = cfg.terrain()?;
    // Over a terrain, the CoM surface is the terrain raised by the CoM
    // height unless the config names one.
    if cfg.plugins.surface == pointfoot_server::config::PluginsSection::default().surface {
        cfg.plugins.surface =
            pointfoot_server::walk::scenario::raised(&terrain_spec, tuning.com_height)
                .context("terrain")?;
    }
    cfg.plugins.surface = cfg.plugins.surface.with_robot_defaults(&SURFACES, &tuning.surface());
    cfg.plugins.planner = cfg.plugins.planner.with_robot_defaults(&PLANNERS, &tuning.planner);
    cfg.plugins.controller =
        cfg.plugins.controller.with_robot_defaults(&CONTROLLERS, &tuning.controllers());
    let namespace = cfg.robot.namespace.clone();
    if !pointfoot_bridge::keys::valid_namespace(&namespace) {
        anyhow::bail!("robot.namespace: \"{namespace}\" is not a valid Zenoh key prefix");
    }
    let (hardware, estop, monitor): (
        Box<dyn rt::Hardware>,
        Arc<dyn BridgeSink>,
        Arc<dyn LinkMonitor>,
    ) = match cfg.bridge.mode {
        BridgeMode::Embedded => {
            // The robot's simulation figures, under the bridge config's.
            let base = BridgeConfig::for_robot(&robot)?;
            let mut bridge_cfg = if cfg.bridge.config.as_os_str().is_empty() {
                base
            } else {
                BridgeConfig::from_file_over(&cfg.bridge.config, &base)?
            };
            if cfg.has_terrain() {
                // The simulated ground is the terrain; the robot hangs above it.
                bridge_cfg.terrain.ground = pointfoot_server::walk::scenario::GroundMap::default()
                    .ground(world.as_ref())?;
                let [x, y, z] = &mut bridge_cfg.initial.base_position;
                *z += world.height(*x, *y);
            }
            let bridge = Bridge::new(robot.clone(), &bridge_cfg)?;
            let (hw, estop) = EmbeddedBridge::new(bridge, &robot, cfg.bridge.timing);
            (Box::new(hw), Arc::new(estop), Arc::new(EmbeddedMonitor(cfg.bridge.timing)))
        }
        BridgeMode::External => {
            let (hw, estop, monitor) =
                zenoh_link::connect(session.clone(), &namespace, &robot, cfg.bridge.timing)?;
            (Box::new(hw), Arc::new(estop), Arc::new(monitor))
        }
    };
    let spec = &cfg.plugins.controller;
    let controller = CONTROLLERS
        .build(&PluginSpec::with_params(&spec.kind, spec.params.clone()))
        .context("plugins.controller")?;
    let controller_spec = pointfoot_server::api::PluginSpecBody {
        kind: spec.kind.clone(),
        params: controller.params(),
    };
    let lockstep = hardware.timing() == rt::Timing::Lockstep;
    let stack = ControlStack::new(
        robot.clone(),
        controller,
        gait,
        Arc::from(SURFACES.build(&PluginSpec::with_params(
            &cfg.plugins.surface.kind,
            cfg.plugins.surface.params.clone(),
        ))?),
        world.clone(),
    )
    .context("plugins.controller")?;
    let info = pointfoot_server::record::RunInfo {
        source: "serve".into(),
        robot: robot.config.name.clone(),
        joints: robot.config.actuators.iter().map(|a| a.joint.clone()).collect(),
        surface: serde_json::to_value(&cfg.plugins.surface)?,
        terrain: serde_json::to_value(&terrain_spec)?,
        t_reversal: gait.t_reversal,
        // The config as run, without its secret.
        config: {
            let mut shown = cfg.clone();
            shown.http.api_token = String::new();
            shown.http.read_token = String::new();
            serde_json::to_value(&shown)?
        },
    };
    // Several robots record side by side: FILE.mcap becomes FILE.<name>.mcap.
    let record = if several && let Some(path) = &record.record {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let mut r = record.clone();
        r.record = Some(path.with_file_name(format!("{stem}.{name}.mcap")));
        r
    } else {
        record.clone()
    };
    let (recorder, record_tx) = match record.start(&robot, info, lockstep)? {
        Some((r, tx)) => (Some(r), Some(tx)),
        None => (None, None),
    };
    let member = rt::PoolMember { hardware, stack, config: cfg.loop_config(), record: record_tx };
    let prepared = Prepared {
        name,
        cfg,
        robot,
        gait,
        terrain: (terrain_spec, world),
        estop,
        monitor,
        controller_spec,
        recorder,
        lockstep,
    };
    Ok((prepared, member))
}

impl Prepared {
    /// The robot's application state around its running loop, its planning
    /// service started and its state file restored.
    fn app(
        self,
        handle: rt::LoopHandle,
        session: &zenoh::Session,
        dashboard_dir: Option<&std::path::Path>,
    ) -> anyhow::Result<Arc<App>> {
        let cfg = &self.cfg;
        let token = (!cfg.http.api_token.is_empty()).then(|| cfg.http.api_token.clone());
        let mut app = App::new(
            self.robot,
            handle,
            self.controller_spec,
            cfg.plugins.surface.clone(),
            cfg.plugins.planner.clone(),
            self.estop,
            self.monitor,
            token,
            Some(session.clone()),
        )
        .map_err(|e| anyhow::anyhow!("{}: {}", e.body.field.unwrap_or_default(), e.body.detail))?;
        app.set_name(self.name, cfg.robot.namespace.clone());
        app.set_plan_deadline(std::time::Duration::from_secs_f64(cfg.control.plan_deadline));
        app.set_lockstep(self.lockstep);
        app.set_gait_initial(self.gait);
        app.set_read_token((!cfg.http.read_token.is_empty()).then(|| cfg.http.read_token.clone()));
        app.set_terrain(self.terrain.0, self.terrain.1);
        if let Some(r) = self.recorder {
            app.set_recorder(r);
        }
        if let Some(dir) = dashboard_dir {
            if !dir.join("index.html").is_file() {
                anyhow::bail!("--dashboard-dir {}: no index.html there", dir.display());
            }
            app.dashboard = pointfoot_server::dashboard::Assets::Dir(dir.to_owned());
        }
        let app = Arc::new(app);
        app.start_service().context("starting the planning service")?;
        if !cfg.state.file.as_os_str().is_empty() {
            restore_state(&app, &cfg.state.file)?;
        }
        Ok(app)
    }
}
