//! Identities every correct rigid-body implementation satisfies, on random
//! states of Hume and of a generated tree with prismatic, continuous and fixed
//! joints, unaligned axes and full inertia tensors, with and without an
//! armature on its joints.
//!
//! Tolerances: algebraic identities hold to 1e-9 relative (they are exact up
//! to rounding); checks against central finite differences with step 1e-6
//! (truncation ~1e-12, rounding ~1e-10) hold to 1e-6 relative.

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use pointfoot_model::configuration::{difference, integrate, random_configuration};
use pointfoot_model::dynamics as d;
use pointfoot_model::spatial::log_so3;
use pointfoot_model::{Data, Model, model_from_urdf_str};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EXACT: f64 = 1e-9;
const FD: f64 = 1e-6;
const EPS: f64 = 1e-6;

fn hume() -> Model {
    model_from_urdf_str(include_str!("../../deploy/robots/hume/hume.urdf"), "hume.urdf").unwrap()
}

fn tree() -> Model {
    model_from_urdf_str(include_str!("fixtures/random_tree.urdf"), "random_tree.urdf").unwrap()
}

struct State {
    q: Vec<f64>,
    v: Vec<f64>,
    tau: Vec<f64>,
}

fn random_state(model: &Model, seed: u64) -> State {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let q = random_configuration(model, || rng.random::<f64>());
    let v = (0..model.nv).map(|_| rng.random_range(-2.0..2.0)).collect();
    let tau = (0..model.nv).map(|_| rng.random_range(-20.0..20.0)).collect();
    State { q, v, tau }
}

/// `|a − b|∞ / max(|b|∞, 1)`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

fn shifted(model: &Model, q: &[f64], v: &[f64], t: f64) -> Vec<f64> {
    let mut out = vec![0.0; model.nq];
    integrate(model, q, v, t, &mut out);
    out
}

/// The tree with an armature on every 1-DoF joint (a geared motor's
/// reflected rotor inertia), of the order of the bodies' own inertias, so
/// every identity below also holds with it.
fn tree_with_armature() -> Model {
    let mut model = tree();
    model.name.push_str("+armature");
    for i in 2..model.njoints() {
        model.set_armature(i, 0.004 * i as f64);
    }
    model
}

fn models() -> [Model; 3] {
    [hume(), tree(), tree_with_armature()]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn rnea_inverts_aba(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            let mut data = Data::new(&model);
            let ddq = d::aba(&model, &mut data, &s.q, &s.v, &s.tau).clone();
            let tau = d::rnea(&model, &mut data, &s.q, &s.v, ddq.as_slice()).clone();
            prop_assert!(rel(tau.as_slice(), &s.tau) <= EXACT, "{}: {}", model.name, rel(tau.as_slice(), &s.tau));
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_and_matches_rnea(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            let mut data = Data::new(&model);
            let m = d::crba(&model, &mut data, &s.q).clone();
            prop_assert!(rel(m.as_slice(), m.transpose().as_slice()) <= 1e-14);
            prop_assert!(m.clone().cholesky().is_some(), "{}: M not positive definite", model.name);
            let b = d::nonlinear_effects(&model, &mut data, &s.q, &s.v).clone();
            for k in 0..model.nv {
                let mut e = vec![0.0; model.nv];
                e[k] = 1.0;
                let col = d::rnea(&model, &mut data, &s.q, &s.v, &e) - &b;
                prop_assert!(rel(col.as_slice(), m.column(k).as_slice()) <= EXACT);
            }
            // M⁻¹ through the sparse factorisation.
            let minv = d::minv(&model, &mut data, &s.q).clone();
            let eye = DMatrix::<f64>::identity(model.nv, model.nv);
            prop_assert!(rel((&m * &minv).as_slice(), eye.as_slice()) <= EXACT);
            // ABA = M⁻¹ (τ − b).
            let ddq = d::aba(&model, &mut data, &s.q, &s.v, &s.tau).clone();
            let expected = &minv * (DVector::from_vec(s.tau.clone()) - &b);
            prop_assert!(rel(ddq.as_slice(), expected.as_slice()) <= EXACT);
        }
    }

    #[test]
    fn jacobians_match_finite_differences_of_kinematics(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            let mut data = Data::new(&model);
            let (qp, qm) = (shifted(&model, &s.q, &s.v, EPS), shifted(&model, &s.q, &s.v, -EPS));
            let mut jac = Matrix6xX::zeros(model.nv);
            let mut jac_p = Matrix6xX::zeros(model.nv);
            let mut jac_m = Matrix6xX::zeros(model.nv);
            let v = DVector::from_vec(s.v.clone());
            for frame in 0..model.frames.len() {
                d::forward_kinematics(&model, &mut data, &qp);
                let xp = d::frame_placement(&model, &data, frame);
                d::forward_kinematics(&model, &mut data, &qm);
                let xm = d::frame_placement(&model, &data, frame);
                d::compute_joint_jacobians(&model, &mut data, &s.q);
                d::frame_jacobian(&model, &data, frame, &mut jac);
                let jv = &jac * &v;
                let lin_fd = (xp.translation - xm.translation) / (2.0 * EPS);
                let ang_fd = log_so3(&(xp.rotation * xm.rotation.transpose())) / (2.0 * EPS);
                let fd = [lin_fd.as_slice(), ang_fd.as_slice()].concat();
                prop_assert!(rel(jv.as_slice(), &fd) <= FD, "{} frame {frame}: {}", model.name, rel(jv.as_slice(), &fd));
                // The velocity pass gives the same twist.
                d::forward_kinematics_velocity(&model, &mut data, &s.q, &s.v);
                let tw = d::frame_velocity(&model, &data, frame).to_vector();
                prop_assert!(rel(tw.as_slice(), jv.as_slice()) <= EXACT);
                // J̇ v = d/dt (J(q(t)) v) along q(t) = q ⊕ t v (q̈ = 0).
                d::compute_joint_jacobians(&model, &mut data, &qp);
                d::frame_jacobian(&model, &data, frame, &mut jac_p);
                d::compute_joint_jacobians(&model, &mut data, &qm);
                d::frame_jacobian(&model, &data, frame, &mut jac_m);
                let jdv_fd = (&jac_p * &v - &jac_m * &v) / (2.0 * EPS);
                let bias = d::frame_acceleration_bias(&model, &mut data, &s.q, &s.v, frame).to_vector();
                prop_assert!(rel(bias.as_slice(), jdv_fd.as_slice()) <= FD, "{} frame {frame}", model.name);
                // The same bias read off the fused control-tick pass.
                d::compute_all_terms(&model, &mut data, &s.q, &s.v);
                let fused = d::frame_acceleration_bias_from_pass(&model, &data, frame).to_vector();
                prop_assert!(rel(fused.as_slice(), bias.as_slice()) <= EXACT, "{} frame {frame}", model.name);
            }
        }
    }

    #[test]
    fn com_jacobian_matches_finite_differences(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            let mut data = Data::new(&model);
            let com_at = |data: &mut Data, q: &[f64]| {
                d::forward_kinematics(&model, data, q);
                d::center_of_mass(&model, data)
            };
            let fd: Vector3<f64> = (com_at(&mut data, &shifted(&model, &s.q, &s.v, EPS))
                - com_at(&mut data, &shifted(&model, &s.q, &s.v, -EPS)))
                / (2.0 * EPS);
            d::compute_joint_jacobians(&model, &mut data, &s.q);
            d::com_jacobian(&model, &mut data);
            let cv = d::com_velocity(&mut data, &s.v);
            prop_assert!(rel(cv.as_slice(), fd.as_slice()) <= FD);
        }
    }

    /// d/dt (½ vᵀ M v + U) = vᵀ τ when v̇ = ABA(q, v, τ): the q-derivative by
    /// central differences along q ⊕ t v, the v-derivative exactly (vᵀ M v̇).
    #[test]
    fn energy_rate_equals_power(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            let mut data = Data::new(&model);
            let energy = |data: &mut Data, q: &[f64]| {
                d::kinetic_energy(&model, data, q, &s.v) + d::potential_energy(&model, data, q)
            };
            let de_dq = (energy(&mut data, &shifted(&model, &s.q, &s.v, EPS))
                - energy(&mut data, &shifted(&model, &s.q, &s.v, -EPS)))
                / (2.0 * EPS);
            let ddq = d::aba(&model, &mut data, &s.q, &s.v, &s.tau).clone();
            let m = d::crba(&model, &mut data, &s.q).clone();
            // M⁻¹ from the mass matrix already there is M's inverse.
            let minv = d::minv_from_mass_matrix(&model, &mut data).clone();
            prop_assert!((&m * &minv - DMatrix::<f64>::identity(model.nv, model.nv)).amax() <= EXACT * m.amax());
            let v = DVector::from_vec(s.v.clone());
            let rate = de_dq + v.dot(&(&m * &ddq));
            let power = v.dot(&DVector::from_vec(s.tau.clone()));
            prop_assert!((rate - power).abs() <= FD * power.abs().max(1.0), "{}: {rate} vs {power}", model.name);
        }
    }

    #[test]
    fn integrate_and_difference_are_inverse(seed in any::<u64>()) {
        for model in models() {
            let s = random_state(&model, seed);
            // Keep the rotation below π so the logarithm is the same branch.
            let v: Vec<f64> = s.v.iter().map(|x| x * 0.5).collect();
            let q1 = shifted(&model, &s.q, &v, 1.0);
            let mut back = vec![0.0; model.nv];
            difference(&model, &s.q, &q1, &mut back);
            prop_assert!(rel(&back, &v) <= EXACT, "{}: {back:?} vs {v:?}", model.name);
            let q2 = shifted(&model, &s.q, &back, 1.0);
            prop_assert!(rel(&q2, &q1) <= EXACT);
        }
    }
}

/// The standing pose of the brief: about 23.4 kg with the CoM 0.85-0.9 m above the feet.
#[test]
fn hume_matches_the_published_figures() {
    let model = hume();
    assert!((model.total_mass() - 23.3612).abs() < 1e-12);
    let mut q = pointfoot_model::configuration::neutral(&model);
    for side in ["l", "r"] {
        q[model.joints[model.joint_id(&format!("{side}_hip")).unwrap()].idx_q] =
            -25f64.to_radians();
        q[model.joints[model.joint_id(&format!("{side}_knee")).unwrap()].idx_q] =
            55f64.to_radians();
    }
    let mut data = Data::new(&model);
    d::forward_kinematics(&model, &mut data, &q);
    let com = d::center_of_mass(&model, &mut data);
    let foot = d::frame_placement(&model, &data, model.frame_id("r_foot").unwrap()).translation;
    let height = com.z - foot.z;
    assert!((0.85..=0.9).contains(&height), "CoM height above the feet {height}");
    // Feet are level and symmetric about the sagittal plane.
    let left = d::frame_placement(&model, &data, model.frame_id("l_foot").unwrap()).translation;
    assert!((left.z - foot.z).abs() < 1e-12 && (left.y + foot.y).abs() < 1e-12);
}

/// The stick figure is rigid: a segment that ends at a revolute joint joins
/// two points of one body (the joint's origin is fixed in its parent's
/// body), so its length is the same in every configuration (a prismatic
/// joint's origin slides: its segment is left out); the ends are the
/// joint origins.
#[test]
fn skeleton_segments_keep_their_lengths() {
    for model in [hume(), tree()] {
        let mut data = Data::new(&model);
        let sliding = |k: usize| {
            k + 2 < model.njoints()
                && matches!(model.joints[k + 2].kind, pointfoot_model::JointKind::Prismatic { .. })
        };
        let lengths = |data: &Data| -> Vec<f64> {
            d::skeleton(&model, data)
                .iter()
                .enumerate()
                .filter(|(k, _)| !sliding(*k))
                .map(|(_, [a, b])| (Vector3::from(*a) - Vector3::from(*b)).norm())
                .collect()
        };
        let q0 = random_state(&model, 0).q;
        d::forward_kinematics(&model, &mut data, &q0);
        d::update_frame_placements(&model, &mut data);
        let reference = lengths(&data);
        let operational = model
            .frames
            .iter()
            .filter(|f| {
                use pointfoot_model::FrameKind::{FixedJoint, Operational};
                f.parent_joint > 0 && matches!(f.kind, FixedJoint | Operational)
            })
            .count();
        let segments = d::skeleton(&model, &data).len();
        assert_eq!(segments, model.njoints() - 2 + operational);
        assert_eq!(reference.len(), segments - (0..segments).filter(|&k| sliding(k)).count());
        assert!(reference.len() >= 4);
        for seed in 1..20 {
            let q = random_state(&model, seed).q;
            d::forward_kinematics(&model, &mut data, &q);
            d::update_frame_placements(&model, &mut data);
            let segments = d::skeleton(&model, &data);
            for (i, [_, end]) in segments.iter().take(model.njoints() - 2).enumerate() {
                assert_eq!(*end, <[f64; 3]>::from(data.o_m_i[i + 2].translation));
            }
            let now = lengths(&data);
            assert!(
                rel(&now, &reference) < EXACT,
                "{model:?}: {now:?} against {reference:?}",
                model = model.name
            );
        }
    }
}
