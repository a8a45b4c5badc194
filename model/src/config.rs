//! The robot config (TOML): what a URDF does not say about a point-foot biped.
//!
//! It names the foot frames, the actuated joints in actuator order, their
//! limits and their drives: each actuator is either a series elastic
//! actuator (`sea = { … }`) or a rigid geared motor (`geared = { … }`).
//! Together with the URDF it is all that a new robot needs (BRIEF §6).
//!
//! A geared actuator's reflected rotor inertia `N² J` is part of the
//! multibody: [`RobotConfig::bind`] sets it as the joint's armature
//! ([`Model::armature`]), so every dynamics routine on a [`Robot`]'s model
//! includes it. A SEA's rotor sits behind its spring and adds no armature.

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
    /// How this robot walks, where its figures are its own; what is not
    /// given is scaled from the model's [`crate::Dimensions`] by the
    /// controller (`pointfoot_control::tuning`).
    #[serde(default, skip_serializing_if = "Walking::is_empty")]
    pub walking: Walking,
    /// The simulated bridge's figures for this robot (the tables and keys of
    /// a bridge config: its harness, contact, foot switch...); what is not
    /// given is scaled from the model by the bridge.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub simulation: toml::Table,
}

/// `[walking]`: a robot's own walking figures. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Walking {
    /// Nominal CoM height above the ground, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub com_height: Option<f64>,
    /// Standing posture of each leg, [abduction, hip, knee], rad: the
    /// start-up controller's posture and the simulated robot's first pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub posture: Option<[f64; 3]>,
    /// Robot time from power-on (hanging in the harness) until walking may
    /// start, s: the harness has lowered the robot onto its feet.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_time: Option<f64>,
    /// The safe controller's joint damping, N·m·s/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    /// The start-up controller's rise to the posture while held, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rise_time: Option<f64>,
    /// Gait parameters (the keys of `/api/v1/params`).
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub gait: toml::Table,
    /// Parameters of the balancing controller (`wbosc`).
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub controller: toml::Table,
    /// Parameters common to the footstep planners (e.g. `goal_saturation`).
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub planner: toml::Table,
}

impl Walking {
    pub fn is_empty(&self) -> bool {
        *self == Walking::default()
    }
}

/// A leg's standing posture [abduction, hip, knee], rad, where the robot
/// config gives none: the knee bent 55° and the hip −25°, which
/// puts the foot under the hip with the torso upright for a thigh and shank
/// of about equal length (joint signs as Hume's: hip and knee about +y, the
/// knee bending positive).
pub const DEFAULT_POSTURE: [f64; 3] =
    [0.0, -25.0 * (std::f64::consts::PI / 180.0), 55.0 * (std::f64::consts::PI / 180.0)];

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
    /// A series elastic actuator. Exactly one of `sea` and `geared` is given
    /// (checked by [`RobotConfig::from_toml_str`] and [`RobotConfig::bind`]);
    /// read them through [`Actuator::kind`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea: Option<Sea>,
    /// A motor behind a rigid gearbox.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geared: Option<Geared>,
}

/// What drives an actuated joint: the one of [`Actuator::sea`] and
/// [`Actuator::geared`] that is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorKind<'a> {
    Sea(&'a Sea),
    Geared(&'a Geared),
}

impl Actuator {
    /// The drive, or why there is none: neither or both of `sea` and `geared`.
    pub fn try_kind(&self) -> Result<ActuatorKind<'_>, &'static str> {
        match (&self.sea, &self.geared) {
            (Some(sea), None) => Ok(ActuatorKind::Sea(sea)),
            (None, Some(geared)) => Ok(ActuatorKind::Geared(geared)),
            (None, None) => Err("neither is given; an actuator is either `sea = { … }` \
                 (series elastic) or `geared = { … }` (rigid gearbox)"),
            (Some(_), Some(_)) => Err("both are given; an actuator is either `sea = { … }` \
                 (series elastic) or `geared = { … }` (rigid gearbox)"),
        }
    }

    /// The drive.
    ///
    /// # Panics
    /// If neither or both of `sea` and `geared` are given, which a config read
    /// by [`RobotConfig::from_toml_str`] or bound by [`RobotConfig::bind`] never has.
    pub fn kind(&self) -> ActuatorKind<'_> {
        self.try_kind().unwrap_or_else(|reason| panic!("actuator {}: {reason}", self.joint))
    }

    /// The inertia the actuator adds rigidly to its joint, kg·m²: `N² J` of
    /// a geared motor; 0 for a SEA, whose rotor sits behind its spring.
    pub fn armature(&self) -> f64 {
        match self.kind() {
            ActuatorKind::Sea(_) => 0.0,
            ActuatorKind::Geared(g) => g.reflected_inertia(),
        }
    }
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

/// A motor behind a rigid gearbox of ratio `N` (no spring): the joint turns
/// with the rotor, so the rotor's inertia reaches the joint as `N² J`, and the
/// drive's losses act at the joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geared {
    /// Gear ratio N: motor turns per joint turn.
    pub gear_ratio: f64,
    /// Rotor inertia on the motor side, kg·m² (the joint sees `N² J`).
    pub rotor_inertia: f64,
    /// Coulomb friction of the motor and gearbox, joint side, N·m.
    #[serde(default)]
    pub friction: f64,
    /// Viscous friction of the motor and gearbox, joint side, N·m·s/rad.
    #[serde(default)]
    pub damping: f64,
}

impl Geared {
    /// The rotor inertia seen at the joint, `N² J`, kg·m².
    pub fn reflected_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }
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
        let w = &self.walking;
        for (f, v) in [
            ("walking.com_height", w.com_height),
            ("walking.start_time", w.start_time),
            ("walking.damping", w.damping),
            ("walking.rise_time", w.rise_time),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(err(f.into(), format!("{v} must be finite and > 0")));
            }
        }
        if let Some(p) = w.posture
            && !p.iter().all(|a| a.is_finite() && a.abs() <= 4.0)
        {
            return Err(err(
                "walking.posture".into(),
                format!("{p:?} must be angles within ±4 rad"),
            ));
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
            for (f, v) in [("velocity_limit", a.velocity_limit), ("torque_limit", a.torque_limit)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(el(f), format!("{v} must be finite and > 0")));
                }
            }
            check_drive(a).map_err(|(f, reason)| err(el(f), reason))?;
            if self.actuators[..k].iter().any(|b| b.joint == a.joint) {
                return Err(err(el("joint"), "joint listed twice".into()));
            }
        }
        Ok(())
    }

    /// Checks the config against its model (frames and joints exist, joints are 1-DoF).
    /// Sets each geared joint's armature to its reflected rotor inertia.
    pub fn bind(self, mut model: Model, source: &str) -> Result<Robot, ModelError> {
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
            // A config built in code has not been through `validate_values`.
            check_drive(a)
                .map_err(|(f, reason)| err(format!("actuators[{k}] ({}).{f}", a.joint), reason))?;
            model.set_armature(id, a.armature());
        }
        debug_assert!(model.frames.iter().any(|f| f.kind == FrameKind::Body));
        Ok(Robot { config: self, model, foot_frames, v_index, q_index })
    }
}

impl Robot {
    /// Each leg's standing posture: `[walking] posture`, or [`DEFAULT_POSTURE`].
    pub fn posture(&self) -> [f64; 3] {
        self.config.walking.posture.unwrap_or(DEFAULT_POSTURE)
    }

    /// The standing posture in actuator order, for a robot of three
    /// actuators per leg (abduction, hip, knee, right leg first).
    pub fn posture_joints(&self) -> Vec<f64> {
        let p = self.posture();
        (0..self.config.actuators.len()).map(|k| p[k % 3]).collect()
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

/// Exactly one drive, with sane figures; on error the field (below the
/// actuator) and the reason.
fn check_drive(a: &Actuator) -> Result<(), (&'static str, String)> {
    let positive = |f: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err((f, format!("{v} must be finite and > 0")))
        }
    };
    let non_negative = |f: &'static str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err((f, format!("{v} must be finite and ≥ 0")))
        }
    };
    match a.try_kind().map_err(|reason| ("sea/geared", reason.to_owned()))? {
        ActuatorKind::Sea(sea) => {
            positive("sea.stiffness", sea.stiffness)?;
            positive("sea.rotor_inertia", sea.rotor_inertia)?;
            non_negative("sea.damping", sea.damping)?;
            non_negative("sea.friction", sea.friction)?;
            non_negative("sea.spring_damping", sea.spring_damping)
        }
        ActuatorKind::Geared(g) => {
            positive("geared.gear_ratio", g.gear_ratio)?;
            non_negative("geared.rotor_inertia", g.rotor_inertia)?;
            non_negative("geared.friction", g.friction)?;
            non_negative("geared.damping", g.damping)?;
            let reflected = g.reflected_inertia();
            if reflected.is_finite() {
                Ok(())
            } else {
                Err(("geared", format!("the reflected inertia N² J = {reflected} must be finite")))
            }
        }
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

    fn hume_text() -> String {
        std::fs::read_to_string(hume_dir().join("hume.toml")).unwrap()
    }

    /// Hume's TOML with the right knee's drive line replaced by `drive`.
    fn with_knee_drive(drive: &str) -> String {
        let knee_sea =
            "sea = { stiffness = 415.0, rotor_inertia = 0.0873, damping = 1.0, friction = 0.5 }";
        let text = hume_text();
        assert_eq!(text.matches(knee_sea).count(), 1, "hume.toml's right knee line changed");
        text.replacen(knee_sea, drive, 1)
    }

    const KNEE_GEARED: &str =
        "geared = { gear_ratio = 50.0, rotor_inertia = 6.0e-5, friction = 0.8, damping = 0.1 }";

    #[test]
    fn hume_config_binds_to_its_urdf() {
        let robot = Robot::load(hume_dir().join("hume.toml")).unwrap();
        assert_eq!(robot.config.actuators.len(), 6);
        // Pinocchio's order puts the left leg first (joint names sort l_ < r_),
        // while the actuator order is right leg first.
        assert_eq!(robot.v_index, [9, 10, 11, 6, 7, 8]);
        assert!((robot.model.total_mass() - 23.3612).abs() < 1e-9);
        // Every Hume actuator is a SEA, read as before, and adds no armature.
        let hip = &robot.config.actuators[1];
        let expected = Sea {
            stiffness: 360.0,
            rotor_inertia: 0.0873,
            damping: 1.0,
            friction: 0.5,
            spring_damping: 0.0,
        };
        assert_eq!(hip.kind(), ActuatorKind::Sea(&expected));
        for a in &robot.config.actuators {
            assert!(matches!(a.kind(), ActuatorKind::Sea(_)) && a.geared.is_none(), "{}", a.joint);
            assert_eq!(a.armature(), 0.0);
        }
        assert!(robot.model.armature().iter().all(|&x| x == 0.0));
        // Serialized and read back, the config is the same and names no `geared`.
        let text = toml::to_string(&robot.config).unwrap();
        assert!(!text.contains("geared"), "{text}");
        let back = RobotConfig::from_toml_str(&text, "back.toml").unwrap();
        assert_eq!(back, robot.config);
    }

    /// A geared knee among SEAs: parsed, and bound as the knee's armature
    /// `N² J` on the mass matrix's diagonal (exactly: the URDF's `M` plus
    /// `diag(armature)`, to rounding).
    #[test]
    fn a_geared_actuator_parses_and_binds_as_armature() {
        let cfg = RobotConfig::from_toml_str(&with_knee_drive(KNEE_GEARED), "x.toml").unwrap();
        let knee = cfg.actuators[2].clone();
        let geared =
            Geared { gear_ratio: 50.0, rotor_inertia: 6.0e-5, friction: 0.8, damping: 0.1 };
        assert_eq!(knee.kind(), ActuatorKind::Geared(&geared));
        assert!(knee.sea.is_none());
        assert!((knee.armature() - 0.15).abs() <= 1e-15, "{}", knee.armature());
        // Friction and damping default to 0.
        let bare = with_knee_drive("geared = { gear_ratio = 9.0, rotor_inertia = 1.0e-4 }");
        let cfg_bare = RobotConfig::from_toml_str(&bare, "x.toml").unwrap();
        let g = cfg_bare.actuators[2].geared.as_ref().unwrap();
        assert_eq!((g.friction, g.damping), (0.0, 0.0));

        let model = crate::urdf::model_from_urdf_file(hume_dir().join("hume.urdf")).unwrap();
        let robot = cfg.bind(model.clone(), "x.toml").unwrap();
        let iv = robot.v_index[2];
        for (k, &arm) in robot.model.armature().iter().enumerate() {
            assert_eq!(arm, if k == iv { knee.armature() } else { 0.0 }, "dof {k}");
        }
        let q = crate::configuration::neutral(&model);
        let mut data = crate::Data::new(&model);
        let plain = crate::dynamics::crba(&model, &mut data, &q).clone();
        let mut data = crate::Data::new(&robot.model);
        let with = crate::dynamics::crba(&robot.model, &mut data, &q).clone();
        let mut expected = plain.clone();
        expected[(iv, iv)] += 0.15;
        assert!((with - expected).amax() <= 1e-12 * plain.amax());
    }

    #[test]
    fn a_drive_must_be_exactly_one_of_sea_and_geared() {
        let err = |text: &str| RobotConfig::from_toml_str(text, "x.toml").unwrap_err().to_string();
        let neither = err(&with_knee_drive(""));
        assert_eq!(
            neither,
            "x.toml: actuators[2] (r_knee).sea/geared: neither is given; an actuator is either \
             `sea = { … }` (series elastic) or `geared = { … }` (rigid gearbox)"
        );
        let both = err(&with_knee_drive(&format!(
            "sea = {{ stiffness = 415.0, rotor_inertia = 0.0873 }}\n{KNEE_GEARED}"
        )));
        assert!(
            both.starts_with("x.toml: actuators[2] (r_knee).sea/geared: both are given;"),
            "{both}"
        );
        // A config built in code is checked when it is bound.
        let mut cfg = RobotConfig::from_toml_str(&hume_text(), "x.toml").unwrap();
        cfg.actuators[4].sea = None;
        let model = crate::urdf::model_from_urdf_file(hume_dir().join("hume.urdf")).unwrap();
        let e = cfg.bind(model, "code").unwrap_err().to_string();
        assert!(e.starts_with("code: actuators[4] (l_hip).sea/geared: neither is given;"), "{e}");
    }

    #[test]
    fn bad_geared_figures_name_the_field() {
        let err = |drive: &str| {
            RobotConfig::from_toml_str(&with_knee_drive(drive), "x.toml").unwrap_err().to_string()
        };
        let cases = [
            (
                "gear_ratio = -50.0, rotor_inertia = 6.0e-5",
                "gear_ratio: -50 must be finite and > 0",
            ),
            ("gear_ratio = 0.0, rotor_inertia = 6.0e-5", "gear_ratio: 0 must be finite and > 0"),
            ("gear_ratio = 50.0, rotor_inertia = -1.0", "rotor_inertia: -1 must be finite and ≥ 0"),
            (
                "gear_ratio = 50.0, rotor_inertia = 6.0e-5, friction = -0.8",
                "friction: -0.8 must be finite and ≥ 0",
            ),
            (
                "gear_ratio = 50.0, rotor_inertia = 6.0e-5, damping = -0.1",
                "damping: -0.1 must be finite and ≥ 0",
            ),
            ("gear_ratio = 50.0, rotor_inertia = nan", "rotor_inertia: NaN must be finite and ≥ 0"),
        ];
        for (fields, reason) in cases {
            let e = err(&format!("geared = {{ {fields} }}"));
            assert_eq!(e, format!("x.toml: actuators[2] (r_knee).geared.{reason}"), "{fields}");
        }
        let e = err("geared = { gear_ratio = 1.0e200, rotor_inertia = 1.0e10 }");
        assert!(
            e.starts_with("x.toml: actuators[2] (r_knee).geared: the reflected inertia"),
            "{e}"
        );
        // A missing or unknown key is the TOML reader's error, with its line.
        let e = err("geared = { rotor_inertia = 6.0e-5 }");
        assert!(e.contains("x.toml: line") && e.contains("gear_ratio"), "{e}");
        let e = err("geared = { gear_ratio = 50.0, rotor_inertia = 6.0e-5, stiffness = 1.0 }");
        assert!(e.contains("x.toml: line") && e.contains("stiffness"), "{e}");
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
        let e = RobotConfig::from_toml_str(&format!("bogus = 1\n{text}"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml: line") && e.contains("bogus"), "{e}");
        let e = RobotConfig::from_toml_str(
            &text.replace("com_height = 0.85", "com_height = -1"),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(e, "x.toml: walking.com_height: -1 must be finite and > 0");
        let e =
            RobotConfig::from_toml_str(&text.replace("[walking]", "[walking]\nlift = 1"), "x.toml")
                .unwrap_err()
                .to_string();
        assert!(e.contains("x.toml: line") && e.contains("lift"), "{e}");
        let model = crate::urdf::model_from_urdf_file(hume_dir().join("hume.urdf")).unwrap();
        let cfg =
            RobotConfig::from_toml_str(&text.replacen("\"r_foot\"", "\"nowhere\"", 1), "x.toml")
                .unwrap();
        let e = cfg.bind(model, "x.toml").unwrap_err().to_string();
        assert_eq!(e, "x.toml: feet.right: no frame \"nowhere\" in the URDF");
    }
}
