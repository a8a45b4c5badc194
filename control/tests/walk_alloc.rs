//! The control tick allocates nothing while the robot walks: a counting
//! global allocator counts the calls made inside the loop's part of each tick
//! (estimator, state machine, WBOSC or the QP controller, its queues), from the start-up through
//! the hand-over, the release and tens of steps, in every phase and blend.
//! The simulated robot and the planner are outside the count: they stand for
//! the hardware and for the planning worker, which runs off the loop's thread.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicU64, Ordering};

use common::Walk;
use pointfoot_control::walking::GaitParams;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

static ALLOCS: AtomicU64 = AtomicU64::new(0);

struct Counting;

fn counted() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counter is an atomic and the thread-local is const-initialised, so
// counting never allocates or re-enters.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counted() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed through.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn counting<T>(f: impl FnOnce() -> T) -> T {
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    out
}

/// Walks `STEPS` steps counting the loop's allocations; returns the walk and
/// the phases it went through.
fn walk_counting(mut walk: Walk) -> (Walk, BTreeSet<String>, u64) {
    const STEPS: u64 = 30;
    let mut phases = BTreeSet::new();
    let mut ticks = 0u64;
    for _ in 0..60_000 {
        walk.sense();
        if walk.stack.machine().steps() >= STEPS {
            break;
        }
        counting(|| walk.control());
        phases.insert(format!("{:?}", walk.stack.machine().phase()));
        walk.serve();
        ticks += 1;
    }
    assert!(walk.stack.machine().steps() >= STEPS, "walked {} steps", walk.stack.machine().steps());
    (walk, phases, ticks)
}

#[test]
fn walking_ticks_allocate_nothing_in_any_phase() {
    let (_, phases, ticks) = walk_counting(Walk::new());
    for phase in ["DualSupport", "SupportToLift", "Lift", "Land", "LandToSupport"] {
        assert!(phases.contains(phase), "never in {phase}: {phases:?}");
    }
    assert_eq!(
        ALLOCS.load(Ordering::Relaxed),
        0,
        "allocations or frees in {ticks} ticks of the loop's part ({phases:?})"
    );

    // Retiming (`step_time_scale`) runs its LIPM candidates in the loop: with
    // the lateral reach cut to 0.38 m and no threshold, plans are retimed.
    // The windowed re-plan test (`replan_window`) reads its ring every tick.
    let gait = GaitParams {
        replan_window: 0.05,
        step_time_scale: [0.7, 1.3],
        retime_threshold: 0.0,
        step_y: [0.1, 0.38],
        ..GaitParams::default()
    };
    let (walk, _, ticks) = walk_counting(Walk::with_gait(gait));
    assert!(walk.stack.machine().retimed_plans() > 0, "no plan was retimed");
    assert_eq!(ALLOCS.load(Ordering::Relaxed), 0, "allocations in {ticks} retimed ticks");

    // The QP controller on its default solver (the dense active set).
    use pointfoot_control::wbic::{QpParams, Wbic, qp::QpSolver};
    use pointfoot_control::wbosc::WboscParams;
    let qp = Wbic::new(WboscParams::default(), QpParams::default());
    let (walk, _, ticks) = walk_counting(Walk::with(GaitParams::default(), Box::new(qp)));
    assert_eq!(walk.stack.controller_fallbacks(), 0);
    assert_eq!(ALLOCS.load(Ordering::Relaxed), 0, "allocations in {ticks} ticks of wbic");

    // On Clarabel its own data are preallocated, but Clarabel 0.11's `solve`
    // re-creates the sub-timer maps of its internal timers on every call (an
    // allocation and a free or two per solve; no setting turns the timers
    // off): why the real-time default is the active set. Bounded here so
    // that any further allocation fails the test.
    let params = QpParams { solver: QpSolver::Clarabel, ..QpParams::default() };
    let qp = Wbic::new(WboscParams::default(), params);
    let (walk, _, ticks) = walk_counting(Walk::with(GaitParams::default(), Box::new(qp)));
    let n = ALLOCS.swap(0, Ordering::Relaxed);
    assert_eq!(walk.stack.controller_fallbacks(), 0);
    assert!(n <= 2 * ticks, "{n} allocations and frees in {ticks} ticks of wbic on Clarabel");

    // The instrument sees what it should.
    counting(|| drop(std::hint::black_box(Vec::<f64>::with_capacity(4))));
    assert_eq!(ALLOCS.load(Ordering::Relaxed), 2, "the counter missed an allocation and its free");
}
