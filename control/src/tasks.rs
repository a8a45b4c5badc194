//! Task-space feedback: PD plus an integral term with a clamp on every
//! position task (paper §IV.C: the integral absorbs friction and model
//! error), with gains in natural units.
//!
//! A WBOSC task command is an acceleration, `a = ẍ_d + Kp e + Kd ė + Ki ∫e`,
//! which the task's inertia `Λ*` turns into a force: gains given as a natural
//! frequency and a damping ratio (`Kp = ωn²`, `Kd = 2ζωn`) are therefore
//! already scaled by the task's inertia, and the same numbers serve a lighter
//! or heavier robot.

use std::f64::consts::TAU;

/// The gains of one task row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// s⁻².
    pub kp: f64,
    /// s⁻¹.
    pub kd: f64,
    /// s⁻³.
    pub ki: f64,
    /// Largest share of the command the integral term may take (units of the
    /// acceleration): the integral state is clamped so `|Ki ∫e| ≤ limit`.
    pub integral_limit: f64,
}

impl Gains {
    /// From a natural frequency (Hz) and a damping ratio.
    pub fn natural(frequency_hz: f64, damping_ratio: f64, ki: f64, integral_limit: f64) -> Gains {
        let wn = TAU * frequency_hz;
        Gains { kp: wn * wn, kd: 2.0 * damping_ratio * wn, ki, integral_limit }
    }
}

/// One row's feedback and its integral state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    pub gains: Gains,
    /// ∫e dt, clamped.
    pub integral: f64,
}

impl Feedback {
    pub fn new(gains: Gains) -> Self {
        Feedback { gains, integral: 0.0 }
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// The commanded acceleration for error `e`, its rate `e_dot` and the
    /// feed-forward `a_ff`, integrating `e` over `dt`.
    #[inline]
    pub fn command(&mut self, e: f64, e_dot: f64, a_ff: f64, dt: f64) -> f64 {
        let g = &self.gains;
        if g.ki > 0.0 {
            let bound = g.integral_limit / g.ki;
            self.integral = (self.integral + e * dt).clamp(-bound, bound);
        } else {
            self.integral = 0.0;
        }
        a_ff + g.kp * e + g.kd * e_dot + g.ki * self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_units_and_the_clamp() {
        // The brief's CoM height gains, Kp 130 and Kd 10.
        let g = Gains::natural(130f64.sqrt() / TAU, 10.0 / (2.0 * 130f64.sqrt()), 20.0, 1.0);
        assert!((g.kp - 130.0).abs() < 1e-9 && (g.kd - 10.0).abs() < 1e-9);
        let mut f = Feedback::new(g);
        // A constant error winds the integral up to the clamp and no further.
        let mut a = 0.0;
        for _ in 0..100_000 {
            a = f.command(0.1, 0.0, 0.5, 1e-3);
        }
        assert!((a - (0.5 + 13.0 + 1.0)).abs() < 1e-9, "{a}");
        f.reset();
        assert_eq!(f.command(0.0, -0.2, 0.0, 1e-3), -2.0);
    }
}
