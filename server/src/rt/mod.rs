//! The real-time control loop, on a thread of its own.
//!
//! Each tick: exchange with the robot (send the last command, take the newest
//! sample), check it, estimate, run the active whole-body controller, record
//! timing, publish a status snapshot. The loop never allocates, never blocks
//! on a lock that other code can hold, never awaits and never logs: controller
//! swaps come in and retired controllers go out through wait-free SPSC rings
//! (`rtrb`), the status goes out through a triple buffer. Anything slow
//! (building and configuring a controller, dropping the old one) happens on
//! the caller's side.

pub mod hardware;
pub mod mock;
pub mod stats;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pointfoot_control::{Estimate, Estimator, JointCommand, Measurement, WholeBodyController};
use pointfoot_model::config::Robot;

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
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            period: Duration::from_millis(1),
            stale_timeout: Duration::from_millis(10),
            max_joint_speed: 100.0,
            rt_priority: 0,
        }
    }
}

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
    /// Ticket of the last controller swap applied.
    pub swaps_applied: u64,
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

struct Swap {
    ticket: u64,
    controller: Box<dyn WholeBodyController>,
}

/// The caller's side of a running loop.
pub struct LoopHandle {
    swaps: rtrb::Producer<Swap>,
    retired: rtrb::Consumer<Box<dyn WholeBodyController>>,
    status: triple_buffer::Output<LoopStatus>,
    applied: Arc<AtomicU64>,
    next_ticket: u64,
    robot: Robot,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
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
    #[error("the loop did not take the new controller within {0:?}")]
    Timeout(Duration),
    #[error("the control loop has stopped")]
    Stopped,
}

impl LoopHandle {
    /// The newest status (copied; call off the real-time thread).
    pub fn status(&mut self) -> LoopStatus {
        self.status.read().clone()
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
        self.next_ticket += 1;
        let ticket = self.next_ticket;
        if self.swaps.push(Swap { ticket, controller }).is_err() {
            return Err(SwapError::Refused("too many swaps in flight".into()));
        }
        let deadline = Instant::now() + timeout;
        while self.applied.load(Ordering::Acquire) < ticket {
            if self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                return Err(SwapError::Stopped);
            }
            if Instant::now() > deadline {
                return Err(SwapError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        self.drop_retired();
        Ok(())
    }

    /// Drops controllers the loop has retired.
    pub fn drop_retired(&mut self) {
        while let Ok(old) = self.retired.pop() {
            drop(old);
        }
    }

    /// Stops the loop and waits for its thread.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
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

/// Starts the loop on a new thread with `controller` (configured here) as the active one.
pub fn spawn(
    robot: Robot,
    hardware: Box<dyn Hardware>,
    mut controller: Box<dyn WholeBodyController>,
    config: LoopConfig,
) -> Result<LoopHandle, SwapError> {
    controller.configure(&robot).map_err(|e| SwapError::Refused(e.to_string()))?;
    let n = robot.config.actuators.len();
    let (swaps_tx, swaps_rx) = rtrb::RingBuffer::new(4);
    let (retired_tx, retired_rx) = rtrb::RingBuffer::new(8);
    let status0 = LoopStatus::new(n, controller.name());
    let (status_in, status_out) = triple_buffer::triple_buffer(&status0);
    let applied = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let mut rt = ControlLoop {
        estimator: Estimator::new(robot.clone()),
        hardware,
        controller,
        swaps: swaps_rx,
        retired: retired_tx,
        status: status_in,
        applied: applied.clone(),
        stop: stop.clone(),
        stats: TickStats::new(),
        measurement: Measurement::zeros(n),
        command: JointCommand::zeros(n),
        config,
        mode: LoopMode::Starting,
        safe_entries: 0,
        safe_entry_after_fresh: 0.0,
        last_fresh: Instant::now(),
        ticks: 0,
    };
    // Only a paced loop sleeps every period; a lockstep one spins on the link,
    // and under SCHED_FIFO that would starve the processes it waits for.
    let priority = match rt.hardware.timing() {
        Timing::RealTime => rt.config.rt_priority,
        Timing::Lockstep => 0,
    };
    let (started_tx, started_rx) = std::sync::mpsc::sync_channel(1);
    let thread = std::thread::Builder::new()
        .name("pointfoot-rt".into())
        .spawn(move || {
            let sched = (priority > 0).then(|| set_fifo_priority(priority));
            let _ = started_tx.send(sched);
            rt.run()
        })
        .map_err(|e| SwapError::Refused(format!("cannot start the control thread: {e}")))?;
    match started_rx.recv() {
        Ok(Some(Ok(()))) => tracing::info!(priority, "control thread under SCHED_FIFO"),
        Ok(Some(Err(e))) => {
            tracing::warn!(priority, "control thread keeps the default scheduler: {e}")
        }
        _ => {}
    }
    Ok(LoopHandle {
        swaps: swaps_tx,
        retired: retired_rx,
        status: status_out,
        applied,
        next_ticket: 0,
        robot,
        stop,
        thread: Some(thread),
    })
}

struct ControlLoop {
    estimator: Estimator,
    hardware: Box<dyn Hardware>,
    controller: Box<dyn WholeBodyController>,
    swaps: rtrb::Consumer<Swap>,
    retired: rtrb::Producer<Box<dyn WholeBodyController>>,
    status: triple_buffer::Input<LoopStatus>,
    applied: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    stats: TickStats,
    measurement: Measurement,
    command: JointCommand,
    config: LoopConfig,
    mode: LoopMode,
    safe_entries: u64,
    safe_entry_after_fresh: f64,
    last_fresh: Instant,
    ticks: u64,
}

impl ControlLoop {
    fn run(&mut self) {
        let period = self.config.period;
        let paced = self.hardware.timing() == Timing::RealTime;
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
            let start = Instant::now();
            self.tick();
            let compute = start.elapsed();
            let missed = paced && late + compute > period;
            self.stats.record(compute.as_nanos() as u64, late.as_nanos() as u64, missed);
            self.publish();
            next += period;
            // After a long stall, restart the schedule instead of bursting to catch up.
            if paced && Instant::now() > next + period * 10 {
                next = Instant::now();
            }
        }
        self.hardware.damp();
    }

    fn tick(&mut self) {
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
            Ok(Link::Stale { .. }) => match self.mode {
                LoopMode::Active => Ok(()),
                LoopMode::Starting => return,
                LoopMode::Safe(reason) => Err(reason),
            },
        };
        match healthy {
            Err(reason) => {
                if !matches!(self.mode, LoopMode::Safe(_)) {
                    self.safe_entries += 1;
                    self.safe_entry_after_fresh = now.duration_since(self.last_fresh).as_secs_f64();
                }
                self.mode = LoopMode::Safe(reason);
                self.command.torque.fill(0.0);
                self.hardware.damp();
            }
            Ok(()) => {
                let estimate = self.estimator.update(&self.measurement);
                if self.mode != LoopMode::Active {
                    // Bumpless (re)start from the measured state.
                    self.controller.activate(estimate);
                    self.mode = LoopMode::Active;
                }
                if let Ok(swap) = self.swaps.pop() {
                    let ticket = swap.ticket;
                    let t = Instant::now();
                    Self::apply_swap(&mut self.controller, &mut self.retired, swap, estimate);
                    self.stats.record_swap(t.elapsed().as_nanos() as u64);
                    self.applied.store(ticket, Ordering::Release);
                }
                if self.controller.update(estimate, &mut self.command).is_err() {
                    self.mode = LoopMode::Safe(SafeReason::BadState);
                    self.safe_entries += 1;
                    self.command.torque.fill(0.0);
                    self.hardware.damp();
                } else {
                    self.hardware.send_now(&self.command);
                }
            }
        }
    }

    fn apply_swap(
        active: &mut Box<dyn WholeBodyController>,
        retired: &mut rtrb::Producer<Box<dyn WholeBodyController>>,
        mut swap: Swap,
        estimate: &Estimate,
    ) {
        swap.controller.activate(estimate);
        let mut old = std::mem::replace(active, swap.controller);
        old.deactivate();
        // The caller drops it; if its ring is full the drop happens here, which
        // can only follow more than eight unattended swaps.
        let _ = retired.push(old);
    }

    fn sample_is_sane(&self) -> bool {
        let m = &self.measurement;
        let limits = &self.estimator.robot().config.actuators;
        let joints_ok = m.joint_position.iter().zip(limits).all(|(q, a)| {
            let [lo, hi] = a.position_limits;
            q.is_finite() && *q >= lo - 0.2 && *q <= hi + 0.2
        });
        let speeds_ok = m
            .joint_velocity
            .iter()
            .all(|v| v.is_finite() && v.abs() <= self.config.max_joint_speed);
        let quat_norm = m.imu_orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        let imu_ok =
            (quat_norm - 1.0).abs() < 1e-3 && m.imu_angular_velocity.iter().all(|w| w.is_finite());
        joints_ok && speeds_ok && imu_ok
    }

    fn publish(&mut self) {
        let e = self.estimator.estimate();
        let s = self.status.input_buffer_mut();
        // The count lives in the loop: the triple buffer rotates three slots, so
        // a count kept in a slot would advance once per three ticks.
        self.ticks += 1;
        s.tick = self.ticks;
        s.time = self.measurement.time;
        s.mode = self.mode;
        s.safe_entries = self.safe_entries;
        s.safe_entry_after_fresh = self.safe_entry_after_fresh;
        s.controller = self.controller.name();
        s.swaps_applied = self.applied.load(Ordering::Relaxed);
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
