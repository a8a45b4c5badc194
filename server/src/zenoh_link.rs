//! The robot over Zenoh: a bridge (or a real driver) in another process.
//!
//! The control thread does no Zenoh I/O itself: samples arrive on a Zenoh
//! callback thread and reach it through a triple buffer; its commands go to
//! a publisher thread through a wait-free ring. Keys and payloads are the
//! bridge's (`pointfoot_bridge::keys`, `pointfoot_bridge::wire`).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

use pointfoot_bridge::keys::Keys;
use pointfoot_bridge::wire::{
    self, BridgeStats, CommandMsg, Disturbance, DisturbanceMsg, EstopMsg, HardwareState,
    HarnessAction, HarnessCommand, HarnessMsg, WIRE_VERSION,
};
use pointfoot_control::walking::HarnessRequest;
use pointfoot_control::{JointCommand, Measurement};
use pointfoot_model::config::Robot;
use serde_json::{Value, json};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

use crate::app::{BridgeSink, LinkCounters, LinkMonitor};
use crate::hardware::{actuator_legs, fill_command, fill_measurement, harness_action};
use crate::rt::{Hardware, HardwareError, Link, Timing};

/// Most actuators a command frame carries.
pub const MAX_ACTUATORS: usize = 16;

/// A command as it crosses from the control thread to the publisher thread:
/// plain `Copy` data, so the hand-over allocates nothing.
#[derive(Debug, Clone, Copy)]
struct CommandFrame {
    seq: u64,
    /// The sample the command was computed from (`CommandMsg::state_seq`).
    state_seq: u64,
    n: usize,
    joints: [wire::JointCommand; MAX_ACTUATORS],
}

/// Samples stopped this long (s) with the bridge's liveliness token gone: the link is down.
const LIVELINESS_GRACE: f64 = 0.003;

/// How long a harness move waits for the bridge's subscription before it is
/// dropped (no bridge on the key).
const HARNESS_MATCH_WAIT: Duration = Duration::from_secs(2);

/// How long a lockstep exchange waits for the bridge's answer.
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_millis(50);

/// The server's Zenoh config: a peer listening on `listen` (loopback by
/// default) or the user's JSON5 file, built by the project's one builder
/// ([`pointfoot_net::zenoh_config`]: multicast and gossip off).
pub fn server_zenoh_config(
    file: &std::path::Path,
    listen: &[String],
) -> anyhow::Result<zenoh::Config> {
    let file = (!file.as_os_str().is_empty()).then_some(file);
    let spec = pointfoot_net::SessionSpec {
        listen: if file.is_some() { &[] } else { listen },
        file,
        ..pointfoot_net::SessionSpec::peer(&[], &[])
    };
    pointfoot_net::zenoh_config(&spec).map_err(|e| anyhow::anyhow!("zenoh.config: {e}"))
}

/// With no state taken for this long (ns), a sample at or below the newest
/// `seq` begins a new stream (a bridge restarted before its old liveliness
/// token expired). While a bridge streams, a stale or forged sample is never
/// one: at worst a forged high `seq` costs this long of samples.
const RESTART_SILENCE_NS: u64 = 100_000_000;

#[derive(Debug)]
struct Shared {
    alive: AtomicBool,
    /// States that do not parse or do not fit the robot.
    rejected: AtomicU64,
    /// States at or below `newest_seq` (duplicated, or overtaken on the link).
    stale: AtomicU64,
    /// Gaps in `seq` between consecutive states taken.
    lost: AtomicU64,
    /// `seq` of the newest state taken.
    newest_seq: AtomicU64,
    /// Bumped (after the sample is in the buffer) when a new stream begins:
    /// the control thread then forgets the old stream's `seq`.
    stream: AtomicU64,
    /// The bridge's liveliness token went away since the newest state.
    bridge_lost: AtomicBool,
    /// The bridge node's newest counters.
    bridge_stats: Mutex<Option<BridgeStats>>,
    /// When the newest sample was handed over, ns since `epoch`.
    arrived_ns: AtomicU64,
    epoch: Instant,
    /// The control thread, woken by each sample in real-time timing.
    rt_thread: std::sync::OnceLock<Thread>,
}

impl Shared {
    /// Orders an arriving state (the subscriber's callbacks run one at a
    /// time): `None` if it is stale, else whether it begins a new stream.
    /// Gaps in `seq` are counted as lost.
    fn order(&self, seq: u64) -> Option<bool> {
        let newest = self.newest_seq.load(Ordering::Acquire);
        let now = u64::try_from(self.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let silent =
            now.saturating_sub(self.arrived_ns.load(Ordering::Acquire)) > RESTART_SILENCE_NS;
        let new_stream = seq <= newest && (self.bridge_lost.load(Ordering::Acquire) || silent);
        if seq <= newest && !new_stream {
            return None;
        }
        if !new_stream && newest > 0 {
            self.lost.fetch_add(seq - newest - 1, Ordering::Relaxed);
        }
        self.bridge_lost.store(false, Ordering::Release);
        self.newest_seq.store(seq, Ordering::Release);
        Some(new_stream)
    }
}

/// The server's end of the link: what the control thread holds.
pub struct ZenohHardware {
    latest: triple_buffer::Output<HardwareState>,
    last_seq: u64,
    /// The `Shared::stream` that `last_seq` belongs to.
    stream: u64,
    last_fresh: Instant,
    commands: rtrb::Producer<CommandFrame>,
    /// Harness moves for the publisher thread.
    harness: rtrb::Producer<HarnessAction>,
    publisher: Thread,
    legs: Vec<usize>,
    wire: CommandMsg,
    seq: u64,
    timing: Timing,
    damp_next: bool,
    /// `send_now` already sent this tick's command.
    sent: bool,
    actuators: usize,
    shared: Arc<Shared>,
    _session: Arc<ZenohSession>,
}

impl std::fmt::Debug for ZenohHardware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohHardware").field("timing", &self.timing).finish_non_exhaustive()
    }
}

/// The session and everything declared on it; closed when the last user drops it.
pub struct ZenohSession {
    /// Kept open for what is declared on it.
    _session: zenoh::Session,
    keys: Keys,
    stop: Arc<AtomicBool>,
    publisher: Option<JoinHandle<()>>,
    estop_pub: zenoh::pubsub::Publisher<'static>,
    disturbance_pub: zenoh::pubsub::Publisher<'static>,
    _state_sub: zenoh::pubsub::Subscriber<()>,
    _alive_sub: zenoh::pubsub::Subscriber<()>,
    _stats_sub: zenoh::pubsub::Subscriber<()>,
}

impl std::fmt::Debug for ZenohSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohSession").field("keys", &self.keys).finish_non_exhaustive()
    }
}

impl Drop for ZenohSession {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(p) = self.publisher.take() {
            p.thread().unpark();
            let _ = p.join();
        }
    }
}

/// The e-stop and disturbances over Zenoh: straight to the bridge's own
/// keys, reliable and never dropped.
#[derive(Debug)]
pub struct ZenohSink {
    session: Arc<ZenohSession>,
}

/// Whether a subscriber on `publisher`'s key is known to this session: a
/// put before that reaches nobody.
fn has_subscriber(publisher: &zenoh::pubsub::Publisher<'_>) -> bool {
    publisher.matching_status().wait().is_ok_and(|m| m.matching())
}

/// Puts `body` only where a subscriber will take it: a put that reaches
/// nobody (no bridge, or one whose subscription has not reached this
/// session yet) is an error, so the API never reports an e-stop or a push
/// the robot did not get.
fn deliver(
    publisher: &zenoh::pubsub::Publisher<'static>,
    body: Vec<u8>,
    what: &str,
) -> Result<(), String> {
    if !has_subscriber(publisher) {
        return Err(format!(
            "no bridge subscribes to {}: {what} was not delivered",
            publisher.key_expr()
        ));
    }
    publisher.put(body).wait().map_err(|e| e.to_string())
}

impl BridgeSink for ZenohSink {
    fn estop(&self, engaged: bool) -> Result<(), String> {
        let body = serde_json::to_vec(&EstopMsg { version: WIRE_VERSION, engaged })
            .map_err(|e| e.to_string())?;
        deliver(&self.session.estop_pub, body, "the e-stop")
    }
    fn disturb(&self, disturbance: Disturbance) -> Result<(), String> {
        let body = serde_json::to_vec(&DisturbanceMsg { version: WIRE_VERSION, disturbance })
            .map_err(|e| e.to_string())?;
        deliver(&self.session.disturbance_pub, body, "the push")
    }
}

/// Liveliness of the bridge, as Zenoh reports it.
#[derive(Debug)]
pub struct ZenohMonitor {
    shared: Arc<Shared>,
    timing: Timing,
    namespace: String,
}

impl LinkMonitor for ZenohMonitor {
    fn alive(&self) -> bool {
        self.shared.alive.load(Ordering::Acquire)
    }
    fn describe(&self) -> Value {
        json!({
            "kind": "external",
            "timing": self.timing,
            "namespace": self.namespace,
            "rejected_samples": self.shared.rejected.load(Ordering::Relaxed),
            "stale_samples": self.shared.stale.load(Ordering::Relaxed),
            "lost_samples": self.shared.lost.load(Ordering::Relaxed),
        })
    }
    fn counters(&self) -> LinkCounters {
        let s = &self.shared;
        LinkCounters {
            states_malformed: s.rejected.load(Ordering::Relaxed),
            states_stale: s.stale.load(Ordering::Relaxed),
            states_lost: s.lost.load(Ordering::Relaxed),
            bridge: *s.bridge_stats.lock().unwrap_or_else(|e| e.into_inner()),
        }
    }
}

/// Opens the link on the server's session: subscribes to the bridge's state
/// and liveliness and starts the command publisher. (The server's own
/// liveliness token belongs to its API, `crate::zenoh_api`.)
pub fn connect(
    session: zenoh::Session,
    namespace: &str,
    robot: &Robot,
    timing: Timing,
) -> anyhow::Result<(ZenohHardware, ZenohSink, ZenohMonitor)> {
    if !pointfoot_bridge::keys::valid_namespace(namespace) {
        anyhow::bail!("--robot: \"{namespace}\" is not a valid key prefix");
    }
    let keys = Keys::new(namespace);
    let n = robot.config.actuators.len();
    let blank = HardwareState {
        joint_position: vec![0.0; n],
        joint_velocity: vec![0.0; n],
        motor_position: vec![0.0; n],
        motor_velocity: vec![0.0; n],
        spring_torque: vec![0.0; n],
        motor_torque: vec![0.0; n],
        ..Default::default()
    };
    let (input, output) = triple_buffer::triple_buffer(&blank);
    let input = Mutex::new(input);
    let shared = Arc::new(Shared {
        alive: AtomicBool::new(false),
        rejected: AtomicU64::new(0),
        stale: AtomicU64::new(0),
        lost: AtomicU64::new(0),
        newest_seq: AtomicU64::new(0),
        stream: AtomicU64::new(0),
        bridge_lost: AtomicBool::new(false),
        bridge_stats: Mutex::new(None),
        arrived_ns: AtomicU64::new(0),
        epoch: Instant::now(),
        rt_thread: std::sync::OnceLock::new(),
    });
    let sh = shared.clone();
    let state_sub = session
        .declare_subscriber(&keys.state)
        .callback(move |sample| {
            let parsed = serde_json::from_slice::<HardwareState>(&sample.payload().to_bytes());
            match parsed {
                Ok(s) if s.validate(n).is_ok() => {
                    let Some(new_stream) = sh.order(s.seq) else {
                        sh.stale.fetch_add(1, Ordering::Relaxed);
                        return;
                    };
                    let mut input = input.lock().unwrap_or_else(|e| e.into_inner());
                    *input.input_buffer_mut() = s;
                    input.publish();
                    drop(input);
                    if new_stream {
                        sh.stream.fetch_add(1, Ordering::AcqRel);
                    }
                    let ns = u64::try_from(sh.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    sh.arrived_ns.store(ns, Ordering::Release);
                    if let Some(t) = sh.rt_thread.get() {
                        t.unpark();
                    }
                }
                _ => {
                    sh.rejected.fetch_add(1, Ordering::Relaxed);
                }
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", keys.state))?;
    let sh = shared.clone();
    let alive_sub = session
        .liveliness()
        .declare_subscriber(&keys.bridge_alive)
        .history(true)
        .callback(move |sample| {
            let put = sample.kind() == SampleKind::Put;
            if !put {
                sh.bridge_lost.store(true, Ordering::Release);
            }
            sh.alive.store(put, Ordering::Release);
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("watching {}: {e}", keys.bridge_alive))?;
    let sh = shared.clone();
    let stats_sub = session
        .declare_subscriber(&keys.bridge_stats)
        .callback(move |sample| {
            // Informational: a sample that does not parse is ignored.
            if let Ok(s) = serde_json::from_slice::<BridgeStats>(&sample.payload().to_bytes()) {
                *sh.bridge_stats.lock().unwrap_or_else(|e| e.into_inner()) = Some(s);
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", keys.bridge_stats))?;
    if n > MAX_ACTUATORS {
        anyhow::bail!("the robot has {n} actuators; a Zenoh link carries at most {MAX_ACTUATORS}");
    }
    let (tx, mut rx) = rtrb::RingBuffer::<CommandFrame>::new(16);
    let (harness_tx, mut harness_rx) = rtrb::RingBuffer::<HarnessAction>::new(8);
    let stop = Arc::new(AtomicBool::new(false));
    let publisher = {
        let cmd_pub = session
            .declare_publisher(keys.command.clone())
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.command))?;
        // Harness moves are rare and must not be lost: the key's default,
        // reliable QoS, and each one held back until the bridge's
        // subscription has reached this session (a put before that reaches
        // nobody: a new server's first moves, on a bridge already running).
        let harness_pub = session
            .declare_publisher(keys.harness.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.harness))?;
        let stop = stop.clone();
        std::thread::Builder::new().name("pointfoot-commands".into()).spawn(move || {
            let mut buf = Vec::with_capacity(2048);
            let mut msg = CommandMsg {
                version: WIRE_VERSION,
                seq: 0,
                state_seq: 0,
                joints: Vec::with_capacity(MAX_ACTUATORS),
            };
            let mut harness: VecDeque<(HarnessAction, Instant)> = VecDeque::with_capacity(8);
            while !stop.load(Ordering::Acquire) {
                while let Ok(action) = harness_rx.pop() {
                    harness.push_back((action, Instant::now()));
                }
                if !harness.is_empty() {
                    let matched = has_subscriber(&harness_pub);
                    while let Some(&(action, since)) = harness.front() {
                        if matched {
                            let msg = HarnessMsg::new(HarnessCommand::Action(action));
                            if let Ok(bytes) = serde_json::to_vec(&msg) {
                                let sent = harness_pub.put(bytes).wait();
                                tracing::debug!(?action, ok = sent.is_ok(), "harness move sent");
                            }
                        } else if since.elapsed() > HARNESS_MATCH_WAIT {
                            tracing::warn!(
                                ?action,
                                "no bridge subscribes to the harness key: the move is dropped"
                            );
                        } else {
                            break;
                        }
                        harness.pop_front();
                    }
                }
                match rx.pop() {
                    Ok(frame) => {
                        msg.seq = frame.seq;
                        msg.state_seq = frame.state_seq;
                        msg.joints.clear();
                        msg.joints.extend_from_slice(&frame.joints[..frame.n]);
                        buf.clear();
                        if serde_json::to_writer(&mut buf, &msg).is_ok() {
                            let _ = cmd_pub.put(buf.clone()).wait();
                        }
                    }
                    Err(_) => std::thread::park_timeout(Duration::from_millis(5)),
                }
            }
        })?
    };
    let publisher_thread = publisher.thread().clone();
    let estop_pub = session
        .declare_publisher(keys.estop.clone())
        .priority(Priority::RealTime)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.estop))?;
    let disturbance_pub = session
        .declare_publisher(keys.disturbance.clone())
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring {}: {e}", keys.disturbance))?;
    let zs = Arc::new(ZenohSession {
        _session: session,
        keys,
        stop,
        publisher: Some(publisher),
        estop_pub,
        disturbance_pub,
        _state_sub: state_sub,
        _alive_sub: alive_sub,
        _stats_sub: stats_sub,
    });
    let hw = ZenohHardware {
        latest: output,
        last_seq: 0,
        stream: 0,
        last_fresh: Instant::now(),
        commands: tx,
        harness: harness_tx,
        publisher: publisher_thread,
        legs: actuator_legs(robot),
        wire: CommandMsg {
            version: WIRE_VERSION,
            seq: 0,
            state_seq: 0,
            joints: vec![wire::JointCommand::default(); n],
        },
        seq: 0,
        timing,
        damp_next: false,
        sent: false,
        actuators: n,
        shared: shared.clone(),
        _session: zs.clone(),
    };
    Ok((
        hw,
        ZenohSink { session: zs },
        ZenohMonitor { shared, timing, namespace: namespace.to_owned() },
    ))
}

impl ZenohHardware {
    /// Hands the command to the publisher thread (no allocation: a `Copy` frame).
    fn push_command(&mut self, command: &JointCommand) {
        self.seq += 1;
        // `command` was computed from the newest sample the last exchange handed over.
        let state_seq = self.last_seq;
        fill_command(command, &self.legs, self.damp_next, self.seq, state_seq, &mut self.wire);
        self.damp_next = false;
        let mut frame = CommandFrame {
            seq: self.seq,
            state_seq,
            n: self.actuators,
            joints: [wire::JointCommand::default(); MAX_ACTUATORS],
        };
        frame.joints[..self.actuators].copy_from_slice(&self.wire.joints);
        // A full ring means the publisher is behind: this command is dropped like a congested sample.
        let _ = self.commands.push(frame);
        self.publisher.unpark();
    }

    fn newest(&mut self) -> Option<&HardwareState> {
        let stream = self.shared.stream.load(Ordering::Acquire);
        if stream != self.stream {
            // A restarted bridge counts from 1 again.
            self.stream = stream;
            self.last_seq = 0;
        }
        let last = self.last_seq;
        let s = self.latest.read();
        (s.seq > last).then_some(s)
    }
}

impl Hardware for ZenohHardware {
    fn actuators(&self) -> usize {
        self.actuators
    }

    fn timing(&self) -> Timing {
        self.timing
    }

    fn exchange(
        &mut self,
        command: &JointCommand,
        m: &mut Measurement,
    ) -> Result<Link, HardwareError> {
        if !self.sent {
            self.push_command(command);
        }
        self.sent = false;
        let deadline = Instant::now() + LOCKSTEP_TIMEOUT;
        loop {
            if let Some(state) = self.newest() {
                let seq = state.seq;
                fill_measurement(state, m);
                self.last_seq = seq;
                self.last_fresh = Instant::now();
                return Ok(Link::Fresh);
            }
            if self.timing == Timing::RealTime || Instant::now() >= deadline {
                let age = self.last_fresh.elapsed().as_secs_f64();
                // A bridge that died (its token gone, its samples stopped) is
                // down at once, without waiting for the stale timeout.
                if !self.shared.alive.load(Ordering::Acquire) && age > LIVELINESS_GRACE {
                    return Err(HardwareError::Down(
                        "the bridge's liveliness token is gone".into(),
                    ));
                }
                return Ok(Link::Stale { age });
            }
            std::hint::spin_loop();
            std::thread::yield_now();
        }
    }

    fn damp(&mut self) {
        self.damp_next = true;
    }

    fn harness(&mut self, request: HarnessRequest) {
        // Wait-free hand-over; the publisher thread sends it.
        let _ = self.harness.push(harness_action(request));
        self.publisher.unpark();
    }

    fn send_now(&mut self, command: &JointCommand) {
        self.push_command(command);
        self.sent = true;
    }

    /// Real time: the bridge keeps the clock. The tick starts when its sample
    /// arrives (woken by the subscriber), or at `next + period / 2` without one.
    fn wait_for_tick(&mut self, next: Instant, period: Duration) -> Instant {
        if self.timing != Timing::RealTime {
            return next;
        }
        if self.shared.rt_thread.get().is_none() {
            let _ = self.shared.rt_thread.set(std::thread::current());
        }
        let timeout = next + period / 2;
        loop {
            if self.latest.updated() {
                let ns = self.shared.arrived_ns.load(Ordering::Acquire);
                return self.shared.epoch + Duration::from_nanos(ns);
            }
            let now = Instant::now();
            if now >= timeout {
                return next;
            }
            std::thread::park_timeout(timeout - now);
        }
    }
}
