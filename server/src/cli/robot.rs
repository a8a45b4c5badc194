//! `pointfoot robot generate`: point-foot bipeds from a few figures, or at
//! random, each written as `<name>.urdf`, `<name>.toml` and a walking
//! scenario `<name>.walk.toml` with its figures in the robot's units
//! (`pointfoot_server::generate`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use pointfoot_server::generate::{ActuatorSpec, BipedSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Args)]
pub struct RobotArgs {
    #[command(subcommand)]
    pub command: RobotCommand,
}

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Write a biped (or `--random N` of them) as URDF + robot TOML + walking scenario.
    Generate(GenerateArgs),
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Drive {
    Sea,
    Geared,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// A biped spec (TOML, the fields of `BipedSpec`; unset fields are Hume's).
    #[arg(long, conflicts_with = "random")]
    pub spec: Option<PathBuf>,
    /// Name of the robot (file names).
    #[arg(long, default_value = "biped")]
    pub name: String,
    /// Total mass, kg.
    #[arg(long)]
    pub mass: Option<f64>,
    /// Thigh + shank, m.
    #[arg(long)]
    pub leg_length: Option<f64>,
    /// Distance between the abduction joints, m.
    #[arg(long)]
    pub hip_width: Option<f64>,
    /// Drives: series elastic or rigid geared.
    #[arg(long, value_enum)]
    pub actuator: Option<Drive>,
    /// Gear ratio of geared drives.
    #[arg(long, default_value_t = 30.0)]
    pub gear_ratio: f64,
    /// Instead: N random bipeds (mass 1-60 kg, legs 0.2-1.0 m; SEA and geared alternate).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub random: Option<u32>,
    /// Seed of `--random`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Steps of the generated walking scenarios.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
}

pub fn run(args: RobotArgs) -> Result<()> {
    let RobotCommand::Generate(a) = args.command;
    let specs = match a.random {
        Some(n) => {
            let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
            (0..n)
                .map(|k| BipedSpec::random(&format!("{}-{k:03}", a.name), &mut rng, k % 2 == 1))
                .collect()
        }
        None => {
            let mut spec = match &a.spec {
                Some(p) => {
                    let text = std::fs::read_to_string(p)
                        .with_context(|| format!("reading {}", p.display()))?;
                    toml::from_str(&text).with_context(|| format!("biped spec {}", p.display()))?
                }
                None => BipedSpec { name: a.name.clone(), ..BipedSpec::default() },
            };
            if let Some(m) = a.mass {
                spec.mass = m;
            }
            if let Some(l) = a.leg_length {
                spec.leg_length = l;
                if a.hip_width.is_none() && a.spec.is_none() {
                    spec.hip_width = 0.311 * l;
                }
            }
            if let Some(w) = a.hip_width {
                spec.hip_width = w;
            }
            match a.actuator {
                Some(Drive::Sea) => spec.actuator = ActuatorSpec::Sea,
                Some(Drive::Geared) => {
                    spec.actuator = ActuatorSpec::Geared { gear_ratio: a.gear_ratio }
                }
                None => {}
            }
            vec![spec]
        }
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    for spec in &specs {
        spec.validate()?;
        if spec.name.is_empty() || spec.name.contains(['/', '\\']) {
            bail!("biped spec field `name`: {:?} must be a file name", spec.name);
        }
        spec.write(&a.out, a.steps)?;
        println!(
            "{}",
            serde_json::json!({
                "name": spec.name, "mass": spec.mass, "leg_length": spec.leg_length,
                "hip_width": spec.hip_width, "actuator": spec.actuator,
                "scenario": a.out.join(format!("{}.walk.toml", spec.name)),
            })
        );
    }
    Ok(())
}
