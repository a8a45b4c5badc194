//! URDF → [`Model`] under a free-flyer base, with Pinocchio's joint order.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::error::ModelError;
use crate::model::{Frame, FrameKind, Joint, JointKind, JointLimits, Model};
use crate::spatial::{Inertia, Se3};

/// Name of the free-flyer joint, as Pinocchio calls it.
pub const ROOT_JOINT: &str = "root_joint";

/// Reads a URDF file. `source` in errors is the path.
pub fn model_from_urdf_file(path: impl AsRef<Path>) -> Result<Model, ModelError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ModelError::Io { file: file.clone(), reason: e.to_string() })?;
    model_from_urdf_str(&text, &file)
}

/// Parses URDF text; `source` names it in error messages (a file name, or e.g. `<string>`).
pub fn model_from_urdf_str(text: &str, source: &str) -> Result<Model, ModelError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Invalid {
        file: source.to_owned(),
        element: "robot".to_owned(),
        reason: format!("malformed URDF: {e}"),
    })?;
    Builder::new(source, &robot)?.build()
}

struct Builder<'a> {
    source: &'a str,
    robot: &'a urdf_rs::Robot,
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    /// Child joints of every link, sorted by joint name (Pinocchio/urdfdom order).
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
    root: &'a str,
    joints: Vec<Joint>,
    inertias: Vec<Inertia>,
    frames: Vec<Frame>,
    nq: usize,
    nv: usize,
}

impl<'a> Builder<'a> {
    fn err(&self, element: String, reason: impl Into<String>) -> ModelError {
        ModelError::Invalid { file: self.source.to_owned(), element, reason: reason.into() }
    }

    fn new(source: &'a str, robot: &'a urdf_rs::Robot) -> Result<Self, ModelError> {
        let mut b = Builder {
            source,
            robot,
            links: HashMap::new(),
            children: HashMap::new(),
            root: "",
            joints: Vec::new(),
            inertias: Vec::new(),
            frames: Vec::new(),
            nq: 0,
            nv: 0,
        };
        if robot.links.is_empty() {
            return Err(b.err("robot".into(), "no <link> elements"));
        }
        for link in &robot.links {
            if b.links.insert(link.name.as_str(), link).is_some() {
                return Err(b.err(format!("link \"{}\"", link.name), "duplicate link name"));
            }
        }
        let mut joint_names = HashSet::new();
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        let mut sorted: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
        for joint in &robot.joints {
            let el = format!("joint \"{}\"", joint.name);
            if !joint_names.insert(joint.name.as_str()) {
                return Err(b.err(el, "duplicate joint name"));
            }
            for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
                if !b.links.contains_key(link.as_str()) {
                    return Err(b.err(el.clone(), format!("{role} link \"{link}\" is not defined")));
                }
            }
            if let Some(prev) = parent_of.insert(joint.child.link.as_str(), joint.name.as_str()) {
                return Err(b.err(
                    el,
                    format!(
                        "link \"{}\" is already the child of joint \"{prev}\"",
                        joint.child.link
                    ),
                ));
            }
            sorted.insert(joint.name.as_str(), joint);
        }
        for joint in sorted.values() {
            b.children.entry(joint.parent.link.as_str()).or_default().push(joint);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_of.contains_key(n))
            .collect();
        match roots.as_slice() {
            [root] => b.root = root,
            [] => return Err(b.err("robot".into(), "no root link: the joints form a cycle")),
            many => {
                return Err(b.err(
                    "robot".into(),
                    format!("several root links ({}); a URDF must be one tree", many.join(", ")),
                ));
            }
        }
        Ok(b)
    }

    fn build(mut self) -> Result<Model, ModelError> {
        // Universe.
        self.joints.push(Joint {
            name: "universe".into(),
            kind: JointKind::FreeFlyer,
            parent: 0,
            placement: Se3::identity(),
            idx_q: 0,
            idx_v: 0,
            limits: None,
        });
        self.inertias.push(Inertia::zero());
        self.frames.push(Frame {
            name: "universe".into(),
            kind: FrameKind::FixedJoint,
            parent_joint: 0,
            placement: Se3::identity(),
        });
        let root =
            self.add_joint(ROOT_JOINT.into(), JointKind::FreeFlyer, 0, Se3::identity(), None);
        let mut visited = 0usize;
        self.visit(self.root, root, Se3::identity(), &mut visited)?;
        if visited != self.robot.links.len() {
            return Err(self.err(
                "robot".into(),
                "some links are not reachable from the root (the joints form a cycle)",
            ));
        }
        Ok(Model::finish(self.robot.name.clone(), self.joints, self.inertias, self.frames))
    }

    fn add_joint(
        &mut self,
        name: String,
        kind: JointKind,
        parent: usize,
        placement: Se3,
        limits: Option<JointLimits>,
    ) -> usize {
        let id = self.joints.len();
        self.joints.push(Joint {
            name: name.clone(),
            kind,
            parent,
            placement,
            idx_q: self.nq,
            idx_v: self.nv,
            limits,
        });
        self.nq += kind.nq();
        self.nv += kind.nv();
        self.inertias.push(Inertia::zero());
        self.frames.push(Frame {
            name,
            kind: FrameKind::Joint,
            parent_joint: id,
            placement: Se3::identity(),
        });
        id
    }

    /// Adds `link` to the body of `joint` at `placement` (link frame in the body frame), then its subtree.
    fn visit(
        &mut self,
        link_name: &'a str,
        joint: usize,
        placement: Se3,
        visited: &mut usize,
    ) -> Result<(), ModelError> {
        *visited += 1;
        let link = self.links[link_name];
        self.frames.push(Frame {
            name: link.name.clone(),
            kind: FrameKind::Body,
            parent_joint: joint,
            placement,
        });
        let inertia = self.link_inertia(link)?;
        self.inertias[joint] += inertia.transformed(&placement);
        let children = self.children.get(link_name).cloned().unwrap_or_default();
        for child in children {
            let el = format!("joint \"{}\"", child.name);
            let origin = pose(&child.origin).map_err(|r| self.err(format!("{el}/origin"), r))?;
            let at = placement.compose(&origin);
            let axis = || -> Result<Vector3<f64>, ModelError> {
                let a = Vector3::from(child.axis.xyz.0);
                let n = a.norm();
                if !n.is_finite() || n < 1e-9 {
                    return Err(self.err(
                        format!("{el}/axis"),
                        format!("axis {a:?} must be a finite non-zero vector"),
                    ));
                }
                Ok(a / n)
            };
            let limits = || -> Result<Option<JointLimits>, ModelError> {
                let l = &child.limit;
                for (field, v) in [
                    ("lower", l.lower),
                    ("upper", l.upper),
                    ("velocity", l.velocity),
                    ("effort", l.effort),
                ] {
                    if v.is_nan() {
                        return Err(self.err(format!("{el}/limit"), format!("{field} is NaN")));
                    }
                }
                if l.lower > l.upper {
                    return Err(self.err(
                        format!("{el}/limit"),
                        format!("lower {} > upper {}", l.lower, l.upper),
                    ));
                }
                Ok(Some(JointLimits {
                    lower: l.lower,
                    upper: l.upper,
                    velocity: l.velocity,
                    effort: l.effort,
                }))
            };
            use urdf_rs::JointType as T;
            let kind = match child.joint_type {
                T::Fixed => None,
                T::Revolute => Some((JointKind::Revolute { axis: axis()? }, limits()?)),
                T::Continuous => Some((JointKind::Revolute { axis: axis()? }, None)),
                T::Prismatic => Some((JointKind::Prismatic { axis: axis()? }, limits()?)),
                ref other => {
                    return Err(self.err(
                        el,
                        format!("joint type {other:?} is not supported (revolute, continuous, prismatic, fixed)"),
                    ));
                }
            };
            match kind {
                None => {
                    self.frames.push(Frame {
                        name: child.name.clone(),
                        kind: FrameKind::FixedJoint,
                        parent_joint: joint,
                        placement: at,
                    });
                    self.visit(&child.child.link, joint, at, visited)?;
                }
                Some((kind, limits)) => {
                    let id = self.add_joint(child.name.clone(), kind, joint, at, limits);
                    self.visit(&child.child.link, id, Se3::identity(), visited)?;
                }
            }
        }
        Ok(())
    }

    fn link_inertia(&self, link: &urdf_rs::Link) -> Result<Inertia, ModelError> {
        let el = format!("link \"{}\"/inertial", link.name);
        let inertial = &link.inertial;
        let m = inertial.mass.value;
        if !m.is_finite() || m < 0.0 {
            return Err(
                self.err(format!("{el}/mass"), format!("mass {m} must be finite and non-negative"))
            );
        }
        let i = &inertial.inertia;
        let tensor = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        if tensor.iter().any(|v| !v.is_finite()) {
            return Err(self.err(format!("{el}/inertia"), "inertia entries must be finite"));
        }
        let origin = pose(&inertial.origin).map_err(|r| self.err(format!("{el}/origin"), r))?;
        let rotated = origin.rotation * tensor * origin.rotation.transpose();
        Ok(Inertia::from_com(m, origin.translation, rotated))
    }
}

fn pose(p: &urdf_rs::Pose) -> Result<Se3, String> {
    let (xyz, rpy) = (p.xyz.0, p.rpy.0);
    if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
        return Err(format!("xyz {xyz:?} rpy {rpy:?} must be finite"));
    }
    Ok(Se3::from_xyz_rpy(xyz, rpy))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_BRANCHES: &str = r#"<robot name="t">
      <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="c1"/><link name="c2"/><link name="c3"/><link name="c4"/>
      <joint name="zeta" type="revolute"><parent link="base"/><child link="c1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="alpha" type="continuous"><parent link="base"/><child link="c2"/><axis xyz="0 2 0"/></joint>
      <joint name="mid" type="prismatic"><parent link="c2"/><child link="c3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="fx" type="fixed"><parent link="c3"/><child link="c4"/><origin xyz="0 0 1"/></joint>
    </robot>"#;

    #[test]
    fn joint_order_is_depth_first_by_joint_name() {
        let m = model_from_urdf_str(TWO_BRANCHES, "t.urdf").unwrap();
        let names: Vec<_> = m.joint_names().collect();
        assert_eq!(names, ["root_joint", "alpha", "mid", "zeta"]);
        assert_eq!((m.nq, m.nv), (10, 9));
        // The fixed child keeps a frame on the prismatic joint's body.
        let c4 = &m.frames[m.frame_id("c4").unwrap()];
        assert_eq!(c4.parent_joint, m.joint_id("mid").unwrap());
        assert_eq!(c4.placement.translation, Vector3::new(0.0, 0.0, 1.0));
        match m.joints[m.joint_id("alpha").unwrap()].kind {
            JointKind::Revolute { axis } => assert_eq!(axis, Vector3::new(0.0, 1.0, 0.0)),
            k => panic!("unexpected kind {k:?}"),
        }
    }

    fn error_of(text: &str) -> String {
        model_from_urdf_str(text, "bad.urdf").unwrap_err().to_string()
    }

    #[test]
    fn malformed_urdf_names_file_element_and_reason() {
        let e = error_of("<robot name='x'><link name='a'>");
        assert!(e.starts_with("bad.urdf: robot: malformed URDF"), "{e}");
        let e = error_of(
            r#"<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"#,
        );
        assert_eq!(e, "bad.urdf: joint \"j\": child link \"b\" is not defined");
        let e = error_of(
            r#"<robot name="x"><link name="a"><inertial><mass value="-1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"#,
        );
        assert!(e.contains("link \"a\"/inertial/mass") && e.contains("non-negative"), "{e}");
        let e = error_of(
            r#"<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#,
        );
        assert!(e.contains("joint \"j\"/axis"), "{e}");
        let e = error_of(r#"<robot name="x"><link name="a"/><link name="b"/></robot>"#);
        assert!(e.contains("several root links"), "{e}");
        let e = error_of(
            r#"<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="planar"><parent link="a"/><child link="b"/></joint></robot>"#,
        );
        assert!(e.contains("not supported"), "{e}");
    }
}
