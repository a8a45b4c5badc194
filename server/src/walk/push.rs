//! Pushes in a walking scenario (`[[push]]`): a force on a link of the
//! simulated robot for a while, started at a robot time or at a point of a
//! step's phase. Each push is applied once, through the bridge's own
//! disturbance (the one a running bridge takes over Zenoh), and reported
//! with what the robot did after it.

use anyhow::{Result, bail};
use pointfoot_bridge::wire::Disturbance;
use pointfoot_control::walking::{GaitParams, Phase};
use pointfoot_model::config::Robot;
use pointfoot_plugins::planner::Side;
use serde::{Deserialize, Serialize};

/// One `[[push]]` entry as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushSpec {
    /// Robot time at which the push starts, s...
    #[serde(default)]
    pub time: Option<f64>,
    /// ...or a phase of step `step` (counted in touchdowns since the start)...
    #[serde(default)]
    pub phase: Option<Phase>,
    #[serde(default)]
    pub step: Option<u64>,
    /// ...at this share of the phase's nominal duration (0 at its start).
    #[serde(default)]
    pub at: f64,
    /// World frame, N.
    pub force: [f64; 3],
    /// s.
    pub duration: f64,
    /// The link pushed; default: the floating base's.
    #[serde(default)]
    pub body: Option<String>,
    /// Where on the link, in its frame, m.
    #[serde(default)]
    pub point: [f64; 3],
}

/// Longest push, s: a push is an impact or a shove, not a load.
const MAX_DURATION: f64 = 5.0;

impl PushSpec {
    /// Checks the entry (`index` is its place among the `[[push]]` entries).
    pub fn validate(&self, index: usize, robot: &Robot) -> Result<()> {
        let field = |name: &str| format!("scenario field `push[{index}].{name}`");
        match (self.time, self.phase) {
            (Some(_), Some(_)) => bail!("{}: give `time` or `phase`, not both", field("time")),
            (None, None) => bail!("{}: give `time` or `phase` (with `step`)", field("time")),
            (Some(t), None) if !(t.is_finite() && t >= 0.0) => {
                bail!("{}: {t} must be a robot time ≥ 0 s", field("time"))
            }
            (None, Some(p)) => {
                if GaitParams::default().nominal(p).is_none() {
                    bail!("{}: {p:?} is not a phase of a step", field("phase"));
                }
                if self.step.is_none() {
                    bail!("{}: a push at a phase needs the step it happens in", field("step"));
                }
            }
            _ => {}
        }
        if self.time.is_some() && self.step.is_some() {
            bail!("{}: only with `phase`", field("step"));
        }
        if !(0.0..=1.0).contains(&self.at) {
            bail!("{}: {} must be within [0, 1] (a share of the phase)", field("at"), self.at);
        }
        if !self.force.iter().all(|f| f.is_finite()) {
            bail!("{}: {:?} must be finite", field("force"), self.force);
        }
        if !self.point.iter().all(|f| f.is_finite()) {
            bail!("{}: {:?} must be finite", field("point"), self.point);
        }
        if !(self.duration > 0.0 && self.duration <= MAX_DURATION) {
            bail!("{}: {} must be within (0, {MAX_DURATION}] s", field("duration"), self.duration);
        }
        let body = self.body_name(robot);
        if robot.model.frame_id(&body).is_none() {
            bail!("{}: no link \"{body}\" in {}", field("body"), robot.config.name);
        }
        Ok(())
    }

    fn body_name(&self, robot: &Robot) -> String {
        self.body.clone().unwrap_or_else(|| base_link(robot))
    }
}

/// The frame of the floating base's body (joint 1).
fn base_link(robot: &Robot) -> String {
    robot
        .model
        .frames
        .iter()
        .find(|f| f.parent_joint == 1)
        .map(|f| f.name.clone())
        .unwrap_or_default()
}

/// A push that was applied, and what followed (`pointfoot walk`'s summary).
#[derive(Debug, Clone, Serialize)]
pub struct PushRecord {
    pub time: f64,
    /// Touchdowns before it, and the phase it started in.
    pub step: u64,
    pub phase: Phase,
    /// The stance foot when it started.
    pub stance: Side,
    pub force: [f64; 3],
    pub duration: f64,
    /// Impulse, N·s.
    pub impulse: [f64; 3],
    /// The walk went on to its end without a fall.
    pub survived: bool,
}

/// The scenario's pushes, each fired once.
#[derive(Debug)]
pub struct PushSchedule {
    pending: Vec<(PushSpec, String)>,
    gait: GaitParams,
    pub applied: Vec<PushRecord>,
}

impl PushSchedule {
    pub fn new(specs: &[PushSpec], robot: &Robot, gait: GaitParams) -> Self {
        let pending = specs.iter().map(|s| (s.clone(), s.body_name(robot))).collect();
        PushSchedule { pending, gait, applied: Vec::new() }
    }

    /// The pushes due at robot time `t`, `since` s into `phase` (on
    /// `stance`), after `steps` touchdowns.
    pub fn due(
        &mut self,
        t: f64,
        phase: Phase,
        since: f64,
        stance: Side,
        steps: u64,
    ) -> Vec<Disturbance> {
        if self.pending.is_empty() {
            return Vec::new();
        }
        let gait = self.gait;
        let fires = |s: &PushSpec| match (s.time, s.phase) {
            (Some(t0), _) => t >= t0,
            (None, Some(p)) => {
                p == phase
                    && s.step == Some(steps)
                    && gait.nominal(p).is_some_and(|d| since >= s.at * d)
            }
            _ => false,
        };
        let mut out = Vec::new();
        let mut k = 0;
        while k < self.pending.len() {
            if fires(&self.pending[k].0) {
                let (s, link) = self.pending.remove(k);
                self.applied.push(PushRecord {
                    time: t,
                    step: steps,
                    phase,
                    stance,
                    force: s.force,
                    duration: s.duration,
                    impulse: s.force.map(|f| f * s.duration),
                    survived: true,
                });
                out.push(Disturbance::Push {
                    link,
                    point: s.point,
                    force: s.force,
                    duration: s.duration,
                });
            } else {
                k += 1;
            }
        }
        out
    }

    /// The records, each marked with whether a fall followed it.
    pub fn finish(mut self, fall_time: Option<f64>) -> Vec<PushRecord> {
        for r in &mut self.applied {
            r.survived = fall_time.is_none_or(|f| f < r.time);
        }
        self.applied
    }
}
