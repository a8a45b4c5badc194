//! What drives each actuated joint: a [`Sea`] or a [`Geared`] motor, as the
//! robot config says (`sea = { … }` or `geared = { … }`); a robot may mix them.

use pointfoot_model::config::{Actuator, ActuatorKind};

use crate::config::ActuatorConfig;
use crate::geared::Geared;
use crate::sea::Sea;

/// One actuator's drive and its state.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    Sea(Sea),
    Geared(Geared),
}

impl Drive {
    /// The drive of actuator `a`, with the bridge's torque-loop gains for a SEA.
    pub fn new(a: &Actuator, cfg: &ActuatorConfig) -> Drive {
        match a.kind() {
            ActuatorKind::Sea(sea) => Drive::Sea(Sea::new(a, sea, &cfg.stance, &cfg.swing)),
            ActuatorKind::Geared(geared) => Drive::Geared(Geared::new(a, geared)),
        }
    }

    /// At rest with the link at `(q, qd)` (a SEA's motor at the link, spring relaxed).
    pub fn reset(&mut self, q: f64, qd: f64) {
        match self {
            Drive::Sea(sea) => sea.reset(q, qd),
            Drive::Geared(geared) => geared.reset(),
        }
    }

    pub fn as_sea(&self) -> Option<&Sea> {
        match self {
            Drive::Sea(sea) => Some(sea),
            Drive::Geared(_) => None,
        }
    }

    pub fn as_geared(&self) -> Option<&Geared> {
        match self {
            Drive::Geared(geared) => Some(geared),
            Drive::Sea(_) => None,
        }
    }
}
