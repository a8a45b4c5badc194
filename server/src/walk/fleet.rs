//! `pointfoot fleet FLEET.toml`: one walking scenario run many times, over
//! seeds and a grid of parameters, on a fixed pool of threads. Each thread
//! ticks up to `batch` robots in turn (every robot one control period per
//! round, as a real-time host would), so the pool's size, not the number of
//! robots, sets the threads; with `batch` 1 a thread runs its robots one
//! after the other. Every run is an ordinary lockstep walk ([`super::Walk`]):
//! its seed and parameters reproduce it alone with `pointfoot walk`.
//!
//! A fleet file:
//!
//! ```toml
//! scenario = "../walking/flat.toml"   # relative to this file
//! seeds = { from = 1, count = 10 }    # or a list: [1, 2, 3]
//! [set]                               # scenario keys for every run
//! steps = 200
//! [grid]                              # scenario keys swept: lists of values
//! gait.t_reversal = [[0.22, 0.23], [0.24, 0.25]]
//! ```
//!
//! A key is a dotted path into the scenario (`gait.lift`; an array element
//! by its index, `"push.0.force"`). The runs are the grid's product times
//! the seeds, in that order.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use super::{Hooks, Scenario, Summary, Walk};
use crate::planning::PlanningWorker;

/// The fleet file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetSpec {
    /// The base scenario (relative to the fleet file).
    pub scenario: PathBuf,
    /// The seeds of every grid point. Default: the scenario's own.
    #[serde(default)]
    pub seeds: Option<Seeds>,
    /// Scenario keys set in every run.
    #[serde(default)]
    pub set: toml::Table,
    /// Scenario keys swept, each a list of values.
    #[serde(default)]
    pub grid: toml::Table,
    /// Threads. Default: the machine's cores.
    #[serde(default)]
    pub jobs: Option<usize>,
    /// Robots one thread ticks in turn. Default 1.
    #[serde(default)]
    pub batch: Option<usize>,
}

/// `seeds = [1, 2, 3]` or `seeds = { from = 1, count = 10 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    List(Vec<u64>),
    Range { from: u64, count: u64 },
}

impl Seeds {
    fn list(&self) -> Vec<u64> {
        match self {
            Seeds::List(v) => v.clone(),
            Seeds::Range { from, count } => (0..*count).map(|k| from + k).collect(),
        }
    }
}

/// Most runs one fleet makes: a typo in a grid should not queue a year.
pub const MAX_RUNS: usize = 100_000;
/// Most robots one thread ticks in turn.
pub const MAX_BATCH: usize = 1024;

/// One run of the fleet: its seed and the grid point's values.
#[derive(Debug, Clone, Serialize)]
pub struct RunSpec {
    pub index: usize,
    pub seed: u64,
    /// The grid point (dotted key, value), in the grid's order.
    #[serde(serialize_with = "params_json")]
    pub params: Vec<(String, toml::Value)>,
}

fn params_json<S: serde::Serializer>(
    params: &[(String, toml::Value)],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(params.len()))?;
    for (k, v) in params {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

/// How one run ended: its walk summary, or why it could not run.
#[derive(Debug, Clone, Serialize)]
pub struct RunOutcome {
    #[serde(flatten)]
    pub run: RunSpec,
    /// `pointfoot walk` with the arguments that repeat this run alone.
    pub reproduce: String,
    /// Wall time from its first tick to its last (shared with the robots
    /// its thread ticked alongside), s.
    pub wall_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub summary: Option<Summary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// What the whole fleet did.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FleetReport {
    pub runs: usize,
    pub failed: usize,
    pub jobs: usize,
    pub batch: usize,
    pub wall_s: f64,
    /// Robot time simulated over all runs, s (control periods at 1 kHz).
    pub robot_s: f64,
    pub steps: u64,
}

impl FleetReport {
    /// Robot time per wall time per thread: robots one core keeps at real time.
    pub fn real_time_per_thread(&self) -> f64 {
        self.robot_s / (self.wall_s * self.jobs as f64).max(1e-9)
    }
}

/// A loaded fleet: the spec, its base scenario as a table, and where paths start.
#[derive(Debug, Clone)]
pub struct Fleet {
    pub spec: FleetSpec,
    /// The base scenario's file, as the fleet names it from the working directory.
    pub scenario_path: PathBuf,
    base: toml::Table,
    dir: PathBuf,
}

impl Fleet {
    pub fn from_file(path: &Path) -> Result<Fleet> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the fleet {}", path.display()))?;
        let spec: FleetSpec =
            toml::from_str(&text).with_context(|| format!("fleet {}", path.display()))?;
        let here = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let scenario_path = lexical(&here.join(&spec.scenario));
        let text = std::fs::read_to_string(&scenario_path).with_context(|| {
            format!("fleet field `scenario`: reading {}", scenario_path.display())
        })?;
        let base: toml::Table = toml::from_str(&text)
            .with_context(|| format!("fleet field `scenario`: {}", scenario_path.display()))?;
        let dir = scenario_path.parent().map(Path::to_path_buf).unwrap_or_default();
        let fleet = Fleet { spec, scenario_path, base, dir };
        // Every run's scenario is checked before any runs: a bad key fails now, not in an hour.
        for run in fleet.runs()? {
            fleet
                .scenario(&run)
                .with_context(|| format!("fleet run {} ({})", run.index, run.label()))?;
        }
        Ok(fleet)
    }

    /// Sets a scenario key in every run (as `[set]` does; the command line's `--set`).
    pub fn set(&mut self, key: &str, value: toml::Value) -> Result<()> {
        set_path(&mut self.spec.set, key, value).map(|_| ())
    }

    /// The runs: the grid's product, each with every seed.
    pub fn runs(&self) -> Result<Vec<RunSpec>> {
        let mut axes = Vec::new();
        grid_axes(&self.spec.grid, "", &mut axes)?;
        let seeds = match &self.spec.seeds {
            Some(s) => s.list(),
            None => {
                vec![self.base.get("seed").and_then(toml::Value::as_integer).unwrap_or(0) as u64]
            }
        };
        if seeds.is_empty() {
            bail!("fleet field `seeds`: no seeds");
        }
        let points: usize = axes.iter().map(|(_, v)| v.len()).product();
        if points.saturating_mul(seeds.len()) > MAX_RUNS {
            bail!(
                "fleet field `grid`: {points} grid points × {} seeds is over {MAX_RUNS} runs",
                seeds.len()
            );
        }
        let mut runs = Vec::with_capacity(points * seeds.len());
        for p in 0..points {
            let mut rest = p;
            let mut params = Vec::with_capacity(axes.len());
            // The last axis varies fastest, as nested loops written in the grid's order.
            for (key, values) in axes.iter().rev() {
                params.push((key.clone(), values[rest % values.len()].clone()));
                rest /= values.len();
            }
            params.reverse();
            for &seed in &seeds {
                runs.push(RunSpec { index: runs.len(), seed, params: params.clone() });
            }
        }
        Ok(runs)
    }

    /// One run's scenario: the base, `[set]`, its grid point and its seed.
    pub fn scenario(&self, run: &RunSpec) -> Result<super::Resolved> {
        let mut table = self.base.clone();
        merge(&mut table, &self.spec.set).context("fleet [set]")?;
        for (key, value) in &run.params {
            set_path(&mut table, key, value.clone()).context("fleet [grid]")?;
        }
        table.insert("seed".into(), toml::Value::Integer(run.seed as i64));
        let scenario: Scenario = toml::Value::Table(table).try_into().map_err(|e| {
            anyhow!("scenario {} with the fleet's keys: {e}", self.scenario_path.display())
        })?;
        scenario.resolve(&self.dir)
    }

    /// The `pointfoot walk` command that repeats `run` alone.
    pub fn reproduce(&self, run: &RunSpec) -> String {
        let mut sets = Vec::new();
        flatten(&self.spec.set, "", &mut sets);
        sets.extend(run.params.iter().cloned());
        let mut cmd =
            format!("pointfoot walk {} --seed {}", self.scenario_path.display(), run.seed);
        for (k, v) in sets {
            cmd.push_str(&format!(" --set '{k}={}'", inline(&v)));
        }
        cmd
    }

    /// Runs `runs` on `jobs` threads, each ticking up to `batch` robots in
    /// turn; `done` sees each outcome as it ends (on the calling thread).
    /// `stop` ends the fleet early: no new run starts, and the running ones
    /// end with what they have.
    pub fn run(
        &self,
        runs: Vec<RunSpec>,
        jobs: usize,
        batch: usize,
        stop: &AtomicBool,
        mut done: impl FnMut(&RunOutcome),
    ) -> (Vec<RunOutcome>, FleetReport) {
        let jobs = jobs.clamp(1, runs.len().max(1));
        let batch = batch.clamp(1, MAX_BATCH);
        let count = runs.len();
        let queue = Mutex::new(VecDeque::from(runs));
        let (tx, rx) = mpsc::channel::<(RunOutcome, f64)>();
        let started = Instant::now();
        let mut outcomes = Vec::with_capacity(count);
        let (mut robot_s, mut steps, mut failed) = (0.0, 0u64, 0usize);
        std::thread::scope(|scope| {
            for k in 0..jobs {
                let (queue, tx) = (&queue, tx.clone());
                std::thread::Builder::new()
                    .name(format!("pointfoot-fleet-{k}"))
                    .spawn_scoped(scope, move || self.worker(queue, batch, stop, &tx))
                    .expect("spawning a fleet thread");
            }
            drop(tx);
            for (outcome, robot_time) in rx {
                robot_s += robot_time;
                steps += outcome.summary.as_ref().map_or(0, |s| s.steps);
                failed += usize::from(outcome.error.is_some());
                done(&outcome);
                outcomes.push(outcome);
            }
        });
        outcomes.sort_by_key(|o| o.run.index);
        let report = FleetReport {
            runs: outcomes.len(),
            failed,
            jobs,
            batch,
            wall_s: started.elapsed().as_secs_f64(),
            robot_s,
            steps,
        };
        (outcomes, report)
    }

    /// One fleet thread: keeps up to `batch` walks going from the queue and
    /// ticks each once per round.
    fn worker(
        &self,
        queue: &Mutex<VecDeque<RunSpec>>,
        batch: usize,
        stop: &AtomicBool,
        tx: &mpsc::Sender<(RunOutcome, f64)>,
    ) {
        // One planning thread serves every robot of this thread: a plan is
        // served at once in lockstep, so they never wait on each other.
        let planner = Arc::new(PlanningWorker::new());
        let mut active: Vec<(RunSpec, Walk<'static>, Instant)> = Vec::with_capacity(batch);
        let send = |run: RunSpec, started: Instant, result: Result<Walk<'static>>| {
            let wall_s = started.elapsed().as_secs_f64();
            let reproduce = self.reproduce(&run);
            let (summary, error, robot_s) = match result {
                Ok(walk) => {
                    let robot_s = walk.time();
                    (Some(walk.finish().summary), None, robot_s)
                }
                Err(e) => (None, Some(format!("{e:#}")), 0.0),
            };
            let _ = tx.send((RunOutcome { run, reproduce, wall_s, summary, error }, robot_s));
        };
        loop {
            while active.len() < batch && !stop.load(Ordering::Relaxed) {
                let Some(run) = queue.lock().ok().and_then(|mut q| q.pop_front()) else { break };
                let started = Instant::now();
                let walk = self
                    .scenario(&run)
                    .and_then(|r| Walk::new(Arc::new(r), Hooks::default(), planner.clone()))
                    .map(Walk::without_plots);
                match walk {
                    Ok(w) => active.push((run, w, started)),
                    Err(e) => send(run, started, Err(e)),
                }
            }
            if active.is_empty() {
                return;
            }
            let stopping = stop.load(Ordering::Relaxed);
            let mut k = 0;
            while k < active.len() {
                match active[k].1.tick() {
                    Ok(false) if !stopping => k += 1,
                    ended => {
                        let (run, walk, started) = active.swap_remove(k);
                        match ended {
                            Err(e) => send(run, started, Err(e.context("the walk stopped"))),
                            Ok(_) => send(run, started, Ok(walk)),
                        }
                    }
                }
            }
        }
    }
}

impl RunSpec {
    /// `key=value, …` (or `seed N` alone).
    pub fn label(&self) -> String {
        let mut s: Vec<String> =
            self.params.iter().map(|(k, v)| format!("{k}={}", inline(v))).collect();
        s.push(format!("seed {}", self.seed));
        s.join(", ")
    }
}

/// `path` with `a/../` folded away (no file system look-up): the command
/// that repeats a run names the scenario as a user would.
fn lexical(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// A TOML value on one line.
pub fn inline(v: &toml::Value) -> String {
    v.to_string()
}

/// Parses a `KEY=VALUE` of the command line: VALUE is a TOML value, or a
/// bare string (`controller.kind=wbic`).
pub fn parse_set(arg: &str) -> Result<(String, toml::Value)> {
    let (key, value) = arg.split_once('=').ok_or_else(|| {
        anyhow!("--set {arg}: give KEY=VALUE (a dotted scenario key, a TOML value)")
    })?;
    let key = key.trim();
    if key.is_empty() {
        bail!("--set {arg}: the key is empty");
    }
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.trim().to_owned()));
    Ok((key.to_owned(), parsed))
}

/// Parses seeds of the command line: `1..10` (inclusive) or `1,4,9`.
pub fn parse_seeds(arg: &str) -> Result<Seeds> {
    let number = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| anyhow!("--seeds {arg}: `{s}` is not a seed (a whole number ≥ 0)"))
    };
    if let Some((a, b)) = arg.split_once("..") {
        let (from, to) = (number(a)?, number(b)?);
        if to < from {
            bail!("--seeds {arg}: the range ends before it starts");
        }
        return Ok(Seeds::Range { from, count: to - from + 1 });
    }
    Ok(Seeds::List(arg.split(',').map(number).collect::<Result<_>>()?))
}

/// Sets the dotted `key` in `table` (creating tables on the way; a number
/// indexes an array) and returns the old value.
pub fn set_path(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
) -> Result<Option<toml::Value>> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("key `{key}`: an empty part in the dotted path");
    }
    let (last, path) = parts.split_last().expect("split gives at least one part");
    let mut at = TableOrArray::Table(table);
    for (depth, part) in path.iter().enumerate() {
        let here = parts[..=depth].join(".");
        at = match at {
            TableOrArray::Table(t) => {
                let next = t
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                match next {
                    toml::Value::Table(t) => TableOrArray::Table(t),
                    toml::Value::Array(a) => TableOrArray::Array(a),
                    _ => bail!("key `{key}`: `{here}` is a value, not a table or a list"),
                }
            }
            TableOrArray::Array(a) => {
                let len = a.len();
                let i: usize = part.parse().map_err(|_| {
                    anyhow!("key `{key}`: `{here}` indexes a list, so it must be a number")
                })?;
                match a.get_mut(i) {
                    Some(toml::Value::Table(t)) => TableOrArray::Table(t),
                    Some(toml::Value::Array(a)) => TableOrArray::Array(a),
                    Some(_) => bail!("key `{key}`: `{here}` is a value, not a table or a list"),
                    None => bail!("key `{key}`: `{here}` is past the list's end ({len} entries)"),
                }
            }
        };
    }
    Ok(match at {
        TableOrArray::Table(t) => t.insert(last.to_string(), value),
        TableOrArray::Array(a) => {
            let len = a.len();
            let i: usize = last.parse().map_err(|_| {
                anyhow!("key `{key}`: `{last}` indexes a list, so it must be a number")
            })?;
            let slot = a.get_mut(i).ok_or_else(|| {
                anyhow!("key `{key}`: index {i} is past the list's end ({len} entries)")
            })?;
            Some(std::mem::replace(slot, value))
        }
    })
}

enum TableOrArray<'a> {
    Table(&'a mut toml::Table),
    Array(&'a mut Vec<toml::Value>),
}

/// `src` into `dst`: tables merge key by key, a dotted key sets its path,
/// anything else replaces.
fn merge(dst: &mut toml::Table, src: &toml::Table) -> Result<()> {
    for (k, v) in src {
        if k.contains('.') {
            set_path(dst, k, v.clone())?;
            continue;
        }
        match (dst.get_mut(k), v) {
            (Some(toml::Value::Table(d)), toml::Value::Table(s)) => merge(d, s)?,
            _ => {
                dst.insert(k.clone(), v.clone());
            }
        }
    }
    Ok(())
}

/// The leaves of `[set]` as (dotted key, value).
fn flatten(t: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) => flatten(t, &key, out),
            v => out.push((key, v.clone())),
        }
    }
}

/// The axes of `[grid]`: (dotted key, its values); tables nest.
fn grid_axes(
    t: &toml::Table,
    prefix: &str,
    out: &mut Vec<(String, Vec<toml::Value>)>,
) -> Result<()> {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) => grid_axes(t, &key, out)?,
            toml::Value::Array(values) if !values.is_empty() => out.push((key, values.clone())),
            toml::Value::Array(_) => {
                bail!("fleet field `grid.{key}`: an empty list sweeps nothing")
            }
            _ => bail!("fleet field `grid.{key}`: give a list of the values to sweep"),
        }
    }
    Ok(())
}

/// A fall this soon after a push is the push's, s (about four steps).
pub const PUSH_BLAME: f64 = 2.0;

/// The summary table: one row per grid point, over its seeds (Markdown).
pub fn table(outcomes: &[RunOutcome]) -> String {
    let mut groups: Vec<(String, Vec<&RunOutcome>)> = Vec::new();
    for o in outcomes {
        let key: Vec<String> =
            o.run.params.iter().map(|(k, v)| format!("{k}={}", inline(v))).collect();
        let key = if key.is_empty() { "(scenario)".to_owned() } else { key.join(", ") };
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(o),
            None => groups.push((key, vec![o])),
        }
    }
    let mut out = String::from(
        "| parameters | runs | falls | errors | steps mean (min) | reversal median (ms) | yaw max (rad) | CoM height RMS (mm) | slip (mm/step) | pushes | falls ≤ 2 s after a push | tick p99 max (µs) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (key, runs) in groups {
        let s: Vec<&Summary> = runs.iter().filter_map(|o| o.summary.as_ref()).collect();
        let errors = runs.len() - s.len();
        let falls = s.iter().filter(|s| s.fell).count();
        let mean = |f: &dyn Fn(&Summary) -> f64| {
            let v: Vec<f64> = s.iter().map(|s| f(s)).filter(|x| x.is_finite()).collect();
            if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
        };
        let max = |f: &dyn Fn(&Summary) -> f64| {
            s.iter().map(|s| f(s)).filter(|x| x.is_finite()).fold(f64::NAN, f64::max)
        };
        let min_steps = s.iter().map(|s| s.steps).min().unwrap_or(0);
        // A fall is put down to a push when it came within PUSH_BLAME of it.
        let pushed: usize = s.iter().map(|s| s.pushes.len()).sum();
        let blamed = s
            .iter()
            .filter(|s| {
                s.fall_time.is_some_and(|f| {
                    s.pushes.iter().any(|p| p.time <= f && f - p.time <= PUSH_BLAME)
                })
            })
            .count();
        out.push_str(&format!(
            "| {key} | {} | {falls} | {errors} | {:.0} ({min_steps}) | {:.1} | {:.3} | {:.2} | {:.2} | {pushed} | {blamed} | {:.1} |\n",
            runs.len(),
            mean(&|s| s.steps as f64),
            1e3 * mean(&|s| s.reversal_time_error.median),
            max(&|s| s.yaw.max_abs),
            1e3 * mean(&|s| s.com_height_error_rms),
            1e3 * mean(&|s| s.slip.per_step),
            max(&|s| s.tick_compute_us.p99),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn dotted_keys_set_tables_and_array_elements() {
        let mut t = table("steps = 3\n[[push]]\nforce = [1.0, 0.0, 0.0]\nduration = 0.1\n");
        set_path(&mut t, "gait.lift", toml::Value::Float(0.2)).unwrap();
        set_path(&mut t, "push.0.duration", toml::Value::Float(0.05)).unwrap();
        set_path(&mut t, "push.0.force.1", toml::Value::Float(5.0)).unwrap();
        assert_eq!(t["gait"]["lift"].as_float(), Some(0.2));
        assert_eq!(t["push"][0]["duration"].as_float(), Some(0.05));
        assert_eq!(t["push"][0]["force"][1].as_float(), Some(5.0));
        let e = set_path(&mut t, "push.3.force", toml::Value::Float(1.0)).unwrap_err().to_string();
        assert!(e.contains("push.3") && e.contains("past the list's end"), "{e}");
        let e = set_path(&mut t, "steps.x", toml::Value::Float(1.0)).unwrap_err().to_string();
        assert!(e.contains("`steps` is a value"), "{e}");
        let e = set_path(&mut t, "push.x", toml::Value::Float(1.0)).unwrap_err().to_string();
        assert!(e.contains("must be a number"), "{e}");
        assert!(set_path(&mut t, "gait..lift", toml::Value::Float(1.0)).is_err());
    }

    #[test]
    fn paths_fold_parent_steps() {
        assert_eq!(
            lexical(Path::new("bench/fleet/../../docs/walking/flat.toml")),
            Path::new("docs/walking/flat.toml")
        );
        assert_eq!(lexical(Path::new("../x/./y.toml")), Path::new("../x/y.toml"));
        assert_eq!(lexical(Path::new("/a/../b")), Path::new("/b"));
    }

    #[test]
    fn command_line_values_are_toml_or_strings() {
        let (k, v) = parse_set("gait.t_reversal=[0.22, 0.23]").unwrap();
        assert_eq!(k, "gait.t_reversal");
        assert_eq!(v.as_array().map(Vec::len), Some(2));
        assert_eq!(parse_set("controller.kind=wbic").unwrap().1.as_str(), Some("wbic"));
        assert_eq!(parse_set("steps=20").unwrap().1.as_integer(), Some(20));
        assert!(parse_set("steps").is_err());
        assert!(parse_set("=3").is_err());
        assert_eq!(parse_seeds("3..5").unwrap().list(), [3, 4, 5]);
        assert_eq!(parse_seeds("1,4,9").unwrap().list(), [1, 4, 9]);
        assert!(parse_seeds("5..3").is_err());
        assert!(parse_seeds("1,x").unwrap_err().to_string().contains("`x`"));
    }

    fn fleet(grid: &str, seeds: &str) -> Fleet {
        let spec: FleetSpec =
            toml::from_str(&format!("scenario = \"x.toml\"\n{seeds}\n[grid]\n{grid}")).unwrap();
        Fleet {
            spec,
            scenario_path: "x.toml".into(),
            base: table("steps = 10\nseed = 4\n"),
            dir: ".".into(),
        }
    }

    #[test]
    fn runs_are_the_grid_product_times_the_seeds_last_axis_fastest() {
        let f = fleet(
            "gait.lift = [0.1, 0.2]\nstart_time = [1.0, 2.0, 3.0]\n",
            "seeds = { from = 5, count = 2 }",
        );
        let runs = f.runs().unwrap();
        assert_eq!(runs.len(), 12);
        let label: Vec<String> = runs.iter().map(RunSpec::label).collect();
        assert_eq!(label[0], "gait.lift=0.1, start_time=1.0, seed 5");
        assert_eq!(label[1], "gait.lift=0.1, start_time=1.0, seed 6");
        assert_eq!(label[2], "gait.lift=0.1, start_time=2.0, seed 5");
        assert_eq!(label[11], "gait.lift=0.2, start_time=3.0, seed 6");
        assert!(runs.iter().enumerate().all(|(k, r)| r.index == k));
        // Without seeds: the scenario's own.
        let f = fleet("", "");
        let runs = f.runs().unwrap();
        assert_eq!((runs.len(), runs[0].seed), (1, 4));
    }

    #[test]
    fn a_bad_grid_names_its_key() {
        let e = fleet("gait.lift = 0.1\n", "").runs().unwrap_err().to_string();
        assert!(e.contains("grid.gait.lift") && e.contains("list"), "{e}");
        let e = fleet("gait.lift = []\n", "").runs().unwrap_err().to_string();
        assert!(e.contains("grid.gait.lift") && e.contains("empty"), "{e}");
        let e = fleet("a = [1, 2]\n", "seeds = { from = 0, count = 100000 }")
            .runs()
            .unwrap_err()
            .to_string();
        assert!(e.contains("over 100000 runs"), "{e}");
    }

    #[test]
    fn a_run_repeats_alone_with_its_command() {
        let mut f = fleet("gait.lift = [0.1]\n", "seeds = [3]");
        f.set("steps", toml::Value::Integer(20)).unwrap();
        let run = &f.runs().unwrap()[0];
        assert_eq!(
            f.reproduce(run),
            "pointfoot walk x.toml --seed 3 --set 'steps=20' --set 'gait.lift=0.1'"
        );
    }
}
