//! One module per subcommand; each owns its clap arguments and its `run`.

pub mod bridge;
pub mod dynamics;
pub mod pipwalk;
pub mod plan;
pub mod robot;
pub mod serve;
pub mod simulate;
pub mod walk;
