//! The real-time control loop, on a thread of its own.
//!
//! Each tick: exchange with the robot (send the last command, take the newest
//! sample), check it, run the control stack (estimator → walking state
//! machine → whole-body controller, `pointfoot_control::ControlStack`),
//! record timing, publish a status snapshot. The loop never allocates, never
//! blocks on a lock that other code can hold, never awaits and never logs.
//! Everything crosses through wait-free SPSC rings (`rtrb`): updates in
//! (controller swaps, surfaces, gait parameters, mode commands; each with a
//! ticket, refusals come back with their reason), retired plugins out (to be
//! dropped off the thread), footstep plan requests out and replies in (served
//! by the application's planning service), state machine events out; the
//! status goes out through a triple buffer. Anything slow (building and
//! configuring a controller, planning, dropping the old plugin) happens on
//! the other side.
//!
//! Plans: in real time a reply is applied at the first tick it is there, and
//! the lift never waits for it (the state machine falls back on its own at
//! the end of the lift). In lockstep the reply is applied at a fixed robot
//! time after the request (`LoopConfig::lockstep_plan_delay`), the loop
//! waiting for it if needed, so a run repeats exactly.

pub mod hardware;
pub mod mock;
pub mod stats;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pointfoot_control::tuning::Tuning;
use pointfoot_control::walking::{Event, FallReason, GaitParams, ModeCommand, Phase, PlanTicket};
use pointfoot_control::{ControlStack, JointCommand, Measurement, WholeBodyController};
use pointfoot_model::config::Robot;
use pointfoot_plugins::surface::Flat;
use pointfoot_plugins::{FootstepPlan, HeightSurface, Side};

use crate::record::RecordTx;

pub use hardware::{Hardware, HardwareError, Link, Timing};
pub use stats::{TickStats, TickSummary};

/// Why the loop is not running its controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeReason {
    /// The link reported an error.
    LinkDown,
    /// No fresh sample for longer than the stale timeout.
    StaleState,
    /// A sample with non-finite or out-of-range values.
    BadState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "mode", content = "reason")]
pub enum LoopMode {
    /// Waiting for the first sample.
    Starting,
    /// Running the active controller.
    Active,
    /// Commanding damping until the robot is healthy again.
    Safe(SafeReason),
}

#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Control period.
    pub period: Duration,
    /// A sample older than this puts the loop in safe mode.
    pub stale_timeout: Duration,
    /// Joint speed above which a sample is out of range, rad/s.
    pub max_joint_speed: f64,
    /// SCHED_FIFO priority of the loop thread in real-time timing (1-99); 0 keeps
    /// the default scheduler. Refused (no CAP_SYS_NICE) means the default one.
    pub rt_priority: u8,
    /// Lockstep: robot time from a plan request to the tick that applies its
    /// reply (the loop waits for the reply there), s.
    pub lockstep_plan_delay: f64,
    /// Healthy ticks the loop waits in safe mode before it leaves it: a link
    /// that stalls again and again is then held in safe mode, not entered
    /// and left at every stall. Counted in ticks, so lockstep stays
    /// reproducible.
    pub safe_exit_ticks: u32,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            period: Duration::from_millis(1),
            stale_timeout: Duration::from_millis(10),
            max_joint_speed: 100.0,
            rt_priority: 0,
            lockstep_plan_delay: 0.02,
            safe_exit_ticks: 500,
        }
    }
}

/// Longest a lockstep loop waits for a plan reply before the state machine's
/// own fallback takes over, wall time.
pub const LOCKSTEP_PLAN_WAIT: Duration = Duration::from_secs(2);

/// Puts the calling thread under SCHED_FIFO at `priority`, so builds, HTTP
/// clients and the simulated bridge cannot preempt the loop for long.
#[cfg(target_os = "linux")]
pub fn set_fifo_priority(priority: u8) -> Result<(), String> {
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) reads only `param`, a valid local.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().to_string()) }
}

#[cfg(not(target_os = "linux"))]
pub fn set_fifo_priority(_priority: u8) -> Result<(), String> {
    Err("real-time priority is only implemented on Linux".into())
}

/// What the loop publishes every tick, copied in place (no allocation).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoopStatus {
    pub tick: u64,
    /// Robot time of the newest sample, s.
    pub time: f64,
    pub mode: LoopMode,
    /// Times the loop entered safe mode.
    pub safe_entries: u64,
    /// At the last safe-mode entry: how long since the last fresh sample, s
    /// (the stale timeout plus the reaction time for a lost link).
    pub safe_entry_after_fresh: f64,
    pub controller: &'static str,
    /// Controller swaps applied.
    pub swaps_applied: u64,
    /// The walking state machine: phase, stance foot, steps taken, the last fall.
    pub phase: Phase,
    pub stance: Side,
    pub steps: u64,
    pub fall: Option<(f64, FallReason)>,
    /// Plans replaced by the state machine's own fallback at the end of a lift.
    pub lift_deadline_fallbacks: u64,
    /// Ticks on which the whole-body controller fell back to a simpler law
    /// (`wbic`: a QP that did not solve, WBOSC's torques instead).
    pub controller_fallbacks: u64,
    /// The controller in the slot can walk.
    pub can_walk: bool,
    /// The swing foot's landing target (estimator frame), while one is set.
    pub landing_target: Option<[f64; 3]>,
    /// CoM height set-point, m.
    pub com_height_target: f64,
    /// State machine events dropped because their ring was full.
    pub events_dropped: u64,
    pub timing: TickSummary,
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    /// `[right, left]`, world.
    pub feet: [[f64; 3]; 2],
    pub contact: [bool; 2],
    /// Base orientation quaternion (x, y, z, w).
    pub base_orientation: [f64; 4],
    pub base_position: [f64; 3],
    /// Actuator order.
    pub joint_position: Vec<f64>,
    pub joint_torque: Vec<f64>,
}

impl LoopStatus {
    fn new(actuators: usize, controller: &'static str) -> Self {
        LoopStatus {
            tick: 0,
            time: 0.0,
            mode: LoopMode::Starting,
            safe_entries: 0,
            safe_entry_after_fresh: 0.0,
            controller,
            swaps_applied: 0,
            phase: Phase::Held,
            stance: Side::Right,
            steps: 0,
            fall: None,
            lift_deadline_fallbacks: 0,
            controller_fallbacks: 0,
            can_walk: false,
            landing_target: None,
            com_height_target: 0.0,
            events_dropped: 0,
            timing: TickSummary::default(),
            com: [0.0; 3],
            com_velocity: [0.0; 3],
            feet: [[0.0; 3]; 2],
            contact: [false; 2],
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            base_position: [0.0; 3],
            joint_position: vec![0.0; actuators],
            joint_torque: vec![0.0; actuators],
        }
    }
}

/// A change the loop applies at a tick boundary.
#[expect(
    clippy::large_enum_variant,
    reason = "passed by value through a bounded queue; boxing the gait would free it on the RT thread"
)]
pub enum Update {
    /// A controller for the slot, configured by the caller.
    Controller(Box<dyn WholeBodyController>),
    /// The CoM height surface the state machine tracks.
    Surface(Arc<dyn HeightSurface>),
    /// The ground model (footstep heights, estimator anchors).
    Terrain(Arc<dyn HeightSurface>),
    Gait(GaitParams),
    Mode(ModeCommand),
}

impl std::fmt::Debug for Update {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match self {
            Update::Controller(c) => c.name(),
            Update::Surface(_) => "surface",
            Update::Terrain(_) => "terrain",
            Update::Gait(_) => "gait",
            Update::Mode(_) => "mode",
        };
        f.debug_tuple("Update").field(&kind).finish()
    }
}

struct Request {
    ticket: u64,
    update: Update,
}

/// What the loop hands back to be dropped (or reported) off its thread.
enum Retired {
    Controller { _old: Box<dyn WholeBodyController> },
    Surface { _old: Arc<dyn HeightSurface> },
    Refused { ticket: u64, reason: &'static str, _controller: Option<Box<dyn WholeBodyController>> },
}

/// A plan for a request of the state machine, from the planning service.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanReply {
    pub id: u64,
    pub plan: FootstepPlan,
    /// The planner was late or failed and the LIPM fallback answered.
    pub fallback: bool,
}

/// The planning service's ends of the loop's rings.
pub struct PlanLink {
    /// Requests from the state machine.
    pub requests: rtrb::Consumer<PlanTicket>,
    /// Replies to the loop.
    pub replies: rtrb::Producer<PlanReply>,
    /// State machine events.
    pub events: rtrb::Consumer<Event>,
    /// The loop thread, to wake it when a reply is in (lockstep waits for it).
    pub loop_thread: std::thread::Thread,
}

impl std::fmt::Debug for PlanLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanLink").finish_non_exhaustive()
    }
}

/// The caller's side of a running loop.
pub struct LoopHandle {
    updates: rtrb::Producer<Request>,
    retired: rtrb::Consumer<Retired>,
    status: triple_buffer::Output<LoopStatus>,
    applied: Arc<AtomicU64>,
    next_ticket: u64,
    robot: Robot,
    stop: Arc<AtomicBool>,
    /// Set by the loop when it has damped its robot and let go of it.
    done: Arc<AtomicBool>,
    /// The loop's own thread; `None` for a loop on a shared control thread.
    thread: Option<JoinHandle<()>>,
    plans: Option<PlanLink>,
}

impl std::fmt::Debug for LoopHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopHandle").field("next_ticket", &self.next_ticket).finish_non_exhaustive()
    }
}

/// Why a controller swap did not happen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SwapError {
    #[error("refused: {0}")]
    Refused(String),
    /// Not allowed in the robot's current state (e.g. a posture controller while it walks).
    #[error("{0}")]
    Conflict(String),
    #[error("the control loop did not take the update within {0:?}")]
    Timeout(Duration),
    #[error("the control loop has stopped")]
    Stopped,
}

impl LoopHandle {
    /// The newest status (copied; call off the real-time thread).
    pub fn status(&mut self) -> LoopStatus {
        self.status.read().clone()
    }

    /// The planning service's ends of the rings (once).
    pub fn take_plan_link(&mut self) -> Option<PlanLink> {
        self.plans.take()
    }

    /// Prepares `controller` off-RT (configure against the robot), hands it to
    /// the loop, which activates it from the measured state at the next tick
    /// boundary, and waits until it did. The old controller is dropped here.
    pub fn swap_controller(
        &mut self,
        mut controller: Box<dyn WholeBodyController>,
        timeout: Duration,
    ) -> Result<(), SwapError> {
        controller.configure(&self.robot).map_err(|e| SwapError::Refused(e.to_string()))?;
        self.request(Update::Controller(controller), timeout)
    }

    /// Hands an update to the loop and waits until it applied (or refused) it.
    pub fn request(&mut self, update: Update, timeout: Duration) -> Result<(), SwapError> {
        self.next_ticket += 1;
        let ticket = self.next_ticket;
        if self.updates.push(Request { ticket, update }).is_err() {
            return Err(SwapError::Refused("too many updates in flight".into()));
        }
        let deadline = Instant::now() + timeout;
        while self.applied.load(Ordering::Acquire) < ticket {
            if self.done.load(Ordering::Acquire)
                || self.thread.as_ref().is_some_and(|t| t.is_finished())
            {
                return Err(SwapError::Stopped);
            }
            if Instant::now() > deadline {
                return Err(SwapError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        let mut refused = None;
        while let Ok(r) = self.retired.pop() {
            if let Retired::Refused { ticket: t, reason, .. } = r
                && t == ticket
            {
                refused = Some(reason);
            }
        }
        match refused {
            Some(reason) => Err(SwapError::Conflict(reason.into())),
            None => Ok(()),
        }
    }

    /// Drops what the loop has retired.
    pub fn drop_retired(&mut self) {
        while let Ok(old) = self.retired.pop() {
            drop(old);
        }
    }

    /// Stops the loop (the robot is damped) and waits for it; a loop on a
    /// shared thread lets go of its robot at that thread's next period.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let deadline = Instant::now() + Duration::from_secs(2);
        while !self.done.load(Ordering::Acquire) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        self.drop_retired();
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }
}

impl Drop for LoopHandle {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Starts the loop on a new thread with `controller` (configured here) in
/// the slot, the robot's gait, a flat CoM surface at its CoM height over
/// flat ground at z = 0 (the server's defaults).
pub fn spawn(
    robot: Robot,
    hardware: Box<dyn Hardware>,
    controller: Box<dyn WholeBodyController>,
    config: LoopConfig,
) -> Result<LoopHandle, SwapError> {
    let tuning = Tuning::for_robot(&robot).map_err(|e| SwapError::Refused(e.to_string()))?;
    let stack = ControlStack::new(
        robot,
        controller,
        tuning.gait,
        Arc::new(Flat { z0: tuning.com_height }),
        Arc::new(Flat { z0: 0.0 }),
    )
    .map_err(|e| SwapError::Refused(e.to_string()))?;
    spawn_stack(hardware, stack, config, None)
}

/// Starts the loop on a new thread around `stack` (configured by the caller).
/// With `record`, every tick's frame and every state machine event also go
/// to a run log's ring (copied, never waited on when paced in real time).
pub fn spawn_stack(
    hardware: Box<dyn Hardware>,
    stack: ControlStack,
    config: LoopConfig,
    record: Option<RecordTx>,
) -> Result<LoopHandle, SwapError> {
    let (rt, ends) = prepare(hardware, stack, config, record);
    Ok(spawn_thread(vec![rt], vec![ends])?.pop().expect("one loop, one handle"))
}

/// One robot for `spawn_pool`: its link, its stack, its loop settings, its run log.
pub struct PoolMember {
    pub hardware: Box<dyn Hardware>,
    pub stack: ControlStack,
    pub config: LoopConfig,
    pub record: Option<RecordTx>,
}

impl std::fmt::Debug for PoolMember {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoolMember")
            .field("timing", &self.hardware.timing())
            .finish_non_exhaustive()
    }
}

/// Starts the loops of several robots on `threads` control threads: the
/// robots paced in real time share them (robot k on thread k mod
/// `threads`), each thread ticking its robots in turn every period, and
/// each robot keeping its own deadline account (its lateness counts the
/// robots ticked before it). A thread with one robot is the loop of
/// `spawn_stack`, woken by its robot's samples. Lockstep robots each get a
/// thread of their own, as they run as fast as their bridge answers.
/// Handles come back in the members' order.
pub fn spawn_pool(members: Vec<PoolMember>, threads: usize) -> Result<Vec<LoopHandle>, SwapError> {
    let threads = threads.max(1);
    let mut prepared: Vec<Option<(ControlLoop, HandleEnds)>> = members
        .into_iter()
        .map(|m| Some(prepare(m.hardware, m.stack, m.config, m.record)))
        .collect();
    let mut handles: Vec<Option<LoopHandle>> = (0..prepared.len()).map(|_| None).collect();
    let paced: Vec<usize> = (0..prepared.len())
        .filter(|&i| prepared[i].as_ref().is_some_and(|(rt, _)| rt.paced()))
        .collect();
    for i in 0..prepared.len() {
        if !paced.contains(&i) {
            let (rt, ends) = prepared[i].take().expect("each member is taken once");
            handles[i] =
                Some(spawn_thread(vec![rt], vec![ends])?.pop().expect("one loop, one handle"));
        }
    }
    for t in 0..threads.min(paced.len()) {
        let group: Vec<usize> = paced.iter().copied().skip(t).step_by(threads).collect();
        let (loops, ends): (Vec<ControlLoop>, Vec<HandleEnds>) =
            group.iter().map(|&i| prepared[i].take().expect("each member is taken once")).unzip();
        if loops.iter().any(|l| l.config.period != loops[0].config.period) {
            return Err(SwapError::Refused(
                "robots on one control thread must share its period".into(),
            ));
        }
        for (i, h) in group.iter().zip(spawn_thread(loops, ends)?) {
            handles[*i] = Some(h);
        }
    }
    Ok(handles.into_iter().map(|h| h.expect("every member has a handle")).collect())
}

/// The other side of a prepared loop: what its `LoopHandle` is made of.
struct HandleEnds {
    updates: rtrb::Producer<Request>,
    retired: rtrb::Consumer<Retired>,
    status: triple_buffer::Output<LoopStatus>,
    applied: Arc<AtomicU64>,
    robot: Robot,
    stop: Arc<AtomicBool>,
    done: Arc<AtomicBool>,
    requests: rtrb::Consumer<PlanTicket>,
    replies: rtrb::Producer<PlanReply>,
    events: rtrb::Consumer<Event>,
}

impl HandleEnds {
    fn handle(
        self,
        thread: Option<JoinHandle<()>>,
        loop_thread: std::thread::Thread,
    ) -> LoopHandle {
        LoopHandle {
            updates: self.updates,
            retired: self.retired,
            status: self.status,
            applied: self.applied,
            next_ticket: 0,
            robot: self.robot,
            stop: self.stop,
            done: self.done,
            thread,
            plans: Some(PlanLink {
                requests: self.requests,
                replies: self.replies,
                events: self.events,
                loop_thread,
            }),
        }
    }
}

/// Runs `loops` on a new control thread (alone: `ControlLoop::run`;
/// several: `run_shared`). The first handle owns the thread.
fn spawn_thread(
    mut loops: Vec<ControlLoop>,
    ends: Vec<HandleEnds>,
) -> Result<Vec<LoopHandle>, SwapError> {
    // Only a paced loop sleeps every period; a lockstep one spins on the link,
    // and under SCHED_FIFO that would starve the processes it waits for.
    let priority =
        loops.iter().map(|l| if l.paced() { l.config.rt_priority } else { 0 }).max().unwrap_or(0);
    let (started_tx, started_rx) = std::sync::mpsc::sync_channel(1);
    let thread = std::thread::Builder::new()
        .name("pointfoot-rt".into())
        .spawn(move || {
            let sched = (priority > 0).then(|| set_fifo_priority(priority));
            let _ = started_tx.send(sched);
            if loops.len() == 1 {
                loops[0].run();
            } else {
                run_shared(&mut loops);
            }
        })
        .map_err(|e| SwapError::Refused(format!("cannot start the control thread: {e}")))?;
    match started_rx.recv() {
        Ok(Some(Ok(()))) => tracing::info!(priority, "control thread under SCHED_FIFO"),
        Ok(Some(Err(e))) => {
            tracing::warn!(priority, "control thread keeps the default scheduler: {e}")
        }
        _ => {}
    }
    let loop_thread = thread.thread().clone();
    let mut thread = Some(thread);
    Ok(ends.into_iter().map(|e| e.handle(thread.take(), loop_thread.clone())).collect())
}

/// Several robots on one thread: every period each is ticked in turn,
/// late by the time since the period began; a stopped one is damped and
/// let go of at the start of a period. Returns when none is left.
fn run_shared(loops: &mut Vec<ControlLoop>) {
    let period = loops[0].config.period;
    let mut next = Instant::now();
    loop {
        loops.retain_mut(|l| {
            let stopped = l.stop.load(Ordering::Acquire);
            if stopped {
                l.hardware.damp();
            }
            !stopped
        });
        if loops.is_empty() {
            return;
        }
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        for l in loops.iter_mut() {
            let late = Instant::now().saturating_duration_since(next);
            l.step(late);
        }
        next += period;
        if Instant::now() > next + period * 10 {
            next = Instant::now();
        }
    }
}

/// Builds a loop around `stack` and the ends its handle keeps.
fn prepare(
    hardware: Box<dyn Hardware>,
    mut stack: ControlStack,
    config: LoopConfig,
    record: Option<RecordTx>,
) -> (ControlLoop, HandleEnds) {
    let robot = stack.estimator().robot().clone();
    let n = robot.config.actuators.len();
    if hardware.timing() == Timing::Lockstep {
        stack.machine_mut().set_plan_delay(config.lockstep_plan_delay);
    }
    let (updates_tx, updates_rx) = rtrb::RingBuffer::new(8);
    let (retired_tx, retired_rx) = rtrb::RingBuffer::new(16);
    let (plan_tx, plan_rx) = rtrb::RingBuffer::new(8);
    let (reply_tx, reply_rx) = rtrb::RingBuffer::new(8);
    let (event_tx, event_rx) = rtrb::RingBuffer::new(256);
    let status0 = LoopStatus::new(n, stack.controller().name());
    let (status_in, status_out) = triple_buffer::triple_buffer(&status0);
    let applied = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let done = Arc::new(AtomicBool::new(false));
    let rt = ControlLoop {
        stack,
        hardware,
        updates: updates_rx,
        retired: retired_tx,
        plan_requests: plan_tx,
        plan_replies: reply_rx,
        events: event_tx,
        events_dropped: 0,
        status: status_in,
        applied: applied.clone(),
        swaps_applied: 0,
        stop: stop.clone(),
        stats: TickStats::new(),
        measurement: Measurement::zeros(n),
        command: JointCommand::zeros(n),
        config,
        mode: LoopMode::Starting,
        safe_entries: 0,
        safe_entry_after_fresh: 0.0,
        healthy_in_safe: 0,
        started_up: false,
        last_fresh: Instant::now(),
        ticks: 0,
        delivered: 0,
        record,
        done: done.clone(),
    };
    let ends = HandleEnds {
        updates: updates_tx,
        retired: retired_rx,
        status: status_out,
        applied,
        robot,
        stop,
        done,
        requests: plan_rx,
        replies: reply_tx,
        events: event_rx,
    };
    (rt, ends)
}

struct ControlLoop {
    stack: ControlStack,
    hardware: Box<dyn Hardware>,
    updates: rtrb::Consumer<Request>,
    retired: rtrb::Producer<Retired>,
    plan_requests: rtrb::Producer<PlanTicket>,
    plan_replies: rtrb::Consumer<PlanReply>,
    events: rtrb::Producer<Event>,
    events_dropped: u64,
    status: triple_buffer::Input<LoopStatus>,
    applied: Arc<AtomicU64>,
    swaps_applied: u64,
    stop: Arc<AtomicBool>,
    stats: TickStats,
    measurement: Measurement,
    command: JointCommand,
    config: LoopConfig,
    mode: LoopMode,
    safe_entries: u64,
    safe_entry_after_fresh: f64,
    /// Healthy ticks in a row since the last unhealthy one, in safe mode.
    healthy_in_safe: u32,
    /// The robot was taken over (held where it hangs, raised) on the
    /// loop's first healthy sample.
    started_up: bool,
    last_fresh: Instant,
    ticks: u64,
    /// Id of the last plan reply handed to the state machine.
    delivered: u64,
    record: Option<RecordTx>,
    /// Told to the handle when the loop is gone (dropped, or unwound).
    done: Arc<AtomicBool>,
}

impl Drop for ControlLoop {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

impl ControlLoop {
    fn paced(&self) -> bool {
        self.hardware.timing() == Timing::RealTime
    }

    fn run(&mut self) {
        let period = self.config.period;
        let paced = self.paced();
        let mut next = Instant::now();
        while !self.stop.load(Ordering::Acquire) {
            let late = if paced {
                // The tick is due at `next` on our clock, or when the robot's
                // sample arrives if the link follows the robot's clock; the
                // schedule then re-anchors on that arrival.
                let due = self.hardware.wait_for_tick(next, period);
                next = due;
                Instant::now().saturating_duration_since(due)
            } else {
                Duration::ZERO
            };
            self.step(late);
            next += period;
            // After a long stall, restart the schedule instead of bursting to catch up.
            if paced && Instant::now() > next + period * 10 {
                next = Instant::now();
            }
        }
        self.hardware.damp();
    }

    /// One tick with its accounting: `late` is how long after its due time
    /// it began; a paced tick that ends after its period is a miss.
    fn step(&mut self, late: Duration) {
        let start = Instant::now();
        let ticked = self.tick();
        if ticked && let Some(r) = &mut self.record {
            // Counted in the tick's compute: it is the loop's own work.
            r.frame_mut().capture(
                self.ticks + 1,
                &self.stack,
                &self.measurement,
                &self.command,
                start.elapsed().as_nanos() as u64,
            );
            r.send_frame();
        }
        let compute = start.elapsed();
        let missed = self.paced() && late + compute > self.config.period;
        self.stats.record(compute.as_nanos() as u64, late.as_nanos() as u64, missed);
        self.publish();
    }

    /// One tick; true when the control stack ran (a fresh or tolerated sample).
    fn tick(&mut self) -> bool {
        // Updates are taken every tick, healthy or not, so none waits for a
        // link to come back (a mode request made in safe mode is answered now).
        if let Ok(request) = self.updates.pop() {
            let t = Instant::now();
            self.apply(request);
            self.stats.record_swap(t.elapsed().as_nanos() as u64);
        }
        let link = self.hardware.exchange(&self.command, &mut self.measurement);
        let now = Instant::now();
        let healthy = match link {
            Err(_) => Err(SafeReason::LinkDown),
            Ok(Link::Fresh) => {
                self.last_fresh = now;
                if self.sample_is_sane() { Ok(()) } else { Err(SafeReason::BadState) }
            }
            Ok(Link::Stale { .. })
                if now.duration_since(self.last_fresh) > self.config.stale_timeout =>
            {
                Err(SafeReason::StaleState)
            }
            // A sample late by less than the stale timeout is tolerated,
            // in safe mode too: it neither ends nor restarts the wait below.
            Ok(Link::Stale { .. }) => match self.mode {
                LoopMode::Active | LoopMode::Safe(_) => Ok(()),
                LoopMode::Starting => return false,
            },
        };
        if let Err(reason) = healthy {
            self.enter_safe(reason, now);
            return false;
        }
        if matches!(self.mode, LoopMode::Safe(_)) {
            self.healthy_in_safe = self.healthy_in_safe.saturating_add(1);
            if self.healthy_in_safe <= self.config.safe_exit_ticks {
                self.command.torque.fill(0.0);
                self.hardware.damp();
                return false;
            }
        }
        if self.mode != LoopMode::Active {
            let phase = self.stack.machine().phase();
            if !self.started_up {
                // The first healthy sample, whether the loop waited for it in
                // `starting` or in safe mode (a bridge not up yet, or one
                // whose samples came late): take the robot over where it
                // hangs. The requests go out with this tick's (below).
                self.started_up = true;
                self.stack.machine_mut().hold_where_it_hangs(self.measurement.time);
            } else if phase.is_walking() || phase == Phase::Handover {
                // A robot the loop only damped does not resume its walk, nor
                // a hand-over half done: the harness catches it, and start-up
                // begins again on the next `mode start`. Held (or being
                // lowered in the harness), it carries on.
                let _ = self.stack.command(ModeCommand::Hold);
            }
            self.mode = LoopMode::Active;
            if let Some(r) = &mut self.record {
                r.send_loop_mode(self.measurement.time, self.mode);
            }
        }
        self.take_replies();
        if self.hardware.timing() == Timing::Lockstep {
            self.wait_for_due_plan();
        }
        if self.stack.tick(&self.measurement, &mut self.command).is_err() {
            self.enter_safe(SafeReason::BadState, now);
            return false;
        }
        self.hardware.send_now(&self.command);
        let machine = self.stack.machine_mut();
        if let Some(ticket) = machine.take_plan_request() {
            // A full ring (a stuck service): the lift's own fallback answers.
            let _ = self.plan_requests.push(ticket);
        }
        while let Some(h) = machine.take_harness_request() {
            self.hardware.harness(h);
        }
        while let Some(e) = machine.take_event() {
            if let Some(r) = &mut self.record {
                r.send_event(e);
            }
            if self.events.push(e).is_err() {
                self.events_dropped += 1;
            }
        }
        true
    }

    fn enter_safe(&mut self, reason: SafeReason, now: Instant) {
        let entering = !matches!(self.mode, LoopMode::Safe(_));
        self.healthy_in_safe = 0;
        if entering {
            self.safe_entries += 1;
            self.safe_entry_after_fresh = now.duration_since(self.last_fresh).as_secs_f64();
        }
        self.mode = LoopMode::Safe(reason);
        if entering && let Some(r) = &mut self.record {
            r.send_loop_mode(self.measurement.time, self.mode);
        }
        self.command.torque.fill(0.0);
        self.hardware.damp();
    }

    fn apply(&mut self, request: Request) {
        let Request { ticket, update } = request;
        let retired = match update {
            Update::Controller(c) => match self.stack.swap_controller(c) {
                Ok(old) => {
                    self.swaps_applied += 1;
                    Some(Retired::Controller { _old: old })
                }
                Err(refused) => Some(Retired::Refused {
                    ticket,
                    reason: refused.reason,
                    _controller: Some(refused.controller),
                }),
            },
            Update::Surface(s) => Some(Retired::Surface { _old: self.stack.set_surface(s) }),
            Update::Terrain(t) => Some(Retired::Surface { _old: self.stack.set_terrain(t) }),
            Update::Gait(g) => {
                self.stack.set_gait(g);
                None
            }
            Update::Mode(m) => match self.stack.command(m) {
                Ok(()) => None,
                Err(reason) => Some(Retired::Refused { ticket, reason, _controller: None }),
            },
        };
        // The caller drops it; if its ring is full the drop happens here, which
        // can only follow more than sixteen unattended updates.
        if let Some(r) = retired {
            let _ = self.retired.push(r);
        }
        self.applied.store(ticket, Ordering::Release);
    }

    /// Hands every plan reply that arrived to the state machine.
    fn take_replies(&mut self) {
        while let Ok(r) = self.plan_replies.pop() {
            self.stack.machine_mut().deliver_plan(r.id, r.plan, r.fallback);
            self.delivered = r.id;
        }
    }

    /// Lockstep: if the outstanding request's reply is due at this tick,
    /// wait for it (bounded), so it is applied at the same robot time every run.
    fn wait_for_due_plan(&mut self) {
        let Some((id, due)) = self.stack.machine().plan_due() else { return };
        if self.delivered >= id || self.measurement.time + 1e-9 < due {
            return;
        }
        let deadline = Instant::now() + LOCKSTEP_PLAN_WAIT;
        while self.delivered < id && Instant::now() < deadline {
            std::thread::park_timeout(Duration::from_millis(1));
            self.take_replies();
        }
    }

    fn sample_is_sane(&self) -> bool {
        let m = &self.measurement;
        let limits = &self.stack.estimator().robot().config.actuators;
        let joints_ok = m.joint_position.iter().zip(limits).all(|(q, a)| {
            let [lo, hi] = a.position_limits;
            q.is_finite() && *q >= lo - 0.2 && *q <= hi + 0.2
        });
        let speeds_ok = m
            .joint_velocity
            .iter()
            .all(|v| v.is_finite() && v.abs() <= self.config.max_joint_speed);
        let quat_norm = m.imu_orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        let imu_ok = (quat_norm - 1.0).abs() < 1e-3
            && m.imu_angular_velocity
                .iter()
                .chain(&m.imu_linear_acceleration)
                .all(|w| w.is_finite());
        joints_ok && speeds_ok && imu_ok
    }

    fn publish(&mut self) {
        let e = self.stack.estimate();
        let machine = self.stack.machine();
        let s = self.status.input_buffer_mut();
        // The count lives in the loop: the triple buffer rotates three slots, so
        // a count kept in a slot would advance once per three ticks.
        self.ticks += 1;
        s.tick = self.ticks;
        s.time = self.measurement.time;
        s.mode = self.mode;
        s.safe_entries = self.safe_entries;
        s.safe_entry_after_fresh = self.safe_entry_after_fresh;
        s.controller = self.stack.controller().name();
        s.swaps_applied = self.swaps_applied;
        s.phase = machine.phase();
        s.stance = machine.stance();
        s.steps = machine.steps();
        s.fall = machine.fall();
        s.lift_deadline_fallbacks = machine.lift_deadline_fallbacks();
        s.controller_fallbacks = self.stack.controller_fallbacks();
        s.can_walk = self.stack.can_walk();
        s.landing_target = machine.landing_target().map(Into::into);
        s.com_height_target = self.stack.reference().com_height.position;
        s.events_dropped = self.events_dropped + machine.events_dropped();
        // Quantiles walk the histogram: refresh them every 100 ticks, counts every tick.
        if s.tick % 100 == 1 {
            s.timing = self.stats.summary();
        } else {
            s.timing.ticks = s.tick;
        }
        s.com = e.com.into();
        s.com_velocity = e.com_velocity.into();
        s.feet = [e.feet[0].into(), e.feet[1].into()];
        s.contact = e.contact;
        s.base_position = [e.q[0], e.q[1], e.q[2]];
        s.base_orientation = [e.q[3], e.q[4], e.q[5], e.q[6]];
        s.joint_position.copy_from_slice(&self.measurement.joint_position);
        s.joint_torque.copy_from_slice(&self.command.torque);
        self.status.publish();
    }
}
