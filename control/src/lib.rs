//! What runs in the 1 kHz loop, between the hardware state and the joint
//! commands: state estimation and whole-body controllers.
//!
//! - [`estimator`]: IMU + encoders + contact switches → model state, CoM, feet.
//! - [`controller`]: the `WholeBodyController` lifecycle and command types.
//! - [`joint_impedance`]: the start-up controller (joint impedance with gravity compensation).
//! - [`damping`]: joint damping, the safe controller.
//! - [`registry`]: the controller slot of the plugin registry.
//! - [`reference`]: what the walking state machine asks of a whole-body controller.
//! - [`tasks`]: PD + integral task feedback in natural units.
//! - [`walking`]: the walking state machine (start-up, phases, planning requests, falls).
//! - [`tuning`]: a robot's walking figures, its own or scaled from its model.
//! - [`stack`]: estimator + state machine + controllers: one control tick.
//! - [`wbosc`]: Whole-Body Operational Space Control under point contacts (BRIEF §4)
//!   and the `wbosc` controller plugin.
//! - [`wbic`]: the `wbic` controller plugin, WBOSC's tasks with a contact-force
//!   QP (friction pyramid, torque limits) on Clarabel.
//!
//! Everything here is synchronous and allocation-free per tick; the server
//! owns the thread and the timing.

pub mod controller;
pub mod damping;
pub mod estimator;
pub mod joint_impedance;
pub mod kinematics;
pub mod reference;
pub mod registry;
pub mod stack;
pub mod tasks;
pub mod tuning;
pub mod walking;
pub mod wbic;
pub mod wbosc;

pub use controller::{ControlError, GainSchedule, JointCommand, WholeBodyController};
pub use estimator::{Estimate, Estimator, Measurement};
pub use joint_impedance::{JointImpedance, JointImpedanceParams};
pub use reference::{Drive, Reference, Support};
pub use registry::CONTROLLERS;
pub use stack::ControlStack;
