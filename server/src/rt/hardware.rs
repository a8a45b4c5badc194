//! What the control loop needs from a robot, whatever carries it (an
//! in-process simulated bridge, a Zenoh link to a bridge, a real driver).

use pointfoot_control::walking::HarnessRequest;
use pointfoot_control::{JointCommand, Measurement};

/// How the link paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// Every exchange advances the robot exactly one period: the loop runs as
    /// fast as the robot answers (tests, scenarios).
    Lockstep,
    /// The robot runs on its own clock: the loop paces itself to the wall clock.
    RealTime,
}

/// The link's view of the last exchange.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Link {
    /// A new sample arrived since the last exchange.
    Fresh,
    /// No new sample; the newest is this old, s (wall clock).
    Stale { age: f64 },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HardwareError {
    #[error("the robot link is down: {0}")]
    Down(String),
}

/// One robot behind the loop. `exchange` runs on the real-time thread: it
/// must not allocate in steady state and must bound its blocking (lockstep
/// links block for at most their timeout).
pub trait Hardware: Send {
    /// Number of actuators, in the robot config's order.
    fn actuators(&self) -> usize;

    fn timing(&self) -> Timing;

    /// Sends this tick's command and fills `measurement` with the newest sample.
    fn exchange(
        &mut self,
        command: &JointCommand,
        measurement: &mut Measurement,
    ) -> Result<Link, HardwareError>;

    /// Tells the robot to hold every joint in damping (safe mode).
    fn damp(&mut self);

    /// Asks the harness of a simulated robot to move (start-up, catching).
    /// Called on the real-time thread: it must not block or allocate. A real
    /// robot's driver has no harness to drive and ignores it (the default).
    fn harness(&mut self, _request: HarnessRequest) {}

    /// Sends `command` now, as soon as the tick has computed it, rather than
    /// with the next `exchange` (which then does not send it again). A link to
    /// a robot on its own clock saves a period of sensor→command latency this
    /// way. Default: nothing; the command goes with the next exchange.
    fn send_now(&mut self, _command: &JointCommand) {}

    /// Real-time timing: blocks until the next tick should start and returns
    /// the instant the tick is due at. Default: the loop's own clock (sleep
    /// until `next`). A link whose robot keeps the clock returns when a new
    /// sample arrives (its arrival time), so the tick follows the robot's
    /// clock instead of a free-running one.
    fn wait_for_tick(
        &mut self,
        next: std::time::Instant,
        _period: std::time::Duration,
    ) -> std::time::Instant {
        let now = std::time::Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        next
    }
}
