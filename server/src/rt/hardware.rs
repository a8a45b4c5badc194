//! What the control loop needs from a robot, whatever carries it (an
//! in-process simulated bridge, a Zenoh link to a bridge, a real driver).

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
}
