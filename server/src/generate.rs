//! Point-foot bipeds from a few figures: `pointfoot robot generate` writes
//! each as URDF + robot TOML, with a walking scenario whose robot-specific
//! figures (gait, gains, start-up, simulated harness and contact) are
//! derived from its size and mass.
//!
//! Every biped has Hume's topology: a torso whose origin is on the hip line,
//! and per leg an abduction joint (about x), a hip and a knee (about y), and
//! a point foot at the shank's tip. Its figures are its mass, its leg length
//! L (thigh + shank), the thigh's share of L, the hip width, and the mass
//! and CoM distribution over the links. Actuators are SEAs or rigid geared
//! drives.
//!
//! The derived figures are dynamically similar (Froude scaling) to the
//! walking of the paper's Hume: lengths in units of L, times in units of
//! √(L/g), masses in units of the robot's mass M, so forces go with Mg,
//! torques with MgL, stiffnesses with MgL per radian. The dimensionless
//! numbers below are Hume's own figures in those units (its L is 0.8975 m,
//! its M 23.37 kg); a robot generated at Hume's size and mass gets back
//! Hume's gait to within rounding.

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

/// The start-up posture's hip and knee angles, rad (scale-free).
const POSTURE: [f64; 2] = [-0.436, 0.96];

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
    /// ground, stepping in place): the gait, the controller's gains and the
    /// simulated harness, contact and sensors in the robot's units.
    pub fn scenario(&self, steps: u64, seed: u64) -> String {
        let (l, m, t) = (self.l(), self.mass, self.time());
        let (mg, tq, ml2, rate) = (m * G, self.torque(), m * l * l, 1.0 / t);
        let v = (G * l).sqrt();
        // The walk's width and the start's weight shift go with the hips.
        let w = self.hip_width;
        let hz = 1.0 / t; // frequencies in units of √(g/L), as Hz
        let pair = |a: f64, b: f64| format!("[{}, {}]", f(a), f(b));
        let mut s = format!(
            "# Generated by `pointfoot robot generate`: {name} stepping in place on flat\n# ground; every figure below is Hume's in the robot's units (server/src/generate.rs).\nrobot = \"{name}.toml\"\nsteps = {steps}\nseed = {seed}\nstart_time = {st}\ncom_height = {ch}\n\n[goal]\npoint = [0.0, 0.0]\n\n[gait]\n",
            name = self.name,
            st = f(6.61 * t),
            ch = f(0.947 * l),
        );
        for (k, val) in [
            ("t_reversal", pair(0.793 * t, 0.826 * t)),
            ("dual_support", f(0.0661 * t)),
            ("transition", f(0.0992 * t)),
            ("lift", f(0.496 * t)),
            ("land", f(0.595 * t)),
            ("lift_height", f(0.0557 * l)),
            ("replan_until", f(0.198 * t)),
            ("replan_deviation", f(0.0674 * v)),
            ("landing_timeout", f(0.264 * t)),
            ("landing_depth", f(0.0111 * l)),
            ("touchdown_speed", f(0.0169 * v)),
            ("width_bias", f(0.0334 * l)),
            ("width_target", f(1.074 * w)),
            ("step_x", pair(-0.446 * l, 0.446 * l)),
            ("step_y", pair(0.358 * w, 0.669 * l)),
            ("handover", f(1.653 * t)),
            ("height_rise", f(3.306 * t)),
            ("start_offset", f(0.2505 * w)),
            ("release", f(0.331 * t)),
            ("max_lean", f(0.669 * l)),
            // A fixed outward bias gives a SEA robot its walk width; the
            // steering towards `width_target` is for stiff drives, which walk
            // too wide without it (docs/walking.md). On SEA robots it made the
            // first steps fail at some sizes (the family of "Generated robots").
            ("width_gain", f(if self.actuator == ActuatorSpec::Sea { 0.0 } else { 0.03 })),
            ("startup_frequency", f(0.9075 * hz)),
        ] {
            let _ = writeln!(s, "{k} = {val}");
        }
        // The goal bias's saturation is a length too.
        let _ = write!(
            s,
            "\n[planner]\nkind = \"newton\"\nparams = {{ goal_saturation = {} }}\n",
            pair(0.0891 * l, 0.0223 * l)
        );
        let k3 = rate * rate * rate;
        let _ = write!(
            s,
            "\n[controller]\nkind = \"wbosc\"\nparams = {{ height_frequency = {hf}, orientation_frequency = {hf}, yaw_frequency = {hf}, foot_frequency = {ff}, height_ki = {k20}, pitch_ki = {k20}, roll_ki = {k2}, yaw_ki = {k2}, foot_ki = {k10} }}\n",
            hf = f(0.549 * hz),
            ff = f(2.42 * hz),
            k20 = f(0.554 * k3),
            k2 = f(0.0554 * k3),
            k10 = f(0.277 * k3),
        );
        let _ = write!(
            s,
            "\n[bridge.harness]\nanchor = [0.0, 0.0, {z}]\nrope_height = {rope}\nheld_stiffness = {hs}\nheld_damping = {hd}\nheld_rotational_stiffness = {hrs}\nheld_rotational_damping = {hrd}\nrope_stiffness = {rs}\nrope_damping = {rd}\nlower_speed = {ls}\n\n[bridge.initial]\nbase_position = [0.0, 0.0, {z}]\njoints = [0.0, {hip}, {knee}, 0.0, {hip}, {knee}]\n\n[bridge.sensors]\ncontact_threshold = {ct}\ntorque_noise = {tn}\n\n[bridge.actuators]\nsafe_damping = {sd}\n\n[bridge.physics]\nstop_stiffness = {ss}\nstop_damping = {sdp}\n\n[bridge.contact]\nstiffness = {cs}\ntangential_stiffness = {cts}\ntangential_damping = {ctd}\n",
            z = f(1.114 * l),
            rope = f(0.669 * l),
            hs = f(78.3 * mg / l),
            hd = f(12.94 * m * rate),
            hrs = f(9.72 * tq),
            hrd = f(1.607 * ml2 * rate),
            rs = f(19.57 * mg / l),
            rd = f(5.18 * m * rate),
            ls = f(0.0337 * v),
            hip = POSTURE[0],
            knee = POSTURE[1],
            ct = f(0.0872 * mg),
            tn = f(2.43e-4 * tq),
            sd = f(0.1286 * ml2 * rate),
            ss = f(9.72 * tq),
            sdp = f(0.3215 * ml2 * rate),
            cs = f(18535.0 * mg / l.powf(1.5)),
            cts = f(391.0 * mg / l),
            ctd = f(3.88 * m * rate),
        );
        s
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
        std::fs::write(dir.join(format!("{}.urdf", spec.name)), spec.urdf()).unwrap();
        std::fs::write(dir.join(format!("{}.toml", spec.name)), spec.robot_toml()).unwrap();
        let robot = Robot::load(dir.join(format!("{}.toml", spec.name))).unwrap();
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

    /// At Hume's size and mass the derived figures are Hume's (to the
    /// rounding of the dimensionless numbers, 0.5 %).
    #[test]
    fn at_humes_size_the_derived_figures_are_humes() {
        let s: toml::Table = toml::from_str(&BipedSpec::default().scenario(10, 1)).unwrap();
        let gait = s["gait"].as_table().unwrap();
        let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap();
        for (key, hume) in [
            ("lift", 0.15),
            ("land", 0.18),
            ("lift_height", 0.05),
            ("handover", 0.5),
            ("startup_frequency", 3.0),
            ("width_target", 0.3),
        ] {
            let v = num(&gait[key]);
            assert!((v / hume - 1.0).abs() < 5e-3, "{key}: {v} against {hume}");
        }
        let t = gait["t_reversal"].as_array().unwrap();
        assert!((num(&t[0]) / 0.24 - 1.0).abs() < 5e-3);
        assert!((num(&s["com_height"]) / 0.85 - 1.0).abs() < 5e-3);
        let ct = num(&s["bridge"]["sensors"]["contact_threshold"]);
        assert!((ct / 20.0 - 1.0).abs() < 5e-3, "{ct}");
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
