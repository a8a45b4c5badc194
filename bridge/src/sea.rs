//! Series elastic actuators and their embedded torque loop (BRIEF §5).
//!
//! Per joint, figures reflected to the joint side: a motor of inertia `Jm`
//! with viscous drive damping `d` and Coulomb friction `fc` drives the link
//! through a spring `k` (structural damping `bs`):
//!
//! ```text
//! Jm θ̈m = τm − τs − d θ̇m − fc·tanh(θ̇m/ε),   τs = k (θm − q) + bs (θ̇m − q̇)
//! ```
//!
//! The torque loop (Vallery et al. 2007) is feed-forward + PI on the spring
//! torque error with motor-velocity damping `Dm`:
//!
//! ```text
//! τm = τd + Kp (τd − τs) + Ki ∫(τd − τs) − Dm θ̇m
//! ```
//!
//! With the command at zero, the admittance the link sees is
//! `Y(s) = s/k + ((1+Kp) s + Ki) / (s (Jm s + B))`, `B = d + Dm`, whose real
//! part on s = jω is `((1+Kp) B − Ki Jm) / |Jm jω + B|²`: the loop is
//! passive exactly when `Ki ≤ (1+Kp) B / Jm`. [`TorqueGains`] is therefore
//! expressed as `Kp`, a damping ratio that sets `B` and `Ki` as a fraction of
//! that bound, so no setting is active. With the link locked the closed loop
//! is `T(s) = ((1+Kp) s + Ki) k / (Jm s³ + B s² + k(1+Kp) s + k Ki)`.

use crate::config::TorqueGains;
use crate::wire::GainSchedule;
use pointfoot_model::config::{Actuator, Sea as SeaSpec};

/// Velocity scale of the smooth Coulomb friction `fc·tanh(ω/ε)`, rad/s: below
/// it friction acts as a steep viscous term, so a joint held by less than the
/// breakaway torque `τ` creeps at `ε·atanh(τ/fc)`.
pub(crate) const FRICTION_EPS: f64 = 0.01;

/// Loop gains resolved for one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolvedGains {
    pub kp: f64,
    /// Controller motor-velocity damping Dm, N·m·s/rad.
    pub motor_damping: f64,
    pub ki: f64,
}

impl ResolvedGains {
    /// `Kp`, `Dm` and `Ki` for a SEA from the passivity-safe form.
    pub fn resolve(g: &TorqueGains, sea: &SeaSpec) -> ResolvedGains {
        let (k, jm, d) = (sea.stiffness, sea.rotor_inertia, sea.damping);
        let wn = (k * (1.0 + g.kp) / jm).sqrt();
        let b = (2.0 * g.damping_ratio * jm * wn).max(d);
        ResolvedGains { kp: g.kp, motor_damping: b - d, ki: g.ki_fraction * (1.0 + g.kp) * b / jm }
    }

    /// `(1+Kp) B / Jm − Ki ≥ 0` (the passivity margin) for a SEA.
    pub fn passivity_margin(&self, sea: &SeaSpec) -> f64 {
        let b = sea.damping + self.motor_damping;
        (1.0 + self.kp) * b / sea.rotor_inertia - self.ki
    }

    /// `|T(jω)|` of the locked-link closed loop.
    pub fn locked_link_gain(&self, sea: &SeaSpec, omega: f64) -> f64 {
        let (k, jm) = (sea.stiffness, sea.rotor_inertia);
        let b = sea.damping + self.motor_damping;
        let num = nalgebra::Complex::new(self.ki * k, (1.0 + self.kp) * k * omega);
        let den = nalgebra::Complex::new(
            k * self.ki - b * omega * omega,
            k * (1.0 + self.kp) * omega - jm * omega.powi(3),
        );
        (num / den).norm()
    }

    /// −3 dB bandwidth of the locked-link torque loop, Hz (bisection on |T| = 1/√2 past the peak).
    pub fn bandwidth_hz(&self, sea: &SeaSpec) -> f64 {
        let target = std::f64::consts::FRAC_1_SQRT_2;
        let (mut lo, mut hi) = (1e-2, 1e5);
        // Walk up to the first frequency where |T| falls below the target.
        let mut w = lo;
        while w < hi && self.locked_link_gain(sea, w) >= target {
            lo = w;
            w *= 1.05;
        }
        hi = hi.min(w);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.locked_link_gain(sea, mid) >= target { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi) / std::f64::consts::TAU
    }
}

/// What one actuator is asked to do (from a [`crate::wire::JointCommand`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTarget {
    pub tau: f64,
    pub q: f64,
    pub qd: f64,
    pub kp: f64,
    pub kd: f64,
    pub schedule: GainSchedule,
}

/// One SEA's figures and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Sea {
    pub stiffness: f64,
    pub rotor_inertia: f64,
    pub damping: f64,
    pub friction: f64,
    pub spring_damping: f64,
    pub torque_limit: f64,
    /// No-load speed: the motor torque falls linearly to zero at this speed.
    pub velocity_limit: f64,
    pub stance: ResolvedGains,
    pub swing: ResolvedGains,
    /// Motor angle (joint side), rad.
    pub theta: f64,
    /// Motor velocity (joint side), rad/s.
    pub omega: f64,
    /// Integral of the spring-torque error, N·m·s.
    pub integral: f64,
    /// Motor torque held between loop ticks, N·m.
    pub motor_torque: f64,
    /// Desired torque of the last loop tick, N·m.
    pub desired_torque: f64,
    /// Spring torque at the last physics step, N·m.
    pub spring_torque: f64,
}

impl Sea {
    /// The SEA `sea` of actuator `a` (its torque and speed limits), with the
    /// loop gains of both schedules, at rest.
    pub fn new(a: &Actuator, sea: &SeaSpec, stance: &TorqueGains, swing: &TorqueGains) -> Sea {
        Sea {
            stiffness: sea.stiffness,
            rotor_inertia: sea.rotor_inertia,
            damping: sea.damping,
            friction: sea.friction,
            spring_damping: sea.spring_damping,
            torque_limit: a.torque_limit,
            velocity_limit: a.velocity_limit,
            stance: ResolvedGains::resolve(stance, sea),
            swing: ResolvedGains::resolve(swing, sea),
            theta: 0.0,
            omega: 0.0,
            integral: 0.0,
            motor_torque: 0.0,
            desired_torque: 0.0,
            spring_torque: 0.0,
        }
    }

    /// Puts the motor at the link with a relaxed spring and a clean loop.
    pub fn reset(&mut self, q: f64, qd: f64) {
        self.theta = q;
        self.omega = qd;
        self.integral = 0.0;
        self.motor_torque = 0.0;
        self.desired_torque = 0.0;
        self.spring_torque = 0.0;
    }

    /// Spring torque on the link at link state `(q, qd)`.
    #[inline]
    pub fn spring(&self, q: f64, qd: f64) -> f64 {
        self.stiffness * (self.theta - q) + self.spring_damping * (self.omega - qd)
    }

    /// One tick of the embedded torque loop: a new motor torque from the
    /// desired torque and the measured spring torque (deflection sensing at
    /// `deflection_resolution`), held until the next tick.
    pub fn control(
        &mut self,
        tau_desired: f64,
        schedule: GainSchedule,
        q_measured: f64,
        deflection_resolution: f64,
        dt_loop: f64,
    ) {
        let g = match schedule {
            GainSchedule::Stance => self.stance,
            GainSchedule::Swing => self.swing,
        };
        let tau_d = tau_desired.clamp(-self.torque_limit, self.torque_limit);
        let deflection = quantize(self.theta - q_measured, deflection_resolution);
        let tau_s = self.stiffness * deflection;
        let error = tau_d - tau_s;
        if g.ki > 0.0 {
            // Anti-windup: the integral alone never exceeds the torque limit.
            let bound = self.torque_limit / g.ki;
            self.integral = (self.integral + error * dt_loop).clamp(-bound, bound);
        } else {
            self.integral = 0.0;
        }
        let raw = tau_d + g.kp * error + g.ki * self.integral - g.motor_damping * self.omega;
        self.desired_torque = tau_d;
        self.motor_torque = self.saturate(raw);
    }

    /// Torque-speed limit: full torque at standstill, none at the no-load
    /// speed when driving; braking is limited only by the torque limit.
    #[inline]
    fn saturate(&self, tau: f64) -> f64 {
        let t = tau.clamp(-self.torque_limit, self.torque_limit);
        if t * self.omega > 0.0 {
            let available =
                self.torque_limit * (1.0 - self.omega.abs() / self.velocity_limit).max(0.0);
            t.clamp(-available, available)
        } else {
            t
        }
    }

    /// Advances the motor by `dt` (semi-implicit Euler) against the link at
    /// `(q, qd)`; returns the spring torque applied to the link during the step.
    #[inline]
    pub fn step(&mut self, q: f64, qd: f64, dt: f64) -> f64 {
        let tau_s = self.spring(q, qd);
        let friction = self.friction * (self.omega / FRICTION_EPS).tanh();
        let acc =
            (self.motor_torque - tau_s - self.damping * self.omega - friction) / self.rotor_inertia;
        self.omega += acc * dt;
        self.theta += self.omega * dt;
        self.spring_torque = tau_s;
        tau_s
    }
}

/// Rounds to the nearest multiple of `resolution` (an encoder).
#[inline]
pub fn quantize(x: f64, resolution: f64) -> f64 {
    (x / resolution).round() * resolution
}
