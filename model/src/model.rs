//! The kinematic tree: joints (with their bodies), frames and sizes.
//!
//! Numbering follows Pinocchio: joint 0 is the universe, joint 1 the free
//! flyer of the root link, then the URDF's movable joints depth-first with the
//! children of a link visited in the order of their joint names (as
//! Pinocchio's URDF loader does). Body `i` is the body moved by joint `i`;
//! links attached by fixed joints are merged into their parent body and keep
//! a frame of their own.

use nalgebra::Vector3;

use crate::spatial::{Inertia, Se3};

/// The motion a joint allows, expressed in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// The 6-DoF root: `q = [p (3), quat (x, y, z, w)]`, `v = [v (3), ω (3)]` in the base frame.
    FreeFlyer,
    /// Rotation about a unit axis (URDF `revolute` and `continuous`).
    Revolute { axis: Vector3<f64> },
    /// Translation along a unit axis (URDF `prismatic`).
    Prismatic { axis: Vector3<f64> },
}

impl JointKind {
    pub fn nq(&self) -> usize {
        match self {
            JointKind::FreeFlyer => 7,
            _ => 1,
        }
    }

    pub fn nv(&self) -> usize {
        match self {
            JointKind::FreeFlyer => 6,
            _ => 1,
        }
    }
}

/// Position, velocity and effort limits of a 1-DoF joint as the URDF gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Index of the parent joint (0 = universe).
    pub parent: usize,
    /// Joint frame in the parent body's frame at zero configuration.
    pub placement: Se3,
    /// First index of this joint in `q` and in `v`.
    pub idx_q: usize,
    pub idx_v: usize,
    /// `None` for the free flyer and for `continuous` joints.
    pub limits: Option<JointLimits>,
}

impl Joint {
    pub fn nq(&self) -> usize {
        self.kind.nq()
    }
    pub fn nv(&self) -> usize {
        self.kind.nv()
    }
}

/// What a frame marks, as in Pinocchio's frame types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// The frame of a URDF link.
    Body,
    /// The frame of a movable joint.
    Joint,
    /// The frame of a fixed joint (merged away in the tree).
    FixedJoint,
    /// An extra operational frame from the robot config (e.g. a foot point).
    Operational,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub name: String,
    pub kind: FrameKind,
    /// The joint whose body carries the frame.
    pub parent_joint: usize,
    /// Placement in that body's frame.
    pub placement: Se3,
}

/// A floating-base rigid-body tree. Immutable after construction; all
/// per-state quantities live in [`crate::Data`].
#[derive(Debug, Clone)]
pub struct Model {
    pub name: String,
    /// `joints[0]` is the universe (a placeholder with `nv = 0` never iterated).
    pub joints: Vec<Joint>,
    /// Spatial inertia of body `i` in its joint frame (`inertias[0]` is zero).
    pub inertias: Vec<Inertia>,
    pub frames: Vec<Frame>,
    pub nq: usize,
    pub nv: usize,
    /// Gravity acceleration in the world frame.
    pub gravity: Vector3<f64>,
    /// For each joint, the joints on the path from the root to it, root first, itself last.
    pub supports: Vec<Vec<usize>>,
    /// For each dof, the dof it hangs from (`usize::MAX` at the root): the sparsity of the mass matrix.
    pub dof_parent: Vec<usize>,
    /// Per dof, an inertia added to the mass matrix's diagonal (Pinocchio's
    /// `armature`): the reflected rotor inertia `N² J` of a rigid gearbox. Zero
    /// unless set with [`Model::set_armature`]; always zero on the free flyer.
    armature: Vec<f64>,
}

pub const GRAVITY: f64 = 9.81;

impl Model {
    /// Number of joints including the universe.
    pub fn njoints(&self) -> usize {
        self.joints.len()
    }

    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().map(|i| i.mass).sum()
    }

    pub fn frame_id(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    pub fn joint_id(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Names of the movable joints in `q`/`v` order (free flyer first).
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().skip(1).map(|j| j.name.as_str())
    }

    /// The armature of every dof (length `nv`), kg·m² (kg for a prismatic joint).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// Sets the armature of the 1-DoF joint `joint`: an inertia that moves
    /// with the joint's rate alone, added to `M[v, v]` by CRBA, to `D` of
    /// ABA, to RNEA as `armature · q̈` and to the kinetic energy as
    /// `½ armature q̇²`. This is the usual model of a geared motor's rotor; it
    /// leaves out the rotor's gyroscopic coupling with the rest of the robot.
    ///
    /// # Panics
    /// If `joint` is the universe or the free flyer, or `armature` is not finite and ≥ 0.
    pub fn set_armature(&mut self, joint: usize, armature: f64) {
        let j = &self.joints[joint];
        assert!(
            joint > 0 && j.nv() == 1,
            "armature on joint {joint} (\"{}\"): only 1-DoF joints take an armature",
            j.name
        );
        assert!(
            armature.is_finite() && armature >= 0.0,
            "armature {armature} on \"{}\" must be finite and ≥ 0",
            j.name
        );
        self.armature[j.idx_v] = armature;
    }

    /// Attach an extra frame to the body of `parent_joint`.
    pub fn add_frame(
        &mut self,
        name: &str,
        kind: FrameKind,
        parent_joint: usize,
        placement: Se3,
    ) -> usize {
        self.frames.push(Frame { name: name.to_owned(), kind, parent_joint, placement });
        self.frames.len() - 1
    }

    /// Builds the derived index tables; called once by the constructors.
    pub(crate) fn finish(
        name: String,
        joints: Vec<Joint>,
        inertias: Vec<Inertia>,
        frames: Vec<Frame>,
    ) -> Model {
        let mut supports = vec![Vec::new(); joints.len()];
        for i in 1..joints.len() {
            let mut s = supports[joints[i].parent].clone();
            s.push(i);
            supports[i] = s;
        }
        let nv = joints.iter().skip(1).map(|j| j.nv()).sum();
        let nq = joints.iter().skip(1).map(|j| j.nq()).sum();
        let mut dof_parent = vec![usize::MAX; nv];
        for i in 1..joints.len() {
            let j = &joints[i];
            let parent_last = if j.parent == 0 {
                usize::MAX
            } else {
                let p = &joints[j.parent];
                p.idx_v + p.nv() - 1
            };
            for k in 0..j.nv() {
                dof_parent[j.idx_v + k] = if k == 0 { parent_last } else { j.idx_v + k - 1 };
            }
        }
        Model {
            name,
            joints,
            inertias,
            frames,
            nq,
            nv,
            gravity: Vector3::new(0.0, 0.0, -GRAVITY),
            supports,
            dof_parent,
            armature: vec![0.0; nv],
        }
    }
}
