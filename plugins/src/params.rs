//! Parameter descriptions, validation and JSON-schema rendering.
//!
//! Each plugin's parameters are a plain serde struct with `Default` (the
//! documented defaults) and a static list of [`ParamSpec`]s (type, range,
//! description). The list drives validation, so every numeric range is checked
//! in one place and errors name the field; the defaults in the schema are
//! taken from serializing `Default::default()`, so schema and code cannot drift.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};

use crate::error::PluginError;

/// The JSON type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamKind {
    /// A finite number.
    Number,
    /// A non-negative integer.
    Integer,
    /// An array of exactly two finite numbers.
    Pair,
    /// A rectangular array of arrays of finite numbers (rows, columns).
    Matrix,
    /// A boolean.
    Bool,
    /// A string (a file path, a name).
    Text,
}

/// One parameter of a plugin: name, type, range and what it means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub description: &'static str,
    /// Lower bound on every number in the value.
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub exclusive_min: bool,
    /// Upper bound on every number in the value (inclusive).
    pub max: f64,
}

impl ParamSpec {
    /// An unbounded parameter of the given kind.
    pub const fn new(name: &'static str, kind: ParamKind, description: &'static str) -> Self {
        Self {
            name,
            kind,
            description,
            min: f64::NEG_INFINITY,
            exclusive_min: false,
            max: f64::INFINITY,
        }
    }
    /// Inclusive range `[min, max]`.
    pub const fn range(mut self, min: f64, max: f64) -> Self {
        self.min = min;
        self.max = max;
        self.exclusive_min = false;
        self
    }
    /// Half-open range `(min, max]`.
    pub const fn positive_range(mut self, min: f64, max: f64) -> Self {
        self.min = min;
        self.max = max;
        self.exclusive_min = true;
        self
    }

    fn check_number(
        &self,
        plugin: &'static str,
        field: &str,
        v: &Value,
    ) -> Result<f64, PluginError> {
        let x = v.as_f64().ok_or_else(|| {
            PluginError::invalid(plugin, field, format!("expected a number, got {}", type_name(v)))
        })?;
        if !x.is_finite() {
            return Err(PluginError::invalid(plugin, field, "must be finite"));
        }
        let below = if self.exclusive_min { x <= self.min } else { x < self.min };
        if below || x > self.max {
            let lo = if self.exclusive_min { "(" } else { "[" };
            return Err(PluginError::invalid(
                plugin,
                field,
                format!("{x} is outside {lo}{}, {}]", self.min, self.max),
            ));
        }
        Ok(x)
    }

    /// Type- and range-check one value against this spec.
    pub fn check(&self, plugin: &'static str, v: &Value) -> Result<(), PluginError> {
        let name = self.name;
        match self.kind {
            ParamKind::Number => self.check_number(plugin, name, v).map(|_| ()),
            ParamKind::Integer => {
                let x = v.as_u64().ok_or_else(|| {
                    PluginError::invalid(
                        plugin,
                        name,
                        format!("expected a non-negative integer, got {v}"),
                    )
                })?;
                self.check_number(plugin, name, &json!(x as f64)).map(|_| ())
            }
            ParamKind::Bool => v.as_bool().map(|_| ()).ok_or_else(|| {
                PluginError::invalid(
                    plugin,
                    name,
                    format!("expected a boolean, got {}", type_name(v)),
                )
            }),
            ParamKind::Text => v.as_str().map(|_| ()).ok_or_else(|| {
                PluginError::invalid(
                    plugin,
                    name,
                    format!("expected a string, got {}", type_name(v)),
                )
            }),
            ParamKind::Pair => {
                let a = v.as_array().filter(|a| a.len() == 2).ok_or_else(|| {
                    PluginError::invalid(
                        plugin,
                        name,
                        format!("expected an array of 2 numbers, got {v}"),
                    )
                })?;
                for (i, e) in a.iter().enumerate() {
                    self.check_number(plugin, &format!("{name}[{i}]"), e)?;
                }
                Ok(())
            }
            ParamKind::Matrix => {
                let rows = v.as_array().ok_or_else(|| {
                    PluginError::invalid(
                        plugin,
                        name,
                        format!("expected an array of rows, got {}", type_name(v)),
                    )
                })?;
                let mut width = None;
                for (j, row) in rows.iter().enumerate() {
                    let r = row.as_array().ok_or_else(|| {
                        PluginError::invalid(
                            plugin,
                            format!("{name}[{j}]"),
                            "expected an array of numbers",
                        )
                    })?;
                    if *width.get_or_insert(r.len()) != r.len() {
                        return Err(PluginError::invalid(
                            plugin,
                            format!("{name}[{j}]"),
                            format!(
                                "row has {} entries, the first row has {}",
                                r.len(),
                                width.unwrap_or(0)
                            ),
                        ));
                    }
                    for (i, e) in r.iter().enumerate() {
                        self.check_number(plugin, &format!("{name}[{j}][{i}]"), e)?;
                    }
                }
                Ok(())
            }
        }
    }

    /// This parameter as a JSON-schema property, with its default.
    pub fn schema(&self, default: Option<&Value>) -> Value {
        let mut num = Map::new();
        num.insert(
            "type".into(),
            json!(if self.kind == ParamKind::Integer { "integer" } else { "number" }),
        );
        if self.min.is_finite() {
            let key = if self.exclusive_min { "exclusiveMinimum" } else { "minimum" };
            num.insert(key.into(), json!(self.min));
        }
        if self.max.is_finite() {
            num.insert("maximum".into(), json!(self.max));
        }
        let mut prop = match self.kind {
            ParamKind::Number | ParamKind::Integer => num,
            ParamKind::Bool => {
                let mut m = Map::new();
                m.insert("type".into(), json!("boolean"));
                m
            }
            ParamKind::Text => {
                let mut m = Map::new();
                m.insert("type".into(), json!("string"));
                m
            }
            ParamKind::Pair => {
                let mut m = Map::new();
                m.insert("type".into(), json!("array"));
                m.insert("items".into(), Value::Object(num));
                m.insert("minItems".into(), json!(2));
                m.insert("maxItems".into(), json!(2));
                m
            }
            ParamKind::Matrix => {
                let mut m = Map::new();
                m.insert("type".into(), json!("array"));
                m.insert("items".into(), json!({"type": "array", "items": Value::Object(num)}));
                m
            }
        };
        prop.insert("description".into(), json!(self.description));
        if let Some(d) = default {
            prop.insert("default".into(), d.clone());
        }
        Value::Object(prop)
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A plugin's parameter struct: serde, documented defaults, a spec per field,
/// and cross-field checks that a per-field range cannot express.
pub trait PluginParams: Serialize + DeserializeOwned + Default {
    /// One spec per field, in the struct's order.
    const SPECS: &'static [ParamSpec];
    /// Checks across fields (e.g. `min ≤ max`); per-field ranges are already checked.
    fn check(&self, _plugin: &'static str) -> Result<(), PluginError> {
        Ok(())
    }
}

/// Interpret `null` as "all defaults" and anything else as an object.
pub fn as_object(plugin: &'static str, value: &Value) -> Result<Map<String, Value>, PluginError> {
    match value {
        Value::Null => Ok(Map::new()),
        Value::Object(m) => Ok(m.clone()),
        other => Err(PluginError::NotAnObject { plugin, got: type_name(other).to_string() }),
    }
}

/// Reject keys not described by any of `spec_lists`.
pub fn reject_unknown(
    plugin: &'static str,
    obj: &Map<String, Value>,
    spec_lists: &[&[ParamSpec]],
) -> Result<(), PluginError> {
    for key in obj.keys() {
        if !spec_lists.iter().any(|l| l.iter().any(|s| s.name == key)) {
            let known: Vec<&str> =
                spec_lists.iter().flat_map(|l| l.iter().map(|s| s.name)).collect();
            return Err(PluginError::UnknownParam {
                plugin,
                field: key.clone(),
                known: known.join(", "),
            });
        }
    }
    Ok(())
}

/// Validate and deserialize the subset of `obj` that `P` describes; missing
/// fields take `P::default()`.
pub fn parse_subset<P: PluginParams>(
    plugin: &'static str,
    obj: &Map<String, Value>,
) -> Result<P, PluginError> {
    let mut sub = Map::new();
    for spec in P::SPECS {
        if let Some(v) = obj.get(spec.name) {
            spec.check(plugin, v)?;
            sub.insert(spec.name.to_string(), v.clone());
        }
    }
    // Start from the defaults so that omitted fields keep them.
    let mut full = match serde_json::to_value(P::default()) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    full.extend(sub);
    let parsed: P = serde_json::from_value(Value::Object(full)).map_err(|e| {
        PluginError::InvalidParam { plugin, field: "(parameters)".into(), reason: e.to_string() }
    })?;
    parsed.check(plugin)?;
    Ok(parsed)
}

/// Validate and deserialize a whole parameter object for `P`.
pub fn parse_params<P: PluginParams>(
    plugin: &'static str,
    value: &Value,
) -> Result<P, PluginError> {
    let obj = as_object(plugin, value)?;
    reject_unknown(plugin, &obj, &[P::SPECS])?;
    parse_subset(plugin, &obj)
}

/// JSON schema of a parameter object made of one or more parameter structs.
pub fn schema_of(title: &str, summary: &str, parts: &[(&[ParamSpec], Value)]) -> Value {
    let mut props = Map::new();
    for (specs, defaults) in parts {
        for spec in specs.iter() {
            props.insert(spec.name.to_string(), spec.schema(defaults.get(spec.name)));
        }
    }
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": summary,
        "type": "object",
        "additionalProperties": false,
        "properties": Value::Object(props),
    })
}

/// JSON schema of a single parameter struct.
pub fn schema_for<P: PluginParams>(title: &str, summary: &str) -> Value {
    let defaults = serde_json::to_value(P::default()).unwrap_or(Value::Null);
    schema_of(title, summary, &[(P::SPECS, defaults)])
}
