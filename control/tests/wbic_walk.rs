//! The `wbic` controller walking Hume on the simulated robot in lockstep
//! (SEAs, impacts, stick/slip contacts, sensor noise; ground friction 0.8,
//! the QP told 0.5): at every tick the reactions it commands are inside its
//! pyramid, and the bridge's true contact forces inside the true cone; and
//! swapped with `wbosc` at random ticks of every phase, it keeps walking
//! with no torque step beyond what a tick's own change is.

mod common;

use common::Walk;
use pointfoot_control::WholeBodyController;
use pointfoot_control::walking::GaitParams;
use pointfoot_control::wbic::qp::in_pyramid;
use pointfoot_control::wbic::{QpParams, Wbic};
use pointfoot_control::wbosc::{WboscController, WboscParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MU: f64 = 0.5;

fn wbic() -> Box<dyn WholeBodyController> {
    Box::new(Wbic::new(WboscParams::default(), QpParams { friction: MU, ..QpParams::default() }))
}

#[test]
fn every_commanded_reaction_is_inside_the_pyramid_for_30_steps() {
    let mut walk = Walk::with(GaitParams::default(), wbic());
    let weight = 23.36 * 9.81;
    let (mut ticks, mut sliding) = (0u64, 0u64);
    while walk.stack.machine().steps() < 30 {
        walk.sense();
        walk.control();
        walk.serve();
        ticks += 1;
        assert!(ticks < 60_000, "30 steps not reached ({} steps)", walk.stack.machine().steps());
        assert!(walk.stack.machine().fall().is_none(), "fell: {:?}", walk.stack.machine().fall());
        if let Some(f) = walk.stack.controller().commanded_reactions() {
            for (k, r) in f.iter().enumerate() {
                assert!(
                    in_pyramid(r, MU, 4, 0.0, 10.0 * weight, 1e-6 * weight),
                    "tick {ticks} foot {k}: {r} outside the pyramid"
                );
            }
        }
        // The simulated contact is Coulomb: inside the true cone, on its
        // edge only while sliding.
        let truth = walk.bridge.ground_truth();
        for foot in &truth.feet {
            let [fx, fy, _] = foot.force;
            let tangential = fx.hypot(fy);
            assert!(tangential <= 0.8 * foot.normal_force.max(0.0) + 1e-6, "{foot:?}");
            sliding += u64::from(foot.slipping);
        }
    }
    assert_eq!(walk.stack.controller_fallbacks(), 0, "QP fallbacks");
    assert!(sliding < ticks / 20, "feet sliding on {sliding} of {ticks} ticks");
}

#[test]
fn swaps_with_wbosc_at_random_ticks_keep_it_walking_without_a_torque_step() {
    let mut walk = Walk::with(GaitParams::default(), wbic());
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut next = 6000 + rng.random_range(0..300);
    let (mut swaps, mut ticks) = (0u32, 0u64);
    let mut phases = std::collections::BTreeSet::new();
    let mut worst_step = 0.0f64;
    let mut prev = walk.cmd.torque.clone();
    let mut worst_tick = 0.0f64;
    while walk.stack.machine().steps() < 30 {
        walk.sense();
        let swap = ticks == next;
        if swap {
            let c: Box<dyn WholeBodyController> = if swaps % 2 == 0 {
                Box::new(WboscController::new(WboscParams::default()))
            } else {
                wbic()
            };
            let mut c = c;
            c.configure(&common::hume()).unwrap();
            walk.stack.swap_controller(c).unwrap();
            swaps += 1;
            phases.insert(format!("{:?}", walk.stack.machine().phase()));
            next = ticks + rng.random_range(50..300);
        }
        walk.control();
        walk.serve();
        let step =
            walk.cmd.torque.iter().zip(&prev).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        if swap {
            worst_step = worst_step.max(step);
        } else if ticks > 6000 {
            worst_tick = worst_tick.max(step);
        }
        prev.copy_from_slice(&walk.cmd.torque);
        ticks += 1;
        assert!(ticks < 60_000, "30 steps not reached");
        assert!(walk.stack.machine().fall().is_none(), "fell after {swaps} swaps");
    }
    assert!(swaps >= 20, "only {swaps} swaps");
    assert!(phases.len() >= 3, "swaps in {phases:?} only");
    // A swap changes the torques by no more than an ordinary tick does.
    assert!(
        worst_step <= worst_tick,
        "swap step {worst_step} N·m, largest tick step {worst_tick} N·m"
    );
}
