//! The `wbic` controller against two oracles.
//!
//! - With no inequality active (ample friction and torque), the QP answers
//!   `δ = 0` and WBOSC's reactions, so its torques are WBOSC's, and applied
//!   to the model with the stance contacts as hard constraints (a KKT solve,
//!   the free foot's blended force as a known external force) they give
//!   the accelerations that realize every task. Tolerance 1e-6 relative:
//!   the interior point stops at 1e-8 of its scaled residuals.
//! - With friction and torque limits that bind, every commanded reaction is
//!   inside the pyramid, every torque inside its limit, the floating base's
//!   dynamics hold, and the model's contacts, driven by the torques, push
//!   back with exactly the commanded reactions, to 1e-6 of the weight.

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use pointfoot_control::controller::{JointCommand, WholeBodyController};
use pointfoot_control::estimator::Estimate;
use pointfoot_control::reference::{Drive, Reference, Support, foot_index};
use pointfoot_control::wbic::qp::in_pyramid;
use pointfoot_control::wbic::{QpParams, Wbic};
use pointfoot_control::wbosc::{WboscController, WboscParams};
use pointfoot_model::config::Robot;
use pointfoot_model::configuration::integrate;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_plugins::Side;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

/// A standing state near the walking posture, moving, and the reference of
/// one phase: small errors on every task.
fn case(robot: &Robot, seed: u64, support: Support, load: f64) -> (Estimate, Reference) {
    let model = &robot.model;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut q0 = pointfoot_model::configuration::neutral(model);
    let posture = [0.0, -0.44, 0.96, 0.0, -0.44, 0.96];
    for (k, &iq) in robot.q_index.iter().enumerate() {
        q0[iq] = posture[k] + rng.random_range(-0.1..0.1);
    }
    let mut tilt = vec![0.0; model.nv];
    for t in tilt.iter_mut().skip(3).take(3) {
        *t = rng.random_range(-0.05..0.05);
    }
    let mut q = vec![0.0; model.nq];
    integrate(model, &q0, &tilt, 1.0, &mut q);
    let v: Vec<f64> = (0..model.nv).map(|_| rng.random_range(-0.2..0.2)).collect();
    let mut data = Data::new(model);
    d::forward_kinematics(model, &mut data, &q);
    let feet = robot.foot_frames.map(|f| d::frame_placement(model, &data, f).translation);
    let com = d::center_of_mass(model, &mut data);
    let estimate = Estimate {
        time: 1.0,
        q: DVector::from_vec(q),
        v: DVector::from_vec(v),
        com,
        com_velocity: Vector3::zeros(),
        feet,
        contact: [true, true],
        foot_load: [0.0; 2],
        slipping: [false; 2],
    };
    let mut reference = Reference { drive: Drive::WholeBody, support, ..Reference::default() };
    reference.free_foot_load = load;
    reference.com_height.position = com.z + rng.random_range(-0.01..0.01);
    reference.roll = rng.random_range(-0.02..0.02);
    reference.pitch = rng.random_range(-0.02..0.02);
    if let Support::Single { stance } = support {
        let f = 1 - foot_index(stance);
        reference.free_foot.position =
            feet[f] + Vector3::new(rng.random_range(-0.01..0.01), 0.0, 0.01 * (1.0 - load));
    }
    (estimate, reference)
}

const SUPPORTS: [(Support, f64); 4] = [
    (Support::Dual, 1.0),
    (Support::Single { stance: Side::Right }, 0.0),
    (Support::Single { stance: Side::Left }, 0.0),
    (Support::Single { stance: Side::Right }, 0.6),
];

/// Constrained forward dynamics: the stance feet held, the free foot pushed
/// by `f_free`. Returns `v̇` and the stance feet's reactions, stacked.
fn kkt(
    robot: &Robot,
    e: &Estimate,
    support: Support,
    f_free: Vector3<f64>,
    tau: &[f64],
) -> (DVector<f64>, DVector<f64>) {
    let model = &robot.model;
    let nv = model.nv;
    let (q, v) = (e.q.as_slice(), e.v.as_slice());
    let mut data = Data::new(model);
    let a = d::crba(model, &mut data, q).clone();
    let h = d::nonlinear_effects(model, &mut data, q, v).clone();
    let stance: Vec<usize> = match support {
        Support::Dual => vec![0, 1],
        Support::Single { stance } => vec![foot_index(stance)],
    };
    let nc = 3 * stance.len();
    let mut k = DMatrix::zeros(nv + nc, nv + nc);
    let mut rhs = DVector::zeros(nv + nc);
    k.view_mut((0, 0), (nv, nv)).copy_from(&a);
    for i in 0..nv {
        rhs[i] = -h[i];
    }
    for (n, &iv) in robot.v_index.iter().enumerate() {
        rhs[iv] += tau[n];
    }
    let mut jac = Matrix6xX::zeros(nv);
    d::compute_joint_jacobians(model, &mut data, q);
    if let Support::Single { stance } = support {
        let f = 1 - foot_index(stance);
        d::frame_jacobian(model, &data, robot.foot_frames[f], &mut jac);
        for col in 0..nv {
            rhs[col] += (0..3).map(|r| jac[(r, col)] * f_free[r]).sum::<f64>();
        }
    }
    for (n, &s) in stance.iter().enumerate() {
        let frame = robot.foot_frames[s];
        d::compute_joint_jacobians(model, &mut data, q);
        d::frame_jacobian(model, &data, frame, &mut jac);
        let bias = d::frame_acceleration_bias(model, &mut data, q, v, frame).to_vector();
        for r in 0..3 {
            for col in 0..nv {
                k[(nv + 3 * n + r, col)] = jac[(r, col)];
                k[(col, nv + 3 * n + r)] = jac[(r, col)];
            }
            rhs[nv + 3 * n + r] = -bias[r];
        }
    }
    let sol = k.lu().solve(&rhs).unwrap();
    (sol.rows(0, nv).into_owned(), -sol.rows(nv, nc).into_owned())
}

fn loose(robot: &Robot) -> Robot {
    let mut r = robot.clone();
    for a in &mut r.config.actuators {
        a.torque_limit = 1e5;
    }
    r
}

#[test]
fn with_no_active_inequality_the_torques_are_wboscs_and_realize_the_tasks() {
    let robot = loose(&hume());
    let params = QpParams { friction: 3.0, min_normal_force: 0.0, ..QpParams::default() };
    let mut checked = 0;
    for seed in 0..20 {
        for (n, &(support, load)) in SUPPORTS.iter().enumerate() {
            let (e, r) = case(&robot, seed * 10 + n as u64, support, load);
            let mut wbic = Wbic::new(WboscParams::default(), params.clone());
            let mut wbosc = WboscController::new(WboscParams::default());
            wbic.configure(&robot).unwrap();
            wbosc.configure(&robot).unwrap();
            let (mut c1, mut c2) = (JointCommand::zeros(6), JointCommand::zeros(6));
            wbic.update(&e, &r, &mut c1).unwrap();
            wbosc.update(&e, &r, &mut c2).unwrap();
            let out = wbic.output();
            // The unconstrained answer must be inside the bounds for the check to apply.
            let inside = (0..2).all(|f| out.wbosc_reactions[f].z >= out.normal_min[f] - 1e-9);
            if !inside {
                continue;
            }
            checked += 1;
            let qp = out.qp.expect("the QP solved");
            let scale = c2.torque.iter().fold(1.0f64, |a, t| a.max(t.abs()));
            for k in 0..6 {
                let d = (c1.torque[k] - c2.torque[k]).abs() / scale;
                assert!(d < 1e-6, "seed {seed} {support:?}: torque {k} differs by {d} (relative)");
            }
            assert!(qp.relaxation.amax() < 1e-6 * 9.81, "seed {seed}: δ = {}", qp.relaxation);
            // Applied to the model, the torques give WBOSC's accelerations,
            // which realize the tasks (tests/wbosc.rs).
            let free = match support {
                Support::Dual => Vector3::zeros(),
                Support::Single { stance } => qp.reactions[1 - foot_index(stance)],
            };
            let (vdot, _) = kkt(&robot, &e, support, free, &c1.torque);
            let terms = wbosc.terms().unwrap();
            let want = terms.vdot;
            let err = (&vdot - want).amax() / want.amax().max(1.0);
            assert!(err < 1e-6, "seed {seed} {support:?}: v̇ differs by {err} (relative)");
        }
    }
    assert!(checked >= 60, "only {checked} of 80 cases had WBOSC's answer inside the bounds");
}

/// The dense active set against Clarabel, the reference, on the binding
/// cases below: the same reactions and torques to 1e-5 of the weight (an
/// interior point stops short of an optimum whose active bound carries a
/// near-zero multiplier; the active set lands on it).
#[test]
fn the_active_set_solver_agrees_with_clarabel() {
    use pointfoot_control::wbic::qp::QpSolver;
    let mut robot = hume();
    for a in &mut robot.config.actuators {
        a.torque_limit = a.torque_limit.min(40.0);
    }
    let weight = robot.dimensions().unwrap().mass * 9.81;
    let mut compared = 0;
    let mut worst = 0.0f64;
    for faces in [4, 8] {
        for seed in 0..20 {
            for (n, &(support, load)) in SUPPORTS.iter().enumerate() {
                let (e, mut r) = case(&robot, seed * 10 + n as u64, support, load);
                r.roll += 0.1;
                let run = |solver| {
                    let p = QpParams {
                        friction: 0.15,
                        pyramid_faces: faces,
                        solver,
                        ..QpParams::default()
                    };
                    let mut w = Wbic::new(WboscParams::default(), p);
                    w.configure(&robot).unwrap();
                    let mut c = JointCommand::zeros(6);
                    w.update(&e, &r, &mut c).unwrap();
                    w.output().qp
                };
                let (Some(a), Some(b)) = (run(QpSolver::ActiveSet), run(QpSolver::Clarabel)) else {
                    continue;
                };
                compared += 1;
                for f in 0..2 {
                    let d = (a.reactions[f] - b.reactions[f]).amax();
                    worst = worst.max(d);
                    assert!(
                        d < 1e-5 * weight,
                        "seed {seed} {support:?}: reactions differ by {d} N"
                    );
                }
                let d = (a.torque - b.torque).amax();
                assert!(d < 1e-5 * weight, "seed {seed} {support:?}: torques differ by {d} N·m");
            }
        }
    }
    eprintln!("largest reaction difference {worst:.2e} N over {compared} cases");
    assert!(compared >= 150, "only {compared} of 160 cases solved by both");
}

#[test]
fn binding_friction_and_torque_limits_are_respected_and_the_base_dynamics_hold() {
    let mut robot = hume();
    for a in &mut robot.config.actuators {
        a.torque_limit = a.torque_limit.min(40.0);
    }
    let weight = robot.dimensions().unwrap().mass * 9.81;
    let mut active = 0;
    for faces in [4, 8] {
        let params = QpParams { friction: 0.15, pyramid_faces: faces, ..QpParams::default() };
        for seed in 0..20 {
            for (n, &(support, load)) in SUPPORTS.iter().enumerate() {
                let (e, mut r) = case(&robot, seed * 10 + n as u64, support, load);
                // A task that asks for a sideways push.
                r.roll += 0.1;
                let mut wbic = Wbic::new(WboscParams::default(), params.clone());
                wbic.configure(&robot).unwrap();
                let mut c = JointCommand::zeros(6);
                wbic.update(&e, &r, &mut c).unwrap();
                let out = *wbic.output();
                let Some(qp) = out.qp else {
                    assert!(wbic.counters().fallbacks > 0);
                    continue;
                };
                let tol = 1e-6 * weight;
                for f in 0..2 {
                    let w = &out.wbosc_reactions[f];
                    if !in_pyramid(
                        w,
                        0.15,
                        faces as usize,
                        out.normal_min[f],
                        out.normal_max[f],
                        0.0,
                    ) {
                        active += 1;
                    }
                    let got = &qp.reactions[f];
                    assert!(
                        in_pyramid(
                            got,
                            0.15,
                            faces as usize,
                            out.normal_min[f],
                            out.normal_max[f],
                            tol
                        ),
                        "seed {seed} {support:?} foot {f}: {got} outside"
                    );
                }
                for (k, a) in robot.config.actuators.iter().enumerate() {
                    assert!(
                        qp.torque[k].abs() <= a.torque_limit * (1.0 + 1e-6),
                        "seed {seed}: torque {k} = {}",
                        qp.torque[k]
                    );
                }
                // Floating-base rows: S_f (A (v̇ + δ) + h − Jcᵀ F) = 0; the actuated rows are τ.
                let terms_vdot = {
                    let mut w = WboscController::new(WboscParams::default());
                    w.configure(&robot).unwrap();
                    w.solve(&e, &r).unwrap();
                    w.terms().unwrap().vdot.clone()
                };
                let model = &robot.model;
                let mut data = Data::new(model);
                let a = d::crba(model, &mut data, e.q.as_slice()).clone();
                let h =
                    d::nonlinear_effects(model, &mut data, e.q.as_slice(), e.v.as_slice()).clone();
                let mut vdot = terms_vdot;
                for k in 0..model.nv {
                    vdot[k] += qp.relaxation[k];
                }
                let mut rows = &a * &vdot + &h;
                d::compute_joint_jacobians(model, &mut data, e.q.as_slice());
                let mut jac = Matrix6xX::zeros(model.nv);
                for f in 0..2 {
                    d::frame_jacobian(model, &data, robot.foot_frames[f], &mut jac);
                    for col in 0..model.nv {
                        rows[col] -=
                            (0..3).map(|k| jac[(k, col)] * qp.reactions[f][k]).sum::<f64>();
                    }
                }
                let base = rows.rows(0, 6).amax();
                assert!(base < 1e-6 * weight, "seed {seed} {support:?}: base residual {base}");
                for (k, &iv) in robot.v_index.iter().enumerate() {
                    assert!((rows[iv] - qp.torque[k]).abs() < 1e-6 * weight);
                }
                // The model's contacts, given these torques, push back with
                // the QP's reactions: the relaxation never moved a stance foot.
                let stance: Vec<usize> = match support {
                    Support::Dual => vec![0, 1],
                    Support::Single { stance } => vec![foot_index(stance)],
                };
                let free = match support {
                    Support::Dual => Vector3::zeros(),
                    Support::Single { stance } => qp.reactions[1 - foot_index(stance)],
                };
                let (_, lambda) = kkt(&robot, &e, support, free, qp.torque.as_slice());
                for (n, &s) in stance.iter().enumerate() {
                    for k in 0..3 {
                        let d = (lambda[3 * n + k] - qp.reactions[s][k]).abs();
                        assert!(
                            d < 1e-6 * weight,
                            "seed {seed} {support:?}: reaction off by {d} N"
                        );
                    }
                }
            }
        }
    }
    assert!(
        active > 20,
        "only {active} cases had WBOSC outside the pyramid: the test tests nothing"
    );
}
