//! `pointfoot pipwalk`: step-to-step walking of the PIP alone with a planner
//! plugin in the loop (issue 3 item 6), from a TOML scenario.
//!
//! Each step: the CoM evolves on the stance foot, the planner runs at
//! `plan_fraction` of the step (paper §III: 60-70 % of the lift), the feet
//! switch instantly at `step_time`, the landing foot gets optional Gaussian
//! placement noise, pushes are velocity impulses at a switch, and the goal may
//! move. Prints a JSON summary; optionally writes a per-step trace (CSV or
//! JSON) and PNG phase portraits in the style of the paper's Fig. 3.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use plotters::prelude::*;
use pointfoot_plugins::gait::{
    WalkError, WalkTiming, lipm_step_eigenvalue, step_map_linearization, walk_step,
};
use pointfoot_plugins::pip::{self, GRAVITY, PipState};
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS, PluginSpec, SURFACES, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use serde_json::{Value, json};

#[derive(Debug, Args)]
pub struct PipwalkArgs {
    /// TOML scenario (docs/experiments.md lists the keys).
    pub scenario: PathBuf,
    /// Override the scenario's step count.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Override the planner's [t'x, t'y] as `TX,TY`.
    #[arg(long, value_delimiter = ',')]
    pub t_reversal: Option<Vec<f64>>,
    /// Override the foot-placement noise (standard deviation per axis, m).
    #[arg(long)]
    pub noise: Option<f64>,
    /// Override the random seed of the noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the planner kind (its parameters are kept).
    #[arg(long)]
    pub planner: Option<String>,
    /// Write a per-step trace; `.csv` gives CSV, anything else JSON.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Write phase portraits PREFIX_x.png, PREFIX_y.png and the height profile PREFIX_z.png.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// How many final steps the phase portraits show.
    #[arg(long, default_value_t = 3)]
    pub plot_steps: usize,
    /// Linearize the step-to-step map at the initial state and print its eigenvalues.
    #[arg(long)]
    pub linearize: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scenario {
    steps: u64,
    #[serde(default = "default_step_time")]
    step_time: f64,
    #[serde(default = "default_plan_fraction")]
    plan_fraction: f64,
    #[serde(default = "default_dt")]
    dt: f64,
    #[serde(default)]
    seed: u64,
    /// Fall when the CoM is farther than this from the stance foot at a switch (m).
    #[serde(default = "default_max_lean")]
    max_lean: f64,
    initial: Initial,
    surface: PluginSpec,
    #[serde(default = "default_terrain")]
    terrain: PluginSpec,
    planner: PluginSpec,
    #[serde(default)]
    noise: Noise,
    #[serde(default)]
    push: Vec<Push>,
    goal: Option<Goal>,
}

fn default_step_time() -> f64 {
    0.33
}
fn default_plan_fraction() -> f64 {
    0.65
}
fn default_dt() -> f64 {
    0.001
}
fn default_max_lean() -> f64 {
    0.7
}
fn default_terrain() -> PluginSpec {
    PluginSpec::with_params("flat", json!({"z0": 0.0}))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Initial {
    state: PipState,
    /// Stance foot [x, y]; z from the terrain.
    stance: [f64; 2],
    swing_side: Side,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Noise {
    /// Standard deviation of the landing position per axis (m).
    #[serde(default)]
    foot_placement: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Push {
    /// Applied at the switch that ends this step.
    step: u64,
    /// Velocity impulse [dxd, dyd] (m/s).
    dv: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Goal {
    start: [f64; 2],
    #[serde(default)]
    velocity: [f64; 2],
    /// The goal stops moving after this many seconds.
    #[serde(default = "default_goal_duration")]
    duration: f64,
}

fn default_goal_duration() -> f64 {
    f64::INFINITY
}

impl Goal {
    fn at(&self, t: f64) -> [f64; 2] {
        let t = t.min(self.duration);
        [self.start[0] + self.velocity[0] * t, self.start[1] + self.velocity[1] * t]
    }
}

impl Scenario {
    fn validate(&self) -> Result<()> {
        let checks = [
            ("step_time", self.step_time > 0.0 && self.step_time <= 5.0, "must be in (0, 5] s"),
            ("plan_fraction", (0.0..1.0).contains(&self.plan_fraction), "must be in [0, 1)"),
            ("dt", self.dt > 0.0 && self.dt <= 0.05, "must be in (0, 0.05] s"),
            ("max_lean", self.max_lean > 0.0, "must be positive"),
            (
                "noise.foot_placement",
                self.noise.foot_placement >= 0.0 && self.noise.foot_placement.is_finite(),
                "must be finite and >= 0",
            ),
            ("initial.state", self.initial.state.is_finite(), "must be finite"),
        ];
        for (field, ok, why) in checks {
            if !ok {
                bail!("scenario field `{field}` {why}");
            }
        }
        if let Some(i) =
            self.push.iter().position(|p| !(p.dv[0].is_finite() && p.dv[1].is_finite()))
        {
            bail!("scenario field `push[{i}].dv` must be finite");
        }
        if let Some(g) = &self.goal
            && !(g.start.iter().chain(g.velocity.iter()).all(|v| v.is_finite())
                && g.duration >= 0.0)
        {
            bail!(
                "scenario field `goal` needs finite `start` and `velocity` and a non-negative `duration`"
            );
        }
        if !self.initial.stance.iter().all(|v| v.is_finite()) {
            bail!("scenario field `initial.stance` must be finite");
        }
        Ok(())
    }
}

/// One row of the trace.
#[derive(Debug, Clone, serde::Serialize)]
struct StepRecord {
    step: u64,
    t: f64,
    stance: [f64; 3],
    footstep: [f64; 3],
    planned_footstep: [f64; 3],
    switch_state: PipState,
    predicted_switch: PipState,
    com_z: f64,
    residual: [f64; 2],
    root_residual: [f64; 2],
    iterations: u32,
    converged: bool,
    failure: Option<String>,
    plan_us: f64,
    goal: Option<[f64; 2]>,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

/// Sampled CoM for plotting: (step, t, state, z).
type Sample = (u64, f64, PipState, f64);

/// Box-Muller standard normal (rand 0.9 has no normal distribution without rand_distr).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn json_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

pub fn run(args: PipwalkArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.scenario)
        .with_context(|| format!("reading {}", args.scenario.display()))?;
    let mut sc: Scenario = toml::from_str(&text)
        .with_context(|| format!("parsing scenario {}", args.scenario.display()))?;
    if let Some(n) = args.steps {
        sc.steps = n;
    }
    if let Some(sigma) = args.noise {
        sc.noise.foot_placement = sigma;
    }
    if let Some(seed) = args.seed {
        sc.seed = seed;
    }
    if let Some(kind) = &args.planner {
        sc.planner.kind = kind.clone();
    }
    if let Some(t) = &args.t_reversal {
        if t.len() != 2 {
            bail!("--t-reversal takes two values TX,TY, got {}", t.len());
        }
        let params = match &mut sc.planner.params {
            Value::Object(m) => m,
            v => {
                *v = json!({});
                v.as_object_mut().context("planner params")?
            }
        };
        params.insert("t_reversal".into(), json!([t[0], t[1]]));
    }
    sc.validate()?;
    let surface = SURFACES.build(&sc.surface).context("scenario field `surface`")?;
    let terrain = SURFACES.build(&sc.terrain).context("scenario field `terrain`")?;
    let planner = PLANNERS.build(&sc.planner).context("scenario field `planner`")?;
    let timing = WalkTiming { step_time: sc.step_time, plan_fraction: sc.plan_fraction, dt: sc.dt };
    let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
    let (sx, sy) = (sc.initial.stance[0], sc.initial.stance[1]);
    let mut stance = [sx, sy, terrain.height(sx, sy)];
    let mut state = sc.initial.state;
    let mut side = sc.initial.swing_side;

    let linearization = if args.linearize {
        Some(linearize(
            &sc,
            planner.as_ref(),
            surface.as_ref(),
            terrain.as_ref(),
            stance,
            state,
            side,
            &timing,
        ))
    } else {
        None
    };

    let mut records: Vec<StepRecord> = Vec::with_capacity(sc.steps.min(1_000_000) as usize);
    // CoM samples of the last `plot_steps` steps only (a ring of steps), so
    // a walk that falls early still plots its final steps.
    let mut recent: std::collections::VecDeque<Vec<Sample>> = std::collections::VecDeque::new();
    let mut fall: Option<(u64, String)> = None;
    let mut t = 0.0;
    let bar = super::progress(Some(sc.steps), "steps");
    for k in 0..sc.steps {
        if k % 256 == 0 {
            bar.set_position(k);
        }
        let goal = sc.goal.as_ref().map(|g| g.at(t));
        let keep = args.plot.is_some() && args.plot_steps > 0;
        let mut samples: Vec<Sample> = Vec::new();
        if keep {
            samples.push((k, t, state, surface.height(state.x, state.y)));
        }
        let outcome = walk_step(
            planner.as_ref(),
            surface.as_ref(),
            terrain.as_ref(),
            stance,
            state,
            side,
            goal,
            &timing,
            t,
            |tt, s| {
                if keep {
                    samples.push((k, tt, *s, surface.height(s.x, s.y)));
                }
            },
        );
        if keep {
            recent.push_back(samples);
            if recent.len() > args.plot_steps {
                recent.pop_front();
            }
        }
        let out = match outcome {
            Ok(o) => o,
            Err(WalkError::Plan(e)) => {
                fall = Some((k, format!("planner error: {e}")));
                break;
            }
            Err(WalkError::Pip(e)) => {
                fall = Some((k, format!("PIP infeasible: {e}")));
                break;
            }
            Err(e) => {
                fall = Some((k, e.to_string()));
                break;
            }
        };
        let plan = out.plan;
        let mut landing = plan.footstep;
        if sc.noise.foot_placement > 0.0 {
            landing[0] += sc.noise.foot_placement * normal(&mut rng);
            landing[1] += sc.noise.foot_placement * normal(&mut rng);
            landing[2] = terrain.height(landing[0], landing[1]);
        }
        let mut next = out.switch_state;
        for p in sc.push.iter().filter(|p| p.step == k) {
            next.xd += p.dv[0];
            next.yd += p.dv[1];
        }
        t += sc.step_time;
        // The planner's time excludes the simulation: measure it separately.
        let plan_us = out.plan_seconds * 1e6;
        records.push(StepRecord {
            step: k,
            t,
            stance,
            footstep: landing,
            planned_footstep: plan.footstep,
            switch_state: out.switch_state,
            predicted_switch: plan.switch_state,
            com_z: surface.height(out.switch_state.x, out.switch_state.y),
            residual: plan.residual,
            root_residual: plan.root_residual,
            iterations: plan.iterations,
            converged: plan.converged,
            failure: plan.failure.map(|f| format!("{f:?}").to_lowercase()),
            plan_us,
            goal,
        });
        let lean = (next.x - landing[0]).hypot(next.y - landing[1]);
        if lean.is_nan() || lean > sc.max_lean {
            fall = Some((
                k,
                format!(
                    "CoM {lean:.3} m from the new stance foot exceeds max_lean {}",
                    sc.max_lean
                ),
            ));
            break;
        }
        stance = landing;
        state = next;
        side = side.other();
    }
    bar.finish_and_clear();
    let summary =
        summarize(&sc, &args, &records, &fall, state, stance, t, surface.as_ref(), linearization);
    if let Some(path) = &args.trace {
        write_trace(path, &records)?;
    }
    let samples: Vec<Sample> = recent.into_iter().flatten().collect();
    if let Some(prefix) = &args.plot {
        plot(
            prefix,
            &samples,
            &records,
            surface.as_ref(),
            terrain.as_ref(),
            planner.as_ref(),
            &timing,
        )?;
    }
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn linearize(
    sc: &Scenario,
    planner: &dyn FootstepPlanner,
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
    stance: [f64; 3],
    state: PipState,
    side: Side,
    timing: &WalkTiming,
) -> Value {
    let rel = [state.x - stance[0], state.xd, state.y - stance[1], state.yd];
    let t_rev = planner.common().t_reversal;
    let dz = surface.height(state.x, state.y) - stance[2];
    let w = (GRAVITY / dz).sqrt();
    let predicted = [
        lipm_step_eigenvalue(w, sc.step_time, t_rev[0]),
        lipm_step_eigenvalue(w, sc.step_time, t_rev[1]),
    ];
    match step_map_linearization(planner, surface, terrain, stance, rel, side, timing) {
        Ok(map) => json!({
            "eigenvalues": map.eigenvalues.iter().map(|e| json!([e.0, e.1])).collect::<Vec<_>>(),
            "spectral_radius": map.eigenvalues.iter().map(|e| e.0.hypot(e.1)).fold(0.0, f64::max),
            "lipm_prediction": predicted,
        }),
        Err(e) => json!({"error": e.to_string(), "lipm_prediction": predicted}),
    }
}

#[allow(clippy::too_many_arguments)]
fn summarize(
    sc: &Scenario,
    args: &PipwalkArgs,
    records: &[StepRecord],
    fall: &Option<(u64, String)>,
    state: PipState,
    stance: [f64; 3],
    t: f64,
    surface: &dyn HeightSurface,
    linearization: Option<Value>,
) -> Value {
    let lengths: Vec<f64> = records.iter().map(|r| (r.footstep[0] - r.stance[0]).abs()).collect();
    let widths: Vec<f64> = records.iter().map(|r| (r.footstep[1] - r.stance[1]).abs()).collect();
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    let min = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::min);
    let tail = records.len().saturating_sub(1000);
    let mut times: Vec<f64> = records.iter().map(|r| r.plan_us).collect();
    times.sort_by(f64::total_cmp);
    // Reversal error of the search itself, over the steps whose root was
    // reachable (an unreachable root has a non-zero residual by definition).
    let mut res: Vec<f64> = records
        .iter()
        .filter(|r| r.failure.as_deref() != Some("unreachable"))
        .map(|r| r.root_residual[0].abs().max(r.root_residual[1].abs()))
        .collect();
    res.sort_by(f64::total_cmp);
    let n = records.len().max(1) as f64;
    // Per-step multiplier of the switch velocity, v_{k+1}/v_k, over the first
    // 20 steps whose plan was not clamped (the velocity at the end of step
    // k + 1 depends on the foot planned during step k); experiment (b)
    // compares it with the eigenvalues of the step-to-step map.
    let ratio = |axis: usize| -> Value {
        let mut r: Vec<f64> = records
            .windows(2)
            .filter(|w| w[0].failure.is_none())
            .take(20)
            .filter_map(|w| {
                let (a, b) = if axis == 0 {
                    (w[0].switch_state.xd, w[1].switch_state.xd)
                } else {
                    (w[0].switch_state.yd, w[1].switch_state.yd)
                };
                (a.abs() > 1e-9).then_some(b / a)
            })
            .collect();
        r.sort_by(f64::total_cmp);
        if r.is_empty() { Value::Null } else { json!(r[r.len() / 2]) }
    };
    let goal_distance = sc.goal.as_ref().map(|g| {
        let p = g.at(t);
        (state.x - p[0]).hypot(state.y - p[1])
    });
    let zs: Vec<f64> = records.iter().map(|r| r.com_z).collect();
    let unreachable =
        records.iter().filter(|r| r.failure.as_deref() == Some("unreachable")).count();
    json!({
        "scenario": args.scenario.display().to_string(),
        "planner": sc.planner.kind,
        "surface": sc.surface.kind,
        "steps": records.len(),
        "fell": fall.is_some(),
        "fall_step": fall.as_ref().map(|f| f.0),
        "fall_reason": fall.as_ref().map(|f| f.1.clone()),
        "max_step_length": json_or_null(max(&lengths)),
        "max_step_width": json_or_null(max(&widths)),
        "min_step_width": json_or_null(min(&widths)),
        "last_1000": {
            "max_step_length": json_or_null(max(&lengths[tail..])),
            "max_step_width": json_or_null(max(&widths[tail..])),
            "min_step_width": json_or_null(min(&widths[tail..])),
        },
        "final_com": [state.x, state.y, surface.height(state.x, state.y)],
        "final_stance": stance,
        "final_step_length": records.last().map(|r| (r.footstep[0] - r.stance[0]).abs()),
        "final_step_width": records.last().map(|r| (r.footstep[1] - r.stance[1]).abs()),
        "final_goal_distance": goal_distance,
        "com_z": {"min": json_or_null(min(&zs)), "max": json_or_null(max(&zs))},
        "planner_time_us": {
            "mean": json_or_null(times.iter().sum::<f64>() / n),
            "p50": json_or_null(percentile(&times, 0.5)),
            "p99": json_or_null(percentile(&times, 0.99)),
            "max": json_or_null(max(&times)),
        },
        "root_residual_abs": {"p50": json_or_null(percentile(&res, 0.5)), "p99": json_or_null(percentile(&res, 0.99)), "max": json_or_null(max(&res))},
        "iterations_mean": records.iter().map(|r| r.iterations as f64).sum::<f64>() / n,
        "converged_fraction": records.iter().filter(|r| r.converged).count() as f64 / n,
        "unreachable_steps": unreachable,
        "switch_velocity_ratio": [ratio(0), ratio(1)],
        "step_map": linearization,
    })
}

fn write_trace(path: &Path, records: &[StepRecord]) -> Result<()> {
    let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let text = if is_csv {
        let mut s = String::from(
            "step,t,stance_x,stance_y,stance_z,foot_x,foot_y,foot_z,planned_x,planned_y,x,xd,y,yd,com_z,pred_x,pred_xd,pred_y,pred_yd,residual_x,residual_y,root_residual_x,root_residual_y,iterations,converged,failure,plan_us\n",
        );
        for r in records {
            let w = &r.switch_state;
            let p = &r.predicted_switch;
            s.push_str(&format!(
                "{},{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{:e},{},{},{},{:.2}\n",
                r.step,
                r.t,
                r.stance[0],
                r.stance[1],
                r.stance[2],
                r.footstep[0],
                r.footstep[1],
                r.footstep[2],
                r.planned_footstep[0],
                r.planned_footstep[1],
                w.x,
                w.xd,
                w.y,
                w.yd,
                r.com_z,
                p.x,
                p.xd,
                p.y,
                p.yd,
                r.residual[0],
                r.residual[1],
                r.root_residual[0],
                r.root_residual[1],
                r.iterations,
                r.converged,
                r.failure.as_deref().unwrap_or(""),
                r.plan_us
            ));
        }
        s
    } else {
        serde_json::to_string(records)?
    };
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn with_suffix(prefix: &Path, suffix: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

const PALETTE: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];

/// Phase portraits x–ẋ and y–ẏ of the final steps (paper Fig. 3 a, b): the
/// actual CoM path per step (solid), the planner's predicted path after the
/// switch (thin), switching states (◇) and footsteps on ẋ = 0 (★ as crosses);
/// plus CoM height and terrain against x.
fn plot(
    prefix: &Path,
    samples: &[Sample],
    records: &[StepRecord],
    surface: &dyn HeightSurface,
    terrain: &dyn HeightSurface,
    planner: &dyn FootstepPlanner,
    timing: &WalkTiming,
) -> Result<()> {
    if samples.is_empty() {
        bail!("no samples to plot");
    }
    let steps: Vec<u64> = {
        let mut s: Vec<u64> = samples.iter().map(|s| s.0).collect();
        s.dedup();
        s
    };
    let t_rev = planner.common().t_reversal;
    // Predicted paths: from each plotted step's predicted switch with its planned foot.
    let mut predicted: Vec<(u64, Vec<PipState>)> = Vec::new();
    for r in records.iter().filter(|r| steps.contains(&r.step)) {
        let mut path = vec![r.predicted_switch];
        let horizon = t_rev[0].max(t_rev[1]).max(timing.step_time);
        let _ = pip::integrate_observed(
            surface,
            &r.planned_footstep,
            &r.predicted_switch,
            0.0,
            horizon,
            timing.dt,
            |_, s| path.push(*s),
        );
        predicted.push((r.step, path));
    }
    for (axis, name) in [(0usize, "x"), (1, "y")] {
        let pos = |s: &PipState| if axis == 0 { s.x } else { s.y };
        let vel = |s: &PipState| if axis == 0 { s.xd } else { s.yd };
        let (mut x0, mut x1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for s in samples.iter().map(|s| &s.2).chain(predicted.iter().flat_map(|p| p.1.iter())) {
            x0 = x0.min(pos(s));
            x1 = x1.max(pos(s));
            v0 = v0.min(vel(s));
            v1 = v1.max(vel(s));
        }
        for r in records.iter().filter(|r| steps.contains(&r.step)) {
            let f = if axis == 0 { r.footstep[0] } else { r.footstep[1] };
            x0 = x0.min(f);
            x1 = x1.max(f);
        }
        let (px, pv) = (0.05 * (x1 - x0).max(1e-3), 0.05 * (v1 - v0).max(1e-3));
        let path = with_suffix(prefix, &format!("_{name}.png"));
        let root = BitMapBackend::new(&path, (900, 650)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("CoM phase portrait, {name} (last {} steps)", steps.len()),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - px)..(x1 + px), (v0 - pv).min(-pv)..(v1 + pv).max(pv))?;
        chart
            .configure_mesh()
            .x_desc(format!("{name} (m)"))
            .y_desc(format!("d{name}/dt (m/s)"))
            .draw()?;
        for (i, k) in steps.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> =
                samples.iter().filter(|s| s.0 == *k).map(|s| (pos(&s.2), vel(&s.2))).collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                .label(format!("step {k} actual"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            if let Some((_, p)) = predicted.iter().find(|p| p.0 == *k) {
                let pts: Vec<(f64, f64)> = p.iter().map(|s| (pos(s), vel(s))).collect();
                chart.draw_series(LineSeries::new(pts, color.mix(0.5).stroke_width(1)))?;
            }
            if let Some(r) = records.iter().find(|r| r.step == *k) {
                let s = &r.switch_state;
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    (pos(s), vel(s)),
                    7,
                    color.filled(),
                )))?;
                let f = if axis == 0 { r.footstep[0] } else { r.footstep[1] };
                chart.draw_series(std::iter::once(Cross::new(
                    (f, 0.0),
                    8,
                    color.stroke_width(2),
                )))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    // Height profile over the whole trace.
    let path = with_suffix(prefix, "_z.png");
    let root = BitMapBackend::new(&path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let xs: Vec<f64> = records.iter().map(|r| r.switch_state.x).collect();
    let (x0, x1) =
        (xs.iter().copied().fold(f64::MAX, f64::min), xs.iter().copied().fold(f64::MIN, f64::max));
    let zs: Vec<f64> =
        records.iter().map(|r| r.com_z).chain(records.iter().map(|r| r.footstep[2])).collect();
    let (z0, z1) =
        (zs.iter().copied().fold(f64::MAX, f64::min), zs.iter().copied().fold(f64::MIN, f64::max));
    let pad = 0.05 * (z1 - z0).max(0.01);
    let mut chart = ChartBuilder::on(&root)
        .caption("CoM height at each switch and footstep heights", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - 0.1)..(x1 + 0.1), (z0 - pad)..(z1 + pad))?;
    chart.configure_mesh().x_desc("x (m)").y_desc("z (m)").draw()?;
    let y_line: f64 = records.last().map_or(0.0, |r| r.switch_state.y);
    chart
        .draw_series(LineSeries::new(
            (0..=400).map(|i| {
                let x = x0 - 0.1 + (x1 - x0 + 0.2) * i as f64 / 400.0;
                (x, surface.height(x, y_line))
            }),
            PALETTE[0].mix(0.4).stroke_width(1),
        ))?
        .label("CoM surface h(x, y_final)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PALETTE[0].mix(0.4)));
    chart
        .draw_series(
            records
                .iter()
                .map(|r| Circle::new((r.switch_state.x, r.com_z), 2, PALETTE[0].filled())),
        )?
        .label("CoM at switch")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, PALETTE[0].filled()));
    chart
        .draw_series(
            records.iter().map(|r| Cross::new((r.footstep[0], r.footstep[2]), 4, PALETTE[1])),
        )?
        .label("footstep z (terrain)")
        .legend(|(x, y)| Cross::new((x + 10, y), 4, PALETTE[1]));
    chart
        .draw_series(LineSeries::new(
            (0..=400).map(|i| {
                let x = x0 - 0.1 + (x1 - x0 + 0.2) * i as f64 / 400.0;
                (x, terrain.height(x, y_line))
            }),
            PALETTE[1].mix(0.4).stroke_width(1),
        ))?
        .label("terrain(x, y_final)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], PALETTE[1].mix(0.4)));
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every scenario in docs/experiments parses, validates and builds its plugins.
    #[test]
    fn experiment_scenarios_are_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/experiments");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let sc: Scenario = toml::from_str(&std::fs::read_to_string(&path).unwrap())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                sc.validate().unwrap();
                SURFACES.build(&sc.surface).unwrap();
                SURFACES.build(&sc.terrain).unwrap();
                PLANNERS.build(&sc.planner).unwrap();
                n += 1;
            }
        }
        assert!(n >= 5, "found {n} scenarios");
    }

    #[test]
    fn unknown_scenario_keys_are_rejected() {
        let text = "steps = 3\nstep_tme = 0.3\n[initial]\nstate = {x=0.0, xd=0.0, y=0.0, yd=0.0}\nstance=[0.0,0.0]\nswing_side=\"left\"\n[surface]\nkind=\"flat\"\n[planner]\nkind=\"newton\"\n";
        let e = toml::from_str::<Scenario>(text).unwrap_err().to_string();
        assert!(e.contains("step_tme"), "{e}");
    }

    #[test]
    fn goal_moves_then_stops() {
        let g = Goal { start: [1.0, 0.0], velocity: [0.5, 0.1], duration: 2.0 };
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        assert!(close(g.at(1.0), [1.5, 0.1]));
        assert!(close(g.at(10.0), [2.0, 0.2]));
    }
}
