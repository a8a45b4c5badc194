//! Plugin traits and registry; the PIP model, height surfaces and footstep
//! planners (BRIEF §1-2, paper §III).
//!
//! - [`registry`]: one generic registry per plugin slot (build by name from
//!   JSON/TOML parameters, describe as JSON schema).
//! - [`params`]: parameter specs, validation, schema rendering.
//! - [`pip`]: the prismatic inverted pendulum with closed-form λ, RK4.
//! - [`surface`]: `flat`, `plane`, `platform`, `waves`, `grid`, `fitted`.
//! - [`planner`]: `lipm`, `bisection`, `newton`, `qp`.
//! - [`trig`]: sin and cos in a form that vectorizes over a batch.
//! - [`gait`]: the step-to-step map of the CTVR walk and its linearization.
//!
//! This crate has no runtime and no I/O but one: the `fitted` surface reads
//! its samples from the file its `file` parameter names. A server hosts the
//! plugins.

pub mod error;
pub mod gait;
pub mod params;
pub mod pip;
pub mod planner;
pub mod registry;
pub mod surface;
pub mod trig;

pub use error::PluginError;
pub use pip::{PipError, PipState};
pub use planner::{
    FootstepPlan, FootstepPlanner, PLANNERS, PlanError, PlanFailure, PlanRequest, Side, StepLimits,
};
pub use registry::{PluginSpec, Registry};
pub use surface::{HeightSurface, SURFACES, SurfaceBatch, SurfacePoint};
