//! The control thread allocates nothing once it runs: not in a tick, not when
//! it applies a controller swap (both directions, impedance ⇄ damping), not in
//! safe mode or on recovery. A counting global allocator counts the calls made
//! on the loop's thread outside the hardware (the mock robot's own simulation
//! allocates and stands for the robot, not for the loop).
//!
//! This is the deterministic half of "swaps never cost a deadline": a swap on
//! the RT thread is an `activate` and two pointer moves, with no allocation,
//! free or lock. How long ticks take is measured in the benchmarks.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use common::{hume, wait_for};
use pointfoot_control::damping::{Damping, DampingParams};
use pointfoot_control::{
    ControlError, Estimate, JointCommand, JointImpedance, JointImpedanceParams, Measurement,
    Reference, WholeBodyController,
};
use pointfoot_model::config::Robot;
use pointfoot_server::rt::mock::{HEALTHY, HeldLegs, STALE};
use pointfoot_server::rt::{self, Hardware, HardwareError, Link, LoopConfig, LoopMode, Timing};

thread_local! {
    /// This thread is the control loop's (set by the hardware on its first exchange).
    static ON_RT: Cell<bool> = const { Cell::new(false) };
    /// The loop is inside the hardware's own code (the mock robot's physics).
    static IN_HARDWARE: Cell<bool> = const { Cell::new(false) };
}

static RT_ALLOCS: AtomicU64 = AtomicU64::new(0);
static RT_FREES: AtomicU64 = AtomicU64::new(0);

struct Counting;

fn counted() -> bool {
    // `try_with`: during thread teardown the slots may be gone; those calls are not the loop's.
    ON_RT.try_with(Cell::get).unwrap_or(false) && !IN_HARDWARE.try_with(Cell::get).unwrap_or(true)
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counters are atomics and the thread-locals are const-initialised, so
// counting itself never allocates or re-enters.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counted() {
            RT_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counted() {
            RT_FREES.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counted() {
            RT_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The mock robot, with its own work excluded from the count.
struct Marked(HeldLegs);

impl Marked {
    fn outside<T>(f: impl FnOnce() -> T) -> T {
        ON_RT.with(|c| c.set(true));
        IN_HARDWARE.with(|c| c.set(true));
        let out = f();
        IN_HARDWARE.with(|c| c.set(false));
        out
    }
}

impl Hardware for Marked {
    fn actuators(&self) -> usize {
        self.0.actuators()
    }
    fn timing(&self) -> Timing {
        self.0.timing()
    }
    fn exchange(
        &mut self,
        command: &JointCommand,
        m: &mut Measurement,
    ) -> Result<Link, HardwareError> {
        Self::outside(|| self.0.exchange(command, m))
    }
    fn damp(&mut self) {
        Self::outside(|| self.0.damp())
    }
}

#[test]
fn ticks_swaps_and_safe_mode_allocate_nothing_on_the_control_thread() {
    let robot = hume();
    let (legs, link, _) = HeldLegs::new(robot.clone());
    let mut handle =
        rt::spawn(robot, Box::new(Marked(legs)), Box::new(impedance()), LoopConfig::default())
            .unwrap();
    // Warm-up: the thread's start (its name, its first histogram read) is not the loop's steady state.
    wait_for(&mut handle, "0.5 s of robot time", |s| s.time >= 0.5 && s.mode == LoopMode::Active);
    let (allocs0, frees0) = (RT_ALLOCS.load(Ordering::Relaxed), RT_FREES.load(Ordering::Relaxed));
    let t0 = handle.status().time;

    for k in 0..20 {
        let next: Box<dyn WholeBodyController> = if k % 2 == 0 {
            Box::new(Damping::new(DampingParams::default()))
        } else {
            Box::new(impedance())
        };
        handle.swap_controller(next, Duration::from_secs(5)).unwrap();
    }
    // Safe mode and recovery run their own paths (damping, bumpless re-activation).
    link.store(STALE, Ordering::Release);
    wait_for(&mut handle, "safe mode", |s| matches!(s.mode, LoopMode::Safe(_)));
    link.store(HEALTHY, Ordering::Release);
    wait_for(&mut handle, "recovery", |s| s.mode == LoopMode::Active);
    let end = wait_for(&mut handle, "another 0.5 s", |s| s.time >= t0 + 1.0);

    let allocs = RT_ALLOCS.load(Ordering::Relaxed) - allocs0;
    let frees = RT_FREES.load(Ordering::Relaxed) - frees0;
    assert_eq!(end.swaps_applied, 20);
    assert!(end.tick > 1000, "{end:?}");
    assert_eq!(
        (allocs, frees),
        (0, 0),
        "allocations and frees on the control thread over {} ticks with 20 swaps and a safe-mode round trip",
        end.tick
    );

    // The instrument sees what it should: a controller that allocates in `update` is counted.
    handle.swap_controller(Box::new(Allocating(impedance())), Duration::from_secs(5)).unwrap();
    let t1 = handle.status().time;
    wait_for(&mut handle, "ticks of the allocating controller", |s| s.time >= t1 + 0.05);
    assert!(RT_ALLOCS.load(Ordering::Relaxed) - allocs0 >= 50, "the counter missed allocations");
    handle.stop();
}

fn impedance() -> JointImpedance {
    JointImpedance::new(JointImpedanceParams { rise_time: 0.3, ..Default::default() }).unwrap()
}

/// Breaks the rule on purpose: one allocation per tick.
#[derive(Debug)]
struct Allocating(JointImpedance);

impl WholeBodyController for Allocating {
    fn name(&self) -> &'static str {
        "allocating"
    }
    fn params(&self) -> serde_json::Value {
        WholeBodyController::params(&self.0)
    }
    fn configure(&mut self, robot: &Robot) -> Result<(), ControlError> {
        self.0.configure(robot)
    }
    fn activate(&mut self, estimate: &Estimate) {
        self.0.activate(estimate)
    }
    fn update(
        &mut self,
        estimate: &Estimate,
        reference: &Reference,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        std::hint::black_box(Vec::<f64>::with_capacity(4));
        self.0.update(estimate, reference, command)
    }
}

/// Recording costs the control thread no allocation: the frame is copied
/// into the ring's preallocated slot; the writer thread does the rest.
#[test]
fn recording_allocates_nothing_on_the_control_thread() {
    use pointfoot_control::ControlStack;
    use pointfoot_control::tuning::Tuning;
    use pointfoot_plugins::surface::Flat;
    use pointfoot_server::record::{RecordOptions, Recorder, RunInfo};
    use std::sync::Arc;

    let robot = hume();
    let (legs, link, _) = HeldLegs::new(robot.clone());
    let tuning = Tuning::for_robot(&robot).unwrap();
    let stack = ControlStack::new(
        robot.clone(),
        Box::new(impedance()),
        tuning.gait,
        Arc::new(Flat { z0: tuning.com_height }),
        Arc::new(Flat { z0: 0.0 }),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("pointfoot-rt-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let info = RunInfo {
        source: "serve".into(),
        robot: robot.config.name.clone(),
        joints: Vec::new(),
        surface: serde_json::Value::Null,
        terrain: serde_json::Value::Null,
        t_reversal: tuning.gait.t_reversal,
        config: serde_json::Value::Null,
    };
    let (recorder, tx) =
        Recorder::start(RecordOptions::new(dir.join("rt.mcap")), &robot, info, false).unwrap();
    let mut handle =
        rt::spawn_stack(Box::new(Marked(legs)), stack, LoopConfig::default(), Some(tx)).unwrap();
    wait_for(&mut handle, "0.5 s of robot time", |s| s.time >= 0.5 && s.mode == LoopMode::Active);
    let (allocs0, frees0) = (RT_ALLOCS.load(Ordering::Relaxed), RT_FREES.load(Ordering::Relaxed));
    let t0 = handle.status().time;
    // A safe-mode round trip: two loop-mode events on the log.
    link.store(STALE, Ordering::Release);
    wait_for(&mut handle, "safe mode", |s| matches!(s.mode, LoopMode::Safe(_)));
    link.store(HEALTHY, Ordering::Release);
    wait_for(&mut handle, "recovery", |s| s.mode == LoopMode::Active);
    // Past the half second the loop waits in safe mode on healthy samples.
    let end = wait_for(&mut handle, "another 1.6 s", |s| s.time >= t0 + 1.6);
    let allocs = RT_ALLOCS.load(Ordering::Relaxed) - allocs0;
    let frees = RT_FREES.load(Ordering::Relaxed) - frees0;
    handle.stop();
    let view = recorder.finish().unwrap();
    assert_eq!((allocs, frees), (0, 0), "allocations and frees over {} recorded ticks", end.tick);
    assert!(view.frames > 1000, "{view:?}");
    // The first activation with the takeover's two harness requests
    // (`hold_here`, `raise`), the safe-mode entry and the recovery.
    assert_eq!(view.events, 5, "{view:?}");
    assert_eq!(view.dropped, 0, "{view:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
