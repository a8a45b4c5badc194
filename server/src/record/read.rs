//! Reading a run log back: the walk's [`Trace`] for `pointfoot plot`.
//!
//! A log whose writer was killed has no summary and may end inside a
//! chunk; it reads up to the last complete record.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mcap::records::Record;
use nalgebra::Vector3;
use pointfoot_control::walking::Phase;
use pointfoot_plugins::PipState;
use serde::Deserialize;

use super::RunInfo;
use crate::walk::{PLOT_WINDOW, Reversal, Sample, StepRecord, Trace};

/// What was read, beside the trace.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadReport {
    pub files: usize,
    /// Messages per topic.
    pub messages: HashMap<String, u64>,
    /// A file ended before its footer (a crashed run): read up to its last record.
    pub truncated: bool,
}

#[derive(Deserialize)]
struct EstimateMsg {
    time: f64,
    com: [f64; 3],
    com_velocity: [f64; 3],
    phase: Phase,
    com_height_target: f64,
    #[serde(default)]
    goal: Option<[f64; 2]>,
}

#[derive(Deserialize)]
struct NoteMsg {
    event: String,
    time: f64,
    #[serde(default)]
    detail: serde_json::Value,
}

#[derive(Deserialize)]
struct CommandMsg {
    torque: Vec<f64>,
}

#[derive(Deserialize)]
struct TruthMsg {
    com: [f64; 3],
    com_velocity: [f64; 3],
    base_orientation: [f64; 4],
    feet: [[f64; 3]; 2],
    spring_torque: Vec<f64>,
}

#[derive(Deserialize)]
struct PlanMsg {
    footstep: [f64; 3],
    switch_state: [f64; 4],
}

#[derive(Deserialize)]
struct TouchdownMsg {
    step: u64,
    side: pointfoot_plugins::planner::Side,
    position: [f64; 3],
    target: [f64; 3],
    switch_time: f64,
}

/// Builds the trace from the messages in log order, as the walk does live.
#[derive(Default)]
struct Builder {
    trace: Trace,
    /// The newest tick's messages, until its estimate arrives.
    command: Option<Vec<f64>>,
    truth: Option<TruthMsg>,
    last_plan: Option<(PipState, [f64; 3])>,
    pending_switch: Option<f64>,
    current: Option<Reversal>,
    /// The newest footstep waits for its tick's truth (where the foot landed).
    landing_side: Option<usize>,
    /// A server's goal (from `/events`) and the robot time it was set.
    goal: Option<(crate::api::Goal, f64)>,
    ticks: u64,
}

impl Builder {
    fn message(
        &mut self,
        topic: &str,
        data: &[u8],
        surface: Option<&dyn pointfoot_plugins::HeightSurface>,
    ) -> Result<()> {
        match topic {
            "/command" => self.command = Some(serde_json::from_slice::<CommandMsg>(data)?.torque),
            "/truth" => self.truth = Some(serde_json::from_slice(data)?),
            "/events" => {
                // A server's goals: the plots draw where each was.
                if let Ok(n) = serde_json::from_slice::<NoteMsg>(data)
                    && n.event == "goal"
                {
                    self.goal = serde_json::from_value(n.detail).ok().map(|g| (g, n.time));
                }
            }
            "/plans" => {
                let p: PlanMsg = serde_json::from_slice(data)?;
                let [x, xd, y, yd] = p.switch_state;
                self.last_plan = Some((PipState::new(x, xd, y, yd), p.footstep));
            }
            "/footsteps" => {
                let d: TouchdownMsg = serde_json::from_slice(data)?;
                self.pending_switch = Some(d.switch_time);
                let side = pointfoot_control::reference::foot_index(d.side);
                self.landing_side = Some(side);
                self.trace.steps.push(StepRecord {
                    step: d.step,
                    switch_time: d.switch_time,
                    planned_switch: self.last_plan.map(|p| p.0),
                    planned_footstep: self.last_plan.map(|p| p.1),
                    target: Some(d.target),
                    landed: d.position,
                    landed_estimate: d.position,
                    switch_truth: None,
                    switch_estimate: None,
                    reversal: [None; 2],
                    yaw: 0.0,
                });
            }
            // The estimate closes a tick: its command and truth came before it.
            "/estimate" => {
                let e: EstimateMsg = serde_json::from_slice(data)?;
                self.tick(e, surface);
            }
            _ => {}
        }
        Ok(())
    }

    fn tick(&mut self, e: EstimateMsg, surface: Option<&dyn pointfoot_plugins::HeightSurface>) {
        self.ticks += 1;
        let t = e.time;
        let (com, vel) = match &self.truth {
            Some(tr) => (tr.com, tr.com_velocity),
            None => {
                self.trace.estimated = true;
                (e.com, e.com_velocity)
            }
        };
        if let (Some(side), Some(rec), Some(tr)) =
            (self.landing_side.take(), self.trace.steps.last_mut(), &self.truth)
        {
            rec.landed = tr.feet[side];
            rec.yaw = crate::walk::yaw(&tr.base_orientation);
        }
        if let Some(sw) = self.pending_switch
            && t >= sw
        {
            self.pending_switch = None;
            self.current = Some(Reversal::start(sw, [vel[0], vel[1]]));
            if let Some(rec) = self.trace.steps.last_mut() {
                rec.switch_truth = Some(PipState::new(com[0], vel[0], com[1], vel[1]));
                rec.switch_estimate =
                    Some(PipState::new(e.com[0], e.com_velocity[0], e.com[1], e.com_velocity[1]));
            }
        }
        if let Some(rev) = &mut self.current {
            let found = rev.observe(t, [vel[0], vel[1]]);
            if let Some(rec) = self.trace.steps.last_mut() {
                for k in 0..2 {
                    if found[k].is_some() {
                        rec.reversal[k] = found[k];
                    }
                }
            }
        }
        if e.phase.is_walking() && self.ticks.is_multiple_of(10) {
            self.trace.path.push(com);
            let goal = e
                .goal
                .or_else(|| self.goal.as_ref().map(|(g, t0)| g.position_at((t - t0).max(0.0))));
            if let Some(g) = goal {
                self.trace.goal_path.push(g);
            }
        }
        let mut sample = Sample {
            t,
            phase: e.phase,
            com: Vector3::from(com),
            com_velocity: Vector3::from(vel),
            height_target: surface.map_or(e.com_height_target, |s| s.height(com[0], com[1])),
            torque: [0.0; 6],
            spring_torque: [0.0; 6],
        };
        if let Some(c) = &self.command {
            for (k, v) in c.iter().take(6).enumerate() {
                sample.torque[k] = *v;
            }
        }
        if let Some(tr) = &self.truth {
            for (k, v) in tr.spring_torque.iter().take(6).enumerate() {
                sample.spring_torque[k] = *v;
            }
        }
        self.trace.recent.push_back(sample);
        while self.trace.recent.front().is_some_and(|f| f.t < t - PLOT_WINDOW) {
            self.trace.recent.pop_front();
        }
    }
}

/// The run's description (its `pointfoot` metadata record).
fn run_info(value: &str) -> Result<RunInfo> {
    serde_json::from_str(value).context("the log's `pointfoot` metadata")
}

/// Reads the files of one run (in order: `run.mcap`, `run.1.mcap`, ...)
/// into the plots' trace. `surface`: builds the CoM surface of the run's
/// description (the plots' height target and predictions).
pub fn read_trace(
    files: &[&Path],
    mut surface_of: impl FnMut(&RunInfo) -> Option<std::sync::Arc<dyn pointfoot_plugins::HeightSurface>>,
) -> Result<(RunInfo, Trace, ReadReport)> {
    let mut b = Builder::default();
    let mut report = ReadReport { files: files.len(), ..ReadReport::default() };
    let mut info: Option<RunInfo> = None;
    let mut surface = None;
    for path in files {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let mut topics: HashMap<u16, String> = HashMap::new();
        let records = mcap::read::ChunkFlattener::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
        for record in records {
            let record = match record {
                Ok(r) => r,
                Err(_) => {
                    // A crashed writer: the file ends inside a record or chunk.
                    report.truncated = true;
                    break;
                }
            };
            match record {
                Record::Metadata(m) if m.name == "pointfoot" && info.is_none() => {
                    let i = run_info(m.metadata.get("run").map_or("", String::as_str))?;
                    b.trace.t_reversal = i.t_reversal;
                    surface = surface_of(&i);
                    info = Some(i);
                }
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic.clone());
                }
                Record::Message { header, data } => {
                    let Some(topic) = topics.get(&header.channel_id) else { continue };
                    *report.messages.entry(topic.clone()).or_default() += 1;
                    b.message(topic, &data, surface.as_deref())
                        .with_context(|| format!("{}: a `{topic}` message", path.display()))?;
                }
                Record::Footer(_) => {}
                _ => {}
            }
        }
    }
    let Some(info) = info else {
        bail!("{}: no `pointfoot` metadata: not a pointfoot run log", files[0].display())
    };
    Ok((info, b.trace, report))
}
