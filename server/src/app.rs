//! The server's non-real-time side: it owns the control loop's handle, the
//! plugin slots, the goal and the walking parameters, and answers the API
//! (HTTP and Zenoh call the same methods). Locks here are ordinary mutexes:
//! the real-time thread never takes them.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use pointfoot_control::CONTROLLERS;
use pointfoot_model::config::Robot;
use pointfoot_plugins::registry::{PluginSpec, Registry};
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS, PluginError, SURFACES};
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::api::{
    ErrorBody, Goal, PlanBody, PluginInfo, PluginSpecBody, SlotView, SwapResult, WalkParams,
};
use crate::planning::{PlanOutcome, PlanSource, PlanningWorker};
use crate::remote_planner::{self, RemoteCall, RemotePlanner};
use crate::rt::{LoopHandle, LoopStatus, SwapError, TickSummary};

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

/// Where e-stop commands go: straight to the robot, not through the loop.
pub trait EstopSink: Send + Sync {
    fn estop(&self, engaged: bool) -> Result<(), String>;
}

/// What the server knows about its robot link.
pub trait LinkMonitor: Send + Sync {
    /// Whether the robot side is alive (liveliness, or an in-process bridge).
    fn alive(&self) -> bool;
    /// `embedded` or `external`, and the timing mode.
    fn describe(&self) -> Value;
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
    pub zenoh_requests: AtomicU64,
    pub zenoh_rejected: AtomicU64,
}

/// The `/status` body.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct StatusResponse {
    /// `starting`, `active` or `safe`.
    pub mode: String,
    /// Why the loop is in safe mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safe_reason: Option<String>,
    /// The walking phase (`holding` until walking exists).
    pub phase: String,
    pub walking: bool,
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
    /// The last footstep plan: where it came from (planner or fallback), the
    /// planner, the footstep and how long it took.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub last_plan: Option<Value>,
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
}

pub struct App {
    pub robot: Robot,
    control: Mutex<LoopHandle>,
    slots: Mutex<Slots>,
    goal: Mutex<Option<(Goal, Instant)>>,
    params: Mutex<WalkParams>,
    estop: Arc<dyn EstopSink>,
    estop_engaged: AtomicBool,
    link: Arc<dyn LinkMonitor>,
    pub token: Option<String>,
    started: Instant,
    pub counters: Counters,
    planning: PlanningWorker,
    plan_deadline: Duration,
    terrain: (PluginSpecBody, Arc<dyn HeightSurface>),
    /// The session remote planners are queried on; `None`: no `remote` planner.
    zenoh: Option<zenoh::Session>,
    last_plan: Mutex<Option<Value>>,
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

/// Fills omitted parameters with their defaults from the plugin's schema.
fn with_defaults<T: ?Sized>(registry: &Registry<T>, spec: &PluginSpecBody) -> Value {
    let mut out = match &spec.params {
        Value::Object(m) => m.clone(),
        _ => serde_json::Map::new(),
    };
    if let Ok(entry) = registry.entry(&spec.kind)
        && let Some(props) = (entry.schema)().get("properties").and_then(Value::as_object)
    {
        for (k, p) in props {
            if let Some(d) = p.get("default") {
                out.entry(k.clone()).or_insert_with(|| d.clone());
            }
        }
    }
    Value::Object(out)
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
    let active = PluginSpecBody { kind: spec.kind.clone(), params: with_defaults(&PLANNERS, spec) };
    Ok((active, Planner::Local(Arc::from(built))))
}

impl App {
    pub fn new(
        robot: Robot,
        control: LoopHandle,
        controller: PluginSpecBody,
        surface: PluginSpecBody,
        planner: PluginSpecBody,
        estop: Arc<dyn EstopSink>,
        link: Arc<dyn LinkMonitor>,
        token: Option<String>,
        zenoh: Option<zenoh::Session>,
    ) -> Result<App, ApiError> {
        let s = SURFACES.build(&PluginSpec::with_params(&surface.kind, surface.params.clone()))?;
        let (planner, p) = build_planner(zenoh.as_ref(), &planner)?;
        let surface = PluginSpecBody { params: with_defaults(&SURFACES, &surface), ..surface };
        let terrain =
            PluginSpecBody { kind: "flat".into(), params: serde_json::json!({"z0": 0.0}) };
        Ok(App {
            robot,
            control: Mutex::new(control),
            slots: Mutex::new(Slots {
                surface: (surface, Arc::from(s)),
                planner: (planner, p),
                controller,
            }),
            goal: Mutex::new(None),
            params: Mutex::new(WalkParams::default()),
            estop,
            estop_engaged: AtomicBool::new(false),
            link,
            token,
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
        })
    }

    pub fn loop_status(&self) -> LoopStatus {
        lock(&self.control).status()
    }

    pub fn status(&self) -> StatusResponse {
        let s = self.loop_status();
        let slots = lock(&self.slots);
        let (mode, safe_reason) = match s.mode {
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
        };
        StatusResponse {
            mode,
            safe_reason,
            phase: "holding".into(),
            walking: false,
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
                joint_position: s.joint_position,
                joint_torque: s.joint_torque,
            },
            bridge: {
                let mut d = self.link.describe();
                if let Some(m) = d.as_object_mut() {
                    m.insert("alive".into(), Value::Bool(self.link.alive()));
                }
                d
            },
            goal: lock(&self.goal).as_ref().map(|(g, _)| g.clone()),
            planner_fallbacks: self.counters.planner_fallbacks.load(Ordering::Relaxed),
            last_plan: lock(&self.last_plan).clone(),
        }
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
        let ps = PluginSpec::with_params(&spec.kind, spec.params.clone());
        let refused = |e: ApiError| {
            self.counters.swaps_refused.fetch_add(1, Ordering::Relaxed);
            e
        };
        let active = match slot {
            "surface" => {
                let built = SURFACES.build(&ps).map_err(|e| refused(e.into()))?;
                let active = PluginSpecBody {
                    kind: spec.kind.clone(),
                    params: with_defaults(&SURFACES, &spec),
                };
                lock(&self.slots).surface = (active.clone(), Arc::from(built));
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
                lock(&self.control).swap_controller(built, Duration::from_secs(2)).map_err(
                    |e| {
                        refused(match e {
                            SwapError::Refused(reason) => {
                                ApiError::new(422, "refused", reason, Some("params".into()))
                            }
                            other => ApiError::new(503, "unavailable", other.to_string(), None),
                        })
                    },
                )?;
                let active = PluginSpecBody { kind: spec.kind.clone(), params };
                lock(&self.slots).controller = active.clone();
                active
            }
        };
        self.counters.swaps_applied.fetch_add(1, Ordering::Relaxed);
        Ok(SwapResult { result: "applied".into(), slot: slot.into(), active })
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
            t_reversal: Some(body.t_reversal.unwrap_or(self.params().t_reversal)),
            swing_side: body.swing_side,
            limits: body.limits,
            goal: body.goal.or_else(|| self.goal_position()),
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
            .plan(request, surface, self.terrain.1.clone(), planner, self.plan_deadline)
            .map_err(|e| ApiError::new(422, "infeasible", e.to_string(), None))?;
        if matches!(outcome.source, PlanSource::Fallback { .. }) {
            self.counters.planner_fallbacks.fetch_add(1, Ordering::Relaxed);
        }
        let mut summary = serde_json::to_value(&outcome.source).unwrap_or(Value::Null);
        if let Some(m) = summary.as_object_mut() {
            m.insert("planner".into(), Value::from(outcome.planner));
            m.insert("footstep".into(), serde_json::json!(outcome.plan.footstep));
            m.insert("converged".into(), Value::from(outcome.plan.converged));
            m.insert("elapsed_us".into(), Value::from(outcome.elapsed_us));
        }
        *lock(&self.last_plan) = Some(summary);
        Ok(outcome)
    }

    pub fn goal(&self) -> Option<Goal> {
        lock(&self.goal).as_ref().map(|(g, _)| g.clone())
    }

    /// The goal's position now.
    pub fn goal_position(&self) -> Option<[f64; 2]> {
        lock(&self.goal).as_ref().map(|(g, t0)| g.position_at(t0.elapsed().as_secs_f64()))
    }

    pub fn set_goal(&self, goal: Goal) -> Result<Goal, ApiError> {
        goal.validate().map_err(|e| ApiError::field(e.field, e.reason))?;
        *lock(&self.goal) = Some((goal.clone(), Instant::now()));
        Ok(goal)
    }

    pub fn clear_goal(&self) {
        *lock(&self.goal) = None;
    }

    pub fn params(&self) -> WalkParams {
        lock(&self.params).clone()
    }

    pub fn set_params(&self, params: WalkParams) -> Result<WalkParams, ApiError> {
        params.validate().map_err(|e| ApiError::field(e.field, e.reason))?;
        *lock(&self.params) = params.clone();
        Ok(params)
    }

    pub fn set_walking(&self, walking: bool) -> Result<(), ApiError> {
        if walking {
            return Err(ApiError::new(
                409,
                "conflict",
                "walking is not available: this server runs the start-up controller and holds the robot's posture; \
                 the walking state machine is not part of it yet",
                Some("walking".into()),
            ));
        }
        Ok(())
    }

    pub fn estop_engaged(&self) -> bool {
        self.estop_engaged.load(Ordering::Relaxed)
    }

    /// Sends the e-stop straight to the robot.
    pub fn set_estop(&self, engaged: bool) -> Result<(), ApiError> {
        self.estop.estop(engaged).map_err(|e| ApiError::new(503, "unavailable", e, None))?;
        self.estop_engaged.store(engaged, Ordering::Relaxed);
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
        metric(
            "plugin_swaps_total",
            "counter",
            "Plugin swaps applied.",
            c.swaps_applied.load(Ordering::Relaxed) as f64,
        );
        metric(
            "plugin_swaps_refused_total",
            "counter",
            "Plugin swaps refused.",
            c.swaps_refused.load(Ordering::Relaxed) as f64,
        );
        metric(
            "planner_fallbacks_total",
            "counter",
            "Late or failed plans replaced by the LIPM fallback.",
            c.planner_fallbacks.load(Ordering::Relaxed) as f64,
        );
        metric(
            "http_requests_total",
            "counter",
            "HTTP requests served.",
            c.http_requests.load(Ordering::Relaxed) as f64,
        );
        metric(
            "zenoh_requests_total",
            "counter",
            "Zenoh API queries and samples handled.",
            c.zenoh_requests.load(Ordering::Relaxed) as f64,
        );
        metric(
            "zenoh_rejected_total",
            "counter",
            "Zenoh API requests answered with an error or dropped as invalid.",
            c.zenoh_rejected.load(Ordering::Relaxed) as f64,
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
        out
    }

    pub fn stop(&self) {
        lock(&self.control).stop();
    }
}
