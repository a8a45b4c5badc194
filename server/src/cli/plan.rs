//! `pointfoot plan`: one CTVR footstep plan from a JSON request
//! (schema: docs/plan-request.md; BRIEF §2).
//!
//! Bad requests are reported with the offending field and a non-zero exit;
//! a plan that did not converge is still an answer (exit 0, `converged`
//! false, `failure` says why).

use std::io::Read;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use pointfoot_plugins::pip::{self, PipState};
use pointfoot_plugins::{
    FootstepPlanner, HeightSurface, PLANNERS, PlanRequest, PluginSpec, SURFACES, Side, StepLimits,
};
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// JSON request file; `-` or nothing reads standard input.
    pub request: Option<PathBuf>,
    /// Add the predicted CoM path before and after the switch.
    #[arg(long)]
    pub trajectory: bool,
    /// Pretty-print the JSON answer.
    #[arg(long)]
    pub pretty: bool,
    /// Print every surface and planner with its parameter schema, and exit.
    #[arg(long)]
    pub describe: bool,
    /// Plan this many times and add timing statistics (`timing`); the plan printed is the first.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub repeat: u32,
    /// Serve plans over Zenoh on this key instead (a remote planner, docs/remote-planner.md).
    #[arg(long, value_name = "KEY", conflicts_with_all = ["request", "describe", "repeat", "trajectory"])]
    pub serve: Option<String>,
    /// With --serve: the planner used when a request has none, as `{kind, params}` JSON.
    #[arg(long, value_name = "JSON", default_value = r#"{"kind": "newton"}"#, requires = "serve")]
    pub planner: String,
    /// With --serve: the Zenoh endpoint to connect to (the server's session).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447", requires = "serve")]
    pub connect: String,
    /// With --serve: stop after this many seconds (default: until interrupted).
    #[arg(long, value_name = "SECONDS", requires = "serve")]
    pub run_for: Option<f64>,
}

/// Top-level request keys (docs/plan-request.md).
const KEYS: &[&str] = &[
    "surface",
    "planner",
    "state",
    "stance",
    "time_to_switch",
    "t_reversal",
    "swing_side",
    "limits",
    "goal",
    "terrain",
];

/// A parsed request: the plugins built and validated, the planning inputs.
pub struct Parsed {
    pub surface_kind: String,
    pub planner_kind: String,
    pub surface: Box<dyn HeightSurface>,
    pub terrain: Box<dyn HeightSurface>,
    pub planner: Box<dyn FootstepPlanner>,
    pub request: PlanRequest,
}

fn field<T: DeserializeOwned>(obj: &Map<String, Value>, name: &str) -> Result<Option<T>> {
    match obj.get(name) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => serde_json::from_value(v.clone())
            .map(Some)
            .map_err(|e| anyhow!("request field `{name}`: {e}")),
    }
}

fn required<T: DeserializeOwned>(obj: &Map<String, Value>, name: &str) -> Result<T> {
    field(obj, name)?.ok_or_else(|| anyhow!("request field `{name}` is missing"))
}

/// Parse and validate a request document; every error names its field.
pub fn parse_request(doc: &Value) -> Result<Parsed> {
    let obj = doc.as_object().ok_or_else(|| anyhow!("the request must be a JSON object"))?;
    if let Some(k) = obj.keys().find(|k| !KEYS.contains(&k.as_str())) {
        bail!("unknown request field `{k}` (known: {})", KEYS.join(", "));
    }
    let surface_spec: PluginSpec = required(obj, "surface")?;
    let planner_spec: PluginSpec = required(obj, "planner")?;
    let terrain_spec: PluginSpec = field(obj, "terrain")?
        .unwrap_or_else(|| PluginSpec::with_params("flat", json!({"z0": 0.0})));
    let surface = SURFACES.build(&surface_spec).context("request field `surface`")?;
    let terrain = SURFACES.build(&terrain_spec).context("request field `terrain`")?;
    let planner = PLANNERS.build(&planner_spec).context("request field `planner`")?;
    let request = PlanRequest {
        state: required::<PipState>(obj, "state")?,
        stance: required(obj, "stance")?,
        time_to_switch: required(obj, "time_to_switch")?,
        t_reversal: field(obj, "t_reversal")?,
        swing_side: required::<Side>(obj, "swing_side")?,
        limits: field::<StepLimits>(obj, "limits")?,
        goal: field(obj, "goal")?,
        heading: 0.0,
    };
    request.validate()?;
    Ok(Parsed {
        surface_kind: surface_spec.kind,
        planner_kind: planner_spec.kind,
        surface,
        terrain,
        planner,
        request,
    })
}

fn sample(surface: &dyn HeightSurface, t: f64, s: &PipState) -> Value {
    json!({"t": t, "x": s.x, "xd": s.xd, "y": s.y, "yd": s.yd, "z": surface.height(s.x, s.y)})
}

/// Plan and render the answer as JSON.
pub fn answer(parsed: &Parsed, with_trajectory: bool, repeat: u32) -> Result<Value> {
    let Parsed { surface, terrain, planner, request, .. } = parsed;
    let start = Instant::now();
    let plan = planner.plan(request, surface.as_ref(), terrain.as_ref())?;
    let solve_time_us = start.elapsed().as_secs_f64() * 1e6;
    let common = planner.common();
    let t_reversal = request.t_reversal.unwrap_or(common.t_reversal);
    let s = plan.switch_state;
    let mut out = json!({
        "planner": parsed.planner_kind,
        "surface": parsed.surface_kind,
        "footstep": plan.footstep,
        "switch_state": {"x": s.x, "xd": s.xd, "y": s.y, "yd": s.yd},
        "residual": plan.residual.map(|r| if r.is_finite() { json!(r) } else { Value::Null }),
        "iterations": plan.iterations,
        "converged": plan.converged,
        "failure": plan.failure,
        "goal_offset": plan.goal_offset,
        "root_residual": plan.root_residual.map(|r| if r.is_finite() { json!(r) } else { Value::Null }),
        "t_reversal": t_reversal,
        "solve_time_us": solve_time_us,
    });
    if repeat > 1 {
        let mut times = Vec::with_capacity(repeat as usize);
        for _ in 0..repeat {
            let t = Instant::now();
            std::hint::black_box(planner.plan(
                std::hint::black_box(request),
                surface.as_ref(),
                terrain.as_ref(),
            )?);
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(f64::total_cmp);
        let q = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
        out["timing"] = json!({"runs": repeat, "min_us": times[0], "median_us": q(0.5), "p99_us": q(0.99), "max_us": times[times.len() - 1]});
    }
    if with_trajectory {
        let dt = common.dt;
        let mut before = vec![sample(surface.as_ref(), 0.0, &request.state)];
        pip::integrate_observed(
            surface.as_ref(),
            &request.stance,
            &request.state,
            0.0,
            request.time_to_switch,
            dt,
            |t, st| before.push(sample(surface.as_ref(), t, st)),
        )?;
        let mut after = vec![sample(surface.as_ref(), 0.0, &s)];
        let horizon = t_reversal[0].max(t_reversal[1]);
        // An infeasible continuation ends the path where it fails.
        let _ = pip::integrate_observed(
            surface.as_ref(),
            &plan.footstep,
            &s,
            0.0,
            horizon,
            dt,
            |t, st| after.push(sample(surface.as_ref(), t, st)),
        );
        out["trajectory"] = json!({"before": before, "after": after, "stance_before": request.stance, "stance_after": plan.footstep});
    }
    Ok(out)
}

/// Answers one remote planning query: the request with the default planner
/// filled in; errors are `{error, detail}` for `reply_err`.
pub fn serve_one(payload: &[u8], default_planner: &Value) -> std::result::Result<Value, Value> {
    let err = |error: &str, detail: String| json!({"error": error, "detail": detail});
    let mut doc: Value = serde_json::from_slice(payload)
        .map_err(|e| err("bad_request", format!("the request is not valid JSON: {e}")))?;
    if let Some(obj) = doc.as_object_mut() {
        obj.entry("planner").or_insert_with(|| default_planner.clone());
    }
    let parsed = parse_request(&doc).map_err(|e| err("invalid_field", format!("{e:#}")))?;
    answer(&parsed, false, 1).map_err(|e| err("infeasible", format!("{e:#}")))
}

fn serve(args: &PlanArgs, key: &str) -> Result<()> {
    use zenoh::Wait;
    let planner: Value = serde_json::from_str(&args.planner).context("--planner is not JSON")?;
    PLANNERS
        .build(&serde_json::from_value::<PluginSpec>(planner.clone()).context("--planner")?)
        .context("--planner")?;
    let connect = [args.connect.clone()];
    let c = pointfoot_net::zenoh_config(&pointfoot_net::SessionSpec::peer(&[], &connect))
        .context("--connect")?;
    let session =
        zenoh::open(c).wait().map_err(|e| anyhow!("opening Zenoh to {}: {e}", args.connect))?;
    // Plans are short (tens of µs): answering on Zenoh's callback thread is fine.
    let _queryable = session
        .declare_queryable(key)
        .callback(move |query| {
            let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            let sent = match serve_one(&payload, &planner) {
                Ok(v) => query
                    .reply(query.key_expr().clone(), serde_json::to_vec(&v).unwrap_or_default())
                    .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
                    .wait(),
                Err(e) => query
                    .reply_err(serde_json::to_vec(&e).unwrap_or_default())
                    .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
                    .wait(),
            };
            if let Err(e) = sent {
                tracing::warn!("replying to a plan query: {e}");
            }
        })
        .wait()
        .map_err(|e| anyhow!("declaring the queryable {key}: {e}"))?;
    eprintln!("pointfoot plan: serving {} on {key} via {}", args.planner, args.connect);
    let start = Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(100));
        if args.run_for.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
            return Ok(());
        }
    }
}

pub fn run(args: PlanArgs) -> Result<()> {
    if let Some(key) = args.serve.clone() {
        return serve(&args, &key);
    }
    if args.describe {
        let d = json!({"surfaces": SURFACES.describe(), "planners": PLANNERS.describe()});
        println!("{}", serde_json::to_string_pretty(&d)?);
        return Ok(());
    }
    let text = match &args.request {
        Some(p) if p.as_os_str() != "-" => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
        _ => {
            let mut s = String::new();
            std::io::stdin().read_to_string(&mut s).context("reading standard input")?;
            s
        }
    };
    let doc: Value = serde_json::from_str(&text).context("the request is not valid JSON")?;
    let parsed = parse_request(&doc)?;
    let out = answer(&parsed, args.trajectory, args.repeat)?;
    if args.pretty {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("{}", serde_json::to_string(&out)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request() -> Value {
        json!({
            "surface": {"kind": "flat", "params": {"z0": 0.85}},
            "planner": {"kind": "newton"},
            "state": {"x": 0.0, "xd": 0.3, "y": 0.0, "yd": 0.1},
            "stance": [0.0, -0.1, 0.0],
            "time_to_switch": 0.1,
            "t_reversal": [0.2, 0.2],
            "swing_side": "left"
        })
    }

    /// The answer on flat ground is the LIPM closed form (BRIEF §2), 1e-6 m.
    #[test]
    fn flat_answer_is_the_closed_form() {
        let out = answer(&parse_request(&request()).unwrap(), true, 3).unwrap();
        let w = (9.81f64 / 0.85).sqrt();
        let (c, s) = ((w * 0.1f64).cosh(), (w * 0.1f64).sinh());
        let (xs, xds) = (0.3 / w * s, 0.3 * c);
        let (ys, yds) = (-0.1 + 0.1 * c + 0.1 / w * s, w * 0.1 * s + 0.1 * c);
        let t = (w * 0.2f64).tanh();
        let fx = out["footstep"][0].as_f64().unwrap();
        let fy = out["footstep"][1].as_f64().unwrap();
        assert!((fx - (xs + xds / (w * t))).abs() < 1e-6, "{fx}");
        assert!((fy - (ys + yds / (w * t))).abs() < 1e-6, "{fy}");
        assert_eq!(out["converged"], json!(true));
        assert_eq!(out["timing"]["runs"], json!(3));
        let before = out["trajectory"]["before"].as_array().unwrap();
        assert!((before.last().unwrap()["t"].as_f64().unwrap() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("state", json!({"x": 0.0}), "`state`"),
            ("stance", json!([0.0, 1.0]), "`stance`"),
            ("time_to_switch", json!("soon"), "`time_to_switch`"),
            ("swing_side", json!("both"), "`swing_side`"),
            ("goal", json!([1.0]), "`goal`"),
            ("limits", json!({"step_x": [0.0, 1.0]}), "`limits`"),
            ("terrain", json!({"kind": "lava"}), "`terrain`"),
        ];
        for (key, value, want) in cases {
            let mut r = request();
            r[key] = value;
            let e = parse_request(&r).err().map(|e| format!("{e:#}")).unwrap_or_default();
            assert!(e.contains(want), "{key}: {e}");
        }
        let mut r = request();
        r.as_object_mut().unwrap().remove("swing_side");
        let e = parse_request(&r).err().map(|e| format!("{e:#}")).unwrap_or_default();
        assert!(e.contains("`swing_side` is missing"), "{e}");
    }
}
