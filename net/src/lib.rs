//! The one builder of every Zenoh session config in the project.
//!
//! A session either takes its mode and endpoints from a [`SessionSpec`] or
//! from a user's JSON5 file (for TLS, authentication, routers). Either way
//! multicast and gossip scouting are forced off: nothing announces itself
//! on the network or learns addresses it was not given.

use std::path::Path;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NetError {
    #[error("{path}: not a Zenoh JSON5 config: {reason}")]
    File { path: String, reason: String },
    #[error("zenoh config {key}: {reason}")]
    Key { key: String, reason: String },
}

/// What a session needs besides scouting, which is always off.
#[derive(Debug, Clone, Copy)]
pub struct SessionSpec<'a> {
    /// "peer", "client" or "router".
    pub mode: &'a str,
    pub listen: &'a [String],
    pub connect: &'a [String],
    /// A JSON5 file that replaces `mode` and the endpoints; a non-empty
    /// `listen` or `connect` still overrides the file's.
    pub file: Option<&'a Path>,
    /// `Some(d)`: give up connecting after `d` and fail to open (a client
    /// tool). `None`: keep trying (a node that may start before its peer);
    /// with a file, the file's setting.
    pub connect_timeout: Option<Duration>,
}

impl<'a> SessionSpec<'a> {
    /// A peer with these endpoints, no file, retrying forever.
    pub fn peer(listen: &'a [String], connect: &'a [String]) -> Self {
        SessionSpec { mode: "peer", listen, connect, file: None, connect_timeout: None }
    }
}

/// The session config for `spec`.
pub fn zenoh_config(spec: &SessionSpec<'_>) -> Result<zenoh::Config, NetError> {
    let mut c = match spec.file {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| NetError::File {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => zenoh::Config::default(),
    };
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| NetError::Key { key: key.into(), reason: e.to_string() })
    };
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialize");
    if spec.file.is_none() {
        set("mode", serde_json::to_string(spec.mode).expect("a string serializes"))?;
    }
    if spec.file.is_none() || !spec.listen.is_empty() {
        set("listen/endpoints", json(spec.listen))?;
    }
    if spec.file.is_none() || !spec.connect.is_empty() {
        set("connect/endpoints", json(spec.connect))?;
    }
    match spec.connect_timeout {
        Some(d) => {
            set("connect/timeout_ms", d.as_millis().clamp(1, i64::MAX as u128).to_string())?;
            set("connect/exit_on_failure", "true".into())?;
        }
        None if spec.file.is_none() => {
            set("connect/timeout_ms", "-1".into())?;
            set("connect/exit_on_failure", "false".into())?;
        }
        None => {}
    }
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(c: &zenoh::Config, key: &str) -> serde_json::Value {
        serde_json::from_str(&c.get_json(key).unwrap()).unwrap()
    }

    #[test]
    fn a_spec_gives_its_endpoints_and_no_scouting() {
        let (listen, connect) = (vec!["tcp/127.0.0.1:7447".to_owned()], vec![]);
        let c = zenoh_config(&SessionSpec::peer(&listen, &connect)).unwrap();
        assert_eq!(get(&c, "mode"), "peer");
        assert_eq!(get(&c, "listen/endpoints"), serde_json::json!(["tcp/127.0.0.1:7447"]));
        assert_eq!(get(&c, "connect/endpoints"), serde_json::json!([]));
        assert_eq!(get(&c, "connect/timeout_ms"), serde_json::json!(-1));
        assert_eq!(get(&c, "scouting/multicast/enabled"), false);
        assert_eq!(get(&c, "scouting/gossip/enabled"), false);
    }

    #[test]
    fn a_file_keeps_its_endpoints_but_not_its_scouting() {
        let dir = std::env::temp_dir().join(format!("pointfoot-net-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.json5");
        std::fs::write(
            &path,
            r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7999"] },
                 scouting: { multicast: { enabled: true }, gossip: { enabled: true } } }"#,
        )
        .unwrap();
        let spec = SessionSpec {
            mode: "peer",
            listen: &[],
            connect: &[],
            file: Some(&path),
            connect_timeout: Some(Duration::from_millis(250)),
        };
        let c = zenoh_config(&spec).unwrap();
        assert_eq!(get(&c, "mode"), "client");
        assert_eq!(get(&c, "connect/endpoints"), serde_json::json!(["tcp/127.0.0.1:7999"]));
        assert_eq!(get(&c, "connect/timeout_ms"), serde_json::json!(250));
        assert_eq!(get(&c, "scouting/multicast/enabled"), false);
        assert_eq!(get(&c, "scouting/gossip/enabled"), false);
        // A connect endpoint in the spec overrides the file's.
        let mine = vec!["tcp/127.0.0.1:7448".to_owned()];
        let c = zenoh_config(&SessionSpec { connect: &mine, ..spec }).unwrap();
        assert_eq!(get(&c, "connect/endpoints"), serde_json::json!(["tcp/127.0.0.1:7448"]));
        // A missing file names itself.
        let missing = dir.join("nope.json5");
        let e = zenoh_config(&SessionSpec { file: Some(&missing), ..spec }).unwrap_err();
        assert!(e.to_string().contains("nope.json5"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
