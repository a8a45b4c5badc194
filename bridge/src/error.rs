//! Errors of the bridge: each names the field and the reason.

use pointfoot_model::{ModelError, StateError};

/// Why the bridge refuses a config, a state or a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BridgeError {
    /// A config value out of its range; `field` is the TOML path (`contact.stiffness`).
    #[error("{field}: {reason}")]
    Config { field: String, reason: String },
    /// A TOML file that does not parse or has unknown keys.
    #[error("{file}: {reason}")]
    Parse { file: String, reason: String },
    /// The robot description does not load.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A state (initial `q`, `v`) that does not fit the model.
    #[error(transparent)]
    State(#[from] StateError),
    /// A wire message that does not fit the robot (wrong length, wrong version, non-finite).
    #[error("{field}: {reason}")]
    Message { field: String, reason: String },
    /// A command whose `seq` is not above the newest accepted one while that
    /// command's stream is live: a duplicate, or a message overtaken on the link.
    #[error("seq: {seq} is not above the newest accepted command {newest}")]
    StaleCommand { seq: u64, newest: u64 },
}

impl BridgeError {
    pub(crate) fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        BridgeError::Config { field: field.into(), reason: reason.into() }
    }

    pub(crate) fn message(field: impl Into<String>, reason: impl Into<String>) -> Self {
        BridgeError::Message { field: field.into(), reason: reason.into() }
    }
}
