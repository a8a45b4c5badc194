//! `pointfoot fleet` (`pointfoot_server::walk::fleet`): a fleet's runs are
//! the walks `pointfoot walk` makes alone, bit for bit, however many robots
//! a thread ticks in turn.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use pointfoot_server::walk::{self, Scenario, fleet::Fleet};

/// A fresh directory under the system's temporary one.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pointfoot-fleet-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The summary without its wall-clock figures (tick and planner times).
fn deterministic(s: &walk::Summary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    let m = v.as_object_mut().unwrap();
    m.remove("tick_compute_us");
    m.remove("planner_time_us");
    v
}

#[test]
fn a_fleet_run_is_the_walk_it_names() {
    let dir = scratch("run");
    let scenario = "steps = 12\nseed = 1\n[goal]\npoint = [0.0, 0.0]\n[random_pushes]\ncount = 1\nfirst_step = 6\nimpulse = [3.0, 3.0]\n";
    std::fs::write(dir.join("base.toml"), scenario).unwrap();
    let fleet = "scenario = \"base.toml\"\nseeds = [1, 2]\n[grid]\ngait.t_reversal = [[0.24, 0.25], [0.23, 0.24]]\n";
    let path = dir.join("fleet.toml");
    std::fs::write(&path, fleet).unwrap();
    let f = Fleet::from_file(&path).unwrap();
    let runs = f.runs().unwrap();
    assert_eq!(runs.len(), 4);
    let stop = AtomicBool::new(false);
    let mut seen = 0;
    // One thread ticking all four in turn.
    let (outcomes, report) = f.run(runs.clone(), 1, 4, &stop, |_| seen += 1);
    assert_eq!((seen, report.runs, report.failed), (4, 4, 0));
    assert!(report.robot_s > 4.0 * 4.0, "{report:?}");
    for (o, run) in outcomes.iter().zip(&runs) {
        let s = o.summary.as_ref().unwrap();
        assert_eq!(s.steps, 12, "{}", run.label());
        assert_eq!(s.pushes.len(), 1, "the drawn push was applied: {}", run.label());
        // The same run alone, as its command line says.
        let sets: Vec<(String, toml::Value)> = run.params.clone();
        let (sc, base) = Scenario::from_file_with(&dir.join("base.toml"), &sets).unwrap();
        let mut sc = sc;
        sc.seed = run.seed;
        let alone = walk::run(&sc.resolve(&base).unwrap()).unwrap();
        assert_eq!(deterministic(s), deterministic(&alone.summary), "{}", run.label());
        assert!(o.reproduce.contains(&format!("--seed {}", run.seed)), "{}", o.reproduce);
    }
    // The two seeds differ, and so do the two t′ (their pushes are the same per seed).
    let [a, b, c, _] = [0, 1, 2, 3].map(|k| deterministic(outcomes[k].summary.as_ref().unwrap()));
    assert_ne!(a, b);
    assert_ne!(a, c);
    let table = walk::fleet::table(&outcomes);
    assert_eq!(table.lines().count(), 4, "{table}");
    assert!(table.contains("gait.t_reversal=[0.23, 0.24] | 2 |"), "{table}");
}

#[test]
fn a_bad_fleet_fails_before_any_run_and_names_the_key() {
    let dir = scratch("bad");
    std::fs::write(dir.join("base.toml"), "steps = 5\n").unwrap();
    let path = dir.join("fleet.toml");
    std::fs::write(&path, "scenario = \"base.toml\"\n[grid]\ngait.lift = [0.15, -1.0]\n").unwrap();
    let e = format!("{:#}", Fleet::from_file(&path).unwrap_err());
    assert!(e.contains("fleet run 1") && e.contains("gait.lift=-1.0") && e.contains("lift"), "{e}");
    std::fs::write(&path, "scenario = \"base.toml\"\n[set]\nstepz = 3\n").unwrap();
    let e = format!("{:#}", Fleet::from_file(&path).unwrap_err());
    assert!(e.contains("stepz"), "{e}");
    assert!(Path::new(&path).exists());
}

/// Every fleet shipped in docs/fleet/ and bench/fleet/ loads, each of its
/// runs' scenarios resolved.
#[test]
fn every_shipped_fleet_loads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut n = 0;
    for dir in ["docs/fleet", "bench/fleet"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let f =
                    Fleet::from_file(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                assert!(!f.runs().unwrap().is_empty());
                n += 1;
            }
        }
    }
    assert!(n >= 2, "{n} fleets");
}
