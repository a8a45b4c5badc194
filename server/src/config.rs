//! `pointfoot serve` configuration (TOML). Every key has a default, so an
//! empty file (or none) runs Hume with the embedded simulated bridge;
//! `deploy/server.toml` lists them all with their defaults.

use std::path::{Path, PathBuf};
use std::time::Duration;

use pointfoot_model::config::{Robot, RobotConfig};
use pointfoot_model::{ModelError, model_from_urdf_str};
use serde::{Deserialize, Serialize};

use crate::api::PluginSpecBody;
use crate::rt::{LoopConfig, Timing};
use pointfoot_control::tuning::Tuning;
use pointfoot_control::walking::GaitParams;

const HUME_URDF: &str = include_str!("../../deploy/robots/hume/hume.urdf");
const HUME_CONFIG: &str = include_str!("../../deploy/robots/hume/hume.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServeConfig {
    pub robot: RobotSection,
    pub http: HttpSection,
    pub control: ControlSection,
    pub plugins: PluginsSection,
    pub bridge: BridgeSection,
    pub zenoh: ZenohSection,
    /// The ground, as a height-surface plugin spec (`flat`, `platform`,
    /// `waves`, ...): the embedded bridge's simulated ground (sampled into
    /// a heightmap when not flat), the state machine's and planner's ground
    /// model, and, raised by the CoM height, the CoM surface when
    /// `plugins.surface` is left at its default. An external bridge keeps
    /// its own ground; this is then the server's model of it.
    pub terrain: PluginSpecBody,
    /// Overrides of the walking state machine's parameters (the keys of the
    /// `/api/v1/params` body) over the robot's own ([`Tuning`]).
    pub gait: toml::Table,
    pub state: StateSection,
    /// Several robots on one server: each entry has a `name` (its HTTP
    /// name under `/api/v1/robots/{name}`, and its Zenoh namespace unless
    /// `robot.namespace` says otherwise) and any keys of the robot's own
    /// sections (`robot`, `bridge`, `plugins`, `terrain`, `gait`, `state`),
    /// each over the same key at the top level. `http`, `control` and
    /// `zenoh` are the server's and shared. Empty: one robot, the top level.
    pub robots: Vec<toml::Table>,
}

/// The sections an entry of `[[robots]]` may set.
const ROBOT_SECTIONS: [&str; 6] = ["robot", "bridge", "plugins", "terrain", "gait", "state"];

/// Paths of the robot sections, relative to the config file that names them.
const ROBOT_PATHS: [(&str, &str); 3] =
    [("robot", "config"), ("bridge", "config"), ("state", "file")];

/// A robot name: one URL path segment and a Zenoh key chunk.
pub fn valid_robot_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && name != "."
        && name != ".."
}

/// What survives a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct StateSection {
    /// The state file: active plugins with their parameters, gait
    /// parameters and goal, rewritten atomically on every change and
    /// restored on start (over the config's plugins and gait). Empty: nothing kept.
    pub file: PathBuf,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSection {
    /// Endpoints the server's session listens on (bridges and clients connect here).
    pub listen: Vec<String>,
    /// A Zenoh JSON5 config replacing `listen` (multicast and gossip scouting are forced off).
    pub config: PathBuf,
    /// Rate of the status publication on `<ns>/data/server/status`, Hz; 0 turns it off.
    pub status_rate: f64,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            robot: RobotSection::default(),
            http: HttpSection::default(),
            control: ControlSection::default(),
            plugins: PluginsSection::default(),
            bridge: BridgeSection::default(),
            zenoh: ZenohSection::default(),
            terrain: PluginSpecBody { kind: "flat".into(), params: serde_json::json!({"z0": 0.0}) },
            gait: toml::Table::new(),
            state: StateSection::default(),
            robots: Vec::new(),
        }
    }
}

impl Default for ZenohSection {
    fn default() -> Self {
        ZenohSection {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            config: PathBuf::new(),
            status_rate: 10.0,
        }
    }
}

impl ZenohSection {
    /// The status publication's period, or `None` when it is off.
    pub fn status_period(&self) -> Option<Duration> {
        (self.status_rate > 0.0).then(|| Duration::from_secs_f64(1.0 / self.status_rate))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Robot config (TOML, with its URDF beside it); empty: Hume, built in.
    pub config: PathBuf,
    /// Zenoh key namespace; empty: the robot's name.
    pub namespace: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HttpSection {
    /// Bind address; loopback by default.
    pub bind: String,
    /// Bearer token required by mutating routes; empty: no auth.
    pub api_token: String,
    /// The observer's token: with it set, reading the API (status, plugins,
    /// telemetry, metrics …) needs this token or `api_token`, and this one
    /// changes nothing. Empty: reads are open. Needs `api_token`.
    pub read_token: String,
}

impl Default for HttpSection {
    fn default() -> Self {
        HttpSection {
            bind: "127.0.0.1:8080".into(),
            api_token: String::new(),
            read_token: String::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSection {
    /// Control period, s.
    pub period: f64,
    /// A hardware sample older than this puts the loop in safe mode, s.
    pub stale_timeout: f64,
    /// Joint speed above which a sample is rejected, rad/s.
    pub max_joint_speed: f64,
    /// A plan later than this is replaced by the LIPM fallback, s.
    pub plan_deadline: f64,
    /// SCHED_FIFO priority of the control thread in real-time timing (1-99; 0: off).
    pub rt_priority: u8,
    /// Healthy samples the loop waits for in safe mode before it leaves it, s.
    pub safe_exit: f64,
    /// Control threads the robots paced in real time share (robot k on
    /// thread k mod threads, each ticking its robots in turn every period);
    /// 0: one per core, at most one per robot.
    pub threads: usize,
}

impl Default for ControlSection {
    fn default() -> Self {
        ControlSection {
            period: 0.001,
            stale_timeout: 0.01,
            max_joint_speed: 100.0,
            plan_deadline: 0.02,
            rt_priority: 80,
            safe_exit: 0.5,
            threads: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PluginsSection {
    pub surface: PluginSpecBody,
    pub planner: PluginSpecBody,
    pub controller: PluginSpecBody,
}

impl Default for PluginsSection {
    fn default() -> Self {
        let spec = |kind: &str, params| PluginSpecBody { kind: kind.into(), params };
        PluginsSection {
            // z0: the robot's CoM height (its `[walking] com_height`).
            surface: spec("flat", serde_json::json!({})),
            planner: spec("newton", serde_json::json!({})),
            controller: spec("wbosc", serde_json::json!({})),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BridgeMode {
    /// The simulated bridge in this process, stepped by the control thread.
    Embedded,
    /// A bridge (or robot driver) in another process, over Zenoh.
    External,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSection {
    pub mode: BridgeMode,
    /// Paced to the wall clock (`real_time`), or one period per exchange
    /// (`lockstep`: embedded, as fast as it computes; external, the bridge must
    /// run in lockstep too).
    pub timing: Timing,
    /// Embedded bridge only: a bridge config (TOML); empty: the bridge's defaults
    /// (10 kHz physics, held harness, flat ground).
    pub config: PathBuf,
}

impl Default for BridgeSection {
    fn default() -> Self {
        BridgeSection {
            mode: BridgeMode::Embedded,
            timing: Timing::RealTime,
            config: PathBuf::new(),
        }
    }
}

/// A config value that cannot be used: the file, the key and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ConfigError {
    pub file: String,
    pub key: String,
    pub reason: String,
}

impl ServeConfig {
    pub fn from_file(path: &Path) -> Result<ServeConfig, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: file.clone(),
            key: "(file)".into(),
            reason: e.to_string(),
        })?;
        let mut cfg = Self::from_toml_str(&text, &file)?;
        // Paths in the file are relative to it.
        let dir = path.parent().unwrap_or(Path::new("."));
        for p in [
            &mut cfg.robot.config,
            &mut cfg.bridge.config,
            &mut cfg.zenoh.config,
            &mut cfg.state.file,
        ] {
            if !p.as_os_str().is_empty() && p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        for entry in &mut cfg.robots {
            for (section, key) in ROBOT_PATHS {
                if let Some(toml::Value::String(s)) =
                    entry.get_mut(section).and_then(|t| t.get_mut(key))
                    && !s.is_empty()
                    && Path::new(s.as_str()).is_relative()
                {
                    *s = dir.join(&*s).display().to_string();
                }
            }
        }
        Ok(cfg)
    }

    pub fn from_toml_str(text: &str, file: &str) -> Result<ServeConfig, ConfigError> {
        let cfg: ServeConfig = toml::from_str(text).map_err(|e| ConfigError {
            file: file.into(),
            key: e.span().map_or_else(|| "(document)".into(), |s| format!("at byte {}", s.start)),
            reason: e.message().to_owned(),
        })?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// The robots this server runs, each as its name and a whole config
    /// (its `[[robots]]` entry over the top level, validated); the first is
    /// the default robot of the single-robot routes. Without `[[robots]]`:
    /// the top level alone, named by `robot.namespace` or else `default_name`.
    pub fn robot_configs(
        &self,
        file: &str,
        default_name: &str,
    ) -> Result<Vec<(String, ServeConfig)>, ConfigError> {
        let err = |key: String, reason: String| ConfigError { file: file.into(), key, reason };
        if self.robots.is_empty() {
            let mut one = self.clone();
            if one.robot.namespace.is_empty() {
                one.robot.namespace = default_name.to_owned();
            }
            return Ok(vec![(default_name.to_owned(), one)]);
        }
        let mut base =
            toml::Table::try_from(self).map_err(|e| err("robots".into(), e.to_string()))?;
        base.remove("robots");
        let mut out: Vec<(String, ServeConfig)> = Vec::new();
        for (i, entry) in self.robots.iter().enumerate() {
            let at = |key: &str| format!("robots.{i}.{key}");
            let name = match entry.get("name") {
                Some(toml::Value::String(s)) if valid_robot_name(s) => s.clone(),
                Some(v) => {
                    return Err(err(
                        at("name"),
                        format!(
                            "{v} is not a robot name (letters, digits, `-`, `_`, `.`; at most 64)"
                        ),
                    ));
                }
                None => return Err(err(at("name"), "every robot needs a name".into())),
            };
            if out.iter().any(|(n, _)| *n == name) {
                return Err(err(at("name"), format!("`{name}` names two robots")));
            }
            let mut merged = base.clone();
            for (key, value) in entry {
                if key == "name" {
                    continue;
                }
                if !ROBOT_SECTIONS.contains(&key.as_str()) {
                    return Err(err(
                        at(key),
                        format!(
                            "a robot sets only its own sections ({}); `{key}` is the server's",
                            ROBOT_SECTIONS.join(", ")
                        ),
                    ));
                }
                let toml::Value::Table(over) = value else {
                    return Err(err(at(key), "must be a table".into()));
                };
                let section = merged
                    .entry(key.clone())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(t) = section {
                    // A key of a section is taken whole: a plugin spec or a
                    // terrain named here does not mix with the top level's.
                    for (k, v) in over {
                        t.insert(k.clone(), v.clone());
                    }
                }
            }
            let mut cfg: ServeConfig = merged
                .try_into()
                .map_err(|e: toml::de::Error| err(format!("robots.{i}"), e.message().to_owned()))?;
            let named_ns = entry
                .get("robot")
                .and_then(|r| r.get("namespace"))
                .is_some_and(|n| n.as_str().is_some_and(|s| !s.is_empty()));
            if !named_ns {
                cfg.robot.namespace = name.clone();
            }
            cfg.validate(file).map_err(|e| ConfigError { key: at(&e.key), ..e })?;
            if let Some((other, _)) =
                out.iter().find(|(_, c)| c.robot.namespace == cfg.robot.namespace)
            {
                return Err(err(
                    at("robot.namespace"),
                    format!("`{}` is robot `{other}`'s namespace too", cfg.robot.namespace),
                ));
            }
            if !cfg.state.file.as_os_str().is_empty()
                && let Some((other, _)) = out.iter().find(|(_, c)| c.state.file == cfg.state.file)
            {
                return Err(err(
                    at("state.file"),
                    format!("{} is robot `{other}`'s state file too", cfg.state.file.display()),
                ));
            }
            out.push((name, cfg));
        }
        Ok(out)
    }

    /// `[terrain]` with its `z0` filled (0 where the kind has one), built.
    pub fn terrain(
        &self,
    ) -> anyhow::Result<(PluginSpecBody, std::sync::Arc<dyn pointfoot_plugins::HeightSurface>)>
    {
        use pointfoot_plugins::{SURFACES, registry::PluginSpec};
        let mut spec = self.terrain.clone();
        if spec.params.is_null() {
            spec.params = serde_json::Value::Object(serde_json::Map::new());
        }
        let has_z0 = spec.with_defaults(&SURFACES).get("z0").is_some();
        if let serde_json::Value::Object(m) = &mut spec.params
            && has_z0
        {
            m.entry("z0").or_insert(0.0.into());
        }
        let built = SURFACES
            .build(&PluginSpec::with_params(&spec.kind, spec.params.clone()))
            .map_err(|e| anyhow::anyhow!("terrain: {e}"))?;
        Ok((spec, std::sync::Arc::from(built)))
    }

    /// `[terrain]` differs from the default flat ground at z = 0.
    pub fn has_terrain(&self) -> bool {
        self.terrain != ServeConfig::default().terrain
    }

    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let err = |key: &str, reason: String| {
            Err(ConfigError { file: file.into(), key: key.into(), reason })
        };
        let c = &self.control;
        if !(c.period.is_finite() && (1e-4..=0.1).contains(&c.period)) {
            return err("control.period", format!("{} s is outside [0.0001, 0.1]", c.period));
        }
        if !(c.stale_timeout.is_finite() && c.stale_timeout >= c.period && c.stale_timeout <= 10.0)
        {
            return err(
                "control.stale_timeout",
                format!("{} s must be within [control.period, 10]", c.stale_timeout),
            );
        }
        if !(c.plan_deadline.is_finite() && (1e-4..=1.0).contains(&c.plan_deadline)) {
            return err(
                "control.plan_deadline",
                format!("{} s is outside [0.0001, 1]", c.plan_deadline),
            );
        }
        let h = &self.http;
        if !h.read_token.is_empty() && (h.api_token.is_empty() || h.read_token == h.api_token) {
            return err(
                "http.read_token",
                "needs an `http.api_token`, and must differ from it (a read token that could also write is no observer)".into(),
            );
        }
        if !(c.safe_exit.is_finite() && (0.0..=10.0).contains(&c.safe_exit)) {
            return err("control.safe_exit", format!("{} s is outside [0, 10]", c.safe_exit));
        }
        if c.rt_priority > 99 {
            return err("control.rt_priority", format!("{} is outside [0, 99]", c.rt_priority));
        }
        if c.threads > 256 {
            return err("control.threads", format!("{} is outside [0, 256]", c.threads));
        }
        if !(c.max_joint_speed.is_finite() && c.max_joint_speed > 0.0) {
            return err("control.max_joint_speed", format!("{} must be > 0", c.max_joint_speed));
        }
        if self.zenoh.config.as_os_str().is_empty() {
            if self.zenoh.listen.is_empty() {
                return err("zenoh.listen", "at least one endpoint".into());
            }
            if let Some(e) = self
                .zenoh
                .listen
                .iter()
                .find(|e| !(e.starts_with("tcp/") || e.starts_with("unixsock-stream/")))
            {
                return err(
                    "zenoh.listen",
                    format!("`{e}` is not a tcp/ADDR:PORT or unixsock-stream/PATH endpoint"),
                );
            }
        }
        let rate = self.zenoh.status_rate;
        if !(rate.is_finite() && (0.0..=1000.0).contains(&rate)) {
            return err("zenoh.status_rate", format!("{rate} Hz is outside [0, 1000]"));
        }
        if self.http.bind.parse::<std::net::SocketAddr>().is_err() {
            return err("http.bind", format!("`{}` is not an address:port", self.http.bind));
        }
        Ok(())
    }

    /// The gait the server starts with: `[gait]` over the robot's figures;
    /// the error names the key.
    pub fn gait(&self, tuning: &Tuning, file: &str) -> Result<GaitParams, ConfigError> {
        let over = serde_json::to_value(&self.gait).unwrap_or_default();
        tuning.gait.merged(&over).map_err(|e| {
            let (key, reason) = match e {
                pointfoot_plugins::PluginError::InvalidParam { field, reason, .. } => {
                    (format!("gait.{field}"), reason)
                }
                other => ("gait".into(), other.to_string()),
            };
            ConfigError { file: file.into(), key, reason }
        })
    }

    /// Control threads for `robots` robots paced in real time.
    pub fn control_threads(&self, robots: usize) -> usize {
        let n = match self.control.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        n.clamp(1, robots.max(1))
    }

    pub fn loop_config(&self) -> LoopConfig {
        LoopConfig {
            period: Duration::from_secs_f64(self.control.period),
            stale_timeout: Duration::from_secs_f64(self.control.stale_timeout),
            max_joint_speed: self.control.max_joint_speed,
            rt_priority: self.control.rt_priority,
            lockstep_plan_delay: self.control.plan_deadline,
            safe_exit_ticks: (self.control.safe_exit / self.control.period).round() as u32,
        }
    }

    /// The robot: the configured one, or Hume built into the binary.
    pub fn load_robot(&self) -> Result<Robot, ModelError> {
        if self.robot.config.as_os_str().is_empty() {
            let source = "built-in hume.toml";
            let config = RobotConfig::from_toml_str(HUME_CONFIG, source)?;
            let model = model_from_urdf_str(HUME_URDF, "built-in hume.urdf")?;
            config.bind(model, source)
        } else {
            Robot::load(&self.robot.config)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_take_their_sections_over_the_top_level_and_errors_name_the_entry() {
        let text = r#"
            [bridge]
            timing = "lockstep"
            [plugins]
            planner = { kind = "bisection", params = {} }
            [[robots]]
            name = "hume"
            [[robots]]
            name = "hume-2"
            robot = { namespace = "lab/hume-2" }
            bridge = { mode = "external" }
            plugins = { planner = { kind = "lipm", params = {} } }
        "#;
        let cfg = ServeConfig::from_toml_str(text, "s.toml").unwrap();
        let robots = cfg.robot_configs("s.toml", "unused").unwrap();
        let (a, b) = (&robots[0].1, &robots[1].1);
        assert_eq!((robots[0].0.as_str(), robots[1].0.as_str()), ("hume", "hume-2"));
        assert_eq!(
            (a.robot.namespace.as_str(), b.robot.namespace.as_str()),
            ("hume", "lab/hume-2")
        );
        assert_eq!((a.bridge.mode, b.bridge.mode), (BridgeMode::Embedded, BridgeMode::External));
        // A key the entry leaves out is the top level's.
        assert_eq!((a.bridge.timing, b.bridge.timing), (Timing::Lockstep, Timing::Lockstep));
        assert_eq!(
            (a.plugins.planner.kind.as_str(), b.plugins.planner.kind.as_str()),
            ("bisection", "lipm")
        );
        // A robot's own config lists no robots.
        assert!(a.robots.is_empty() && b.robots.is_empty());
        // The fleet layout's servers load, one robot each in its namespace.
        for site in ["a", "b"] {
            let path = format!(
                "{}/../deploy/zenoh/fleet/site-{site}-server.toml",
                env!("CARGO_MANIFEST_DIR")
            );
            let cfg = ServeConfig::from_file(Path::new(&path)).unwrap();
            let robots = cfg.robot_configs(&path, "unused").unwrap();
            assert_eq!(robots.len(), 1, "{path}");
            assert_eq!(robots[0].1.robot.namespace, format!("hume-{site}"));
            assert_eq!(robots[0].1.bridge.mode, BridgeMode::External);
        }
        // No [[robots]]: the top level, named by the robot.
        let one = ServeConfig::default().robot_configs("s.toml", "hume").unwrap();
        assert_eq!(
            (one.len(), one[0].0.as_str(), one[0].1.robot.namespace.as_str()),
            (1, "hume", "hume")
        );
        for (entries, key, says) in [
            ("[[robots]]\nname = \"a b\"\n", "robots.0.name", "not a robot name"),
            ("[[robots]]\n", "robots.0.name", "needs a name"),
            (
                "[[robots]]\nname = \"a\"\n[[robots]]\nname = \"a\"\n",
                "robots.1.name",
                "names two robots",
            ),
            (
                "[[robots]]\nname = \"a\"\nhttp = { bind = \"127.0.0.1:1\" }\n",
                "robots.0.http",
                "the server's",
            ),
            (
                "[[robots]]\nname = \"a\"\nrobot = { namespace = \"x\" }\n[[robots]]\nname = \"x\"\n",
                "robots.1.robot.namespace",
                "namespace too",
            ),
            (
                "[state]\nfile = \"s.json\"\n[[robots]]\nname = \"a\"\n[[robots]]\nname = \"b\"\n",
                "robots.1.state.file",
                "state file too",
            ),
            (
                "[[robots]]\nname = \"a\"\nbridge = { mode = \"sideways\" }\n",
                "robots.0",
                "unknown variant",
            ),
        ] {
            let cfg = ServeConfig::from_toml_str(entries, "s.toml").unwrap();
            let e = cfg.robot_configs("s.toml", "unused").unwrap_err();
            assert_eq!(e.key, key, "{entries}: {e}");
            assert!(e.reason.contains(says), "{entries}: {e}");
        }
    }

    #[test]
    fn defaults_are_valid_and_errors_name_the_key() {
        let cfg = ServeConfig::from_toml_str("", "s.toml").unwrap();
        assert_eq!(cfg, ServeConfig::default());
        assert_eq!(cfg.load_robot().unwrap().config.name, "hume");
        let e = ServeConfig::from_toml_str("[control]\nperiod = 5.0\n", "s.toml").unwrap_err();
        assert_eq!(e.to_string(), "s.toml: control.period: 5 s is outside [0.0001, 0.1]");
        let e = ServeConfig::from_toml_str("[http]\nbind = \"localhost\"\n", "s.toml").unwrap_err();
        assert_eq!(e.key, "http.bind");
        for http in ["read_token = \"r\"", "api_token = \"a\"\nread_token = \"a\""] {
            let e = ServeConfig::from_toml_str(&format!("[http]\n{http}\n"), "s.toml").unwrap_err();
            assert_eq!(e.key, "http.read_token", "{http}");
        }
        let e = ServeConfig::from_toml_str("[contrl]\n", "s.toml").unwrap_err();
        assert!(e.reason.contains("unknown field `contrl`"), "{e}");
        let documented =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/server.toml"))
                .unwrap();
        assert_eq!(
            ServeConfig::from_toml_str(&documented, "deploy/server.toml").unwrap(),
            ServeConfig::default()
        );
    }
}
