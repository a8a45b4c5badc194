//! `pointfoot dynamics`: the model's dynamics at given states, as JSON lines,
//! so any other library (Pinocchio, MuJoCo) can be checked against it.

use std::io::{BufWriter, Read, Write};
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::{DMatrix, Matrix6xX};
use pointfoot_model::configuration::{check_configuration, check_vector};
use pointfoot_model::dynamics as dyn_;
use pointfoot_model::{Data, Model, model_from_urdf_file};
use serde::Deserialize;
use serde_json::{Map, Value, json};

const AFTER_HELP: &str = "\
CONVENTIONS (Pinocchio's free flyer):
  q = [base position (3), base quaternion (x, y, z, w), joint positions...]   nq = 7 + joints
  v = [base linear velocity (3), base angular velocity (3), joint rates...]   nv = 6 + joints
  The base velocities are expressed in the base frame. Joints are ordered
  depth-first through the URDF tree, the children of a link in the order of
  their joint names (Pinocchio's URDF loader); `--describe` prints the order.
  Every joint (revolute, continuous, prismatic) has one coordinate; a
  continuous joint is an angle (Pinocchio stores it as cos/sin).
  Fixed joints are merged into their parent body; their child links and the
  joints themselves remain frames. Gravity is 9.81 m/s² along −z.

STATES.json: a JSON list of objects
  {\"q\": [nq numbers], \"v\": [nv numbers], \"a\": [nv]?, \"tau\": [nv]?}
  (`-` reads standard input). The base quaternion must have unit norm.

OUTPUT: one JSON object per state, one per line:
  mass_matrix        nv×nv, row-major nested lists (both triangles)
  nonlinear_effects  b(q, v) + g(q)
  gravity            g(q)
  rnea               M a + b + g            (when a is given)
  aba                M⁻¹ (τ − b − g)        (when tau is given)
  com, com_velocity  centre of mass and its velocity, world frame
  com_jacobian       3×nv, world frame
  frames             {name: {position, rotation (3×3 row-major),
                      jacobian (6×nv: linear rows then angular, world-aligned),
                      velocity (J v), acceleration_bias (J̇ v, classical)}}

`--describe` prints instead {joint_names, joints, nq, nv, frames, total_mass}.";

#[derive(Debug, Args)]
#[command(after_long_help = AFTER_HELP)]
pub struct DynamicsArgs {
    /// The robot's URDF file (the root link gets a free-flyer joint).
    #[arg(long, value_name = "FILE")]
    urdf: PathBuf,
    /// Comma-separated frame names (URDF link or joint names) to report.
    #[arg(long, value_delimiter = ',', value_name = "NAME,NAME")]
    frames: Vec<String>,
    /// JSON list of states to evaluate (`-` for standard input).
    #[arg(long, value_name = "STATES.json", required_unless_present = "describe")]
    states: Option<PathBuf>,
    /// Print the model's joint order, sizes, frames and mass instead.
    #[arg(long, conflicts_with = "states")]
    describe: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Option<Vec<f64>>,
    tau: Option<Vec<f64>>,
}

pub fn run(args: DynamicsArgs) -> anyhow::Result<()> {
    let model = model_from_urdf_file(&args.urdf)?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    if args.describe {
        writeln!(out, "{}", describe(&model))?;
        return Ok(());
    }
    let mut frames = Vec::with_capacity(args.frames.len());
    for name in &args.frames {
        match model.frame_id(name) {
            Some(id) => frames.push((name.as_str(), id)),
            None => bail!(
                "--frames: unknown frame \"{name}\"; the model's frames are: {}",
                model.frames.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        }
    }
    let path = args.states.expect("clap requires --states without --describe");
    let text = if path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).context("reading states from standard input")?;
        s
    } else {
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?
    };
    let states: Vec<State> = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a JSON list of states", path.display()))?;
    let mut data = Data::new(&model);
    for (k, state) in states.iter().enumerate() {
        validate(&model, state).with_context(|| format!("{}: state {k}", path.display()))?;
        let line = evaluate(&model, &mut data, state, &frames);
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(())
}

fn validate(model: &Model, s: &State) -> anyhow::Result<()> {
    check_configuration(model, &s.q)?;
    check_vector("v", &s.v, model.nv)?;
    if let Some(a) = &s.a {
        check_vector("a", a, model.nv)?;
    }
    if let Some(t) = &s.tau {
        check_vector("tau", t, model.nv)?;
    }
    Ok(())
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array((0..m.nrows()).map(|r| json!(m.row(r).iter().collect::<Vec<_>>())).collect())
}

fn rows_of<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|r| json!((0..m.ncols()).map(|c| m[(r, c)]).collect::<Vec<_>>()))
            .collect(),
    )
}

fn evaluate(model: &Model, data: &mut Data, s: &State, frames: &[(&str, usize)]) -> Value {
    let (q, v) = (s.q.as_slice(), s.v.as_slice());
    let mut obj = Map::new();
    obj.insert("mass_matrix".into(), rows(dyn_::crba(model, data, q)));
    obj.insert(
        "nonlinear_effects".into(),
        json!(dyn_::nonlinear_effects(model, data, q, v).as_slice()),
    );
    obj.insert("gravity".into(), json!(dyn_::gravity(model, data, q).as_slice()));
    if let Some(a) = &s.a {
        obj.insert("rnea".into(), json!(dyn_::rnea(model, data, q, v, a).as_slice()));
    }
    if let Some(tau) = &s.tau {
        obj.insert("aba".into(), json!(dyn_::aba(model, data, q, v, tau).as_slice()));
    }
    dyn_::forward_kinematics_velocity(model, data, q, v);
    dyn_::compute_joint_jacobians(model, data, q);
    let com_j = dyn_::com_jacobian(model, data).clone();
    let com_v = dyn_::com_velocity(data, v);
    obj.insert("com".into(), json!(data.com.as_slice()));
    obj.insert("com_velocity".into(), json!(com_v.as_slice()));
    obj.insert("com_jacobian".into(), rows_of(&com_j));
    let mut jac = Matrix6xX::zeros(model.nv);
    let mut fr = Map::new();
    for &(name, id) in frames {
        dyn_::forward_kinematics_velocity(model, data, q, v);
        dyn_::compute_joint_jacobians(model, data, q);
        let x = dyn_::frame_placement(model, data, id);
        dyn_::frame_jacobian(model, data, id, &mut jac);
        let vel = dyn_::frame_velocity(model, data, id);
        let bias = dyn_::frame_acceleration_bias(model, data, q, v, id);
        fr.insert(
            name.to_owned(),
            json!({
                "position": x.translation.as_slice(),
                "rotation": rows_of(&x.rotation),
                "jacobian": rows_of(&jac),
                "velocity": vel.to_vector().as_slice(),
                "acceleration_bias": bias.to_vector().as_slice(),
            }),
        );
    }
    obj.insert("frames".into(), Value::Object(fr));
    Value::Object(obj)
}

fn describe(model: &Model) -> Value {
    let joints: Vec<Value> = model
        .joints
        .iter()
        .skip(1)
        .map(|j| {
            let kind = match j.kind {
                pointfoot_model::JointKind::FreeFlyer => "free_flyer",
                pointfoot_model::JointKind::Revolute { .. } => "revolute",
                pointfoot_model::JointKind::Prismatic { .. } => "prismatic",
            };
            json!({"name": j.name, "type": kind, "idx_q": j.idx_q, "idx_v": j.idx_v, "nq": j.nq(), "nv": j.nv()})
        })
        .collect();
    json!({
        "name": model.name,
        "joint_names": model.joint_names().collect::<Vec<_>>(),
        "joints": joints,
        "nq": model.nq,
        "nv": model.nv,
        "frames": model.frames.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
        "total_mass": model.total_mass(),
    })
}
