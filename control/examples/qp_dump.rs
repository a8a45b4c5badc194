//! Dumps the `wbic` controller's QPs from a walk, one JSON object per line,
//! with the time Clarabel takes on each in Rust: the input of
//! `bench/qp/compare.py`.
//!
//! `cargo run --release -p pointfoot-control --example qp_dump -- OUT.jsonl [COUNT] [STEPS] [FRICTION]`
//!
//! (`FRICTION`: the coefficient the QP is told, default 0.5; a low one makes
//! the pyramid bind on many of the QPs.)
//!
//! Hume walks in place on the simulated robot (lockstep, SEAs, noise) with
//! `wbic` in the slot. A second `wbic`, fed the same estimate and reference
//! every tick, holds the same QP; about `COUNT` of them, spread over the
//! walk, are written with the median of 20 re-solves of each in Rust, ns,
//! by Clarabel (`rust_ns`, data update included) and by the dense active
//! set (`rust_active_set_ns`).

use std::io::Write;
use std::time::Instant;

use pointfoot_control::walking::GaitParams;
use pointfoot_control::wbic::qp::QpSolver;
use pointfoot_control::wbic::{QpParams, Wbic};
use pointfoot_control::wbosc::WboscParams;
use pointfoot_control::{Drive, JointCommand, WholeBodyController};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).ok_or("usage: qp_dump OUT.jsonl [COUNT] [STEPS] [FRICTION]")?;
    let count: u64 = args.get(2).map_or(Ok(2000), |s| s.parse())?;
    let steps: u64 = args.get(3).map_or(Ok(40), |s| s.parse())?;
    let friction: f64 = args.get(4).map_or(Ok(QpParams::default().friction), |s| s.parse())?;
    let params = QpParams { friction, ..QpParams::default() };
    let mut walk = common::Walk::with(
        GaitParams::default(),
        Box::new(Wbic::new(WboscParams::default(), params.clone())),
    );
    let mut shadow = Wbic::new(WboscParams::default(), params);
    shadow.configure(&common::hume())?;
    let mut cmd = JointCommand::zeros(6);
    // About 440 whole-body ticks per step: spread the dump over the walk.
    let every = (steps * 440 / count).max(1);
    let mut file = std::io::BufWriter::new(std::fs::File::create(out)?);
    let (mut tick, mut written, mut active) = (0u64, 0u64, false);
    while walk.stack.machine().steps() < steps && tick < 400_000 {
        walk.sense();
        walk.control();
        walk.serve();
        tick += 1;
        let r = *walk.stack.reference();
        if !matches!(r.drive, Drive::WholeBody) {
            active = false;
            continue;
        }
        if !active {
            shadow.activate(walk.stack.estimate());
            active = true;
        }
        shadow.update(walk.stack.estimate(), &r, &mut cmd)?;
        if tick % every != 0 || written >= count {
            continue;
        }
        let phase = format!("{:?}", walk.stack.machine().phase());
        let qp = shadow.qp().ok_or("not configured")?;
        let mut line = qp.problem_json();
        for (solver, key) in
            [(QpSolver::Clarabel, "rust_ns"), (QpSolver::ActiveSet, "rust_active_set_ns")]
        {
            let mut times = Vec::with_capacity(20);
            for _ in 0..20 {
                let t0 = Instant::now();
                let x = qp.resolve(solver);
                times.push(t0.elapsed().as_nanos() as u64);
                if x.is_none() {
                    break;
                }
            }
            times.sort_unstable();
            line[key] = times[times.len() / 2].into();
        }
        line["phase"] = phase.into();
        writeln!(file, "{line}")?;
        written += 1;
    }
    file.flush()?;
    eprintln!("{written} QPs from {tick} ticks ({} steps) to {out}", walk.stack.machine().steps());
    Ok(())
}
