//! Contact force laws behind a small trait, so a stiffer or implicit model
//! can replace the default without touching the simulator.

use nalgebra::Vector3;

use crate::config::ContactConfig;
use crate::terrain::ContactGeometry;

/// Per-foot memory of a contact law (the friction anchor).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactState {
    /// Where the foot stuck, world; `None` while not in contact.
    pub anchor: Option<Vector3<f64>>,
}

/// The force the terrain puts on a foot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Total force on the foot, world, N.
    pub force: Vector3<f64>,
    /// Normal component, N (≥ 0: a contact never pulls).
    pub normal_force: f64,
    /// Whether friction is at the cone limit (sliding).
    pub slipping: bool,
}

/// A contact force law: from the geometry and the contact-point velocity to a
/// force, updating the foot's persistent state. Called once per physics step.
pub trait ContactModel: Send + Sync + std::fmt::Debug {
    fn force(
        &self,
        geometry: &ContactGeometry,
        velocity: &Vector3<f64>,
        state: &mut ContactState,
    ) -> ContactForce;
}

/// Hunt-Crossley normal force `k δⁿ (1 + 3/2 α δ̇)`, clamped at zero so it
/// never pulls, and dissipating on impact (the coefficient of restitution
/// falls with impact speed as `1 − α v` for small α v); Coulomb friction by
/// an anchor spring-damper that holds until `|f_t| = μ f_n`, beyond which the
/// anchor is dragged so the force stays on the cone (slip).
#[derive(Debug, Clone, PartialEq)]
pub struct HuntCrossleyCoulomb {
    pub stiffness: f64,
    pub exponent: f64,
    pub dissipation: f64,
    pub tangential_stiffness: f64,
    pub tangential_damping: f64,
}

impl HuntCrossleyCoulomb {
    pub fn new(cfg: &ContactConfig) -> Self {
        Self {
            stiffness: cfg.stiffness,
            exponent: cfg.exponent,
            dissipation: cfg.dissipation,
            tangential_stiffness: cfg.tangential_stiffness,
            tangential_damping: cfg.tangential_damping,
        }
    }
}

impl ContactModel for HuntCrossleyCoulomb {
    fn force(
        &self,
        g: &ContactGeometry,
        velocity: &Vector3<f64>,
        state: &mut ContactState,
    ) -> ContactForce {
        let n = g.normal;
        let penetration_rate = -n.dot(velocity);
        let elastic = self.stiffness * g.depth.powf(self.exponent);
        let normal_force = (elastic * (1.0 + 1.5 * self.dissipation * penetration_rate)).max(0.0);
        let anchor = *state.anchor.get_or_insert(g.point);
        let mut e = g.point - anchor;
        e -= n * n.dot(&e);
        let vt = velocity - n * n.dot(velocity);
        let mut ft = -e * self.tangential_stiffness - vt * self.tangential_damping;
        let limit = g.friction * normal_force;
        let magnitude = ft.norm();
        let slipping = magnitude > limit;
        if slipping {
            ft = if magnitude > 0.0 { ft * (limit / magnitude) } else { Vector3::zeros() };
            // Re-anchor so that the spring alone sits on the cone: the foot slides.
            let mut a = g.point + ft / self.tangential_stiffness;
            a -= n * n.dot(&(a - g.point));
            state.anchor = Some(a);
        }
        ContactForce { force: n * normal_force + ft, normal_force, slipping }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> HuntCrossleyCoulomb {
        HuntCrossleyCoulomb::new(&ContactConfig::default())
    }

    fn geom(depth: f64) -> ContactGeometry {
        ContactGeometry {
            depth,
            normal: Vector3::z(),
            point: Vector3::new(0.0, 0.0, -depth),
            friction: 0.5,
        }
    }

    #[test]
    fn normal_force_never_pulls_and_dissipates() {
        let l = law();
        let mut s = ContactState::default();
        let still = l.force(&geom(1e-3), &Vector3::zeros(), &mut s);
        assert!((still.normal_force - 5e6 * 1e-3f64.powf(1.5)).abs() < 1e-9);
        // Fast separation: the damping term would pull; the law clamps at zero.
        let mut s = ContactState::default();
        let leaving = l.force(&geom(1e-3), &Vector3::new(0.0, 0.0, 10.0), &mut s);
        assert!(leaving.normal_force.abs() < 1e-300 && leaving.force.norm() < 1e-300);
        // Compressing is stiffer than releasing at the same depth: loss on impact.
        let mut s = ContactState::default();
        let into = l.force(&geom(1e-3), &Vector3::new(0.0, 0.0, -0.1), &mut s).normal_force;
        let mut s = ContactState::default();
        let out = l.force(&geom(1e-3), &Vector3::new(0.0, 0.0, 0.1), &mut s).normal_force;
        assert!(into > still.normal_force && out < still.normal_force);
    }

    #[test]
    fn anchor_sticks_then_slides_on_the_cone() {
        let l = law();
        let mut s = ContactState::default();
        l.force(&geom(1e-3), &Vector3::zeros(), &mut s);
        let fn_ = 5e6 * 1e-3f64.powf(1.5);
        // Small displacement: elastic stick, force −k_t e.
        let mut g = geom(1e-3);
        g.point.x += 1e-5;
        let f = l.force(&g, &Vector3::zeros(), &mut s);
        assert!(!f.slipping && (f.force.x + 1e5 * 1e-5).abs() < 1e-9);
        // Large displacement: the force saturates at μ f_n and the anchor follows.
        g.point.x += 0.01;
        let f = l.force(&g, &Vector3::zeros(), &mut s);
        assert!(f.slipping && (f.force.x + 0.5 * fn_).abs() < 1e-9);
        let a = s.anchor.unwrap();
        assert!((a.x - (g.point.x - 0.5 * fn_ / 1e5)).abs() < 1e-12);
    }
}
