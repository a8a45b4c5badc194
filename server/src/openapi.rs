//! The document of `/openapi.json`. utoipa derives the shapes from the API
//! types; this module adds every rule the server enforces that the types do
//! not carry: number ranges and array lengths, the goal's two forms, each
//! slot's plugins with their parameter schemas, the gait parameters, the
//! links a push may name, the error answers every route can give and the
//! bearer token of the mutating routes. A generated client or a fuzzer thus
//! sees the server's own rules, from the same constants the validation uses.
//!
//! Rules across fields that JSON Schema cannot state (waypoint times that
//! increase, `[min, max]` pairs in order, a terrain window's span) are in
//! the descriptions; a request that breaks one is answered 422 with the field.

use serde_json::{Value, json};

use crate::api::{
    GOAL_RANGE, GOAL_SPEED, MAX_PUSH_DURATION, MAX_PUSH_FORCE, MAX_PUSH_OFFSET, MAX_WAYPOINTS,
};
use crate::app::App;
use crate::http::{TELEMETRY_MAX_HZ, TELEMETRY_MIN_HZ, TERRAIN_MAX_N};
use pointfoot_plugins::planner::{MAX_REQUEST_SPEED, MAX_REQUEST_STEP};

/// The whole document: `base` (utoipa's) with the server's rules added.
pub fn document(base: utoipa::openapi::OpenApi, app: &App, robots: &[&str]) -> Value {
    let mut doc = serde_json::to_value(base).unwrap_or_default();
    doc["info"]["description"] = json!(format!(
        "Goals, status, plugin swaps and e-stop for a point-foot biped. Request bodies are at most {} KiB (413 beyond).",
        crate::http::BODY_LIMIT / 1024
    ));
    schemas(&mut doc, app);
    plugin_paths(&mut doc, app);
    gait_paths(&mut doc, app);
    estop_post(&mut doc);
    query_bounds(&mut doc);
    error_answers(&mut doc, app.token.is_some(), app.read_token.is_some());
    robot_paths(&mut doc, robots);
    doc
}

/// Every `/api/v1/X` route again as `/api/v1/robots/{robot}/X`, with the
/// robot named from the server's list (the plugin and gait schemas shown
/// are the default robot's: a robot with another model has other defaults).
fn robot_paths(doc: &mut Value, robots: &[&str]) {
    let Some(paths) = doc["paths"].as_object() else { return };
    let robot = json!({
        "name": "robot", "in": "path", "required": true,
        "description": "the robot's name (`GET /api/v1/robots`)",
        "schema": {"type": "string", "enum": robots},
    });
    let copies: Vec<(String, Value)> = paths
        .iter()
        .filter(|(path, _)| *path != "/api/v1/robots")
        .filter_map(|(path, item)| {
            let rest = path.strip_prefix("/api/v1")?;
            let mut item = item.clone();
            for (_, op) in item.as_object_mut()?.iter_mut() {
                if let Some(id) = op["operationId"].as_str() {
                    op["operationId"] = json!(format!("{id}_of_robot"));
                }
                let mut params = op["parameters"].as_array().cloned().unwrap_or_default();
                params.insert(0, robot.clone());
                op["parameters"] = Value::Array(params);
                op["responses"]["404"] = json!({"description": "no robot of that name", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}});
            }
            Some((format!("/api/v1/robots/{{robot}}{rest}"), item))
        })
        .collect();
    let paths = doc["paths"].as_object_mut().expect("checked above");
    for (path, item) in copies {
        paths.insert(path, item);
    }
}

fn number(min: f64, max: f64) -> Value {
    json!({"type": "number", "minimum": min, "maximum": max})
}

/// An array of exactly `n` numbers, each within `±bound`.
fn numbers(n: usize, bound: f64) -> Value {
    json!({"type": "array", "items": number(-bound, bound), "minItems": n, "maxItems": n})
}

/// `schema`, or JSON `null` (an omitted optional member).
fn nullable(schema: Value) -> Value {
    json!({"oneOf": [schema, {"type": "null"}]})
}

fn with_description(mut schema: Value, text: &str) -> Value {
    schema["description"] = json!(text);
    schema
}

/// The schema of a JSON-schema document used inside the OpenAPI one.
fn embedded(mut schema: Value) -> Value {
    if let Some(m) = schema.as_object_mut() {
        m.remove("$schema");
    }
    schema
}

fn schemas(doc: &mut Value, app: &App) {
    let s = &mut doc["components"]["schemas"];
    let position = numbers(2, GOAL_RANGE);
    s["Waypoint"] = json!({
        "type": "object",
        "required": ["t", "point"],
        "properties": {
            "t": {"type": "number", "minimum": 0.0,
                  "description": "s from the time the goal is set; the times of a goal increase"},
            "point": with_description(position.clone(), "[x, y], m, world frame"),
        },
        "additionalProperties": false,
    });
    s["Goal"] = json!({
        "description": "A goal for the footstep planner's bias: a point, a point moving at a constant velocity, or timed waypoints (linear in between, the last one held).",
        "oneOf": [
            {
                "title": "point",
                "type": "object",
                "required": ["point"],
                "properties": {
                    "point": with_description(position.clone(), "[x, y], m, world frame"),
                    "velocity": nullable(with_description(numbers(2, GOAL_SPEED), "[vx, vy], m/s, from the time the goal is set")),
                    "waypoints": {"type": "null"},
                },
                "additionalProperties": false,
            },
            {
                "title": "waypoints",
                "type": "object",
                "required": ["waypoints"],
                "properties": {
                    "waypoints": {"type": "array", "minItems": 1, "maxItems": MAX_WAYPOINTS,
                                  "items": {"$ref": "#/components/schemas/Waypoint"},
                                  "description": "times increasing"},
                    "point": {"type": "null"},
                    "velocity": {"type": "null"},
                },
                "additionalProperties": false,
            },
        ],
    });
    let plan = &mut s["PlanBody"]["properties"];
    plan["state"] = json!({
        "type": "object",
        "description": "The CoM now: position m, velocity m/s (world frame).",
        "required": ["x", "xd", "y", "yd"],
        "properties": {
            "x": number(-GOAL_RANGE, GOAL_RANGE),
            "xd": number(-MAX_REQUEST_SPEED, MAX_REQUEST_SPEED),
            "y": number(-GOAL_RANGE, GOAL_RANGE),
            "yd": number(-MAX_REQUEST_SPEED, MAX_REQUEST_SPEED),
        },
        "additionalProperties": false,
    });
    plan["stance"] = with_description(numbers(3, GOAL_RANGE), "The stance foot now [x, y, z], m.");
    plan["time_to_switch"] =
        with_description(number(0.0, 10.0), "Seconds until the nominal foot switch.");
    plan["t_reversal"] = nullable(json!({
        "type": "array", "minItems": 2, "maxItems": 2,
        "items": {"type": "number", "exclusiveMinimum": 0.0, "maximum": 5.0},
        "description": "[t′x, t′y], s; the walking parameters' when omitted.",
    }));
    plan["swing_side"] = json!({"type": "string", "enum": ["left", "right"], "description": "the foot about to land"});
    let pair = json!({"type": "array", "minItems": 2, "maxItems": 2,
                      "items": number(-MAX_REQUEST_STEP, MAX_REQUEST_STEP)});
    plan["limits"] = nullable(json!({
        "type": "object",
        "description": "Kinematic limits relative to the stance foot, each [min, max] with min ≤ max, m; the planner's when omitted.",
        "required": ["step_x", "step_y"],
        "properties": {"step_x": pair.clone(), "step_y": pair},
        "additionalProperties": false,
    }));
    plan["goal"] =
        nullable(with_description(position, "Goal [x, y], m; the server's goal when omitted."));

    let links: Vec<Value> =
        app.robot.model.frames.iter().map(|f| json!(f.name)).chain([Value::Null]).collect();
    let push = &mut s["PushBody"]["properties"];
    push["force"] = with_description(numbers(3, MAX_PUSH_FORCE), "World frame, N.");
    push["point"] =
        with_description(numbers(3, MAX_PUSH_OFFSET), "Where on the link, in its frame, m.");
    push["duration"] = json!({"type": "number", "exclusiveMinimum": 0.0, "maximum": MAX_PUSH_DURATION,
                              "description": "s: a push is a shove or an impact, not a load"});
    push["body"] =
        json!({"enum": links, "description": "The link pushed; default: the floating base's."});

    for (name, fields) in [("FallView", &["com"][..]), ("FootstepView", &["target", "position"])] {
        for f in fields {
            let p = &mut s[name]["properties"][*f];
            p["minItems"] = json!(3);
            p["maxItems"] = json!(3);
        }
    }
}

/// `/api/v1/plugins/{slot}` as one path per slot, each swap body a choice
/// among that slot's plugins with their own parameter schemas.
fn plugin_paths(doc: &mut Value, app: &App) {
    let Some(paths) = doc["paths"].as_object_mut() else { return };
    let Some(template) = paths.remove("/api/v1/plugins/{slot}") else { return };
    for view in app.slots() {
        let kinds: Vec<Value> = view
            .available
            .iter()
            .map(|p| {
                let mut params = embedded(p.params.clone());
                params["type"] = json!("object");
                // `null` or no `params` means every default, unless some have none.
                let needs = params["required"].as_array().is_some_and(|r| !r.is_empty());
                let (params, required) = if needs {
                    (params, json!(["kind", "params"]))
                } else {
                    (nullable(params), json!(["kind"]))
                };
                json!({
                    "title": p.name,
                    "type": "object",
                    "description": p.summary,
                    "required": required,
                    "properties": {"kind": {"const": p.name}, "params": params},
                    "additionalProperties": false,
                })
            })
            .collect();
        let mut item = template.clone();
        for method in ["get", "put"] {
            let op = &mut item[method];
            if let Some(o) = op.as_object_mut() {
                o.remove("parameters");
            }
            op["operationId"] =
                json!(format!("{}_{}", op["operationId"].as_str().unwrap_or(method), view.slot));
        }
        item["put"]["requestBody"]["content"]["application/json"]["schema"] =
            json!({"oneOf": kinds});
        item["put"]["description"] = json!(format!(
            "Swaps the {} plugin: built and checked off the control thread, applied at a tick boundary. Parameters left out take the robot's figures, then the plugin's defaults.",
            view.slot
        ));
        paths.insert(format!("/api/v1/plugins/{}", view.slot), item);
    }
}

/// `POST /api/v1/estop`, the same as `PUT` (for clients that cannot send `PUT`).
fn estop_post(doc: &mut Value) {
    let e = &mut doc["paths"]["/api/v1/estop"];
    let mut post = e["put"].clone();
    post["operationId"] = json!("post_estop");
    e["post"] = post;
}

/// The gait parameters' own schema on `GET`/`PUT /api/v1/params`; the goal
/// answer that may be `null`.
fn gait_paths(doc: &mut Value, app: &App) {
    let gait = embedded(app.gait_schema());
    doc["paths"]["/api/v1/goal"]["get"]["responses"]["200"]["content"]["application/json"]["schema"] =
        nullable(json!({"$ref": "#/components/schemas/Goal"}));
    let p = &mut doc["paths"]["/api/v1/params"];
    p["get"]["responses"]["200"]["content"]["application/json"]["schema"] = gait.clone();
    // `null` is every default, as `{}` is.
    p["put"]["requestBody"]["content"]["application/json"]["schema"] = nullable(gait.clone());
    p["put"]["responses"]["200"]["content"]["application/json"]["schema"] = gait;
}

fn query_bounds(doc: &mut Value) {
    let params = |doc: &mut Value, path: &str| -> Vec<Value> {
        doc["paths"][path]["get"]["parameters"].as_array().cloned().unwrap_or_default()
    };
    let mut terrain = params(doc, "/api/v1/terrain");
    for p in &mut terrain {
        if p["name"] != "n" {
            p["schema"] = number(-GOAL_RANGE, GOAL_RANGE);
        }
    }
    if let Some(n) = terrain.iter_mut().find(|p| p["name"] == "n") {
        n["schema"] = json!({"type": "integer", "minimum": 2, "maximum": TERRAIN_MAX_N});
    }
    let d = format!(
        "Ground heights on an n × n grid from (x0, y0) to (x1, y1), each edge within ±{GOAL_RANGE} m (in either order: a window is not refused for its shape)."
    );
    doc["paths"]["/api/v1/terrain"]["get"]["description"] = json!(d);
    doc["paths"]["/api/v1/terrain"]["get"]["parameters"] = json!(terrain);
    let mut telemetry = params(doc, "/api/v1/telemetry");
    for p in &mut telemetry {
        p["schema"] =
            json!({"type": "number", "minimum": TELEMETRY_MIN_HZ, "maximum": TELEMETRY_MAX_HZ});
    }
    doc["paths"]["/api/v1/telemetry"]["get"]["parameters"] = json!(telemetry);
}

/// The answers any route can give besides its own: a malformed or wrongly
/// typed body or query (400, 413, 415, 422) and, with a token configured,
/// 401 on every mutating route, which then also names the bearer scheme;
/// with a read token, 401 on every read and 403 for its mutations.
fn error_answers(doc: &mut Value, token: bool, read_token: bool) {
    let error = |text: &str| json!({"description": text, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}});
    if token {
        doc["components"]["securitySchemes"] =
            json!({"bearer": {"type": "http", "scheme": "bearer"}});
    }
    let Some(paths) = doc["paths"].as_object_mut() else { return };
    for item in paths.values_mut() {
        let Some(ops) = item.as_object_mut() else { continue };
        for (method, op) in ops.iter_mut() {
            let body = op.get("requestBody").is_some();
            let query =
                op["parameters"].as_array().is_some_and(|p| p.iter().any(|p| p["in"] == "query"));
            let mutating = matches!(method.as_str(), "put" | "post" | "delete");
            let mut answers = Vec::new();
            if body {
                answers.push(("400", "the body is not JSON"));
                answers.push(("413", "the body is larger than the limit"));
                answers.push(("415", "the body is not application/json"));
            }
            if body || query {
                answers.push(("400", "the query does not parse"));
                answers.push(("422", "a field breaks a rule; `field` names it"));
            }
            if (mutating && token) || (!mutating && read_token) {
                answers.push(("401", "no valid `Authorization: Bearer` token"));
                op["security"] = json!([{"bearer": []}]);
            }
            if mutating && read_token {
                answers.push(("403", "the read token changes nothing"));
            }
            let Some(r) = op["responses"].as_object_mut() else { continue };
            if !(token && mutating || read_token && !mutating) {
                r.remove("401");
            }
            for (code, text) in answers {
                r.entry(code).or_insert_with(|| error(text));
            }
        }
    }
}
