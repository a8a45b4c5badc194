//! Point-foot bipeds from a few figures: `pointfoot robot generate` writes
//! each as URDF + robot TOML, with a walking scenario. Neither names a
//! walking figure: the gait, the gains, the start-up and the simulated
//! harness and contact are scaled from the model, as for any robot that
//! gives no `[walking]` and `[simulation]` of its own.
//!
//! Every biped has Hume's topology: a torso whose origin is on the hip line,
//! and per leg an abduction joint (about x), a hip and a knee (about y), and
//! a point foot at the shank's tip. Its figures are its mass, its leg length
//! L (thigh + shank), the thigh's share of L, the hip width, and the mass
//! and CoM distribution over the links. Actuators are SEAs or rigid geared
//! drives.
//!
//! The description is dynamically similar (Froude scaling) to the paper's
//! Hume: lengths in units of L, masses in units of the robot's mass M,
//! torques in MgL, stiffnesses in MgL per radian, times in √(L/g). The
//! dimensionless numbers below are Hume's own figures in those units (its L
//! is 0.8975 m, its M 23.37 kg); a robot generated at Hume's size and mass
//! is Hume to within rounding, and so are the figures scaled from it.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

/// What a generated biped is made of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BipedSpec {
    pub name: String,
    /// Total mass, kg.
    pub mass: f64,
    /// Thigh + shank, m.
    pub leg_length: f64,
    /// The thigh's share of the leg length.
    pub thigh_share: f64,
    /// Distance between the two abduction joints, m.
    pub hip_width: f64,
    /// Shares of the mass: the torso, and per leg the abduction link, the
    /// thigh and the shank (they sum to 1).
    pub torso_share: f64,
    pub hip_share: f64,
    pub thigh_share_of_mass: f64,
    pub shank_share: f64,
    /// Where the thigh's and the shank's CoMs sit along them, from the
    /// proximal joint, as a share of their length.
    pub thigh_com: f64,
    pub shank_com: f64,
    pub actuator: ActuatorSpec,
}

/// The drive of every joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ActuatorSpec {
    /// Series elastic actuators, Hume's spring stiffness in units of MgL.
    Sea,
    /// A rigid gearbox of this ratio.
    Geared { gear_ratio: f64 },
}

impl Default for BipedSpec {
    /// Hume's figures.
    fn default() -> Self {
        BipedSpec {
            name: "biped".into(),
            mass: 23.37,
            leg_length: 0.8975,
            thigh_share: 0.5097,
            hip_width: 0.2794,
            torso_share: 0.5398,
            hip_share: 0.0927,
            thigh_share_of_mass: 0.1284,
            shank_share: 0.0090,
            thigh_com: 0.35,
            shank_com: 0.70,
            actuator: ActuatorSpec::Sea,
        }
    }
}

/// Why a spec cannot be built.
#[derive(Debug, thiserror::Error)]
#[error("biped spec field `{field}`: {reason}")]
pub struct SpecError {
    pub field: &'static str,
    pub reason: String,
}

fn check(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), SpecError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SpecError { field, reason: format!("{v} must be in [{lo}, {hi}]") })
    }
}

const G: f64 = 9.81;

impl BipedSpec {
    pub fn validate(&self) -> Result<(), SpecError> {
        check("mass", self.mass, 0.5, 500.0)?;
        check("leg_length", self.leg_length, 0.1, 3.0)?;
        check("thigh_share", self.thigh_share, 0.3, 0.7)?;
        check("hip_width", self.hip_width, 0.05 * self.leg_length, 1.0 * self.leg_length)?;
        for (field, v) in [
            ("torso_share", self.torso_share),
            ("hip_share", self.hip_share),
            ("thigh_share_of_mass", self.thigh_share_of_mass),
            ("shank_share", self.shank_share),
        ] {
            check(field, v, 0.001, 0.95)?;
        }
        let sum =
            self.torso_share + 2.0 * (self.hip_share + self.thigh_share_of_mass + self.shank_share);
        if (sum - 1.0).abs() > 1e-6 {
            return Err(SpecError {
                field: "torso_share",
                reason: format!("the mass shares sum to {sum}, not 1 (torso + 2 × each leg link)"),
            });
        }
        check("thigh_com", self.thigh_com, 0.05, 0.95)?;
        check("shank_com", self.shank_com, 0.05, 0.95)?;
        if let ActuatorSpec::Geared { gear_ratio } = self.actuator {
            check("actuator.gear_ratio", gear_ratio, 1.0, 500.0)?;
        }
        Ok(())
    }

    fn l(&self) -> f64 {
        self.leg_length
    }
    /// Time unit √(L/g), s.
    fn time(&self) -> f64 {
        (self.l() / G).sqrt()
    }
    /// Torque unit MgL, N·m.
    fn torque(&self) -> f64 {
        self.mass * G * self.l()
    }

    /// The URDF.
    pub fn urdf(&self) -> String {
        let (m, l) = (self.mass, self.l());
        let (lt, ls) = (self.thigh_share * l, (1.0 - self.thigh_share) * l);
        let drop = 0.0394 * l; // abduction axis to hip axis
        let torso = m * self.torso_share;
        // The torso as a box of depth 0.14 L, width the hip width, height 0.49 L.
        let (d, w, h) = (0.14 * l, self.hip_width, 0.49 * l);
        let mut s = String::new();
        let _ = write!(
            s,
            "<?xml version=\"1.0\"?>\n<!-- Generated by `pointfoot robot generate`: a point-foot biped of {m} kg\n     with {l} m legs (server/src/generate.rs). Frames as Hume's: torso origin\n     on the hip line, x forward, y left, z up. -->\n<robot name=\"{name}\">\n  <link name=\"torso\">\n    <inertial>\n      <origin xyz=\"0 0 {cz}\" rpy=\"0 0 0\"/>\n      <mass value=\"{torso}\"/>\n      <inertia ixx=\"{ixx}\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/>\n    </inertial>\n  </link>\n",
            name = self.name,
            cz = f(0.251 * l),
            torso = f(torso),
            ixx = f(torso * (w * w + h * h) / 12.0),
            iyy = f(torso * (d * d + h * h) / 12.0),
            izz = f(torso * (d * d + w * w) / 12.0),
        );
        let limits = self.limits();
        for (side, sign) in [("r", -1.0), ("l", 1.0)] {
            let mh = m * self.hip_share;
            let mt = m * self.thigh_share_of_mass;
            let ms = m * self.shank_share;
            let it = 0.0613 * mt * lt * lt;
            let is = ms * ls * ls / 12.0;
            let ih = mh * (0.068 * l) * (0.068 * l);
            let _ = write!(
                s,
                "  <joint name=\"{side}_abduction\" type=\"revolute\">\n    <parent link=\"torso\"/>\n    <child link=\"{side}_abduction_link\"/>\n    <origin xyz=\"0 {y} 0\" rpy=\"0 0 0\"/>\n    <axis xyz=\"1 0 0\"/>\n    <limit lower=\"-0.872665\" upper=\"0.872665\" effort=\"{ea}\" velocity=\"{v}\"/>\n  </joint>\n  <link name=\"{side}_abduction_link\">\n    <inertial>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"{mh}\"/>\n      <inertia ixx=\"{ih}\" ixy=\"0\" ixz=\"0\" iyy=\"{ih}\" iyz=\"0\" izz=\"{ih}\"/>\n    </inertial>\n  </link>\n  <joint name=\"{side}_hip\" type=\"revolute\">\n    <parent link=\"{side}_abduction_link\"/>\n    <child link=\"{side}_thigh\"/>\n    <origin xyz=\"0 0 {dz}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"-1.745329\" upper=\"1.745329\" effort=\"{el}\" velocity=\"{v}\"/>\n  </joint>\n  <link name=\"{side}_thigh\">\n    <inertial>\n      <origin xyz=\"0 0 {tc}\" rpy=\"0 0 0\"/>\n      <mass value=\"{mt}\"/>\n      <inertia ixx=\"{it}\" ixy=\"0\" ixz=\"0\" iyy=\"{it}\" iyz=\"0\" izz=\"{itz}\"/>\n    </inertial>\n  </link>\n  <joint name=\"{side}_knee\" type=\"revolute\">\n    <parent link=\"{side}_thigh\"/>\n    <child link=\"{side}_shank\"/>\n    <origin xyz=\"0 0 {kz}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 1 0\"/>\n    <limit lower=\"-0.349066\" upper=\"3.490659\" effort=\"{el}\" velocity=\"{v}\"/>\n  </joint>\n  <link name=\"{side}_shank\">\n    <inertial>\n      <origin xyz=\"0 0 {sc}\" rpy=\"0 0 0\"/>\n      <mass value=\"{ms}\"/>\n      <inertia ixx=\"{is}\" ixy=\"0\" ixz=\"0\" iyy=\"{is}\" iyz=\"0\" izz=\"{isz}\"/>\n    </inertial>\n  </link>\n  <joint name=\"{side}_foot_joint\" type=\"fixed\">\n    <parent link=\"{side}_shank\"/>\n    <child link=\"{side}_foot\"/>\n    <origin xyz=\"0 0 {fz}\" rpy=\"0 0 0\"/>\n  </joint>\n  <link name=\"{side}_foot\"/>\n",
                y = f(sign * 0.5 * self.hip_width),
                ea = f(limits[0]),
                el = f(limits[1]),
                v = f(limits[2]),
                mh = f(mh),
                ih = f(ih),
                dz = f(-drop),
                tc = f(-self.thigh_com * lt),
                mt = f(mt),
                it = f(it),
                itz = f(0.1 * it),
                kz = f(-lt),
                sc = f(-self.shank_com * ls),
                ms = f(ms),
                is = f(is),
                isz = f(0.01 * is),
                fz = f(-ls),
            );
        }
        s.push_str("</robot>\n");
        s
    }

    /// [abduction torque limit, hip/knee torque limit, velocity limit].
    fn limits(&self) -> [f64; 3] {
        [0.243 * self.torque(), 0.730 * self.torque(), 3.63 / self.time()]
    }

    /// The robot TOML (next to `<name>.urdf`).
    pub fn robot_toml(&self) -> String {
        let (tq, ml2) = (self.torque(), self.mass * self.l() * self.l());
        let rate = 1.0 / self.time();
        let [ea, el, v] = self.limits();
        let mut s = format!(
            "# Generated by `pointfoot robot generate` (server/src/generate.rs).\nname = \"{}\"\nurdf = \"{}.urdf\"\n\n[feet]\nright = \"r_foot\"\nleft = \"l_foot\"\nradius = {}\n",
            self.name,
            self.name,
            f(0.0279 * self.l())
        );
        for side in ["r", "l"] {
            for (joint, limits, torque, inertia) in [
                ("abduction", [-0.872665, 0.872665], ea, 0.00722),
                ("hip", [-1.745329, 1.745329], el, 0.00464),
                ("knee", [-0.349066, 3.490659], el, 0.00464),
            ] {
                // Both drives reflect the same inertia to the joint (a SEA's
                // rotor behind its spring, a gearbox's as N²J) and lose the
                // same damping and friction.
                let losses =
                    format!("damping = {}, friction = {}", f(0.0161 * ml2 * rate), f(0.00243 * tq));
                let drive = match self.actuator {
                    ActuatorSpec::Sea => format!(
                        "sea = {{ stiffness = {}, rotor_inertia = {}, {losses} }}",
                        f(1.95 * tq),
                        f(inertia * ml2),
                    ),
                    ActuatorSpec::Geared { gear_ratio } => format!(
                        "geared = {{ gear_ratio = {}, rotor_inertia = {}, {losses} }}",
                        f(gear_ratio),
                        f(inertia * ml2 / (gear_ratio * gear_ratio)),
                    ),
                };
                let _ = write!(
                    s,
                    "\n[[actuators]]\njoint = \"{side}_{joint}\"\nposition_limits = [{}, {}]\nvelocity_limit = {}\ntorque_limit = {}\n{drive}\n",
                    limits[0],
                    limits[1],
                    f(v),
                    f(torque)
                );
            }
        }
        s
    }

    /// A walking scenario for the robot (`robot = "<name>.toml"`, flat
    /// ground, stepping in place). It names no figure of the robot's: the
    /// gait, the gains, the start-up and the simulated harness and contact
    /// are scaled from the model by the controller and the bridge
    /// (`pointfoot_control::tuning`, `BridgeConfig::for_robot`), as they
    /// are for any robot TOML without `[walking]` and `[simulation]` tables.
    pub fn scenario(&self, steps: u64, seed: u64) -> String {
        format!(
            "# Generated by `pointfoot robot generate`: {name} stepping in place on flat\n# ground, with the figures scaled from its model (no [gait], [controller] or\n# [bridge] needed; any given here would override them).\nrobot = \"{name}.toml\"\nsteps = {steps}\nseed = {seed}\n\n[goal]\npoint = [0.0, 0.0]\n",
            name = self.name,
        )
    }

    /// Writes `<name>.urdf`, `<name>.toml` and `<name>.walk.toml` (a
    /// scenario of `steps` steps, seed 1) into `dir`; returns the robot
    /// TOML's path.
    pub fn write(&self, dir: &std::path::Path, steps: u64) -> std::io::Result<std::path::PathBuf> {
        for (ext, text) in [
            ("urdf", self.urdf()),
            ("toml", self.robot_toml()),
            ("walk.toml", self.scenario(steps, 1)),
        ] {
            let path = dir.join(format!("{}.{ext}", self.name));
            std::fs::write(&path, text).map_err(|e| {
                std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
            })?;
        }
        Ok(dir.join(format!("{}.toml", self.name)))
    }

    /// A random biped: mass 1–60 kg, legs 0.2–1.0 m, hip width 0.2–0.45 L,
    /// the mass shares and link CoMs varied around Hume's; SEAs or geared
    /// drives by `geared`.
    pub fn random(name: &str, rng: &mut impl rand::Rng, geared: bool) -> Self {
        let leg_length = rng.random_range(0.2..=1.0);
        let mass = (rng.random_range(1f64.ln()..=60f64.ln())).exp();
        let torso_share = rng.random_range(0.45..=0.65);
        let leg = (1.0 - torso_share) / 2.0;
        let (a, b) = (rng.random_range(0.25..=0.45), rng.random_range(0.02..=0.10));
        let spec = BipedSpec {
            name: name.into(),
            mass,
            leg_length,
            thigh_share: rng.random_range(0.45..=0.55),
            hip_width: rng.random_range(0.2..=0.45) * leg_length,
            torso_share,
            hip_share: leg * a,
            thigh_share_of_mass: leg * (1.0 - a - b),
            shank_share: leg * b,
            thigh_com: rng.random_range(0.3..=0.45),
            shank_com: rng.random_range(0.4..=0.7),
            actuator: if geared {
                ActuatorSpec::Geared { gear_ratio: rng.random_range(10.0..=50.0) }
            } else {
                ActuatorSpec::Sea
            },
        };
        debug_assert!(spec.validate().is_ok(), "{spec:?}");
        spec
    }
}

/// A figure for the generated text: 6 significant digits.
fn f(v: f64) -> String {
    let s = format!("{v:.6e}");
    let parsed: f64 = s.parse().unwrap_or(v);
    format!("{parsed}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use pointfoot_model::config::Robot;

    /// Writes `spec` into a fresh directory and loads it as the server would.
    fn load(spec: &BipedSpec) -> (Robot, std::path::PathBuf) {
        let dir = std::env::temp_dir().join(format!(
            "pointfoot-generate-{}-{}",
            std::process::id(),
            spec.name
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let robot = Robot::load(spec.write(&dir, 10).unwrap()).unwrap();
        (robot, dir)
    }

    /// The description is what the spec says: total mass (to the 6 digits
    /// written), leg length from the hip axis to the foot, hip width, and a
    /// geared robot's armature N²J.
    #[test]
    fn a_generated_biped_has_the_figures_it_was_asked_for() {
        let spec = BipedSpec {
            name: "check".into(),
            mass: 7.5,
            leg_length: 0.42,
            hip_width: 0.15,
            actuator: ActuatorSpec::Geared { gear_ratio: 25.0 },
            ..BipedSpec::default()
        };
        spec.validate().unwrap();
        let (robot, _) = load(&spec);
        assert!((robot.model.total_mass() - 7.5).abs() < 1e-4, "{}", robot.model.total_mass());
        let model = &robot.model;
        let mut data = pointfoot_model::Data::new(model);
        let q = pointfoot_model::configuration::neutral(model);
        pointfoot_model::dynamics::forward_kinematics(model, &mut data, &q);
        let feet = robot
            .foot_frames
            .map(|f| pointfoot_model::dynamics::frame_placement(model, &data, f).translation);
        let drop = 0.0394 * 0.42;
        for foot in feet {
            assert!((foot.z + drop + 0.42).abs() < 1e-6, "{foot:?}");
        }
        assert!(((feet[1].y - feet[0].y) - 0.15).abs() < 1e-6);
        let knee = &robot.config.actuators[2];
        let expected = 0.00464 * 7.5 * 0.42 * 0.42;
        assert!((knee.armature() - expected).abs() < 1e-6 * expected, "{}", knee.armature());
    }

    /// At Hume's size and mass the generated biped is Hume to the model's
    /// eye (mass, leg, hips, each drive's figures), so the figures scaled
    /// from it are Hume's (to the 0.5 % rounding of the dimensionless table,
    /// `pointfoot_control::tuning`), its own and its simulator's.
    #[test]
    fn at_humes_size_the_generated_biped_walks_with_humes_figures() {
        use pointfoot_bridge::BridgeConfig;
        use pointfoot_control::tuning::Tuning;
        let (robot, _) = load(&BipedSpec { name: "hume-like".into(), ..BipedSpec::default() });
        let hume = crate::config::ServeConfig::default().load_robot().unwrap();
        let (d, h) = (robot.dimensions().unwrap(), hume.dimensions().unwrap());
        let close = |what: &str, a: f64, b: f64| {
            assert!((a / b - 1.0).abs() < 5e-3, "{what}: generated {a}, Hume {b}");
        };
        close("mass", d.mass, h.mass);
        close("leg_length", d.leg_length, h.leg_length);
        close("hip_width", d.hip_width, h.hip_width);
        let (t, th) = (Tuning::for_robot(&robot).unwrap(), Tuning::for_robot(&hume).unwrap());
        close("lift_height", t.gait.lift_height, th.gait.lift_height);
        close("step time", t.gait.step_time(), th.gait.step_time());
        close("width_target", t.gait.width_target, th.gait.width_target);
        close("com_height", t.com_height, th.com_height);
        let (b, bh) =
            (BridgeConfig::for_robot(&robot).unwrap(), BridgeConfig::for_robot(&hume).unwrap());
        close("contact_threshold", b.sensors.contact_threshold, bh.sensors.contact_threshold);
        close("contact.stiffness", b.contact.stiffness, bh.contact.stiffness);
        close("harness.anchor", b.harness.anchor[2], bh.harness.anchor[2]);
        // The scenario names none of them.
        let s: toml::Table = toml::from_str(&BipedSpec::default().scenario(10, 1)).unwrap();
        for key in ["gait", "controller", "planner", "bridge", "com_height", "start_time"] {
            assert!(!s.contains_key(key), "{key}");
        }
    }

    #[test]
    fn bad_specs_name_their_field() {
        for (spec, field) in [
            (BipedSpec { mass: -1.0, ..BipedSpec::default() }, "mass"),
            (BipedSpec { leg_length: f64::NAN, ..BipedSpec::default() }, "leg_length"),
            (BipedSpec { torso_share: 0.7, ..BipedSpec::default() }, "torso_share"),
            (
                BipedSpec {
                    actuator: ActuatorSpec::Geared { gear_ratio: 0.0 },
                    ..BipedSpec::default()
                },
                "actuator.gear_ratio",
            ),
        ] {
            let e = spec.validate().unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }

    /// Every random biped can stand for its start: the start-up posture
    /// (both feet under the CoM fore and aft, the first stance foot the
    /// weight shift outside it) is found, whatever its proportions.
    /// Oracle: forward kinematics of the posture found, to 0.1 mm.
    #[test]
    fn every_random_biped_finds_its_start_posture() {
        use pointfoot_control::tuning::Tuning;
        use pointfoot_control::walking::posture::{com_and_feet, start_posture};
        use pointfoot_plugins::Side;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        for k in 0..20 {
            let spec = BipedSpec::random(&format!("start{k}"), &mut rng, k % 2 == 1);
            let (robot, _) = load(&spec);
            let offset = Tuning::for_robot(&robot).unwrap().gait.start_offset;
            let p = start_posture(&robot, robot.posture(), Side::Right, offset)
                .unwrap_or_else(|| panic!("{spec:?}: no start posture"));
            let (com, feet) = com_and_feet(&robot, &p);
            assert!((com.x - feet[0].x).abs() < 1e-4 && (com.x - feet[1].x).abs() < 1e-4);
            assert!((com.y - offset - feet[0].y).abs() < 1e-4, "{} {}", com.y, feet[0].y);
        }
    }

    /// Random bipeds stay inside the ranges the issue names and validate.
    #[test]
    fn random_bipeds_span_the_ranges() {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        for k in 0..200 {
            let s = BipedSpec::random(&format!("r{k}"), &mut rng, k % 2 == 0);
            s.validate().unwrap();
            assert!((1.0..=60.0).contains(&s.mass) && (0.2..=1.0).contains(&s.leg_length));
        }
    }
}
