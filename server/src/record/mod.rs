//! Run logs in MCAP, for Foxglove and `pointfoot plot`.
//!
//! The control loop never writes a file. Each tick it copies one fixed-size
//! [`Frame`] (and each state machine [`Event`]) into a bounded ring; a writer
//! thread turns them into JSON messages on the channels of
//! [`writer::CHANNELS`] and writes MCAP chunks, flushed to the file every
//! quarter second, so the file of a crashed run reads back up to its last
//! flushed chunk. Files rotate by size (`run.mcap`, `run.1.mcap`, ...).
//!
//! A full ring is handled by the host's timing: a paced (real-time) loop
//! drops the frame and counts it, never waiting; a lockstep loop, which has
//! no deadline to miss, waits for room, so its record is complete.

pub mod read;
mod schemas;
pub mod writer;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::Duration;

use pointfoot_control::estimator::Measurement;
use pointfoot_control::walking::{Event, Phase};
use pointfoot_control::{ControlStack, GainSchedule, JointCommand};
use pointfoot_model::config::Robot;
use pointfoot_plugins::planner::Side;
use serde::Serialize;
use serde_json::Value;

/// Most actuators a frame carries.
pub const MAX_ACTUATORS: usize = 12;
/// Most configuration coordinates (free flyer + actuated joints).
pub const MAX_NQ: usize = 7 + MAX_ACTUATORS;
/// Frames the ring holds by default: 4 s of a 1 kHz loop.
pub const DEFAULT_QUEUE: usize = 4096;
/// Size at which a file is closed and the next one opened, by default.
pub const DEFAULT_MAX_BYTES: u64 = 1 << 30;

/// The simulator's ground truth, where the host has it (`pointfoot walk`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthFrame {
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    /// Base position and orientation (x, y, z, w).
    pub base: [f64; 7],
    /// `[right, left]` foot positions, world.
    pub feet: [[f64; 3]; 2],
    /// Distance each foot has slipped so far, m.
    pub slip: [f64; 2],
    /// SEA spring torques (actuator order; zero on geared drives), N·m.
    pub spring_torque: [f64; MAX_ACTUATORS],
}

/// One tick, as the loop saw it: the hardware sample, the estimate, the
/// state machine's reference, the command and the tick's compute time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub tick: u64,
    /// Robot time of the sample, s.
    pub time: f64,
    /// Actuators in use (the arrays' valid prefix).
    pub n: usize,
    pub nq: usize,
    // The hardware sample.
    pub joint_position: [f64; MAX_ACTUATORS],
    pub joint_velocity: [f64; MAX_ACTUATORS],
    pub imu_orientation: [f64; 4],
    pub imu_angular_velocity: [f64; 3],
    pub foot_switch: [bool; 2],
    // The estimate.
    pub q: [f64; MAX_NQ],
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    pub feet: [[f64; 3]; 2],
    pub contact: [bool; 2],
    pub foot_load: [f64; 2],
    // The state machine.
    pub phase: Phase,
    pub stance: Side,
    pub steps: u64,
    pub com_height_target: f64,
    pub landing_target: Option<[f64; 3]>,
    // The command.
    pub controller: &'static str,
    pub torque: [f64; MAX_ACTUATORS],
    pub schedule: [GainSchedule; 2],
    /// This tick's compute time, ns.
    pub compute_ns: u64,
    /// Where the goal is now, when the host knows it (a walk; a server
    /// logs its goals on `/events` instead).
    pub goal: Option<[f64; 2]>,
    pub truth: Option<TruthFrame>,
}

impl Frame {
    fn new() -> Self {
        Frame {
            tick: 0,
            time: 0.0,
            n: 0,
            nq: 0,
            joint_position: [0.0; MAX_ACTUATORS],
            joint_velocity: [0.0; MAX_ACTUATORS],
            imu_orientation: [0.0, 0.0, 0.0, 1.0],
            imu_angular_velocity: [0.0; 3],
            foot_switch: [false; 2],
            q: [0.0; MAX_NQ],
            com: [0.0; 3],
            com_velocity: [0.0; 3],
            feet: [[0.0; 3]; 2],
            contact: [false; 2],
            foot_load: [0.0; 2],
            phase: Phase::Held,
            stance: Side::Right,
            steps: 0,
            com_height_target: 0.0,
            landing_target: None,
            controller: "",
            torque: [0.0; MAX_ACTUATORS],
            schedule: [GainSchedule::Stance; 2],
            compute_ns: 0,
            goal: None,
            truth: None,
        }
    }

    /// Fills the frame from the stack after its tick (copies only).
    pub fn capture(
        &mut self,
        tick: u64,
        stack: &ControlStack,
        m: &Measurement,
        cmd: &JointCommand,
        compute_ns: u64,
    ) {
        let e = stack.estimate();
        let machine = stack.machine();
        let n = m.joint_position.len().min(MAX_ACTUATORS);
        let nq = e.q.len().min(MAX_NQ);
        self.tick = tick;
        self.time = m.time;
        self.n = n;
        self.nq = nq;
        self.joint_position[..n].copy_from_slice(&m.joint_position[..n]);
        self.joint_velocity[..n].copy_from_slice(&m.joint_velocity[..n]);
        self.imu_orientation = m.imu_orientation;
        self.imu_angular_velocity = m.imu_angular_velocity;
        self.foot_switch = m.foot_contact;
        self.q[..nq].copy_from_slice(&e.q.as_slice()[..nq]);
        self.com = e.com.into();
        self.com_velocity = e.com_velocity.into();
        self.feet = [e.feet[0].into(), e.feet[1].into()];
        self.contact = e.contact;
        self.foot_load = e.foot_load;
        self.phase = machine.phase();
        self.stance = machine.stance();
        self.steps = machine.steps();
        self.com_height_target = stack.reference().com_height.position;
        self.landing_target = machine.landing_target().map(Into::into);
        self.controller = stack.controller().name();
        self.torque[..n].copy_from_slice(&cmd.torque[..n]);
        self.schedule = cmd.schedule;
        self.compute_ns = compute_ns;
        self.goal = None;
        self.truth = None;
    }
}

/// What goes through the ring.
#[derive(Debug, Clone, Copy)]
#[expect(clippy::large_enum_variant, reason = "copied into a preallocated ring slot, never boxed")]
pub enum Item {
    Tick(Frame),
    Event(Event),
    /// The loop changed mode (active, safe and why), at the newest sample's time.
    Loop {
        time: f64,
        mode: crate::rt::LoopMode,
    },
}

/// An event from outside the loop (API calls, faults), with its robot time.
#[derive(Debug, Clone, Serialize)]
pub struct Note {
    pub time: f64,
    pub kind: String,
    pub detail: Value,
}

/// What the writer has done, shared with the status and metrics.
#[derive(Debug, Default)]
pub struct RecordStats {
    pub frames: AtomicU64,
    pub events: AtomicU64,
    /// Frames and events the loop dropped because the ring was full.
    pub dropped: AtomicU64,
    /// Bytes written to files, all files together.
    pub bytes: AtomicU64,
    pub files: AtomicU64,
    /// The writer stopped on an error (then the loop drops instead of waiting).
    pub failed: AtomicBool,
    pub error: Mutex<Option<String>>,
}

/// The status and metrics view of a recording.
#[derive(Debug, Clone, Serialize)]
pub struct RecordView {
    pub path: String,
    pub frames: u64,
    pub events: u64,
    pub dropped: u64,
    pub bytes: u64,
    pub files: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The loop's end: copies frames into the ring, never allocating.
pub struct RecordTx {
    ring: rtrb::Producer<Item>,
    stats: Arc<RecordStats>,
    /// Wait for room (lockstep) instead of dropping (real time).
    wait: bool,
    frame: Frame,
}

impl std::fmt::Debug for RecordTx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordTx").field("wait", &self.wait).finish_non_exhaustive()
    }
}

impl RecordTx {
    /// The scratch frame to fill with [`Frame::capture`] before [`RecordTx::send_frame`].
    pub fn frame_mut(&mut self) -> &mut Frame {
        &mut self.frame
    }

    pub fn send_frame(&mut self) {
        let item = Item::Tick(self.frame);
        self.push(item);
    }

    pub fn send_event(&mut self, event: Event) {
        self.push(Item::Event(event));
    }

    pub fn send_loop_mode(&mut self, time: f64, mode: crate::rt::LoopMode) {
        self.push(Item::Loop { time, mode });
    }

    fn push(&mut self, mut item: Item) {
        loop {
            match self.ring.push(item) {
                Ok(()) => return,
                Err(rtrb::PushError::Full(back)) => {
                    if !self.wait || self.stats.failed.load(Ordering::Relaxed) {
                        self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                        return;
                    }
                    item = back;
                    std::thread::sleep(Duration::from_micros(50));
                }
            }
        }
    }
}

/// Where and how to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    pub path: PathBuf,
    /// A file is closed and the next opened past this size, bytes.
    pub max_bytes: u64,
    /// Ring capacity, frames.
    pub queue: usize,
}

impl RecordOptions {
    pub fn new(path: PathBuf) -> Self {
        RecordOptions { path, max_bytes: DEFAULT_MAX_BYTES, queue: DEFAULT_QUEUE }
    }
}

/// What a log needs to be read back alone: stored as the file's
/// `pointfoot` metadata record.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct RunInfo {
    /// `walk` or `serve`.
    pub source: String,
    pub robot: String,
    /// Actuator joint names, in actuator order.
    pub joints: Vec<String>,
    /// The CoM height surface and the ground, as plugin specs.
    pub surface: Value,
    pub terrain: Value,
    pub t_reversal: [f64; 2],
    /// The scenario (a walk) or server config, as given.
    #[serde(default)]
    pub config: Value,
}

/// The non-RT owner of a recording: its writer thread, notes and stats.
pub struct Recorder {
    path: PathBuf,
    notes: mpsc::Sender<Note>,
    stop: Arc<AtomicBool>,
    stats: Arc<RecordStats>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("path", &self.path).finish_non_exhaustive()
    }
}

impl Recorder {
    /// Opens the first file and starts the writer thread. `wait`: the loop
    /// waits for room in the ring instead of dropping (lockstep hosts).
    pub fn start(
        options: RecordOptions,
        robot: &Robot,
        info: RunInfo,
        wait: bool,
    ) -> anyhow::Result<(Recorder, RecordTx)> {
        let (tx, rx) = rtrb::RingBuffer::new(options.queue.max(16));
        let (notes_tx, notes_rx) = mpsc::channel();
        let stats = Arc::new(RecordStats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let mut w = writer::Writer::open(options.clone(), robot.clone(), info, stats.clone())?;
        let thread = {
            let (stop, stats) = (stop.clone(), stats.clone());
            std::thread::Builder::new().name("pointfoot-record".into()).spawn(move || {
                if let Err(e) = w.run(rx, notes_rx, &stop) {
                    stats.failed.store(true, Ordering::Relaxed);
                    *stats.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(format!("{e:#}"));
                    tracing::error!("recording stopped: {e:#}");
                }
            })?
        };
        let recorder = Recorder {
            path: options.path,
            notes: notes_tx,
            stop,
            stats: stats.clone(),
            thread: Some(thread),
        };
        Ok((recorder, RecordTx { ring: tx, stats, wait, frame: Frame::new() }))
    }

    /// Logs an event from outside the loop on the `/events` channel.
    pub fn note(&self, time: f64, kind: &str, detail: Value) {
        let _ = self.notes.send(Note { time, kind: kind.into(), detail });
    }

    pub fn view(&self) -> RecordView {
        let s = &self.stats;
        RecordView {
            path: self.path.display().to_string(),
            frames: s.frames.load(Ordering::Relaxed),
            events: s.events.load(Ordering::Relaxed),
            dropped: s.dropped.load(Ordering::Relaxed),
            bytes: s.bytes.load(Ordering::Relaxed),
            files: s.files.load(Ordering::Relaxed),
            error: s.error.lock().unwrap_or_else(|p| p.into_inner()).clone(),
        }
    }

    /// Drains the ring, writes the summary and closes the file.
    pub fn finish(mut self) -> anyhow::Result<RecordView> {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let view = self.view();
        match &view.error {
            Some(e) => anyhow::bail!("recording {}: {e}", view.path),
            None => Ok(view),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
