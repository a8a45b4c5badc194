//! Errors of plugin construction. Building a plugin is separate from using
//! it (STYLE: prepare/perform split), so every configuration mistake surfaces
//! here, before a plugin is ever swapped in, and names the offending field.

/// Why a plugin could not be built from its name and parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PluginError {
    /// No plugin of that name is registered in the slot.
    #[error("unknown {slot} kind `{kind}` (known: {known})")]
    UnknownKind { slot: &'static str, kind: String, known: String },
    /// The parameters were not a JSON/TOML table.
    #[error("{plugin}: parameters must be an object, got {got}")]
    NotAnObject { plugin: &'static str, got: String },
    /// A parameter name the plugin does not know (typos are rejected, never ignored).
    #[error("{plugin}: unknown parameter `{field}` (known: {known})")]
    UnknownParam { plugin: &'static str, field: String, known: String },
    /// A parameter of the wrong type or out of its documented range.
    #[error("{plugin}: parameter `{field}`: {reason}")]
    InvalidParam { plugin: &'static str, field: String, reason: String },
}

impl PluginError {
    /// Shorthand for [`PluginError::InvalidParam`].
    pub fn invalid(
        plugin: &'static str,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Self::InvalidParam { plugin, field: field.into(), reason: reason.into() }
    }
}
