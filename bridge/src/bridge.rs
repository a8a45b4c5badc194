//! The simulated hardware as the server sees it: one control period per
//! [`Bridge::advance`], commands with latency, a watchdog and an e-stop,
//! sensor samples with delay and drops. Networking lives elsewhere
//! (`pointfoot-bridge-node`); this type is what the server embeds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use pointfoot_model::config::Robot;

use crate::config::{BridgeConfig, HarnessMode};
use crate::error::BridgeError;
use crate::sea::JointTarget;
use crate::sensors::Sensors;
use crate::sim::Simulator;
use crate::wire::{
    ActuatorMode, CommandMsg, Disturbance, FootTruth, GroundTruth, HardwareState, HarnessCommand,
    WIRE_VERSION,
};

/// Longest sensor delay or command latency, control periods.
pub const MAX_DELAY: usize = 64;

#[derive(Debug, Clone)]
struct PendingCommand {
    due: u64,
    seq: u64,
    targets: Vec<JointTarget>,
    used: bool,
}

/// The simulated robot behind a hardware-like interface.
#[derive(Debug)]
pub struct Bridge {
    sim: Simulator,
    sensors: Sensors,
    steps_per_period: usize,
    period: f64,
    watchdog_periods: u64,
    pending: Vec<PendingCommand>,
    active_seq: u64,
    last_command_period: Option<u64>,
    /// `seq` of the newest accepted command and the period it came in.
    newest_command: Option<(u64, u64)>,
    estop: bool,
    mode: ActuatorMode,
    history: Vec<HardwareState>,
    period_count: u64,
    sensor_delay: usize,
    command_latency: usize,
    drop_probability: f64,
    drop_rng: ChaCha8Rng,
    truth: GroundTruth,
    initial_q: Vec<f64>,
}

impl Bridge {
    /// Loads the robot named by `cfg.robot` and builds the bridge.
    pub fn from_config(cfg: &BridgeConfig) -> Result<Bridge, BridgeError> {
        let robot = Robot::load(&cfg.robot)?;
        Bridge::new(robot, cfg)
    }

    pub fn new(robot: Robot, cfg: &BridgeConfig) -> Result<Bridge, BridgeError> {
        let sim = Simulator::new(robot, cfg)?;
        let na = sim.drives().len();
        let steps_per_period = (cfg.timing.control_period / cfg.physics.dt).round() as usize;
        let period = cfg.timing.control_period;
        let watchdog_periods = ((cfg.watchdog.timeout / period) - 1e-9).ceil().max(0.0) as u64;
        let initial_q = sim.q().to_vec();
        let pending = (0..=MAX_DELAY)
            .map(|_| PendingCommand {
                due: 0,
                seq: 0,
                targets: vec![JointTarget::default(); na],
                used: false,
            })
            .collect();
        let truth = GroundTruth {
            version: WIRE_VERSION,
            q: vec![0.0; sim.model().nq],
            v: vec![0.0; sim.model().nv],
            ..GroundTruth::default()
        };
        let mut bridge = Bridge {
            sensors: Sensors::new(&cfg.sensors),
            steps_per_period,
            period,
            watchdog_periods,
            pending,
            active_seq: 0,
            last_command_period: None,
            newest_command: None,
            estop: false,
            mode: ActuatorMode::DampingWatchdog,
            history: (0..=MAX_DELAY).map(|_| Sensors::empty_state(na)).collect(),
            period_count: 0,
            sensor_delay: cfg.faults.sensor_delay,
            command_latency: cfg.faults.command_latency,
            drop_probability: cfg.faults.drop_probability,
            drop_rng: ChaCha8Rng::seed_from_u64(cfg.sensors.seed ^ 0x9e37_79b9_7f4a_7c15),
            truth,
            initial_q,
            sim,
        };
        bridge.sample();
        Ok(bridge)
    }

    /// Number of actuators.
    pub fn actuators(&self) -> usize {
        self.sim.drives().len()
    }

    /// Queues a command; it takes effect at the start of the period
    /// `command_latency` periods from now. Refuses a malformed command
    /// (wrong version, length, non-finite values) without changing anything.
    pub fn submit(&mut self, cmd: &CommandMsg) -> Result<(), BridgeError> {
        cmd.validate(self.actuators())?;
        // Sequence numbers rise within a stream of commands. A stream ends when
        // the watchdog would fire: a restarted controller may start again at 1.
        if let Some((newest, at)) = self.newest_command
            && cmd.seq <= newest
            && self.period_count.saturating_sub(at) <= self.watchdog_periods
        {
            return Err(BridgeError::StaleCommand { seq: cmd.seq, newest });
        }
        self.newest_command = Some((cmd.seq, self.period_count));
        let due = self.period_count + self.command_latency as u64;
        // Reuse the slot with the same due period, else a free one, else the oldest.
        let idx = self
            .pending
            .iter()
            .position(|p| p.used && p.due == due)
            .or_else(|| self.pending.iter().position(|p| !p.used))
            .unwrap_or_else(|| {
                (0..self.pending.len()).min_by_key(|&i| self.pending[i].due).unwrap_or(0)
            });
        let slot = &mut self.pending[idx];
        slot.due = due;
        slot.seq = cmd.seq;
        slot.used = true;
        for (t, j) in slot.targets.iter_mut().zip(&cmd.joints) {
            *t = JointTarget {
                tau: j.tau,
                q: j.q,
                qd: j.qd,
                kp: j.kp,
                kd: j.kd,
                schedule: j.schedule,
            };
        }
        Ok(())
    }

    /// Engages (damping at once, latched) or releases the e-stop.
    pub fn set_estop(&mut self, engaged: bool) {
        self.estop = engaged;
        if engaged {
            self.mode = ActuatorMode::DampingEstop;
            self.sim.set_damping(true);
        }
    }

    pub fn set_harness(&mut self, mode: HarnessMode) {
        self.sim.set_harness(mode);
    }

    /// A harness mode switch or move.
    pub fn harness(&mut self, command: HarnessCommand) {
        match command {
            HarnessCommand::Mode(m) => self.sim.set_harness(m),
            HarnessCommand::Action(a) => self.sim.harness_action(a),
        }
    }

    /// Applies a run-time disturbance or fault.
    pub fn disturb(&mut self, d: &Disturbance) -> Result<(), BridgeError> {
        match d {
            Disturbance::Push { link, point, force, duration } => {
                self.sim.push(link, *point, *force, *duration)?
            }
            Disturbance::SensorDelay { periods } | Disturbance::CommandLatency { periods }
                if *periods > MAX_DELAY =>
            {
                return Err(BridgeError::message(
                    "periods",
                    format!("{periods} exceeds {MAX_DELAY}"),
                ));
            }
            Disturbance::SensorDelay { periods } => self.sensor_delay = *periods,
            Disturbance::CommandLatency { periods } => self.command_latency = *periods,
            Disturbance::DropProbability { probability } => {
                if !(0.0..1.0).contains(probability) {
                    return Err(BridgeError::message(
                        "probability",
                        format!("{probability} must be in [0, 1)"),
                    ));
                }
                self.drop_probability = *probability;
            }
            Disturbance::LinkFaults(_) => {
                return Err(BridgeError::message(
                    "disturbance.kind",
                    "link_faults act on a bridge node's Zenoh link; this bridge has none",
                ));
            }
            Disturbance::FrictionScale { scale } => {
                if !(scale.is_finite() && *scale >= 0.0) {
                    return Err(BridgeError::message(
                        "scale",
                        format!("{scale} must be finite and ≥ 0"),
                    ));
                }
                self.sim.terrain_mut().set_friction_scale(*scale);
            }
        }
        Ok(())
    }

    /// Advances one control period. Returns the sample the controller would
    /// receive now (delayed by the sensor delay), or `None` if it was dropped.
    pub fn advance(&mut self) -> Option<&HardwareState> {
        let now = self.period_count;
        let mut latest: Option<usize> = None;
        for (i, p) in self.pending.iter().enumerate() {
            if p.used && p.due <= now && latest.is_none_or(|l| p.due >= self.pending[l].due) {
                latest = Some(i);
            }
        }
        if let Some(i) = latest {
            let due = self.pending[i].due;
            self.sim.set_targets(&self.pending[i].targets);
            self.active_seq = self.pending[i].seq;
            self.last_command_period = Some(now);
            for p in self.pending.iter_mut() {
                if p.used && p.due <= due {
                    p.used = false;
                }
            }
        }
        let fresh = self.last_command_period.is_some_and(|l| now - l <= self.watchdog_periods);
        self.mode = if self.estop {
            ActuatorMode::DampingEstop
        } else if fresh {
            ActuatorMode::Active
        } else {
            ActuatorMode::DampingWatchdog
        };
        self.sim.set_damping(self.mode != ActuatorMode::Active);
        for _ in 0..self.steps_per_period {
            self.sim.step();
        }
        self.period_count += 1;
        self.sample();
        if self.drop_probability > 0.0 && self.drop_rng.random::<f64>() < self.drop_probability {
            return None;
        }
        let delay = self.sensor_delay.min(self.period_count as usize);
        let idx = (self.period_count as usize + self.history.len() - delay) % self.history.len();
        Some(&self.history[idx])
    }

    fn sample(&mut self) {
        let idx = self.period_count as usize % self.history.len();
        let out = &mut self.history[idx];
        self.sensors.sample(&self.sim, out);
        out.seq = self.period_count;
        out.t = self.sim.time();
        out.mode = self.mode;
        out.command_seq = self.active_seq;
    }

    /// The newest sample, without delay or drops.
    pub fn latest_state(&self) -> &HardwareState {
        &self.history[self.period_count as usize % self.history.len()]
    }

    /// Ground truth now (filled in place; no allocation).
    pub fn ground_truth(&mut self) -> &GroundTruth {
        let (com, vcom) = self.sim.com();
        let t = &mut self.truth;
        t.seq = self.period_count;
        t.t = self.sim.time();
        t.q.copy_from_slice(self.sim.q());
        t.v.copy_from_slice(self.sim.v());
        t.com = com.into();
        t.com_velocity = vcom.into();
        let feet = self.sim.feet();
        t.feet = [feet[0].truth, feet[1].truth];
        t.harness_force = self.sim.harness_force().into();
        t.fallen = self.sim.fallen();
        &self.truth
    }

    pub fn mode(&self) -> ActuatorMode {
        self.mode
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    pub fn simulator_mut(&mut self) -> &mut Simulator {
        &mut self.sim
    }

    /// Back to the configured initial state; commands, e-stop and faults stay as set.
    pub fn reset(&mut self) -> Result<(), BridgeError> {
        let v = vec![0.0; self.sim.model().nv];
        let q = self.initial_q.clone();
        self.sim.reset(&q, &v)?;
        self.last_command_period = None;
        self.newest_command = None;
        self.period_count = 0;
        for p in self.pending.iter_mut() {
            p.used = false;
        }
        self.sample();
        Ok(())
    }

    /// Feet truth shortcut `[right, left]`.
    pub fn feet_truth(&self) -> [FootTruth; 2] {
        let f = self.sim.feet();
        [f[0].truth, f[1].truth]
    }
}
