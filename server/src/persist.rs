//! What a server keeps across restarts: the active plugins with their
//! parameters, the gait parameters and the goal, in one JSON file written
//! atomically (a temporary file in the same directory, fsync, rename, fsync
//! of the directory), so that a crash at any point leaves either the old
//! file or the new one, never a torn one. The walking mode is not kept: a
//! restarted server comes up holding the robot.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::api::{Goal, PluginSpecBody};

/// Version of the state file's layout.
pub const STATE_VERSION: u32 = 1;

/// The state file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Saved {
    pub version: u32,
    /// The robot it belongs to (its config's name): another robot's state is refused.
    pub robot: String,
    pub surface: PluginSpecBody,
    pub planner: PluginSpecBody,
    pub controller: PluginSpecBody,
    /// The gait parameters, every member filled in (`/api/v1/params`).
    pub gait: Value,
    pub goal: Option<Goal>,
}

/// Why a state file cannot be used; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum PersistError {
    #[error("state file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("state file {path}: {reason} (remove it to start from the config alone)")]
    Invalid { path: PathBuf, reason: String },
}

/// Writes `bytes` to `path` so that a crash leaves the old contents or the new.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp"));
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)?;
    // The rename itself is durable once the directory is synced.
    File::open(dir)?.sync_all()
}

impl Saved {
    /// Writes the state file atomically.
    pub fn store(&self, path: &Path) -> Result<(), PersistError> {
        let io = |source| PersistError::Io { path: path.to_owned(), source };
        let mut bytes = serde_json::to_vec_pretty(self).map_err(|e| io(e.into()))?;
        bytes.push(b'\n');
        write_atomic(path, &bytes).map_err(io)
    }

    /// Reads the state file: `None` when there is none yet.
    pub fn load(path: &Path, robot: &str) -> Result<Option<Saved>, PersistError> {
        let bytes = match fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(PersistError::Io { path: path.to_owned(), source }),
        };
        let invalid = |reason: String| PersistError::Invalid { path: path.to_owned(), reason };
        let saved: Saved = serde_json::from_slice(&bytes).map_err(|e| invalid(e.to_string()))?;
        if saved.version != STATE_VERSION {
            return Err(invalid(format!(
                "version: {} is not this server's {STATE_VERSION}",
                saved.version
            )));
        }
        if saved.robot != robot {
            return Err(invalid(format!(
                "robot: it belongs to \"{}\", this server runs \"{robot}\"",
                saved.robot
            )));
        }
        Ok(Some(saved))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn saved() -> Saved {
        let spec = |k: &str| PluginSpecBody { kind: k.into(), params: serde_json::json!({}) };
        Saved {
            version: STATE_VERSION,
            robot: "hume".into(),
            surface: spec("flat"),
            planner: spec("newton"),
            controller: spec("wbosc"),
            gait: serde_json::json!({"lift": 0.2}),
            goal: None,
        }
    }

    fn dir(tag: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("pointfoot-persist-{}-{tag}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_stored_state_loads_back_and_a_missing_one_is_none() {
        let d = dir("roundtrip");
        let path = d.join("state.json");
        assert!(Saved::load(&path, "hume").unwrap().is_none());
        saved().store(&path).unwrap();
        assert_eq!(Saved::load(&path, "hume").unwrap(), Some(saved()));
        // No temporary file is left behind.
        let names: Vec<_> = fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from("state.json")]);
    }

    /// A crash before the rename leaves a half-written temporary file: the
    /// state file is the previous one, intact, and the next write succeeds.
    #[test]
    fn a_write_torn_by_a_crash_leaves_the_previous_file_intact() {
        let d = dir("torn");
        let path = d.join("state.json");
        saved().store(&path).unwrap();
        let before = fs::read(&path).unwrap();
        // What a kill during `write_all` leaves: a prefix in the temporary file.
        fs::write(d.join(".state.json.tmp"), &before[..before.len() / 2]).unwrap();
        assert_eq!(fs::read(&path).unwrap(), before);
        assert_eq!(Saved::load(&path, "hume").unwrap(), Some(saved()));
        let mut next = saved();
        next.goal = Some(serde_json::from_value(serde_json::json!({"point": [1.0, 2.0]})).unwrap());
        next.store(&path).unwrap();
        assert_eq!(Saved::load(&path, "hume").unwrap(), Some(next));
    }

    #[test]
    fn a_foreign_torn_or_unknown_file_is_refused_naming_the_reason() {
        let d = dir("refused");
        let path = d.join("state.json");
        let mut other = saved();
        other.robot = "other".into();
        other.store(&path).unwrap();
        let e = Saved::load(&path, "hume").unwrap_err().to_string();
        assert!(e.contains("robot: it belongs to \"other\""), "{e}");
        fs::write(&path, b"{\"version\": 1, \"robot\": \"hu").unwrap();
        let e = Saved::load(&path, "hume").unwrap_err().to_string();
        assert!(e.contains("EOF") && e.contains("remove it"), "{e}");
        let mut v = serde_json::to_value(saved()).unwrap();
        v["version"] = 9.into();
        fs::write(&path, v.to_string()).unwrap();
        let e = Saved::load(&path, "hume").unwrap_err().to_string();
        assert!(e.contains("version: 9"), "{e}");
    }
}
