//! Recursive rigid-body algorithms on a [`Model`] (Featherstone, in
//! Pinocchio's conventions; BRIEF "Conventions" and §4).
//!
//! Every routine writes into a preallocated [`Data`] and returns a borrow of
//! its result, so none of them touches the heap after `Data::new`.
//! Body quantities are expressed in the body (joint) frame; world-aligned
//! quantities are computed from the world placements `o_m_i`.
//!
//! `M` includes the armature of each dof ([`Model::armature`], the reflected
//! rotor inertia of a geared joint) wherever it appears: CRBA, ABA, RNEA,
//! `M⁻¹`, the fused pass and the kinetic energy, so their identities hold
//! with it.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6, Matrix6xX, Vector3, Vector6};

use crate::model::{FrameKind, Joint, JointKind, Model};
use crate::spatial::{Force, Inertia, Motion, Se3};

const NO_PARENT: usize = usize::MAX;

/// Workspace and results of the algorithms, sized for one model.
#[derive(Debug, Clone)]
pub struct Data {
    /// Placement of joint `i` in its parent joint's frame, at the current `q`.
    pub li_m_i: Vec<Se3>,
    /// Placement of joint `i` in the world (`o_m_i[0]`, the universe, stays the identity).
    pub o_m_i: Vec<Se3>,
    /// Placement of every frame in the world (after [`update_frame_placements`]).
    pub o_m_f: Vec<Se3>,
    /// Body twists in body frames.
    pub v: Vec<Motion>,
    /// Body spatial accelerations in body frames (RNEA/ABA include the gravity offset).
    pub a: Vec<Motion>,
    /// Body forces (RNEA), in body frames.
    pub f: Vec<Force>,
    /// Composite rigid-body inertias, expressed in the world frame (CRBA).
    pub ycrb: Vec<Inertia>,
    pub tau: DVector<f64>,
    pub ddq: DVector<f64>,
    pub nle: DVector<f64>,
    pub gravity: DVector<f64>,
    /// Joint-space mass matrix, both triangles filled.
    pub mass_matrix: DMatrix<f64>,
    /// Inverse of the mass matrix (after [`minv`]).
    pub minv: DMatrix<f64>,
    /// Joint Jacobian columns in the world frame, at the world origin (after [`compute_joint_jacobians`]).
    pub j_world: Matrix6xX<f64>,
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    pub com_jacobian: Matrix3xX<f64>,
    /// Subtree masses and world first moments, for the CoM Jacobian.
    subtree_mass: Vec<f64>,
    subtree_moment: Vec<Vector3<f64>>,
    // ABA workspace.
    ia: Vec<Matrix6<f64>>,
    pa: Vec<Force>,
    c: Vec<Motion>,
    u: Vec<Vector6<f64>>,
    d_inv: Vec<f64>,
    u_bias: Vec<Vector6<f64>>,
    // Sparse L^T D L factor of the mass matrix.
    ltdl: DMatrix<f64>,
    /// Axis class of each joint, fixed by the model (see [`Axis`]).
    axes: Vec<Axis>,
}

impl Data {
    pub fn new(model: &Model) -> Data {
        let nj = model.njoints();
        let nv = model.nv;
        Data {
            li_m_i: vec![Se3::identity(); nj],
            o_m_i: vec![Se3::identity(); nj],
            o_m_f: vec![Se3::identity(); model.frames.len()],
            v: vec![Motion::zero(); nj],
            a: vec![Motion::zero(); nj],
            f: vec![Force::zero(); nj],
            ycrb: vec![Inertia::zero(); nj],
            tau: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            gravity: DVector::zeros(nv),
            mass_matrix: DMatrix::zeros(nv, nv),
            minv: DMatrix::zeros(nv, nv),
            j_world: Matrix6xX::zeros(nv),
            com: Vector3::zeros(),
            com_velocity: Vector3::zeros(),
            com_jacobian: Matrix3xX::zeros(nv),
            subtree_mass: vec![0.0; nj],
            subtree_moment: vec![Vector3::zeros(); nj],
            ia: vec![Matrix6::zeros(); nj],
            pa: vec![Force::zero(); nj],
            c: vec![Motion::zero(); nj],
            u: vec![Vector6::zeros(); nj],
            d_inv: vec![0.0; nj],
            u_bias: vec![Vector6::zeros(); nj],
            ltdl: DMatrix::zeros(nv, nv),
            axes: model.joints.iter().map(|j| Axis::of(&j.kind)).collect(),
        }
    }
}

/// The axis of a revolute or prismatic joint, classified once in
/// [`Data::new`]: for the common axis-aligned joints (Pinocchio's RX/RY/RZ)
/// the joint rotation composed with the joint placement is a mix of two
/// columns (12 multiplications) instead of Rodrigues' formula and a full 3×3
/// product (27), and the world axis is a column of the world rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    X,
    Y,
    Z,
    General,
}

impl Axis {
    // Exact comparison on purpose: only exact unit axes take the fast path,
    // anything else is handled exactly by the general one.
    #[allow(clippy::float_cmp)]
    fn of(kind: &JointKind) -> Axis {
        match kind {
            JointKind::Revolute { axis } | JointKind::Prismatic { axis } => {
                match (axis.x == 1.0, axis.y == 1.0, axis.z == 1.0) {
                    (true, _, _) if axis.y == 0.0 && axis.z == 0.0 => Axis::X,
                    (_, true, _) if axis.x == 0.0 && axis.z == 0.0 => Axis::Y,
                    (_, _, true) if axis.x == 0.0 && axis.y == 0.0 => Axis::Z,
                    _ => Axis::General,
                }
            }
            JointKind::FreeFlyer => Axis::General,
        }
    }
}

/// `R a` for a joint axis `a` of class `class`.
#[inline]
fn rotate_axis(r: &Matrix3<f64>, class: Axis, a: &Vector3<f64>) -> Vector3<f64> {
    match class {
        Axis::X => r.column(0).into_owned(),
        Axis::Y => r.column(1).into_owned(),
        Axis::Z => r.column(2).into_owned(),
        Axis::General => r * a,
    }
}

/// Rodrigues' formula `c I + s [k]× + (1 − c) k kᵀ` for the unit axis `k`,
/// written entry by entry (no 3×3 products).
#[inline]
fn rodrigues(k: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let t = 1.0 - c;
    let (x, y, z) = (k.x, k.y, k.z);
    let (txy, txz, tyz) = (t * x * y, t * x * z, t * y * z);
    Matrix3::new(
        c + t * x * x,
        txy - s * z,
        txz + s * y,
        txy + s * z,
        c + t * y * y,
        tyz - s * x,
        txz - s * y,
        tyz + s * x,
        c + t * z * z,
    )
}

/// `placement ∘ joint_motion(q)`: the joint's frame in its parent's frame.
#[inline]
fn joint_placement(joint: &Joint, class: Axis, q: &[f64]) -> Se3 {
    let p = &joint.placement;
    match &joint.kind {
        JointKind::FreeFlyer => p.compose(&Se3::from_translation_quaternion(
            &Vector3::new(q[0], q[1], q[2]),
            [q[3], q[4], q[5], q[6]],
        )),
        JointKind::Revolute { axis } => {
            let (s, c) = q[0].sin_cos();
            let r = &p.rotation;
            let (c0, c1, c2) = (r.column(0), r.column(1), r.column(2));
            let rotation = match class {
                Axis::X => {
                    Matrix3::from_columns(&[c0.into_owned(), c1 * c + c2 * s, c2 * c - c1 * s])
                }
                Axis::Y => {
                    Matrix3::from_columns(&[c0 * c - c2 * s, c1.into_owned(), c0 * s + c2 * c])
                }
                Axis::Z => {
                    Matrix3::from_columns(&[c0 * c + c1 * s, c1 * c - c0 * s, c2.into_owned()])
                }
                Axis::General => r * rodrigues(axis, s, c),
            };
            Se3::new(rotation, p.translation)
        }
        JointKind::Prismatic { axis } => {
            Se3::new(p.rotation, p.translation + rotate_axis(&p.rotation, class, axis) * q[0])
        }
    }
}

/// `S q̇` for a joint: its contribution to the body twist.
#[inline]
fn motion_subspace(kind: &JointKind, qd: &[f64]) -> Motion {
    match kind {
        JointKind::FreeFlyer => Motion {
            linear: Vector3::new(qd[0], qd[1], qd[2]),
            angular: Vector3::new(qd[3], qd[4], qd[5]),
        },
        JointKind::Revolute { axis } => Motion { linear: Vector3::zeros(), angular: axis * qd[0] },
        JointKind::Prismatic { axis } => Motion { linear: axis * qd[0], angular: Vector3::zeros() },
    }
}

/// `Sᵀ f` written into `out` (length nv of the joint).
#[inline]
fn project_force(kind: &JointKind, f: &Force, out: &mut [f64]) {
    match kind {
        JointKind::FreeFlyer => out.copy_from_slice(f.to_vector().as_slice()),
        JointKind::Revolute { axis } => out[0] = axis.dot(&f.angular),
        JointKind::Prismatic { axis } => out[0] = axis.dot(&f.linear),
    }
}

/// Column `k` of the joint's motion subspace.
#[inline]
fn subspace_column(kind: &JointKind, k: usize) -> Motion {
    match kind {
        JointKind::FreeFlyer => {
            let mut e = Vector6::zeros();
            e[k] = 1.0;
            Motion::from_vector(&e)
        }
        JointKind::Revolute { axis } => Motion { linear: Vector3::zeros(), angular: *axis },
        JointKind::Prismatic { axis } => Motion { linear: *axis, angular: Vector3::zeros() },
    }
}

/// Joint placements `li_m_i` and world placements `o_m_i` at `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let m = joint_placement(j, data.axes[i], &q[j.idx_q..j.idx_q + j.nq()]);
        data.li_m_i[i] = m;
        // The universe's placement `o_m_i[0]` is the identity: skip that product.
        data.o_m_i[i] = if j.parent == 0 { m } else { data.o_m_i[j.parent].compose(&m) };
    }
}

/// Forward kinematics with body twists (`data.v`) at `(q, v)`.
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let vj = motion_subspace(&j.kind, &v[j.idx_v..j.idx_v + j.nv()]);
        data.v[i] = data.li_m_i[i].act_inv_motion(&data.v[j.parent]) + vj;
    }
}

/// World placements of every frame (after a forward-kinematics pass).
pub fn update_frame_placements(model: &Model, data: &mut Data) {
    for (k, f) in model.frames.iter().enumerate() {
        data.o_m_f[k] = data.o_m_i[f.parent_joint].compose(&f.placement);
    }
}

/// The robot as line segments for a stick figure, in world coordinates
/// (after [`forward_kinematics`] and [`update_frame_placements`]): each
/// movable joint's origin joined to its parent joint's, and each frame of a
/// link merged by a fixed joint (a foot) or operational frame (a foot
/// point) to the origin of the joint that carries it. The root joint has no
/// segment of its own.
pub fn skeleton(model: &Model, data: &Data) -> Vec<[[f64; 3]; 2]> {
    let point = |p: &Vector3<f64>| [p.x, p.y, p.z];
    let joints = (2..model.njoints()).map(|i| {
        let parent = model.joints[i].parent;
        [point(&data.o_m_i[parent].translation), point(&data.o_m_i[i].translation)]
    });
    let tips = model
        .frames
        .iter()
        .enumerate()
        // Frames on the universe (its own) carry no body.
        .filter(|(_, f)| {
            f.parent_joint > 0 && matches!(f.kind, FrameKind::FixedJoint | FrameKind::Operational)
        })
        .map(|(k, f)| {
            [point(&data.o_m_i[f.parent_joint].translation), point(&data.o_m_f[k].translation)]
        });
    joints.chain(tips).collect()
}

/// Recursive Newton-Euler: `τ = M(q) a + b(q, v) + g(q)`, into `data.tau`.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> &'d DVector<f64> {
    rnea_pass(model, data, q, Some(v), Some(a));
    &data.tau
}

/// `b(q, v) + g(q)` (RNEA with zero acceleration), into `data.nle`.
pub fn nonlinear_effects<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
) -> &'d DVector<f64> {
    rnea_pass(model, data, q, Some(v), None);
    data.nle.copy_from(&data.tau);
    &data.nle
}

/// The generalized gravity `g(q)` (RNEA with zero velocity and acceleration), into `data.gravity`.
pub fn gravity<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DVector<f64> {
    rnea_pass(model, data, q, None, None);
    data.gravity.copy_from(&data.tau);
    &data.gravity
}

fn rnea_pass(model: &Model, data: &mut Data, q: &[f64], v: Option<&[f64]>, a: Option<&[f64]>) {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, v, a);
}

/// RNEA's two passes on the joint placements of a forward-kinematics pass,
/// into `data.tau`; `None` stands for a zero vector.
fn rnea_after_kinematics(model: &Model, data: &mut Data, v: Option<&[f64]>, a: Option<&[f64]>) {
    // Gravity enters as an upward acceleration of the universe.
    data.v[0] = Motion::zero();
    data.a[0] = Motion { linear: -model.gravity, angular: Vector3::zeros() };
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let (iv, nv) = (j.idx_v, j.nv());
        let x = &data.li_m_i[i];
        let mut vi = x.act_inv_motion(&data.v[j.parent]);
        let mut ai = x.act_inv_motion(&data.a[j.parent]);
        if let Some(v) = v {
            let vj = motion_subspace(&j.kind, &v[iv..iv + nv]);
            vi += vj;
            ai += vi.cross_motion(&vj);
        }
        if let Some(a) = a {
            ai += motion_subspace(&j.kind, &a[iv..iv + nv]);
        }
        let inertia = &model.inertias[i];
        data.f[i] = inertia.mul_motion(&ai) + vi.cross_force(&inertia.mul_motion(&vi));
        data.v[i] = vi;
        data.a[i] = ai;
    }
    for i in (1..model.njoints()).rev() {
        let j = &model.joints[i];
        let (iv, nv) = (j.idx_v, j.nv());
        project_force(&j.kind, &data.f[i], &mut data.tau.as_mut_slice()[iv..iv + nv]);
        if j.parent > 0 {
            let fp = data.li_m_i[i].act_force(&data.f[i]);
            data.f[j.parent] += fp;
        }
    }
    if let Some(a) = a {
        // The armature's inertia moves with its joint's rate alone.
        for ((t, ak), arm) in data.tau.iter_mut().zip(a).zip(model.armature()) {
            *t += arm * ak;
        }
    }
}

/// Composite rigid-body algorithm: the mass matrix `M(q)`, both triangles, into `data.mass_matrix`.
///
/// Runs in the world frame (Pinocchio's `Convention::WORLD`): the body
/// inertias are moved to the world once, composites are plain sums, and an
/// entry `M[r, k] = J_rᵀ (Y_i J_k)` is a 6-term dot product with the world
/// joint Jacobian instead of a force carried joint by joint up the tree. As a
/// by-product `data.j_world` holds the joint Jacobians at `q`.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DMatrix<f64> {
    forward_kinematics(model, data, q);
    fill_joint_jacobians(model, data);
    crba_after_jacobians(model, data);
    &data.mass_matrix
}

/// World-frame CRBA on the world placements and joint Jacobians; leaves the
/// world composite inertias in `data.ycrb` (`ycrb[0]` is the whole robot).
fn crba_after_jacobians(model: &Model, data: &mut Data) {
    data.ycrb[0] = model.inertias[0];
    for i in 1..model.njoints() {
        data.ycrb[i] = model.inertias[i].transformed(&data.o_m_i[i]);
    }
    let n = data.mass_matrix.nrows();
    let jw = data.j_world.as_slice();
    let m = data.mass_matrix.as_mut_slice();
    let col = |k: usize| -> Motion {
        let c = &jw[6 * k..6 * k + 6];
        Motion { linear: Vector3::new(c[0], c[1], c[2]), angular: Vector3::new(c[3], c[4], c[5]) }
    };
    for i in (1..model.njoints()).rev() {
        let j = &model.joints[i];
        let y = data.ycrb[i];
        for k in j.idx_v..j.idx_v + j.nv() {
            let f = y.mul_motion(&col(k));
            // Every dof on the path from k to the root (k itself first).
            let mut r = k;
            while r != NO_PARENT {
                let value = col(r).dot_force(&f);
                m[r + n * k] = value;
                m[k + n * r] = value;
                r = model.dof_parent[r];
            }
        }
        data.ycrb[j.parent] += y;
    }
    for (k, arm) in model.armature().iter().enumerate() {
        m[k + n * k] += arm;
    }
}
/// Articulated-body algorithm: `q̈ = M⁻¹ (τ − b − g)`, into `data.ddq`.
pub fn aba<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> &'d DVector<f64> {
    forward_kinematics(model, data, q);
    data.v[0] = Motion::zero();
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let vj = motion_subspace(&j.kind, &v[j.idx_v..j.idx_v + j.nv()]);
        let vi = data.li_m_i[i].act_inv_motion(&data.v[j.parent]) + vj;
        data.v[i] = vi;
        data.c[i] = vi.cross_motion(&vj);
        let inertia = &model.inertias[i];
        data.ia[i] = inertia.matrix();
        data.pa[i] = vi.cross_force(&inertia.mul_motion(&vi));
    }
    for i in (1..model.njoints()).rev() {
        let j = &model.joints[i];
        let iv = j.idx_v;
        let ia = data.ia[i];
        let pa = data.pa[i].to_vector();
        // Articulated inertia and bias seen through the joint:
        // Iᵃ = Iᴬ − U D⁻¹ Uᵀ,  pᵃ = pᴬ + Iᵃ c + U D⁻¹ u.
        let (ia_a, pa_a) = match &j.kind {
            JointKind::FreeFlyer => {
                // U = D = Iᴬ: keep D⁻¹ u (one Cholesky solve, no inverse);
                // then Iᵃ = 0 and pᵃ = pᴬ + u = τ.
                let mut ub = Vector6::from_column_slice(&tau[iv..iv + 6]);
                let ok = match ia.cholesky() {
                    Some(ch) => {
                        ub -= pa;
                        ch.solve_mut(&mut ub);
                        true
                    }
                    None => false,
                };
                data.u_bias[i] = if ok { ub } else { Vector6::zeros() };
                data.d_inv[i] = if ok { 1.0 } else { 0.0 };
                (Matrix6::zeros(), Vector6::from_column_slice(&tau[iv..iv + 6]))
            }
            JointKind::Revolute { .. } | JointKind::Prismatic { .. } => {
                // S is a unit column: an axis-aligned revolute joint reads U = Iᴬ S off Iᴬ.
                let s = subspace_column(&j.kind, 0).to_vector();
                let u = match (&j.kind, data.axes[i]) {
                    (JointKind::Revolute { .. }, Axis::X) => ia.column(3).into_owned(),
                    (JointKind::Revolute { .. }, Axis::Y) => ia.column(4).into_owned(),
                    (JointKind::Revolute { .. }, Axis::Z) => ia.column(5).into_owned(),
                    _ => ia * s,
                };
                // The armature adds to the joint-space inertia D = Sᵀ Iᴬ S only.
                let d = s.dot(&u) + model.armature()[iv];
                let dinv = if d > 0.0 { 1.0 / d } else { 0.0 };
                let ub = tau[iv] - s.dot(&pa);
                data.u[i] = u;
                data.d_inv[i] = dinv;
                data.u_bias[i][0] = ub;
                let ia_a = ia - u * (u.transpose() * dinv);
                let pa_a = pa + u * (dinv * ub) + ia_a * data.c[i].to_vector();
                (ia_a, pa_a)
            }
        };
        if j.parent > 0 {
            data.ia[j.parent] += data.li_m_i[i].transport_inertia_matrix(&ia_a);
            let pf = data.li_m_i[i].act_force(&Force::from_vector(&pa_a));
            data.pa[j.parent] += pf;
        }
    }
    data.a[0] = Motion { linear: -model.gravity, angular: Vector3::zeros() };
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let (iv, nv) = (j.idx_v, j.nv());
        let ai = data.li_m_i[i].act_inv_motion(&data.a[j.parent]) + data.c[i];
        let aiv = ai.to_vector();
        let mut qdd = [0.0; 6];
        match j.kind {
            // q̈ = D⁻¹ (u − Uᵀ a) = (Iᴬ)⁻¹ u − a (or 0 for a singular base inertia).
            JointKind::FreeFlyer if data.d_inv[i] > 0.0 => {
                for r in 0..6 {
                    qdd[r] = data.u_bias[i][r] - aiv[r];
                }
            }
            JointKind::FreeFlyer => {}
            _ => qdd[0] = data.d_inv[i] * (data.u_bias[i][0] - data.u[i].dot(&aiv)),
        }
        data.ddq.as_mut_slice()[iv..iv + nv].copy_from_slice(&qdd[..nv]);
        data.a[i] = ai + motion_subspace(&j.kind, &qdd[..nv]);
    }
    &data.ddq
}

/// `M(q)⁻¹` into `data.minv`, through a sparse `Lᵀ D L` factorisation that
/// follows the tree (Featherstone 2005), so branches cost nothing.
pub fn minv<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DMatrix<f64> {
    crba(model, data, q);
    factor_ltdl(model, data);
    invert_from_ltdl(model, data);
    &data.minv
}

/// `M⁻¹` into `data.minv` from the mass matrix already in `data` (after
/// [`crba`] or [`compute_all_terms`]), without another CRBA pass.
pub fn minv_from_mass_matrix<'d>(model: &Model, data: &'d mut Data) -> &'d DMatrix<f64> {
    factor_ltdl(model, data);
    invert_from_ltdl(model, data);
    &data.minv
}

/// `M⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ` column by column, using the symmetry of the result.
///
/// Column `c` solves `M x = e_c`. The first substitution (`L⁻ᵀ e_c`) is zero
/// below `c` and 1 at `c`, so only `x[c..]` needs the last one, and the
/// entries `x[i]`, `i < c`, it reads are `M⁻¹[i, c] = M⁻¹[c, i]`, already
/// written by the earlier columns:
/// about `nv² · depth / 2` multiply-adds in all instead of `nv` full solves.
fn invert_from_ltdl(model: &Model, data: &mut Data) {
    let n = model.nv;
    let lambda = &model.dof_parent;
    let l = data.ltdl.as_slice();
    let mi = data.minv.as_mut_slice();
    for c in 0..n {
        for k in c..n {
            let mut acc = if k == c { 1.0 / l[c + n * c] } else { 0.0 };
            let mut i = lambda[k];
            while i != NO_PARENT {
                // Rows i < c of this column were mirrored in from column i.
                acc -= l[k + n * i] * mi[i + n * c];
                i = lambda[i];
            }
            mi[k + n * c] = acc;
            mi[c + n * k] = acc;
        }
    }
}

/// Solves `M x = b` in place with the factor from the last [`minv`] or [`factor_mass_matrix`].
pub fn solve_mass_matrix(model: &Model, data: &Data, b: &mut DVector<f64>) {
    solve_ltdl(model, &data.ltdl, b);
}

/// Factorises the current `data.mass_matrix` for [`solve_mass_matrix`].
pub fn factor_mass_matrix(model: &Model, data: &mut Data) {
    factor_ltdl(model, data);
}

/// Featherstone's `Lᵀ D L` factorisation on the tree sparsity, in place in
/// `data.ltdl` (column-major: `L[k, i]` for each ancestor dof `i` of `k` below
/// the diagonal, `D` on it).
fn factor_ltdl(model: &Model, data: &mut Data) {
    let n = model.nv;
    data.ltdl.copy_from(&data.mass_matrix);
    let h = data.ltdl.as_mut_slice();
    let lambda = &model.dof_parent;
    for k in (0..n).rev() {
        let dk = h[k + n * k];
        let mut i = lambda[k];
        while i != NO_PARENT {
            let a = h[k + n * i] / dk;
            let mut j = i;
            while j != NO_PARENT {
                h[i + n * j] -= a * h[k + n * j];
                j = lambda[j];
            }
            h[k + n * i] = a;
            i = lambda[i];
        }
    }
}

fn solve_ltdl(model: &Model, l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let lambda = &model.dof_parent;
    let n = model.nv;
    for k in (0..n).rev() {
        let mut i = lambda[k];
        while i != NO_PARENT {
            b[i] -= l[(k, i)] * b[k];
            i = lambda[i];
        }
    }
    for k in 0..n {
        b[k] /= l[(k, k)];
    }
    for k in 0..n {
        let mut i = lambda[k];
        while i != NO_PARENT {
            b[k] -= l[(k, i)] * b[i];
            i = lambda[i];
        }
    }
}

/// Joint Jacobian columns in the world frame (`data.j_world`), after forward kinematics at `q`.
pub fn compute_joint_jacobians(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    fill_joint_jacobians(model, data);
}

/// `data.j_world` from the world placements: column `k` is the world twist
/// `(p × R s, R s)` of the joint's unit motion `s`.
fn fill_joint_jacobians(model: &Model, data: &mut Data) {
    let jw = data.j_world.as_mut_slice();
    let mut put = |k: usize, lin: &Vector3<f64>, ang: &Vector3<f64>| {
        jw[6 * k..6 * k + 6].copy_from_slice(&[lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]);
    };
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let (r, p) = (&data.o_m_i[i].rotation, &data.o_m_i[i].translation);
        match &j.kind {
            JointKind::FreeFlyer => {
                for k in 0..3 {
                    let rk = r.column(k).into_owned();
                    put(j.idx_v + k, &rk, &Vector3::zeros());
                    put(j.idx_v + 3 + k, &p.cross(&rk), &rk);
                }
            }
            JointKind::Revolute { axis } => {
                let w = rotate_axis(r, data.axes[i], axis);
                put(j.idx_v, &p.cross(&w), &w);
            }
            JointKind::Prismatic { axis } => {
                put(j.idx_v, &rotate_axis(r, data.axes[i], axis), &Vector3::zeros());
            }
        }
    }
}

/// Everything a whole-body controller reads each tick, from one
/// forward-kinematics pass: the mass matrix (both triangles, as [`crba`]),
/// `b + g` (`data.nle`, as [`nonlinear_effects`]), the world joint Jacobians
/// (`data.j_world`, as [`compute_joint_jacobians`]), the body twists
/// (`data.v`), the CoM (`data.com`) and its Jacobian (`data.com_jacobian`, as
/// [`com_jacobian`]). Frame Jacobians follow with [`frame_jacobian`].
///
/// Sharing the pass saves two of the three kinematics passes the separate
/// calls make, and the CoM Jacobian comes from the world composite inertias
/// of CRBA (subtree mass and first moment) instead of a pass of its own, as
/// Pinocchio's `computeAllTerms` does.
pub fn compute_all_terms(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    rnea_after_kinematics(model, data, Some(v), None);
    data.nle.copy_from(&data.tau);
    fill_joint_jacobians(model, data);
    crba_after_jacobians(model, data);
    for i in 0..model.njoints() {
        data.subtree_mass[i] = data.ycrb[i].mass;
        data.subtree_moment[i] = data.ycrb[i].first_moment;
    }
    com_jacobian_from_subtrees(model, data);
}

/// World-aligned Jacobian of a frame (`[linear of the frame origin; angular]`,
/// 6×nv) into `out`, from `data.j_world` (see [`compute_joint_jacobians`]).
pub fn frame_jacobian(model: &Model, data: &Data, frame: usize, out: &mut Matrix6xX<f64>) {
    let f = &model.frames[frame];
    let p = data.o_m_i[f.parent_joint].transform_point(&f.placement.translation);
    out.fill(0.0);
    for &i in &model.supports[f.parent_joint] {
        let j = &model.joints[i];
        for k in j.idx_v..j.idx_v + j.nv() {
            let col = data.j_world.column(k);
            let w = Vector3::new(col[3], col[4], col[5]);
            let lin = Vector3::new(col[0], col[1], col[2]) + w.cross(&p);
            out.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            out.fixed_view_mut::<3, 1>(3, k).copy_from(&w);
        }
    }
}

/// Placement of a frame in the world, after forward kinematics.
pub fn frame_placement(model: &Model, data: &Data, frame: usize) -> Se3 {
    let f = &model.frames[frame];
    data.o_m_i[f.parent_joint].compose(&f.placement)
}

/// World-aligned twist of a frame `[linear of its origin; angular]`, after [`forward_kinematics_velocity`].
pub fn frame_velocity(model: &Model, data: &Data, frame: usize) -> Motion {
    let f = &model.frames[frame];
    let vf = f.placement.act_inv_motion(&data.v[f.parent_joint]);
    let r = data.o_m_i[f.parent_joint].rotation * f.placement.rotation;
    Motion { linear: r * vf.linear, angular: r * vf.angular }
}

/// The classical acceleration bias `J̇ v` of a frame, world-aligned
/// (`[classical linear acceleration of the origin; angular]` at `q̈ = 0`).
/// Recomputes the velocity pass at `(q, v)`.
pub fn frame_acceleration_bias(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    frame: usize,
) -> Motion {
    forward_kinematics_velocity(model, data, q, v);
    data.a[0] = Motion::zero();
    for &i in &model.supports[model.frames[frame].parent_joint] {
        let j = &model.joints[i];
        let vj = motion_subspace(&j.kind, &v[j.idx_v..j.idx_v + j.nv()]);
        data.a[i] = data.li_m_i[i].act_inv_motion(&data.a[j.parent]) + data.v[i].cross_motion(&vj);
    }
    let f = &model.frames[frame];
    let af = f.placement.act_inv_motion(&data.a[f.parent_joint]);
    let vf = f.placement.act_inv_motion(&data.v[f.parent_joint]);
    let r = data.o_m_i[f.parent_joint].rotation * f.placement.rotation;
    Motion { linear: r * (af.linear + vf.angular.cross(&vf.linear)), angular: r * af.angular }
}

/// [`frame_acceleration_bias`] from the zero-acceleration pass that
/// [`compute_all_terms`] (or [`nonlinear_effects`]) already made: `data.v`
/// and `data.a` hold the twists and the accelerations at `q̈ = 0`, the latter
/// with gravity's offset, which is uniform (`−g` on every body's origin) and
/// removed here. No pass of its own.
pub fn frame_acceleration_bias_from_pass(model: &Model, data: &Data, frame: usize) -> Motion {
    let f = &model.frames[frame];
    let af = f.placement.act_inv_motion(&data.a[f.parent_joint]);
    let vf = f.placement.act_inv_motion(&data.v[f.parent_joint]);
    let r = data.o_m_i[f.parent_joint].rotation * f.placement.rotation;
    Motion {
        linear: r * (af.linear + vf.angular.cross(&vf.linear)) + model.gravity,
        angular: r * af.angular,
    }
}

/// Centre of mass in the world (`data.com`), after forward kinematics; also fills the subtree sums.
pub fn center_of_mass(model: &Model, data: &mut Data) -> Vector3<f64> {
    for i in 0..model.njoints() {
        let inertia = &model.inertias[i];
        data.subtree_mass[i] = inertia.mass;
        data.subtree_moment[i] = data.o_m_i[i].rotation * inertia.first_moment
            + data.o_m_i[i].translation * inertia.mass;
    }
    for i in (1..model.njoints()).rev() {
        let p = model.joints[i].parent;
        data.subtree_mass[p] += data.subtree_mass[i];
        let h = data.subtree_moment[i];
        data.subtree_moment[p] += h;
    }
    let total = data.subtree_mass[0];
    data.com = if total > 0.0 { data.subtree_moment[0] / total } else { Vector3::zeros() };
    data.com
}

/// CoM Jacobian (3×nv, world) into `data.com_jacobian`, after [`compute_joint_jacobians`].
pub fn com_jacobian<'d>(model: &Model, data: &'d mut Data) -> &'d Matrix3xX<f64> {
    center_of_mass(model, data);
    com_jacobian_from_subtrees(model, data);
    &data.com_jacobian
}

/// `data.com` and `data.com_jacobian` from the subtree masses and world first
/// moments: a joint moving with world twist `(v, ω)` moves its subtree's
/// centre of mass at `v + ω × c`, weighted by the subtree's mass share.
fn com_jacobian_from_subtrees(model: &Model, data: &mut Data) {
    let total = data.subtree_mass[0];
    let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
    data.com = data.subtree_moment[0] * inv;
    let jw = data.j_world.as_slice();
    let jc = data.com_jacobian.as_mut_slice();
    for i in 1..model.njoints() {
        let j = &model.joints[i];
        let (m, h) = (data.subtree_mass[i] * inv, data.subtree_moment[i] * inv);
        for k in j.idx_v..j.idx_v + j.nv() {
            let c = &jw[6 * k..6 * k + 6];
            let w = Vector3::new(c[3], c[4], c[5]);
            let lin = Vector3::new(c[0], c[1], c[2]) * m + w.cross(&h);
            jc[3 * k..3 * k + 3].copy_from_slice(lin.as_slice());
        }
    }
}

/// CoM velocity `J_com v` (`data.com_velocity`), after [`com_jacobian`].
pub fn com_velocity(data: &mut Data, v: &[f64]) -> Vector3<f64> {
    let mut cv = Vector3::zeros();
    for (k, vk) in v.iter().enumerate() {
        cv += data.com_jacobian.column(k) * *vk;
    }
    data.com_velocity = cv;
    cv
}

/// Kinetic energy `½ vᵀ M v` from the body twists of a velocity pass (and the armature).
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> f64 {
    forward_kinematics_velocity(model, data, q, v);
    let bodies: f64 = (1..model.njoints())
        .map(|i| 0.5 * data.v[i].dot_force(&model.inertias[i].mul_motion(&data.v[i])))
        .sum();
    let armature: f64 = model.armature().iter().zip(v).map(|(a, vk)| 0.5 * a * vk * vk).sum();
    bodies + armature
}

/// Potential energy `−m gᵀ c` of gravity.
pub fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    let com = center_of_mass(model, data);
    -data.subtree_mass[0] * model.gravity.dot(&com)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::configuration::random_configuration;
    use crate::urdf::model_from_urdf_str;

    /// A tree with unaligned and negative axes and a prismatic joint, so that
    /// the general paths are covered alongside Hume's axis-aligned joints.
    const TREE: &str = r#"<robot name="t">
      <link name="base"><inertial><mass value="3"/><origin xyz="0.1 0 0.05"/>
        <inertia ixx="0.1" ixy="0.01" ixz="0" iyy="0.2" iyz="0.02" izz="0.3"/></inertial></link>
      <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
        <origin xyz="0.1 0.2 0" rpy="0.3 -0.2 0.5"/><axis xyz="0.6 0 0.8"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <link name="l1"><inertial><mass value="1"/><origin xyz="0 0.1 0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>
      <joint name="b" type="prismatic"><parent link="l1"/><child link="l2"/>
        <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
        <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
      <link name="l2"><inertial><mass value="0.5"/><origin xyz="0 0 0.1"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
      <joint name="c" type="continuous"><parent link="base"/><child link="l3"/>
        <origin xyz="-0.2 0 0" rpy="0 0.4 0"/><axis xyz="0 -1 0"/></joint>
      <link name="l3"><inertial><mass value="0.7"/><origin xyz="0 0 -0.2"/>
        <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
      <joint name="d" type="revolute"><parent link="l3"/><child link="l4"/>
        <origin xyz="0 0 -0.4"/><axis xyz="1 0 0"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <link name="l4"><inertial><mass value="0.4"/><origin xyz="0 0 -0.1"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
    </robot>"#;

    fn models() -> Vec<Model> {
        let hume = include_str!("../../deploy/robots/hume/hume.urdf");
        let mut geared = model_from_urdf_str(TREE, "tree.urdf").unwrap();
        for i in 2..geared.njoints() {
            geared.set_armature(i, 0.01 * i as f64);
        }
        vec![
            model_from_urdf_str(hume, "hume.urdf").unwrap(),
            model_from_urdf_str(TREE, "tree.urdf").unwrap(),
            geared,
        ]
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    #[test]
    fn compute_all_terms_matches_the_separate_routines() {
        for model in models() {
            let mut seed = 17u64;
            let mut sample = move || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..20 {
                let q = random_configuration(&model, &mut sample);
                let v: Vec<f64> = (0..model.nv).map(|_| 2.0 * sample() - 1.0).collect();
                let mut sep = Data::new(&model);
                crba(&model, &mut sep, &q);
                nonlinear_effects(&model, &mut sep, &q, &v);
                compute_joint_jacobians(&model, &mut sep, &q);
                com_jacobian(&model, &mut sep);
                let mut all = Data::new(&model);
                compute_all_terms(&model, &mut all, &q, &v);
                assert!(close(all.mass_matrix.as_slice(), sep.mass_matrix.as_slice()));
                assert!(close(all.nle.as_slice(), sep.nle.as_slice()));
                assert!(close(all.j_world.as_slice(), sep.j_world.as_slice()));
                assert!(close(all.com.as_slice(), sep.com.as_slice()));
                assert!(close(all.com_jacobian.as_slice(), sep.com_jacobian.as_slice()));
            }
        }
    }

    #[test]
    fn minv_inverts_the_mass_matrix_and_aba_solves_with_it() {
        for model in models() {
            let mut data = Data::new(&model);
            let q = random_configuration(&model, {
                let mut k = 0.0;
                move || {
                    k += 0.377;
                    k % 1.0
                }
            });
            let v: Vec<f64> = (0..model.nv).map(|k| (k as f64 * 0.7).sin()).collect();
            let tau: Vec<f64> = (0..model.nv).map(|k| (k as f64 * 1.3).cos()).collect();
            let mi = minv(&model, &mut data, &q).clone();
            let m = data.mass_matrix.clone();
            let eye = DMatrix::<f64>::identity(model.nv, model.nv);
            assert!(close((&mi * &m).as_slice(), eye.as_slice()));
            let b = nonlinear_effects(&model, &mut data, &q, &v).clone();
            let expected = &mi * (DVector::from_column_slice(&tau) - b);
            assert!(close(aba(&model, &mut data, &q, &v, &tau).as_slice(), expected.as_slice()));
        }
    }

    #[test]
    fn axis_classes_follow_the_joint_axes() {
        let tree = &models()[1];
        let classes: Vec<Axis> = tree.joints.iter().map(|j| Axis::of(&j.kind)).collect();
        let by_name = |n: &str| classes[tree.joint_id(n).unwrap()];
        assert_eq!(by_name("a"), Axis::General);
        assert_eq!(by_name("b"), Axis::Z);
        assert_eq!(by_name("c"), Axis::General);
        assert_eq!(by_name("d"), Axis::X);
    }
}
