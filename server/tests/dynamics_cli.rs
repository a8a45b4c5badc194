//! `pointfoot dynamics` as a user runs it: good states give one JSON line
//! each with every documented key; bad input gives a clear error and a
//! non-zero exit.

use std::io::Write;
use std::process::{Command, Output, Stdio};

const HUME: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/robots/hume/hume.urdf");

fn run(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pointfoot"))
        .arg("dynamics")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The tool may exit before reading its input (e.g. on a bad flag).
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    child.wait_with_output().unwrap()
}

fn state(nq: usize, nv: usize) -> (Vec<f64>, Vec<f64>) {
    let mut q = vec![0.0; nq];
    q[2] = 1.0;
    q[6] = 1.0;
    (q, vec![0.1; nv])
}

#[test]
fn describe_gives_pinocchio_order_and_sizes() {
    let out = run(&["--urdf", HUME, "--describe"], "");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(d["nq"], 13);
    assert_eq!(d["nv"], 12);
    let names: Vec<&str> =
        d["joint_names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["root_joint", "l_abduction", "l_hip", "l_knee", "r_abduction", "r_hip", "r_knee"]
    );
    assert!((d["total_mass"].as_f64().unwrap() - 23.3612).abs() < 1e-9);
}

#[test]
fn one_line_per_state_with_every_key() {
    let (q, v) = state(13, 12);
    let states =
        serde_json::json!([{"q": q, "v": v, "a": v, "tau": v}, {"q": q, "v": v}]).to_string();
    let out = run(&["--urdf", HUME, "--frames", "r_foot,l_foot,torso", "--states", "-"], &states);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for key in [
        "mass_matrix",
        "nonlinear_effects",
        "gravity",
        "rnea",
        "aba",
        "com",
        "com_jacobian",
        "frames",
    ] {
        assert!(lines[0].get(key).is_some(), "missing {key}");
    }
    assert!(lines[1].get("rnea").is_none() && lines[1].get("aba").is_none());
    assert_eq!(lines[0]["mass_matrix"].as_array().unwrap().len(), 12);
    assert_eq!(lines[0]["com_jacobian"].as_array().unwrap().len(), 3);
    let foot = &lines[0]["frames"]["r_foot"];
    assert_eq!(foot["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(foot["jacobian"][0].as_array().unwrap().len(), 12);
    assert_eq!(foot["rotation"].as_array().unwrap().len(), 3);
}

fn fails_with(args: &[&str], stdin: &str, needle: &str) {
    let out = run(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure for {args:?}");
    assert!(err.contains(needle), "stderr {err:?} lacks {needle:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_input_is_a_clear_error() {
    let (q, v) = state(13, 12);
    let good = |extra: serde_json::Value| {
        let mut s = serde_json::json!({"q": q, "v": v});
        s.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
        serde_json::json!([s]).to_string()
    };
    let args = ["--urdf", HUME, "--states", "-"];
    fails_with(
        &args,
        &good(serde_json::json!({"v": vec![0.0; 11]})),
        "state 0: v: expected 12 entries, got 11",
    );
    fails_with(
        &args,
        &good(serde_json::json!({"a": vec![0.0; 3]})),
        "a: expected 12 entries, got 3",
    );
    fails_with(&args, &good(serde_json::json!({"q": vec![0.0; 13]})), "quaternion");
    fails_with(&args, "[{\"q\": [1e999], \"v\": []}]", "number out of range");
    fails_with(&args, &good(serde_json::json!({"typo": 1})), "unknown field `typo`");
    fails_with(&args, "{", "not a JSON list of states");
    fails_with(
        &["--urdf", HUME, "--frames", "r_toe", "--states", "-"],
        &good(serde_json::json!({})),
        "unknown frame \"r_toe\"",
    );
    fails_with(
        &["--urdf", "/nonexistent.urdf", "--describe"],
        "",
        "/nonexistent.urdf: cannot read",
    );
}
