//! Task-space quantities the model crate does not give directly.

use nalgebra::Vector3;
use pointfoot_model::{Data, Model, dynamics as d};

/// The CoM's acceleration at zero joint acceleration, `J̇_com v` (world):
/// the mass-weighted classical accelerations of the body centres of mass.
/// Runs one RNEA velocity pass at `(q, v)`; `data.v` and `data.a` are left
/// from it (with the gravity offset in `data.a`, removed here).
pub fn com_acceleration_bias(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> Vector3<f64> {
    d::nonlinear_effects(model, data, q, v);
    com_acceleration_bias_from_pass(model, data)
}

/// [`com_acceleration_bias`] from a zero-acceleration pass already made
/// ([`d::compute_all_terms`] or [`d::nonlinear_effects`]): no pass of its own.
pub fn com_acceleration_bias_from_pass(model: &Model, data: &Data) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    let mut mass = 0.0;
    for i in 1..model.njoints() {
        let inertia = &model.inertias[i];
        if inertia.mass <= 0.0 {
            continue;
        }
        let c = inertia.com();
        let r = &data.o_m_i[i].rotation;
        let (vi, ai) = (&data.v[i], &data.a[i]);
        // RNEA's accelerations carry the universe's upward acceleration −g.
        let a_lin = ai.linear - r.transpose() * (-model.gravity);
        let vc = vi.linear + vi.angular.cross(&c);
        let ac = a_lin + ai.angular.cross(&c) + vi.angular.cross(&vc);
        sum += r * ac * inertia.mass;
        mass += inertia.mass;
    }
    if mass > 0.0 { sum / mass } else { sum }
}
