//! The subcommands, over any [`Transport`]: each builds its request from the
//! command line, sends it, and prints the answer (JSON with `--json`, else
//! the renderings of [`crate::output`]).

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use serde_json::{Map, Value, json};

use crate::output;
use crate::transport::{Answer, ClientError, Method, Transport};
use crate::{Command, EstopAction, GoalCommand, ModeAction, ParamsCommand, PluginsCommand};

fn print_lines(lines: &[String]) {
    let mut out = std::io::stdout().lock();
    for l in lines {
        let _ = writeln!(out, "{l}");
    }
}

fn print_json(v: &Value) {
    println!("{}", serde_json::to_string_pretty(v).unwrap_or_else(|_| v.to_string()));
}

/// Prints `v` as JSON, or as the lines `human` makes of it.
fn show(v: &Value, json: bool, human: impl FnOnce(&Value) -> Vec<String>) {
    if json { print_json(v) } else { print_lines(&human(v)) }
}

fn read_json(path: &Path, what: &str) -> Result<Value, ClientError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ClientError::Usage(format!("{what} {}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| ClientError::Usage(format!("{what} {}: not JSON: {e}", path.display())))
}

/// `KEY=VALUE` → (key, value): JSON when VALUE parses as JSON, else the string.
pub fn assignment(s: &str) -> Result<(String, Value), ClientError> {
    let (k, v) = s
        .split_once('=')
        .filter(|(k, _)| !k.trim().is_empty())
        .ok_or_else(|| ClientError::Usage(format!("`{s}`: expected KEY=VALUE")))?;
    let value = serde_json::from_str(v.trim()).unwrap_or_else(|_| Value::String(v.to_owned()));
    Ok((k.trim().to_owned(), value))
}

pub fn run(t: &dyn Transport, command: &Command, json: bool) -> Result<(), ClientError> {
    match command {
        Command::Status => show(&t.get_json("status")?, json, output::status),
        Command::Robots => show(&t.robots()?, json, output::robots),
        Command::Watch { count, interval } => watch(t, *count, *interval, json)?,
        Command::Goal(g) => goal(t, g, json)?,
        Command::Plugins(p) => plugins(t, p, json)?,
        Command::Params(ParamsCommand::Get) => show(&t.get_json("params")?, json, output::object),
        Command::Params(ParamsCommand::Describe) => {
            show(&t.get_json("params/schema")?, json, output::params_schema)
        }
        Command::Params(ParamsCommand::Set { assignments }) => {
            let params = t.get_json("params")?;
            let Value::Object(mut obj) = params else {
                return Err(ClientError::Protocol(format!(
                    "the params body is not an object: {params}"
                )));
            };
            for a in assignments {
                let (k, v) = assignment(a)?;
                obj.insert(k, v);
            }
            show(&t.put_json("params", &Value::Object(obj))?, json, output::object);
        }
        Command::Mode { action } => {
            let answer = match action.unwrap_or(ModeAction::Status).request() {
                None => t.get_json("mode")?,
                Some(mode) => t.put_json("mode", &json!({ "mode": mode }))?,
            };
            show(&answer, json, output::mode);
        }
        Command::Estop { action } => {
            let answer = match action.unwrap_or(EstopAction::Status) {
                EstopAction::Status => t.get_json("estop")?,
                a => t.put_json("estop", &json!({"engaged": a == EstopAction::On}))?,
            };
            show(&answer, json, |v| {
                vec![format!(
                    "estop  {}",
                    if v["engaged"] == true { "ENGAGED" } else { "released" }
                )]
            });
        }
        Command::Push { force, duration, body, point } => {
            let mut request = json!({"force": force, "duration": duration});
            if let Some(b) = body {
                request["body"] = json!(b);
            }
            if let Some(p) = point {
                request["point"] = json!(p);
            }
            let answer = t.request(Method::Post, "push", Some(&request))?.into_json();
            show(&answer, json, |v| {
                vec![format!(
                    "pushed {} with {} N for {} s",
                    v["body"].as_str().unwrap_or("?"),
                    v["force"],
                    v["duration"]
                )]
            });
        }
        Command::Metrics => match t.get("metrics")? {
            Answer::Text(text) if json => print_json(&output::metrics_json(&text)),
            Answer::Text(text) => print!("{text}"),
            Answer::Json(v) => print_json(&v),
        },
    }
    Ok(())
}

fn goal(t: &dyn Transport, g: &GoalCommand, json: bool) -> Result<(), ClientError> {
    match g {
        GoalCommand::Get => show(&t.get_json("goal")?, json, output::goal),
        GoalCommand::Set { x, y, velocity, waypoints } => {
            let body = match (x, y, waypoints) {
                (_, _, Some(file)) => {
                    let list = read_json(file, "--waypoints")?;
                    if !list.is_array() {
                        return Err(ClientError::Usage(format!(
                            "--waypoints {}: expected a JSON list [{{\"t\": 0.0, \"point\": [x, y]}}, ...]",
                            file.display()
                        )));
                    }
                    json!({"waypoints": list})
                }
                (Some(x), Some(y), None) => {
                    let mut b = json!({"point": [x, y]});
                    if let Some(v) = velocity {
                        b["velocity"] = json!(v);
                    }
                    b
                }
                _ => return Err(ClientError::Usage("give X Y or --waypoints FILE".into())),
            };
            show(&t.put_json("goal", &body)?, json, output::goal);
        }
        GoalCommand::Clear => {
            let answer = t.request(Method::Delete, "goal", None)?.into_json();
            show(&answer, json, |_| vec!["goal cleared".into()]);
        }
    }
    Ok(())
}

fn plugins(t: &dyn Transport, p: &PluginsCommand, json: bool) -> Result<(), ClientError> {
    match p {
        PluginsCommand::List => show(&t.get_json("plugins")?, json, output::plugin_list),
        PluginsCommand::Describe { slot, name } => {
            let view = t.get_json(&format!("plugins/{slot}"))?;
            let available = view["available"].as_array().cloned().unwrap_or_default();
            let info = available.iter().find(|p| p["name"] == name.as_str()).ok_or_else(|| {
                let names: Vec<String> =
                    available.iter().map(|p| output::scalar(&p["name"])).collect();
                ClientError::not_found(
                    "unknown_plugin",
                    format!(
                        "no plugin `{name}` in slot `{slot}` (available: {})",
                        names.join(", ")
                    ),
                    "kind",
                )
            })?;
            show(info, json, |i| output::plugin_schema(slot, i));
        }
        PluginsCommand::Set { slot, name, param, params } => {
            let params = match params {
                Some(file) => {
                    let v = read_json(file, "--params")?;
                    if !v.is_object() {
                        return Err(ClientError::Usage(format!(
                            "--params {}: expected a JSON object of parameters",
                            file.display()
                        )));
                    }
                    v
                }
                None => {
                    let mut m = Map::new();
                    for a in param {
                        let (k, v) = assignment(a)?;
                        m.insert(k, v);
                    }
                    Value::Object(m)
                }
            };
            let answer =
                t.put_json(&format!("plugins/{slot}"), &json!({"kind": name, "params": params}))?;
            show(&answer, json, |v| {
                let mut lines = vec![format!(
                    "{} {}: {}",
                    output::scalar(&v["slot"]),
                    output::scalar(&v["result"]),
                    output::scalar(&v["active"]["kind"])
                )];
                lines.extend(
                    output::object(&v["active"]["params"]).into_iter().map(|l| format!("  {l}")),
                );
                lines
            });
        }
    }
    Ok(())
}

/// Redraws the status view in place (cursor up, clear line) once per refresh.
fn watch(
    t: &dyn Transport,
    count: Option<u64>,
    interval: f64,
    json: bool,
) -> Result<(), ClientError> {
    if !(interval.is_finite() && interval >= 0.0) {
        return Err(ClientError::Usage(format!("--interval {interval}: give seconds ≥ 0")));
    }
    let mut stream = t.status_stream(Duration::from_secs_f64(interval))?;
    let mut drawn = 0usize;
    let mut n = 0u64;
    while count.is_none_or(|c| n < c) {
        let status = stream.next_status()?;
        n += 1;
        let mut out = std::io::stdout().lock();
        if json {
            let _ = writeln!(out, "{status}");
        } else {
            let mut lines = output::status(&status);
            lines.push(format!(
                "refresh {n}{}",
                count.map(|c| format!(" of {c}")).unwrap_or_default()
            ));
            if drawn > 0 {
                let _ = write!(out, "\x1b[{drawn}A");
            }
            for l in &lines {
                let _ = writeln!(out, "\x1b[2K{l}");
            }
            drawn = lines.len();
        }
        let _ = out.flush();
    }
    Ok(())
}
