//! Robot links for the control loop: the simulated bridge in-process.
//! (The Zenoh link to an external bridge lives beside it in `zenoh_link`.)

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use pointfoot_bridge::Bridge;
use pointfoot_bridge::wire::{
    self, CommandMsg, Disturbance, HardwareState, HarnessAction, HarnessCommand, WIRE_VERSION,
};
use pointfoot_control::walking::HarnessRequest;
use pointfoot_control::{GainSchedule, JointCommand, Measurement};
use pointfoot_model::config::Robot;
use serde_json::{Value, json};

use crate::app::{BridgeSink, LinkMonitor};
use crate::rt::{Hardware, HardwareError, Link, Timing};

/// Joint damping commanded in safe mode, N·m·s/rad.
pub const SAFE_DAMPING: f64 = 5.0;

/// Which leg each actuator belongs to (0 right, 1 left), from the kinematic tree.
pub fn actuator_legs(robot: &Robot) -> Vec<usize> {
    let model = &robot.model;
    robot
        .config
        .actuators
        .iter()
        .map(|a| {
            let id = model.joint_id(&a.joint).unwrap_or(0);
            let right = model.frames[robot.foot_frames[0]].parent_joint;
            usize::from(!model.supports[right].contains(&id))
        })
        .collect()
}

/// The bridge's harness move for a state machine request.
pub fn harness_action(request: HarnessRequest) -> HarnessAction {
    match request {
        HarnessRequest::Lower => HarnessAction::Lower,
        HarnessRequest::Freeze => HarnessAction::Freeze,
        HarnessRequest::Release => HarnessAction::Release,
        HarnessRequest::HoldHere => HarnessAction::HoldHere,
        HarnessRequest::Raise => HarnessAction::Raise,
    }
}

/// Copies a hardware sample into the controller's measurement (no allocation).
pub fn fill_measurement(state: &HardwareState, m: &mut Measurement) {
    m.time = state.t;
    m.joint_position.copy_from_slice(&state.joint_position);
    m.joint_velocity.copy_from_slice(&state.joint_velocity);
    m.imu_orientation = state.imu.orientation;
    m.imu_angular_velocity = state.imu.angular_velocity;
    m.imu_linear_acceleration = state.imu.linear_acceleration;
    m.foot_contact = state.contact;
    m.harness_moving = state.harness_moving;
}

/// Writes the controller's command into a preallocated wire command.
/// `state_seq` is the `seq` of the newest hardware sample the command was
/// computed from (0: none yet); the bridge times its round trip with it.
pub fn fill_command(
    cmd: &JointCommand,
    legs: &[usize],
    damp: bool,
    seq: u64,
    state_seq: u64,
    out: &mut CommandMsg,
) {
    out.version = WIRE_VERSION;
    out.seq = seq;
    out.state_seq = state_seq;
    for (k, j) in out.joints.iter_mut().enumerate() {
        let schedule = match cmd.schedule[legs[k]] {
            GainSchedule::Stance => wire::GainSchedule::Stance,
            GainSchedule::Swing => wire::GainSchedule::Swing,
        };
        *j = if damp {
            wire::JointCommand { kd: SAFE_DAMPING, schedule, ..Default::default() }
        } else {
            wire::JointCommand { tau: cmd.torque[k], schedule, ..Default::default() }
        };
    }
}

/// The simulated bridge inside the server process, stepped by the control
/// thread itself: one control period of physics per exchange.
#[derive(Debug)]
pub struct EmbeddedBridge {
    bridge: Bridge,
    legs: Vec<usize>,
    wire: CommandMsg,
    seq: u64,
    /// `seq` of the last sample handed to the loop.
    state_seq: u64,
    timing: Timing,
    damp_next: bool,
    estop: Arc<AtomicBool>,
    estop_applied: bool,
    disturbances: Receiver<Disturbance>,
}

/// Disturbances waiting for the embedded bridge's next step.
const DISTURBANCE_QUEUE: usize = 16;

/// The e-stop and disturbances of an embedded bridge: a flag and a bounded
/// queue the control thread applies before the bridge's next step (a
/// non-blocking, lock-free receive; the loop never waits on the API). A
/// push's message is freed on the control thread, once per push.
#[derive(Debug, Clone)]
pub struct EmbeddedSink {
    estop: Arc<AtomicBool>,
    disturbances: SyncSender<Disturbance>,
}

impl BridgeSink for EmbeddedSink {
    fn estop(&self, engaged: bool) -> Result<(), String> {
        self.estop.store(engaged, Ordering::Release);
        Ok(())
    }
    fn disturb(&self, disturbance: Disturbance) -> Result<(), String> {
        self.disturbances.try_send(disturbance).map_err(|e| match e {
            TrySendError::Full(_) => {
                format!("{DISTURBANCE_QUEUE} disturbances are waiting for the robot; try again")
            }
            TrySendError::Disconnected(_) => "the control loop has stopped".into(),
        })
    }
}

/// An in-process bridge is alive as long as the server is.
#[derive(Debug)]
pub struct EmbeddedMonitor(pub Timing);

impl LinkMonitor for EmbeddedMonitor {
    fn alive(&self) -> bool {
        true
    }
    fn describe(&self) -> Value {
        json!({"kind": "embedded", "timing": self.0})
    }
}

impl EmbeddedBridge {
    pub fn new(bridge: Bridge, robot: &Robot, timing: Timing) -> (Self, EmbeddedSink) {
        let n = bridge.actuators();
        let estop = Arc::new(AtomicBool::new(false));
        let (tx, disturbances) = sync_channel(DISTURBANCE_QUEUE);
        let hw = EmbeddedBridge {
            bridge,
            legs: actuator_legs(robot),
            wire: CommandMsg {
                version: WIRE_VERSION,
                seq: 0,
                state_seq: 0,
                joints: vec![wire::JointCommand::default(); n],
            },
            seq: 0,
            state_seq: 0,
            timing,
            damp_next: false,
            estop: estop.clone(),
            estop_applied: false,
            disturbances,
        };
        (hw, EmbeddedSink { estop, disturbances: tx })
    }

    pub fn bridge(&self) -> &Bridge {
        &self.bridge
    }

    pub fn bridge_mut(&mut self) -> &mut Bridge {
        &mut self.bridge
    }
}

impl Hardware for EmbeddedBridge {
    fn actuators(&self) -> usize {
        self.bridge.actuators()
    }

    fn timing(&self) -> Timing {
        self.timing
    }

    fn exchange(
        &mut self,
        command: &JointCommand,
        m: &mut Measurement,
    ) -> Result<Link, HardwareError> {
        let estop = self.estop.load(Ordering::Acquire);
        if estop != self.estop_applied {
            self.bridge.set_estop(estop);
            self.estop_applied = estop;
        }
        // Validated by the API; a disturbance the bridge still refuses is dropped.
        while let Ok(d) = self.disturbances.try_recv() {
            let _ = self.bridge.disturb(&d);
        }
        self.seq += 1;
        fill_command(command, &self.legs, self.damp_next, self.seq, self.state_seq, &mut self.wire);
        self.damp_next = false;
        self.bridge.submit(&self.wire).map_err(|e| HardwareError::Down(e.to_string()))?;
        match self.bridge.advance() {
            Some(state) => {
                self.state_seq = state.seq;
                fill_measurement(state, m);
                Ok(Link::Fresh)
            }
            None => Ok(Link::Stale { age: self.bridge.period() }),
        }
    }

    fn damp(&mut self) {
        self.damp_next = true;
    }

    fn harness(&mut self, request: HarnessRequest) {
        self.bridge.harness(HarnessCommand::Action(harness_action(request)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pointfoot_bridge::BridgeConfig;

    /// A disturbance sent through the sink reaches the bridge before its
    /// next step: the robot then moves exactly as a twin disturbed in
    /// place, and differs from an undisturbed one.
    #[test]
    fn a_push_through_the_sink_is_applied_at_the_next_step() {
        let robot = crate::config::ServeConfig::default().load_robot().unwrap();
        let cfg = BridgeConfig::default();
        let make = || {
            let bridge = Bridge::new(robot.clone(), &cfg).unwrap();
            EmbeddedBridge::new(bridge, &robot, Timing::Lockstep)
        };
        let (mut sent, sink) = make();
        let (mut direct, _) = make();
        let (mut quiet, _) = make();
        let push = Disturbance::Push {
            link: "torso".into(),
            point: [0.0; 3],
            force: [40.0, -30.0, 0.0],
            duration: 0.05,
        };
        let n = robot.config.actuators.len();
        let (cmd, mut m) = (JointCommand::zeros(n), Measurement::zeros(n));
        for k in 0..100 {
            if k == 20 {
                sink.disturb(push.clone()).unwrap();
                direct.bridge_mut().disturb(&push).unwrap();
            }
            for hw in [&mut sent, &mut direct, &mut quiet] {
                hw.exchange(&cmd, &mut m).unwrap();
            }
        }
        let v = |hw: &mut EmbeddedBridge| hw.bridge_mut().ground_truth().com_velocity;
        assert_eq!(v(&mut sent), v(&mut direct));
        assert_ne!(v(&mut sent), v(&mut quiet));
    }
}
