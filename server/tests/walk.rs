//! The whole robot walking in lockstep (`pointfoot_server::walk`): the
//! default bridge (SEAs, impacts, stick/slip contacts, sensor noise),
//! CI-sized. The long runs are in docs/walking.md.

use std::path::Path;

use pointfoot_server::walk::{self, Scenario};

fn scenario(text: &str) -> walk::Resolved {
    let s: Scenario = toml::from_str(text).unwrap();
    s.resolve(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// 200 steps holding the start position: no fall, the CoM on its surface
/// (RMS within 1 cm), the goal held, every plan from the planner, the
/// estimator's CoM relative to the stance foot within 1 cm.
#[test]
fn two_hundred_steps_with_seas_and_sensor_noise() {
    let r = walk::run(&scenario("steps = 200\nseed = 3\n[goal]\npoint = [0.0, 0.0]\n")).unwrap();
    let s = &r.summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert_eq!(s.steps, 200);
    assert!(s.com_height_error_rms < 0.01, "CoM height error {} m RMS", s.com_height_error_rms);
    assert!(s.distance_to_goal_estimate.unwrap() < 0.15, "{:?}", s.distance_to_goal_estimate);
    // The truth's distance adds the odometry drift of about a minute and a half.
    assert!(s.distance_to_goal.unwrap() < 0.3, "{:?}", s.distance_to_goal);
    assert!(s.goal.as_ref().unwrap().held_steps >= 100, "{:?}", s.goal);
    assert_eq!(s.planner_fallbacks, 0);
    assert_eq!(s.deviation_replans, 0, "the plan's prediction held on an undisturbed walk");
    assert!(s.estimator_error.com_relative_rms < 0.01, "{:?}", s.estimator_error);
    // Leg odometry alone: 0.015 m/s; the accelerometer-fused estimate 0.003-0.005.
    assert!(s.estimator_error.com_velocity_rms < 0.01, "{:?}", s.estimator_error);
    assert_eq!(s.slipped_stances, 0, "the slip detector fired on dry ground");
    assert!(s.step_width.min > 0.09, "feet overlapped: {:?}", s.step_width);
    assert!(!s.caught);
}

/// Ground of friction 0.35 (Hume's default is 0.8), both controllers, 100
/// steps in place: the start-up stops lowering on the foot loads the joint
/// torques tell (at Hume's 20 N foot switch alone the held legs slid 19 cm
/// apart first), and the walk slides less than 1 cm per step; the QP
/// controller, told 0.3, never falls back.
#[test]
fn both_controllers_walk_100_steps_on_friction_0_35() {
    let base =
        "steps = 100\nseed = 2\n[goal]\npoint = [0.0, 0.0]\n[bridge.terrain]\nfriction = 0.35\n";
    for controller in ["[controller]\nkind = \"wbic\"\nparams = { friction = 0.3 }\n", ""] {
        let r = walk::run(&scenario(&format!("{base}{controller}"))).unwrap();
        let s = &r.summary;
        assert!(!s.fell, "{controller}: fell at {:?}: {:?}", s.fall_time, s.fall_reason);
        assert_eq!(s.steps, 100);
        assert!(s.slip.per_step < 0.01, "{controller}: slip {:?}", s.slip);
        assert_eq!(s.controller_fallbacks, 0);
    }
}

/// docs/walking/low-friction.toml (μ 0.35, a 0.2 patch on the goal's
/// circle), seed 1, at a 0.25 m walk width: the QP controller walks all
/// 500 steps sliding less than 1 cm per step (issue 12's figure; 10 of 10
/// seeds in docs/walking.md), and no stance slips; at the default 0.3 m the
/// estimator's slip detector sees the patch within 45 steps. On leg
/// odometry's velocity alone every seed fell on the patch.
#[test]
fn the_qp_controller_walks_the_slippery_floor_at_a_narrower_width() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/walking/low-friction.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let narrow = format!("{text}\n[gait]\nwidth_target = 0.25\n");
    let s = walk::run(&scenario(&narrow)).unwrap().summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert_eq!(s.steps, 500);
    assert!(s.slip.per_step < 0.01, "{:?}", s.slip);
    assert_eq!(s.slipped_stances, 0, "{s:?}");
    assert_eq!(s.controller_fallbacks, 0);
    let wide = walk::run(&scenario(&text.replace("steps = 500", "steps = 45"))).unwrap().summary;
    assert!(wide.slipped_stances > 0, "{wide:?}");
}

/// `slip_width`: on the same floor, 60 steps, the stances the detector flags
/// narrow the walk (mean width 0.295 m without, 0.263 with 0.2 m).
#[test]
fn a_slipping_stance_narrows_the_walk_with_slip_width() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/walking/low-friction.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace("steps = 500", "steps = 60");
    let run = |slip_width: f64| {
        let s = walk::run(&scenario(&format!("{text}\n[gait]\nslip_width = {slip_width}\n")))
            .unwrap()
            .summary;
        assert!(!s.fell && s.slipped_stances > 0, "{s:?}");
        s.step_width.mean
    };
    let (off, on) = (run(0.0), run(0.2));
    assert!(off - on > 0.02, "mean width {off} m without slip_width, {on} m with 0.2");
}

/// Torque-source actuators: a fixed outward footstep bias gives these a
/// walk width near the reach limit (the width a bias gives depends on the
/// step timing, and these step on time where the SEAs land late); steered
/// to the width target, the same defaults walk at 0.3 m. Seed 9 fell after
/// 48 steps with the fixed bias.
#[test]
fn torque_sources_walk_at_the_steered_width() {
    let ideal = "seed = 9\n[goal]\npoint = [0.0, 0.0]\n[bridge.actuators]\nideal = true\n";
    let r = walk::run(&scenario(&format!("steps = 300\n{ideal}"))).unwrap();
    let s = &r.summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert!((s.step_width.mean - 0.3).abs() < 0.03, "{:?}", s.step_width);
    let fixed = walk::run(&scenario(&format!("steps = 40\n{ideal}[gait]\nwidth_target = 0.0\n")))
        .unwrap()
        .summary;
    assert!(fixed.step_width.mean > 0.4, "fixed bias: {:?}", fixed.step_width);
}

/// 30 steps in place, pushed for 0.1 s half-way through the lift of step
/// 10 (right foot in stance) with `force`, the re-plan on deviation at
/// `deviation` m/s.
fn mid_lift_push(force: [f64; 3], deviation: f64) -> walk::Summary {
    let [fx, fy, fz] = force;
    let text = format!(
        "steps = 30\nseed = 1\n[goal]\npoint = [0.0, 0.0]\n[gait]\nreplan_deviation = {deviation}\n[[push]]\nphase = \"lift\"\nstep = 10\nat = 0.5\nforce = [{fx}, {fy}, {fz}]\nduration = 0.1\n"
    );
    walk::run(&scenario(&text)).unwrap().summary
}

/// A 5.5 N·s shove forward (0.24 m/s) early in the landing of step 10,
/// seed 1: a point of the push sweep (docs/walking.md) where the step the
/// reversal needs is beyond `step_x` at the nominal timing. With
/// `step_time_scale` the re-plan runs the rest of the swing faster, the
/// foot lands sooner and nearer, and the robot walks on; on the nominal
/// timing it falls.
#[test]
fn a_retimed_swing_catches_a_push_the_nominal_timing_cannot() {
    let run = |scale: [f64; 2]| {
        let text = format!(
            "steps = 30\nseed = 1\n[goal]\npoint = [0.0, 0.0]\n[gait]\nstep_time_scale = {scale:?}\n[[push]]\nphase = \"land\"\nstep = 10\nat = 0.1639\nforce = [55.0, 0.0, 0.0]\nduration = 0.1\n"
        );
        walk::run(&scenario(&text)).unwrap().summary
    };
    let s = run([0.7, 1.3]);
    assert!(!s.fell && s.pushes[0].survived, "{s:?}");
    assert!(s.retimed_plans >= 1, "{s:?}");
    let s = run([1.0, 1.0]);
    assert!(s.fell && !s.pushes[0].survived, "{s:?}");
    assert_eq!(s.retimed_plans, 0);
}

/// Pushes in the middle of a lift (0.1 s on the base): a 2 N·s shove
/// sideways is caught by the next steps; a 12 N·s one towards the stance
/// foot's side (where the next footstep would have to cross over) is not,
/// and the record says so.
#[test]
fn a_push_is_applied_once_and_reported_with_its_outcome() {
    let s = mid_lift_push([0.0, 20.0, 0.0], 0.2);
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert_eq!(s.pushes.len(), 1);
    let p = &s.pushes[0];
    assert_eq!((p.step, p.survived), (10, true));
    assert!((p.impulse[1] - 2.0).abs() < 1e-12, "{p:?}");
    let s = mid_lift_push([0.0, -120.0, 0.0], 0.2);
    assert_eq!(s.pushes[0].stance, pointfoot_plugins::Side::Right);
    assert!(s.fell && s.caught, "{s:?}");
    assert!(!s.pushes[0].survived && s.fall_time.unwrap() > s.pushes[0].time, "{s:?}");
}

/// An 8 N·s shove forward in the middle of a lift, after the plan: the
/// CoM leaves the plan's prediction, the state machine re-plans once and
/// the robot steps out of it; planning once, as the paper does, it falls.
#[test]
fn a_push_after_the_plan_is_caught_by_a_re_plan() {
    let s = mid_lift_push([80.0, 0.0, 0.0], 0.2);
    assert!(!s.fell && s.pushes[0].survived, "{s:?}");
    assert_eq!(s.deviation_replans, 1);
    let s = mid_lift_push([80.0, 0.0, 0.0], 0.0);
    assert!(s.fell && !s.pushes[0].survived, "{s:?}");
    assert_eq!(s.deviation_replans, 0);
}

/// A 4.5 N·s shove towards the swing foot's side (0.19 m/s) early in the
/// landing of step 10, seed 9. With the defaults the robot falls; over a
/// 0.05 s `replan_window` the deviation stands out of the PIP's own error
/// early enough, one re-plan moves the foot and the robot walks on.
#[test]
fn a_windowed_deviation_sees_a_push_the_plans_prediction_hides() {
    let run = |gait: &str| {
        let text = format!(
            "steps = 30\nseed = 9\n[goal]\npoint = [0.0, 0.0]\n[gait]\n{gait}\n[[push]]\nphase = \"land\"\nstep = 10\nat = 0.324\nforce = [0.0, 45.0, 0.0]\nduration = 0.1\n"
        );
        walk::run(&scenario(&text)).unwrap().summary
    };
    let s = run("replan_window = 0.05\nreplan_deviation = 0.08\nreplan_until = 0.045");
    assert!(!s.fell && s.pushes[0].survived, "{s:?}");
    assert_eq!(s.deviation_replans, 1, "{s:?}");
    let s = run("");
    assert!(s.fell && !s.pushes[0].survived, "{s:?}");
}

/// docs/walking/push-recovery.toml, seed 2: pushes at the targets
/// (6 N·s forwards, 3.5 towards the swing foot, 5 towards the stance foot)
/// with the option set of the push sweep: all three taken, by re-plans on
/// the windowed deviation. The same walk with the defaults falls before
/// the third.
#[test]
fn the_push_recovery_set_takes_the_pushes_the_defaults_fall_to() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/walking/push-recovery.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let s = walk::run(&scenario(&text)).unwrap().summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert_eq!(s.pushes.len(), 3);
    assert!(s.pushes.iter().all(|p| p.survived), "{:?}", s.pushes);
    assert!(s.deviation_replans > 0);
    let defaults = text
        .replace("replan_window = 0.05", "replan_window = 0.0")
        .replace("replan_deviation = 0.08", "replan_deviation = 0.2")
        .replace("step_time_scale = [0.7, 1.3]", "step_time_scale = [1.0, 1.0]");
    assert_ne!(defaults, text);
    let s = walk::run(&scenario(&defaults)).unwrap().summary;
    assert!(s.fell, "{s:?}");
    assert!(s.pushes.len() < 3, "{:?}", s.pushes);
}

/// Every scenario shipped in docs/walking/ resolves (robot, bridge, gait,
/// goal, pushes).
#[test]
fn every_shipped_scenario_resolves() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/walking");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let (s, base) = Scenario::from_file(&path).unwrap();
            s.resolve(&base).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 4, "{n} scenarios in {}", dir.display());
}

/// A lockstep run repeats bit for bit from its seed: the plan replies are
/// applied at a fixed robot time, not when a thread happens to answer.
#[test]
fn a_run_repeats_bit_for_bit() {
    let text = "steps = 30\nseed = 7\n[goal]\npoint = [0.3, 0.0]\n";
    let (a, b) = (walk::run(&scenario(text)).unwrap(), walk::run(&scenario(text)).unwrap());
    assert_eq!(a.trace.steps.len(), 30);
    for (x, y) in a.trace.steps.iter().zip(&b.trace.steps) {
        assert_eq!(x.landed, y.landed, "step {}", x.step);
        assert_eq!(x.switch_truth, y.switch_truth, "step {}", x.step);
    }
    assert_eq!(a.trace.path, b.trace.path);
    // Another seed is another run.
    let c = walk::run(&scenario("steps = 30\nseed = 8\n[goal]\npoint = [0.3, 0.0]\n")).unwrap();
    assert_ne!(a.trace.steps[29].landed, c.trace.steps[29].landed);
}

/// With t′ well below half a step the steps grow until the robot falls
/// (paper §III.1): the fall is detected with its time and reason, and the
/// rope harness catches the robot.
#[test]
fn a_fall_is_detected_and_the_rope_catches_the_robot() {
    let r =
        walk::run(&scenario("steps = 100\nseed = 1\n[gait]\nt_reversal = [0.1, 0.25]\n")).unwrap();
    let s = &r.summary;
    assert!(s.fell, "{s:?}");
    assert!(s.steps < 100, "{s:?}");
    let reason = s.fall_reason.as_deref().unwrap();
    assert!(["tilt", "height", "lean"].contains(&reason), "{reason}");
    assert!(s.fall_time.unwrap() > 2.0);
    assert!(s.caught, "the rope did not hold the robot: {s:?}");
}

/// Goals drive the walk and change while it walks: the robot first holds its
/// start, then a point 0.8 m ahead and 0.3 m to the side is set 5 s in. It is
/// reached (estimator's frame, within 0.15 m) and held to the end.
#[test]
fn a_goal_set_while_walking_is_reached_and_held() {
    let r = walk::run(&scenario(
        "steps = 60\nseed = 5\n[goal]\npoint = [0.8, 0.3]\nstart_time = 5.0\n",
    ))
    .unwrap();
    let s = &r.summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    let goal = s.goal.as_ref().unwrap();
    let reached = goal.reached_step.unwrap_or_else(|| panic!("never reached: {s:?}"));
    assert!(reached > 2, "the goal was set after the first steps: {goal:?}");
    assert!(goal.held_steps >= 20, "{goal:?}");
    assert!(s.distance_to_goal_estimate.unwrap() < 0.15, "{:?}", s.distance_to_goal_estimate);
}

/// The paper's platform (§V.A), named once in `[terrain]`: the simulated
/// ground is its heightmap and the CoM surface the same platform raised.
/// The goal crosses it at 0.2 m/s and waits beyond: the robot steps up on
/// the 7 cm top and down again (its feet land on the top, then back on the
/// ground past it), the CoM within 1 cm RMS of the surface throughout.
const PLATFORM: &str = "seed = 1\n[terrain]\nkind = \"platform\"\nparams = { rise = 0.07, direction = [1.0, 0.0], start = 0.5, ramp = 0.3, top = 0.6 }\n[goal]\nwaypoints = [{ t = 0.0, point = [0.0, 0.0] }, { t = 12.5, point = [2.5, 0.0] }]\nstart_time = 4.0\n";

#[test]
fn the_robot_walks_over_the_platform_after_a_moving_goal() {
    let r = walk::run(&scenario(&format!("steps = 45\n{PLATFORM}"))).unwrap();
    let s = &r.summary;
    assert_eq!(s.left_ground_map, None);
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert!(s.com_height_error_rms < 0.01, "CoM height error {} m RMS", s.com_height_error_rms);
    // The true foot centre is the foot radius above the ground it stands on.
    let on_top = r.trace.steps.iter().filter(|k| (k.landed[2] - 0.095).abs() < 0.005).count();
    assert!(on_top >= 4, "{on_top} footsteps on the platform top");
    let past =
        r.trace.steps.iter().skip_while(|k| k.landed[2] < 0.09).skip_while(|k| k.landed[2] > 0.03);
    assert!(past.filter(|k| k.landed[0] > 1.7 && (k.landed[2] - 0.025).abs() < 0.005).count() >= 4);
    assert!(s.distance_to_goal.unwrap() < 0.15, "{:?}", s.distance_to_goal);
    assert_eq!(s.planner_fallbacks, 0);
}

/// The waves walked on what the robot knows of them: a surface fitted to a
/// 5 cm elevation map with 5 mm of height noise (docs/walking/waves-fitted.toml,
/// 500 steps there, 100 here). The fit is within 1.5 mm RMS of the true
/// waves, the CoM within 5 mm RMS of the fitted CoM surface, and every plan
/// came from the planner.
#[test]
fn the_robot_walks_the_waves_it_knows_from_a_noisy_map() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/walking/waves-fitted.toml");
    let (mut sc, base) = Scenario::from_file(&path).unwrap();
    sc.steps = Some(100);
    let s = walk::run(&sc.resolve(&base).unwrap()).unwrap().summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    let fit = s.elevation_fit.unwrap();
    assert!(fit.truth_rms < 1.5e-3, "{fit:?}");
    assert!(s.com_height_error_rms < 0.005, "CoM height error {} m RMS", s.com_height_error_rms);
    assert_eq!(s.planner_fallbacks, 0);
}

/// `foot_placement_error`: with every footstep 1 cm off (at random, in a
/// disc), the robot keeps walking in place; the landings differ from the
/// undisturbed run's and the sensor noise is the same draw (its own stream).
#[test]
fn a_random_landing_error_is_absorbed_by_the_next_steps() {
    let text = |r: f64| {
        format!("steps = 120\nseed = 2\nfoot_placement_error = {r}\n[goal]\npoint = [0.0, 0.0]\n")
    };
    let off = walk::run(&scenario(&text(0.01))).unwrap();
    let s = &off.summary;
    assert!(!s.fell, "fell at {:?}: {:?}", s.fall_time, s.fall_reason);
    assert_eq!(s.steps, 120);
    assert!(s.distance_to_goal_estimate.unwrap() < 0.15, "{:?}", s.distance_to_goal_estimate);
    let clean = walk::run(&scenario(&text(0.0))).unwrap();
    let first = |r: &walk::WalkResult| r.trace.steps[0].planned_footstep.unwrap();
    let (a, b) = (first(&off), first(&clean));
    let moved = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    assert!(moved > 0.0 && moved <= 0.01 + 1e-12, "the first footstep moved by {moved} m");
}

/// A walk that leaves the heightmap its terrain was sampled into says when:
/// past it the simulated ground is the map's edge, not the terrain.
#[test]
fn leaving_the_ground_map_is_reported() {
    let r = walk::run(&scenario(&format!(
        "steps = 25\nground_map = {{ half_size = 0.6 }}\n{PLATFORM}"
    )))
    .unwrap();
    let t = r.summary.left_ground_map.expect("the goal leads past x = 0.6 m");
    let start = r.trace.path.first().map_or(0.0, |p| p[0]);
    assert!(t > 4.0 && start < 0.6, "left at {t} s");
}

/// Generated bipeds (`pointfoot robot generate`), each written as URDF +
/// robot TOML with its walking scenario, walk 200 steps in place on flat
/// ground with the same code: masses 1-60 kg, legs 0.2-1.0 m, SEAs and
/// geared drives. (The documented family and its falls: docs/walking.md,
/// "Generated robots".)
#[test]
fn generated_bipeds_walk_200_steps() {
    use pointfoot_server::generate::{ActuatorSpec, BipedSpec};
    let dir = std::env::temp_dir().join(format!("pointfoot-generated-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let geared = ActuatorSpec::Geared { gear_ratio: 30.0 };
    for (mass, leg, actuator) in [
        (1.0, 0.2, geared),
        (5.0, 0.5, geared),
        (20.0, 1.0, geared),
        (60.0, 0.5, geared),
        (1.0, 0.2, ActuatorSpec::Sea),
        (5.0, 0.5, ActuatorSpec::Sea),
        (20.0, 0.5, ActuatorSpec::Sea),
        (60.0, 1.0, ActuatorSpec::Sea),
    ] {
        let kind = if actuator == ActuatorSpec::Sea { "sea" } else { "geared" };
        let name = format!("m{mass}-l{leg}-{kind}");
        let spec = BipedSpec {
            name: name.clone(),
            mass,
            leg_length: leg,
            hip_width: 0.311 * leg,
            actuator,
            ..BipedSpec::default()
        };
        spec.write(&dir, 200).unwrap();
        let sc: Scenario = toml::from_str(&spec.scenario(200, 1)).unwrap();
        let s = walk::run(&sc.resolve(&dir).unwrap()).unwrap().summary;
        assert!(!s.fell, "{name} fell at step {} ({:?})", s.steps, s.fall_reason);
        assert_eq!((s.steps, s.actuators), (200, kind), "{name}");
        assert!(s.com_height_error_rms < 0.01 * leg, "{name}: {}", s.com_height_error_rms);
    }
}

/// The control stack dies in a lift and a new one takes the robot back
/// from the rope (a server killed and restarted, in lockstep): the rope
/// catches the robot, the new stack holds it, lowers it, and it walks
/// again without a fall.
#[test]
fn a_new_control_stack_walks_again_from_the_rope() {
    let r = walk::run(&scenario(
        "steps = 30\nseed = 1\n[goal]\npoint = [0.0, 0.0]\n[restart]\nstep = 5\ndown = 3.0\n",
    ))
    .unwrap();
    let s = &r.summary;
    let t = s.restarted_at.expect("the restart happened");
    assert!(!s.fell, "fell at {:?}: {:?}, the restart at {t}", s.fall_time, s.fall_reason);
    assert_eq!(s.steps, 30);
    // The new stack walked: touchdowns after the restart.
    let after = r.trace.steps.iter().filter(|k| k.switch_time > t).count();
    assert!(after >= 20, "{after} steps after the restart");
}
