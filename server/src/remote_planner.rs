//! The `remote` planner: each planning event is a Zenoh query on a key that
//! another process serves (`pointfoot plan --serve KEY`, the Python example,
//! or anyone's planner). Protocol: `docs/remote-planner.md`.
//!
//! The query runs on the planning thread, never on the control thread. A
//! missing, late, failed, non-converged or out-of-limits answer is an error,
//! so the planning worker falls back to LIPM and counts it.

use std::time::Duration;

use pointfoot_plugins::planner::CommonParams;
use pointfoot_plugins::{
    FootstepPlan, FootstepPlanner, HeightSurface, PipState, PlanError, PlanRequest, PluginError,
    Side,
};
use serde_json::{Value, json};
use zenoh::Wait;

use crate::api::PluginSpecBody;

pub const NAME: &str = "remote";
pub const SUMMARY: &str =
    "a planner in another process, queried over Zenoh (docs/remote-planner.md)";

/// The plugin's parameters, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteParams {
    pub key: String,
    pub timeout: Duration,
}

/// JSON schema of the parameters, as the registry describes plugins.
pub fn schema() -> Value {
    json!({
        "title": NAME,
        "description": SUMMARY,
        "type": "object",
        "additionalProperties": false,
        "required": ["key"],
        "properties": {
            "key": {"type": "string", "description": "key expression the remote planner serves (no wildcards)"},
            "timeout": {"type": "number", "default": 0.02, "exclusiveMinimum": 0.0, "maximum": 1.0,
                        "description": "how long one query waits, s (the plan deadline still applies)"}
        }
    })
}

pub fn parse_params(params: &Value) -> Result<RemoteParams, PluginError> {
    let obj = match params {
        Value::Object(m) => m,
        other => {
            return Err(PluginError::NotAnObject { plugin: NAME, got: other.to_string() });
        }
    };
    if let Some(k) = obj.keys().find(|k| !matches!(k.as_str(), "key" | "timeout")) {
        return Err(PluginError::UnknownParam {
            plugin: NAME,
            field: k.clone(),
            known: "key, timeout".into(),
        });
    }
    let key = match obj.get("key") {
        Some(Value::String(s)) => s.clone(),
        Some(other) => {
            return Err(PluginError::invalid(NAME, "key", format!("{other} is not a string")));
        }
        None => return Err(PluginError::invalid(NAME, "key", "is required")),
    };
    if key.contains(['*', '$', '?', '#'])
        || zenoh::key_expr::KeyExpr::try_from(key.as_str()).is_err()
    {
        return Err(PluginError::invalid(
            NAME,
            "key",
            format!("`{key}` is not a key expression without wildcards"),
        ));
    }
    let timeout = match obj.get("timeout") {
        None => 0.02,
        Some(v) => match v.as_f64() {
            Some(t) if t > 0.0 && t <= 1.0 => t,
            _ => {
                return Err(PluginError::invalid(
                    NAME,
                    "timeout",
                    format!("{v} is outside (0, 1] s"),
                ));
            }
        },
    };
    Ok(RemoteParams { key, timeout: Duration::from_secs_f64(timeout) })
}

/// The plugin: a session and a key.
#[derive(Debug)]
pub struct RemotePlanner {
    session: zenoh::Session,
    params: RemoteParams,
    common: CommonParams,
}

impl RemotePlanner {
    pub fn new(session: zenoh::Session, params: RemoteParams) -> RemotePlanner {
        RemotePlanner { session, params, common: CommonParams::default() }
    }

    pub fn common(&self) -> &CommonParams {
        &self.common
    }

    /// The request document: a `pointfoot plan` request without `planner`.
    pub fn request_json(
        request: &PlanRequest,
        common: &CommonParams,
        surface: &PluginSpecBody,
        terrain: &PluginSpecBody,
    ) -> Value {
        let limits = request
            .limits
            .map(|l| json!({"step_x": l.step_x, "step_y": l.step_y}))
            .unwrap_or_else(|| {
                json!({"step_x": common.step_x, "step_y": [common.step_y[0].max(common.min_width), common.step_y[1]]})
            });
        let s = &request.state;
        let mut doc = json!({
            "surface": {"kind": surface.kind, "params": surface.params},
            "terrain": {"kind": terrain.kind, "params": terrain.params},
            "state": {"x": s.x, "xd": s.xd, "y": s.y, "yd": s.yd},
            "stance": request.stance,
            "time_to_switch": request.time_to_switch,
            "t_reversal": request.t_reversal.unwrap_or(common.t_reversal),
            "swing_side": request.swing_side,
            "limits": limits,
        });
        if let Some(g) = request.goal {
            doc["goal"] = json!(g);
        }
        doc
    }

    /// One query; the reply checked against the request's limits.
    pub fn plan_remote(
        &self,
        request: &PlanRequest,
        surface: &PluginSpecBody,
        terrain_spec: &PluginSpecBody,
        terrain: &dyn HeightSurface,
    ) -> Result<FootstepPlan, PlanError> {
        let remote = |reason: String| PlanError::InvalidRequest { field: "remote", reason };
        let doc = Self::request_json(request, &self.common, surface, terrain_spec);
        let key = &self.params.key;
        let replies = self
            .session
            .get(key.as_str())
            .payload(serde_json::to_vec(&doc).unwrap_or_default())
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .timeout(self.params.timeout)
            .wait()
            .map_err(|e| remote(format!("querying `{key}`: {e}")))?;
        let reply = replies.recv_timeout(self.params.timeout).ok().flatten().ok_or_else(|| {
            remote(format!("no answer on `{key}` within {:?}", self.params.timeout))
        })?;
        let body = match reply.result() {
            Ok(sample) => sample.payload().to_bytes().into_owned(),
            Err(e) => {
                let detail = String::from_utf8_lossy(&e.payload().to_bytes()).into_owned();
                return Err(remote(format!("`{key}` answered an error: {detail}")));
            }
        };
        let answer: Value = serde_json::from_slice(&body)
            .map_err(|e| remote(format!("`{key}` answered invalid JSON: {e}")))?;
        parse_answer(&answer, request, &self.common, terrain).map_err(remote)
    }
}

/// Reads a reply into a plan; every problem is a sentence naming the member.
pub fn parse_answer(
    answer: &Value,
    request: &PlanRequest,
    common: &CommonParams,
    terrain: &dyn HeightSurface,
) -> Result<FootstepPlan, String> {
    let numbers =
        |name: &str, v: Option<&Value>, lens: &[usize]| -> Result<Option<Vec<f64>>, String> {
            let Some(v) = v else { return Ok(None) };
            let a = v.as_array().ok_or_else(|| format!("`{name}` is not an array"))?;
            let xs: Option<Vec<f64>> = a.iter().map(Value::as_f64).collect();
            match xs {
                Some(xs) if lens.contains(&xs.len()) && xs.iter().all(|x| x.is_finite()) => {
                    Ok(Some(xs))
                }
                _ => Err(format!("`{name}` must be {lens:?} finite numbers, got {v}")),
            }
        };
    let foot = numbers("footstep", answer.get("footstep"), &[2, 3])?
        .ok_or_else(|| "the answer has no `footstep`".to_owned())?;
    let converged = answer.get("converged").and_then(Value::as_bool).unwrap_or(false);
    if !converged {
        let why = answer.get("failure").map(Value::to_string).unwrap_or_else(|| "no reason".into());
        return Err(format!("the remote planner did not converge ({why})"));
    }
    let residual = numbers("residual", answer.get("residual"), &[2])?.unwrap_or(vec![0.0, 0.0]);
    let iterations = answer.get("iterations").and_then(Value::as_u64).unwrap_or(0);
    let limits = request
        .limits
        .unwrap_or(pointfoot_plugins::StepLimits { step_x: common.step_x, step_y: common.step_y });
    let dx = foot[0] - request.stance[0];
    let dy = match request.swing_side {
        Side::Left => foot[1] - request.stance[1],
        Side::Right => request.stance[1] - foot[1],
    };
    let lo_y = limits.step_y[0].max(common.min_width);
    const SLACK: f64 = 1e-9;
    if dx < limits.step_x[0] - SLACK || dx > limits.step_x[1] + SLACK {
        return Err(format!("footstep x offset {dx} m is outside step_x {:?}", limits.step_x));
    }
    if dy < lo_y - SLACK || dy > limits.step_y[1] + SLACK {
        return Err(format!(
            "footstep lateral distance {dy} m is outside [{lo_y}, {}]",
            limits.step_y[1]
        ));
    }
    let z = foot.get(2).copied().unwrap_or_else(|| terrain.height(foot[0], foot[1]));
    let switch_state = answer
        .get("switch_state")
        .and_then(|s| serde_json::from_value::<PipState>(s.clone()).ok())
        .unwrap_or(request.state);
    Ok(FootstepPlan {
        footstep: [foot[0], foot[1], z],
        switch_state,
        residual: [residual[0], residual[1]],
        iterations: u32::try_from(iterations).unwrap_or(u32::MAX),
        converged: true,
        failure: None,
        goal_offset: [0.0, 0.0],
        root_residual: [residual[0], residual[1]],
    })
}

/// One planning event's view of the remote planner: the plugin plus the
/// active surface and terrain as `{kind, params}`, which the query carries.
#[derive(Debug)]
pub struct RemoteCall {
    pub planner: std::sync::Arc<RemotePlanner>,
    pub surface: PluginSpecBody,
    pub terrain: PluginSpecBody,
}

impl FootstepPlanner for RemoteCall {
    fn name(&self) -> &'static str {
        NAME
    }
    fn common(&self) -> &CommonParams {
        self.planner.common()
    }
    fn plan(
        &self,
        request: &PlanRequest,
        _surface: &dyn HeightSurface,
        terrain: &dyn HeightSurface,
    ) -> Result<FootstepPlan, PlanError> {
        self.planner.plan_remote(request, &self.surface, &self.terrain, terrain)
    }
}
