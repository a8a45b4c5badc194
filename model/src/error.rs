//! Errors of the robot description: each names the file, the element and the reason.

/// A robot description (URDF or robot config) that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    #[error("{file}: cannot read: {reason}")]
    Io { file: String, reason: String },
    #[error("{file}: {element}: {reason}")]
    Invalid { file: String, element: String, reason: String },
}

/// A state whose size or values do not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StateError {
    #[error("{field}: expected {expected} entries, got {got}")]
    Length { field: &'static str, expected: usize, got: usize },
    #[error("{field}[{index}]: {value} is not a finite number")]
    NonFinite { field: &'static str, index: usize, value: f64 },
    #[error("q[3..7]: the base quaternion (x, y, z, w) must have unit norm (got {norm})")]
    Quaternion { norm: f64 },
}
