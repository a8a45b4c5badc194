//! `pointfoot walk`: the whole robot in lockstep in one process, no network.
//! The simulated bridge runs embedded (`hardware::EmbeddedBridge`, one
//! control period per exchange) under the same control stack as the server
//! (estimator, walking state machine, whole-body controller) and the same
//! planning worker (deadline, LIPM fallback), as fast as the machine allows.
//! A plan's reply is applied at a fixed robot time after its request, so a
//! run repeats bit for bit from its seed.
//!
//! It measures what the paper claims on the full robot (the reversal time
//! after each switch against t′) and what a user checks (falls, goal, speed,
//! CoM height, steps, yaw, estimator error, tick and planner times), and
//! keeps the last seconds for the plots (`plot`).

pub mod elevation;
pub mod fleet;
pub mod plot;
pub mod push;
pub mod scenario;

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use nalgebra::{UnitQuaternion, Vector3};
use pointfoot_bridge::Bridge;
use pointfoot_control::walking::{Event, ModeCommand, Phase};
use pointfoot_control::{CONTROLLERS, ControlStack, JointCommand, Measurement};
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS, PipState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::hardware::EmbeddedBridge;
use crate::planning::{PlanSource, PlanningWorker, planner_goal, serve_ticket};
use crate::rt::{Hardware, Timing};
pub use scenario::{Resolved, Scenario};

/// How long the plots look back, s.
pub const PLOT_WINDOW: f64 = 4.0;

/// Robot time from a plan request to the tick that applies its reply, s
/// (the server's default plan deadline).
pub const PLAN_DELAY: f64 = 0.02;

/// The walk summary (`pointfoot walk` prints it as JSON).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub seed: u64,
    /// `sea`, `geared`, `mixed` (the robot's drives) or `ideal` (torque sources).
    pub actuators: &'static str,
    pub steps: u64,
    pub fell: bool,
    pub fall_time: Option<f64>,
    pub fall_reason: Option<String>,
    /// Robot time from `mode start` to the end, s.
    pub walked_s: f64,
    /// Horizontal distance to the goal at the end from the true CoM averaged
    /// over the last stride (the robot's position; the CoM itself sways), m.
    pub distance_to_goal: Option<f64>,
    /// The same in the estimator's frame: where the robot believes it is
    /// (the goal is set in that frame; the difference is odometry drift), m.
    pub distance_to_goal_estimate: Option<f64>,
    pub goal: Option<GoalSummary>,
    /// Mean true CoM velocity over the last `speed.steps` steps, m/s.
    pub speed: Option<SpeedSummary>,
    /// True CoM height against the surface, while stepping (from step 3), m.
    pub com_height_error_rms: f64,
    /// When the true CoM velocity reversed after each switch, against t′, s.
    pub reversal_time_error: ReversalSummary,
    pub step_length: Stats,
    pub step_width: Stats,
    pub yaw: YawSummary,
    pub estimator_error: EstimatorSummary,
    pub tick_compute_us: Quantiles,
    pub planner_time_us: Quantiles,
    pub planner_fallbacks: u64,
    /// Ticks on which the whole-body controller fell back to a simpler law
    /// (`wbic`: a QP that did not solve).
    pub controller_fallbacks: u64,
    /// |[ẋ(t′x), ẏ(t′y)]| at each planner's own root (before the goal bias),
    /// on the coupled PIP, per axis, m/s: ~0 for a search that solves the
    /// coupled problem; a decoupled one's error on a coupled surface.
    pub plan_root_residual: [Quantiles; 2],
    /// Re-plans posted because the CoM left the plan's prediction (`replan_deviation`).
    pub deviation_replans: u64,
    /// Plan requests that ran the rest of their swing faster or slower
    /// because the nominal timing could not reach the reversal (`step_time_scale`).
    pub retimed_plans: u64,
    /// Stances whose foot the estimator's slip detector flagged for
    /// `slip_time` (each sets `slip_width` when it is on), counted with it off too.
    pub slipped_stances: u64,
    /// Distance the feet slid on the ground while walking, m, and per step.
    pub slip: SlipSummary,
    /// The simulated rope harness holds the robot at the end (it caught a fall).
    pub caught: bool,
    /// The scenario's pushes as applied.
    pub pushes: Vec<push::PushRecord>,
    /// Robot time at which the true CoM first left the heightmap the terrain
    /// was sampled into (`ground_map`): beyond it the simulated ground is
    /// the map's edge, not the terrain, and the run says nothing about it.
    pub left_ground_map: Option<f64>,
    /// With `[restart]`: robot time the control stack died (a new one took over).
    pub restarted_at: Option<f64>,
    /// With `[elevation_map]`: the fit against the samples and the true terrain.
    pub elevation_fit: Option<elevation::FitReport>,
}

#[derive(Debug, Clone, Serialize)]
pub struct GoalSummary {
    /// The first step after which the robot (its estimated CoM averaged over
    /// a stride, two steps: the sway cancels) stayed within `tolerance` of
    /// the goal, which is set in the estimator's frame.
    pub reached_step: Option<u64>,
    /// Steps taken since then, all within `tolerance`.
    pub held_steps: u64,
    /// The first step whose stride came within `tolerance` (the goal was
    /// reached then, whatever came after).
    pub first_reached_step: Option<u64>,
    /// The longest run of steps within `tolerance`: "reached and held for N
    /// steps" even when a late excursion ends the run that `held_steps` counts.
    pub longest_hold: u64,
    /// The farthest a stride got from the goal after `first_reached_step`, m.
    pub max_distance_after_reached: Option<f64>,
    pub tolerance: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SpeedSummary {
    pub steps: u64,
    pub mean: [f64; 2],
    /// The goal's own velocity, when it has one.
    pub goal: Option<[f64; 2]>,
    /// |mean − goal|, m/s.
    pub error: Option<f64>,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Quantiles {
    pub p50: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Stats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReversalSummary {
    /// |reversal − t′| over both axes, s.
    pub median: f64,
    pub p95: f64,
    /// Per axis: the signed error's median (reversal − t′), |error| median and
    /// p95, and how many steps reversed (of those moving at the switch).
    pub x: AxisReversal,
    pub y: AxisReversal,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct AxisReversal {
    pub signed_median: f64,
    pub median: f64,
    pub p95: f64,
    pub reversed: u64,
    pub steps: u64,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct YawSummary {
    pub max_abs: f64,
    /// At the end, rad.
    pub last: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct EstimatorSummary {
    /// Estimated against true CoM position (the estimator's frame is the
    /// world's at the start; leg odometry drifts), m.
    pub com_rms: f64,
    /// The same with the CoM relative to the stance foot (what the
    /// controller and the planner use), m.
    pub com_relative_rms: f64,
    pub com_velocity_rms: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct SlipSummary {
    pub total: f64,
    pub per_step: f64,
}

/// One tick kept for the plots.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t: f64,
    pub phase: Phase,
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    pub height_target: f64,
    pub torque: [f64; 6],
    pub spring_torque: [f64; 6],
}

/// One step, as the plots draw it and `--trace` writes it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StepRecord {
    pub step: u64,
    /// Robot time of the planning model's switch (touchdown + the middle of the weight transfer).
    pub switch_time: f64,
    /// The plan: predicted switch state and footstep (the estimator's frame).
    pub planned_switch: Option<PipState>,
    pub planned_footstep: Option<[f64; 3]>,
    /// The landing target after the width bias (the estimator's frame).
    pub target: Option<[f64; 3]>,
    /// Where the foot landed, truth and estimate.
    pub landed: [f64; 3],
    pub landed_estimate: [f64; 3],
    /// The true and estimated CoM state at the switch (x, ẋ, y, ẏ), filled when it comes.
    pub switch_truth: Option<PipState>,
    pub switch_estimate: Option<PipState>,
    /// Time from the switch to the true CoM velocity's reversal on x and y, s.
    pub reversal: [Option<f64>; 2],
    /// True torso yaw at the touchdown, rad.
    pub yaw: f64,
}

/// What a run leaves for the plots.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// The last `PLOT_WINDOW` seconds, every tick.
    pub recent: VecDeque<Sample>,
    /// Every step.
    pub steps: Vec<StepRecord>,
    /// The true CoM every 10 ms while walking.
    pub path: Vec<[f64; 3]>,
    pub goal_path: Vec<[f64; 2]>,
    pub t_reversal: [f64; 2],
    /// The CoM and feet are the estimator's (a server's log), not the
    /// simulator's truth.
    pub estimated: bool,
}

impl Trace {
    /// What the plots' CoM and feet are: `true` or `estimated`.
    pub fn source(&self) -> &'static str {
        if self.estimated { "estimated" } else { "true" }
    }
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct WalkResult {
    pub summary: Summary,
    pub trace: Trace,
}

fn quantiles_us(h: &Histogram<u64>) -> Quantiles {
    let us = |v: u64| v as f64 / 1000.0;
    if h.is_empty() {
        return Quantiles::default();
    }
    Quantiles {
        p50: us(h.value_at_quantile(0.5)),
        p95: us(h.value_at_quantile(0.95)),
        p99: us(h.value_at_quantile(0.99)),
        max: us(h.max()),
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Quantiles of sorted values (NaN when there are none).
fn quantiles(sorted: &[f64]) -> Quantiles {
    Quantiles {
        p50: quantile(sorted, 0.5),
        p95: quantile(sorted, 0.95),
        p99: quantile(sorted, 0.99),
        max: sorted.last().copied().unwrap_or(f64::NAN),
    }
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn stats(v: &[f64]) -> Stats {
    if v.is_empty() {
        return Stats { min: f64::NAN, mean: f64::NAN, max: f64::NAN };
    }
    Stats {
        min: v.iter().copied().fold(f64::INFINITY, f64::min),
        mean: v.iter().sum::<f64>() / v.len() as f64,
        max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Yaw of a quaternion (x, y, z, w).
pub fn yaw(q: &[f64]) -> f64 {
    let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
    r.euler_angles().2
}

/// The reversal after one switch, per axis: the velocity's sign at the
/// switch, and whether it has changed yet. The walk's statistics and
/// `pointfoot plot` of a run log both time reversals with it.
#[derive(Debug, Clone, Copy)]
pub struct Reversal {
    switch_time: f64,
    sign: [f64; 2],
    done: [bool; 2],
}

impl Reversal {
    /// Starts at a switch, from the CoM velocity (x, y) there; an axis
    /// slower than [`MOVING`] has no sign to reverse.
    pub fn start(switch_time: f64, v: [f64; 2]) -> Self {
        let sign = v.map(|v| if v.abs() < MOVING { 0.0 } else { v.signum() });
        Reversal { switch_time, sign, done: [false; 2] }
    }

    /// Which axes were moving at the switch.
    pub fn moving(&self) -> [bool; 2] {
        self.sign.map(|s| s != 0.0)
    }

    /// At robot time `t` with velocity `v`: the time since the switch of
    /// each axis whose velocity changed sign on this tick (once per axis).
    pub fn observe(&mut self, t: f64, v: [f64; 2]) -> [Option<f64>; 2] {
        let mut out = [None; 2];
        for k in 0..2 {
            if !self.done[k] && self.sign[k] != 0.0 && v[k] * self.sign[k] <= 0.0 {
                self.done[k] = true;
                out[k] = Some(t - self.switch_time);
            }
        }
        out
    }
}

/// `foot_placement_error`: each delivered footstep moved by a seeded offset,
/// uniform in a disc (the footstep's height follows the terrain).
struct PlacementError {
    radius: f64,
    rng: ChaCha8Rng,
}

impl PlacementError {
    fn new(radius: f64, seed: u64) -> Self {
        // Its own stream: the sensor noise of a seed stays what it was.
        Self { radius, rng: ChaCha8Rng::seed_from_u64(seed ^ 0x666f_6f74_7374_6570) }
    }

    fn displace(&mut self, footstep: &mut [f64; 3], terrain: &dyn HeightSurface) {
        let r = self.radius * self.rng.random::<f64>().sqrt();
        let a = std::f64::consts::TAU * self.rng.random::<f64>();
        footstep[0] += r * a.cos();
        footstep[1] += r * a.sin();
        footstep[2] = terrain.height(footstep[0], footstep[1]);
    }
}

/// Velocity below which a step does not count for the reversal statistics
/// (its sign is noise), m/s.
pub const MOVING: f64 = 0.02;

/// Runs a resolved scenario to its end (steps, duration or a fall).
pub fn run(r: &Resolved) -> Result<WalkResult> {
    run_with(r, Hooks::default())
}

/// What a host can attach to a run: a run log and a progress report.
#[derive(Default)]
pub struct Hooks<'a> {
    /// Every tick's frame (with the simulator's truth) and every state
    /// machine event go to this run log.
    pub record: Option<&'a mut crate::record::RecordTx>,
    /// Called every 100 ticks with the steps taken and the robot time.
    pub progress: Option<&'a mut dyn FnMut(u64, f64)>,
}

impl std::fmt::Debug for Hooks<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hooks").field("record", &self.record.is_some()).finish_non_exhaustive()
    }
}

/// [`run`] with a run log and a progress report.
pub fn run_with(r: &Resolved, hooks: Hooks<'_>) -> Result<WalkResult> {
    let mut walk = Walk::new(Arc::new(r.clone()), hooks, Arc::new(PlanningWorker::new()))?;
    while !walk.tick()? {}
    Ok(walk.finish())
}

/// The scenario's control stack: its controller over a fresh estimator and
/// state machine, plans applied `PLAN_DELAY` after their request.
fn build_stack(r: &Resolved) -> Result<ControlStack> {
    let s = &r.scenario;
    let controller = CONTROLLERS
        .build(&PluginSpec::with_params(&s.controller.kind, s.controller.params.clone()))
        .context("scenario [controller]")?;
    let mut stack = ControlStack::new(
        r.robot.clone(),
        controller,
        r.gait,
        r.surface.clone(),
        r.terrain.clone(),
    )
    .context("scenario [controller]")?;
    stack.machine_mut().set_plan_delay(PLAN_DELAY);
    Ok(stack)
}

/// Where the scenario's goal is at robot time `t`, once it has started.
fn goal_at(r: &Resolved, t: f64) -> Option<[f64; 2]> {
    r.goal.as_ref().filter(|(_, t0)| t >= *t0).map(|(g, t0)| g.position_at(t - t0))
}

/// One walking robot in lockstep, a tick at a time: the embedded bridge, the
/// control stack, its plans and the statistics of the summary. [`run_with`]
/// ticks one to its end; a fleet thread (`fleet`) ticks several in turn.
pub struct Walk<'h> {
    r: Arc<Resolved>,
    hooks: Hooks<'h>,
    surface: Arc<dyn HeightSurface>,
    terrain: Arc<dyn HeightSurface>,
    planner: Arc<dyn FootstepPlanner>,
    stack: ControlStack,
    hw: EmbeddedBridge,
    _sink: crate::hardware::EmbeddedSink,
    worker: Arc<PlanningWorker>,
    n: usize,
    /// The simulator's truth of this tick (copied into reused buffers).
    truth: pointfoot_bridge::wire::GroundTruth,
    /// Keep the plots' samples (`Trace::recent`, `path`, `goal_path`).
    keep_plots: bool,
    m: Measurement,
    cmd: JointCommand,
    max_steps: u64,
    duration: f64,
    compute: Histogram<u64>,
    plan_us: Vec<f64>,
    host_fallbacks: u64,
    trace: Trace,
    fall: Option<(f64, String)>,
    started: bool,
    start_time: f64,
    h_err2: f64,
    h_n: u64,
    e_p2: f64,
    e_rel2: f64,
    e_v2: f64,
    e_n: u64,
    yaw_max: f64,
    last_yaw: f64,
    /// Where the approach to a point goal began (`planning::planner_goal`).
    approach: Option<crate::planning::Approach>,
    reversals: [Vec<f64>; 2],
    moving_steps: [u64; 2],
    current: Option<Reversal>,
    pending_switch: Option<f64>,
    lengths: Vec<f64>,
    widths: Vec<f64>,
    last_landing: Option<[f64; 3]>,
    /// (step, time, the true CoM averaged over the step that ended there).
    touchdowns: Vec<(u64, f64, [f64; 2])>,
    step_sum: Vector3<f64>,
    step_n: u32,
    /// The same in the estimator's frame (the one the goal and planner use).
    est_touchdowns: Vec<[f64; 2]>,
    est_sum: Vector3<f64>,
    last_plan: Option<(PipState, [f64; 3])>,
    root_residuals: Vec<[f64; 2]>,
    left_map: Option<f64>,
    slip0: Option<f64>,
    slip_end: f64,
    end_after: Option<f64>,
    steps: u64,
    tick: u64,
    /// `[restart]` while it has not happened; the steps before it; when `mode start` is due.
    restart: Option<scenario::Restart>,
    restarted_at: Option<f64>,
    step_offset: u64,
    start_at: f64,
    pushes: push::PushSchedule,
    placement: PlacementError,
}

impl std::fmt::Debug for Walk<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Walk")
            .field("steps", &self.steps)
            .field("tick", &self.tick)
            .finish_non_exhaustive()
    }
}

impl<'h> Walk<'h> {
    /// Builds the robot of a resolved scenario; its plans go to `worker`
    /// (one worker can serve every robot a thread ticks).
    pub fn new(r: Arc<Resolved>, hooks: Hooks<'h>, worker: Arc<PlanningWorker>) -> Result<Self> {
        let s = &r.scenario;
        let (surface, terrain) = (r.surface.clone(), r.terrain.clone());
        let planner: Arc<dyn FootstepPlanner> = Arc::from(
            PLANNERS
                .build(&PluginSpec::with_params(&s.planner.kind, s.planner.params.clone()))
                .context("scenario [planner]")?,
        );
        let stack = build_stack(&r)?;
        let bridge = Bridge::new(r.robot.clone(), &r.bridge).context("scenario [bridge]")?;
        let (mut hw, sink) = EmbeddedBridge::new(bridge, &r.robot, Timing::Lockstep);
        let truth = hw.bridge_mut().ground_truth().clone();
        let n = r.robot.config.actuators.len();
        let pushes = push::PushSchedule::new(&s.pushes, &r.robot, r.gait);
        let placement = PlacementError::new(s.foot_placement_error, s.seed);
        Ok(Walk {
            hooks,
            surface,
            terrain,
            planner,
            stack,
            hw,
            _sink: sink,
            worker,
            n,
            truth,
            keep_plots: true,
            m: Measurement::zeros(n),
            cmd: JointCommand::zeros(n),
            max_steps: s.steps.unwrap_or(u64::MAX),
            duration: s.duration.unwrap_or(f64::INFINITY),
            compute: Histogram::<u64>::new_with_bounds(1, 60_000_000, 3)?,
            plan_us: Vec::new(),
            host_fallbacks: 0,
            trace: Trace { t_reversal: r.gait.t_reversal, ..Trace::default() },
            fall: None,
            started: false,
            start_time: f64::NAN,
            h_err2: 0.0,
            h_n: 0,
            e_p2: 0.0,
            e_rel2: 0.0,
            e_v2: 0.0,
            e_n: 0,
            yaw_max: 0.0,
            last_yaw: 0.0,
            approach: None,
            reversals: [Vec::new(), Vec::new()],
            moving_steps: [0; 2],
            current: None,
            pending_switch: None,
            lengths: Vec::new(),
            widths: Vec::new(),
            last_landing: None,
            touchdowns: Vec::new(),
            step_sum: Vector3::zeros(),
            step_n: 0,
            est_touchdowns: Vec::new(),
            est_sum: Vector3::zeros(),
            last_plan: None,
            root_residuals: Vec::new(),
            left_map: None,
            slip0: None,
            slip_end: 0.0,
            end_after: None,
            steps: 0,
            tick: 0,
            restart: s.restart,
            restarted_at: None,
            step_offset: 0,
            start_at: r.start_time,
            pushes,
            placement,
            r,
        })
    }

    /// Without the plots' samples (the last seconds and the CoM path): a
    /// fleet keeps only the summary and the step records.
    pub fn without_plots(mut self) -> Self {
        self.keep_plots = false;
        self
    }

    /// Steps taken (touchdowns since the start).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Robot time, s.
    pub fn time(&self) -> f64 {
        self.m.time
    }

    /// Advances one control period; true once the run is over (its steps,
    /// its duration, or half a second after a fall).
    pub fn tick(&mut self) -> Result<bool> {
        let r: &Resolved = &self.r;
        let s = &r.scenario;
        self.tick += 1;
        let link = self
            .hw
            .exchange(&self.cmd, &mut self.m)
            .context("the embedded bridge refused a command")?;
        let t = self.m.time;
        if !self.started
            && self.start_at.is_infinite()
            // The state machine has seen the last tick's measurement, not yet this one's.
            && !self.stack.machine().harness_busy()
            && !self.m.harness_moving
        {
            self.start_at = t + r.start_time;
        }
        if !self.started && t >= self.start_at {
            self.stack
                .command(ModeCommand::Start)
                .map_err(|e| anyhow::anyhow!("mode start: {e}"))?;
            self.started = true;
            self.start_time = t;
        }
        // A dropped sample (a bridge fault) leaves the last measurement in place, as the server does.
        let _ = link;
        let clock = Instant::now();
        self.stack.tick(&self.m, &mut self.cmd).context("the controller failed a tick")?;
        let compute_ns = clock.elapsed().as_nanos().max(1) as u64;
        self.compute.record(compute_ns).ok();
        let machine = self.stack.machine_mut();
        while let Some(h) = machine.take_harness_request() {
            self.hw.harness(h);
        }
        if let Some(ticket) = machine.take_plan_request() {
            // Served at once with a deadline no planner reaches in lockstep;
            // applied PLAN_DELAY later in robot time (the state machine holds it).
            let com = [ticket.request.state.x, ticket.request.state.y];
            let goal = r.goal.as_ref().filter(|(_, t0)| ticket.time >= *t0).map(|(g, t0)| {
                planner_goal(g, *t0, ticket.time, com, r.gait.approach_speed, &mut self.approach)
            });
            let outcome = serve_ticket(
                &self.worker,
                &ticket,
                goal,
                self.surface.clone(),
                self.terrain.clone(),
                self.planner.clone(),
                Duration::from_secs(5),
            );
            if let Ok(mut o) = outcome {
                self.plan_us.push(o.elapsed_us);
                let fallback = matches!(o.source, PlanSource::Fallback { .. });
                self.host_fallbacks += u64::from(fallback);
                if s.foot_placement_error > 0.0 {
                    self.placement.displace(&mut o.plan.footstep, self.terrain.as_ref());
                }
                machine.deliver_plan(ticket.id, o.plan, fallback);
            }
        }
        copy_truth(&mut self.truth, self.hw.bridge_mut().ground_truth());
        let truth = &self.truth;
        let true_com = Vector3::from(truth.com);
        let true_vel = Vector3::from(truth.com_velocity);
        while let Some(ev) = self.stack.machine_mut().take_event() {
            if let Some(rec) = self.hooks.record.as_deref_mut() {
                rec.send_event(ev);
            }
            match ev {
                Event::Touchdown { step, switch_time, position, target, .. } => {
                    self.steps = self.step_offset + step;
                    self.pending_switch = Some(switch_time);
                    // The landing foot is the one that just touched: the truth's.
                    let side = self.stack.machine().stance().other();
                    let foot = truth.feet[pointfoot_control::reference::foot_index(side)];
                    let landed = foot.position;
                    if let Some(prev) = self.last_landing {
                        let (sy, cy) = self.last_yaw.sin_cos();
                        let d = [landed[0] - prev[0], landed[1] - prev[1]];
                        self.lengths.push((cy * d[0] + sy * d[1]).abs());
                        self.widths.push((-sy * d[0] + cy * d[1]).abs());
                    }
                    self.last_landing = Some(landed);
                    let mean = if self.step_n > 0 {
                        self.step_sum / f64::from(self.step_n)
                    } else {
                        true_com
                    };
                    self.touchdowns.push((step, t, [mean.x, mean.y]));
                    let est_mean =
                        if self.step_n > 0 { self.est_sum / f64::from(self.step_n) } else { mean };
                    self.est_touchdowns.push([est_mean.x, est_mean.y]);
                    (self.step_sum, self.est_sum, self.step_n) =
                        (Vector3::zeros(), Vector3::zeros(), 0);
                    self.trace.steps.push(StepRecord {
                        step,
                        switch_time,
                        planned_switch: self.last_plan.map(|p| p.0),
                        planned_footstep: self.last_plan.map(|p| p.1),
                        target: Some(target),
                        landed,
                        landed_estimate: position,
                        switch_truth: None,
                        switch_estimate: None,
                        reversal: [None; 2],
                        yaw: yaw(&truth.q[3..7]),
                    });
                }
                Event::Plan { switch_state, footstep, root_residual, .. } => {
                    let [x, xd, y, yd] = switch_state;
                    self.last_plan = Some((PipState::new(x, xd, y, yd), footstep));
                    self.root_residuals.push(root_residual.map(f64::abs));
                }
                Event::Fall { time, reason, .. } => {
                    let reason = serde_json::to_value(reason)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_owned))
                        .unwrap_or_default();
                    self.fall.get_or_insert((time, reason));
                    self.end_after.get_or_insert(time + 0.5);
                }
                _ => {}
            }
        }
        let phase = self.stack.machine().phase();
        let walking = phase.is_walking();
        let machine = self.stack.machine();
        let since = t - machine.phase_start();
        for d in self.pushes.due(t, phase, since, machine.stance(), self.steps) {
            self.hw.bridge_mut().disturb(&d).context("scenario [[push]]")?;
        }
        // Reversal: from each switch, the first sign change of each axis's velocity.
        if let Some(sw) = self.pending_switch
            && t >= sw
        {
            self.pending_switch = None;
            let rev = Reversal::start(sw, [true_vel.x, true_vel.y]);
            for k in 0..2 {
                self.moving_steps[k] += u64::from(rev.moving()[k]);
            }
            self.current = Some(rev);
            if let Some(rec) = self.trace.steps.last_mut() {
                let e = self.stack.estimate();
                rec.switch_truth =
                    Some(PipState::new(true_com.x, true_vel.x, true_com.y, true_vel.y));
                rec.switch_estimate =
                    Some(PipState::new(e.com.x, e.com_velocity.x, e.com.y, e.com_velocity.y));
            }
        }
        if let Some(rev) = &mut self.current {
            let found = rev.observe(t, [true_vel.x, true_vel.y]);
            for k in 0..2 {
                if let Some(dt) = found[k] {
                    self.reversals[k].push(dt - r.gait.t_reversal[k]);
                    if let Some(rec) = self.trace.steps.last_mut() {
                        rec.reversal[k] = Some(dt);
                    }
                }
            }
        }
        if self.left_map.is_none()
            && r.ground_map.is_some_and(|h| true_com.x.abs() > h || true_com.y.abs() > h)
        {
            self.left_map = Some(t);
        }
        self.step_sum += true_com;
        self.est_sum += self.stack.estimate().com;
        self.step_n += 1;
        if walking {
            let y = yaw(&truth.q[3..7]);
            self.last_yaw = y;
            self.yaw_max = self.yaw_max.max(y.abs());
            let e = self.stack.estimate();
            let stance = pointfoot_control::reference::foot_index(self.stack.machine().stance());
            let true_stance = Vector3::from(truth.feet[stance].position);
            self.e_p2 += (e.com - true_com).norm_squared();
            self.e_rel2 += ((e.com - e.feet[stance]) - (true_com - true_stance)).norm_squared();
            self.e_v2 += (e.com_velocity - true_vel).norm_squared();
            self.e_n += 1;
            if self.steps >= 3 {
                let target = self.surface.height(true_com.x, true_com.y);
                self.h_err2 += (true_com.z - target).powi(2);
                self.h_n += 1;
            }
            let slip = truth.feet[0].slip_distance + truth.feet[1].slip_distance;
            self.slip0.get_or_insert(slip);
            self.slip_end = slip;
        }
        if self.keep_plots && walking && self.tick.is_multiple_of(10) {
            self.trace.path.push(true_com.into());
            if let Some(g) = goal_at(r, t) {
                self.trace.goal_path.push(g);
            }
        }
        let state = self.hw.bridge().latest_state();
        let mut sample = Sample {
            t,
            phase,
            com: true_com,
            com_velocity: true_vel,
            height_target: self.surface.height(true_com.x, true_com.y),
            torque: [0.0; 6],
            spring_torque: [0.0; 6],
        };
        for k in 0..self.n.min(6) {
            sample.torque[k] = self.cmd.torque[k];
            sample.spring_torque[k] = state.spring_torque[k];
        }
        if let Some(rec) = self.hooks.record.as_deref_mut() {
            let f = rec.frame_mut();
            f.capture(self.tick, &self.stack, &self.m, &self.cmd, compute_ns);
            f.goal = goal_at(r, t);
            let mut spring = [0.0; crate::record::MAX_ACTUATORS];
            let k = self.n.min(spring.len());
            spring[..k].copy_from_slice(&state.spring_torque[..k]);
            let mut base = [0.0; 7];
            base.copy_from_slice(&truth.q[..7]);
            f.truth = Some(crate::record::TruthFrame {
                com: truth.com,
                com_velocity: truth.com_velocity,
                base,
                feet: [truth.feet[0].position, truth.feet[1].position],
                slip: [truth.feet[0].slip_distance, truth.feet[1].slip_distance],
                spring_torque: spring,
            });
            rec.send_frame();
        }
        if self.tick.is_multiple_of(100)
            && let Some(p) = self.hooks.progress.as_deref_mut()
        {
            p(self.steps, t);
        }
        if self.keep_plots {
            self.trace.recent.push_back(sample);
            while self.trace.recent.front().is_some_and(|f| f.t < t - PLOT_WINDOW) {
                self.trace.recent.pop_front();
            }
        }
        let done = self.steps >= self.max_steps
            || (self.started && t - self.start_time >= self.duration)
            || self.end_after.is_some_and(|e| t >= e)
            || (!self.started && t > self.start_at + 1.0)
            // A rig that never settles after a restart ends the run.
            || (!self.started && self.restarted_at.is_some_and(|r0| t > r0 + 600.0));
        if !done
            && let Some(restart) = self.restart
            && self.steps >= restart.step
            && phase == Phase::Lift
        {
            self.restart_stack(restart)?;
        }
        Ok(done)
    }

    /// `[restart]`: no commands for `down` s (the bridge's watchdog damps,
    /// the rope catches), then a new control stack that starts up from
    /// where the robot hangs and walks again `start_time` later.
    fn restart_stack(&mut self, restart: scenario::Restart) -> Result<()> {
        self.restart = None;
        self.restarted_at = Some(self.m.time);
        let bridge = self.hw.bridge_mut();
        let ticks = (restart.down / bridge.period()).round() as u64;
        for _ in 0..ticks {
            bridge.advance();
        }
        let now = self.hw.bridge().time();
        self.stack = build_stack(&self.r)?;
        // Sent with the next tick's requests.
        self.stack.machine_mut().hold_where_it_hangs(now);
        self.cmd = JointCommand::zeros(self.n);
        self.step_offset = self.steps;
        self.started = false;
        // As an experimenter would: `mode start` once the rig has raised
        // the robot to its held height and it has hung there as long as a
        // fresh one does.
        self.start_at = f64::INFINITY;
        (self.pending_switch, self.current, self.last_landing, self.last_plan) =
            (None, None, None, None);
        Ok(())
    }

    /// The summary and the trace of the run so far.
    pub fn finish(mut self) -> WalkResult {
        let r: &Resolved = &self.r;
        let s = &r.scenario;

        let t_end = self.m.time;
        let goal_now = goal_at(r, t_end);
        let true_end = match self.touchdowns.as_slice() {
            [.., a, b] => [0.5 * (a.2[0] + b.2[0]), 0.5 * (a.2[1] + b.2[1])],
            [a] => a.2,
            [] => [0.0, 0.0],
        };
        let distance =
            |p: [f64; 2]| goal_now.map(|g| ((g[0] - p[0]).powi(2) + (g[1] - p[1]).powi(2)).sqrt());
        let distance_to_goal = distance(true_end);
        let est_end = match self.est_touchdowns.as_slice() {
            [.., a, b] => [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])],
            [a] => *a,
            [] => [0.0, 0.0],
        };
        let distance_to_goal_estimate = distance(est_end);
        let goal = r.goal.as_ref().map(|_| {
            let tolerance = 0.15;
            // The last run of steps within tolerance that lasts to the end, the
            // position averaged over a stride (two steps: the sway cancels).
            // In the estimator's frame, where the goal is set: the controller's
            // doing; the truth's distance adds the odometry drift.
            let strides: Vec<(u64, f64, [f64; 2])> = self
                .touchdowns
                .windows(2)
                .zip(self.est_touchdowns.windows(2))
                .map(|(w, e)| {
                    (w[1].0, w[1].1, [0.5 * (e[0][0] + e[1][0]), 0.5 * (e[0][1] + e[1][1])])
                })
                .collect();
            let distances: Vec<(u64, Option<f64>)> = strides
                .iter()
                .map(|&(step, t, c)| {
                    let d = goal_at(r, t)
                        .map(|g| ((g[0] - c[0]).powi(2) + (g[1] - c[1]).powi(2)).sqrt());
                    (step, d)
                })
                .collect();
            goal_holds(&distances, self.steps, tolerance)
        });
        let speed = {
            let window = 200u64.min(self.steps.saturating_sub(10));
            let last = self.touchdowns.last();
            let first = self.touchdowns.iter().rev().nth(window as usize);
            match (first, last, window > 0) {
                (Some(a), Some(b), true) if b.1 > a.1 => {
                    let dt = b.1 - a.1;
                    let mean = [(b.2[0] - a.2[0]) / dt, (b.2[1] - a.2[1]) / dt];
                    let g = r.goal.as_ref().and_then(|(g, _)| g.velocity);
                    let error =
                        g.map(|g| ((mean[0] - g[0]).powi(2) + (mean[1] - g[1]).powi(2)).sqrt());
                    Some(SpeedSummary { steps: window, mean, goal: g, error })
                }
                _ => None,
            }
        };
        let axis = |k: usize| {
            let e = &self.reversals[k];
            let abs = sorted(e.iter().map(|x| x.abs()).collect());
            AxisReversal {
                signed_median: quantile(&sorted(e.clone()), 0.5),
                median: quantile(&abs, 0.5),
                p95: quantile(&abs, 0.95),
                reversed: e.len() as u64,
                steps: self.moving_steps[k],
            }
        };
        let pooled = sorted(self.reversals.iter().flatten().map(|x| x.abs()).collect());
        let plan_sorted = sorted(self.plan_us.clone());
        let slip_total = self.slip_end - self.slip0.unwrap_or(self.slip_end);
        let fall_at = self.fall.as_ref().map(|f| f.0);
        let summary = Summary {
            seed: s.seed,
            actuators: actuator_label(r),
            steps: self.steps,
            fell: self.fall.is_some(),
            fall_time: self.fall.as_ref().map(|f| f.0),
            fall_reason: self.fall.map(|f| f.1),
            walked_s: if self.started { t_end - self.start_time } else { 0.0 },
            distance_to_goal,
            distance_to_goal_estimate,
            goal,
            speed,
            com_height_error_rms: if self.h_n > 0 {
                (self.h_err2 / self.h_n as f64).sqrt()
            } else {
                f64::NAN
            },
            reversal_time_error: ReversalSummary {
                median: quantile(&pooled, 0.5),
                p95: quantile(&pooled, 0.95),
                x: axis(0),
                y: axis(1),
            },
            step_length: stats(&self.lengths),
            step_width: stats(&self.widths),
            yaw: YawSummary { max_abs: self.yaw_max, last: self.last_yaw },
            estimator_error: EstimatorSummary {
                com_rms: (self.e_p2 / self.e_n.max(1) as f64).sqrt(),
                com_relative_rms: (self.e_rel2 / self.e_n.max(1) as f64).sqrt(),
                com_velocity_rms: (self.e_v2 / self.e_n.max(1) as f64).sqrt(),
            },
            tick_compute_us: quantiles_us(&self.compute),
            planner_time_us: quantiles(&plan_sorted),
            planner_fallbacks: self.host_fallbacks + self.stack.machine().lift_deadline_fallbacks(),
            controller_fallbacks: self.stack.controller_fallbacks(),
            plan_root_residual: [0, 1].map(|k| {
                quantiles(&sorted(
                    self.root_residuals.iter().map(|r| r[k]).filter(|r| r.is_finite()).collect(),
                ))
            }),
            deviation_replans: self.stack.machine().deviation_replans(),
            retimed_plans: self.stack.machine().retimed_plans(),
            slipped_stances: self.stack.machine().slipped_stances(),
            slip: SlipSummary {
                total: slip_total,
                per_step: if self.steps > 0 { slip_total / self.steps as f64 } else { 0.0 },
            },
            caught: self.hw.bridge_mut().ground_truth().fallen,
            pushes: self.pushes.finish(fall_at),
            left_ground_map: self.left_map,
            restarted_at: self.restarted_at,
            elevation_fit: r.elevation_fit,
        };
        WalkResult { summary, trace: self.trace }
    }
}

/// `dst = src.clone()` without allocating once `dst`'s buffers are sized
/// (every field named: a new one is a compile error here, not a stale copy).
fn copy_truth(
    dst: &mut pointfoot_bridge::wire::GroundTruth,
    src: &pointfoot_bridge::wire::GroundTruth,
) {
    let pointfoot_bridge::wire::GroundTruth {
        version,
        seq,
        t,
        q,
        v,
        com,
        com_velocity,
        feet,
        harness_force,
        fallen,
    } = src;
    (dst.version, dst.seq, dst.t) = (*version, *seq, *t);
    dst.q.clone_from(q);
    dst.v.clone_from(v);
    (dst.com, dst.com_velocity, dst.feet) = (*com, *com_velocity, *feet);
    (dst.harness_force, dst.fallen) = (*harness_force, *fallen);
}

/// `ideal` (torque sources), else the robot's drives: `sea`, `geared` or `mixed`.
fn actuator_label(r: &Resolved) -> &'static str {
    if r.bridge.actuators.ideal {
        return "ideal";
    }
    let geared = r.robot.config.actuators.iter().filter(|a| a.geared.is_some()).count();
    match geared {
        0 => "sea",
        n if n == r.robot.config.actuators.len() => "geared",
        _ => "mixed",
    }
}

/// The goal's summary from each stride's distance to it (`None` while no
/// goal is set), in step order, `steps` being the walk's last step.
fn goal_holds(strides: &[(u64, Option<f64>)], steps: u64, tolerance: f64) -> GoalSummary {
    let (mut reached, mut first) = (None, None);
    let (mut longest, mut farthest) = (0, None::<f64>);
    // The last step whose stride was within tolerance.
    let mut last_inside = 0;
    for &(step, d) in strides {
        let inside = d.is_some_and(|d| d <= tolerance);
        if first.is_some()
            && let Some(d) = d
        {
            farthest = Some(farthest.map_or(d, |f| f.max(d)));
        }
        match (inside, reached) {
            (true, None) => {
                reached = Some(step);
                first.get_or_insert(step);
            }
            (false, Some(k)) => {
                longest = longest.max(last_inside - k);
                reached = None;
            }
            _ => {}
        }
        if inside {
            last_inside = step;
        }
    }
    let held_steps = reached.map_or(0, |k| steps - k);
    GoalSummary {
        reached_step: reached,
        held_steps,
        first_reached_step: first,
        longest_hold: longest.max(held_steps),
        max_distance_after_reached: farthest,
        tolerance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pointfoot_plugins::surface::Platform;

    /// A goal set at step 3, reached at 5, held to 9, left for two strides
    /// (0.2 m), reached again at 12 and held to the end (step 15): the last
    /// run is 3 steps, the longest 4, the farthest excursion 0.2 m.
    #[test]
    fn goal_holds_counts_the_last_and_the_longest_run() {
        let d = |k: u64| match k {
            0..3 => None,
            3 | 4 => Some(0.5),
            10 | 11 => Some(0.2),
            _ => Some(0.1),
        };
        let strides: Vec<_> = (1..=15).map(|k| (k, d(k))).collect();
        let g = goal_holds(&strides, 15, 0.15);
        assert_eq!(g.first_reached_step, Some(5));
        assert_eq!(g.reached_step, Some(12));
        assert_eq!(g.held_steps, 3);
        assert_eq!(g.longest_hold, 4);
        assert_eq!(g.max_distance_after_reached, Some(0.2));
        let never = goal_holds(&[(1, None), (2, Some(0.3))], 2, 0.15);
        assert_eq!((never.reached_step, never.first_reached_step), (None, None));
        assert_eq!((never.held_steps, never.longest_hold), (0, 0));
        assert_eq!(never.max_distance_after_reached, None);
    }

    /// The offsets lie in the disc and are uniform over its area (E r² =
    /// R²/2, a quarter of them inside R/2, the four quadrants equally
    /// often, within 4σ of 20 000 draws); the footstep's height is the
    /// terrain's under its new place.
    #[test]
    fn placement_errors_are_uniform_in_the_disc() {
        let terrain = Platform::new(0.0, 0.07, [1.0, 0.0], 0.0, 0.3, 0.6).unwrap();
        let radius = 0.02;
        let mut e = PlacementError::new(radius, 7);
        let n = 20_000;
        let (mut r2, mut inner, mut quadrant) = (0.0, 0, [0usize; 4]);
        for _ in 0..n {
            let mut f = [0.1, 0.0, 0.0];
            e.displace(&mut f, &terrain);
            let (dx, dy) = (f[0] - 0.1, f[1]);
            let d2 = dx * dx + dy * dy;
            assert!(d2 <= radius * radius * (1.0 + 1e-12));
            assert!((f[2] - terrain.height(f[0], f[1])).abs() < 1e-15);
            r2 += d2 / (radius * radius);
            inner += usize::from(d2 < 0.25 * radius * radius);
            quadrant[usize::from(dx < 0.0) + 2 * usize::from(dy < 0.0)] += 1;
        }
        let n_f = n as f64;
        // r²/R² is uniform on [0, 1]: mean 1/2, σ of the mean 1/√(12 n).
        assert!((r2 / n_f - 0.5).abs() < 4.0 / (12.0 * n_f).sqrt(), "{}", r2 / n_f);
        let binomial =
            |k: usize, p: f64| (k as f64 - n_f * p).abs() < 4.0 * (n_f * p * (1.0 - p)).sqrt();
        assert!(binomial(inner, 0.25), "{inner}");
        assert!(quadrant.iter().all(|&k| binomial(k, 0.25)), "{quadrant:?}");
    }
}
