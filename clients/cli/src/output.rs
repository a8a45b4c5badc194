//! Human-readable renderings of the server's answers: aligned key/value
//! lines and tables. Every function returns lines (no trailing newline), so
//! `watch` can redraw them in place.

use serde_json::Value;

/// `key  value` lines, the keys padded to one column.
pub fn key_values(rows: &[(String, String)]) -> Vec<String> {
    let width = rows.iter().map(|(k, _)| k.chars().count()).max().unwrap_or(0);
    rows.iter().map(|(k, v)| format!("{k:<width$}  {v}").trim_end().to_owned()).collect()
}

/// A table with a header row; columns padded to their widest cell, the last one left ragged.
pub fn table(header: &[&str], rows: &[Vec<String>]) -> Vec<String> {
    let n = header.len();
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| {
        let mut s = String::new();
        for (i, c) in cells.iter().enumerate() {
            if i + 1 < n {
                s.push_str(&format!("{c:<w$}  ", w = widths[i]));
            } else {
                s.push_str(c);
            }
        }
        s.trim_end().to_owned()
    };
    let mut out = vec![line(header.to_vec())];
    out.extend(rows.iter().map(|r| line(r.iter().map(String::as_str).collect())));
    out
}

/// A JSON value for a person: strings bare, everything else compact JSON.
pub fn scalar(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64()
}

fn vec3(v: &Value, unit: &str) -> String {
    match v.as_array() {
        Some(a) if a.len() == 3 => {
            let c = |i: usize| num(&a[i]).map_or("?".into(), |x| format!("{x:+.4}"));
            format!("x {}  y {}  z {} {unit}", c(0), c(1), c(2))
        }
        _ => scalar(v),
    }
}

fn yes_no(v: &Value) -> &'static str {
    match v.as_bool() {
        Some(true) => "yes",
        Some(false) => "no",
        None => "?",
    }
}

fn us(v: &Value) -> String {
    num(v).map_or("?".into(), |x| format!("{x:.1} µs"))
}

/// One line describing a goal (`null`: none).
pub fn goal_line(g: &Value) -> String {
    if g.is_null() {
        return "none".into();
    }
    let pair = |v: &Value| match v.as_array() {
        Some(a) if a.len() == 2 => format!(
            "({}, {})",
            num(&a[0]).map_or("?".into(), |x| format!("{x}")),
            num(&a[1]).map_or("?".into(), |x| format!("{x}"))
        ),
        _ => scalar(v),
    };
    if let Some(w) = g.get("waypoints").and_then(Value::as_array) {
        let last = w.last().map(|p| {
            format!(
                ", last {} at t = {} s",
                pair(&p["point"]),
                num(&p["t"]).map_or("?".into(), |t| t.to_string())
            )
        });
        return format!("{} waypoints{}", w.len(), last.unwrap_or_default());
    }
    let mut s = format!("point {}", pair(&g["point"]));
    if let Some(v) = g.get("velocity").filter(|v| !v.is_null()) {
        s.push_str(&format!(" moving at {} m/s", pair(v)));
    }
    s
}

/// The goal in full: its kind and every waypoint.
pub fn goal(g: &Value) -> Vec<String> {
    let mut rows = vec![("goal".to_owned(), goal_line(g))];
    if let Some(w) = g.get("waypoints").and_then(Value::as_array) {
        for (i, p) in w.iter().enumerate() {
            rows.push((
                format!("  [{i}]"),
                format!("t {}  point {}", scalar(&p["t"]), scalar(&p["point"])),
            ));
        }
    }
    key_values(&rows)
}

/// The status view of `status` and `watch`.
pub fn status(s: &Value) -> Vec<String> {
    let mut rows: Vec<(String, String)> = Vec::new();
    let mut row = |k: &str, v: String| rows.push((k.to_owned(), v));
    let mut mode = scalar(&s["mode"]);
    if let Some(r) = s.get("safe_reason").and_then(Value::as_str) {
        mode.push_str(&format!(" ({r})"));
    }
    row("mode", mode);
    row("phase", scalar(&s["phase"]));
    row("walking", yes_no(&s["walking"]).into());
    row("can walk", yes_no(&s["can_walk"]).into());
    row("stance", scalar(&s["stance"]));
    row(
        "estop",
        if s["estop"].as_bool() == Some(true) { "ENGAGED".into() } else { "released".into() },
    );
    row("steps", scalar(&s["steps"]));
    if let Some(f) = s["footsteps"].as_array().and_then(|f| f.last()) {
        row("last step", footstep_line(f));
    }
    if let Some(t) = s.get("landing_target").filter(|t| !t.is_null()) {
        row("landing target", vec3(t, "m"));
    }
    if let Some(f) = s.get("fall").filter(|f| !f.is_null()) {
        row("fall", fall_line(f));
    }
    row("uptime", num(&s["uptime_s"]).map_or("?".into(), |t| format!("{t:.1} s")));
    let robot = &s["robot"];
    row(
        "robot",
        format!(
            "{}  t = {}",
            scalar(&robot["name"]),
            num(&robot["time"]).map_or("?".into(), |t| format!("{t:.3} s"))
        ),
    );
    row("CoM", vec3(&robot["com"], "m"));
    row("CoM velocity", vec3(&robot["com_velocity"], "m/s"));
    let contact = robot["contact"].as_array();
    row(
        "contact",
        match contact {
            // The server's order is [right, left].
            Some(c) if c.len() == 2 => format!("right {}  left {}", yes_no(&c[0]), yes_no(&c[1])),
            _ => "?".into(),
        },
    );
    let t = &s["ticks"];
    row(
        "ticks",
        format!("{}  ({} deadline misses)", scalar(&t["ticks"]), scalar(&t["deadline_misses"])),
    );
    row(
        "tick compute",
        format!(
            "p50 {}  p99 {}  max {}",
            us(&t["compute_p50_us"]),
            us(&t["compute_p99_us"]),
            us(&t["compute_max_us"])
        ),
    );
    row("tick jitter", format!("p99 {}  max {}", us(&t["jitter_p99_us"]), us(&t["jitter_max_us"])));
    row("safe entries", scalar(&s["safe_entries"]));
    let b = &s["bridge"];
    let mut bridge = scalar(&b["kind"]);
    if let Some(timing) = b.get("timing") {
        bridge.push_str(&format!(", {}", scalar(timing)));
    }
    bridge.push_str(if b["alive"].as_bool() == Some(true) { ", alive" } else { ", NOT alive" });
    row("bridge", bridge);
    let plugins: Vec<String> = s["plugins"]
        .as_array()
        .map(|a| a.iter().map(|p| scalar(&p["kind"])).collect())
        .unwrap_or_default();
    row("plugins", plugins.join("  "));
    row("goal", goal_line(s.get("goal").unwrap_or(&Value::Null)));
    row("planner fallbacks", scalar(&s["planner_fallbacks"]));
    key_values(&rows)
}

/// One touchdown: the step, the foot, where it landed and how far from its
/// target it did, horizontally.
pub fn footstep_line(f: &Value) -> String {
    let xy = |v: &Value| -> Option<(f64, f64)> { Some((v[0].as_f64()?, v[1].as_f64()?)) };
    let miss = match (xy(&f["target"]), xy(&f["position"])) {
        (Some(t), Some(p)) => {
            format!(", {:.1} mm from its target", (p.0 - t.0).hypot(p.1 - t.1) * 1e3)
        }
        _ => String::new(),
    };
    let contact = if f["contact"].as_bool() == Some(false) { ", no contact" } else { "" };
    format!(
        "#{} {} at t = {}: {}{miss}{contact}",
        scalar(&f["step"]),
        scalar(&f["side"]),
        num(&f["time"]).map_or("?".into(), |t| format!("{t:.3} s")),
        vec3(&f["position"], "m"),
    )
}

/// The last fall: when, why, and the torso tilt.
pub fn fall_line(f: &Value) -> String {
    format!(
        "{} at t = {}, tilt {}",
        scalar(&f["reason"]),
        num(&f["time"]).map_or("?".into(), |t| format!("{t:.3} s")),
        num(&f["tilt"]).map_or("?".into(), |t| format!("{t:.3} rad")),
    )
}

/// The mode view: the state machine's phase, whether the robot walks and whether it can.
pub fn mode(v: &Value) -> Vec<String> {
    key_values(&[
        ("phase".into(), scalar(&v["phase"])),
        ("walking".into(), yes_no(&v["walking"]).into()),
        ("can walk".into(), yes_no(&v["can_walk"]).into()),
    ])
}

/// The slots, one row per available plugin, the active one marked; then the active parameters.
pub fn plugin_list(slots: &Value) -> Vec<String> {
    let mut rows = Vec::new();
    let mut active = Vec::new();
    for slot in slots.as_array().into_iter().flatten() {
        let name = scalar(&slot["slot"]);
        let kind = scalar(&slot["active"]["kind"]);
        for p in slot["available"].as_array().into_iter().flatten() {
            let pname = scalar(&p["name"]);
            let mark = if pname == kind { "*" } else { "" };
            rows.push(vec![name.clone(), pname, mark.into(), scalar(&p["summary"])]);
        }
        active.push((format!("{name} = {kind}"), scalar(&slot["active"]["params"])));
    }
    let mut out = table(&["SLOT", "PLUGIN", "ACTIVE", "SUMMARY"], &rows);
    out.push(String::new());
    out.push("active parameters:".into());
    out.extend(key_values(&active).into_iter().map(|l| format!("  {l}")));
    out
}

fn bound(schema: &Value, key: &str) -> Option<String> {
    schema.get(key).and_then(Value::as_f64).map(|x| x.to_string())
}

/// `[lo, hi]`, `(lo, hi]`, `≥ lo`, ... from a JSON schema's bounds; arrays by their items.
pub fn range(schema: &Value) -> String {
    if schema["type"] == "array" {
        let items = schema.get("items").map(range).unwrap_or_default();
        let len = match (schema["minItems"].as_u64(), schema["maxItems"].as_u64()) {
            (Some(a), Some(b)) if a == b => format!("{a} × "),
            _ => String::new(),
        };
        return if items.is_empty() || items == "-" { "-".into() } else { format!("{len}{items}") };
    }
    let (lo, lo_open) = match (bound(schema, "minimum"), bound(schema, "exclusiveMinimum")) {
        (_, Some(x)) => (Some(x), true),
        (Some(x), None) => (Some(x), false),
        _ => (None, false),
    };
    let (hi, hi_open) = match (bound(schema, "maximum"), bound(schema, "exclusiveMaximum")) {
        (_, Some(x)) => (Some(x), true),
        (Some(x), None) => (Some(x), false),
        _ => (None, false),
    };
    let enums = schema.get("enum").and_then(Value::as_array);
    match (lo, hi, enums) {
        (_, _, Some(e)) => e.iter().map(scalar).collect::<Vec<_>>().join(" | "),
        (Some(l), Some(h), _) => {
            format!(
                "{}{l}, {h}{}",
                if lo_open { "(" } else { "[" },
                if hi_open { ")" } else { "]" }
            )
        }
        (Some(l), None, _) => format!("{} {l}", if lo_open { ">" } else { "≥" }),
        (None, Some(h), _) => format!("{} {h}", if hi_open { "<" } else { "≤" }),
        _ => "-".into(),
    }
}

/// A plugin's parameter schema as a table.
pub fn plugin_schema(slot: &str, info: &Value) -> Vec<String> {
    let mut out =
        vec![format!("{slot} plugin {}: {}", scalar(&info["name"]), scalar(&info["summary"]))];
    out.extend(schema_table(&info["params"]));
    out
}

/// The gait parameters' schema (`params/schema`) as a table.
pub fn params_schema(schema: &Value) -> Vec<String> {
    let mut out = vec![format!("gait parameters: {}", scalar(&schema["description"]))];
    out.extend(schema_table(schema));
    out
}

/// The properties of a parameter schema, one row each.
fn schema_table(schema: &Value) -> Vec<String> {
    let props = schema["properties"].as_object();
    let rows: Vec<Vec<String>> = props
        .into_iter()
        .flatten()
        .map(|(k, p)| {
            vec![
                k.clone(),
                scalar(&p["type"]),
                p.get("default").map(scalar).unwrap_or_else(|| "-".into()),
                range(p),
                p.get("description").map(scalar).unwrap_or_default(),
            ]
        })
        .collect();
    if rows.is_empty() {
        vec!["no parameters".into()]
    } else {
        table(&["PARAMETER", "TYPE", "DEFAULT", "RANGE", "DESCRIPTION"], &rows)
    }
}

/// An object's fields as key/value lines.
/// One line per robot: its name (or namespace) and, over HTTP, what it does.
pub fn robots(v: &Value) -> Vec<String> {
    let Some(list) = v.as_array() else { return vec![v.to_string()] };
    if list.is_empty() {
        return vec!["no robots".into()];
    }
    list.iter()
        .map(|r| {
            let s = |k: &str| r[k].as_str().unwrap_or("").to_owned();
            if r.get("name").is_some() {
                format!(
                    "{:<16} ns {:<16} {:<8} {:<16} {} steps{}",
                    s("name"),
                    s("namespace"),
                    s("mode"),
                    s("phase"),
                    r["steps"],
                    if r["estop"] == true { "  E-STOP" } else { "" }
                )
            } else {
                s("namespace")
            }
        })
        .collect()
}

pub fn object(v: &Value) -> Vec<String> {
    match v.as_object() {
        Some(m) => key_values(&m.iter().map(|(k, v)| (k.clone(), scalar(v))).collect::<Vec<_>>()),
        None => vec![scalar(v)],
    }
}

/// Prometheus text as a JSON object `{name: value}` (comments dropped, labels kept in the name).
pub fn metrics_json(text: &str) -> Value {
    let mut m = serde_json::Map::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
        if let Some((name, value)) = line.rsplit_once(' ') {
            let v = value
                .parse::<f64>()
                .ok()
                .and_then(serde_json::Number::from_f64)
                .map_or_else(|| Value::String(value.into()), Value::Number);
            m.insert(name.trim().to_owned(), v);
        }
    }
    Value::Object(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn ranges_read_like_intervals() {
        assert_eq!(range(&json!({"type": "number", "minimum": 0.0, "maximum": 1.0})), "[0, 1]");
        assert_eq!(
            range(&json!({"type": "number", "exclusiveMinimum": 0.0, "maximum": 1.0})),
            "(0, 1]"
        );
        assert_eq!(range(&json!({"type": "boolean"})), "-");
        assert_eq!(
            range(
                &json!({"type": "array", "minItems": 2, "maxItems": 2, "items": {"minimum": -1.0, "maximum": 1.0}})
            ),
            "2 × [-1, 1]"
        );
    }

    #[test]
    fn tables_align() {
        let t = table(&["A", "BB"], &[vec!["xyz".into(), "1".into()]]);
        assert_eq!(t, vec!["A    BB", "xyz  1"]);
        assert_eq!(
            key_values(&[("a".into(), "1".into()), ("bbb".into(), "2".into())]),
            vec!["a    1", "bbb  2"]
        );
    }

    #[test]
    fn footsteps_and_falls_read_as_one_line() {
        let f = json!({"step": 3, "time": 2.5, "side": "left", "target": [0.1, 0.2, 0.0],
                       "position": [0.1, 0.203, 0.0], "contact": true});
        assert_eq!(
            footstep_line(&f),
            "#3 left at t = 2.500 s: x +0.1000  y +0.2030  z +0.0000 m, 3.0 mm from its target"
        );
        let f = json!({"step": 4, "time": 3.0, "side": "right", "target": [0.0, 0.0, 0.0],
                       "position": [0.0, 0.0, 0.0], "contact": false});
        assert!(footstep_line(&f).ends_with("0.0 mm from its target, no contact"));
        let fall = json!({"time": 4.25, "reason": "tilt", "com": [0.0, 0.0, 0.5], "tilt": 0.61});
        assert_eq!(fall_line(&fall), "tilt at t = 4.250 s, tilt 0.610 rad");
        assert_eq!(
            mode(&json!({"phase": "held", "walking": false, "can_walk": true})),
            vec!["phase     held", "walking   no", "can walk  yes"]
        );
    }

    #[test]
    fn metrics_become_an_object() {
        let m = metrics_json(
            "# HELP x y\n# TYPE x counter\npointfoot_ticks_total 12\nup{a=\"b\"} 1.5\n",
        );
        assert_eq!(m, json!({"pointfoot_ticks_total": 12.0, "up{a=\"b\"}": 1.5}));
    }
}
