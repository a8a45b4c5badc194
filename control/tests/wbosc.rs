//! WBOSC against an independent constrained forward dynamics: the torques it
//! returns, applied to the model with the contacts as hard constraints (a
//! KKT solve), produce exactly the task accelerations asked for.
//! Tolerance 1e-8 relative: the chain of pseudo-inverses loses a few digits.

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector6};
use pointfoot_control::kinematics::com_acceleration_bias;
use pointfoot_control::wbosc::{Task, Wbosc, internal_force_selector};
use pointfoot_model::config::Robot;
use pointfoot_model::configuration::integrate;
use pointfoot_model::{Data, dynamics as d};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TOL: f64 = 1e-8;

fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

struct Case {
    robot: Robot,
    q: Vec<f64>,
    v: Vec<f64>,
}

fn case(seed: u64) -> Case {
    let robot = hume();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut q = pointfoot_model::configuration::neutral(&robot.model);
    let posture = [0.0, -0.44, 0.96, 0.0, -0.44, 0.96];
    for (k, &iq) in robot.q_index.iter().enumerate() {
        q[iq] = posture[k] + rng.random_range(-0.2..0.2);
    }
    // A slightly tilted base.
    let tilt: Vec<f64> =
        (0..6).map(|k| if k >= 3 { rng.random_range(-0.2..0.2) } else { 0.0 }).collect();
    let mut q_tilted = vec![0.0; robot.model.nq];
    let mut tilt_v = vec![0.0; robot.model.nv];
    tilt_v[..6].copy_from_slice(&tilt);
    integrate(&robot.model, &q, &tilt_v, 1.0, &mut q_tilted);
    let v = (0..robot.model.nv).map(|_| rng.random_range(-0.5..0.5)).collect();
    Case { robot, q: q_tilted, v }
}

/// Fills a task from rows of a frame Jacobian and its bias.
fn frame_task(
    c: &Case,
    data: &mut Data,
    frame: usize,
    rows: std::ops::Range<usize>,
    rng: &mut ChaCha8Rng,
) -> Task {
    let model = &c.robot.model;
    let mut jac = Matrix6xX::zeros(model.nv);
    d::compute_joint_jacobians(model, data, &c.q);
    d::frame_jacobian(model, data, frame, &mut jac);
    let bias = d::frame_acceleration_bias(model, data, &c.q, &c.v, frame).to_vector();
    let mut t = Task::new(rows.len(), model.nv);
    for (r, src) in rows.enumerate() {
        t.jacobian.row_mut(r).copy_from(&jac.row(src));
        t.jdot_v[r] = bias[src];
        t.acceleration[r] = rng.random_range(-2.0..2.0);
    }
    t
}

fn com_z_task(c: &Case, data: &mut Data, rng: &mut ChaCha8Rng) -> Task {
    let model = &c.robot.model;
    d::compute_joint_jacobians(model, data, &c.q);
    let jcom = d::com_jacobian(model, data).clone();
    let mut t = Task::new(1, model.nv);
    t.jacobian.row_mut(0).copy_from(&jcom.row(2));
    t.jdot_v[0] = com_acceleration_bias(model, data, &c.q, &c.v).z;
    t.acceleration[0] = rng.random_range(-2.0..2.0);
    t
}

/// Constrained forward dynamics by a KKT solve: [A Jsᵀ; Js 0][v̇; λ] = [Uᵀ Γ − h; −J̇s v].
fn kkt(
    c: &Case,
    data: &mut Data,
    feet: &[usize],
    gamma: &Vector6<f64>,
) -> (DVector<f64>, DVector<f64>) {
    let model = &c.robot.model;
    let nv = model.nv;
    let nc = 3 * feet.len();
    let a = d::crba(model, data, &c.q).clone();
    let h = d::nonlinear_effects(model, data, &c.q, &c.v).clone();
    let mut k = DMatrix::zeros(nv + nc, nv + nc);
    let mut rhs = DVector::zeros(nv + nc);
    k.view_mut((0, 0), (nv, nv)).copy_from(&a);
    for i in 0..nv {
        rhs[i] = -h[i];
    }
    for (n, &iv) in c.robot.v_index.iter().enumerate() {
        rhs[iv] += gamma[n];
    }
    let mut jac = Matrix6xX::zeros(nv);
    for (n, &frame) in feet.iter().enumerate() {
        d::compute_joint_jacobians(model, data, &c.q);
        d::frame_jacobian(model, data, frame, &mut jac);
        let bias = d::frame_acceleration_bias(model, data, &c.q, &c.v, frame).to_vector();
        for r in 0..3 {
            for col in 0..nv {
                k[(nv + 3 * n + r, col)] = jac[(r, col)];
                k[(col, nv + 3 * n + r)] = jac[(r, col)];
            }
            rhs[nv + 3 * n + r] = -bias[r];
        }
    }
    let sol = k.lu().solve(&rhs).unwrap();
    (sol.rows(0, nv).into_owned(), sol.rows(nv, nc).into_owned())
}

fn solver(c: &Case, data: &mut Data, feet: &[usize]) -> (Wbosc, DMatrix<f64>, DVector<f64>) {
    let h = d::nonlinear_effects(&c.robot.model, data, &c.q, &c.v).clone();
    solver_with_bias(c, data, feet, &h)
}

/// The solver with `h` standing for `b + g` (less any known external force).
fn solver_with_bias(
    c: &Case,
    data: &mut Data,
    feet: &[usize],
    h: &DVector<f64>,
) -> (Wbosc, DMatrix<f64>, DVector<f64>) {
    let model = &c.robot.model;
    let mut w = Wbosc::new(model.nv, &c.robot.v_index);
    let mut jac = Matrix6xX::zeros(model.nv);
    for (n, &frame) in feet.iter().enumerate() {
        d::compute_joint_jacobians(model, data, &c.q);
        d::frame_jacobian(model, data, frame, &mut jac);
        let bias = d::frame_acceleration_bias(model, data, &c.q, &c.v, frame).to_vector();
        for r in 0..3 {
            w.js.row_mut(3 * n + r).copy_from(&jac.row(r));
            w.js_dot_v[3 * n + r] = bias[r];
        }
    }
    w.set_contact_rows(3 * feet.len());
    let a_inv = d::minv(model, data, &c.q).clone();
    w.update_dynamics(&a_inv, h);
    (w, a_inv, h.clone())
}

fn achieved(task: &Task, vdot: &DVector<f64>) -> f64 {
    let acc = &task.jacobian * vdot + task.jdot_v;
    let scale = task.acceleration.amax().max(1.0);
    (0..task.rows).map(|r| (acc[r] - task.acceleration[r]).abs()).fold(0.0, f64::max) / scale
}

#[test]
fn single_support_achieves_all_six_task_rows() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        let mut data = Data::new(&c.robot.model);
        let [right, left] = c.robot.foot_frames;
        let torso = c.robot.model.frame_id("torso").unwrap();
        let tasks = [
            com_z_task(&c, &mut data, &mut rng),
            frame_task(&c, &mut data, torso, 3..5, &mut rng), // roll, pitch
            frame_task(&c, &mut data, left, 0..3, &mut rng),  // swing foot
        ];
        let (mut w, _, _) = solver(&c, &mut data, &[right]);
        let gamma = *w.solve(&tasks);
        let (vdot, lambda) = kkt(&c, &mut data, &[right], &gamma);
        for (k, t) in tasks.iter().enumerate() {
            let e = achieved(t, &vdot);
            assert!(e < TOL, "seed {seed} task {k}: error {e}");
        }
        let e = (&w.predicted_vdot - &vdot).amax() / vdot.amax().max(1.0);
        assert!(e < TOL, "predicted v̇ off by {e}");
        let reaction = w.reaction_forces(&gamma);
        for r in 0..3 {
            assert!((reaction[r] + lambda[r]).abs() < TOL * lambda.amax().max(1.0));
        }
    }
}

#[test]
fn dual_support_achieves_height_and_orientation() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 200);
        let mut data = Data::new(&c.robot.model);
        let torso = c.robot.model.frame_id("torso").unwrap();
        let tasks =
            [com_z_task(&c, &mut data, &mut rng), frame_task(&c, &mut data, torso, 3..6, &mut rng)];
        let feet = c.robot.foot_frames;
        let (mut w, _, _) = solver(&c, &mut data, &feet);
        let gamma = *w.solve(&tasks);
        let (vdot, _) = kkt(&c, &mut data, &feet, &gamma);
        for (k, t) in tasks.iter().enumerate() {
            let e = achieved(t, &vdot);
            assert!(e < TOL, "seed {seed} task {k}: error {e}");
        }
    }
}

#[test]
fn an_infeasible_lower_task_never_disturbs_the_one_above() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 300);
        let mut data = Data::new(&c.robot.model);
        let [right, left] = c.robot.foot_frames;
        let torso = c.robot.model.frame_id("torso").unwrap();
        // 3 + 6 rows for 6 actuators: the second task cannot be met.
        let top = frame_task(&c, &mut data, torso, 3..6, &mut rng);
        let low = frame_task(&c, &mut data, left, 0..6, &mut rng);
        let (mut w, _, _) = solver(&c, &mut data, &[right]);
        let gamma = *w.solve(&[top.clone(), low.clone()]);
        let (vdot, _) = kkt(&c, &mut data, &[right], &gamma);
        assert!(
            achieved(&top, &vdot) < TOL,
            "seed {seed}: top task error {}",
            achieved(&top, &vdot)
        );
        assert!(achieved(&low, &vdot) > 1e-3, "the lower task was not infeasible");
    }
}

#[test]
fn com_acceleration_bias_matches_finite_differences() {
    for seed in 0..10 {
        let c = case(seed);
        let model = &c.robot.model;
        let mut data = Data::new(model);
        let eps = 1e-6;
        let jv = |data: &mut Data, t: f64| {
            let mut q = vec![0.0; model.nq];
            integrate(model, &c.q, &c.v, t, &mut q);
            d::compute_joint_jacobians(model, data, &q);
            d::com_jacobian(model, data);
            d::com_velocity(data, &c.v)
        };
        let fd = (jv(&mut data, eps) - jv(&mut data, -eps)) / (2.0 * eps);
        let bias = com_acceleration_bias(model, &mut data, &c.q, &c.v);
        assert!((bias - fd).amax() < 1e-6 * fd.amax().max(1.0), "{bias} vs {fd}");
    }
}

/// World position of a frame at the case's configuration.
fn frame_position(c: &Case, data: &mut Data, frame: usize) -> nalgebra::Vector3<f64> {
    d::forward_kinematics(&c.robot.model, data, &c.q);
    d::frame_placement(&c.robot.model, data, frame).translation
}

/// The internal force: in dual support the torques set the component of the
/// foot-force difference along the line between the feet to its reference
/// (checked on the KKT forces), and every task still gets its acceleration.
#[test]
fn dual_support_internal_force_meets_its_reference_without_disturbing_the_tasks() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 400);
        let mut data = Data::new(&c.robot.model);
        let torso = c.robot.model.frame_id("torso").unwrap();
        let tasks =
            [com_z_task(&c, &mut data, &mut rng), frame_task(&c, &mut data, torso, 3..6, &mut rng)];
        let feet = c.robot.foot_frames;
        let (mut w, _, _) = solver(&c, &mut data, &feet);
        let before = *w.solve(&tasks);
        let (pr, pl) =
            (frame_position(&c, &mut data, feet[0]), frame_position(&c, &mut data, feet[1]));
        let selector = internal_force_selector(&pr, &pl);
        let reference = rng.random_range(-40.0..40.0);
        let got = w.add_internal_force(&selector, reference);
        assert!((got - reference).abs() < 1e-9);
        let gamma = w.torque;
        assert!((gamma - before).amax() > 1e-6, "the correction did nothing");
        let (vdot, lambda) = kkt(&c, &mut data, &feet, &gamma);
        for (k, t) in tasks.iter().enumerate() {
            let e = achieved(t, &vdot);
            assert!(e < TOL, "seed {seed} task {k}: error {e}");
        }
        let reaction = -lambda;
        let internal: f64 = (0..6).map(|r| selector[r] * reaction[r]).sum();
        let scale = reaction.amax().max(1.0);
        assert!(
            (internal - reference).abs() < TOL * scale,
            "seed {seed}: internal force {internal} N, reference {reference} N"
        );
        // The sign convention: pushing apart is positive.
        let u = (pr - pl).normalize();
        let apart = u.dot(&nalgebra::Vector3::new(reaction[3], reaction[4], reaction[5]))
            - u.dot(&nalgebra::Vector3::new(reaction[0], reaction[1], reaction[2]));
        assert!((apart - internal).abs() < 1e-9 * scale);
    }
}

/// The phase blends: single-support WBOSC whose model carries a known ground
/// force `f` on the other foot, with that foot's task asking for zero
/// acceleration, gives torques under which the dual-contact dynamics put
/// exactly `f` on that foot, and the tasks get their accelerations.
#[test]
fn a_known_force_on_the_free_foot_is_what_the_dual_contact_dynamics_put_there() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 500);
        let model = &c.robot.model;
        let mut data = Data::new(model);
        let [right, left] = c.robot.foot_frames;
        let torso = model.frame_id("torso").unwrap();
        let mut foot = frame_task(&c, &mut data, left, 0..3, &mut rng);
        foot.acceleration.fill(0.0);
        let tasks = [
            com_z_task(&c, &mut data, &mut rng),
            frame_task(&c, &mut data, torso, 3..5, &mut rng),
            foot.clone(),
        ];
        let f_ext = nalgebra::Vector3::new(
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(20.0..200.0),
        );
        let mut h = d::nonlinear_effects(model, &mut data, &c.q, &c.v).clone();
        for r in 0..3 {
            for col in 0..model.nv {
                h[col] -= foot.jacobian[(r, col)] * f_ext[r];
            }
        }
        let (mut w, _, _) = solver_with_bias(&c, &mut data, &[right], &h);
        let gamma = *w.solve(&tasks);
        let (vdot, lambda) = kkt(&c, &mut data, &[right, left], &gamma);
        for (k, t) in tasks.iter().enumerate() {
            let e = achieved(t, &vdot);
            assert!(e < TOL, "seed {seed} task {k}: error {e}");
        }
        for r in 0..3 {
            let got = -lambda[3 + r];
            assert!((got - f_ext[r]).abs() < TOL * 200.0, "seed {seed}: {got} vs {}", f_ext[r]);
        }
    }
}

/// No torque step where a blend starts: single support carrying the
/// dual-support reaction of the lifting foot gives the dual-support torques.
#[test]
fn the_blend_starts_from_the_dual_support_torques() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 600);
        let model = &c.robot.model;
        let mut data = Data::new(model);
        let feet = c.robot.foot_frames;
        let torso = model.frame_id("torso").unwrap();
        let height = com_z_task(&c, &mut data, &mut rng);
        let orientation = frame_task(&c, &mut data, torso, 3..6, &mut rng);
        let (mut ds, _, _) = solver(&c, &mut data, &feet);
        ds.solve(&[height.clone(), orientation.clone()]);
        let (pr, pl) =
            (frame_position(&c, &mut data, feet[0]), frame_position(&c, &mut data, feet[1]));
        ds.add_internal_force(&internal_force_selector(&pr, &pl), 10.0);
        let gamma_ds = ds.torque;
        let reaction = ds.reaction_forces(&gamma_ds);
        let mut roll_pitch = Task::new(2, model.nv);
        for r in 0..2 {
            roll_pitch.jacobian.row_mut(r).copy_from(&orientation.jacobian.row(r));
            roll_pitch.jdot_v[r] = orientation.jdot_v[r];
            roll_pitch.acceleration[r] = orientation.acceleration[r];
        }
        let mut foot = frame_task(&c, &mut data, feet[1], 0..3, &mut rng);
        foot.acceleration.fill(0.0);
        let mut h = d::nonlinear_effects(model, &mut data, &c.q, &c.v).clone();
        for r in 0..3 {
            for col in 0..model.nv {
                h[col] -= foot.jacobian[(r, col)] * reaction[3 + r];
            }
        }
        let (mut ss, _, _) = solver_with_bias(&c, &mut data, &[feet[0]], &h);
        let gamma_ss = *ss.solve(&[height, roll_pitch, foot]);
        let step = (gamma_ss - gamma_ds).amax() / gamma_ds.amax().max(1.0);
        assert!(step < TOL, "seed {seed}: torque step {step} (relative)");
    }
}

/// Dual support with the CoM also driven along the line between the feet
/// (the weight shift): five tasks for the five directions the two point
/// contacts leave to the actuators, all achieved.
#[test]
fn dual_support_with_a_lateral_com_task_achieves_all_five() {
    for seed in 0..20 {
        let c = case(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 700);
        let model = &c.robot.model;
        let mut data = Data::new(model);
        let torso = model.frame_id("torso").unwrap();
        let feet = c.robot.foot_frames;
        let (pr, pl) =
            (frame_position(&c, &mut data, feet[0]), frame_position(&c, &mut data, feet[1]));
        let mut u = pl - pr;
        u.z = 0.0;
        let u = u.normalize();
        d::compute_joint_jacobians(model, &mut data, &c.q);
        let jcom = d::com_jacobian(model, &mut data).clone();
        let bias = com_acceleration_bias(model, &mut data, &c.q, &c.v);
        let mut lateral = Task::new(1, model.nv);
        for col in 0..model.nv {
            lateral.jacobian[(0, col)] = u.x * jcom[(0, col)] + u.y * jcom[(1, col)];
        }
        lateral.jdot_v[0] = u.x * bias.x + u.y * bias.y;
        lateral.acceleration[0] = rng.random_range(-1.0..1.0);
        let tasks = [
            com_z_task(&c, &mut data, &mut rng),
            frame_task(&c, &mut data, torso, 3..6, &mut rng),
            lateral,
        ];
        let (mut w, _, _) = solver(&c, &mut data, &feet);
        let gamma = *w.solve(&tasks);
        let (vdot, _) = kkt(&c, &mut data, &feet, &gamma);
        for (k, t) in tasks.iter().enumerate() {
            let e = achieved(t, &vdot);
            assert!(e < TOL, "seed {seed} task {k}: error {e}");
        }
    }
}
