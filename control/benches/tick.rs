//! The whole control tick (estimator → state machine → WBOSC) in each kind
//! of phase, beside the dynamics part of it, in one run.
//!
//! `cargo bench -p pointfoot-control --bench tick`. Each fixture drives a
//! real stack against the simulated bridge (lockstep, sensor noise on) until
//! the phase it measures, then times `ControlStack::tick` on that frozen
//! measurement: robot time does not move, so the phase holds and every call
//! does a full tick's work (the state machine's reference, one or two WBOSC
//! projections, the estimator's kinematics).

use std::hint::black_box;

use divan::Bencher;
use pointfoot_control::walking::{GaitParams, Phase};
use pointfoot_control::wbic::qp::QpSolver;
use pointfoot_control::wbic::{QpParams, Wbic};
use pointfoot_control::wbosc::WboscParams;
use pointfoot_control::{ControlStack, JointCommand, Measurement};
use pointfoot_model::{Data, dynamics as d};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    divan::main();
}

/// A stack walking on the bridge, stopped in `phase` after `steps` steps.
fn frozen_in(phase: Phase, steps: u64) -> (ControlStack, Measurement) {
    frozen_with(common::Walk::new(), phase, steps)
}

/// [`frozen_in`] with the QP controller on `solver`.
fn frozen_wbic(solver: QpSolver, phase: Phase) -> (ControlStack, Measurement) {
    let params = QpParams { solver, ..QpParams::default() };
    let c = Box::new(Wbic::new(WboscParams::default(), params));
    frozen_with(common::Walk::with(GaitParams::default(), c), phase, 5)
}

fn frozen_with(mut walk: common::Walk, phase: Phase, steps: u64) -> (ControlStack, Measurement) {
    walk.until(200_000, |w| {
        let machine = w.stack.machine();
        machine.steps() >= steps && machine.phase() == phase
    });
    (walk.stack, walk.m)
}

fn bench_tick(bencher: Bencher, phase: Phase) {
    bench_stack(bencher, frozen_in(phase, 5));
}

fn bench_stack(bencher: Bencher, (mut stack, m): (ControlStack, Measurement)) {
    let mut cmd = JointCommand::zeros(6);
    bencher.bench_local(|| {
        stack.tick(black_box(&m), &mut cmd).unwrap();
        black_box(&cmd);
    });
}

/// Single support (tasks: CoM z, pitch, roll, swing foot), one projection.
#[divan::bench]
fn tick_single_support(bencher: Bencher) {
    bench_tick(bencher, Phase::Land);
}

/// Dual support (tasks: CoM z, yaw, pitch, roll, internal force).
#[divan::bench]
fn tick_dual_support(bencher: Bencher) {
    bench_tick(bencher, Phase::DualSupport);
}

/// A force blend (support-to-lift): the dual-support solution for the
/// lifting foot's reaction, then single support carrying it: two projections.
#[divan::bench]
fn tick_force_blend(bencher: Bencher) {
    bench_tick(bencher, Phase::SupportToLift);
}

/// The QP controller's tick (WBOSC's solve, then the contact-force QP) in
/// each kind of phase, on the dense active set and on Clarabel.
#[divan::bench(args = ["Land", "DualSupport", "SupportToLift"])]
fn wbic_active_set(bencher: Bencher, phase: &str) {
    bench_stack(bencher, frozen_wbic(QpSolver::ActiveSet, phase_named(phase)));
}

#[divan::bench(args = ["Land", "DualSupport", "SupportToLift"])]
fn wbic_clarabel(bencher: Bencher, phase: &str) {
    bench_stack(bencher, frozen_wbic(QpSolver::Clarabel, phase_named(phase)));
}

fn phase_named(name: &str) -> Phase {
    match name {
        "Land" => Phase::Land,
        "DualSupport" => Phase::DualSupport,
        _ => Phase::SupportToLift,
    }
}

/// The dynamics part of a tick on the same state: the fused pass (mass
/// matrix, b + g, Jacobians, CoM) and M⁻¹ from it.
#[divan::bench]
fn dynamics_part(bencher: Bencher) {
    let (stack, _) = frozen_in(Phase::Land, 5);
    let robot = stack.estimator().robot().clone();
    let e = stack.estimate().clone();
    let mut data = Data::new(&robot.model);
    bencher.bench_local(|| {
        d::compute_all_terms(&robot.model, &mut data, e.q.as_slice(), e.v.as_slice());
        black_box(d::minv_from_mass_matrix(&robot.model, &mut data));
    });
}
