//! One control tick: estimator → walking state machine → whole-body
//! controller (or the start-up controller, or damping) → joint command. The
//! server's real-time loop and `pointfoot walk` both run this, so the robot
//! walks the same way under both hosts; they differ only in how they carry
//! samples, commands and plans.
//!
//! The controller slot holds either a balancing controller (`wbosc`, driven
//! by the state machine, which uses its own start-up controller while the
//! robot is held) or a posture controller (`joint_impedance`, `damping`),
//! which then drives the joints directly and cannot walk.

use std::sync::Arc;

use pointfoot_model::config::Robot;
use pointfoot_plugins::HeightSurface;

use crate::controller::{ControlError, JointCommand, WholeBodyController};
use crate::damping::Damping;
use crate::estimator::{Estimate, Estimator, Measurement};
use crate::joint_impedance::{JointImpedance, JointImpedanceParams};
use crate::reference::{Drive, Reference};
use crate::tuning::Tuning;
use crate::walking::posture::start_posture;
use crate::walking::{GaitParams, ModeCommand, Phase, StateMachine, check_command};
use pointfoot_plugins::Side;

/// Which controllers ran last tick (to activate the ones that start running).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Running {
    startup: bool,
    controller: bool,
    damping: bool,
}

/// Estimator, state machine and controllers of one robot.
#[derive(Debug)]
pub struct ControlStack {
    estimator: Estimator,
    machine: StateMachine,
    startup: JointImpedance,
    damping: Damping,
    controller: Box<dyn WholeBodyController>,
    scratch: JointCommand,
    running: Running,
    reference: Reference,
    /// Fallback ticks of the controllers swapped out.
    retired_fallbacks: u64,
    /// The last command's torques: the foot-load estimate reads them.
    last_torque: Vec<f64>,
}

/// Whether `command` is allowed with a slot controller that can (or cannot)
/// balance, in `phase`; the API asks the same before it queues a command.
pub fn check_stack_command(
    can_walk: bool,
    phase: Phase,
    command: ModeCommand,
) -> Result<(), &'static str> {
    if command == ModeCommand::Start && !can_walk {
        return Err(
            "the controller in the slot holds a posture and cannot balance the robot: swap to a balancing controller (wbosc) first",
        );
    }
    check_command(phase, command)
}

/// Why a controller swap was refused.
#[derive(Debug)]
pub struct SwapRefused {
    pub controller: Box<dyn WholeBodyController>,
    pub reason: &'static str,
}

impl ControlStack {
    /// A stack for `robot` with `controller` in the slot (configured here),
    /// the gait, the CoM height surface and the ground.
    pub fn new(
        robot: Robot,
        mut controller: Box<dyn WholeBodyController>,
        gait: GaitParams,
        surface: Arc<dyn HeightSurface>,
        terrain: Arc<dyn HeightSurface>,
    ) -> Result<Self, ControlError> {
        controller.configure(&robot)?;
        // The posture and the safe damping are the robot's (its `[walking]`
        // table, or scaled from its model).
        let tuning = Tuning::for_robot(&robot)
            .map_err(|e| ControlError::Param { field: "robot".into(), reason: e.to_string() })?;
        let [abduction, hip, knee] = robot.posture();
        let params = JointImpedanceParams {
            frequency: gait.startup_frequency,
            abduction,
            hip,
            knee,
            rise_time: tuning.rise_time,
            ..JointImpedanceParams::default()
        };
        let mut startup = JointImpedance::new(params.clone())?;
        startup.configure(&robot)?;
        // Stand over the first stance foot while held: the weight shift.
        let nominal = [params.abduction, params.hip, params.knee];
        if let Some(posture) = start_posture(&robot, nominal, Side::Right, gait.start_offset) {
            startup.set_posture(&posture)?;
        }
        let mut damping = Damping::new(tuning.damping.clone());
        damping.configure(&robot)?;
        let n = robot.config.actuators.len();
        let radius = robot.config.feet.radius;
        let mut estimator = Estimator::new(robot);
        estimator.set_ground(Some(terrain.clone()));
        let mut machine = StateMachine::new(gait, surface, terrain, radius);
        if let Some(s) = tuning.goal_saturation() {
            machine.set_fallback_goal_saturation(s);
        }
        Ok(ControlStack {
            estimator,
            machine,
            startup,
            damping,
            controller,
            scratch: JointCommand::zeros(n),
            running: Running::default(),
            reference: Reference::default(),
            retired_fallbacks: 0,
            last_torque: vec![0.0; n],
        })
    }

    pub fn estimate(&self) -> &Estimate {
        self.estimator.estimate()
    }

    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    pub fn machine(&self) -> &StateMachine {
        &self.machine
    }

    pub fn machine_mut(&mut self) -> &mut StateMachine {
        &mut self.machine
    }

    pub fn controller(&self) -> &dyn WholeBodyController {
        self.controller.as_ref()
    }

    /// The reference of the last tick.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Whether the controller in the slot can walk.
    pub fn can_walk(&self) -> bool {
        self.controller.balances()
    }

    /// Replaces the slot's controller (configured by the caller) at this tick
    /// boundary, activated from the current estimate if it runs now. A
    /// posture controller is refused while the robot balances on its own.
    /// Ticks on which a slot controller fell back to a simpler law (a QP
    /// that did not solve), over every controller the slot has held.
    pub fn controller_fallbacks(&self) -> u64 {
        self.retired_fallbacks + self.controller.fallbacks()
    }

    pub fn swap_controller(
        &mut self,
        mut controller: Box<dyn WholeBodyController>,
    ) -> Result<Box<dyn WholeBodyController>, SwapRefused> {
        let phase = self.machine.phase();
        let balancing = !matches!(phase, Phase::Held | Phase::Fallen);
        if balancing && !controller.balances() {
            return Err(SwapRefused {
                controller,
                reason: "the robot is balancing on its feet and this controller cannot balance it; `hold` first",
            });
        }
        if self.running.controller {
            controller.activate(self.estimator.estimate());
        }
        let mut old = std::mem::replace(&mut self.controller, controller);
        self.retired_fallbacks += old.fallbacks();
        old.deactivate();
        Ok(old)
    }

    /// A new ground model for the state machine and the estimator; returns
    /// the old one (drop it off the real-time thread).
    pub fn set_terrain(&mut self, terrain: Arc<dyn HeightSurface>) -> Arc<dyn HeightSurface> {
        self.estimator.set_ground(Some(terrain.clone()));
        self.machine.set_terrain(terrain)
    }

    /// A new CoM height surface; returns the old one (drop it off the real-time thread).
    pub fn set_surface(&mut self, surface: Arc<dyn HeightSurface>) -> Arc<dyn HeightSurface> {
        self.machine.set_surface(surface)
    }

    pub fn set_gait(&mut self, gait: GaitParams) {
        self.machine.set_params(gait);
    }

    /// A mode command for the state machine; `start` also needs a controller
    /// that can balance the robot.
    pub fn command(&mut self, command: ModeCommand) -> Result<(), &'static str> {
        check_stack_command(self.can_walk(), self.machine.phase(), command)?;
        self.machine.command(command)
    }

    /// One tick: folds the measurement in, steps the state machine and fills `command`.
    pub fn tick(
        &mut self,
        m: &Measurement,
        command: &mut JointCommand,
    ) -> Result<(), ControlError> {
        self.estimator.update(m);
        self.estimator.update_loads(&self.last_torque);
        self.machine.set_harness_moving(m.harness_moving);
        let estimate = self.estimator.estimate();
        let walking_slot = self.controller.balances();
        if walking_slot {
            self.reference = *self.machine.update(estimate);
        } else {
            self.reference = Reference { drive: Drive::WholeBody, ..Reference::default() };
        }
        let r = &self.reference;
        // The posture side of a blend: the stack's start-up controller, or the
        // slot's posture controller itself.
        let want = match r.drive {
            Drive::StartUp => Running { startup: true, ..Running::default() },
            Drive::WholeBody => Running { controller: true, ..Running::default() },
            Drive::Blend { .. } => Running { startup: true, controller: true, damping: false },
            Drive::Damping => Running { damping: true, ..Running::default() },
        };
        if want.startup && !self.running.startup {
            self.startup.activate(estimate);
        }
        if want.controller && !self.running.controller {
            self.controller.activate(estimate);
        }
        self.running = want;
        match r.drive {
            Drive::StartUp => self.startup.update(estimate, r, command)?,
            Drive::WholeBody => self.controller.update(estimate, r, command)?,
            Drive::Damping => self.damping.update(estimate, r, command)?,
            Drive::Blend { weight } => {
                self.startup.update(estimate, r, command)?;
                self.controller.update(estimate, r, &mut self.scratch)?;
                let w = weight.clamp(0.0, 1.0);
                for (c, b) in command.torque.iter_mut().zip(&self.scratch.torque) {
                    *c = (1.0 - w) * *c + w * b;
                }
                command.schedule = r.schedule;
            }
        }
        self.last_torque.copy_from_slice(&command.torque);
        Ok(())
    }
}
