//! `pointfoot dynamics` (filled in by the model work).
use clap::Args;

#[derive(Debug, Args)]
pub struct DynamicsArgs {}

pub fn run(_args: DynamicsArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
