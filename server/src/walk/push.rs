//! Pushes in a walking scenario (`[[push]]`): a force on a link of the
//! simulated robot for a while, started at a robot time or at a point of a
//! step's phase. Each push is applied once, through the bridge's own
//! disturbance (the one a running bridge takes over Zenoh), and reported
//! with what the robot did after it.

use anyhow::{Result, anyhow, bail};
use pointfoot_bridge::wire::Disturbance;
use pointfoot_control::walking::{GaitParams, Phase};
use pointfoot_model::config::Robot;
use pointfoot_plugins::planner::Side;
use serde::{Deserialize, Serialize};

use crate::api::PushBody;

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
        // The push itself follows the API's rule (`POST /api/v1/push`).
        self.push().validate(robot).map_err(|e| anyhow!("{}: {}", field(&e.field), e.reason))
    }

    /// What is pushed, and how hard (the API's push body).
    pub fn push(&self) -> PushBody {
        PushBody {
            force: self.force,
            duration: self.duration,
            body: self.body.clone(),
            point: self.point,
        }
    }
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
    pending: Vec<(PushSpec, Disturbance)>,
    gait: GaitParams,
    pub applied: Vec<PushRecord>,
}

impl PushSchedule {
    pub fn new(specs: &[PushSpec], robot: &Robot, gait: GaitParams) -> Self {
        let pending = specs.iter().map(|s| (s.clone(), s.push().disturbance(robot))).collect();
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
                let (s, disturbance) = self.pending.remove(k);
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
                out.push(disturbance);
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
