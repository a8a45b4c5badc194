//! The state estimator: base orientation and rate from the IMU, joint states
//! from the link encoders, base position by leg odometry (a foot in contact
//! stays where it touched down), base velocity by the accelerometer
//! corrected towards leg odometry ([`VelocityFilter`]), CoM and feet by
//! kinematics. Allocation-free after [`Estimator::new`].

use std::sync::Arc;

use nalgebra::{DVector, Matrix3, Matrix6xX, Quaternion, UnitQuaternion, Vector3};
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_plugins::HeightSurface;

/// What the hardware reports each tick. Joint arrays are in actuator order.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Hardware time stamp, s.
    pub time: f64,
    /// Link-side joint positions, rad.
    pub joint_position: Vec<f64>,
    /// Link-side joint velocities, rad/s.
    pub joint_velocity: Vec<f64>,
    /// Base orientation, base → world, as a quaternion (x, y, z, w).
    pub imu_orientation: [f64; 4],
    /// Base angular velocity in the base frame, rad/s.
    pub imu_angular_velocity: [f64; 3],
    /// Specific force at the IMU (the base origin) in the base frame, m/s²:
    /// acceleration minus gravity, so +g up at rest.
    pub imu_linear_acceleration: [f64; 3],
    /// Contact switches of the right and left foot.
    pub foot_contact: [bool; 2],
    /// A rig (a simulated robot's harness) is still moving the robot to
    /// where it holds it: walking must not start before it is there.
    pub harness_moving: bool,
}

impl Measurement {
    /// A measurement sized for `n` actuators, at rest, upright, feet on the ground.
    pub fn zeros(n: usize) -> Self {
        Measurement {
            time: 0.0,
            joint_position: vec![0.0; n],
            joint_velocity: vec![0.0; n],
            imu_orientation: [0.0, 0.0, 0.0, 1.0],
            imu_angular_velocity: [0.0; 3],
            imu_linear_acceleration: [0.0, 0.0, GRAVITY],
            foot_contact: [true, true],
            harness_moving: false,
        }
    }
}

/// The estimated robot state, in the model's conventions.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub time: f64,
    /// Configuration `[p, quat (x, y, z, w), joints]` (model order).
    pub q: DVector<f64>,
    /// Velocity `[v, ω (base frame), joint rates]` (model order).
    pub v: DVector<f64>,
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    /// World positions of the right and left foot.
    pub feet: [Vector3<f64>; 2],
    pub contact: [bool; 2],
    /// The ground's normal force on each foot as the joint torques tell it,
    /// N (quasi-static: `J_legᵀ F = g_leg − τ_leg`, BRIEF §3's reaction
    /// estimate on one leg), from [`Estimator::update_loads`]. A foot
    /// switch needs its threshold; this sees a foot touch long before.
    pub foot_load: [f64; 2],
    /// A foot in contact whose odometry the velocity filter rejected this
    /// tick (it slides, or its impact rings): the filter's slip detector.
    pub slipping: [bool; 2],
}

/// Standard gravity, m/s² (the accelerometer reads +g up at rest).
const GRAVITY: f64 = 9.81;

/// The base velocity filter: the accelerometer's specific force, rotated to
/// the world and integrated, corrected towards leg odometry (a
/// complementary filter with an accelerometer bias state). Leg odometry
/// alone takes a slipping stance foot for a moving base: on μ 0.2 ground its
/// CoM velocity error was 0.09 m/s RMS against 0.015 on dry ground, and the
/// planner placed its footsteps on that. Here a foot whose odometry differs
/// from the integrated velocity by more than `gate` is not trusted (it
/// slips, or its impact rings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFilter {
    /// Rate at which the velocity moves towards leg odometry, 1/s: odometry
    /// rules below it, the accelerometer above.
    pub correction_rate: f64,
    /// Rate at which the accelerometer bias follows the odometry, 1/s²
    /// (the loop's natural frequency squared).
    pub bias_rate: f64,
    /// Largest odometry-minus-filter velocity a foot may show and still
    /// correct the filter, m/s.
    pub gate: f64,
    /// After this long with every foot in contact gated out, they are
    /// trusted again, s: a wrong filter state must not lock odometry out.
    pub recovery: f64,
}

impl Default for VelocityFilter {
    fn default() -> Self {
        VelocityFilter { correction_rate: 10.0, bias_rate: 1.0, gate: 0.05, recovery: 0.05 }
    }
}

/// The filter's state: base velocity (world) and accelerometer bias (base frame).
#[derive(Debug, Clone, Copy, Default)]
struct FilterState {
    velocity: Vector3<f64>,
    bias: Vector3<f64>,
    /// Robot time every foot in contact has been gated out, s.
    gated: f64,
    started: bool,
}

/// Leg-odometry estimator over a bound robot.
#[derive(Debug, Clone)]
pub struct Estimator {
    robot: Robot,
    data: Data,
    jac: Matrix6xX<f64>,
    estimate: Estimate,
    /// Where each foot in contact touched down; `None` in the air.
    anchors: [Option<Vector3<f64>>; 2],
    initialised: bool,
    /// The ground, when known: a foot that touches down is anchored on it.
    /// Without it each landing foot is anchored where it first touched,
    /// before it sinks into the ground under load, and the height drifts up
    /// by that sinking every step (about 1 mm per step on Hume).
    ground: Option<Arc<dyn HeightSurface>>,
    /// Each leg's `J_legᵀ` (its three actuators' columns of the foot's
    /// linear Jacobian), from the kinematics pass of [`Estimator::update`].
    leg_jt: [Matrix3<f64>; 2],
    /// `None`: the base velocity is leg odometry's alone.
    filter: Option<VelocityFilter>,
    state: FilterState,
    /// Filtered minus leg odometry's base velocity this tick (world).
    correction: Vector3<f64>,
}

impl Estimator {
    pub fn new(robot: Robot) -> Self {
        let (nq, nv) = (robot.model.nq, robot.model.nv);
        let data = Data::new(&robot.model);
        let mut q = DVector::zeros(nq);
        q[6] = 1.0;
        Estimator {
            jac: Matrix6xX::zeros(nv),
            estimate: Estimate {
                time: 0.0,
                q,
                v: DVector::zeros(nv),
                com: Vector3::zeros(),
                com_velocity: Vector3::zeros(),
                feet: [Vector3::zeros(); 2],
                contact: [false; 2],
                foot_load: [0.0; 2],
                slipping: [false; 2],
            },
            anchors: [None; 2],
            initialised: false,
            ground: None,
            leg_jt: [Matrix3::zeros(); 2],
            filter: Some(VelocityFilter::default()),
            state: FilterState::default(),
            correction: Vector3::zeros(),
            robot,
            data,
        }
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The ground model (world heights); touchdowns are anchored on it from now on.
    pub fn set_ground(&mut self, ground: Option<Arc<dyn HeightSurface>>) {
        self.ground = ground;
    }

    /// The base velocity filter (`None`: leg odometry alone).
    pub fn set_velocity_filter(&mut self, filter: Option<VelocityFilter>) {
        self.filter = filter;
        self.state = FilterState::default();
    }

    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// Forgets the base position: the next update puts the lowest foot on the ground plane z = 0.
    /// Positions are of the foot centres (spheres of the robot's foot radius),
    /// so a foot on flat ground at z = 0 has its centre at z = radius.
    pub fn reset(&mut self) {
        self.initialised = false;
        self.anchors = [None; 2];
        self.state = FilterState { bias: self.state.bias, ..FilterState::default() };
    }

    /// Folds one measurement into the estimate. The caller checks lengths and
    /// finiteness once, at the edge; here they are trusted.
    pub fn update(&mut self, m: &Measurement) -> &Estimate {
        let model = &self.robot.model;
        let dt = m.time - self.estimate.time;
        let e = &mut self.estimate;
        e.time = m.time;
        let quat = UnitQuaternion::new_normalize(Quaternion::new(
            m.imu_orientation[3],
            m.imu_orientation[0],
            m.imu_orientation[1],
            m.imu_orientation[2],
        ));
        let c = quat.quaternion().coords;
        for k in 0..4 {
            e.q[3 + k] = c[k];
        }
        for k in 0..3 {
            e.v[3 + k] = m.imu_angular_velocity[k];
            e.v[k] = 0.0;
        }
        for (k, (&iq, &iv)) in self.robot.q_index.iter().zip(&self.robot.v_index).enumerate() {
            e.q[iq] = m.joint_position[k];
            e.v[iv] = m.joint_velocity[k];
        }
        // Feet relative to the base, with zero base translation and linear velocity.
        let base = Vector3::new(e.q[0], e.q[1], e.q[2]);
        for k in 0..3 {
            e.q[k] = 0.0;
        }
        d::compute_joint_jacobians(model, &mut self.data, e.q.as_slice());
        let mut rel = [Vector3::zeros(); 2];
        let mut rel_vel = [Vector3::zeros(); 2];
        for (side, &frame) in self.robot.foot_frames.iter().enumerate() {
            rel[side] = d::frame_placement(model, &self.data, frame).translation;
            d::frame_jacobian(model, &self.data, frame, &mut self.jac);
            rel_vel[side] = self.jac.fixed_rows::<3>(0) * &e.v;
            let leg = self.robot.v_index.iter().skip(3 * side).take(3);
            for (r, &iv) in leg.enumerate() {
                for c in 0..3 {
                    self.leg_jt[side][(r, c)] = self.jac[(c, iv)];
                }
            }
        }
        let radius = self.robot.config.feet.radius;
        if !self.initialised {
            // Start with the base above the origin and the lowest foot on the ground z = 0.
            let lowest = rel[0].z.min(rel[1].z);
            let start = Vector3::new(0.0, 0.0, radius - lowest);
            for side in 0..2 {
                self.anchors[side] = m.foot_contact[side].then(|| start + rel[side]);
            }
            set_base(&mut self.estimate, start);
            self.initialised = true;
        } else {
            let rotation = *quat.to_rotation_matrix().matrix();
            let (mut p_sum, mut n) = (Vector3::zeros(), 0.0);
            let mut odometry = [None; 2];
            // Touching down from the air (a harness let the robot down): the
            // ground under the first foot is z = 0 again, x and y carry on.
            let airborne = self.anchors.iter().all(Option::is_none);
            let mut base = base;
            if airborne && let Some(side) = (0..2).find(|&s| m.foot_contact[s]) {
                base.z = radius - rel[side].z;
            }
            for side in 0..2 {
                if m.foot_contact[side] {
                    let anchor = *self.anchors[side].get_or_insert_with(|| {
                        let mut a = base + rel[side];
                        if let Some(g) = &self.ground {
                            a.z = g.height(a.x, a.y) + radius;
                        }
                        a
                    });
                    p_sum += anchor - rel[side];
                    // A still foot: the base moves at −rel_vel (world).
                    odometry[side] = Some(-rel_vel[side]);
                    n += 1.0;
                } else {
                    self.anchors[side] = None;
                }
            }
            let velocity = if n > 0.0 {
                set_base(&mut self.estimate, p_sum / n);
                let accel = Vector3::from(m.imu_linear_acceleration);
                let [raw, filtered] = filter_velocity(
                    self.filter,
                    &mut self.state,
                    &odometry,
                    &rotation,
                    accel,
                    dt,
                    &mut self.estimate.slipping,
                );
                self.correction = filtered - raw;
                raw
            } else {
                // No foot on the ground: hold the last position (a harness holds the robot).
                set_base(&mut self.estimate, base);
                self.state.started = false;
                self.correction = Vector3::zeros();
                self.estimate.slipping = [false; 2];
                Vector3::zeros()
            };
            // The controller's base velocity stays leg odometry's: its
            // contact model holds the stance foot still (`J_c v = 0`).
            let vb = rotation.transpose() * velocity;
            for k in 0..3 {
                self.estimate.v[k] = vb[k];
            }
        }
        let e = &mut self.estimate;
        e.contact = m.foot_contact;
        let p = Vector3::new(e.q[0], e.q[1], e.q[2]);
        for side in 0..2 {
            e.feet[side] = p + rel[side];
        }
        // The CoM from the pass above (base orientation set, translation
        // zero): a translation of the base moves it rigidly, and its Jacobian
        // does not depend on it, so there is no second kinematics pass.
        d::com_jacobian(model, &mut self.data);
        e.com = self.data.com + p;
        // The base's translation moves the CoM one for one: the filtered base
        // velocity's CoM velocity is odometry's plus the filter's correction.
        e.com_velocity = d::com_velocity(&mut self.data, e.v.as_slice()) + self.correction;
        &self.estimate
    }
}

/// The base's world velocity this tick, `[leg odometry, filtered]`, from the
/// feet in contact's odometry (`Some` per foot in contact, at least one),
/// the IMU's rotation and specific force, and the time since the last tick;
/// `slipping` gets the feet it rejected.
fn filter_velocity(
    filter: Option<VelocityFilter>,
    s: &mut FilterState,
    odometry: &[Option<Vector3<f64>>; 2],
    rotation: &Matrix3<f64>,
    accel: Vector3<f64>,
    dt: f64,
    slipping: &mut [bool; 2],
) -> [Vector3<f64>; 2] {
    *slipping = [false; 2];
    let (mut sum, mut n) = (Vector3::zeros(), 0.0);
    for v in odometry.iter().flatten() {
        sum += v;
        n += 1.0;
    }
    let mean = sum / n;
    let (Some(f), true) = (filter, dt > 0.0 && dt < 0.05) else {
        s.started = false;
        return [mean; 2];
    };
    if !s.started {
        s.velocity = mean;
        s.started = true;
        s.gated = 0.0;
        return [mean; 2];
    }
    let gravity = Vector3::new(0.0, 0.0, -GRAVITY);
    s.velocity += (rotation * (accel - s.bias) + gravity) * dt;
    let trust_all = s.gated >= f.recovery;
    let (mut sum, mut n) = (Vector3::zeros(), 0.0);
    for (side, v) in odometry.iter().enumerate() {
        let Some(v) = v else { continue };
        let innovation = v - s.velocity;
        if trust_all || innovation.norm() <= f.gate {
            sum += innovation;
            n += 1.0;
        } else {
            slipping[side] = true;
        }
    }
    if n > 0.0 {
        let innovation = sum / n;
        s.velocity += innovation * (f.correction_rate * dt).min(1.0);
        s.bias -= rotation.transpose() * innovation * (f.bias_rate * dt);
        s.gated = 0.0;
    } else {
        s.gated += dt;
    }
    [mean, s.velocity]
}

impl Estimator {
    /// The foot loads of the last [`Estimator::update`]'s configuration for
    /// the joint torques `torque` (actuator order; the last command). One
    /// gravity pass; the leg Jacobians are the update's.
    pub fn update_loads(&mut self, torque: &[f64]) {
        let e = &mut self.estimate;
        let g = d::gravity(&self.robot.model, &mut self.data, e.q.as_slice());
        for side in 0..2 {
            // g − τ on the leg's three actuators.
            let mut rhs = Vector3::zeros();
            let leg = self.robot.v_index.iter().zip(torque).skip(3 * side).take(3);
            for (r, (&iv, &tau)) in leg.enumerate() {
                rhs[r] = g[iv] - tau;
            }
            e.foot_load[side] = self.leg_jt[side].try_inverse().map_or(0.0, |inv| (inv * rhs).z);
        }
    }
}

fn set_base(e: &mut Estimate, p: Vector3<f64>) {
    for k in 0..3 {
        e.q[k] = p[k];
    }
}
