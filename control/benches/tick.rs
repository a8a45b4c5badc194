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
use std::sync::Arc;

use divan::Bencher;
use pointfoot_bridge::wire::{self, CommandMsg, HarnessAction, HarnessCommand};
use pointfoot_bridge::{Bridge, BridgeConfig};
use pointfoot_control::walking::{GaitParams, HarnessRequest, ModeCommand, Phase};
use pointfoot_control::wbosc::{WboscController, WboscParams};
use pointfoot_control::{ControlStack, GainSchedule, JointCommand, Measurement};
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::surface::Flat;
use pointfoot_plugins::{HeightSurface, PLANNERS};

fn main() {
    divan::main();
}

fn robot() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

/// A stack walking on the bridge, stopped in `phase` after `steps` steps.
fn frozen_in(phase: Phase, steps: u64) -> (ControlStack, Measurement) {
    let robot = robot();
    let mut bridge = Bridge::new(robot.clone(), &BridgeConfig::default()).unwrap();
    let surface: Arc<dyn HeightSurface> = Arc::new(Flat { z0: 0.85 });
    let terrain: Arc<dyn HeightSurface> = Arc::new(Flat { z0: 0.0 });
    let controller = Box::new(WboscController::new(WboscParams::default()));
    let mut stack = ControlStack::new(
        robot.clone(),
        controller,
        GaitParams::default(),
        surface.clone(),
        terrain.clone(),
    )
    .unwrap();
    let planner = PLANNERS.build(&PluginSpec::new("newton")).unwrap();
    let n = robot.config.actuators.len();
    let (mut m, mut cmd) = (Measurement::zeros(n), JointCommand::zeros(n));
    let mut msg = CommandMsg {
        version: wire::WIRE_VERSION,
        seq: 0,
        state_seq: 0,
        joints: vec![Default::default(); n],
    };
    for tick in 1..200_000u64 {
        msg.seq = tick;
        for k in 0..n {
            msg.joints[k].tau = cmd.torque[k];
            msg.joints[k].schedule = match cmd.schedule[k / 3] {
                GainSchedule::Stance => wire::GainSchedule::Stance,
                GainSchedule::Swing => wire::GainSchedule::Swing,
            };
        }
        bridge.submit(&msg).unwrap();
        let s = bridge.advance().unwrap().clone();
        m.time = s.t;
        m.joint_position.copy_from_slice(&s.joint_position);
        m.joint_velocity.copy_from_slice(&s.joint_velocity);
        m.imu_orientation = s.imu.orientation;
        m.imu_angular_velocity = s.imu.angular_velocity;
        m.foot_contact = s.contact;
        if tick == 2000 {
            stack.command(ModeCommand::Start).unwrap();
        }
        let machine = stack.machine();
        if machine.steps() >= steps && machine.phase() == phase {
            return (stack, m);
        }
        stack.tick(&m, &mut cmd).unwrap();
        let machine = stack.machine_mut();
        while let Some(h) = machine.take_harness_request() {
            let a = match h {
                HarnessRequest::Lower => HarnessAction::Lower,
                HarnessRequest::Freeze => HarnessAction::Freeze,
                HarnessRequest::Release => HarnessAction::Release,
                HarnessRequest::HoldHere => HarnessAction::HoldHere,
                HarnessRequest::Raise => HarnessAction::Raise,
            };
            bridge.harness(HarnessCommand::Action(a));
        }
        if let Some(mut t) = machine.take_plan_request() {
            t.request.goal = Some([0.0, 0.0]);
            let plan = planner.plan(&t.request, surface.as_ref(), terrain.as_ref()).unwrap();
            machine.deliver_plan(t.id, plan, false);
        }
        while machine.take_event().is_some() {}
    }
    panic!("the walk never reached {phase:?}");
}

fn bench_tick(bencher: Bencher, phase: Phase) {
    let (mut stack, m) = frozen_in(phase, 5);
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
