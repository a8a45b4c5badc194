//! The configuration manifold SE(3) × Rⁿ: integrate, difference, neutral and
//! random configurations, and validation of user-supplied states.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::error::StateError;
use crate::model::{JointKind, Model};
use crate::spatial::{Motion, Se3, exp_se3, log_se3};

/// The neutral configuration: base at the origin with identity orientation, joints at 0.
pub fn neutral(model: &Model) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    for j in model.joints.iter().skip(1) {
        if j.kind == JointKind::FreeFlyer {
            q[j.idx_q + 6] = 1.0;
        }
    }
    q
}

fn base_placement(q: &[f64]) -> (Se3, UnitQuaternion<f64>) {
    let quat = UnitQuaternion::new_normalize(Quaternion::new(q[6], q[3], q[4], q[5]));
    let x = Se3::new(*quat.to_rotation_matrix().matrix(), Vector3::new(q[0], q[1], q[2]));
    (x, quat)
}

/// `q ⊕ v·dt` into `out`: the base moves by the SE(3) exponential of its body
/// twist (as Pinocchio's free flyer), the joints by plain addition.
pub fn integrate(model: &Model, q: &[f64], v: &[f64], dt: f64, out: &mut [f64]) {
    for j in model.joints.iter().skip(1) {
        let (iq, iv) = (j.idx_q, j.idx_v);
        match j.kind {
            JointKind::FreeFlyer => {
                let (x0, quat0) = base_placement(&q[iq..iq + 7]);
                let step = Motion {
                    linear: Vector3::new(v[iv], v[iv + 1], v[iv + 2]) * dt,
                    angular: Vector3::new(v[iv + 3], v[iv + 4], v[iv + 5]) * dt,
                };
                let dx = exp_se3(&step);
                let x1 = x0.compose(&dx);
                let dq = UnitQuaternion::from_scaled_axis(step.angular);
                let quat1 = quat0 * dq;
                out[iq..iq + 3].copy_from_slice(x1.translation.as_slice());
                let c = quat1.renormalize_fast_and_get();
                out[iq + 3] = c.i;
                out[iq + 4] = c.j;
                out[iq + 5] = c.k;
                out[iq + 6] = c.w;
            }
            _ => out[iq] = q[iq] + v[iv] * dt,
        }
    }
}

trait Renormalize {
    fn renormalize_fast_and_get(self) -> Quaternion<f64>;
}

impl Renormalize for UnitQuaternion<f64> {
    fn renormalize_fast_and_get(mut self) -> Quaternion<f64> {
        self.renormalize_fast();
        *self.quaternion()
    }
}

/// `q1 ⊖ q0` into `out` (length nv): the velocity that takes `q0` to `q1` in unit time.
pub fn difference(model: &Model, q0: &[f64], q1: &[f64], out: &mut [f64]) {
    for j in model.joints.iter().skip(1) {
        let (iq, iv) = (j.idx_q, j.idx_v);
        match j.kind {
            JointKind::FreeFlyer => {
                let (x0, _) = base_placement(&q0[iq..iq + 7]);
                let (x1, _) = base_placement(&q1[iq..iq + 7]);
                let d = log_se3(&x0.inverse_compose(&x1));
                out[iv..iv + 3].copy_from_slice(d.linear.as_slice());
                out[iv + 3..iv + 6].copy_from_slice(d.angular.as_slice());
            }
            _ => out[iv] = q1[iq] - q0[iq],
        }
    }
}

/// Checks lengths and finiteness of a state vector.
pub fn check_vector(field: &'static str, x: &[f64], expected: usize) -> Result<(), StateError> {
    if x.len() != expected {
        return Err(StateError::Length { field, expected, got: x.len() });
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(StateError::NonFinite { field, index, value });
    }
    Ok(())
}

/// Checks a configuration: length, finiteness and a unit base quaternion (within 1e-6).
pub fn check_configuration(model: &Model, q: &[f64]) -> Result<(), StateError> {
    check_vector("q", q, model.nq)?;
    for j in model.joints.iter().skip(1) {
        if j.kind == JointKind::FreeFlyer {
            let quat = &q[j.idx_q + 3..j.idx_q + 7];
            let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-6 {
                return Err(StateError::Quaternion { norm });
            }
        }
    }
    Ok(())
}

/// A random configuration from uniform samples `u ∈ [0, 1)` drawn by `sample`:
/// uniform base orientation, base position in a unit box, joints uniform
/// within their limits (or [−π, π] where unlimited).
pub fn random_configuration(model: &Model, mut sample: impl FnMut() -> f64) -> Vec<f64> {
    let mut q = vec![0.0; model.nq];
    for j in model.joints.iter().skip(1) {
        let iq = j.idx_q;
        match j.kind {
            JointKind::FreeFlyer => {
                for k in 0..3 {
                    q[iq + k] = 2.0 * sample() - 1.0;
                }
                // Shoemake's uniform quaternion.
                let (u1, u2, u3) =
                    (sample(), sample() * std::f64::consts::TAU, sample() * std::f64::consts::TAU);
                let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                q[iq + 3] = a * u2.sin();
                q[iq + 4] = a * u2.cos();
                q[iq + 5] = b * u3.sin();
                q[iq + 6] = b * u3.cos();
            }
            _ => {
                let (lo, hi) = match j.limits {
                    Some(l) if l.lower.is_finite() && l.upper.is_finite() && l.upper > l.lower => {
                        (l.lower, l.upper)
                    }
                    _ => (-std::f64::consts::PI, std::f64::consts::PI),
                };
                q[iq] = lo + (hi - lo) * sample();
            }
        }
    }
    q
}
