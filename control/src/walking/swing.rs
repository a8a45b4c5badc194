//! The swing foot's trajectory (BRIEF §3): z rises by the lift height along
//! a cosine during the lift and falls along a cosine of progress to the
//! target height during the landing; x, y are held until the plan is in,
//! then follow a cubic from the current position and velocity to the target
//! with zero end velocity, ending with the landing.
//!
//! The descent aims `depth` below the target and is stretched so that it
//! crosses the target height exactly at the end of the landing, moving down:
//! contact then comes at the time the planner assumed for the switch.
//! (Aiming at the ground itself, the lagging foot touches late; aiming below
//! it with the unstretched cosine, early. Either way the reversal after the
//! real switch moved by 30-50 ms on Hume.)
//!
//! The horizontal cubic starts as soon as the plan is applied (the paper's
//! 60-70 % of the lift) rather than at the start of the landing: a cubic from
//! rest starts at `6d/T²`, and holding the torso still while the swing leg
//! accelerates that hard tilts the ground force off the foot-CoM line, so the
//! CoM leaves the PIP the planner predicted (measured on Hume: errors of
//! 1 m/s² in the CoM acceleration with a 0.18 s landing of a 0.2 m step).

use nalgebra::Vector3;

use crate::reference::PointSetpoint;

/// `(1 − cos πs)/2` and its first two derivatives in `s`.
#[inline]
fn cosine_ramp(s: f64) -> (f64, f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let a = std::f64::consts::PI * s;
    (
        0.5 * (1.0 - a.cos()),
        0.5 * std::f64::consts::PI * a.sin(),
        0.5 * std::f64::consts::PI * std::f64::consts::PI * a.cos(),
    )
}

/// The blend weight `(1 − cos πs)/2` from 0 to 1 with zero slope at both
/// ends: the force ramps of the phase transitions.
#[inline]
pub fn ramp(s: f64) -> f64 {
    cosine_ramp(s).0
}

/// One swing, timed from the start of the lift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Swing {
    /// Where the foot left the ground.
    pub liftoff: Vector3<f64>,
    pub height: f64,
    /// Lift and nominal landing durations.
    pub lift: f64,
    pub land: f64,
    /// How far below the target the descent aims.
    pub depth: f64,
    /// The landing target and the horizontal cubic, once planned.
    pub plan: Option<Horizontal>,
}

/// The horizontal part: a cubic from `start` with `start_velocity` at
/// `start_time` to `target` with zero velocity at the end of the landing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Horizontal {
    pub start_time: f64,
    pub start: Vector3<f64>,
    pub start_velocity: Vector3<f64>,
    pub target: Vector3<f64>,
}

impl Swing {
    pub fn new(liftoff: Vector3<f64>, height: f64, lift: f64, land: f64, depth: f64) -> Self {
        Swing { liftoff, height, lift, land, depth: depth.max(0.0), plan: None }
    }

    /// The descent: from the top down to `depth` below `bottom`, as a cosine
    /// whose crossing of `bottom` falls at the end of the landing. Returns
    /// the drop and the cosine's duration.
    fn descent(&self, top: f64, bottom: f64) -> (f64, f64) {
        let drop = bottom - self.depth - top;
        let to_target = bottom - top;
        if drop >= 0.0 || to_target >= 0.0 || self.depth == 0.0 {
            return (to_target, self.land);
        }
        // (1 − cos πs)/2 = to_target / drop at the crossing.
        let s_cross = (1.0 - 2.0 * to_target / drop).clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
        (drop, self.land / s_cross.max(1e-3))
    }

    /// Total nominal duration, lift and landing.
    pub fn duration(&self) -> f64 {
        self.lift + self.land
    }

    /// Sets the target at time `t` (since the lift began): the cubic starts
    /// from where the set-point is now.
    pub fn set_target(&mut self, t: f64, target: Vector3<f64>) {
        let now = self.at(t);
        self.plan = Some(Horizontal {
            start_time: t.min(self.duration()),
            start: now.position,
            start_velocity: now.velocity,
            target,
        });
    }

    pub fn target(&self) -> Option<Vector3<f64>> {
        self.plan.map(|p| p.target)
    }

    /// The set-point at `t` since the lift began; past the end of the
    /// descent, its lowest point (the caller pushes it down until contact).
    pub fn at(&self, t: f64) -> PointSetpoint {
        let mut sp = PointSetpoint { position: self.liftoff, ..PointSetpoint::default() };
        // Vertical: up over the lift, down to the target over the landing.
        let top = self.liftoff.z + self.height;
        if t < self.lift {
            let (z, dz, ddz) = cosine_ramp(t / self.lift);
            sp.position.z = self.liftoff.z + self.height * z;
            sp.velocity.z = self.height * dz / self.lift;
            sp.acceleration.z = self.height * ddz / (self.lift * self.lift);
        } else {
            let bottom = self.plan.map_or(self.liftoff.z, |p| p.target.z);
            let (drop, duration) = self.descent(top, bottom);
            let s = (t - self.lift) / duration;
            let (z, dz, ddz) = cosine_ramp(s);
            sp.position.z = top + drop * z;
            if s < 1.0 {
                sp.velocity.z = drop * dz / duration;
                sp.acceleration.z = drop * ddz / (duration * duration);
            }
        }
        // Horizontal: held until planned, then the cubic.
        if let Some(h) = self.plan.as_ref().filter(|h| t >= h.start_time) {
            let big_t = (self.duration() - h.start_time).max(1e-6);
            let s = ((t - h.start_time) / big_t).clamp(0.0, 1.0);
            let (s2, s3) = (s * s, s * s * s);
            let d = h.target - h.start;
            let v0 = h.start_velocity * big_t;
            for k in 0..2 {
                sp.position[k] =
                    h.start[k] + v0[k] * (s - 2.0 * s2 + s3) + d[k] * (3.0 * s2 - 2.0 * s3);
                if s < 1.0 {
                    sp.velocity[k] =
                        (v0[k] * (1.0 - 4.0 * s + 3.0 * s2) + d[k] * (6.0 * s - 6.0 * s2)) / big_t;
                    sp.acceleration[k] =
                        (v0[k] * (-4.0 + 6.0 * s) + d[k] * (6.0 - 12.0 * s)) / (big_t * big_t);
                }
            }
        }
        sp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Boundary conditions, continuity where the target is set, and velocity
    /// and acceleration against central differences of the position (step
    /// 1e-6 s, tolerance 1e-5).
    #[test]
    fn the_path_meets_its_ends_and_differentiates_consistently() {
        let liftoff = Vector3::new(0.1, -0.12, 0.025);
        let mut swing = Swing::new(liftoff, 0.05, 0.15, 0.18, 0.0);
        let top = swing.at(0.15);
        assert!((top.position - (liftoff + Vector3::new(0.0, 0.0, 0.05))).norm() < 1e-15);
        assert!(top.velocity.norm() < 1e-12);
        let before = swing.at(0.1);
        let target = Vector3::new(0.35, 0.15, 0.03);
        swing.set_target(0.1, target);
        let after = swing.at(0.1);
        assert!((after.position - before.position).norm() < 1e-12);
        assert!((after.velocity - before.velocity).norm() < 1e-12);
        let end = swing.at(0.33 - 1e-12);
        assert!((end.position - target).norm() < 1e-9);
        assert!(end.velocity.norm() < 1e-9);
        assert!((swing.at(0.5).position - target).norm() < 1e-12);
        // Aiming 1 cm below: it crosses the target height at the end of the
        // landing, moving down, and goes on down to the aim point.
        let mut deep = swing;
        deep.depth = 0.01;
        let cross = deep.at(0.33);
        assert!((cross.position - target).norm() < 1e-9, "{:?}", cross.position);
        assert!(cross.velocity.z < -0.1, "{}", cross.velocity.z);
        assert!((deep.at(1.0).position.z - (target.z - 0.01)).abs() < 1e-12);
        let h = 1e-6;
        for &t in &[0.02, 0.11, 0.14, 0.16, 0.25, 0.32] {
            let (a, b) = (swing.at(t - h), swing.at(t + h));
            let v_fd = (b.position - a.position) / (2.0 * h);
            let a_fd = (b.velocity - a.velocity) / (2.0 * h);
            let p = swing.at(t);
            assert!((v_fd - p.velocity).norm() < 1e-5, "{t}: {v_fd} vs {}", p.velocity);
            assert!((a_fd - p.acceleration).norm() < 1e-5, "{t}: {a_fd} vs {}", p.acceleration);
            let (a, b, p) = (deep.at(t - h), deep.at(t + h), deep.at(t));
            assert!(((b.position - a.position) / (2.0 * h) - p.velocity).norm() < 1e-5);
            assert!(((b.velocity - a.velocity) / (2.0 * h) - p.acceleration).norm() < 1e-5);
        }
    }
}
