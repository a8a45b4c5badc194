//! `pointfoot plot RUN.mcap --out DIR`: the figures of `pointfoot walk
//! --plot` from a run log (a walk's, or a server's in real time).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use pointfoot_plugins::registry::PluginSpec;
use pointfoot_plugins::{HeightSurface, SURFACES};
use pointfoot_server::api::PluginSpecBody;
use pointfoot_server::record::{read, writer};
use pointfoot_server::walk;

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The run log (`--record`); its continuations `RUN.1.mcap`, ... are read after it.
    pub log: PathBuf,
    /// Where the figures go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn build(spec: &serde_json::Value, what: &str) -> Result<Arc<dyn HeightSurface>> {
    let spec: PluginSpecBody = serde_json::from_value(spec.clone())
        .with_context(|| format!("the log's {what} is not a plugin spec"))?;
    let built = SURFACES
        .build(&PluginSpec::with_params(&spec.kind, spec.params))
        .with_context(|| format!("the log's {what}"))?;
    Ok(Arc::from(built))
}

pub fn run(args: PlotArgs) -> Result<()> {
    let mut files = vec![args.log.clone()];
    for index in 1.. {
        let next = writer::file_path(&args.log, index);
        if !next.is_file() {
            break;
        }
        files.push(next);
    }
    let paths: Vec<&std::path::Path> = files.iter().map(PathBuf::as_path).collect();
    let (info, trace, report) = read::read_trace(&paths, |i| build(&i.surface, "surface").ok())?;
    let surface = build(&info.surface, "surface")?;
    let terrain = build(&info.terrain, "terrain")?;
    walk::plot::write(&args.out, &trace, surface.as_ref(), terrain.as_ref())
        .with_context(|| format!("writing the figures into {}", args.out.display()))?;
    let mut topics: Vec<_> = report.messages.iter().collect();
    topics.sort();
    eprintln!(
        "{} ({} file(s){}, {} run of {}): {} steps; messages {}",
        args.log.display(),
        report.files,
        if report.truncated { ", ended early: read to its last complete record" } else { "" },
        info.source,
        info.robot,
        trace.steps.len(),
        topics.iter().map(|(t, n)| format!("{t} {n}")).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}
