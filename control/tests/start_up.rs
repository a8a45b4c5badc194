//! The estimator against a trajectory whose stance foot is fixed by
//! construction, and the start-up controller in closed loop on the model with
//! the base held.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};
use pointfoot_control::{
    ControlError, Estimator, JointCommand, JointImpedance, JointImpedanceParams, Measurement,
    Reference, WholeBodyController,
};
use pointfoot_model::config::Robot;
use pointfoot_model::spatial::log_so3;
use pointfoot_model::{Data, dynamics as d};

fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

/// A smooth test motion: joint angles, base orientation.
fn joints(t: f64) -> ([f64; 6], [f64; 6]) {
    let mut q = [0.0; 6];
    let mut qd = [0.0; 6];
    let base = [0.05, -0.4, 0.9, -0.05, -0.45, 1.0];
    for k in 0..6 {
        let (a, w, phi) = (0.1 + 0.02 * k as f64, 2.0 + 0.3 * k as f64, 0.7 * k as f64);
        q[k] = base[k] + a * (w * t + phi).sin();
        qd[k] = a * w * (w * t + phi).cos();
    }
    (q, qd)
}

fn orientation(t: f64) -> Matrix3<f64> {
    *Rotation3::from_euler_angles(0.1 * (1.3 * t).sin(), 0.05 + 0.08 * (0.9 * t).cos(), 0.3 * t)
        .matrix()
}

/// Body angular velocity by central differences of R(t): vee(log(R(t−h)ᵀ R(t+h))) / 2h.
fn body_rate(t: f64) -> Vector3<f64> {
    let h = 1e-5;
    log_so3(&(orientation(t - h).transpose() * orientation(t + h))) / (2.0 * h)
}

/// The right foot's position in the base frame at joint angles `th`, by
/// forward kinematics at an identity base.
fn right_foot_in_base(robot: &Robot, data: &mut Data, th: &[f64; 6]) -> Vector3<f64> {
    let model = &robot.model;
    let mut q = pointfoot_model::configuration::neutral(model);
    for (k, &iq) in robot.q_index.iter().enumerate() {
        q[iq] = th[k];
    }
    d::forward_kinematics(model, data, &q);
    d::frame_placement(model, data, robot.foot_frames[0]).translation
}

#[test]
fn leg_odometry_recovers_a_motion_with_a_fixed_stance_foot() {
    let robot = hume();
    let mut data = Data::new(&robot.model);
    let foot_in_base = |data: &mut Data, th: &[f64; 6]| right_foot_in_base(&robot, data, th);
    let anchor = Vector3::new(0.3, -0.2, 0.0);
    // True base position keeps the right foot at the anchor.
    let base_at =
        |data: &mut Data, t: f64| anchor - orientation(t) * foot_in_base(data, &joints(t).0);
    let mut est = Estimator::new(robot.clone());
    let mut m = Measurement::zeros(6);
    m.foot_contact = [true, false];
    let dt = 1e-3;
    let mut worst_p: f64 = 0.0;
    let mut worst_v: f64 = 0.0;
    let (mut offset, mut first_foot) = (Vector3::zeros(), Vector3::zeros());
    for step in 0..500 {
        let t = step as f64 * dt;
        let (q, qd) = joints(t);
        let r = orientation(t);
        let quat = UnitQuaternion::from_matrix(&r);
        m.time = t;
        m.joint_position.copy_from_slice(&q);
        m.joint_velocity.copy_from_slice(&qd);
        m.imu_orientation = [quat.i, quat.j, quat.k, quat.w];
        m.imu_angular_velocity = body_rate(t).into();
        let e = est.update(&m).clone();
        let p = Vector3::new(e.q[0], e.q[1], e.q[2]);
        if step == 0 {
            // The estimator starts with the base over the origin and the lowest foot
            // on the ground z = 0 (its centre a radius above it); from then on the
            // estimate is the truth shifted by that choice.
            let radius = robot.config.feet.radius;
            assert!((e.feet[0].z.min(e.feet[1].z) - radius).abs() < 1e-12);
            offset = base_at(&mut data, t) - p;
            first_foot = e.feet[0];
            continue;
        }
        worst_p = worst_p.max((base_at(&mut data, t) - p - offset).norm());
        worst_p = worst_p.max((e.feet[0] - first_foot).norm());
        let h = 1e-6;
        let v_world = (base_at(&mut data, t + h) - base_at(&mut data, t - h)) / (2.0 * h);
        worst_v =
            worst_v.max((Vector3::new(e.v[0], e.v[1], e.v[2]) - r.transpose() * v_world).norm());
    }
    assert!(worst_v < 1e-6, "base velocity error {worst_v}");
    assert!(worst_p < 1e-12, "base position error {worst_p}");
}

/// Fixed-base dynamics of the legs: M_jj q̈ = τ − h_j with the base held upright.
fn simulate_held(params: JointImpedanceParams, seconds: f64) -> (Vec<f64>, Vec<f64>) {
    let robot = hume();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut ctrl = JointImpedance::new(params).unwrap();
    ctrl.configure(&robot).unwrap();
    let mut est = Estimator::new(robot.clone());
    let mut m = Measurement::zeros(6);
    m.foot_contact = [false, false];
    let mut cmd = JointCommand::zeros(6);
    let mut th = [0.0f64; 6];
    let mut thd = [0.0f64; 6];
    let dt = 5e-4;
    let steps = (seconds / dt) as usize;
    let mut first_torque = Vec::new();
    for step in 0..steps {
        m.time = step as f64 * dt;
        m.joint_position.copy_from_slice(&th);
        m.joint_velocity.copy_from_slice(&thd);
        let e = est.update(&m).clone();
        if step == 0 {
            ctrl.activate(&e);
        }
        ctrl.update(&e, &Reference::default(), &mut cmd).unwrap();
        if step == 0 {
            first_torque = cmd.torque.clone();
        }
        let q = e.q.as_slice().to_vec();
        let mass = d::crba(model, &mut data, &q).clone();
        let h = d::nonlinear_effects(model, &mut data, &q, e.v.as_slice()).clone();
        let idx = &robot.v_index;
        let mjj = DMatrix::from_fn(6, 6, |r, c| mass[(idx[r], idx[c])]);
        let rhs = DVector::from_fn(6, |r, _| cmd.torque[r] - h[idx[r]]);
        let acc = mjj.cholesky().unwrap().solve(&rhs);
        for k in 0..6 {
            thd[k] += acc[k] * dt;
            th[k] += thd[k] * dt;
        }
    }
    (th.to_vec(), first_torque)
}

#[test]
fn start_up_reaches_the_posture_only_with_gravity_compensation() {
    let posture = [0.0, (-25f64).to_radians(), 55f64.to_radians()].repeat(2);
    let params = JointImpedanceParams { rise_time: 1.0, ..Default::default() };
    let (with, first) = simulate_held(params.clone(), 3.0);
    let err = with.iter().zip(&posture).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(err < 1e-6, "steady-state error with gravity compensation {err} rad");
    // Bumpless start: at rest, the first command is the gravity torque alone.
    let robot = hume();
    let mut data = Data::new(&robot.model);
    let mut q = pointfoot_model::configuration::neutral(&robot.model);
    q[2] = 0.0;
    let g = d::gravity(&robot.model, &mut data, &q).clone();
    for k in 0..6 {
        assert!(
            (first[k] - g[robot.v_index[k]]).abs() < 1e-12,
            "actuator {k}: {} vs {}",
            first[k],
            g[robot.v_index[k]]
        );
    }
    let (without, _) =
        simulate_held(JointImpedanceParams { gravity_compensation: false, ..params }, 3.0);
    let err = without.iter().zip(&posture).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(err > 1e-3, "without gravity compensation the legs should sag, error {err}");
}

#[test]
fn bad_parameters_name_the_field() {
    let e = JointImpedance::new(JointImpedanceParams { frequency: -1.0, ..Default::default() })
        .unwrap_err();
    assert_eq!(e.to_string(), "frequency: -1 is outside [0, 20]");
    let e = JointImpedance::new(JointImpedanceParams { rise_time: 0.0, ..Default::default() })
        .unwrap_err();
    assert_eq!(e.to_string(), "rise_time: 0 is outside (0, 60]");
    let mut c =
        JointImpedance::new(JointImpedanceParams { knee: 3.5, ..Default::default() }).unwrap();
    let e = c.configure(&hume()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "knee: 3.5 rad is outside the limits [-0.349066, 3.490659] of r_knee"
    );
    let e = JointImpedance::new(JointImpedanceParams { hip: f64::NAN, ..Default::default() })
        .unwrap_err();
    assert!(e.to_string().starts_with("hip: "), "{e}");
    let mut cmd = JointCommand::zeros(6);
    let est = Estimator::new(hume());
    let mut c = JointImpedance::new(JointImpedanceParams::default()).unwrap();
    assert_eq!(
        c.update(est.estimate(), &Reference::default(), &mut cmd),
        Err(ControlError::NotConfigured)
    );
}

/// The foot loads from the joint torques against the statics they invert:
/// for ground forces F on each foot of a tilted robot at rest, the joint
/// torques that hold it are `τ = g_a − J_aᵀ F` (the joint rows of
/// `A v̇ + h − Jᵀ F = Sᵀ τ` at v = v̇ = 0); the estimate gives back F_z to
/// 1e-9 N.
#[test]
fn foot_loads_from_the_joint_torques_invert_the_statics() {
    let robot = hume();
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut estimator = Estimator::new(robot.clone());
    for k in 0..10 {
        let s = k as f64;
        let (th, _) = joints(0.3 * s);
        let mut m = Measurement::zeros(6);
        m.joint_position.copy_from_slice(&th);
        let r =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&orientation(0.2 * s)));
        m.imu_orientation = [r.i, r.j, r.k, r.w];
        let e = estimator.update(&m).clone();
        let forces = [
            Vector3::new(3.0 * s.sin(), -2.0, 40.0 + 10.0 * s),
            Vector3::new(-1.0, 2.0 * s.cos(), 5.0 + 3.0 * s),
        ];
        let q = e.q.as_slice();
        let g = d::gravity(model, &mut data, q).clone();
        d::compute_joint_jacobians(model, &mut data, q);
        let mut tau = vec![0.0; 6];
        let mut jac = nalgebra::Matrix6xX::zeros(model.nv);
        for (side, &frame) in robot.foot_frames.iter().enumerate() {
            d::frame_jacobian(model, &data, frame, &mut jac);
            for (k, &iv) in robot.v_index.iter().enumerate() {
                if k / 3 == side {
                    tau[k] = g[iv] - (0..3).map(|r| jac[(r, iv)] * forces[side][r]).sum::<f64>();
                }
            }
        }
        estimator.update_loads(&tau);
        let got = estimator.estimate().foot_load;
        for side in 0..2 {
            assert!((got[side] - forces[side].z).abs() < 1e-9, "{k}: {got:?} vs {forces:?}");
        }
    }
}

/// The velocity filter against a stance foot that slides 6 mm in 40 ms (a
/// slip at up to 0.3 m/s) during the same motion: leg odometry takes the
/// slide for base motion, the filter (the true specific force, by finite
/// differences) does not. Without the slide both give the true CoM velocity.
#[test]
fn the_velocity_filter_rides_through_a_stance_foot_slip() {
    let robot = hume();
    let mut data = Data::new(&robot.model);
    let foot_in_base = |data: &mut Data, th: &[f64; 6]| right_foot_in_base(&robot, data, th);
    // The foot slides along x from 0.2 s: speed 0.3 sin²(π s / 0.04) for s < 0.04.
    let (start, length, peak) = (0.2, 0.04, 0.3);
    let slide_speed = |t: f64| {
        let s = t - start;
        if (0.0..length).contains(&s) {
            peak * (std::f64::consts::PI * s / length).sin().powi(2)
        } else {
            0.0
        }
    };
    let slide = |t: f64| {
        let s = (t - start).clamp(0.0, length);
        peak * (s / 2.0
            - length / (4.0 * std::f64::consts::PI) * (std::f64::consts::TAU * s / length).sin())
    };
    let base_at = |data: &mut Data, t: f64| {
        Vector3::new(0.3 + slide(t), -0.2, 0.0) - orientation(t) * foot_in_base(data, &joints(t).0)
    };
    let mut filtered = Estimator::new(robot.clone());
    let mut odometry = Estimator::new(robot.clone());
    odometry.set_velocity_filter(None);
    let mut m = Measurement::zeros(6);
    m.foot_contact = [true, false];
    let dt = 1e-3;
    let (mut still, mut slipping_filter, mut slipping_odometry): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for step in 0..400 {
        let t = step as f64 * dt;
        let (q, qd) = joints(t);
        let r = orientation(t);
        let quat = UnitQuaternion::from_matrix(&r);
        let h = 1e-4;
        let accel = (base_at(&mut data, t + h) - 2.0 * base_at(&mut data, t)
            + base_at(&mut data, t - h))
            / (h * h);
        m.time = t;
        m.joint_position.copy_from_slice(&q);
        m.joint_velocity.copy_from_slice(&qd);
        m.imu_orientation = [quat.i, quat.j, quat.k, quat.w];
        m.imu_angular_velocity = body_rate(t).into();
        m.imu_linear_acceleration = (r.transpose() * (accel + Vector3::new(0.0, 0.0, 9.81))).into();
        let raw = odometry.update(&m).com_velocity;
        let e = filtered.update(&m).clone();
        // Odometry is exact with the foot still; the slide adds its speed.
        let truth = raw + Vector3::new(slide_speed(t), 0.0, 0.0);
        let error = (e.com_velocity - truth).norm();
        if step < 10 {
            continue;
        }
        if t < start {
            still = still.max(error);
        } else {
            slipping_filter = slipping_filter.max(error);
            slipping_odometry = slipping_odometry.max((raw - truth).norm());
        }
        // The controller's base velocity stays odometry's (the contact model's).
        assert_eq!(e.v.rows(0, 3), odometry.estimate().v.rows(0, 3));
    }
    assert!(still < 1e-3, "filtered CoM velocity error with the foot still: {still} m/s");
    assert!(slipping_odometry > 0.29, "odometry's error in the slip: {slipping_odometry} m/s");
    assert!(
        slipping_filter < 0.06,
        "filtered CoM velocity error in the slip: {slipping_filter} m/s"
    );
}
