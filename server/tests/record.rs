//! Run logs (`--record`): a walk read back from its MCAP file is the walk
//! (its step records and plot samples equal the live trace, exactly: JSON
//! round-trips every f64), with one message per tick on the per-tick
//! channels and one per touchdown on `/footsteps`; rotation splits a run
//! into files that read back as the same run; a file cut short (a killed
//! writer) reads up to its last complete record.

use std::path::{Path, PathBuf};

use pointfoot_server::record::{RecordOptions, Recorder, RunInfo, read, writer};
use pointfoot_server::walk::{self, Scenario};

fn scenario(text: &str) -> walk::Resolved {
    let s: Scenario = toml::from_str(text).unwrap();
    s.resolve(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn info(r: &walk::Resolved) -> RunInfo {
    RunInfo {
        source: "walk".into(),
        robot: r.robot.config.name.clone(),
        joints: r.robot.config.actuators.iter().map(|a| a.joint.clone()).collect(),
        surface: serde_json::to_value(&r.surface_spec).unwrap(),
        terrain: serde_json::to_value(&r.terrain_spec).unwrap(),
        t_reversal: r.gait.t_reversal,
        config: serde_json::Value::Null,
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pointfoot-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Walks `steps` recording into `path` (files of at most `max_bytes`).
fn recorded_walk(
    r: &walk::Resolved,
    path: &Path,
    max_bytes: u64,
) -> (walk::WalkResult, pointfoot_server::record::RecordView) {
    let options = RecordOptions { max_bytes, ..RecordOptions::new(path.to_path_buf()) };
    let (recorder, mut tx) = Recorder::start(options, &r.robot, info(r), true).unwrap();
    let result = walk::run_with(r, walk::Hooks { record: Some(&mut tx), progress: None }).unwrap();
    (result, recorder.finish().unwrap())
}

fn files_of(base: &Path) -> Vec<PathBuf> {
    (0..).map(|i| writer::file_path(base, i)).take_while(|p| p.is_file()).collect()
}

fn read_back(files: &[PathBuf]) -> (walk::Trace, read::ReadReport) {
    let paths: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    let (info, trace, report) = read::read_trace(&paths, |_| None).unwrap();
    assert_eq!(info.source, "walk");
    (trace, report)
}

fn same_steps(a: &[walk::StepRecord], b: &[walk::StepRecord]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        // Serialized, so every field (Options, arrays, f64 bit for bit) is compared.
        assert_eq!(serde_json::to_string(x).unwrap(), serde_json::to_string(y).unwrap());
    }
}

#[test]
fn a_recorded_walk_reads_back_as_the_walk() {
    let r = scenario("steps = 12\nseed = 4\n[goal]\npoint = [0.1, 0.0]\n");
    let dir = temp_dir("walk");
    let path = dir.join("walk.mcap");
    let (live, view) = recorded_walk(&r, &path, 1 << 30);
    assert!(!live.summary.fell);
    assert_eq!(view.dropped, 0, "a lockstep recording waits for room");
    assert_eq!(view.files, 1);
    let (trace, report) = read_back(&files_of(&path));
    assert!(!report.truncated);
    let ticks = view.frames;
    for topic in ["/hardware/state", "/estimate", "/command", "/truth"] {
        assert_eq!(report.messages[topic], ticks, "{topic}");
    }
    assert_eq!(report.messages["/tf"], ticks / writer::SCENE_EVERY);
    assert_eq!(report.messages["/scene"], ticks / writer::SCENE_EVERY);
    assert_eq!(report.messages["/footsteps"], live.summary.steps);
    assert_eq!(report.messages["/plans"] as usize, live.trace.steps.len());
    same_steps(&trace.steps, &live.trace.steps);
    assert_eq!(trace.path, live.trace.path);
    assert_eq!(trace.recent.len(), live.trace.recent.len());
    for (a, b) in trace.recent.iter().zip(&live.trace.recent) {
        assert_eq!((a.t, a.phase, a.com, a.com_velocity), (b.t, b.phase, b.com, b.com_velocity));
        assert_eq!((a.torque, a.spring_torque), (b.torque, b.spring_torque));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rotated_and_truncated_logs_read_back() {
    let r = scenario("steps = 6\nseed = 2\n");
    let dir = temp_dir("rotate");
    let whole = dir.join("whole.mcap");
    let (live, _) = recorded_walk(&r, &whole, 1 << 30);
    // Files of about 300 kB: the walk spreads over several.
    let split = dir.join("split.mcap");
    let (again, view) = recorded_walk(&r, &split, 300_000);
    same_steps(&again.trace.steps, &live.trace.steps);
    let files = files_of(&split);
    assert!(files.len() >= 3, "{} files", files.len());
    assert_eq!(view.files as usize, files.len());
    let (trace, report) = read_back(&files);
    same_steps(&trace.steps, &live.trace.steps);
    assert_eq!(report.messages["/estimate"], view.frames);
    // A writer killed mid-file: the bytes up to some point, no summary, no footer.
    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (trace, report) = read_back(&[cut]);
    assert!(report.truncated);
    let n = report.messages["/estimate"];
    assert!(n > 0 && n < view.frames, "{n} of {}", view.frames);
    assert!(trace.steps.len() <= live.trace.steps.len());
    // What was read is the run's beginning.
    same_steps(
        &trace.steps[..trace.steps.len().saturating_sub(1)],
        &live.trace.steps[..trace.steps.len().saturating_sub(1)],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
