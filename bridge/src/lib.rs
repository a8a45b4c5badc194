//! Simulated SEA hardware for point-foot bipeds (BRIEF §5-6), as a library
//! with no networking, so the server can embed it and tests run fast.
//!
//! - [`sim`]: the physics core (ABA, SE(3) integration, point contacts,
//!   actuators, joint stops, harness, pushes), one allocation-free step.
//! - [`contact`]: contact force laws behind the [`contact::ContactModel`] trait.
//! - [`terrain`]: plane, heightmap and boxes, friction per surface.
//! - [`drive`]: each joint's drive, as the robot config says: [`sea`], the
//!   series elastic actuator and its passive torque loop, or [`geared`], a
//!   motor behind a rigid gearbox.
//! - [`sensors`]: encoders, IMU, foot switches, seeded noise.
//! - [`bridge`]: control periods, command latency, watchdog, e-stop,
//!   sensor delay and drops: what a server talks to.
//! - [`wire`]: the versioned message types; [`keys`]: the key-expression table.
//! - [`config`]: the TOML config, every key defaulted and validated.

pub mod bridge;
pub mod config;
pub mod contact;
pub mod drive;
pub mod error;
pub mod geared;
pub mod keys;
pub mod sea;
pub mod sensors;
pub mod sim;
pub mod terrain;
pub mod wire;

pub use bridge::Bridge;
pub use config::BridgeConfig;
pub use error::BridgeError;
pub use sim::Simulator;
