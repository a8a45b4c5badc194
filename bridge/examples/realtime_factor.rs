//! Real-time factor of the physics and actuators alone (no networking):
//! Hume with 6 SEAs at 10 kHz, standing on flat ground (two point contacts),
//! joints held by the embedded loop, one thread. Prints one JSON line.
//!
//! `cargo run --release -p pointfoot-bridge --example realtime_factor -- [SECONDS]`

// Scenarios start from the defaults and change the few keys they are about.
#![allow(clippy::field_reassign_with_default)]

use std::time::Instant;

use pointfoot_bridge::Bridge;
use pointfoot_bridge::config::{BridgeConfig, HarnessMode};
use pointfoot_bridge::wire::{CommandMsg, JointCommand};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(10.0);
    let mut cfg = BridgeConfig::default();
    cfg.robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.toml").into();
    // The rope keeps the robot in the scene (it catches it if it leans over), the
    // feet stay on the ground: contacts, springs and loop all active.
    cfg.harness.mode = HarnessMode::Rope;
    cfg.initial.base_position = [0.0, 0.0, 0.82];
    let mut bridge = Bridge::from_config(&cfg)?;
    let nominal = [0.0, -0.436, 0.96, 0.0, -0.436, 0.96];
    let mut cmd = CommandMsg {
        version: 1,
        seq: 1,
        state_seq: 0,
        joints: nominal
            .iter()
            .map(|&q| JointCommand { q, kp: 300.0, kd: 8.0, ..JointCommand::default() })
            .collect(),
    };
    let periods = (seconds / bridge.period()).round() as u64;
    let steps = periods * (bridge.period() / cfg.physics.dt).round() as u64;
    let start = Instant::now();
    for seq in 1..=periods {
        cmd.seq = seq;
        bridge.submit(&cmd)?;
        std::hint::black_box(bridge.advance());
    }
    let wall = start.elapsed().as_secs_f64();
    let truth = bridge.ground_truth();
    let contacts = truth.feet.iter().filter(|f| f.in_contact).count();
    println!(
        "{}",
        serde_json::json!({
            "simulated_s": seconds,
            "steps": steps,
            "wall_s": wall,
            "us_per_step": wall / steps as f64 * 1e6,
            "realtime_factor": seconds / wall,
            "feet_in_contact_at_end": contacts,
        })
    );
    Ok(())
}
