//! A biped's size as its model gives it: the units a gait is scaled in.
//!
//! A walk of one biped becomes a walk of another of the same shape when
//! lengths scale with the leg, times with √(L/g), forces with Mg (Froude
//! scaling: the inverted pendulum's own units). The lateral figures (the
//! walk's width, the start-up weight shift) go with the hip width instead.

use crate::config::Robot;
use crate::dynamics as d;
use crate::error::ModelError;
use crate::model::JointKind;

/// Mass, leg length and hip width of a point-foot biped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dimensions {
    /// Total mass, kg.
    pub mass: f64,
    /// Hip pitch axis to foot point with the legs straight (the zero
    /// configuration), m; the mean of the two legs.
    pub leg_length: f64,
    /// Lateral distance between the two hip pitch axes' origins, m.
    pub hip_width: f64,
}

impl Dimensions {
    /// Time unit √(L/g), s.
    pub fn time(&self) -> f64 {
        (self.leg_length / crate::model::GRAVITY).sqrt()
    }

    /// Velocity unit √(gL), m/s.
    pub fn velocity(&self) -> f64 {
        (self.leg_length * crate::model::GRAVITY).sqrt()
    }

    /// Force unit Mg, N.
    pub fn force(&self) -> f64 {
        self.mass * crate::model::GRAVITY
    }

    /// Torque unit MgL, N·m.
    pub fn torque(&self) -> f64 {
        self.force() * self.leg_length
    }
}

impl Robot {
    /// The biped's [`Dimensions`] at the zero configuration. Each leg's hip
    /// is the joint nearest the base, on the path to its foot, that rotates
    /// about the base's y axis (pitch); the error names the foot whose leg
    /// has none.
    pub fn dimensions(&self) -> Result<Dimensions, ModelError> {
        let model = &self.model;
        let mut data = d::Data::new(model);
        let q = crate::configuration::neutral(model);
        d::forward_kinematics(model, &mut data, &q);
        let mut hips = [nalgebra::Vector3::zeros(); 2];
        let mut legs = [0.0; 2];
        for (slot, side) in ["right", "left"].into_iter().enumerate() {
            let frame = self.foot_frames[slot];
            let foot = d::frame_placement(model, &data, frame).translation;
            let chain = &model.supports[model.frames[frame].parent_joint];
            let hip = chain.iter().copied().find(|&j| match model.joints[j].kind {
                JointKind::Revolute { axis } => (data.o_m_i[j].rotation * axis).y.abs() > 0.9,
                _ => false,
            });
            let Some(hip) = hip else {
                return Err(ModelError::Invalid {
                    file: self.config.name.clone(),
                    element: format!("feet.{side}"),
                    reason: "no hip pitch joint (revolute about the base's y axis) between the \
                             base and this foot: the gait's units come from the leg length"
                        .into(),
                });
            };
            hips[slot] = data.o_m_i[hip].translation;
            legs[slot] = (foot - hips[slot]).norm();
        }
        Ok(Dimensions {
            mass: model.total_mass(),
            leg_length: 0.5 * (legs[0] + legs[1]),
            hip_width: (hips[1].y - hips[0].y).abs(),
        })
    }

    /// The largest ratio, over the SEA joints, of the rotor inertia behind
    /// the spring to the link-side inertia the joint moves when its leg
    /// swings (the mass matrix's diagonal at the standing posture: the
    /// subtree beyond the joint, with any geared rotors). A SEA's torque loop
    /// makes its rotor look `1 + Kp` times lighter; the lighter a leg is
    /// against its rotors, the more gain its swing needs. `None` without SEAs.
    pub fn rotor_to_link_inertia(&self) -> Option<f64> {
        let model = &self.model;
        let mut q = crate::configuration::neutral(model);
        for (k, &joint) in self.posture_joints().iter().enumerate() {
            q[self.q_index[k]] = joint;
        }
        let mut data = d::Data::new(model);
        let m = d::crba(model, &mut data, &q);
        self.config
            .actuators
            .iter()
            .enumerate()
            .filter_map(|(k, a)| {
                a.sea.as_ref().map(|s| s.rotor_inertia / m[(self.v_index[k], self.v_index[k])])
            })
            .reduce(f64::max)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::config::Robot;

    #[test]
    fn humes_dimensions_from_its_urdf() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume");
        let robot = Robot::load(dir.join("hume.toml")).unwrap();
        let d = robot.dimensions().unwrap();
        // The brief's figures: 23.4 kg; thigh and shank of Hume's URDF.
        assert!((d.mass - 23.37).abs() < 0.01, "{d:?}");
        assert!((d.leg_length - 0.8975).abs() < 5e-4, "{d:?}");
        assert!((d.hip_width - 0.2794).abs() < 5e-4, "{d:?}");
    }

    /// Hume's largest ratio is at its knees: the rotor (0.0873 kg·m²) over
    /// the shank's inertia about the knee axis, by the parallel-axis theorem
    /// from its URDF (iyy 0.00338 kg·m², 0.21 kg at 0.31 m).
    #[test]
    fn humes_rotor_to_link_ratio_is_its_knee_rotor_over_its_shank() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume");
        let robot = Robot::load(dir.join("hume.toml")).unwrap();
        let expected = 0.0873 / (0.00338 + 0.21 * 0.31 * 0.31);
        let ratio = robot.rotor_to_link_inertia().unwrap();
        assert!((ratio - expected).abs() < 1e-12 * expected, "{ratio} against {expected}");
    }
}
