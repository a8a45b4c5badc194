//! What runs in the 1 kHz loop, between the hardware state and the joint
//! commands: state estimation and whole-body controllers.
//!
//! - [`estimator`]: IMU + encoders + contact switches → model state, CoM, feet.
//! - [`controller`]: the `WholeBodyController` lifecycle and command types.
//! - [`joint_impedance`]: the start-up controller (joint impedance with gravity compensation).
//! - [`damping`]: joint damping, the safe controller.
//! - [`registry`]: the controller slot of the plugin registry.
//! - [`wbosc`]: Whole-Body Operational Space Control under point contacts (BRIEF §4).
//!
//! Everything here is synchronous and allocation-free per tick; the server
//! owns the thread and the timing.

pub mod controller;
pub mod damping;
pub mod estimator;
pub mod joint_impedance;
pub mod kinematics;
pub mod registry;
pub mod wbosc;

pub use controller::{ControlError, GainSchedule, JointCommand, WholeBodyController};
pub use estimator::{Estimate, Estimator, Measurement};
pub use joint_impedance::{JointImpedance, JointImpedanceParams};
pub use registry::CONTROLLERS;
