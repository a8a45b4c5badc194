//! A lossy link on the node's side of Zenoh ([`LinkFaults`]): states on
//! their way out and commands on their way in are dropped, duplicated,
//! held back (reordered), delayed, or caught in a stall. Held messages wait
//! in a time-ordered heap that one thread (`bridge-link`) releases when
//! due. A perfect link bypasses all of it: the physics thread and the
//! command callback see one atomic load.
//!
//! The decisions are drawn from a seeded generator, so a fault pattern is
//! reproducible for the same message sequence; which message meets which
//! draw still depends on thread timing in real time.

use std::cmp::Ordering as CmpOrdering;
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pointfoot_bridge::config::{DirectionFaults, LinkFaults};
use pointfoot_bridge::wire::{CommandMsg, FaultCounts};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A message crossing the link.
#[derive(Debug, Clone)]
pub enum Message {
    /// A serialized `HardwareState`, to publish.
    State(Vec<u8>),
    /// A parsed command, to hand to the physics thread.
    Command(CommandMsg),
}

/// Which way a message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    State,
    Command,
}

#[derive(Debug)]
struct Held {
    due: Instant,
    /// Arrival order, so equal due times keep their order.
    order: u64,
    msg: Message,
}

impl PartialEq for Held {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == CmpOrdering::Equal
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<CmpOrdering> {
        Some(self.cmp(other))
    }
}
impl Ord for Held {
    /// Reversed: `BinaryHeap` is a max-heap and the earliest due must come first.
    fn cmp(&self, other: &Self) -> CmpOrdering {
        (other.due, other.order).cmp(&(self.due, self.order))
    }
}

#[derive(Debug, Default)]
struct Side {
    cfg: DirectionFaults,
    /// The end of the stall in force, if any.
    stall_until: Option<Instant>,
    /// When the newest message of this side is due: a delayed message never
    /// overtakes an earlier one unless it is reordered on purpose.
    last_due: Option<Instant>,
    counts: FaultCounts,
}

#[derive(Debug)]
struct Inner {
    state: Side,
    command: Side,
    rng: ChaCha8Rng,
    heap: BinaryHeap<Held>,
    order: u64,
}

/// The fault layer of one node.
#[derive(Debug)]
pub struct FaultLayer {
    /// False while the link is perfect: callers skip the layer.
    active: AtomicBool,
    inner: Mutex<Inner>,
}

fn ms(x: f64) -> Duration {
    Duration::from_secs_f64(x.max(0.0) * 1e-3)
}

impl FaultLayer {
    pub fn new(cfg: LinkFaults) -> FaultLayer {
        let layer = FaultLayer {
            active: AtomicBool::new(false),
            inner: Mutex::new(Inner {
                state: Side::default(),
                command: Side::default(),
                rng: ChaCha8Rng::seed_from_u64(cfg.seed),
                heap: BinaryHeap::new(),
                order: 0,
            }),
        };
        layer.set(cfg);
        layer
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Puts `cfg` in force (reseeding the draws); messages already held
    /// stay held. Counts go on.
    pub fn set(&self, cfg: LinkFaults) {
        let mut g = self.lock();
        g.state.cfg = cfg.state;
        g.command.cfg = cfg.command;
        g.rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        self.active.store(!cfg.is_perfect(), Ordering::Release);
    }

    /// Whether messages must go through [`FaultLayer::offer`].
    pub fn is_active(&self) -> bool {
        self.active.load(Ordering::Acquire)
    }

    /// Decides what happens to `msg`, sent (or received) at `now`: it is
    /// dropped, or held once or twice until due. Returns when the earliest
    /// held message is due, for the releasing thread.
    pub fn offer(&self, dir: Direction, msg: Message, now: Instant) -> Option<Instant> {
        let mut g = self.lock();
        let Inner { state, command, rng, heap, order } = &mut *g;
        let side = match dir {
            Direction::State => state,
            Direction::Command => command,
        };
        let c = side.cfg;
        if c.drop > 0.0 && rng.random::<f64>() < c.drop {
            side.counts.dropped += 1;
            return heap.peek().map(|h| h.due);
        }
        if c.spike_probability > 0.0 && rng.random::<f64>() < c.spike_probability {
            let end = now + ms(c.spike_ms);
            if side.stall_until.is_none_or(|s| s < end) {
                side.stall_until = Some(end);
            }
            side.counts.spikes += 1;
        }
        let mut due = now + ms(c.delay_ms);
        if let Some(s) = side.stall_until {
            if s > now {
                due = due.max(s);
            } else {
                side.stall_until = None;
            }
        }
        // FIFO within a side, unless reordered on purpose below.
        if let Some(last) = side.last_due {
            due = due.max(last);
        }
        side.last_due = Some(due);
        if due > now {
            side.counts.delayed += 1;
        }
        if c.reorder > 0.0 && rng.random::<f64>() < c.reorder {
            // Held beyond the FIFO order; `last_due` stays, so later ones overtake it.
            due += ms(c.reorder_ms);
            side.counts.reordered += 1;
        }
        if c.duplicate > 0.0 && rng.random::<f64>() < c.duplicate {
            side.counts.duplicated += 1;
            *order += 1;
            heap.push(Held { due, order: *order, msg: msg.clone() });
        }
        *order += 1;
        heap.push(Held { due, order: *order, msg });
        heap.peek().map(|h| h.due)
    }

    /// Takes every message due at `now`, in due order, into `out`; returns
    /// when the next one is due.
    pub fn take_due(&self, now: Instant, out: &mut Vec<Message>) -> Option<Instant> {
        let mut g = self.lock();
        while g.heap.peek().is_some_and(|h| h.due <= now) {
            if let Some(h) = g.heap.pop() {
                out.push(h.msg);
            }
        }
        g.heap.peek().map(|h| h.due)
    }

    /// What the faults did so far: (states, commands).
    pub fn counts(&self) -> (FaultCounts, FaultCounts) {
        let g = self.lock();
        (g.state.counts, g.command.counts)
    }
}

/// Runs the releasing loop until `stop`: hands each due message to `deliver`.
pub fn release_loop(layer: &Arc<FaultLayer>, stop: &AtomicBool, mut deliver: impl FnMut(Message)) {
    let mut due = Vec::with_capacity(64);
    while !stop.load(Ordering::Acquire) {
        let now = Instant::now();
        let next = layer.take_due(now, &mut due);
        for m in due.drain(..) {
            deliver(m);
        }
        let wait = next.map_or(Duration::from_millis(20), |n| n.saturating_duration_since(now));
        std::thread::park_timeout(wait.min(Duration::from_millis(20)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64) -> Message {
        Message::Command(CommandMsg { version: 1, seq, state_seq: 0, joints: vec![] })
    }

    fn seq(m: &Message) -> u64 {
        match m {
            Message::Command(c) => c.seq,
            Message::State(_) => 0,
        }
    }

    fn faults(command: DirectionFaults) -> LinkFaults {
        LinkFaults { command, seed: 7, ..LinkFaults::default() }
    }

    /// Offers `n` commands 1 ms apart and releases everything: (delivered
    /// seqs in delivery order, their due times after the offer, in ms).
    fn run(layer: &FaultLayer, n: u64) -> (Vec<u64>, Vec<f64>) {
        let t0 = Instant::now();
        let mut sent = std::collections::HashMap::new();
        for k in 1..=n {
            let now = t0 + Duration::from_millis(k);
            sent.insert(k, now);
            layer.offer(Direction::Command, cmd(k), now);
        }
        // Release in 0.1 ms steps, noting when each message came out.
        let mut out = Vec::new();
        let (mut seqs, mut delays) = (Vec::new(), Vec::new());
        let mut t = t0;
        while t < t0 + Duration::from_millis(n + 2000) {
            layer.take_due(t, &mut out);
            for m in out.drain(..) {
                let s = seq(&m);
                seqs.push(s);
                delays.push((t - sent[&s]).as_secs_f64() * 1e3);
            }
            t += Duration::from_micros(100);
        }
        (seqs, delays)
    }

    #[test]
    fn a_perfect_link_is_bypassed_and_a_faulty_one_is_not() {
        let layer = FaultLayer::new(LinkFaults::default());
        assert!(!layer.is_active());
        layer.set(faults(DirectionFaults { drop: 0.01, ..Default::default() }));
        assert!(layer.is_active());
        layer.set(LinkFaults::default());
        assert!(!layer.is_active());
    }

    /// 20 000 messages at 5 % loss: the loss rate is within 4.5 standard
    /// deviations of 5 % (binomial), and nothing else happens to them.
    #[test]
    fn drops_are_at_their_rate_and_the_rest_arrive_in_order_at_once() {
        let layer = FaultLayer::new(faults(DirectionFaults { drop: 0.05, ..Default::default() }));
        let n = 20_000;
        let (seqs, delays) = run(&layer, n);
        let lost = n - seqs.len() as u64;
        let sd = (n as f64 * 0.05 * 0.95).sqrt();
        assert!((lost as f64 - 1000.0).abs() < 4.5 * sd, "{lost} lost of {n}");
        assert!(seqs.windows(2).all(|w| w[0] < w[1]), "order kept");
        assert!(delays.iter().all(|&d| d < 0.11), "released within one step");
        let (_, c) = layer.counts();
        assert_eq!((c.dropped, c.duplicated, c.reordered, c.delayed), (lost, 0, 0, 0));
    }

    /// A fixed delay shifts every message by it; a stall holds the ones in
    /// it until it ends, in order.
    #[test]
    fn delays_and_stalls_hold_messages_in_order() {
        let f = DirectionFaults {
            delay_ms: 0.5,
            spike_probability: 0.01,
            spike_ms: 2.0,
            ..Default::default()
        };
        let layer = FaultLayer::new(faults(f));
        let (seqs, delays) = run(&layer, 5000);
        assert_eq!(seqs.len(), 5000);
        assert!(seqs.windows(2).all(|w| w[0] < w[1]), "FIFO under stalls");
        // 0.5 ms at least (released on the 0.1 ms grid), at most a stall plus the delay.
        assert!(delays.iter().all(|&d| (0.5 - 1e-9..=2.0 + 0.5 + 0.1 + 1e-9).contains(&d)));
        let (_, c) = layer.counts();
        let held_long = delays.iter().filter(|&&d| d > 0.65).count() as u64;
        assert!(c.spikes > 20 && c.spikes < 90, "{} spikes", c.spikes);
        // A stall of 2 ms at 1 ms spacing catches its own message and one or two more.
        assert!(held_long >= c.spikes && held_long <= 3 * c.spikes, "{held_long} vs {}", c.spikes);
        assert_eq!(c.delayed, 5000);
    }

    /// Duplicates arrive twice, and reordered messages are overtaken.
    #[test]
    fn duplicates_arrive_twice_and_reordered_ones_are_overtaken() {
        let f = DirectionFaults {
            duplicate: 0.05,
            reorder: 0.05,
            reorder_ms: 1.5,
            ..Default::default()
        };
        let layer = FaultLayer::new(faults(f));
        let (seqs, _) = run(&layer, 10_000);
        let (_, c) = layer.counts();
        assert_eq!(seqs.len() as u64, 10_000 + c.duplicated);
        let repeats = seqs.windows(2).filter(|w| w[0] == w[1]).count() as u64;
        let inversions = seqs.windows(2).filter(|w| w[1] < w[0]).count() as u64;
        assert!(c.duplicated > 400 && c.duplicated < 600, "{}", c.duplicated);
        assert!(c.reordered > 400 && c.reordered < 600, "{}", c.reordered);
        // A duplicate of a message not reordered arrives back to back with it.
        assert!(repeats > 0 && repeats <= c.duplicated, "{repeats}");
        // Every reordered message is overtaken (1.5 ms hold, 1 ms spacing), so
        // it shows as one inversion, unless the next one was reordered too.
        assert!(inversions <= c.reordered && inversions * 10 >= c.reordered * 8, "{inversions}");
    }

    #[test]
    fn the_same_seed_gives_the_same_faults() {
        let f = DirectionFaults {
            drop: 0.1,
            duplicate: 0.1,
            reorder: 0.1,
            reorder_ms: 1.5,
            ..Default::default()
        };
        let a = run(&FaultLayer::new(faults(f)), 2000).0;
        let b = run(&FaultLayer::new(faults(f)), 2000).0;
        assert_eq!(a, b);
    }
}
