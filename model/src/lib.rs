//! Robot description and rigid-body dynamics for floating-base robots.
//!
//! - [`urdf`]: URDF → [`Model`] under a free-flyer base, Pinocchio's joint order.
//! - [`config`]: the robot config (feet, actuated joints, limits, drives: SEA or geared).
//! - [`dynamics`]: kinematics, Jacobians, RNEA, CRBA, ABA, M⁻¹, CoM, all
//!   allocation-free on a preallocated [`Data`].
//! - [`configuration`]: integrate/difference on SE(3) × Rⁿ.
//! - [`spatial`]: the spatial algebra underneath.
//!
//! Conventions (BRIEF, as Pinocchio): `q = [p, quat (x, y, z, w), joints]`,
//! `v = [v_base, ω_base (base frame), joint rates]`, gravity −9.81 m/s² along z.

pub mod config;
pub mod configuration;
pub mod dimensions;
pub mod dynamics;
pub mod error;
pub mod model;
pub mod spatial;
pub mod urdf;

pub use config::RobotConfig;
pub use dimensions::Dimensions;
pub use dynamics::Data;
pub use error::{ModelError, StateError};
pub use model::{Frame, FrameKind, Joint, JointKind, Model};
pub use urdf::{model_from_urdf_file, model_from_urdf_str};
