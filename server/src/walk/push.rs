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

/// `[random_pushes]`: pushes drawn from the scenario's seed, at points of a
/// step spread uniformly over its nominal time, in random horizontal
/// directions. A fleet sweeps a parameter against them (`walk::fleet`); the
/// same seed draws the same pushes in `pointfoot walk`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomPushes {
    /// Pushes per run.
    pub count: u64,
    /// The step of the first (touchdowns since the start).
    #[serde(default = "default_first_step")]
    pub first_step: u64,
    /// Steps from one push to the next (≥ 1).
    #[serde(default = "default_every")]
    pub every: u64,
    /// Impulse range, N·s: each push's is uniform in [min, max].
    pub impulse: [f64; 2],
    /// How long each push lasts, s (its force is the impulse over it).
    #[serde(default = "default_push_duration")]
    pub duration: f64,
    /// `horizontal` (any angle), `sagittal` (±x) or `lateral` (±y).
    #[serde(default)]
    pub directions: PushDirections,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushDirections {
    #[default]
    Horizontal,
    Sagittal,
    Lateral,
}

fn default_first_step() -> u64 {
    10
}
fn default_every() -> u64 {
    10
}
fn default_push_duration() -> f64 {
    0.1
}

/// The phases of a step in order; a random push lands in one of them in
/// proportion to its nominal duration.
const STEP_PHASES: [Phase; 5] =
    [Phase::DualSupport, Phase::SupportToLift, Phase::Lift, Phase::Land, Phase::LandToSupport];

impl RandomPushes {
    /// The `[[push]]` entries it stands for, drawn from `seed`.
    pub fn expand(&self, seed: u64, gait: &GaitParams) -> Result<Vec<PushSpec>> {
        use rand::{Rng, SeedableRng};
        let field = |name: &str| format!("scenario field `random_pushes.{name}`");
        if self.count > 1000 {
            bail!("{}: {} pushes; at most 1000 per run", field("count"), self.count);
        }
        if self.every == 0 {
            bail!("{}: must be ≥ 1 step", field("every"));
        }
        let [lo, hi] = self.impulse;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            bail!("{}: [{lo}, {hi}] must be a range 0 ≤ min ≤ max, N·s", field("impulse"));
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            bail!("{}: {} must be a positive time, s", field("duration"), self.duration);
        }
        let durations = STEP_PHASES.map(|p| gait.nominal(p).unwrap_or(0.0));
        let total: f64 = durations.iter().sum();
        // Its own stream: the sensor noise and landing errors of a seed stay what they were.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7075_7368_6573_0000);
        let mut out = Vec::with_capacity(self.count as usize);
        for k in 0..self.count {
            let mut u = rng.random::<f64>() * total;
            let mut phase = STEP_PHASES.len() - 1;
            for (i, d) in durations.iter().enumerate() {
                if u < *d {
                    phase = i;
                    break;
                }
                u -= d;
            }
            let at =
                if durations[phase] > 0.0 { (u / durations[phase]).clamp(0.0, 1.0) } else { 0.0 };
            let impulse = lo + (hi - lo) * rng.random::<f64>();
            let sign =
                |rng: &mut rand_chacha::ChaCha8Rng| if rng.random::<bool>() { 1.0 } else { -1.0 };
            let direction = match self.directions {
                PushDirections::Horizontal => {
                    let (s, c) = (std::f64::consts::TAU * rng.random::<f64>()).sin_cos();
                    [c, s]
                }
                PushDirections::Sagittal => [sign(&mut rng), 0.0],
                PushDirections::Lateral => [0.0, sign(&mut rng)],
            };
            let f = impulse / self.duration;
            out.push(PushSpec {
                time: None,
                phase: Some(STEP_PHASES[phase]),
                step: Some(self.first_step + k * self.every),
                at,
                force: [f * direction[0], f * direction[1], 0.0],
                duration: self.duration,
                body: None,
                point: [0.0; 3],
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random(directions: PushDirections) -> RandomPushes {
        RandomPushes {
            count: 400,
            first_step: 5,
            every: 3,
            impulse: [2.0, 6.0],
            duration: 0.1,
            directions,
        }
    }

    /// Steps, impulses, directions and phases as asked; the same seed draws
    /// the same pushes and another seed others; phases in proportion to
    /// their nominal time.
    #[test]
    fn random_pushes_follow_their_spec_and_their_seed() {
        let gait = GaitParams::default();
        let r = random(PushDirections::Horizontal);
        let a = r.expand(7, &gait).unwrap();
        assert_eq!(a.len(), 400);
        for (k, p) in a.iter().enumerate() {
            assert_eq!(p.step, Some(5 + 3 * k as u64));
            let impulse = p.force[0].hypot(p.force[1]) * p.duration;
            assert!((2.0 - 1e-9..=6.0 + 1e-9).contains(&impulse), "{impulse}");
            assert_eq!(p.force[2], 0.0);
            assert!((0.0..=1.0).contains(&p.at));
        }
        let lift = a.iter().filter(|p| p.phase == Some(Phase::Lift)).count() as f64 / 400.0;
        let share = gait.lift / (gait.dual_support + 2.0 * gait.transition + gait.lift + gait.land);
        assert!((lift - share).abs() < 0.08, "lift share {lift} against {share}");
        let again = r.expand(7, &gait).unwrap();
        assert!(a.iter().zip(&again).all(|(x, y)| x.force == y.force && x.at == y.at));
        let other = r.expand(8, &gait).unwrap();
        assert!(a.iter().zip(&other).any(|(x, y)| x.force != y.force));
        for p in random(PushDirections::Sagittal).expand(1, &gait).unwrap() {
            assert_eq!(p.force[1], 0.0);
        }
        for p in random(PushDirections::Lateral).expand(1, &gait).unwrap() {
            assert_eq!(p.force[0], 0.0);
        }
    }

    #[test]
    fn bad_random_pushes_name_their_field() {
        let gait = GaitParams::default();
        let mut r = random(PushDirections::Horizontal);
        r.impulse = [3.0, 1.0];
        let e = r.expand(1, &gait).unwrap_err().to_string();
        assert!(e.contains("random_pushes.impulse"), "{e}");
        r.impulse = [1.0, 3.0];
        r.every = 0;
        let e = r.expand(1, &gait).unwrap_err().to_string();
        assert!(e.contains("random_pushes.every"), "{e}");
        r.every = 1;
        r.duration = 0.0;
        let e = r.expand(1, &gait).unwrap_err().to_string();
        assert!(e.contains("random_pushes.duration"), "{e}");
    }
}
