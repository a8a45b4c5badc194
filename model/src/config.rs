//! The robot config (TOML): what a URDF does not say about a point-foot biped.
//!
//! It names the foot frames, the actuated joints in actuator order, their
//! limits and their series-elastic-actuator parameters. Together with the
//! URDF it is all that a new robot needs (BRIEF §6).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::model::{FrameKind, JointKind, Model};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Robot name; also the default Zenoh namespace.
    pub name: String,
    /// URDF path, relative to the config file.
    pub urdf: PathBuf,
    pub feet: Feet,
    /// Actuated joints in actuator order (Hume: right abduction, hip, knee, then left).
    pub actuators: Vec<Actuator>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feet {
    /// Frame of the right foot's contact point.
    pub right: String,
    /// Frame of the left foot's contact point.
    pub left: String,
    /// Radius of the foot sphere, m (0 for an ideal point).
    #[serde(default)]
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// URDF joint name (revolute or prismatic).
    pub joint: String,
    /// Joint position limits [lower, upper], rad.
    pub position_limits: [f64; 2],
    /// Joint speed limit, rad/s.
    pub velocity_limit: f64,
    /// Joint torque limit, N·m.
    pub torque_limit: f64,
    pub sea: Sea,
}

/// Series elastic actuator, all figures reflected to the joint side (BRIEF §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sea {
    /// Spring stiffness k, N·m/rad.
    pub stiffness: f64,
    /// Rotor inertia through the transmission, kg·m².
    pub rotor_inertia: f64,
    /// Viscous friction of the motor and transmission, N·m·s/rad.
    #[serde(default)]
    pub damping: f64,
    /// Coulomb friction of the motor and transmission, N·m.
    #[serde(default)]
    pub friction: f64,
    /// Spring damping (structural), N·m·s/rad.
    #[serde(default)]
    pub spring_damping: f64,
}

/// A config checked against its model, with the indices a controller needs.
#[derive(Debug, Clone)]
pub struct Robot {
    pub config: RobotConfig,
    pub model: Model,
    /// Frame ids of the right and left foot.
    pub foot_frames: [usize; 2],
    /// For each actuator, its index in `v` (its `q` index is `q_index[k]`).
    pub v_index: Vec<usize>,
    pub q_index: Vec<usize>,
}

impl RobotConfig {
    pub fn from_toml_str(text: &str, source: &str) -> Result<RobotConfig, ModelError> {
        let config: RobotConfig = toml::from_str(text).map_err(|e| {
            let element = e.span().map_or_else(|| "config".to_owned(), |s| locate(text, s.start));
            ModelError::Invalid { file: source.to_owned(), element, reason: e.message().to_owned() }
        })?;
        config.validate_values(source)?;
        Ok(config)
    }

    pub fn from_file(path: impl AsRef<Path>) -> Result<RobotConfig, ModelError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelError::Io { file: file.clone(), reason: e.to_string() })?;
        let mut config = Self::from_toml_str(&text, &file)?;
        if let Some(dir) = path.parent().filter(|_| config.urdf.is_relative()) {
            config.urdf = dir.join(&config.urdf);
        }
        Ok(config)
    }

    fn validate_values(&self, source: &str) -> Result<(), ModelError> {
        let err = |element: String, reason: String| ModelError::Invalid {
            file: source.to_owned(),
            element,
            reason,
        };
        if self.actuators.is_empty() {
            return Err(err("actuators".into(), "at least one actuator is needed".into()));
        }
        if !(self.feet.radius.is_finite() && self.feet.radius >= 0.0) {
            return Err(err(
                "feet.radius".into(),
                format!("{} must be finite and ≥ 0", self.feet.radius),
            ));
        }
        for (k, a) in self.actuators.iter().enumerate() {
            let el = |f: &str| format!("actuators[{k}] ({}).{f}", a.joint);
            let [lo, hi] = a.position_limits;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(err(
                    el("position_limits"),
                    format!("[{lo}, {hi}] must be finite with lower < upper"),
                ));
            }
            let positive = [
                ("velocity_limit", a.velocity_limit),
                ("torque_limit", a.torque_limit),
                ("sea.stiffness", a.sea.stiffness),
                ("sea.rotor_inertia", a.sea.rotor_inertia),
            ];
            for (f, v) in positive {
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(el(f), format!("{v} must be finite and > 0")));
                }
            }
            for (f, v) in [
                ("sea.damping", a.sea.damping),
                ("sea.friction", a.sea.friction),
                ("sea.spring_damping", a.sea.spring_damping),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(err(el(f), format!("{v} must be finite and ≥ 0")));
                }
            }
            if self.actuators[..k].iter().any(|b| b.joint == a.joint) {
                return Err(err(el("joint"), "joint listed twice".into()));
            }
        }
        Ok(())
    }

    /// Checks the config against its model (frames and joints exist, joints are 1-DoF).
    pub fn bind(self, model: Model, source: &str) -> Result<Robot, ModelError> {
        let err = |element: String, reason: String| ModelError::Invalid {
            file: source.to_owned(),
            element,
            reason,
        };
        let mut foot_frames = [0; 2];
        for (slot, (side, name)) in
            [("right", &self.feet.right), ("left", &self.feet.left)].into_iter().enumerate()
        {
            foot_frames[slot] = model.frame_id(name).ok_or_else(|| {
                err(format!("feet.{side}"), format!("no frame \"{name}\" in the URDF"))
            })?;
        }
        let (mut v_index, mut q_index) = (Vec::new(), Vec::new());
        for (k, a) in self.actuators.iter().enumerate() {
            let el = format!("actuators[{k}].joint");
            let id = model.joint_id(&a.joint).ok_or_else(|| {
                err(el.clone(), format!("no movable joint \"{}\" in the URDF", a.joint))
            })?;
            let joint = &model.joints[id];
            if matches!(joint.kind, JointKind::FreeFlyer) {
                return Err(err(el, "the free flyer cannot be actuated".into()));
            }
            v_index.push(joint.idx_v);
            q_index.push(joint.idx_q);
        }
        debug_assert!(model.frames.iter().any(|f| f.kind == FrameKind::Body));
        Ok(Robot { config: self, model, foot_frames, v_index, q_index })
    }
}

impl Robot {
    /// Loads a robot config and the URDF it names.
    pub fn load(config_path: impl AsRef<Path>) -> Result<Robot, ModelError> {
        let path = config_path.as_ref();
        let config = RobotConfig::from_file(path)?;
        let model = crate::urdf::model_from_urdf_file(&config.urdf)?;
        config.bind(model, &path.display().to_string())
    }
}

/// "line L, column C" of a byte offset, for TOML errors.
fn locate(text: &str, offset: usize) -> String {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {col}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hume_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume")
    }

    #[test]
    fn hume_config_binds_to_its_urdf() {
        let robot = Robot::load(hume_dir().join("hume.toml")).unwrap();
        assert_eq!(robot.config.actuators.len(), 6);
        // Pinocchio's order puts the left leg first (joint names sort l_ < r_),
        // while the actuator order is right leg first.
        assert_eq!(robot.v_index, [9, 10, 11, 6, 7, 8]);
        assert!((robot.model.total_mass() - 23.3612).abs() < 1e-9);
    }

    #[test]
    fn bad_config_names_the_field() {
        let text = std::fs::read_to_string(hume_dir().join("hume.toml")).unwrap();
        let e = RobotConfig::from_toml_str(
            &text.replacen("stiffness = 440.0", "stiffness = -1.0", 1),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains(
                "x.toml: actuators[0] (r_abduction).sea.stiffness: -1 must be finite and > 0"
            ),
            "{e}"
        );
        let e = RobotConfig::from_toml_str(&format!("{text}\nbogus = 1\n"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml: line") && e.contains("bogus"), "{e}");
        let model = crate::urdf::model_from_urdf_file(hume_dir().join("hume.urdf")).unwrap();
        let cfg =
            RobotConfig::from_toml_str(&text.replacen("\"r_foot\"", "\"nowhere\"", 1), "x.toml")
                .unwrap();
        let e = cfg.bind(model, "x.toml").unwrap_err().to_string();
        assert_eq!(e, "x.toml: feet.right: no frame \"nowhere\" in the URDF");
    }
}
