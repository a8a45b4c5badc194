//! Rigid geared actuators: a motor behind a stiff gearbox of ratio `N`, no
//! spring.
//!
//! The rotor turns with the joint, so its inertia belongs to the multibody:
//! the reflected `N² J` is the joint's armature in the model (set when the
//! robot config is bound, [`pointfoot_model::Model::armature`]) and enters
//! the forward dynamics (ABA) beside the link's own inertia. What is left to
//! the actuator is a torque at the joint, all figures joint side:
//!
//! ```text
//! τ = sat(τd) − fc·tanh(q̇/ε) − d q̇,   sat(x) = clamp(x, −τmax, τmax)
//! ```
//!
//! `τd` is the joint command evaluated at the loop rate against the link
//! encoder, as for a SEA, and held between loop ticks; the motor's current
//! loop is taken as ideal. The command's gain schedule (stance or swing)
//! chooses the gains of a SEA's torque loop; a geared motor has no such loop
//! and ignores it.

use pointfoot_model::config::{Actuator, Geared as GearedSpec};

use crate::sea::FRICTION_EPS;

/// One geared actuator's figures and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Geared {
    pub gear_ratio: f64,
    /// Rotor inertia on the motor side, kg·m².
    pub rotor_inertia: f64,
    /// Coulomb friction at the joint, N·m.
    pub friction: f64,
    /// Viscous friction at the joint, N·m·s/rad.
    pub damping: f64,
    pub torque_limit: f64,
    /// Desired joint torque of the last loop tick, N·m.
    pub desired_torque: f64,
    /// Joint torque the motor delivers: the desired torque within the
    /// torque limit, held between loop ticks, N·m.
    pub motor_torque: f64,
    /// Torque on the joint at the last physics step: the motor torque less
    /// friction and damping, N·m.
    pub applied_torque: f64,
}

impl Geared {
    /// The geared drive `geared` of actuator `a` (its torque limit), at rest.
    pub fn new(a: &Actuator, geared: &GearedSpec) -> Geared {
        Geared {
            gear_ratio: geared.gear_ratio,
            rotor_inertia: geared.rotor_inertia,
            friction: geared.friction,
            damping: geared.damping,
            torque_limit: a.torque_limit,
            desired_torque: 0.0,
            motor_torque: 0.0,
            applied_torque: 0.0,
        }
    }

    /// The rotor inertia seen at the joint, `N² J` (the joint's armature), kg·m².
    pub fn reflected_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }

    /// No torque, as after power-up.
    pub fn reset(&mut self) {
        self.desired_torque = 0.0;
        self.motor_torque = 0.0;
        self.applied_torque = 0.0;
    }

    /// One loop tick: the motor takes the desired joint torque within its limit.
    pub fn control(&mut self, tau_desired: f64) {
        self.desired_torque = tau_desired;
        self.motor_torque = tau_desired.clamp(-self.torque_limit, self.torque_limit);
    }

    /// The torque on the joint at joint rate `qd` for one physics step.
    #[inline]
    pub fn step(&mut self, qd: f64) -> f64 {
        let friction = self.friction * (qd / FRICTION_EPS).tanh();
        self.applied_torque = self.motor_torque - friction - self.damping * qd;
        self.applied_torque
    }
}
