//! The start-up posture: the weight shift done while the harness still holds.
//!
//! Lifting a foot from rest with the CoM midway between two point feet
//! (0.14 m from the stance foot on Hume) lets the CoM fall towards the
//! lifted side at about 0.8 m/s by the first switch, and the first steps are
//! the widest of the walk. Right over the stance foot it is no better: the
//! first step lands at the no-overlap width and the CoM then falls from the
//! new stance foot. From rest at `d` from the stance foot the CoM reaches
//! `d cosh ωT` at the switch, `T` from lift-off; at `d ≈ w/4` (w the stance
//! width, `cosh ωT ≈ 2` on Hume) it reaches the midpoint moving towards the
//! new stance foot, as in the walk's own orbit. So the robot stands with its
//! first stance foot `lateral_offset` outside the CoM (its abduction) and
//! both feet under the CoM fore and aft (the hips), so nothing tips about the
//! line between the feet in dual support.

use nalgebra::Vector3;
use pointfoot_model::config::Robot;
use pointfoot_model::{Data, dynamics as d};
use pointfoot_plugins::Side;

use crate::reference::foot_index;

/// The role of actuator `k` (0 abduction, 1 hip, 2 knee) in actuator order:
/// abduction, hip, knee per leg, right leg first.
fn role(k: usize) -> usize {
    k % 3
}

/// CoM and feet `[right, left]` with the joints at `posture` (actuator
/// order) and the base at the origin, upright; `q` and `data` are scratch.
fn place(
    robot: &Robot,
    posture: &[f64],
    q: &mut [f64],
    data: &mut Data,
) -> (Vector3<f64>, [Vector3<f64>; 2]) {
    let model = &robot.model;
    for (k, &iq) in robot.q_index.iter().enumerate() {
        q[iq] = posture[k];
    }
    d::forward_kinematics(model, data, q);
    let com = d::center_of_mass(model, data);
    (com, robot.foot_frames.map(|f| d::frame_placement(model, data, f).translation))
}

/// CoM and feet `[right, left]` of the robot standing upright at the
/// origin with its joints at `posture` (actuator order).
pub fn com_and_feet(robot: &Robot, posture: &[f64]) -> (Vector3<f64>, [Vector3<f64>; 2]) {
    let mut data = Data::new(&robot.model);
    let mut q = pointfoot_model::configuration::neutral(&robot.model);
    place(robot, posture, &mut q, &mut data)
}

/// The nominal per-leg posture `[abduction, hip, knee]` adjusted so that,
/// with the torso upright, both feet are under the CoM in x and the `stance`
/// foot is `lateral_offset` outside it in y. Newton on forward kinematics
/// with a finite-difference Jacobian; `None` if it does not converge to
/// 0.1 mm within the joint limits.
pub fn start_posture(
    robot: &Robot,
    nominal: [f64; 3],
    stance: Side,
    lateral_offset: f64,
) -> Option<Vec<f64>> {
    let n = robot.config.actuators.len();
    if n != 6 {
        return None;
    }
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut q = pointfoot_model::configuration::neutral(model);
    let start: Vec<f64> = (0..n).map(|k| nominal[role(k)]).collect();
    // Where the stance foot goes relative to the CoM: outwards, on its own side.
    let side_offset = [0.0, stance.lateral_sign() * lateral_offset];
    let stance = foot_index(stance);
    // The unknowns (actuator, leg, axis): each hip moves its foot in x, the
    // stance abduction moves its foot in y.
    let unknowns: [(usize, usize, usize); 3] = [(1, 0, 0), (4, 1, 0), (3 * stance, stance, 1)];
    let residual = |posture: &[f64], q: &mut Vec<f64>, data: &mut Data| -> [f64; 3] {
        let (com, feet) = place(robot, posture, q, data);
        std::array::from_fn(|i| {
            let (_, leg, axis) = unknowns[i];
            let offset = if axis == 1 { side_offset[1] } else { 0.0 };
            com[axis] + offset - feet[leg][axis]
        })
    };
    let within = |posture: &[f64]| {
        posture.iter().zip(&robot.config.actuators).all(|(p, a)| {
            let [lo, hi] = a.position_limits;
            (lo..=hi).contains(p)
        })
    };
    let h = 1e-6;
    let norm = |r: &[f64; 3]| r.iter().map(|e| e * e).sum::<f64>();
    // First a Newton step per unknown on its own residual (each mostly moves
    // its own); where that fails, Newton on the 3 × 3 finite-difference
    // Jacobian. The residuals are coupled, since each hip moves the CoM with
    // its leg's mass as well as its own foot: on legs heavy against the body
    // the per-unknown steps diverge (the full step, halved until the
    // residual drops, does not).
    for coupled in [false, true] {
        let mut posture = start.clone();
        for _ in 0..20 {
            let r = residual(&posture, &mut q, &mut data);
            if r.iter().all(|e| e.abs() < 1e-4) {
                if within(&posture) {
                    return Some(posture);
                }
                break;
            }
            if !coupled {
                for (i, &(k, _, _)) in unknowns.iter().enumerate() {
                    let mut p = posture.clone();
                    p[k] += h;
                    let slope = (residual(&p, &mut q, &mut data)[i] - r[i]) / h;
                    if slope.abs() < 1e-9 {
                        break;
                    }
                    posture[k] -= r[i] / slope;
                }
                continue;
            }
            let mut jac = nalgebra::Matrix3::zeros();
            for (j, &(k, _, _)) in unknowns.iter().enumerate() {
                let mut p = posture.clone();
                p[k] += h;
                let rp = residual(&p, &mut q, &mut data);
                for i in 0..3 {
                    jac[(i, j)] = (rp[i] - r[i]) / h;
                }
            }
            let Some(step) = jac.lu().solve(&nalgebra::Vector3::from(r)) else { break };
            let mut scale = 1.0;
            loop {
                let mut p = posture.clone();
                for (j, &(k, _, _)) in unknowns.iter().enumerate() {
                    p[k] -= scale * step[j];
                }
                if norm(&residual(&p, &mut q, &mut data)) < norm(&r) || scale < 1e-3 {
                    posture = p;
                    break;
                }
                scale *= 0.5;
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hume_stands_with_its_right_foot_under_the_com_or_beside_it() {
        let robot =
            Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml"))
                .unwrap();
        let nominal = [0.0, (-25f64).to_radians(), 55f64.to_radians()];
        let p = start_posture(&robot, nominal, Side::Right, 0.0).unwrap();
        let (com, feet) = com_and_feet(&robot, &p);
        assert!((com.x - feet[0].x).abs() < 1e-3 && (com.x - feet[1].x).abs() < 1e-3);
        assert!((com.y - feet[0].y).abs() < 1e-3);
        // The left leg keeps its nominal abduction and knee; the right knee too.
        assert_eq!([p[2], p[3], p[5]], [nominal[2], nominal[0], nominal[2]]);
        assert!(p[0] > 0.1, "the right foot moved in under the body: {}", p[0]);
        let p = start_posture(&robot, nominal, Side::Left, 0.07).unwrap();
        let (com, [_, left]) = com_and_feet(&robot, &p);
        assert!((left.y - com.y - 0.07).abs() < 1e-3, "{} {}", left.y, com.y);
    }
}
