//! The walking state machine (BRIEF §3, paper §III and §V.B): start-up from
//! the harness, the phases of each step, footstep planning requests, falls.
//!
//! Per step, the phases of the lab's own Hume controller:
//! dual support → support-to-lift → lift → land → land-to-support, then the
//! mirror image. Each tick it turns the estimate into a [`Reference`] for the
//! whole-body controller. It does no I/O: plan requests leave as
//! [`PlanTicket`]s for the host to serve off the real-time thread, the reply
//! comes back through [`StateMachine::deliver_plan`], harness requests and
//! events wait in small fixed queues. Nothing allocates per tick.
//!
//! Start-up (`start`): held in the harness under the start-up controller →
//! the harness lowers the robot until both feet carry load → hand-over to
//! dual-support balance with the torques blended, the harness still holding
//! → the harness lets go and the first step begins. `hold` catches the robot
//! in the harness again and hands back to the start-up controller.

pub mod params;
pub mod posture;
pub mod swing;

use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};
use pointfoot_plugins::pip::{self, PipState};
use pointfoot_plugins::planner::{CommonParams, lipm_fallback, lipm_propagate, plan_facing};
use pointfoot_plugins::{FootstepPlan, HeightSurface, PlanRequest, Side};
use serde::{Deserialize, Serialize};

pub use params::GaitParams;
use swing::{Swing, ramp};

use crate::controller::GainSchedule;
use crate::estimator::Estimate;
use crate::reference::{Drive, PointSetpoint, Reference, Setpoint, Support, foot_index};

/// Where the robot is in its life cycle and, while walking, in its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Held in the harness by the start-up controller.
    Held,
    /// The harness lowers the robot until both feet carry load.
    Lowering,
    /// Start-up controller → dual-support balance, the harness still holding.
    Handover,
    /// The harness lets go (its hold fades out) while dual support balances.
    Releasing,
    DualSupport,
    SupportToLift,
    Lift,
    Land,
    LandToSupport,
    /// The torso tilted or the CoM dropped: joint damping, the rope catches.
    Fallen,
    /// Caught in the harness: balance → start-up controller.
    Catching,
}

impl Phase {
    /// The phases of a step, where the robot balances on its own.
    pub fn is_walking(self) -> bool {
        matches!(
            self,
            Phase::Releasing
                | Phase::DualSupport
                | Phase::SupportToLift
                | Phase::Lift
                | Phase::Land
                | Phase::LandToSupport
        )
    }
}

/// What a user asks of the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeCommand {
    /// Lower, hand over, release, step.
    Start,
    /// Catch in the harness, back to the start-up controller.
    Hold,
}

/// How long after asking the harness to move the state machine waits to see
/// it move before taking it as still (a rig that does not report), s. Covers
/// a request's and a sample's trip over the network with room for stalls.
pub const HARNESS_ACK: f64 = 0.5;

/// Whether `command` is allowed in `phase`, and why not. Shared by the state
/// machine and the API, which answers 409 with the reason.
pub fn check_command(phase: Phase, command: ModeCommand) -> Result<(), &'static str> {
    match (command, phase) {
        (ModeCommand::Start, Phase::Fallen) => {
            Err("the robot has fallen: `hold` catches it in the harness first")
        }
        (ModeCommand::Start, Phase::Catching) => {
            Err("the robot is being caught in the harness; `start` once it is held")
        }
        _ => Ok(()),
    }
}

/// What the harness of a simulated robot should do (a real robot's
/// experimenter does the same by hand).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HarnessRequest {
    /// Keep holding, and move the anchor down at the harness's speed.
    Lower,
    /// Keep holding, the anchor where it is now.
    Freeze,
    /// Let go (the slack rope still catches a fall).
    Release,
    /// Catch the robot where it is.
    HoldHere,
    /// Holding, move the anchor back to its configured height.
    Raise,
}

/// Why the state machine declared a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FallReason {
    /// The torso tilted past `max_tilt`.
    Tilt,
    /// The CoM dropped below `min_height_ratio` of the surface height.
    Height,
    /// The CoM got farther than `max_lean` from the stance foot.
    Lean,
}

/// A footstep planning request, to be served off the real-time thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanTicket {
    pub id: u64,
    /// Robot time of the request, s.
    pub time: f64,
    /// The request; the host adds the goal.
    pub request: PlanRequest,
}

/// Where an applied plan came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanOrigin {
    /// The active planner, on time.
    Planner,
    /// The host's fallback (late or failed planner).
    HostFallback,
    /// No plan by the end of the lift: the state machine's own LIPM fallback.
    LiftDeadline,
}

/// What happened, for status, logs and the walk summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    Phase {
        time: f64,
        phase: Phase,
        stance: Side,
    },
    Harness {
        time: f64,
        request: HarnessRequest,
    },
    /// A plan became the landing target.
    Plan {
        time: f64,
        id: u64,
        origin: PlanOrigin,
        footstep: [f64; 3],
        switch_state: [f64; 4],
        /// The planner's [ẋ(t′x), ẏ(t′y)] at its own root, before the goal
        /// bias and the limits, on the coupled PIP: how far its search was
        /// from a true velocity reversal (a decoupled search shows its error
        /// here on coupled surfaces), m/s.
        root_residual: [f64; 2],
        /// The factor on the rest of the swing's time this plan set
        /// (`step_time_scale`; 1: nominal timing).
        time_scale: f64,
    },
    /// A foot touched down (or gave up on contact) and the step count rose.
    Touchdown {
        time: f64,
        step: u64,
        side: Side,
        position: [f64; 3],
        target: [f64; 3],
        /// Contact was sensed (false: the landing timed out).
        contact: bool,
        /// The planning model's switch instant for this step (robot time).
        switch_time: f64,
    },
    Fall {
        time: f64,
        reason: FallReason,
        com: [f64; 3],
        tilt: f64,
    },
}

/// Capacity of the event queue; older events are dropped (and counted) when full.
pub const EVENT_CAPACITY: usize = 32;

#[derive(Debug, Clone)]
struct Events {
    buf: [Option<Event>; EVENT_CAPACITY],
    head: usize,
    len: usize,
    dropped: u64,
}

impl Events {
    fn new() -> Self {
        Events { buf: [None; EVENT_CAPACITY], head: 0, len: 0, dropped: 0 }
    }
    fn push(&mut self, e: Event) {
        if self.len == EVENT_CAPACITY {
            self.head = (self.head + 1) % EVENT_CAPACITY;
            self.len -= 1;
            self.dropped += 1;
        }
        self.buf[(self.head + self.len) % EVENT_CAPACITY] = Some(e);
        self.len += 1;
    }
    fn pop(&mut self) -> Option<Event> {
        if self.len == 0 {
            return None;
        }
        let e = self.buf[self.head].take();
        self.head = (self.head + 1) % EVENT_CAPACITY;
        self.len -= 1;
        e
    }
}

/// A request waiting for its reply.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Outstanding {
    ticket: PlanTicket,
    /// Robot time from which a reply may be applied (lockstep hosts make it
    /// the same tick every run).
    apply_from: f64,
}

/// The walking state machine of one robot.
#[derive(Debug)]
pub struct StateMachine {
    params: GaitParams,
    /// The goal bias's saturation of the LIPM fallback plans (the robot's;
    /// the active planner has its own).
    fallback_goal_saturation: [f64; 2],
    surface: Arc<dyn HeightSurface>,
    terrain: Arc<dyn HeightSurface>,
    foot_radius: f64,
    /// Estimator height minus world height at the ground under the stance
    /// foot: leg odometry drifts in z (a landing foot sinks into the ground
    /// after it is anchored), so world heights (surface, terrain) enter the
    /// estimator's frame through the stance foot, as `z = h(x, y) − ground`.
    offset: f64,
    /// The stance foot this tick (estimator frame).
    stance_foot: Vector3<f64>,
    /// Delay between a request and the tick its reply is applied, s (0: as
    /// soon as it arrives). Lockstep hosts set it so runs repeat exactly.
    plan_delay: f64,
    phase: Phase,
    stance: Side,
    phase_start: f64,
    liftoff: Vector3<f64>,
    /// The swing of the current step, on its own clock from the start of its lift.
    swing: Option<Swing>,
    clock: SwingClock,
    touchdown: Vector3<f64>,
    touchdown_contact: bool,
    next_id: u64,
    posted: Option<PlanTicket>,
    outstanding: Option<Outstanding>,
    reply: Option<(u64, FootstepPlan, PlanOrigin)>,
    planned: bool,
    /// Robot time of the last plan request.
    last_request: f64,
    /// CoM height held through the hand-over (and a catch).
    hold_height: f64,
    /// CoM height where the start-up left it, and when the rise to the surface began.
    rise: Option<(f64, f64)>,
    yaw_target: f64,
    /// The outward footstep bias now (`width_bias`, steered to `width_target`).
    width_bias: f64,
    /// Robot time the stance foot has been flagged slipping this step, s.
    slip_time: f64,
    /// Steps left at `slip_width`.
    slip_steps: u64,
    /// Stances that slipped for `slip_time` (counted with `slip_width` off too).
    slips: u64,
    /// Robot time of the last update.
    last_tick: f64,
    reference: Reference,
    harness: [Option<HarnessRequest>; 4],
    events: Events,
    steps: u64,
    fall: Option<(f64, FallReason)>,
    pending_command: Option<ModeCommand>,
    /// The harness is still moving the robot (the last measurement said so).
    harness_moving: bool,
    /// When a raise or a lowering was asked that no measurement has shown
    /// yet (the request and the samples cross a network).
    harness_asked: Option<f64>,
    lift_deadline_fallbacks: u64,
    /// The last plan request: its time, CoM state and stance foot (x, y,
    /// CoM height above its ground), for `replan_deviation`.
    plan_from: Option<(f64, PipState, [f64; 3])>,
    /// The measured CoM state of the last ticks of the swing (a ring), for
    /// `replan_window`.
    /// Unwritten slots hold time −∞, which no window accepts.
    history: [(f64, PipState); HISTORY],
    history_next: usize,
    deviation_replans: u64,
    retimed_plans: u64,
}

/// The swing's time (nominal seconds since its lift began) as a function of
/// robot time: `tau0 + rate (t − t0)`. The rate is 1 until a retimed plan
/// (`step_time_scale`) runs the rest of the swing faster or slower: its whole
/// remaining profile is stretched uniformly, so the set-point stays
/// continuous in position.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SwingClock {
    t0: f64,
    tau0: f64,
    rate: f64,
}

impl SwingClock {
    fn start(t: f64) -> Self {
        SwingClock { t0: t, tau0: 0.0, rate: 1.0 }
    }
    fn at(&self, t: f64) -> f64 {
        self.tau0 + self.rate * (t - self.t0)
    }
    /// From `t` on, swing time runs at `rate`.
    fn set_rate(&mut self, t: f64, rate: f64) {
        *self = SwingClock { t0: t, tau0: self.at(t), rate };
    }
    /// Robot seconds until the swing time reaches `tau`.
    fn until(&self, t: f64, tau: f64) -> f64 {
        (tau - self.at(t)) / self.rate
    }
}

/// Yaw (about world z) of a rotation.
fn yaw_of(r: &Matrix3<f64>) -> f64 {
    r[(1, 0)].atan2(r[(0, 0)])
}

/// Ticks of CoM history kept for `replan_window` (0.256 s at 1 kHz).
const HISTORY: usize = 256;
/// Longest time one update adds to a stance's slip time, s (a gap in the samples is not a slip).
const SLIP_TICK: f64 = 0.01;

/// How far the estimated CoM velocity is from the LIPM's prediction, m/s,
/// from the state `s0` at `t0` over the stance foot `[x, y, height]`.
fn deviation((t0, s0, foot): (f64, PipState, [f64; 3]), e: &Estimate, t: f64) -> f64 {
    let w = (pip::GRAVITY / foot[2].max(0.1)).sqrt();
    let s = lipm_propagate(&s0, [foot[0], foot[1]], w, t - t0);
    (e.com_velocity.x - s.xd).hypot(e.com_velocity.y - s.yd)
}

/// Torso tilt: the angle between its z axis and the world's.
fn tilt_of(r: &Matrix3<f64>) -> f64 {
    r[(2, 2)].clamp(-1.0, 1.0).acos()
}

/// Base rotation of an estimate.
fn base_rotation(e: &Estimate) -> Matrix3<f64> {
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        e.q[6], e.q[3], e.q[4], e.q[5],
    ));
    *q.to_rotation_matrix().matrix()
}

/// Minimum-jerk progress and its rate in units of 1/duration.
fn min_jerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let s2 = s * s;
    (s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2))
}

impl StateMachine {
    /// A state machine for a robot whose feet are spheres of `foot_radius`,
    /// tracking the CoM height `surface` over the ground `terrain`, starting held.
    pub fn new(
        params: GaitParams,
        surface: Arc<dyn HeightSurface>,
        terrain: Arc<dyn HeightSurface>,
        foot_radius: f64,
    ) -> Self {
        StateMachine {
            fallback_goal_saturation: CommonParams::default().goal_saturation,
            params,
            surface,
            terrain,
            foot_radius,
            offset: 0.0,
            stance_foot: Vector3::zeros(),
            plan_delay: 0.0,
            phase: Phase::Held,
            stance: Side::Right,
            phase_start: 0.0,
            liftoff: Vector3::zeros(),
            swing: None,
            clock: SwingClock::start(0.0),
            touchdown: Vector3::zeros(),
            touchdown_contact: false,
            next_id: 1,
            posted: None,
            outstanding: None,
            reply: None,
            planned: false,
            last_request: 0.0,
            hold_height: 0.0,
            rise: None,
            yaw_target: 0.0,
            width_bias: params.width_bias,
            slip_time: 0.0,
            slip_steps: 0,
            slips: 0,
            last_tick: 0.0,
            reference: Reference::default(),
            harness: [None; 4],
            events: Events::new(),
            steps: 0,
            fall: None,
            pending_command: None,
            harness_moving: false,
            harness_asked: None,
            lift_deadline_fallbacks: 0,
            plan_from: None,
            history: [(f64::NEG_INFINITY, PipState::new(0.0, 0.0, 0.0, 0.0)); HISTORY],
            history_next: 0,
            deviation_replans: 0,
            retimed_plans: 0,
        }
    }

    pub fn params(&self) -> &GaitParams {
        &self.params
    }

    /// New gait parameters, from the next phase change on (durations) or at once (the rest).
    /// The goal bias's saturation of the fallback plans, m (the robot's
    /// figure; see `crate::tuning`).
    pub fn set_fallback_goal_saturation(&mut self, saturation: [f64; 2]) {
        self.fallback_goal_saturation = saturation;
    }

    fn fallback_planner(&self) -> CommonParams {
        CommonParams {
            goal_saturation: self.fallback_goal_saturation,
            ..self.params.fallback_planner()
        }
    }

    pub fn set_params(&mut self, params: GaitParams) {
        if params.width_bias != self.params.width_bias {
            self.width_bias = params.width_bias;
        }
        self.params = params;
    }

    /// A new height surface; the CoM target follows it from the next tick.
    /// Returns the old one (drop it off the real-time thread).
    pub fn set_surface(&mut self, surface: Arc<dyn HeightSurface>) -> Arc<dyn HeightSurface> {
        std::mem::replace(&mut self.surface, surface)
    }

    pub fn surface(&self) -> &Arc<dyn HeightSurface> {
        &self.surface
    }

    /// A new ground model (heights of footsteps); returns the old one.
    pub fn set_terrain(&mut self, terrain: Arc<dyn HeightSurface>) -> Arc<dyn HeightSurface> {
        std::mem::replace(&mut self.terrain, terrain)
    }

    /// See the field: 0 in real time, the plan deadline in lockstep.
    pub fn set_plan_delay(&mut self, delay: f64) {
        self.plan_delay = delay.max(0.0);
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The stance foot of the current or coming single support.
    /// Robot time at which the current phase began.
    pub fn phase_start(&self) -> f64 {
        self.phase_start
    }

    pub fn stance(&self) -> Side {
        self.stance
    }

    /// Steps taken (touchdowns) since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The last fall: robot time and reason.
    pub fn fall(&self) -> Option<(f64, FallReason)> {
        self.fall
    }

    /// Lifts that ended without a plan, so that the state machine's own LIPM
    /// fallback set the landing (a host's fallbacks are the host's to count).
    pub fn lift_deadline_fallbacks(&self) -> u64 {
        self.lift_deadline_fallbacks
    }

    /// Re-plans posted because the CoM left the plan's prediction (`replan_deviation`).
    pub fn deviation_replans(&self) -> u64 {
        self.deviation_replans
    }

    /// Plan requests that retimed the rest of their swing (`step_time_scale`).
    pub fn retimed_plans(&self) -> u64 {
        self.retimed_plans
    }

    /// Stances whose foot slipped for `slip_time` (each set `slip_width`).
    pub fn slipped_stances(&self) -> u64 {
        self.slips
    }

    /// The current landing target (foot centre, estimator frame), while one is set.
    pub fn landing_target(&self) -> Option<Vector3<f64>> {
        self.swing.and_then(|s| s.target())
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Asks for a mode change; it takes effect at the next tick. Refused with
    /// the reason where [`check_command`] refuses it.
    pub fn command(&mut self, command: ModeCommand) -> Result<(), &'static str> {
        check_command(self.phase, command)?;
        if command == ModeCommand::Start && self.phase == Phase::Held && self.harness_busy() {
            // Lowered from a crouch onto feet already on the ground, the
            // hand-over would start with the CoM far below its height.
            return Err(
                "the harness is still raising the robot to its held height; `start` once it is there",
            );
        }
        self.pending_command = Some(command);
        Ok(())
    }

    /// Whether the harness is moving the robot now (from the measurement).
    pub fn set_harness_moving(&mut self, moving: bool) {
        self.harness_moving = moving;
        if moving {
            self.harness_asked = None;
        }
    }

    /// The harness moves the robot, or was asked to and has not shown it
    /// yet: `start` waits. A robot whose measurements never say (no rig)
    /// waits [`HARNESS_ACK`] after each request.
    pub fn harness_busy(&self) -> bool {
        self.harness_moving || self.harness_asked.is_some()
    }

    /// A new control stack's first act: the robot may hang in the rope
    /// (the stack before it died mid-walk) or be held where a fresh bridge
    /// put it, so start-up begins with it held where it is, then raised to
    /// the held height.
    pub fn hold_where_it_hangs(&mut self, time: f64) {
        self.request_harness(time, HarnessRequest::HoldHere);
        self.request_harness(time, HarnessRequest::Raise);
    }

    /// The request posted since the last call, if any.
    pub fn take_plan_request(&mut self) -> Option<PlanTicket> {
        self.posted.take()
    }

    /// The outstanding request and the robot time from which its reply will
    /// be applied: a lockstep host makes sure the reply is delivered by then.
    pub fn plan_due(&self) -> Option<(u64, f64)> {
        self.outstanding.map(|o| (o.ticket.id, o.apply_from))
    }

    /// The reply to request `id`: applied at the first tick from its apply
    /// time on, if the lift is still waiting for it; ignored otherwise.
    /// `fallback` says the host replaced a late or failed planner.
    pub fn deliver_plan(&mut self, id: u64, plan: FootstepPlan, fallback: bool) {
        if self.outstanding.is_some_and(|o| o.ticket.id == id) {
            let origin = if fallback { PlanOrigin::HostFallback } else { PlanOrigin::Planner };
            self.reply = Some((id, plan, origin));
        }
    }

    /// The next harness request, if any.
    pub fn take_harness_request(&mut self) -> Option<HarnessRequest> {
        let first = self.harness.iter().position(Option::is_some)?;
        let r = self.harness[first].take();
        self.harness[first..].rotate_left(1);
        r
    }

    /// The next event, if any.
    pub fn take_event(&mut self) -> Option<Event> {
        self.events.pop()
    }

    /// Events dropped because nobody took them in time.
    pub fn events_dropped(&self) -> u64 {
        self.events.dropped
    }

    fn request_harness(&mut self, time: f64, request: HarnessRequest) {
        if let Some(slot) = self.harness.iter_mut().find(|s| s.is_none()) {
            *slot = Some(request);
        }
        if matches!(request, HarnessRequest::Raise | HarnessRequest::Lower) {
            self.harness_asked = Some(time);
        }
        self.events.push(Event::Harness { time, request });
    }

    fn enter(&mut self, phase: Phase, time: f64) {
        self.phase = phase;
        self.phase_start = time;
        self.events.push(Event::Phase { time, phase, stance: self.stance });
    }

    /// Ground height (world) under the foot whose centre is at `p` (estimator frame).
    fn ground_under(&self, p: &Vector3<f64>) -> f64 {
        self.terrain.height(p.x, p.y)
    }

    /// One tick: the reference for this estimate.
    pub fn update(&mut self, e: &Estimate) -> &Reference {
        let t = e.time;
        let dt = (t - self.last_tick).clamp(0.0, SLIP_TICK);
        self.last_tick = t;
        let elapsed = t - self.phase_start;
        let rotation = base_rotation(e);
        if self.harness_asked.is_some_and(|asked| t - asked > HARNESS_ACK) {
            self.harness_asked = None;
        }
        if let Some(command) = self.pending_command.take() {
            self.apply_command(command, e, &rotation);
        }
        let stance_foot = e.feet[foot_index(self.stance)];
        self.stance_foot = stance_foot;
        self.offset = stance_foot.z - self.foot_radius - self.ground_under(&stance_foot);
        if self.phase.is_walking() {
            self.check_fall(e, &rotation);
        }
        let p = self.params;
        let swing = self.stance.other();
        let f_idx = foot_index(swing);
        match self.phase {
            Phase::Held | Phase::Fallen => {}
            Phase::Lowering => {
                let touching = e.foot_load.iter().all(|&f| f >= p.touch_load);
                if (e.contact[0] && e.contact[1]) || touching {
                    self.request_harness(t, HarnessRequest::Freeze);
                    self.yaw_target = yaw_of(&rotation);
                    self.hold_height = e.com.z;
                    self.rise = None;
                    self.enter(Phase::Handover, t);
                }
            }
            Phase::Handover => {
                if elapsed >= p.handover {
                    self.rise = Some((self.hold_height, t));
                    self.request_harness(t, HarnessRequest::Release);
                    self.enter(Phase::Releasing, t);
                }
            }
            Phase::Releasing => {
                if elapsed >= p.release {
                    // The first stance foot is the one the start-up posture
                    // put beside the CoM (`posture`).
                    self.stance = Side::Right;
                    self.liftoff = e.feet[foot_index(Side::Left)];
                    self.enter(Phase::SupportToLift, t);
                }
            }
            Phase::DualSupport => {
                if elapsed >= p.dual_support {
                    self.liftoff = e.feet[f_idx];
                    self.enter(Phase::SupportToLift, t);
                }
            }
            Phase::SupportToLift => {
                if elapsed >= p.transition {
                    self.planned = false;
                    self.swing = Some(Swing::new(
                        self.liftoff,
                        p.lift_height + self.clearance(),
                        p.lift,
                        p.land,
                        p.landing_depth,
                    ));
                    self.clock = SwingClock::start(t);
                    self.enter(Phase::Lift, t);
                }
            }
            Phase::Lift => {
                self.remember(e, t);
                self.note_slip(e, dt);
                let tau = self.clock.at(t);
                if !self.planned && tau >= p.plan_ratio * p.lift {
                    self.post_plan_request(e, t);
                } else {
                    self.maybe_replan(e, t);
                }
                self.take_reply(t);
                if self.clock.at(t) >= p.lift {
                    if self.landing_target().is_none() {
                        self.lift_deadline_fallback(e, t);
                    }
                    if self.landing_target().is_some() {
                        self.enter(Phase::Land, t);
                    }
                }
            }
            Phase::Land => {
                self.remember(e, t);
                self.note_slip(e, dt);
                self.maybe_replan(e, t);
                self.take_reply(t);
                let sensed = e.contact[f_idx] && self.clock.at(t) >= p.lift + 0.5 * p.land;
                if sensed || self.clock.until(t, p.lift + p.land) <= -p.landing_timeout {
                    self.touchdown = e.feet[f_idx];
                    self.touchdown_contact = sensed;
                    self.steer_width();
                    self.steps += 1;
                    let target = self.landing_target().unwrap_or(self.touchdown);
                    self.events.push(Event::Touchdown {
                        time: t,
                        step: self.steps,
                        side: swing,
                        position: self.touchdown.into(),
                        target: target.into(),
                        contact: sensed,
                        switch_time: t + p.switch_after_touchdown(),
                    });
                    self.enter(Phase::LandToSupport, t);
                }
            }
            Phase::LandToSupport => {
                let timed_out = elapsed >= p.transition + p.landing_timeout;
                if elapsed >= p.transition && (e.contact[f_idx] || timed_out) {
                    self.stance = swing;
                    self.swing = None;
                    self.enter(Phase::DualSupport, t);
                }
            }
            Phase::Catching => {
                if elapsed >= p.handover {
                    self.request_harness(t, HarnessRequest::Raise);
                    self.enter(Phase::Held, t);
                }
            }
        }
        self.fill_reference(e);
        &self.reference
    }

    fn apply_command(&mut self, command: ModeCommand, e: &Estimate, rotation: &Matrix3<f64>) {
        let t = e.time;
        match command {
            ModeCommand::Start => {
                if self.phase == Phase::Held {
                    self.request_harness(t, HarnessRequest::Lower);
                    self.enter(Phase::Lowering, t);
                }
            }
            ModeCommand::Hold => match self.phase {
                Phase::Held | Phase::Catching => {}
                Phase::Lowering => {
                    self.request_harness(t, HarnessRequest::Raise);
                    self.enter(Phase::Held, t);
                }
                Phase::Handover => {
                    // Still held: hand straight back.
                    self.enter(Phase::Catching, t);
                }
                Phase::Fallen => {
                    self.request_harness(t, HarnessRequest::HoldHere);
                    self.request_harness(t, HarnessRequest::Raise);
                    self.enter(Phase::Held, t);
                }
                _ => {
                    self.request_harness(t, HarnessRequest::HoldHere);
                    self.yaw_target = yaw_of(rotation);
                    self.hold_height = e.com.z;
                    self.outstanding = None;
                    self.enter(Phase::Catching, t);
                }
            },
        }
    }

    fn check_fall(&mut self, e: &Estimate, rotation: &Matrix3<f64>) {
        let p = &self.params;
        let tilt = tilt_of(rotation);
        let stance = e.feet[foot_index(self.stance)];
        let ground = self.ground_under(&stance);
        let nominal = self.surface.height(e.com.x, e.com.y) - ground;
        let lean = (e.com.xy() - stance.xy()).norm();
        let reason = if tilt > p.max_tilt {
            Some(FallReason::Tilt)
        } else if e.com.z - self.offset - ground < p.min_height_ratio * nominal {
            Some(FallReason::Height)
        } else if lean > p.max_lean {
            Some(FallReason::Lean)
        } else {
            None
        };
        if let Some(reason) = reason {
            let t = e.time;
            self.fall = Some((t, reason));
            self.events.push(Event::Fall { time: t, reason, com: e.com.into(), tilt });
            self.outstanding = None;
            self.swing = None;
            self.enter(Phase::Fallen, t);
        }
    }

    fn post_plan_request(&mut self, e: &Estimate, t: f64) {
        self.planned = true;
        self.last_request = t;
        let stance = e.feet[foot_index(self.stance)];
        // To the switch: the rest of the swing (nominal, or retimed below),
        // then the middle of the weight transfer.
        let p = &self.params;
        let remaining = (p.lift + p.land - self.clock.at(t)).max(0.0);
        let mut request = PlanRequest {
            state: PipState::new(e.com.x, e.com_velocity.x, e.com.y, e.com_velocity.y),
            stance: [stance.x, stance.y, self.ground_under(&stance)],
            time_to_switch: remaining + p.switch_after_touchdown(),
            t_reversal: Some(self.params.t_reversal),
            swing_side: self.stance.other(),
            limits: Some(self.params.limits()),
            goal: None,
            heading: self.yaw_target,
        };
        let scale = self.retime(&request, remaining);
        if scale != 1.0 {
            self.retimed_plans += 1;
        }
        if scale != 1.0 || self.clock.rate != 1.0 {
            request.time_to_switch = scale * remaining + p.switch_after_touchdown();
            self.clock.set_rate(t, 1.0 / scale);
        }
        let height = e.com.z - request.stance[2];
        self.plan_from = Some((t, request.state, [stance.x, stance.y, height]));
        let ticket = PlanTicket { id: self.next_id, time: t, request };
        self.next_id += 1;
        self.posted = Some(ticket);
        self.outstanding = Some(Outstanding { ticket, apply_from: t + self.plan_delay });
    }

    /// Re-plans every `replan_period` while the swing has more than
    /// `replan_until` left, from the measured state: the landing target then
    /// absorbs what the PIP did not predict (the swing leg's own momentum,
    /// tracking errors). The paper plans once (`replan_period` 0).
    /// Also re-plans, once per departure, when the CoM velocity leaves the
    /// last plan's prediction by `replan_deviation` (a push).
    fn maybe_replan(&mut self, e: &Estimate, t: f64) {
        let p = &self.params;
        if !self.planned || self.outstanding.is_some() {
            return;
        }
        let left = self.clock.until(t, p.lift + p.land);
        if left <= p.replan_until {
            return;
        }
        let periodic = p.replan_period > 0.0 && t - self.last_request >= p.replan_period - 1e-9;
        let pushed = p.replan_deviation > 0.0 && {
            let from = if p.replan_window > 0.0 {
                self.windowed_from(t - p.replan_window)
            } else {
                self.plan_from
            };
            from.is_some_and(|from| deviation(from, e, t) > p.replan_deviation)
        };
        if pushed && !periodic {
            self.deviation_replans += 1;
        }
        if periodic || pushed {
            self.post_plan_request(e, t);
        }
    }

    /// Keeps the measured CoM state of this tick of the swing.
    fn remember(&mut self, e: &Estimate, t: f64) {
        let state = PipState::new(e.com.x, e.com_velocity.x, e.com.y, e.com_velocity.y);
        self.history[self.history_next] = (t, state);
        self.history_next = (self.history_next + 1) % HISTORY;
    }

    /// The newest remembered state at or before `at`, with the stance foot
    /// the plan was made on (`deviation`'s argument); `None` if it predates
    /// the last plan request (another stance, or the push that fired the
    /// last re-plan is still in the window) or the history is too short.
    fn windowed_from(&self, at: f64) -> Option<(f64, PipState, [f64; 3])> {
        let (_, _, foot) = self.plan_from?;
        (1..=HISTORY)
            .map(|k| self.history[(self.history_next + HISTORY - k) % HISTORY])
            .find(|&(ti, _)| ti <= at + 1e-9)
            .filter(|&(ti, _)| ti >= self.last_request)
            .map(|(ti, s)| (ti, s, foot))
    }

    /// Applies a delivered reply once its apply time has come.
    fn take_reply(&mut self, t: f64) {
        let Some(o) = self.outstanding else { return };
        if t + 1e-9 < o.apply_from {
            return;
        }
        if let Some((id, plan, origin)) = self.reply.take()
            && id == o.ticket.id
        {
            self.outstanding = None;
            if plan.footstep.iter().all(|x| x.is_finite()) {
                self.set_landing(plan, origin, t);
            }
        }
    }

    fn lift_deadline_fallback(&mut self, e: &Estimate, t: f64) {
        let request = match self.outstanding.take() {
            Some(o) => o.ticket.request,
            None => {
                self.post_plan_request(e, t);
                self.posted = None;
                match self.outstanding.take() {
                    Some(o) => o.ticket.request,
                    None => return,
                }
            }
        };
        let common = self.fallback_planner();
        let surface = self.surface.as_ref();
        let plan = plan_facing(&request, surface, surface, |r, s, _| lipm_fallback(r, s, &common));
        let plan = match plan {
            Ok(p) if p.footstep.iter().all(|x| x.is_finite()) => p,
            // Nothing better: step in place under the CoM, on its own side.
            _ => {
                let mut p = FootstepPlan {
                    footstep: [e.com.x, e.com.y, request.stance[2]],
                    switch_state: request.state,
                    residual: [f64::INFINITY; 2],
                    iterations: 0,
                    converged: false,
                    failure: None,
                    goal_offset: [0.0; 2],
                    root_residual: [f64::INFINITY; 2],
                };
                let sign = request.swing_side.lateral_sign();
                p.footstep[1] = request.stance[1] + sign * self.params.step_y[0].max(0.0);
                p
            }
        };
        self.set_landing(plan, PlanOrigin::LiftDeadline, t);
    }

    /// Moves a footstep `width_bias` further out towards its own side
    /// (across the heading), within the lateral step limits. On a walk whose
    /// t′y exceeds half the step time the lateral sway contracts onto the
    /// no-overlap width, where the switch velocity is so small that sensing
    /// and placement errors decide the next step; a constant outward bias δ
    /// instead gives the walk an attracting width `w = 2δ / (1 − tanh(ωT/2) /
    /// tanh(ωt′y))` (the symmetric LIPM orbit of the CTVR placement),
    /// approached at the same rate as without it.
    fn bias_width(&self, target: &mut Vector3<f64>) {
        let p = &self.params;
        if self.width_bias == 0.0 {
            return;
        }
        let lateral = self.lateral_axis();
        let current = (*target - self.stance_foot).dot(&lateral);
        let shift = self
            .width_bias
            .clamp((p.step_y[0] - current).min(0.0), (p.step_y[1] - current).max(0.0));
        *target += lateral * shift;
    }

    /// The heading's lateral axis, towards the swing foot's side.
    fn lateral_axis(&self) -> Vector3<f64> {
        let (s, c) = self.yaw_target.sin_cos();
        Vector3::new(-s, c, 0.0) * self.stance.other().lateral_sign()
    }

    /// How much higher than `lift_height` the swing rises, so that it clears
    /// the highest ground it may be asked to step onto: the reachable box
    /// (`step_x` × `step_y` from the stance foot, on the swing side) on a
    /// 9 × 5 grid, above the ground it leaves. The apex is set at lift-off,
    /// before the plan says where the foot lands: stepping onto the paper's
    /// platform, a 5 cm apex met its ramp half-way and the foot touched down
    /// short. Zero on flat ground.
    fn clearance(&self) -> f64 {
        let p = &self.params;
        let base = self.ground_under(&self.liftoff);
        let (s, c) = self.yaw_target.sin_cos();
        let (forward, lateral) = (Vector3::new(c, s, 0.0), self.lateral_axis());
        let mut top = base;
        for i in 0..9 {
            let dx = p.step_x[0] + (p.step_x[1] - p.step_x[0]) * f64::from(i) / 8.0;
            for j in 0..5 {
                let dy = p.step_y[0] + (p.step_y[1] - p.step_y[0]) * f64::from(j) / 4.0;
                top = top.max(self.ground_under(&(self.stance_foot + forward * dx + lateral * dy)));
            }
        }
        top - base
    }

    /// In single support: a tick of `dt` s, its stance foot flagged slipping or not.
    fn note_slip(&mut self, e: &Estimate, dt: f64) {
        if e.slipping[foot_index(self.stance)] {
            self.slip_time += dt;
        }
    }

    /// At a touchdown: the bias moves towards the width target
    /// (`slip_width` for `slip_steps` after a stance that slipped).
    fn steer_width(&mut self) {
        let p = &self.params;
        if self.slip_time > 0.0 && self.slip_time >= p.slip_time {
            self.slips += 1;
            if p.slip_width > 0.0 {
                self.slip_steps = p.slip_steps;
            }
        }
        self.slip_time = 0.0;
        let target = if self.slip_steps > 0 {
            self.slip_steps -= 1;
            p.slip_width
        } else {
            p.width_target
        };
        if target <= 0.0 {
            return;
        }
        let width = (self.touchdown - self.stance_foot).dot(&self.lateral_axis());
        self.width_bias = (self.width_bias + p.width_gain * (target - width))
            .clamp(-p.width_bias, 2.0 * p.width_bias);
    }

    fn set_landing(&mut self, plan: FootstepPlan, origin: PlanOrigin, t: f64) {
        if origin == PlanOrigin::LiftDeadline {
            self.lift_deadline_fallbacks += 1;
        }
        let f = plan.footstep;
        let z = f[2] + self.offset + self.foot_radius;
        let mut target = Vector3::new(f[0], f[1], z);
        self.bias_width(&mut target);
        let since_lift = self.clock.at(t);
        if let Some(swing) = &mut self.swing {
            swing.set_target(since_lift, target);
        }
        let s = plan.switch_state;
        self.events.push(Event::Plan {
            time: t,
            id: self.next_id - 1,
            origin,
            footstep: f,
            switch_state: [s.x, s.xd, s.y, s.yd],
            root_residual: plan.root_residual,
            time_scale: 1.0 / self.clock.rate,
        });
    }

    /// The factor on the swing's remaining (nominal) time `remaining` for
    /// `request` (`step_time_scale`): 1 unless the LIPM misses the reversal
    /// at the nominal timing by more than `retime_threshold`, else the factor
    /// in tenths within the range that misses it least. A few closed forms,
    /// no allocation.
    fn retime(&self, request: &PlanRequest, remaining: f64) -> f64 {
        let p = &self.params;
        let [lo, hi] = p.step_time_scale;
        if (lo == 1.0 && hi == 1.0) || remaining <= 0.0 {
            return 1.0;
        }
        let common = self.fallback_planner();
        let after = p.switch_after_touchdown();
        let miss = |scale: f64| {
            let r = PlanRequest { time_to_switch: scale * remaining + after, ..*request };
            let surface = self.surface.as_ref();
            match plan_facing(&r, surface, surface, |r, s, _| lipm_fallback(r, s, &common)) {
                Ok(plan) => plan.residual[0].hypot(plan.residual[1]),
                Err(_) => f64::INFINITY,
            }
        };
        let mut best = (1.0, miss(1.0));
        if best.1 <= p.retime_threshold {
            return 1.0;
        }
        for k in 1..=20 {
            for scale in [1.0 - 0.1 * f64::from(k), 1.0 + 0.1 * f64::from(k)] {
                if scale < lo - 1e-9 || scale > hi + 1e-9 || scale < 0.05 {
                    continue;
                }
                let m = miss(scale);
                // A clear gain only: retiming for a mm/s is not worth its jerk.
                if m < best.1 - 1e-3 {
                    best = (scale, m);
                }
            }
        }
        best.0
    }

    fn fill_reference(&mut self, e: &Estimate) {
        let p = &self.params;
        let t = e.time;
        let elapsed = t - self.phase_start;
        let swing = self.stance.other();
        let f_idx = foot_index(swing);
        let r = &mut self.reference;
        r.roll = 0.0;
        r.pitch = 0.0;
        r.yaw = self.yaw_target;
        r.schedule = [GainSchedule::Stance; 2];
        r.free_foot_load = 0.0;
        let hold = |position: Vector3<f64>| PointSetpoint { position, ..PointSetpoint::default() };
        let single = Support::Single { stance: self.stance };
        match self.phase {
            Phase::Held | Phase::Lowering => {
                r.drive = Drive::StartUp;
                r.support = Support::Dual;
            }
            Phase::Handover => {
                r.drive = Drive::Blend { weight: ramp(elapsed / p.handover) };
                r.support = Support::Dual;
            }
            Phase::Catching => {
                r.drive = Drive::Blend { weight: 1.0 - ramp(elapsed / p.handover) };
                r.support = Support::Dual;
            }
            Phase::Fallen => {
                r.drive = Drive::Damping;
                r.support = Support::Dual;
            }
            Phase::Releasing | Phase::DualSupport => {
                r.drive = Drive::WholeBody;
                r.support = Support::Dual;
            }
            Phase::SupportToLift => {
                r.drive = Drive::WholeBody;
                r.support = single;
                r.free_foot_load = 1.0 - ramp(elapsed / p.transition);
                r.free_foot = hold(self.liftoff);
            }
            Phase::Lift | Phase::Land => {
                r.drive = Drive::WholeBody;
                r.support = single;
                r.schedule[f_idx] = GainSchedule::Swing;
                if let Some(sw) = &self.swing {
                    // The profile is in swing time; its rates scale to robot time.
                    let rate = self.clock.rate;
                    r.free_foot = sw.at(self.clock.at(t));
                    r.free_foot.velocity *= rate;
                    r.free_foot.acceleration *= rate * rate;
                    let late = -self.clock.until(t, sw.duration()) - 0.5 * p.land;
                    if late > 0.0 {
                        r.free_foot.position.z -= p.touchdown_speed * late;
                        r.free_foot.velocity.z = -p.touchdown_speed;
                    }
                }
            }
            Phase::LandToSupport => {
                r.drive = Drive::WholeBody;
                r.support = single;
                r.free_foot_load = ramp(elapsed / p.transition);
                let mut sp = hold(self.touchdown);
                sp.position.z -= p.touchdown_speed * elapsed;
                sp.velocity.z = -p.touchdown_speed;
                r.free_foot = sp;
            }
        }
        // CoM height on the surface: z = h(x, y), ż = ∇h·(ẋ, ẏ), z̈ with the
        // PIP's horizontal acceleration in single support.
        let sp = self.surface.eval(e.com.x, e.com.y);
        let (xd, yd) = (e.com_velocity.x, e.com_velocity.y);
        let (mut xdd, mut ydd) = (0.0, 0.0);
        if let Support::Single { stance } = r.support {
            let foot = e.feet[foot_index(stance)];
            let pivot = [foot.x, foot.y, self.ground_under(&foot)];
            let state = PipState::new(e.com.x, xd, e.com.y, yd);
            if let Ok(lambda) = pip::multiplier(self.surface.as_ref(), &pivot, &state) {
                xdd = lambda * (e.com.x - pivot[0]);
                ydd = lambda * (e.com.y - pivot[1]);
            }
        }
        let q = sp.hxx * xd * xd + 2.0 * sp.hxy * xd * yd + sp.hyy * yd * yd;
        let mut height = Setpoint {
            position: sp.h + self.offset,
            velocity: sp.hx * xd + sp.hy * yd,
            acceleration: sp.hx * xdd + sp.hy * ydd + q,
        };
        match (self.phase, self.rise) {
            (Phase::Held | Phase::Lowering | Phase::Fallen, _) => {
                height = Setpoint { position: e.com.z, ..Setpoint::default() };
            }
            (Phase::Handover | Phase::Catching, _) => {
                // Hold the height where the feet first carried load.
                height = Setpoint { position: self.hold_height, ..Setpoint::default() };
            }
            (_, Some((z0, t0))) => {
                let (s, ds) = min_jerk((t - t0) / p.height_rise);
                if s >= 1.0 {
                    self.rise = None;
                } else {
                    let goal = height.position;
                    height.position = z0 + (goal - z0) * s;
                    height.velocity = height.velocity * s + (goal - z0) * ds / p.height_rise;
                    height.acceleration *= s;
                }
            }
            _ => {}
        }
        self.reference.com_height = height;
    }
}
