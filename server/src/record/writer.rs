//! The writer thread: frames and events into JSON messages on MCAP channels.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use pointfoot_control::walking::Event;
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, FrameKind};
use serde::Serialize;

use super::schemas;
use super::{Frame, Item, Note, RecordOptions, RecordStats, RunInfo};

/// Every channel: topic, schema name, JSON schema. Per tick: the hardware
/// sample, the estimate (with the state machine's reference), the command
/// and, from a simulator, the truth; every [`SCENE_EVERY`] ticks the links'
/// transforms and a scene for Foxglove's 3-D panel; on events: phase
/// changes, plans, footsteps and everything else (falls, the harness,
/// controller swaps, API calls and faults).
pub const CHANNELS: [(&str, &str, &str); 10] = [
    ("/hardware/state", "pointfoot.HardwareState", schemas::HARDWARE_STATE),
    ("/estimate", "pointfoot.Estimate", schemas::ESTIMATE),
    ("/command", "pointfoot.Command", schemas::COMMAND),
    ("/truth", "pointfoot.Truth", schemas::TRUTH),
    ("/tf", "foxglove.FrameTransforms", schemas::FRAME_TRANSFORMS),
    ("/scene", "foxglove.SceneUpdate", schemas::SCENE_UPDATE),
    ("/phase", "pointfoot.Phase", schemas::PHASE),
    ("/plans", "pointfoot.Plan", schemas::PLAN),
    ("/footsteps", "pointfoot.Footstep", schemas::FOOTSTEP),
    ("/events", "pointfoot.Event", schemas::EVENT),
];
const HW: usize = 0;
const EST: usize = 1;
const CMD: usize = 2;
const TRUTH: usize = 3;
const TF: usize = 4;
const SCENE: usize = 5;
const PHASE: usize = 6;
const PLANS: usize = 7;
const FOOTSTEPS: usize = 8;
const EVENTS: usize = 9;

/// Ticks between two `/tf` and `/scene` messages (100 Hz at 1 kHz).
pub const SCENE_EVERY: u64 = 10;
/// Chunks go to the file at least this often.
const FLUSH_EVERY: Duration = Duration::from_millis(250);
const CHUNK_BYTES: u64 = 4 << 20;

/// A writer that tells how long its file is (`mcap::Writer` keeps its sink
/// to itself while open).
struct Counting<W> {
    inner: W,
    pos: u64,
    len: Arc<AtomicU64>,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.len.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counting<W> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(pos)?;
        Ok(self.pos)
    }
}

type Mcap = mcap::Writer<Counting<BufWriter<File>>>;

/// One open file with its channel ids.
struct Sink {
    mcap: Mcap,
    channels: [u16; CHANNELS.len()],
    sequence: u32,
    /// This file's length so far.
    len: Arc<AtomicU64>,
    /// The message being serialized (reused).
    buf: Vec<u8>,
}

/// The path of file `index` of a recording: `run.mcap`, `run.1.mcap`, ...
pub fn file_path(base: &Path, index: u32) -> PathBuf {
    if index == 0 {
        return base.to_path_buf();
    }
    let stem = base.file_stem().map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    base.with_file_name(format!("{stem}.{index}.mcap"))
}

impl Sink {
    fn open(path: &Path, info: &RunInfo) -> Result<Sink> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("creating the directory of {}", path.display()))?;
        }
        let file =
            File::create(path).with_context(|| format!("creating the log {}", path.display()))?;
        let len = Arc::new(AtomicU64::new(0));
        let out =
            Counting { inner: BufWriter::with_capacity(1 << 20, file), pos: 0, len: len.clone() };
        let mut mcap = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("pointfoot ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            .create(out)
            .with_context(|| format!("starting the MCAP file {}", path.display()))?;
        let mut channels = [0u16; CHANNELS.len()];
        for (k, (topic, schema, text)) in CHANNELS.iter().enumerate() {
            let sid = mcap.add_schema(schema, "jsonschema", text.as_bytes())?;
            channels[k] = mcap.add_channel(sid, topic, "json", &BTreeMap::new())?;
        }
        let meta = BTreeMap::from([("run".to_owned(), serde_json::to_string(info)?)]);
        mcap.write_metadata(&mcap::records::Metadata { name: "pointfoot".into(), metadata: meta })?;
        Ok(Sink { mcap, channels, sequence: 0, len, buf: Vec::with_capacity(4096) })
    }

    fn put(&mut self, channel: usize, time: f64, value: &impl Serialize) -> Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)?;
        let ns = (time.max(0.0) * 1e9).round() as u64;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }

    fn len(&self) -> u64 {
        self.len.load(Ordering::Relaxed)
    }
}

/// JSON views of a frame, one per channel.
#[derive(Serialize)]
struct HardwareMsg<'a> {
    tick: u64,
    time: f64,
    joint_position: &'a [f64],
    joint_velocity: &'a [f64],
    imu_orientation: [f64; 4],
    imu_angular_velocity: [f64; 3],
    foot_switch: [bool; 2],
}

#[derive(Serialize)]
struct EstimateMsg<'a> {
    tick: u64,
    time: f64,
    com: [f64; 3],
    com_velocity: [f64; 3],
    base_position: &'a [f64],
    base_orientation: &'a [f64],
    feet: [[f64; 3]; 2],
    contact: [bool; 2],
    foot_load: [f64; 2],
    phase: pointfoot_control::walking::Phase,
    stance: pointfoot_plugins::planner::Side,
    steps: u64,
    com_height_target: f64,
    landing_target: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    goal: Option<[f64; 2]>,
}

#[derive(Serialize)]
struct CommandMsg<'a> {
    tick: u64,
    time: f64,
    controller: &'a str,
    torque: &'a [f64],
    schedule: [pointfoot_control::GainSchedule; 2],
    compute_us: f64,
}

#[derive(Serialize)]
struct TruthMsg<'a> {
    tick: u64,
    time: f64,
    com: [f64; 3],
    com_velocity: [f64; 3],
    base_position: &'a [f64],
    base_orientation: &'a [f64],
    feet: [[f64; 3]; 2],
    slip: [f64; 2],
    spring_torque: &'a [f64],
}

#[derive(Serialize)]
struct Stamp {
    sec: u32,
    nsec: u32,
}

fn stamp(t: f64) -> Stamp {
    let t = t.max(0.0);
    Stamp { sec: t.floor() as u32, nsec: ((t - t.floor()) * 1e9) as u32 }
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Stamp,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Xyz,
    rotation: Quat,
}

#[derive(Serialize)]
struct FrameTransforms<'a> {
    transforms: Vec<FrameTransform<'a>>,
}

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Xyz,
    color: Color,
}

#[derive(Serialize)]
struct Pose {
    position: Xyz,
    orientation: Quat,
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Serialize)]
struct Entity<'a> {
    timestamp: Stamp,
    frame_id: &'a str,
    id: &'a str,
    lifetime: Stamp,
    frame_locked: bool,
    spheres: Vec<Sphere>,
}

#[derive(Serialize)]
struct SceneUpdate<'a> {
    deletions: [(); 0],
    entities: Vec<Entity<'a>>,
}

#[derive(Serialize)]
struct LoopMsg {
    event: &'static str,
    time: f64,
    #[serde(flatten)]
    mode: crate::rt::LoopMode,
}

#[derive(Serialize)]
struct NoteMsg<'a> {
    event: &'a str,
    time: f64,
    detail: &'a serde_json::Value,
}

fn sphere(p: [f64; 3], d: f64, color: [f64; 4]) -> Sphere {
    Sphere {
        pose: Pose {
            position: Xyz { x: p[0], y: p[1], z: p[2] },
            orientation: Quat { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        },
        size: Xyz { x: d, y: d, z: d },
        color: Color { r: color[0], g: color[1], b: color[2], a: color[3] },
    }
}

/// The writer thread's state.
pub struct Writer {
    options: RecordOptions,
    robot: Robot,
    info: RunInfo,
    stats: Arc<RecordStats>,
    sink: Option<Sink>,
    index: u32,
    data: Data,
    q: Vec<f64>,
    /// The links Foxglove draws with the URDF: (URDF link name, frame id).
    links: Vec<(String, usize)>,
    last_controller: &'static str,
    /// Bytes of the files already closed.
    closed: u64,
}

impl std::fmt::Debug for Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Writer")
            .field("path", &self.options.path)
            .field("index", &self.index)
            .finish_non_exhaustive()
    }
}

impl Writer {
    pub fn open(
        options: RecordOptions,
        robot: Robot,
        info: RunInfo,
        stats: Arc<RecordStats>,
    ) -> Result<Writer> {
        let sink = Sink::open(&options.path, &info)?;
        stats.files.store(1, Ordering::Relaxed);
        let links = robot
            .model
            .frames
            .iter()
            .enumerate()
            .filter(|(_, f)| f.kind == FrameKind::Body)
            .map(|(k, f)| (f.name.clone(), k))
            .collect();
        Ok(Writer {
            data: Data::new(&robot.model),
            q: vec![0.0; robot.model.nq],
            options,
            robot,
            info,
            stats,
            sink: Some(sink),
            index: 0,
            links,
            last_controller: "",
            closed: 0,
        })
    }
}

impl Writer {
    /// Writes what arrives until `stop` is set and the ring is empty, then
    /// closes the file with its summary.
    pub fn run(
        &mut self,
        mut ring: rtrb::Consumer<Item>,
        notes: Receiver<Note>,
        stop: &AtomicBool,
    ) -> Result<()> {
        let mut last_flush = Instant::now();
        loop {
            let mut idle = true;
            while let Ok(item) = ring.pop() {
                idle = false;
                self.item(&item)?;
                if last_flush.elapsed() >= FLUSH_EVERY {
                    break;
                }
            }
            while let Ok(note) = notes.try_recv() {
                self.note(&note)?;
            }
            if last_flush.elapsed() >= FLUSH_EVERY {
                self.flush()?;
                last_flush = Instant::now();
            }
            if idle {
                if stop.load(Ordering::Acquire) && ring.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        while let Ok(note) = notes.try_recv() {
            self.note(&note)?;
        }
        self.close()
    }

    fn sink(&mut self) -> &mut Sink {
        self.sink.as_mut().expect("a file is open while the writer runs")
    }

    /// Finishes the chunk and hands it to the file.
    fn flush(&mut self) -> Result<()> {
        self.sink().mcap.flush()?;
        let len = self.sink().len();
        self.stats.bytes.store(self.closed + len, Ordering::Relaxed);
        Ok(())
    }

    /// Past the size limit (checked as chunks reach the file), closes the
    /// file and opens the next.
    fn rotate_if_full(&mut self) -> Result<()> {
        if self.sink().len() < self.options.max_bytes {
            return Ok(());
        }
        self.closed += self.close_file()?;
        self.index += 1;
        let path = file_path(&self.options.path, self.index);
        self.sink = Some(Sink::open(&path, &self.info)?);
        self.stats.files.fetch_add(1, Ordering::Relaxed);
        self.stats.bytes.store(self.closed, Ordering::Relaxed);
        Ok(())
    }

    /// Writes the summary and closes the open file; returns its length.
    fn close_file(&mut self) -> Result<u64> {
        let mut sink = self.sink.take().expect("a file is open");
        sink.mcap.finish()?;
        let mut out = sink.mcap.into_inner();
        out.flush()?;
        out.inner.get_ref().sync_data().ok();
        Ok(sink.len.load(Ordering::Relaxed))
    }

    fn close(&mut self) -> Result<()> {
        let len = self.close_file()?;
        self.stats.bytes.store(self.closed + len, Ordering::Relaxed);
        Ok(())
    }

    fn item(&mut self, item: &Item) -> Result<()> {
        match item {
            Item::Tick(f) => {
                self.frame(f)?;
                self.stats.frames.fetch_add(1, Ordering::Relaxed);
                self.rotate_if_full()?;
            }
            Item::Event(e) => {
                self.event(e)?;
                self.stats.events.fetch_add(1, Ordering::Relaxed);
            }
            Item::Loop { time, mode } => {
                let msg = LoopMsg { event: "loop", time: *time, mode: *mode };
                self.sink().put(EVENTS, *time, &msg)?;
                self.stats.events.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }

    fn event(&mut self, e: &Event) -> Result<()> {
        let (channel, time) = match *e {
            Event::Phase { time, .. } => (PHASE, time),
            Event::Plan { time, .. } => (PLANS, time),
            Event::Touchdown { time, .. } => (FOOTSTEPS, time),
            Event::Harness { time, .. } | Event::Fall { time, .. } => (EVENTS, time),
        };
        self.sink().put(channel, time, e)
    }

    fn note(&mut self, n: &Note) -> Result<()> {
        let msg = NoteMsg { event: &n.kind, time: n.time, detail: &n.detail };
        self.sink().put(EVENTS, n.time, &msg)
    }

    fn frame(&mut self, f: &Frame) -> Result<()> {
        let (n, t) = (f.n, f.time);
        if f.controller != self.last_controller {
            if !self.last_controller.is_empty() {
                let detail = serde_json::json!({"from": self.last_controller, "to": f.controller});
                let msg = NoteMsg { event: "controller", time: t, detail: &detail };
                self.sink().put(EVENTS, t, &msg)?;
            }
            self.last_controller = f.controller;
        }
        let sink = self.sink.as_mut().expect("a file is open while the writer runs");
        sink.put(
            HW,
            t,
            &HardwareMsg {
                tick: f.tick,
                time: t,
                joint_position: &f.joint_position[..n],
                joint_velocity: &f.joint_velocity[..n],
                imu_orientation: f.imu_orientation,
                imu_angular_velocity: f.imu_angular_velocity,
                foot_switch: f.foot_switch,
            },
        )?;
        sink.put(
            CMD,
            t,
            &CommandMsg {
                tick: f.tick,
                time: t,
                controller: f.controller,
                torque: &f.torque[..n],
                schedule: f.schedule,
                compute_us: f.compute_ns as f64 * 1e-3,
            },
        )?;
        if let Some(tr) = &f.truth {
            sink.put(
                TRUTH,
                t,
                &TruthMsg {
                    tick: f.tick,
                    time: t,
                    com: tr.com,
                    com_velocity: tr.com_velocity,
                    base_position: &tr.base[..3],
                    base_orientation: &tr.base[3..7],
                    feet: tr.feet,
                    slip: tr.slip,
                    spring_torque: &tr.spring_torque[..n],
                },
            )?;
        }
        // The estimate closes the tick: a reader has its command and truth by then.
        sink.put(
            EST,
            t,
            &EstimateMsg {
                tick: f.tick,
                time: t,
                com: f.com,
                com_velocity: f.com_velocity,
                base_position: &f.q[..3],
                base_orientation: &f.q[3..7],
                feet: f.feet,
                contact: f.contact,
                foot_load: f.foot_load,
                phase: f.phase,
                stance: f.stance,
                steps: f.steps,
                com_height_target: f.com_height_target,
                landing_target: f.landing_target,
                goal: f.goal,
            },
        )?;
        if f.tick.is_multiple_of(SCENE_EVERY) {
            self.scene(f)?;
        }
        Ok(())
    }

    /// `/tf`: every link's pose in `world` from the estimate (Foxglove draws
    /// the URDF on it); `/scene`: CoM, feet and landing target as spheres.
    fn scene(&mut self, f: &Frame) -> Result<()> {
        let model = &self.robot.model;
        self.q.copy_from_slice(&f.q[..model.nq.min(f.nq)]);
        pointfoot_model::dynamics::forward_kinematics(model, &mut self.data, &self.q);
        pointfoot_model::dynamics::update_frame_placements(model, &mut self.data);
        let t = f.time;
        let transforms = self
            .links
            .iter()
            .map(|(name, k)| {
                let m = &self.data.o_m_f[*k];
                let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                    Matrix3::from(m.rotation),
                ));
                let p = m.translation;
                FrameTransform {
                    timestamp: stamp(t),
                    parent_frame_id: "world",
                    child_frame_id: name,
                    translation: Xyz { x: p.x, y: p.y, z: p.z },
                    rotation: Quat { x: r.i, y: r.j, z: r.k, w: r.w },
                }
            })
            .collect();
        let sink = self.sink.as_mut().expect("a file is open while the writer runs");
        sink.put(TF, t, &FrameTransforms { transforms })?;
        let mut spheres = vec![
            sphere(f.com, 0.06, [0.1, 0.4, 0.9, 1.0]),
            sphere(f.feet[0], 0.03, [0.9, 0.2, 0.2, 1.0]),
            sphere(f.feet[1], 0.03, [0.2, 0.7, 0.2, 1.0]),
        ];
        if let Some(target) = f.landing_target {
            spheres.push(sphere(target, 0.04, [1.0, 0.6, 0.0, 0.6]));
        }
        let entity = Entity {
            timestamp: stamp(t),
            frame_id: "world",
            id: "pointfoot",
            lifetime: Stamp { sec: 0, nsec: 0 },
            frame_locked: false,
            spheres,
        };
        sink.put(SCENE, t, &SceneUpdate { deletions: [], entities: vec![entity] })
    }
}
