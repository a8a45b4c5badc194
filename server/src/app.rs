//! The server's non-real-time side: it owns the control loop's handle, the
//! plugin slots, the goal and the gait parameters, serves the loop's
//! footstep plan requests on a planning service thread (goal added, active
//! surface and planner, deadline and LIPM fallback), keeps the walk log from
//! the state machine's events, and answers the API (HTTP and Zenoh call the
//! same methods). Locks here are ordinary mutexes: the real-time thread
//! never takes them.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pointfoot_bridge::wire::Disturbance;
use pointfoot_control::CONTROLLERS;
use pointfoot_control::stack::check_stack_command;
use pointfoot_control::tuning::Tuning;
use pointfoot_control::walking::{Event, GaitParams, ModeCommand, PlanTicket};
use pointfoot_model::config::Robot;
use pointfoot_plugins::pip;
use pointfoot_plugins::planner::PlanRequest;
use pointfoot_plugins::registry::{PluginSpec, Registry};
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS, PluginError, SURFACES};
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::api::{
    ErrorBody, FallView, FootstepView, Goal, ModeRequest, ModeView, PlanBody, PluginInfo,
    PluginSpecBody, PushBody, SlotView, SwapResult,
};
use crate::planning::{PlanOutcome, PlanSource, PlanningWorker};
use crate::record::Recorder;
use crate::remote_planner::{self, RemoteCall, RemotePlanner};
use crate::rt::{LoopHandle, LoopStatus, PlanLink, PlanReply, SwapError, TickSummary, Update};

/// Touchdowns kept in the walk log (and shown in the status).
pub const FOOTSTEP_HISTORY: usize = 32;

/// What the state machine's events told the application.
#[derive(Debug, Default)]
struct WalkLog {
    footsteps: VecDeque<FootstepView>,
    falls: u64,
    last_fall: Option<FallView>,
    events: u64,
}

/// The three plugin slots.
pub const SLOTS: [&str; 3] = ["surface", "planner", "controller"];

/// An API error: an HTTP status and the JSON body.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: u16,
    pub body: ErrorBody,
}

impl ApiError {
    pub fn new(status: u16, error: &str, detail: impl Into<String>, field: Option<String>) -> Self {
        ApiError { status, body: ErrorBody { error: error.into(), detail: detail.into(), field } }
    }
    pub fn field(field: impl Into<String>, detail: impl Into<String>) -> Self {
        Self::new(422, "invalid_field", detail, Some(field.into()))
    }

    /// A parameter set's error with the field named at the top level (the
    /// gait parameters are the body itself, not a plugin's `params`).
    pub fn from_params(e: PluginError) -> Self {
        let detail = e.to_string();
        match e {
            PluginError::UnknownParam { field, .. } => {
                ApiError::new(422, "unknown_field", detail, Some(field))
            }
            PluginError::InvalidParam { field, .. } => {
                ApiError::new(422, "invalid_field", detail, Some(field))
            }
            _ => ApiError::new(422, "invalid_field", detail, None),
        }
    }
}

impl From<PluginError> for ApiError {
    fn from(e: PluginError) -> Self {
        let detail = e.to_string();
        match e {
            PluginError::UnknownKind { .. } => {
                ApiError::new(404, "unknown_plugin", detail, Some("kind".into()))
            }
            PluginError::UnknownParam { field, .. } => {
                ApiError::new(422, "unknown_field", detail, Some(format!("params.{field}")))
            }
            PluginError::InvalidParam { field, .. } => {
                ApiError::new(422, "invalid_field", detail, Some(format!("params.{field}")))
            }
            _ => ApiError::new(422, "invalid_field", detail, Some("params".into())),
        }
    }
}

/// Where e-stop commands and run-time disturbances go: straight to the
/// robot's bridge, not through the control loop's command path.
pub trait BridgeSink: Send + Sync {
    fn estop(&self, engaged: bool) -> Result<(), String>;
    /// A disturbance of the simulated robot (a push), already validated.
    fn disturb(&self, disturbance: Disturbance) -> Result<(), String>;
}

/// What the server knows about its robot link.
pub trait LinkMonitor: Send + Sync {
    /// Whether the robot side is alive (liveliness, or an in-process bridge).
    fn alive(&self) -> bool;
    /// `embedded` or `external`, and the timing mode.
    fn describe(&self) -> Value;
    /// What the link counted (nothing for an in-process bridge).
    fn counters(&self) -> LinkCounters {
        LinkCounters::default()
    }
}

/// A link's counts, for `/metrics`: what the server saw of the robot's
/// states, and the robot side's own counts when it reports them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkCounters {
    /// States that did not parse or did not fit the robot.
    pub states_malformed: u64,
    /// States at or below the newest `seq` already taken (duplicated or overtaken).
    pub states_stale: u64,
    /// Gaps in the states' `seq` (lost, or overtaken and then stale).
    pub states_lost: u64,
    /// The bridge node's newest [`BridgeStats`](pointfoot_bridge::wire::BridgeStats).
    pub bridge: Option<pointfoot_bridge::wire::BridgeStats>,
}

/// The planner slot holds an in-process planner or a remote one.
#[derive(Debug, Clone)]
enum Planner {
    Local(Arc<dyn FootstepPlanner>),
    Remote(Arc<RemotePlanner>),
}

struct Slots {
    surface: (PluginSpecBody, Arc<dyn HeightSurface>),
    planner: (PluginSpecBody, Planner),
    controller: PluginSpecBody,
}

#[derive(Debug, Default)]
pub struct Counters {
    pub http_requests: AtomicU64,
    pub swaps_applied: AtomicU64,
    pub swaps_refused: AtomicU64,
    pub planner_fallbacks: AtomicU64,
    /// Plans the service answered for the walking state machine.
    pub walk_plans: AtomicU64,
    pub zenoh_requests: AtomicU64,
    pub zenoh_rejected: AtomicU64,
    /// Pushes sent to the robot's bridge.
    pub pushes: AtomicU64,
    /// State file writes, and the ones that failed.
    pub state_writes: AtomicU64,
    pub state_write_failures: AtomicU64,
    /// Mutating requests refused for a missing or wrong token.
    pub http_unauthorized: AtomicU64,
    pub zenoh_unauthorized: AtomicU64,
    /// Rejections worth a log line (bad tokens, bad Zenoh requests), at most one a second.
    pub rejection_log: LogLimiter,
}

/// Lets a log line through at most once a second, and says how many it
/// held back since the last one: a flood of bad requests is counted in
/// full but cannot flood the log.
#[derive(Debug)]
pub struct LogLimiter {
    interval: Duration,
    epoch: Instant,
    /// When the last line went out, ns since `epoch` (0: never).
    last_ns: AtomicU64,
    held: AtomicU64,
}

impl Default for LogLimiter {
    fn default() -> Self {
        LogLimiter::new(Duration::from_secs(1))
    }
}

impl LogLimiter {
    pub fn new(interval: Duration) -> Self {
        LogLimiter {
            interval,
            epoch: Instant::now(),
            last_ns: AtomicU64::new(0),
            held: AtomicU64::new(0),
        }
    }

    /// `Some(lines held back since the last one)` when a line may go out now.
    pub fn allow(&self) -> Option<u64> {
        let now = self.epoch.elapsed().as_nanos() as u64 + 1;
        let last = self.last_ns.load(Ordering::Relaxed);
        let due = last == 0 || now - last >= self.interval.as_nanos() as u64;
        if due
            && self.last_ns.compare_exchange(last, now, Ordering::AcqRel, Ordering::Relaxed).is_ok()
        {
            return Some(self.held.swap(0, Ordering::AcqRel));
        }
        self.held.fetch_add(1, Ordering::Relaxed);
        None
    }
}

/// The `/status` body.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct StatusResponse {
    /// `starting`, `active` or `safe`.
    pub mode: String,
    /// Why the loop is in safe mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safe_reason: Option<String>,
    /// The walking state machine's phase (`held`, `lowering`, `handover`,
    /// `releasing`, `dual_support`, `support_to_lift`, `lift`, `land`,
    /// `land_to_support`, `fallen`, `catching`).
    pub phase: String,
    /// The robot balances on its own feet (a step phase).
    pub walking: bool,
    /// The stance foot of the current or coming single support.
    pub stance: String,
    /// Steps (touchdowns) since the server started.
    pub steps: u64,
    /// The controller in the slot can walk (`mode start`).
    pub can_walk: bool,
    /// The last fall: robot time, reason, CoM, torso tilt.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fall: Option<FallView>,
    /// The newest touchdowns, oldest first: where the foot was to land and where it did.
    pub footsteps: Vec<FootstepView>,
    /// The swing foot's landing target, while one is set (estimator frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landing_target: Option<[f64; 3]>,
    pub estop: bool,
    pub uptime_s: f64,
    #[schema(value_type = Object)]
    pub ticks: TickSummary,
    pub safe_entries: u64,
    /// At the last safe-mode entry: time since the last fresh sample, ms.
    pub safe_entry_after_fresh_ms: f64,
    pub plugins: Vec<PluginSpecBody>,
    #[schema(value_type = Object)]
    pub robot: RobotSummary,
    #[schema(value_type = Object)]
    pub bridge: Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<Goal>,
    pub planner_fallbacks: u64,
    /// Ticks on which the whole-body controller fell back to a simpler law
    /// (`wbic`: a QP that did not solve, WBOSC's torques instead).
    pub controller_fallbacks: u64,
    /// The last footstep plan: where it came from (planner or fallback), the
    /// planner, the footstep and how long it took.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub last_plan: Option<Value>,
    /// The run log (`serve --record`): path, frames and events written,
    /// frames dropped on a full queue, bytes, files.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub recording: Option<crate::record::RecordView>,
}

/// One robot of the server (`GET /api/v1/robots`).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotEntry {
    /// Its name here: `/api/v1/robots/{name}/...` carries its routes.
    pub name: String,
    /// Its Zenoh namespace: `{namespace}/ctl/server/**` carries its API.
    pub namespace: String,
    /// The robot config's name (its model).
    pub robot: String,
    /// The loop's mode: `starting`, `active` or `safe`.
    pub mode: String,
    /// The state machine's phase.
    pub phase: String,
    pub walking: bool,
    pub steps: u64,
    pub estop: bool,
    /// Robot time, s.
    pub time: f64,
}

/// Ground heights on a grid (`GET /api/v1/terrain`).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct TerrainGrid {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
    pub nx: usize,
    pub ny: usize,
    /// `ny` rows of `nx` heights, m; row `j` at `y0 + j (y1 − y0)/(ny − 1)`.
    pub heights: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RobotSummary {
    pub name: String,
    pub time: f64,
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    pub feet: [[f64; 3]; 2],
    pub contact: [bool; 2],
    pub base_position: [f64; 3],
    pub base_orientation: [f64; 4],
    pub joint_names: Vec<String>,
    pub joint_position: Vec<f64>,
    pub joint_torque: Vec<f64>,
    /// The CoM height the state machine tracks (the surface under the CoM), m.
    pub com_height_target: f64,
    /// The robot as line segments (world, the estimate's base pose and the
    /// measured joints), for a stick figure.
    pub skeleton: Vec<[[f64; 3]; 2]>,
}

pub struct App {
    /// The robot's name on this server (`/api/v1/robots/{name}`).
    pub name: String,
    pub namespace: String,
    pub robot: Robot,
    /// The robot's walking figures: what omitted gait and plugin
    /// parameters take.
    pub tuning: Tuning,
    control: Mutex<LoopHandle>,
    slots: Mutex<Slots>,
    /// The goal, the robot time it was set at (goals move in robot time,
    /// so a lockstep run repeats) and its approach.
    goal: Mutex<Option<ActiveGoal>>,
    gait: Mutex<GaitParams>,
    bridge: Arc<dyn BridgeSink>,
    estop_engaged: AtomicBool,
    link: Arc<dyn LinkMonitor>,
    pub token: Option<String>,
    /// The observer's token: reads only (`http.read_token`).
    pub read_token: Option<String>,
    started: Instant,
    pub counters: Counters,
    planning: PlanningWorker,
    plan_deadline: Duration,
    terrain: (PluginSpecBody, Arc<dyn HeightSurface>),
    /// The session remote planners are queried on; `None`: no `remote` planner.
    zenoh: Option<zenoh::Session>,
    last_plan: Mutex<Option<Value>>,
    walk_log: Mutex<WalkLog>,
    /// The loop runs in lockstep (plans then have no wall-clock deadline to speak of).
    lockstep: bool,
    service: Mutex<Option<JoinHandle<()>>>,
    service_stop: Arc<AtomicBool>,
    /// Where `/` and `/dashboard/*` come from.
    pub dashboard: crate::dashboard::Assets,
    /// The run log, when recording (`serve --record`).
    recorder: Mutex<Option<Recorder>>,
    /// Where the configuration is kept across restarts (`[state] file`);
    /// the lock orders the writes.
    state_file: Mutex<Option<std::path::PathBuf>>,
}

impl std::fmt::Debug for App {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("App").field("robot", &self.robot.config.name).finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding one of these locks leaves plain data behind; keep serving.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Builds a planner slot's plugin: a registered planner, or `remote` on the session.
fn build_planner(
    zenoh: Option<&zenoh::Session>,
    spec: &PluginSpecBody,
) -> Result<(PluginSpecBody, Planner), ApiError> {
    if spec.kind == remote_planner::NAME {
        let params = remote_planner::parse_params(&spec.params)?;
        let session = zenoh.ok_or_else(|| {
            ApiError::new(
                422,
                "refused",
                "a remote planner needs the server's Zenoh session, which this server has not",
                Some("kind".into()),
            )
        })?;
        let active = PluginSpecBody {
            kind: spec.kind.clone(),
            params: serde_json::json!({"key": params.key, "timeout": params.timeout.as_secs_f64()}),
        };
        let planner = RemotePlanner::new(session.clone(), params);
        return Ok((active, Planner::Remote(Arc::new(planner))));
    }
    let built = PLANNERS.build(&PluginSpec::with_params(&spec.kind, spec.params.clone()))?;
    let active = PluginSpecBody { kind: spec.kind.clone(), params: spec.with_defaults(&PLANNERS) };
    Ok((active, Planner::Local(Arc::from(built))))
}

impl App {
    pub fn new(
        robot: Robot,
        control: LoopHandle,
        controller: PluginSpecBody,
        surface: PluginSpecBody,
        planner: PluginSpecBody,
        bridge: Arc<dyn BridgeSink>,
        link: Arc<dyn LinkMonitor>,
        token: Option<String>,
        zenoh: Option<zenoh::Session>,
    ) -> Result<App, ApiError> {
        let tuning = Tuning::for_robot(&robot)
            .map_err(|e| ApiError::new(422, "refused", e.to_string(), Some("robot".into())))?;
        let surface = surface.with_robot_defaults(&SURFACES, &tuning.surface());
        let planner = planner.with_robot_defaults(&PLANNERS, &tuning.planner);
        let s = SURFACES.build(&PluginSpec::with_params(&surface.kind, surface.params.clone()))?;
        let (planner, p) = build_planner(zenoh.as_ref(), &planner)?;
        let surface = PluginSpecBody { params: surface.with_defaults(&SURFACES), ..surface };
        let terrain =
            PluginSpecBody { kind: "flat".into(), params: serde_json::json!({"z0": 0.0}) };
        Ok(App {
            name: robot.config.name.clone(),
            namespace: robot.config.name.clone(),
            robot,
            control: Mutex::new(control),
            slots: Mutex::new(Slots {
                surface: (surface, Arc::from(s)),
                planner: (planner, p),
                controller,
            }),
            goal: Mutex::new(None),
            gait: Mutex::new(tuning.gait),
            tuning,
            bridge,
            estop_engaged: AtomicBool::new(false),
            link,
            token,
            read_token: None,
            started: Instant::now(),
            counters: Counters::default(),
            planning: PlanningWorker::new(),
            plan_deadline: Duration::from_millis(20),
            terrain: (
                terrain.clone(),
                Arc::from(SURFACES.build(&PluginSpec::with_params(&terrain.kind, terrain.params))?),
            ),
            zenoh,
            last_plan: Mutex::new(None),
            walk_log: Mutex::new(WalkLog::default()),
            lockstep: false,
            service: Mutex::new(None),
            service_stop: Arc::new(AtomicBool::new(false)),
            dashboard: crate::dashboard::Assets::Embedded,
            recorder: Mutex::new(None),
            state_file: Mutex::new(None),
        })
    }

    /// The ground model plans and `/api/v1/terrain` use (the loop's own is
    /// given to its stack): flat at z = 0 unless set.
    /// The robot's name on this server and its Zenoh namespace.
    pub fn set_name(&mut self, name: String, namespace: String) {
        self.name = name;
        self.namespace = namespace;
    }

    /// The robot's line in `GET /api/v1/robots`.
    pub fn entry(&self) -> RobotEntry {
        let s = self.loop_status();
        let (mode, _) = loop_mode_names(s.mode);
        RobotEntry {
            name: self.name.clone(),
            namespace: self.namespace.clone(),
            robot: self.robot.config.name.clone(),
            mode,
            phase: enum_name(&s.phase),
            walking: s.phase.is_walking(),
            steps: s.steps,
            estop: self.estop_engaged(),
            time: s.time,
        }
    }

    pub fn set_terrain(&mut self, spec: PluginSpecBody, terrain: Arc<dyn HeightSurface>) {
        self.terrain = (spec, terrain);
    }

    /// The run log the loop records into; API calls go on its `/events`.
    pub fn set_recorder(&mut self, recorder: Recorder) {
        *self.recorder.get_mut().unwrap_or_else(|e| e.into_inner()) = Some(recorder);
    }

    /// Logs an API call or fault on the run log, at the loop's robot time.
    fn log_event(&self, kind: &str, detail: impl Serialize) {
        if let Some(r) = lock(&self.recorder).as_ref() {
            let time = self.loop_status().time;
            r.note(time, kind, serde_json::to_value(detail).unwrap_or(Value::Null));
        }
    }

    /// The gait parameters the loop was started with (no update sent).
    pub fn set_gait_initial(&mut self, gait: GaitParams) {
        *self.gait.get_mut().unwrap_or_else(|e| e.into_inner()) = gait;
    }

    /// The loop runs in lockstep: the planning service then waits for a slow
    /// planner (robot time stands still meanwhile) instead of falling back.
    pub fn set_lockstep(&mut self, lockstep: bool) {
        self.lockstep = lockstep;
    }

    /// Starts the planning service: it serves the loop's plan requests and
    /// keeps the walk log. Call once, after wrapping the app in an `Arc`.
    pub fn start_service(self: &Arc<Self>) -> std::io::Result<()> {
        let Some(link) = lock(&self.control).take_plan_link() else { return Ok(()) };
        let app = Arc::downgrade(self);
        let stop = self.service_stop.clone();
        let thread = std::thread::Builder::new()
            .name("pointfoot-walk-service".into())
            .spawn(move || serve_walk(app, link, &stop))?;
        *lock(&self.service) = Some(thread);
        Ok(())
    }

    /// One plan request of the state machine: the goal where it is at the
    /// request's robot time, the active surface and planner, the deadline
    /// and fallback of [`PlanningWorker`].
    fn serve_plan(&self, ticket: PlanTicket) -> Option<PlanReply> {
        let mut request = ticket.request;
        let speed = lock(&self.gait).approach_speed;
        let com = [request.state.x, request.state.y];
        request.goal = lock(&self.goal).as_mut().map(|a| {
            crate::planning::planner_goal(
                &a.goal,
                a.set_at,
                ticket.time,
                com,
                speed,
                &mut a.approach,
            )
        });
        let (surface, planner) = self.planning_plugins();
        let deadline =
            if self.lockstep { crate::rt::LOCKSTEP_PLAN_WAIT / 2 } else { self.plan_deadline };
        let outcome = self
            .planning
            .plan(request, surface.clone(), self.terrain.1.clone(), planner, deadline)
            .ok()?;
        self.counters.walk_plans.fetch_add(1, Ordering::Relaxed);
        let fallback = matches!(outcome.source, PlanSource::Fallback { .. });
        if fallback {
            self.counters.planner_fallbacks.fetch_add(1, Ordering::Relaxed);
        }
        self.record_plan(&outcome, &request, surface, ticket.time);
        Some(PlanReply { id: ticket.id, plan: outcome.plan, fallback })
    }

    /// Keeps the newest plan for `/status`: its source, the footstep, and
    /// for the phase portraits the predicted switch state and the PIP path
    /// from it over the footstep, past the later of the two reversals.
    fn record_plan(
        &self,
        outcome: &PlanOutcome,
        request: &PlanRequest,
        surface: Arc<dyn HeightSurface>,
        robot_time: f64,
    ) {
        let mut summary = serde_json::to_value(&outcome.source).unwrap_or(Value::Null);
        if let Some(m) = summary.as_object_mut() {
            let plan = &outcome.plan;
            let sw = plan.switch_state;
            let t_rev = request.t_reversal.unwrap_or(lock(&self.gait).t_reversal);
            let path = pip::path(
                surface.as_ref(),
                &plan.footstep,
                &sw,
                t_rev[0].max(t_rev[1]) + 0.05,
                0.01,
            );
            m.insert("planner".into(), Value::from(outcome.planner));
            m.insert("footstep".into(), serde_json::json!(plan.footstep));
            m.insert("switch_state".into(), serde_json::json!([sw.x, sw.xd, sw.y, sw.yd]));
            m.insert("t_reversal".into(), serde_json::json!(t_rev));
            m.insert(
                "predicted".into(),
                serde_json::json!({
                    "x": path.iter().map(|s| [s.x, s.xd]).collect::<Vec<_>>(),
                    "y": path.iter().map(|s| [s.y, s.yd]).collect::<Vec<_>>(),
                }),
            );
            m.insert("converged".into(), Value::from(outcome.plan.converged));
            m.insert("elapsed_us".into(), Value::from(outcome.elapsed_us));
            if robot_time.is_finite() {
                m.insert("time".into(), Value::from(robot_time));
            }
        }
        *lock(&self.last_plan) = Some(summary);
    }

    fn record_event(&self, event: Event) {
        let mut log = lock(&self.walk_log);
        log.events += 1;
        match event {
            Event::Touchdown { time, step, side, position, target, contact, .. } => {
                if log.footsteps.len() == FOOTSTEP_HISTORY {
                    log.footsteps.pop_front();
                }
                log.footsteps.push_back(FootstepView {
                    step,
                    time,
                    side: side_name(side).into(),
                    target,
                    position,
                    contact,
                });
            }
            Event::Fall { time, reason, com, tilt } => {
                log.falls += 1;
                let reason = serde_json::to_value(reason)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_default();
                tracing::warn!(time, reason = %reason, "the robot fell");
                log.last_fall = Some(FallView { time, reason, com, tilt });
            }
            Event::Phase { .. } | Event::Harness { .. } | Event::Plan { .. } => {}
        }
    }

    pub fn loop_status(&self) -> LoopStatus {
        lock(&self.control).status()
    }

    pub fn status(&self) -> StatusResponse {
        let s = self.loop_status();
        let slots = lock(&self.slots);
        let (mode, safe_reason) = loop_mode_names(s.mode);
        let log = lock(&self.walk_log);
        StatusResponse {
            mode,
            safe_reason,
            phase: enum_name(&s.phase),
            walking: s.phase.is_walking(),
            stance: side_name(s.stance).into(),
            steps: s.steps,
            can_walk: s.can_walk,
            fall: log.last_fall.clone(),
            footsteps: log.footsteps.iter().cloned().collect(),
            landing_target: s.landing_target,
            estop: self.estop_engaged.load(Ordering::Relaxed),
            uptime_s: self.started.elapsed().as_secs_f64(),
            ticks: s.timing,
            safe_entries: s.safe_entries,
            safe_entry_after_fresh_ms: s.safe_entry_after_fresh * 1e3,
            plugins: vec![
                PluginSpecBody {
                    kind: format!("surface:{}", slots.surface.0.kind),
                    params: slots.surface.0.params.clone(),
                },
                PluginSpecBody {
                    kind: format!("planner:{}", slots.planner.0.kind),
                    params: slots.planner.0.params.clone(),
                },
                PluginSpecBody {
                    kind: format!("controller:{}", slots.controller.kind),
                    params: slots.controller.params.clone(),
                },
            ],
            robot: RobotSummary {
                name: self.robot.config.name.clone(),
                time: s.time,
                com: s.com,
                com_velocity: s.com_velocity,
                feet: s.feet,
                contact: s.contact,
                base_position: s.base_position,
                base_orientation: s.base_orientation,
                joint_names: self.robot.config.actuators.iter().map(|a| a.joint.clone()).collect(),
                skeleton: self.skeleton(&s),
                joint_position: s.joint_position,
                joint_torque: s.joint_torque,
                com_height_target: s.com_height_target,
            },
            bridge: {
                let mut d = self.link.describe();
                if let Some(m) = d.as_object_mut() {
                    m.insert("alive".into(), Value::Bool(self.link.alive()));
                }
                d
            },
            goal: lock(&self.goal).as_ref().map(|a| a.goal.clone()),
            planner_fallbacks: self.counters.planner_fallbacks.load(Ordering::Relaxed)
                + s.lift_deadline_fallbacks,
            controller_fallbacks: s.controller_fallbacks,
            last_plan: lock(&self.last_plan).clone(),
            recording: lock(&self.recorder).as_ref().map(Recorder::view),
        }
    }

    /// Forward kinematics of the loop's newest state, as stick-figure segments.
    fn skeleton(&self, s: &LoopStatus) -> Vec<[[f64; 3]; 2]> {
        let model = &self.robot.model;
        let mut q = vec![0.0; model.nq];
        q[..3].copy_from_slice(&s.base_position);
        q[3..7].copy_from_slice(&s.base_orientation);
        for (k, &iq) in self.robot.q_index.iter().enumerate() {
            q[iq] = s.joint_position[k];
        }
        let mut data = pointfoot_model::Data::new(model);
        pointfoot_model::dynamics::forward_kinematics(model, &mut data, &q);
        pointfoot_model::dynamics::update_frame_placements(model, &mut data);
        pointfoot_model::dynamics::skeleton(model, &data)
    }

    /// Ground heights on an `n × n` grid over `[x0, x1] × [y0, y1]`, row-major
    /// (rows along y): the terrain under a map view.
    pub fn terrain_grid(&self, x: [f64; 2], y: [f64; 2], n: usize) -> TerrainGrid {
        let t = &self.terrain.1;
        let at = |lo: f64, hi: f64, i: usize| lo + (hi - lo) * i as f64 / (n - 1).max(1) as f64;
        let heights = (0..n)
            .flat_map(|j| (0..n).map(move |i| (at(x[0], x[1], i), at(y[0], y[1], j))))
            .map(|(px, py)| t.height(px, py))
            .collect();
        TerrainGrid { x0: x[0], x1: x[1], y0: y[0], y1: y[1], nx: n, ny: n, heights }
    }

    fn slot_name(slot: &str) -> Result<&'static str, ApiError> {
        SLOTS.iter().copied().find(|s| *s == slot).ok_or_else(|| {
            ApiError::new(
                404,
                "unknown_slot",
                format!("no plugin slot `{slot}` (slots: {})", SLOTS.join(", ")),
                Some("slot".into()),
            )
        })
    }

    fn available<T: ?Sized>(registry: &Registry<T>) -> Vec<PluginInfo> {
        registry
            .describe()
            .into_iter()
            .map(|d| PluginInfo {
                name: d.name.into(),
                summary: d.summary.into(),
                params: d.params,
            })
            .collect()
    }

    pub fn slot(&self, slot: &str) -> Result<SlotView, ApiError> {
        let slot = Self::slot_name(slot)?;
        let slots = lock(&self.slots);
        let (active, available) = match slot {
            "surface" => (slots.surface.0.clone(), Self::available(&SURFACES)),
            "planner" => {
                let mut available = Self::available(&PLANNERS);
                available.push(PluginInfo {
                    name: remote_planner::NAME.into(),
                    summary: remote_planner::SUMMARY.into(),
                    params: remote_planner::schema(),
                });
                (slots.planner.0.clone(), available)
            }
            _ => (slots.controller.clone(), Self::available(&CONTROLLERS)),
        };
        Ok(SlotView { slot: slot.into(), active, available })
    }

    pub fn slots(&self) -> Vec<SlotView> {
        SLOTS.iter().map(|s| self.slot(s).expect("known slot")).collect()
    }

    /// Builds and validates the plugin off the real-time thread, then applies
    /// it: surfaces and planners at the next planning event (the planner
    /// worker reads the slot when a plan starts), controllers at the next
    /// tick boundary through the loop's swap ring. Blocking: call from a
    /// blocking-safe context.
    pub fn swap(&self, slot: &str, spec: PluginSpecBody) -> Result<SwapResult, ApiError> {
        let slot = Self::slot_name(slot)?;
        // Omitted parameters take the robot's figures where it has them.
        let spec = match slot {
            "surface" => spec.with_robot_defaults(&SURFACES, &self.tuning.surface()),
            "planner" => spec.with_robot_defaults(&PLANNERS, &self.tuning.planner),
            _ => spec.with_robot_defaults(&CONTROLLERS, &self.tuning.controllers()),
        };
        let ps = PluginSpec::with_params(&spec.kind, spec.params.clone());
        let refused = |e: ApiError| {
            self.counters.swaps_refused.fetch_add(1, Ordering::Relaxed);
            e
        };
        let active = match slot {
            "surface" => {
                let built: Arc<dyn HeightSurface> =
                    Arc::from(SURFACES.build(&ps).map_err(|e| refused(e.into()))?);
                let active = PluginSpecBody {
                    kind: spec.kind.clone(),
                    params: spec.with_defaults(&SURFACES),
                };
                // The state machine's CoM height target follows it from the next tick.
                lock(&self.control)
                    .request(Update::Surface(built.clone()), Duration::from_secs(2))
                    .map_err(|e| refused(swap_error(e)))?;
                lock(&self.slots).surface = (active.clone(), built);
                active
            }
            "planner" => {
                let (active, built) = build_planner(self.zenoh.as_ref(), &spec).map_err(refused)?;
                lock(&self.slots).planner = (active.clone(), built);
                active
            }
            _ => {
                let built = CONTROLLERS.build(&ps).map_err(|e| refused(e.into()))?;
                let params = built.params();
                lock(&self.control)
                    .swap_controller(built, Duration::from_secs(2))
                    .map_err(|e| refused(swap_error(e)))?;
                let active = PluginSpecBody { kind: spec.kind.clone(), params };
                lock(&self.slots).controller = active.clone();
                active
            }
        };
        self.counters.swaps_applied.fetch_add(1, Ordering::Relaxed);
        self.log_event("swap", serde_json::json!({"slot": slot, "active": &active}));
        self.save_state();
        Ok(SwapResult { result: "applied".into(), slot: slot.into(), active })
    }

    /// With a read token, reading the API needs it (or the API token).
    pub fn set_read_token(&mut self, token: Option<String>) {
        self.read_token = token;
    }

    /// Keeps the configuration in `path` from now on (and writes it now).
    pub fn set_state_file(&self, path: std::path::PathBuf) {
        *lock(&self.state_file) = Some(path);
        self.save_state();
    }

    /// What the state file holds, now.
    pub fn saved_state(&self) -> crate::persist::Saved {
        let s = lock(&self.slots);
        crate::persist::Saved {
            version: crate::persist::STATE_VERSION,
            robot: self.robot.config.name.clone(),
            surface: s.surface.0.clone(),
            planner: s.planner.0.clone(),
            controller: s.controller.clone(),
            gait: serde_json::to_value(self.gait()).unwrap_or(Value::Null),
            goal: self.goal(),
        }
    }

    /// Writes the state file, if there is one, after a change. A failure is
    /// logged and counted; the change itself stands.
    fn save_state(&self) {
        let file = lock(&self.state_file);
        let Some(path) = file.as_ref() else { return };
        let saved = self.saved_state();
        match saved.store(path) {
            Ok(()) => self.counters.state_writes.fetch_add(1, Ordering::Relaxed),
            Err(e) => {
                tracing::error!("{e}");
                self.counters.state_write_failures.fetch_add(1, Ordering::Relaxed)
            }
        };
    }

    /// Puts a saved configuration back: plugins, gait, goal, through the
    /// same validation as the API. The walking mode is not part of it.
    pub fn restore(&self, saved: &crate::persist::Saved) -> Result<(), ApiError> {
        let named = |slot: &str, e: ApiError| {
            let field = e.body.field.clone().map_or(slot.to_owned(), |f| format!("{slot}.{f}"));
            ApiError::new(e.status, &e.body.error, e.body.detail, Some(field))
        };
        for (slot, spec) in [
            ("surface", &saved.surface),
            ("planner", &saved.planner),
            ("controller", &saved.controller),
        ] {
            self.swap(slot, spec.clone()).map_err(|e| named(slot, e))?;
        }
        self.set_gait(&saved.gait).map_err(|e| named("gait", e))?;
        match &saved.goal {
            Some(g) => {
                self.set_goal(g.clone()).map_err(|e| named("goal", e))?;
            }
            None => self.clear_goal(),
        }
        Ok(())
    }

    /// The active surface and planner, for a planning event. A remote
    /// planner comes with the surface and terrain its query carries.
    pub fn planning_plugins(&self) -> (Arc<dyn HeightSurface>, Arc<dyn FootstepPlanner>) {
        let s = lock(&self.slots);
        let planner: Arc<dyn FootstepPlanner> = match &s.planner.1 {
            Planner::Local(p) => p.clone(),
            Planner::Remote(r) => Arc::new(RemoteCall {
                planner: r.clone(),
                surface: s.surface.0.clone(),
                terrain: self.terrain.0.clone(),
            }),
        };
        (s.surface.1.clone(), planner)
    }

    /// Sets the deadline of a plan (off the default 20 ms).
    pub fn set_plan_deadline(&mut self, deadline: Duration) {
        self.plan_deadline = deadline;
    }

    /// Plans one footstep with the active surface and planner on the
    /// planning thread; late or failed plans fall back to LIPM (counted).
    pub fn plan(&self, body: PlanBody) -> Result<PlanOutcome, ApiError> {
        let request = pointfoot_plugins::PlanRequest {
            state: body.state,
            stance: body.stance,
            time_to_switch: body.time_to_switch,
            t_reversal: Some(body.t_reversal.unwrap_or(self.gait().t_reversal)),
            swing_side: body.swing_side,
            limits: body.limits,
            goal: body.goal.or_else(|| self.goal_position(self.loop_status().time)),
            heading: 0.0,
        };
        request.validate().map_err(|e| match e {
            pointfoot_plugins::PlanError::InvalidRequest { field, reason } => {
                ApiError::field(field, reason)
            }
            other => ApiError::new(422, "invalid_field", other.to_string(), None),
        })?;
        let (surface, planner) = self.planning_plugins();
        let outcome = self
            .planning
            .plan(request, surface.clone(), self.terrain.1.clone(), planner, self.plan_deadline)
            .map_err(|e| ApiError::new(422, "infeasible", e.to_string(), None))?;
        if matches!(outcome.source, PlanSource::Fallback { .. }) {
            self.counters.planner_fallbacks.fetch_add(1, Ordering::Relaxed);
        }
        self.record_plan(&outcome, &request, surface, f64::NAN);
        Ok(outcome)
    }

    pub fn goal(&self) -> Option<Goal> {
        lock(&self.goal).as_ref().map(|a| a.goal.clone())
    }

    /// The goal's position at robot time `time`.
    pub fn goal_position(&self, time: f64) -> Option<[f64; 2]> {
        lock(&self.goal).as_ref().map(|a| a.goal.position_at((time - a.set_at).max(0.0)))
    }

    pub fn set_goal(&self, goal: Goal) -> Result<Goal, ApiError> {
        goal.validate().map_err(|e| ApiError::field(e.field, e.reason))?;
        let now = self.loop_status().time;
        *lock(&self.goal) = Some(ActiveGoal::new(goal.clone(), now));
        self.log_event("goal", &goal);
        self.save_state();
        Ok(goal)
    }

    pub fn clear_goal(&self) {
        *lock(&self.goal) = None;
        self.log_event("goal", Value::Null);
        self.save_state();
    }

    /// The gait parameters, every default filled in.
    pub fn gait(&self) -> GaitParams {
        *lock(&self.gait)
    }

    /// The gait parameters' JSON schema, with the robot's figures as defaults.
    pub fn gait_schema(&self) -> Value {
        self.tuning.gait.schema_with_defaults()
    }

    /// Validates and applies gait parameters (a whole set; omitted members
    /// take the robot's figures): durations from the next phase, the rest at once.
    pub fn set_gait(&self, params: &Value) -> Result<GaitParams, ApiError> {
        let gait = self.tuning.gait.merged(params).map_err(ApiError::from_params)?;
        lock(&self.control)
            .request(Update::Gait(gait), Duration::from_secs(2))
            .map_err(swap_error)?;
        *lock(&self.gait) = gait;
        self.log_event("gait", params);
        self.save_state();
        Ok(gait)
    }

    /// The walking mode as the API shows it.
    pub fn mode(&self) -> ModeView {
        let s = self.loop_status();
        ModeView { phase: enum_name(&s.phase), walking: s.phase.is_walking(), can_walk: s.can_walk }
    }

    /// `start`: lower, hand over, release, step (with no goal set, the goal
    /// becomes the start position). `stop`: step in place where the robot is
    /// (the goal becomes its position). `hold`: catch it in the
    /// harness and return to the start-up controller. 409 with the reason
    /// where the transition is not allowed.
    pub fn set_mode(&self, request: ModeRequest) -> Result<ModeView, ApiError> {
        let conflict =
            |reason: &str| ApiError::new(409, "conflict", reason.to_owned(), Some("mode".into()));
        let s = self.loop_status();
        self.log_event("mode", &request);
        match request.mode {
            crate::api::ModeName::Start => {
                if self.estop_engaged() {
                    return Err(conflict("the e-stop is engaged: release it before `start`"));
                }
                // The stack's refusal first: a fallen robot can also trip the
                // loop's sanity checks for a moment (a joint past its limit in
                // the fall), and `hold` is what the user must do either way.
                check_stack_command(s.can_walk, s.phase, ModeCommand::Start).map_err(conflict)?;
                if s.mode != crate::rt::LoopMode::Active {
                    return Err(conflict(
                        "the control loop is not active (no healthy robot link): `start` once it is",
                    ));
                }
                self.command(ModeCommand::Start)?;
                // With no goal the planner is neutral in position and the
                // robot wanders (1.6 m in 80 steps); it holds its start instead.
                let mut goal = lock(&self.goal);
                if goal.is_none() {
                    let here =
                        Goal { point: Some([s.com[0], s.com[1]]), velocity: None, waypoints: None };
                    *goal = Some(ActiveGoal::new(here.clone(), s.time));
                    drop(goal);
                    self.log_event("goal", &here);
                    self.save_state();
                }
            }
            crate::api::ModeName::Hold => self.command(ModeCommand::Hold)?,
            crate::api::ModeName::Stop => {
                if s.phase.is_walking() {
                    let here =
                        Goal { point: Some([s.com[0], s.com[1]]), velocity: None, waypoints: None };
                    *lock(&self.goal) = Some(ActiveGoal::new(here.clone(), s.time));
                    self.log_event("goal", &here);
                    self.save_state();
                }
            }
        }
        Ok(self.mode())
    }

    fn command(&self, command: ModeCommand) -> Result<(), ApiError> {
        lock(&self.control).request(Update::Mode(command), Duration::from_secs(2)).map_err(|e| {
            match e {
                SwapError::Conflict(reason) => {
                    ApiError::new(409, "conflict", reason, Some("mode".into()))
                }
                other => ApiError::new(503, "unavailable", other.to_string(), None),
            }
        })
    }

    pub fn estop_engaged(&self) -> bool {
        self.estop_engaged.load(Ordering::Relaxed)
    }

    /// Pushes the simulated robot now; the push as applied (its link named).
    pub fn push(&self, push: PushBody) -> Result<PushBody, ApiError> {
        push.validate(&self.robot).map_err(|e| ApiError::field(e.field, e.reason))?;
        let applied = PushBody { body: Some(push.link(&self.robot)), ..push };
        self.bridge
            .disturb(applied.disturbance(&self.robot))
            .map_err(|e| ApiError::new(503, "unavailable", e, None))?;
        self.counters.pushes.fetch_add(1, Ordering::Relaxed);
        self.log_event("push", &applied);
        Ok(applied)
    }

    /// Sends the e-stop straight to the robot.
    pub fn set_estop(&self, engaged: bool) -> Result<(), ApiError> {
        self.bridge.estop(engaged).map_err(|e| ApiError::new(503, "unavailable", e, None))?;
        self.estop_engaged.store(engaged, Ordering::Relaxed);
        self.log_event("estop", serde_json::json!({"engaged": engaged}));
        Ok(())
    }

    /// Prometheus text exposition of the server's counters and timings.
    pub fn metrics(&self) -> String {
        let s = self.loop_status();
        let c = &self.counters;
        let mut out = String::new();
        let mut metric = |name: &str, kind: &str, help: &str, value: f64| {
            out.push_str(&format!("# HELP pointfoot_{name} {help}\n# TYPE pointfoot_{name} {kind}\npointfoot_{name} {value}\n"));
        };
        metric("ticks_total", "counter", "Control ticks run.", s.timing.ticks as f64);
        metric(
            "deadline_misses_total",
            "counter",
            "Ticks that overran their period.",
            s.timing.deadline_misses as f64,
        );
        metric(
            "tick_compute_p50_seconds",
            "gauge",
            "Median tick compute time.",
            s.timing.compute_p50_us * 1e-6,
        );
        metric(
            "tick_compute_p99_seconds",
            "gauge",
            "99th percentile tick compute time.",
            s.timing.compute_p99_us * 1e-6,
        );
        metric(
            "tick_compute_max_seconds",
            "gauge",
            "Longest tick compute time.",
            s.timing.compute_max_us * 1e-6,
        );
        metric(
            "controller_swap_max_seconds",
            "gauge",
            "Longest controller swap on the control thread.",
            s.timing.swap_max_us * 1e-6,
        );
        metric(
            "tick_jitter_p99_seconds",
            "gauge",
            "99th percentile tick start lateness.",
            s.timing.jitter_p99_us * 1e-6,
        );
        metric(
            "safe_mode_entries_total",
            "counter",
            "Times the loop entered safe mode.",
            s.safe_entries as f64,
        );
        metric(
            "safe_mode",
            "gauge",
            "1 while the loop is in safe mode.",
            f64::from(u8::from(matches!(s.mode, crate::rt::LoopMode::Safe(_)))),
        );
        // The plain counters: name, help, value.
        let counters: [(&str, &str, &AtomicU64); 10] = [
            ("plugin_swaps_total", "Plugin swaps applied.", &c.swaps_applied),
            ("plugin_swaps_refused_total", "Plugin swaps refused.", &c.swaps_refused),
            ("pushes_total", "Pushes sent to the simulated robot.", &c.pushes),
            ("http_requests_total", "HTTP requests served.", &c.http_requests),
            ("zenoh_requests_total", "Zenoh API queries and samples handled.", &c.zenoh_requests),
            (
                "http_unauthorized_total",
                "HTTP requests refused: no valid token, or a mutation with the read token.",
                &c.http_unauthorized,
            ),
            (
                "zenoh_unauthorized_total",
                "Zenoh API mutating requests refused for a missing or wrong token.",
                &c.zenoh_unauthorized,
            ),
            ("state_file_writes_total", "State file writes.", &c.state_writes),
            (
                "state_file_write_failures_total",
                "State file writes that failed (the change stands; the file is the previous one).",
                &c.state_write_failures,
            ),
            (
                "zenoh_rejected_total",
                "Zenoh API requests answered with an error or dropped as invalid.",
                &c.zenoh_rejected,
            ),
        ];
        for (name, help, value) in counters {
            metric(name, "counter", help, value.load(Ordering::Relaxed) as f64);
        }
        metric(
            "planner_fallbacks_total",
            "counter",
            "Late or failed plans replaced by the LIPM fallback.",
            (c.planner_fallbacks.load(Ordering::Relaxed) + s.lift_deadline_fallbacks) as f64,
        );
        metric(
            "controller_fallbacks_total",
            "counter",
            "Ticks on which the whole-body controller fell back to a simpler law (a QP that did not solve).",
            s.controller_fallbacks as f64,
        );
        let (falls, events) = {
            let log = lock(&self.walk_log);
            (log.falls, log.events)
        };
        metric("steps_total", "counter", "Steps (touchdowns) taken.", s.steps as f64);
        metric("falls_total", "counter", "Falls the state machine detected.", falls as f64);
        metric(
            "walking",
            "gauge",
            "1 while the robot balances by stepping.",
            f64::from(u8::from(s.phase.is_walking())),
        );
        metric(
            "walk_events_total",
            "counter",
            "State machine events logged (phase changes, plans, touchdowns, falls, harness moves).",
            events as f64,
        );
        metric(
            "walk_events_dropped_total",
            "counter",
            "State machine events dropped on a full ring.",
            s.events_dropped as f64,
        );
        metric(
            "bridge_alive",
            "gauge",
            "1 while the robot link is alive.",
            f64::from(u8::from(self.link.alive())),
        );
        metric(
            "estop_engaged",
            "gauge",
            "1 while the e-stop is engaged.",
            f64::from(u8::from(self.estop_engaged())),
        );
        if let Some(r) = lock(&self.recorder).as_ref().map(Recorder::view) {
            metric(
                "record_frames_total",
                "counter",
                "Ticks written to the run log.",
                r.frames as f64,
            );
            metric(
                "record_dropped_total",
                "counter",
                "Ticks and events the loop dropped because the log's queue was full.",
                r.dropped as f64,
            );
            metric("record_bytes_total", "counter", "Bytes written to run logs.", r.bytes as f64);
        }
        link_metrics(&mut out, &self.link.counters());
        out
    }

    pub fn stop(&self) {
        self.service_stop.store(true, Ordering::Release);
        if let Some(t) = lock(&self.service).take() {
            t.thread().unpark();
            let _ = t.join();
        }
        lock(&self.control).stop();
        // The loop has stopped: the ring is complete; close the log.
        if let Some(r) = lock(&self.recorder).take() {
            match r.finish() {
                Ok(v) => {
                    tracing::info!(path = %v.path, frames = v.frames, dropped = v.dropped, "run log closed")
                }
                Err(e) => tracing::error!("{e:#}"),
            }
        }
    }
}

/// Several robots' metrics as one exposition: each family once, with every
/// robot's samples in it under a `robot` label (Prometheus rejects a family
/// named twice).
pub fn fleet_metrics(robots: &[(&str, String)]) -> String {
    let mut families: Vec<(String, String, String)> = Vec::new(); // name, header, samples
    for (robot, text) in robots {
        let mut current: Option<usize> = None;
        for line in text.lines() {
            if let Some(rest) = line.strip_prefix("# HELP ") {
                let name = rest.split(' ').next().unwrap_or_default();
                current = Some(match families.iter().position(|f| f.0 == name) {
                    Some(i) => i,
                    None => {
                        families.push((name.to_owned(), String::new(), String::new()));
                        families.len() - 1
                    }
                });
            }
            let Some(i) = current else { continue };
            let f = &mut families[i];
            if line.starts_with('#') {
                if !f.1.contains(line) {
                    f.1.push_str(line);
                    f.1.push('\n');
                }
                continue;
            }
            let (metric, rest) = line.split_at(line.find([' ', '{']).unwrap_or(line.len()));
            let label = format!("robot=\"{robot}\"");
            match rest.strip_prefix('{') {
                Some(labels) => f.2.push_str(&format!("{metric}{{{label},{labels}\n")),
                None => f.2.push_str(&format!("{metric}{{{label}}}{rest}\n")),
            }
        }
    }
    families.into_iter().map(|(_, header, samples)| header + &samples).collect()
}

/// One Prometheus family with labelled samples: `(labels, value)`.
fn labelled(out: &mut String, name: &str, kind: &str, help: &str, samples: &[(&str, u64)]) {
    use std::fmt::Write;
    let _ = writeln!(out, "# HELP pointfoot_{name} {help}\n# TYPE pointfoot_{name} {kind}");
    for (labels, v) in samples {
        let _ = if labels.is_empty() {
            writeln!(out, "pointfoot_{name} {v}")
        } else {
            writeln!(out, "pointfoot_{name}{{{labels}}} {v}")
        };
    }
}

/// The link's counters: the server's view of the states, and the bridge
/// node's view of the commands and of the faults it injected.
fn link_metrics(out: &mut String, c: &LinkCounters) {
    labelled(
        out,
        "link_states_rejected_total",
        "counter",
        "Robot states refused by the server's link, by reason.",
        &[(r#"reason="malformed""#, c.states_malformed), (r#"reason="stale""#, c.states_stale)],
    );
    labelled(
        out,
        "link_states_lost_total",
        "counter",
        "Gaps in the robot states' sequence numbers.",
        &[("", c.states_lost)],
    );
    let Some(b) = c.bridge else { return };
    labelled(
        out,
        "bridge_commands_total",
        "counter",
        "Commands the bridge received, by outcome (as it last reported).",
        &[
            (r#"outcome="accepted""#, b.commands_accepted),
            (r#"outcome="malformed""#, b.commands_malformed),
            (r#"outcome="stale""#, b.commands_stale),
        ],
    );
    labelled(
        out,
        "bridge_control_rejected_total",
        "counter",
        "E-stop, harness and disturbance messages the bridge refused.",
        &[("", b.control_rejected)],
    );
    let mut faults = Vec::new();
    let labels: Vec<String> = [("state", b.state_faults), ("command", b.command_faults)]
        .iter()
        .flat_map(|(dir, f)| {
            [
                ("drop", f.dropped),
                ("duplicate", f.duplicated),
                ("reorder", f.reordered),
                ("delay", f.delayed),
                ("spike", f.spikes),
            ]
            .map(|(kind, v)| {
                faults.push(v);
                format!(r#"direction="{dir}",fault="{kind}""#)
            })
        })
        .collect();
    let samples: Vec<(&str, u64)> =
        labels.iter().map(String::as_str).zip(faults.iter().copied()).collect();
    labelled(
        out,
        "bridge_link_faults_total",
        "counter",
        "Messages the bridge node's link fault layer dropped, duplicated, reordered or delayed, and stalls begun.",
        &samples,
    );
    labelled(
        out,
        "bridge_overruns_total",
        "counter",
        "Bridge periods that started late.",
        &[("", b.overruns)],
    );
}

/// The planning service: serves the loop's plan requests and keeps the walk
/// log, until the app is gone or stopped.
fn serve_walk(app: Weak<App>, mut link: PlanLink, stop: &AtomicBool) {
    while !stop.load(Ordering::Acquire) {
        let Some(app) = app.upgrade() else { break };
        let mut busy = false;
        while let Ok(e) = link.events.pop() {
            app.record_event(e);
            busy = true;
        }
        if let Ok(ticket) = link.requests.pop() {
            if let Some(reply) = app.serve_plan(ticket) {
                let _ = link.replies.push(reply);
                link.loop_thread.unpark();
            }
            busy = true;
        }
        drop(app);
        if !busy {
            std::thread::park_timeout(Duration::from_millis(1));
        }
    }
}

/// The goal as the server holds it: set at robot time `set_at`, and where
/// its approach began (reset with every new goal).
#[derive(Debug)]
struct ActiveGoal {
    goal: Goal,
    set_at: f64,
    approach: Option<crate::planning::Approach>,
}

impl ActiveGoal {
    fn new(goal: Goal, set_at: f64) -> Self {
        ActiveGoal { goal, set_at, approach: None }
    }
}

/// The loop's mode as the API names it, and the safe mode's reason.
fn loop_mode_names(mode: crate::rt::LoopMode) -> (String, Option<String>) {
    match mode {
        crate::rt::LoopMode::Starting => ("starting".to_owned(), None),
        crate::rt::LoopMode::Active => ("active".to_owned(), None),
        crate::rt::LoopMode::Safe(r) => (
            "safe".to_owned(),
            Some(
                serde_json::to_value(r)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_owned))
                    .unwrap_or_default(),
            ),
        ),
    }
}

fn swap_error(e: SwapError) -> ApiError {
    match e {
        SwapError::Refused(reason) => ApiError::new(422, "refused", reason, Some("params".into())),
        SwapError::Conflict(reason) => ApiError::new(409, "conflict", reason, Some("kind".into())),
        other => ApiError::new(503, "unavailable", other.to_string(), None),
    }
}

/// The snake_case name serde gives a unit enum variant.
fn enum_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

fn side_name(side: pointfoot_plugins::Side) -> &'static str {
    match side {
        pointfoot_plugins::Side::Left => "left",
        pointfoot_plugins::Side::Right => "right",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fleet_metrics_name_each_family_once_with_a_robot_label() {
        let one = "# HELP pointfoot_ticks_total Ticks.\n# TYPE pointfoot_ticks_total counter\npointfoot_ticks_total 5\n# HELP pointfoot_link_total Link.\n# TYPE pointfoot_link_total counter\npointfoot_link_total{reason=\"stale\"} 1\npointfoot_link_total{reason=\"lost\"} 2\n";
        let two = one.replace(" 5\n", " 7\n");
        let text = fleet_metrics(&[("a", one.to_owned()), ("b", two)]);
        let expected = [
            "# HELP pointfoot_ticks_total Ticks.",
            "# TYPE pointfoot_ticks_total counter",
            "pointfoot_ticks_total{robot=\"a\"} 5",
            "pointfoot_ticks_total{robot=\"b\"} 7",
            "# HELP pointfoot_link_total Link.",
            "# TYPE pointfoot_link_total counter",
            "pointfoot_link_total{robot=\"a\",reason=\"stale\"} 1",
            "pointfoot_link_total{robot=\"a\",reason=\"lost\"} 2",
            "pointfoot_link_total{robot=\"b\",reason=\"stale\"} 1",
            "pointfoot_link_total{robot=\"b\",reason=\"lost\"} 2",
        ];
        assert_eq!(text.lines().collect::<Vec<_>>(), expected);
    }

    /// One line per interval; the next one tells how many were held back.
    #[test]
    fn the_log_limiter_lets_one_line_through_per_interval_and_counts_the_rest() {
        let limiter = LogLimiter::new(Duration::from_millis(200));
        assert_eq!(limiter.allow(), Some(0));
        for _ in 0..50 {
            assert_eq!(limiter.allow(), None);
        }
        std::thread::sleep(Duration::from_millis(220));
        assert_eq!(limiter.allow(), Some(50));
        assert_eq!(limiter.allow(), None);
    }
}
