//! The simulated bridge as a Zenoh node. The physics runs on one plain
//! thread that owns the [`Bridge`]; Zenoh callbacks only parse messages and
//! hand them over a channel (the e-stop also flips an atomic, so it acts at
//! the next period even if the channel is busy). Keys come from
//! [`pointfoot_bridge::keys`], payloads from [`pointfoot_bridge::wire`].
//!
//! Every session this crate opens has multicast scouting off and only the
//! endpoints of the [`NetworkConfig`]; see [`zenoh_config`].
//!
//! The node also times the sensor → command round trip ([`RttStats`]): the
//! send time of every published state goes into a fixed ring indexed by its
//! `seq`; a command naming that sample in `state_seq` records now − send time
//! in an HDR histogram. [`BridgeNode::stop`] prints the summary as one JSON
//! line on stdout.
//!
//! Between the loop and Zenoh sits the [`faults`] layer: a lossy link on
//! demand (`[faults.link]`, or the `link_faults` disturbance at run time).
//! The node publishes its counters ([`BridgeStats`]) once a second.

pub mod faults;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use faults::{Direction, FaultLayer, Message};
use hdrhistogram::Histogram;
use pointfoot_bridge::config::{BridgeConfig, NetworkConfig, TimingMode};
use pointfoot_bridge::keys::{Keys, valid_namespace};
use pointfoot_bridge::wire::{
    BridgeStats, CommandMsg, Disturbance, DisturbanceMsg, EstopMsg, HarnessCommand, HarnessMsg,
    WIRE_VERSION, check_version,
};
use pointfoot_bridge::{Bridge, BridgeError};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeError {
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error("zenoh config {key}: {reason}")]
    Config { key: String, reason: String },
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zerr(e: impl std::fmt::Display) -> NodeError {
    NodeError::Zenoh(e.to_string())
}

/// The bridge's session from its `[network]` section, through the project's
/// one builder ([`pointfoot_net::zenoh_config`]): explicit endpoints,
/// multicast and gossip scouting off, and it keeps trying to connect (the
/// server may start after the bridge). A JSON5 file replaces mode and
/// endpoints.
pub fn zenoh_config(net: &NetworkConfig) -> Result<zenoh::Config, NodeError> {
    let file = !net.zenoh_config.as_os_str().is_empty();
    let spec = pointfoot_net::SessionSpec {
        mode: &net.mode,
        listen: if file { &[] } else { &net.listen },
        connect: if file { &[] } else { &net.connect },
        file: file.then_some(net.zenoh_config.as_path()),
        connect_timeout: None,
    };
    pointfoot_net::zenoh_config(&spec).map_err(|e| NodeError::Config {
        key: if file { "network.zenoh_config" } else { "network" }.into(),
        reason: e.to_string(),
    })
}

/// What the callbacks hand to the physics thread.
#[derive(Debug)]
enum Inbound {
    Command(CommandMsg),
    Harness(HarnessCommand),
    Disturbance(DisturbanceMsg),
}

/// Counters a caller can read while the node runs.
#[derive(Debug, Default)]
pub struct NodeStats {
    pub periods: AtomicU64,
    /// Every message refused, of any key.
    pub rejected: AtomicU64,
    /// Real-time mode: periods that started late (the loop was behind the clock).
    pub overruns: AtomicU64,
    pub commands_accepted: AtomicU64,
    /// Commands that do not parse or do not fit the robot.
    pub commands_malformed: AtomicU64,
    /// Commands at or below the newest accepted `seq` (duplicated or overtaken).
    pub commands_stale: AtomicU64,
    /// E-stop, harness and disturbance messages refused.
    pub control_rejected: AtomicU64,
}

impl NodeStats {
    fn count(&self, which: &AtomicU64) {
        which.fetch_add(1, Ordering::Relaxed);
        self.rejected.fetch_add(1, Ordering::Relaxed);
    }

    /// The wire form, with the fault layer's counts.
    pub fn snapshot(&self, faults: &FaultLayer) -> BridgeStats {
        let (state_faults, command_faults) = faults.counts();
        let n = |a: &AtomicU64| a.load(Ordering::Relaxed);
        BridgeStats {
            version: WIRE_VERSION,
            periods: n(&self.periods),
            overruns: n(&self.overruns),
            commands_accepted: n(&self.commands_accepted),
            commands_malformed: n(&self.commands_malformed),
            commands_stale: n(&self.commands_stale),
            control_rejected: n(&self.control_rejected),
            state_faults,
            command_faults,
        }
    }
}

/// Slots of the send-time ring: states older than this many periods are not timed.
const RTT_RING: usize = 4096;

/// Sensor → command round trip as the bridge sees it: from just before a
/// state sample is put to the moment a command naming it in
/// [`CommandMsg::state_seq`] has been parsed in the subscriber callback.
/// Only the first command naming a sample is timed (a controller that ran
/// twice on one sample does not count its second command), so each sample
/// contributes at most once. Nothing allocates per sample: send times live
/// in a fixed ring, the histogram's range is fixed at creation.
#[derive(Debug)]
pub struct RttStats {
    epoch: Instant,
    /// `seq` of the sample whose send time is in the same slot of `sent_ns`
    /// (0 while the slot is being written).
    slot_seq: Box<[AtomicU64]>,
    sent_ns: Box<[AtomicU64]>,
    /// Newest `state_seq` already timed.
    last_timed: AtomicU64,
    hist: Mutex<Histogram<u64>>,
    /// Commands with `state_seq` 0 (the sender did not say).
    untagged: AtomicU64,
    /// Commands naming a sample already timed.
    repeats: AtomicU64,
    /// Commands naming a sample not in the ring (too old, or never sent).
    unmatched: AtomicU64,
}

/// Figures of [`RttStats`], in µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RttSummary {
    /// Samples timed.
    pub count: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
    pub untagged: u64,
    pub repeats: u64,
    pub unmatched: u64,
}

impl Default for RttStats {
    fn default() -> Self {
        Self::new()
    }
}

impl RttStats {
    pub fn new() -> Self {
        let ring = || (0..RTT_RING).map(|_| AtomicU64::new(0)).collect::<Box<[_]>>();
        RttStats {
            epoch: Instant::now(),
            slot_seq: ring(),
            sent_ns: ring(),
            last_timed: AtomicU64::new(0),
            // 1 ns … 10 s, 3 significant digits.
            hist: Mutex::new(
                Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid"),
            ),
            untagged: AtomicU64::new(0),
            repeats: AtomicU64::new(0),
            unmatched: AtomicU64::new(0),
        }
    }

    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    /// Notes that sample `seq` is being sent now (one writer: the physics thread).
    pub fn stamp(&self, seq: u64) {
        let i = (seq % RTT_RING as u64) as usize;
        self.slot_seq[i].store(0, Ordering::Release);
        self.sent_ns[i].store(self.now_ns(), Ordering::Release);
        self.slot_seq[i].store(seq, Ordering::Release);
    }

    /// Times a command computed from sample `state_seq`, received now.
    pub fn command_received(&self, state_seq: u64) {
        let now = self.now_ns();
        if state_seq == 0 {
            self.untagged.fetch_add(1, Ordering::Relaxed);
            return;
        }
        if self.last_timed.fetch_max(state_seq, Ordering::AcqRel) >= state_seq {
            self.repeats.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let i = (state_seq % RTT_RING as u64) as usize;
        let before = self.slot_seq[i].load(Ordering::Acquire);
        let sent = self.sent_ns[i].load(Ordering::Acquire);
        let after = self.slot_seq[i].load(Ordering::Acquire);
        if before != state_seq || after != state_seq || sent > now {
            self.unmatched.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let mut h = self.hist.lock().unwrap_or_else(|e| e.into_inner());
        h.saturating_record((now - sent).max(1));
    }

    pub fn summary(&self) -> RttSummary {
        let h = self.hist.lock().unwrap_or_else(|e| e.into_inner());
        let us = |ns: u64| ns as f64 / 1e3;
        RttSummary {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            mean_us: h.mean() / 1e3,
            untagged: self.untagged.load(Ordering::Relaxed),
            repeats: self.repeats.load(Ordering::Relaxed),
            unmatched: self.unmatched.load(Ordering::Relaxed),
        }
    }
}

/// A running node; dropping it (or [`BridgeNode::stop`]) ends the loop and closes the session.
#[derive(Debug)]
pub struct BridgeNode {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), NodeError>>>,
    pub stats: Arc<NodeStats>,
    pub rtt: Arc<RttStats>,
    pub faults: Arc<FaultLayer>,
}

impl BridgeNode {
    /// Opens the session, declares keys and the liveliness token, and starts the loop.
    pub fn start(
        bridge: Bridge,
        cfg: &BridgeConfig,
        namespace: &str,
    ) -> Result<BridgeNode, NodeError> {
        if !valid_namespace(namespace) {
            return Err(NodeError::Config {
                key: "network.namespace".into(),
                reason: format!("\"{namespace}\" is not a valid key prefix"),
            });
        }
        let session = zenoh::open(zenoh_config(&cfg.network)?).wait().map_err(zerr)?;
        let keys = Keys::new(namespace);
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(NodeStats::default());
        let rtt = Arc::new(RttStats::new());
        let estop = Arc::new(AtomicBool::new(false));
        let estop_changed = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel::<Inbound>();
        let state_pub = Arc::new(
            session
                .declare_publisher(keys.state.clone())
                .priority(Priority::RealTime)
                .express(true)
                .congestion_control(CongestionControl::Drop)
                .wait()
                .map_err(zerr)?,
        );
        let faults = Arc::new(FaultLayer::new(cfg.faults.link));
        let link_stop = Arc::new(AtomicBool::new(false));
        let link = {
            let (faults, stop, state_pub) = (faults.clone(), link_stop.clone(), state_pub.clone());
            let (commands, rtt) = (tx.clone(), rtt.clone());
            let handle = std::thread::Builder::new()
                .name("bridge-link".into())
                .spawn(move || {
                    faults::release_loop(&faults, &stop, |m| match m {
                        Message::State(bytes) => {
                            let _ = state_pub.put(bytes).wait();
                        }
                        Message::Command(c) => {
                            rtt.command_received(c.state_seq);
                            let _ = commands.send(Inbound::Command(c));
                        }
                    })
                })
                .map_err(zerr)?;
            // Stopped and joined however `start` ends from here on.
            LinkThread { stop: link_stop, handle: Some(handle) }
        };
        let inputs = Inputs {
            tx: &tx,
            estop: &estop,
            estop_changed: &estop_changed,
            stats: &stats,
            rtt: &rtt,
            faults: &faults,
            link: link.thread(),
        };
        let subs = declare_inputs(&session, &keys, &inputs)?;
        let stats_pub =
            session.declare_publisher(keys.bridge_stats.clone()).wait().map_err(zerr)?;
        let truth_pub = session
            .declare_publisher(keys.ground_truth.clone())
            .priority(Priority::DataHigh)
            .express(true)
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(zerr)?;
        let token =
            session.liveliness().declare_token(keys.bridge_alive.clone()).wait().map_err(zerr)?;
        let timing = cfg.timing.mode;
        let (stop2, stats2, rtt2, faults2) =
            (stop.clone(), stats.clone(), rtt.clone(), faults.clone());
        let thread = std::thread::Builder::new()
            .name("bridge-physics".into())
            .spawn(move || {
                let mut lp = Loop {
                    bridge,
                    rx,
                    estop,
                    estop_changed,
                    stats: stats2,
                    rtt: rtt2,
                    buf: Vec::with_capacity(4096),
                    pubs: Pubs { state: state_pub, truth: truth_pub, stats: stats_pub },
                    faults: faults2,
                    link: link.thread().clone(),
                };
                let result = match timing {
                    TimingMode::Lockstep => lp.lockstep(&stop2),
                    TimingMode::Realtime => lp.realtime(&stop2),
                };
                drop(link);
                drop(lp);
                drop(token);
                drop(subs);
                session.close().wait().map_err(zerr)?;
                result
            })
            .map_err(zerr)?;
        Ok(BridgeNode { stop, thread: Some(thread), stats, rtt, faults })
    }

    /// Counters and round-trip figures so far, as one JSON object:
    /// `{"bridge":{"periods","overruns","rejected","stats":{BridgeStats},"rtt":{RttSummary}}}`.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({"bridge": {
            "periods": self.stats.periods.load(Ordering::Relaxed),
            "overruns": self.stats.overruns.load(Ordering::Relaxed),
            "rejected": self.stats.rejected.load(Ordering::Relaxed),
            "stats": self.stats.snapshot(&self.faults),
            "rtt": self.rtt.summary(),
        }})
    }

    /// Ends the loop, waits for the session to close, and prints
    /// [`BridgeNode::summary`] as one line on stdout.
    pub fn stop(mut self) -> Result<(), NodeError> {
        let result = self.shutdown();
        println!("{}", self.summary());
        result
    }

    fn shutdown(&mut self) -> Result<(), NodeError> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| NodeError::Zenoh("physics thread panicked".into()))?,
            None => Ok(()),
        }
    }

    /// Whether the loop has ended on its own (an error).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }
}

impl Drop for BridgeNode {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

type Subs = Vec<zenoh::pubsub::Subscriber<()>>;

/// The fault layer's releasing thread: stopped and joined when dropped.
struct LinkThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl LinkThread {
    fn thread(&self) -> &std::thread::Thread {
        self.handle.as_ref().expect("joined only on drop").thread()
    }
}

impl Drop for LinkThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// One input key: parse each sample as `T`, hand it to `accept`; a sample
/// that does not parse or that `accept` refuses is counted in `counter`
/// (and in the total of rejections).
fn subscribe<T: serde::de::DeserializeOwned>(
    session: &zenoh::Session,
    key: &str,
    stats: &Arc<NodeStats>,
    counter: fn(&NodeStats) -> &AtomicU64,
    accept: impl Fn(T) -> bool + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, NodeError> {
    let stats = stats.clone();
    session
        .declare_subscriber(key.to_owned())
        .callback(move |s| {
            let ok = serde_json::from_slice::<T>(&s.payload().to_bytes()).is_ok_and(&accept);
            if !ok {
                stats.count(counter(&stats));
            }
        })
        .wait()
        .map_err(zerr)
}

/// What the input callbacks share with the node.
struct Inputs<'a> {
    tx: &'a Sender<Inbound>,
    estop: &'a Arc<AtomicBool>,
    estop_changed: &'a Arc<AtomicBool>,
    stats: &'a Arc<NodeStats>,
    rtt: &'a Arc<RttStats>,
    faults: &'a Arc<FaultLayer>,
    /// The fault layer's releasing thread, woken when it holds something new.
    link: &'a std::thread::Thread,
}

fn declare_inputs(
    session: &zenoh::Session,
    keys: &Keys,
    i: &Inputs<'_>,
) -> Result<Subs, NodeError> {
    // Commands carry their version check in `CommandMsg::validate`, applied on submit.
    let commands = i.tx.clone();
    let rtt = i.rtt.clone();
    let (harness, disturbances) = (i.tx.clone(), i.tx.clone());
    let (estop, changed) = (i.estop.clone(), i.estop_changed.clone());
    let (faults, link) = (i.faults.clone(), i.link.clone());
    let (faults2, link2) = (i.faults.clone(), i.link.clone());
    let malformed: fn(&NodeStats) -> &AtomicU64 = |s| &s.commands_malformed;
    let control: fn(&NodeStats) -> &AtomicU64 = |s| &s.control_rejected;
    let stats = i.stats;
    Ok(vec![
        subscribe(session, &keys.command, stats, malformed, move |c: CommandMsg| {
            if faults.is_active() {
                faults.offer(Direction::Command, Message::Command(c), Instant::now());
                link.unpark();
                return true;
            }
            rtt.command_received(c.state_seq);
            commands.send(Inbound::Command(c)).is_ok()
        })?,
        subscribe(session, &keys.estop, stats, control, move |m: EstopMsg| {
            let ok = check_version(m.version).is_ok();
            if ok {
                estop.store(m.engaged, Ordering::SeqCst);
                changed.store(true, Ordering::SeqCst);
            }
            ok
        })?,
        subscribe(session, &keys.harness, stats, control, move |m: HarnessMsg| {
            m.command().is_ok_and(|c| harness.send(Inbound::Harness(c)).is_ok())
        })?,
        subscribe(session, &keys.disturbance, stats, control, move |m: DisturbanceMsg| {
            if check_version(m.version).is_err() {
                return false;
            }
            // The link's faults are the node's own, not the physics'.
            if let Disturbance::LinkFaults(f) = &m.disturbance {
                if f.validate("disturbance").is_err() {
                    return false;
                }
                faults2.set(*f);
                link2.unpark();
                return true;
            }
            disturbances.send(Inbound::Disturbance(m)).is_ok()
        })?,
    ])
}

struct Pubs {
    state: Arc<zenoh::pubsub::Publisher<'static>>,
    truth: zenoh::pubsub::Publisher<'static>,
    stats: zenoh::pubsub::Publisher<'static>,
}

struct Loop {
    bridge: Bridge,
    rx: Receiver<Inbound>,
    estop: Arc<AtomicBool>,
    estop_changed: Arc<AtomicBool>,
    stats: Arc<NodeStats>,
    rtt: Arc<RttStats>,
    buf: Vec<u8>,
    pubs: Pubs,
    faults: Arc<FaultLayer>,
    link: std::thread::Thread,
}

impl Loop {
    fn poll_estop(&mut self) {
        if self.estop_changed.swap(false, Ordering::SeqCst) {
            self.bridge.set_estop(self.estop.load(Ordering::SeqCst));
        }
    }

    /// Applies one inbound message; returns whether it was a command.
    fn apply(&mut self, m: Inbound) -> bool {
        let ok = match m {
            Inbound::Command(c) => {
                let s = &self.stats;
                return match self.bridge.submit(&c) {
                    Ok(()) => {
                        s.commands_accepted.fetch_add(1, Ordering::Relaxed);
                        true
                    }
                    Err(BridgeError::StaleCommand { .. }) => {
                        s.count(&s.commands_stale);
                        false
                    }
                    Err(_) => {
                        s.count(&s.commands_malformed);
                        false
                    }
                };
            }
            Inbound::Harness(command) => {
                self.bridge.harness(command);
                true
            }
            Inbound::Disturbance(d) => self.bridge.disturb(&d.disturbance).is_ok(),
        };
        if !ok {
            self.stats.count(&self.stats.control_rejected);
        }
        false
    }

    fn advance_and_publish(&mut self) -> Result<(), NodeError> {
        self.poll_estop();
        let sample = self.bridge.advance();
        if let Some(s) = sample {
            self.buf.clear();
            serde_json::to_writer(&mut self.buf, s).map_err(zerr)?;
            self.rtt.stamp(s.seq);
            if self.faults.is_active() {
                self.faults.offer(
                    Direction::State,
                    Message::State(self.buf.clone()),
                    Instant::now(),
                );
                self.link.unpark();
            } else {
                self.pubs.state.put(self.buf.clone()).wait().map_err(zerr)?;
            }
        }
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, self.bridge.ground_truth()).map_err(zerr)?;
        self.pubs.truth.put(self.buf.clone()).wait().map_err(zerr)?;
        let periods = self.stats.periods.fetch_add(1, Ordering::Relaxed) + 1;
        let per_second = (1.0 / self.bridge.period()).round().max(1.0) as u64;
        if periods.is_multiple_of(per_second) {
            let body = serde_json::to_vec(&self.stats.snapshot(&self.faults)).map_err(zerr)?;
            self.pubs.stats.put(body).wait().map_err(zerr)?;
        }
        Ok(())
    }

    /// One period per valid command, as fast as the client answers.
    fn lockstep(&mut self, stop: &AtomicBool) -> Result<(), NodeError> {
        while !stop.load(Ordering::SeqCst) {
            match self.rx.recv_timeout(Duration::from_millis(50)) {
                Ok(m) => {
                    if self.apply(m) {
                        self.advance_and_publish()?;
                    }
                }
                Err(RecvTimeoutError::Timeout) => self.poll_estop(),
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        Ok(())
    }

    /// Paced to the wall clock at the control period.
    fn realtime(&mut self, stop: &AtomicBool) -> Result<(), NodeError> {
        let period = Duration::from_secs_f64(self.bridge.period());
        let mut next = Instant::now();
        while !stop.load(Ordering::SeqCst) {
            while let Ok(m) = self.rx.try_recv() {
                self.apply(m);
            }
            self.advance_and_publish()?;
            next += period;
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
            } else {
                self.stats.overruns.fetch_add(1, Ordering::Relaxed);
                if now - next > 10 * period {
                    next = now; // far behind: do not try to catch up in a burst
                }
            }
        }
        Ok(())
    }
}

/// The namespace a config asks for: its own, else the robot's name.
pub fn namespace(cfg: &BridgeConfig, bridge: &Bridge) -> String {
    if cfg.network.namespace.is_empty() {
        bridge.simulator().robot().config.name.clone()
    } else {
        cfg.network.namespace.clone()
    }
}
