//! Hume walking on the simulated bridge in lockstep, with the loop's work
//! split from the robot's and the planning service's, so that a test or a
//! benchmark can look at the loop's part alone. Shared by the allocation
//! test and the tick benchmark.

#![allow(dead_code)]

use std::sync::Arc;

use pointfoot_bridge::wire::{self, CommandMsg, HarnessAction, HarnessCommand};
use pointfoot_bridge::{Bridge, BridgeConfig};
use pointfoot_control::walking::{GaitParams, HarnessRequest, ModeCommand, PlanTicket};
use pointfoot_control::wbosc::{WboscController, WboscParams};
use pointfoot_control::{
    ControlStack, GainSchedule, JointCommand, Measurement, WholeBodyController,
};
use pointfoot_model::config::Robot;
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::surface::Flat;
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS};

pub fn hume() -> Robot {
    Robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml")).unwrap()
}

/// Most harness requests the state machine posts in one tick.
const HARNESS_QUEUE: usize = 4;

pub struct Walk {
    pub stack: ControlStack,
    pub m: Measurement,
    pub cmd: JointCommand,
    pub bridge: Bridge,
    planner: Box<dyn FootstepPlanner>,
    surface: Arc<dyn HeightSurface>,
    terrain: Arc<dyn HeightSurface>,
    msg: CommandMsg,
    tick: u64,
    /// What the loop's part took from the state machine, for the services.
    harness: [Option<HarnessRequest>; HARNESS_QUEUE],
    ticket: Option<PlanTicket>,
}

impl Walk {
    /// The default bridge (SEAs, contacts, sensor noise), WBOSC, the default
    /// gait, a flat CoM surface at 0.85 m, the Newton planner holding the start.
    pub fn new() -> Self {
        Self::with_gait(GaitParams::default())
    }

    /// [`Walk::new`] with other gait parameters.
    pub fn with_gait(gait: GaitParams) -> Self {
        let controller = Box::new(WboscController::new(WboscParams::default()));
        Self::with(gait, controller)
    }

    /// [`Walk::new`] with another gait and whole-body controller.
    pub fn with(gait: GaitParams, controller: Box<dyn WholeBodyController>) -> Self {
        let robot = hume();
        let bridge = Bridge::new(robot.clone(), &BridgeConfig::default()).unwrap();
        let surface: Arc<dyn HeightSurface> = Arc::new(Flat { z0: 0.85 });
        let terrain: Arc<dyn HeightSurface> = Arc::new(Flat { z0: 0.0 });
        let stack =
            ControlStack::new(robot.clone(), controller, gait, surface.clone(), terrain.clone())
                .unwrap();
        let n = robot.config.actuators.len();
        Walk {
            stack,
            m: Measurement::zeros(n),
            cmd: JointCommand::zeros(n),
            bridge,
            planner: PLANNERS.build(&PluginSpec::new("newton")).unwrap(),
            surface,
            terrain,
            msg: CommandMsg {
                version: wire::WIRE_VERSION,
                seq: 0,
                state_seq: 0,
                joints: vec![Default::default(); n],
            },
            tick: 0,
            harness: [None; HARNESS_QUEUE],
            ticket: None,
        }
    }

    /// The robot's part: the last command to the bridge, one physics period,
    /// the measurement back. `mode start` after 2 s in the start-up controller.
    pub fn sense(&mut self) {
        self.tick += 1;
        self.msg.seq = self.tick;
        let n = self.msg.joints.len();
        for k in 0..n {
            self.msg.joints[k].tau = self.cmd.torque[k];
            self.msg.joints[k].schedule = match self.cmd.schedule[k / 3] {
                GainSchedule::Stance => wire::GainSchedule::Stance,
                GainSchedule::Swing => wire::GainSchedule::Swing,
            };
        }
        self.bridge.submit(&self.msg).unwrap();
        let s = self.bridge.advance().unwrap();
        let m = &mut self.m;
        m.time = s.t;
        m.joint_position.copy_from_slice(&s.joint_position);
        m.joint_velocity.copy_from_slice(&s.joint_velocity);
        m.imu_orientation = s.imu.orientation;
        m.imu_angular_velocity = s.imu.angular_velocity;
        m.imu_linear_acceleration = s.imu.linear_acceleration;
        m.foot_contact = s.contact;
        m.harness_moving = s.harness_moving;
        if self.tick == 2000 {
            self.stack.command(ModeCommand::Start).unwrap();
        }
    }

    /// The loop's part: the stack's tick and the state machine's queues
    /// emptied (harness requests, the plan request, the events).
    pub fn control(&mut self) {
        self.stack.tick(&self.m, &mut self.cmd).unwrap();
        let machine = self.stack.machine_mut();
        for slot in &mut self.harness {
            if slot.is_none() {
                *slot = machine.take_harness_request();
            }
        }
        if self.ticket.is_none() {
            self.ticket = machine.take_plan_request();
        }
        while machine.take_event().is_some() {}
    }

    /// The services' part: harness moves on the bridge, the plan (at once;
    /// lockstep), delivered to the state machine.
    pub fn serve(&mut self) {
        for slot in &mut self.harness {
            if let Some(h) = slot.take() {
                let a = match h {
                    HarnessRequest::Lower => HarnessAction::Lower,
                    HarnessRequest::Freeze => HarnessAction::Freeze,
                    HarnessRequest::Release => HarnessAction::Release,
                    HarnessRequest::HoldHere => HarnessAction::HoldHere,
                    HarnessRequest::Raise => HarnessAction::Raise,
                };
                self.bridge.harness(HarnessCommand::Action(a));
            }
        }
        if let Some(mut t) = self.ticket.take() {
            t.request.goal = Some([0.0, 0.0]);
            let plan = self.planner.plan(&t.request, self.surface.as_ref(), self.terrain.as_ref());
            self.stack.machine_mut().deliver_plan(t.id, plan.unwrap(), false);
        }
    }

    /// Runs until `done` holds before a tick (checked on the measurement of
    /// that tick), at most `max_ticks`.
    pub fn until(&mut self, max_ticks: u64, mut done: impl FnMut(&Walk) -> bool) {
        for _ in 0..max_ticks {
            self.sense();
            if done(self) {
                return;
            }
            self.control();
            self.serve();
        }
        panic!("not reached in {max_ticks} ticks (phase {:?})", self.stack.machine().phase());
    }
}
