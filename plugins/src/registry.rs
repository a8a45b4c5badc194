//! A registry per plugin slot: build a plugin by name from parameters, and
//! describe every plugin (name, summary, JSON schema of its parameters).
//!
//! The registry is generic over the slot's trait object (`dyn HeightSurface`,
//! `dyn FootstepPlanner`, later `dyn WholeBodyController`), so every slot
//! shares one mechanism. Building validates everything and returns a boxed,
//! immutable `Send + Sync` plugin; a server can build the replacement off the
//! real-time path and swap an `Arc` at a tick boundary.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::PluginError;

/// How a plugin is named in requests and configuration files:
/// `{"kind": "waves", "params": {...}}`; omitted params take their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginSpec {
    pub kind: String,
    #[serde(default)]
    pub params: Value,
}

impl PluginSpec {
    /// A spec with default parameters.
    pub fn new(kind: impl Into<String>) -> Self {
        Self { kind: kind.into(), params: Value::Null }
    }
    /// A spec with explicit parameters.
    pub fn with_params(kind: impl Into<String>, params: Value) -> Self {
        Self { kind: kind.into(), params }
    }
}

/// One registered plugin: its name, a one-line summary, its parameter schema
/// and its constructor.
pub struct PluginEntry<T: ?Sized> {
    pub name: &'static str,
    pub summary: &'static str,
    /// JSON schema of the parameters, with defaults.
    pub schema: fn() -> Value,
    /// Validate the parameters and build the plugin.
    pub build: fn(&Value) -> Result<Box<T>, PluginError>,
}

impl<T: ?Sized> std::fmt::Debug for PluginEntry<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PluginEntry").field("name", &self.name).finish_non_exhaustive()
    }
}

/// A description of one plugin, as `pointfoot` prints it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PluginDescription {
    pub name: &'static str,
    pub summary: &'static str,
    pub params: Value,
}

/// All plugins of one slot.
#[derive(Debug)]
pub struct Registry<T: ?Sized + 'static> {
    slot: &'static str,
    entries: &'static [PluginEntry<T>],
}

impl<T: ?Sized + 'static> Registry<T> {
    /// A registry over a static table of entries.
    pub const fn new(slot: &'static str, entries: &'static [PluginEntry<T>]) -> Self {
        Self { slot, entries }
    }

    /// The slot's name ("surface", "planner", ...).
    pub fn slot(&self) -> &'static str {
        self.slot
    }

    /// Names of the registered plugins.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.iter().map(|e| e.name)
    }

    /// The entry of a plugin by name.
    pub fn entry(&self, kind: &str) -> Result<&PluginEntry<T>, PluginError> {
        self.entries.iter().find(|e| e.name == kind).ok_or_else(|| PluginError::UnknownKind {
            slot: self.slot,
            kind: kind.to_string(),
            known: self.names().collect::<Vec<_>>().join(", "),
        })
    }

    /// Validate and build a plugin from its spec.
    pub fn build(&self, spec: &PluginSpec) -> Result<Box<T>, PluginError> {
        (self.entry(&spec.kind)?.build)(&spec.params)
    }

    /// Describe every plugin of the slot.
    pub fn describe(&self) -> Vec<PluginDescription> {
        self.entries
            .iter()
            .map(|e| PluginDescription { name: e.name, summary: e.summary, params: (e.schema)() })
            .collect()
    }
}
