//! Footstep planning off the real-time thread, with a deadline (BRIEF §3:
//! the planner runs outside the real-time loop and must return before the
//! lift phase ends). A late or failed plan is replaced by the LIPM closed
//! form on the flat surface through the CoM's current height, clamped to the
//! same limits, and counted.

use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pointfoot_plugins::planner::{lipm_fallback, plan_facing};
use pointfoot_plugins::{FootstepPlan, FootstepPlanner, HeightSurface, PlanError, PlanRequest};
use serde::Serialize;

/// Where a plan came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "source")]
pub enum PlanSource {
    /// The active planner, within the deadline.
    Planner,
    /// The LIPM fallback, and why.
    Fallback { reason: String },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanOutcome {
    pub plan: FootstepPlan,
    #[serde(flatten)]
    pub source: PlanSource,
    /// The active planner's name.
    pub planner: &'static str,
    /// Wall time from the request to the answer, µs.
    pub elapsed_us: f64,
}

struct Job {
    request: PlanRequest,
    surface: Arc<dyn HeightSurface>,
    terrain: Arc<dyn HeightSurface>,
    planner: Arc<dyn FootstepPlanner>,
    reply: SyncSender<Result<FootstepPlan, PlanError>>,
}

/// One planning thread. Jobs queue behind a late one; each caller waits only
/// until its own deadline.
pub struct PlanningWorker {
    jobs: Option<SyncSender<Job>>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for PlanningWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanningWorker").finish_non_exhaustive()
    }
}

impl Default for PlanningWorker {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanningWorker {
    pub fn new() -> Self {
        let (tx, rx): (SyncSender<Job>, Receiver<Job>) = mpsc::sync_channel(8);
        let thread = std::thread::Builder::new()
            .name("pointfoot-planner".into())
            .spawn(move || {
                while let Ok(job) = rx.recv() {
                    let plan = plan_facing(
                        &job.request,
                        job.surface.as_ref(),
                        job.terrain.as_ref(),
                        |r, s, t| job.planner.plan(r, s, t),
                    );
                    // The caller may have given up already; then the answer is dropped.
                    let _ = job.reply.send(plan);
                }
            })
            .expect("spawning the planning thread");
        PlanningWorker { jobs: Some(tx), thread: Some(thread) }
    }

    /// Plans on the worker; falls back when the plan is late, fails, or the
    /// worker's queue is full.
    pub fn plan(
        &self,
        request: PlanRequest,
        surface: Arc<dyn HeightSurface>,
        terrain: Arc<dyn HeightSurface>,
        planner: Arc<dyn FootstepPlanner>,
        deadline: Duration,
    ) -> Result<PlanOutcome, PlanError> {
        let start = Instant::now();
        let name = planner.name();
        let (reply, answer) = mpsc::sync_channel(1);
        let job = Job {
            request,
            surface: surface.clone(),
            terrain: terrain.clone(),
            planner: planner.clone(),
            reply,
        };
        let queued = self.jobs.as_ref().is_some_and(|j| j.try_send(job).is_ok());
        let reason = match queued.then_some(()) {
            Some(()) => match answer.recv_timeout(deadline) {
                Ok(Ok(plan)) => {
                    return Ok(PlanOutcome {
                        plan,
                        source: PlanSource::Planner,
                        planner: name,
                        elapsed_us: start.elapsed().as_secs_f64() * 1e6,
                    });
                }
                Ok(Err(e)) => format!("the planner failed: {e}"),
                Err(RecvTimeoutError::Timeout) => {
                    format!("the planner missed its {} ms deadline", deadline.as_secs_f64() * 1e3)
                }
                Err(RecvTimeoutError::Disconnected) => "the planning thread stopped".into(),
            },
            _ => "the planning queue is full".into(),
        };
        let plan = fallback(&request, surface.as_ref(), planner.as_ref())?;
        Ok(PlanOutcome {
            plan,
            source: PlanSource::Fallback { reason },
            planner: name,
            elapsed_us: start.elapsed().as_secs_f64() * 1e6,
        })
    }
}

impl Drop for PlanningWorker {
    fn drop(&mut self) {
        self.jobs.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Serves one plan request of the walking state machine: the goal (where it
/// is at the request's robot time) added, planned on the worker with its
/// deadline and LIPM fallback. The server's planning service and the
/// lockstep walk runner both call it.
pub fn serve_ticket(
    worker: &PlanningWorker,
    ticket: &pointfoot_control::walking::PlanTicket,
    goal: Option<[f64; 2]>,
    surface: Arc<dyn HeightSurface>,
    terrain: Arc<dyn HeightSurface>,
    planner: Arc<dyn FootstepPlanner>,
    deadline: Duration,
) -> Result<PlanOutcome, PlanError> {
    let mut request = ticket.request;
    request.goal = goal;
    worker.plan(request, surface, terrain, planner, deadline)
}

/// Where a point goal's approach began: the CoM and the robot time of the
/// first plan request made for the goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    pub from: [f64; 2],
    pub since: f64,
}

/// Where the planner is told the goal is at robot time `t`, the goal set at
/// `set_at`. A goal with a velocity or waypoints moves at its own pace. A
/// point goal is approached at `speed` at most (the gait's
/// `approach_speed`): the target moves in a straight line from the CoM of
/// the first request after the goal was set (`com`, remembered in
/// `approach`; reset it when the goal changes) to the point, then stays
/// there. `speed` 0 gives the point itself.
pub fn planner_goal(
    goal: &crate::api::Goal,
    set_at: f64,
    t: f64,
    com: [f64; 2],
    speed: f64,
    approach: &mut Option<Approach>,
) -> [f64; 2] {
    let target = goal.position_at((t - set_at).max(0.0));
    if goal.velocity.is_some() || goal.waypoints.is_some() || speed <= 0.0 {
        return target;
    }
    let a = *approach.get_or_insert(Approach { from: com, since: t });
    let (dx, dy) = (target[0] - a.from[0], target[1] - a.from[1]);
    let distance = dx.hypot(dy);
    let travelled = speed * (t - a.since).max(0.0);
    if travelled >= distance {
        return target;
    }
    let s = travelled / distance;
    [a.from[0] + s * dx, a.from[1] + s * dy]
}

/// The LIPM fallback with the active planner's limits and t′
/// ([`pointfoot_plugins::planner::lipm_fallback`]).
pub fn fallback(
    request: &PlanRequest,
    surface: &dyn HeightSurface,
    planner: &dyn FootstepPlanner,
) -> Result<FootstepPlan, PlanError> {
    plan_facing(request, surface, surface, |r, s, _| lipm_fallback(r, s, planner.common()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pointfoot_plugins::registry::PluginSpec;
    use pointfoot_plugins::{PLANNERS, PipState, SURFACES, Side};
    use serde_json::json;

    /// A point goal 5 m away (a 3-4-5 triangle from the first request's
    /// CoM) is approached at 0.5 m/s: 1 m along the line after 2 s, the
    /// point itself 10 s after it; the origin is the first request's, not a
    /// later one's. Moving goals and speed 0 give the goal's own position.
    #[test]
    fn a_point_goal_is_approached_at_the_speed_from_the_first_request() {
        let goal: crate::api::Goal = serde_json::from_value(json!({"point": [3.0, 5.0]})).unwrap();
        let mut a = None;
        let at = |t: f64, com: [f64; 2], a: &mut Option<Approach>| {
            planner_goal(&goal, 1.0, t, com, 0.5, a)
        };
        assert_eq!(at(3.0, [0.0, 1.0], &mut a), [0.0, 1.0]);
        assert_eq!(a, Some(Approach { from: [0.0, 1.0], since: 3.0 }));
        let p = at(5.0, [9.0, 9.0], &mut a);
        assert!((p[0] - 0.6).abs() < 1e-12 && (p[1] - 1.8).abs() < 1e-12, "{p:?}");
        assert_eq!(at(13.0, [9.0, 9.0], &mut a), [3.0, 5.0]);
        assert_eq!(at(100.0, [9.0, 9.0], &mut a), [3.0, 5.0]);
        let mut none = None;
        assert_eq!(planner_goal(&goal, 1.0, 3.0, [0.0, 1.0], 0.0, &mut none), [3.0, 5.0]);
        let moving: crate::api::Goal =
            serde_json::from_value(json!({"point": [0.0, 0.0], "velocity": [0.3, 0.0]})).unwrap();
        let p = planner_goal(&moving, 1.0, 3.0, [5.0, 5.0], 0.5, &mut none);
        assert!((p[0] - 0.6).abs() < 1e-12 && p[1] == 0.0, "{p:?}");
        assert_eq!(none, None, "a moving goal has no approach");
    }

    fn request() -> PlanRequest {
        PlanRequest {
            state: PipState::new(0.02, 0.35, -0.04, 0.18),
            stance: [0.0, -0.1, 0.0],
            time_to_switch: 0.12,
            t_reversal: Some([0.2, 0.17]),
            swing_side: Side::Left,
            limits: None,
            goal: None,
            heading: 0.0,
        }
    }

    /// A planner that takes its time.
    #[derive(Debug)]
    struct Slow(Box<dyn FootstepPlanner>, Duration);
    impl FootstepPlanner for Slow {
        fn name(&self) -> &'static str {
            "slow"
        }
        fn common(&self) -> &pointfoot_plugins::planner::CommonParams {
            self.0.common()
        }
        fn plan(
            &self,
            r: &PlanRequest,
            s: &dyn HeightSurface,
            t: &dyn HeightSurface,
        ) -> Result<FootstepPlan, PlanError> {
            std::thread::sleep(self.1);
            self.0.plan(r, s, t)
        }
    }

    #[test]
    fn on_time_plans_come_from_the_planner_and_late_ones_fall_back_to_lipm() {
        let worker = PlanningWorker::new();
        let flat: Arc<dyn HeightSurface> = Arc::from(
            SURFACES.build(&PluginSpec::with_params("flat", json!({"z0": 0.85}))).unwrap(),
        );
        let ground: Arc<dyn HeightSurface> = Arc::from(
            SURFACES.build(&PluginSpec::with_params("flat", json!({"z0": 0.0}))).unwrap(),
        );
        let newton: Arc<dyn FootstepPlanner> =
            Arc::from(PLANNERS.build(&PluginSpec::new("newton")).unwrap());
        let lipm: Arc<dyn FootstepPlanner> =
            Arc::from(PLANNERS.build(&PluginSpec::new("lipm")).unwrap());
        let on_time = worker
            .plan(request(), flat.clone(), ground.clone(), newton.clone(), Duration::from_secs(5))
            .unwrap();
        assert_eq!(on_time.source, PlanSource::Planner);
        // On flat ground the fallback is the LIPM closed form: the same footstep to 1e-6 m.
        let oracle = lipm.plan(&request(), flat.as_ref(), ground.as_ref()).unwrap();
        for k in 0..2 {
            assert!((on_time.plan.footstep[k] - oracle.footstep[k]).abs() < 1e-6);
        }
        let slow: Arc<dyn FootstepPlanner> = Arc::new(Slow(
            PLANNERS.build(&PluginSpec::new("newton")).unwrap(),
            Duration::from_millis(200),
        ));
        let late = worker
            .plan(request(), flat.clone(), ground.clone(), slow, Duration::from_millis(5))
            .unwrap();
        assert!(
            matches!(&late.source, PlanSource::Fallback { reason } if reason.contains("deadline")),
            "{late:?}"
        );
        for k in 0..2 {
            assert!((late.plan.footstep[k] - oracle.footstep[k]).abs() < 1e-9);
        }
        // A waves surface: the fallback uses the height under the CoM now.
        let waves: Arc<dyn HeightSurface> = Arc::from(
            SURFACES
                .build(&PluginSpec::with_params(
                    "waves",
                    json!({"z0": 0.85, "amplitude": 0.03, "kx": 3.0, "ky": 3.0}),
                ))
                .unwrap(),
        );
        let fb = fallback(&request(), waves.as_ref(), newton.as_ref()).unwrap();
        assert!(fb.footstep.iter().all(|x| x.is_finite()));
    }
}
