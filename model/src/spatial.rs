//! Spatial algebra in Pinocchio's conventions: a motion or force 6-vector is
//! `[linear; angular]`, a placement `X = (R, p)` maps child coordinates to
//! parent coordinates (`x_parent = R x_child + p`).
//!
//! Everything here is fixed-size and `Copy`, so the dynamics routines can run
//! without touching the heap.

use nalgebra::{Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};

/// Skew-symmetric matrix `[a]×` with `[a]× b = a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A rigid placement (element of SE(3)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self { rotation, translation }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self { rotation: *r.to_rotation_matrix().matrix(), translation: Vector3::from(xyz) }
    }

    /// Placement from a translation and a unit quaternion stored `(x, y, z, w)`.
    pub fn from_translation_quaternion(p: &Vector3<f64>, xyzw: [f64; 4]) -> Self {
        let q = UnitQuaternion::new_unchecked(Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]));
        Self { rotation: *q.to_rotation_matrix().matrix(), translation: *p }
    }

    /// `self * other`.
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 { rotation: rt, translation: -(rt * self.translation) }
    }

    /// `self⁻¹ * other`, without forming the inverse.
    #[inline]
    pub fn inverse_compose(&self, other: &Se3) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt * other.rotation,
            translation: rt * (other.translation - self.translation),
        }
    }

    #[inline]
    pub fn transform_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }

    /// Motion expressed in the child frame → parent frame.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rotation * m.angular;
        Motion { linear: self.rotation * m.linear + self.translation.cross(&angular), angular }
    }

    /// Motion expressed in the parent frame → child frame.
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
            angular: rt * m.angular,
        }
    }

    /// Force expressed in the child frame → parent frame.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let linear = self.rotation * f.linear;
        Force { linear, angular: self.rotation * f.angular + self.translation.cross(&linear) }
    }

    /// Force expressed in the parent frame → child frame.
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force {
            linear: rt * f.linear,
            angular: rt * (f.angular - self.translation.cross(&f.linear)),
        }
    }

    /// The 6×6 motion transform that maps parent-frame motions into the child
    /// frame (`act_inv_motion` as a matrix), used by ABA's inertia transport.
    pub fn inverse_motion_matrix(&self) -> Matrix6<f64> {
        let rt = self.rotation.transpose();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rt * skew(&self.translation)));
        x
    }
}

impl Se3 {
    /// A symmetric 6×6 inertia-like matrix (an articulated-body inertia) of
    /// the child frame, seen from the parent frame: `Xᵀ I X` with
    /// `X =` [`Se3::inverse_motion_matrix`].
    ///
    /// Done by 3×3 blocks `[A B; Bᵀ D]`: rotate each block (`R A Rᵀ`, …), then
    /// shift by `P = [p]×`, `B ← B − A P`, `D ← D − Bᵀ P + P B` (the new `B`),
    /// roughly half the work of the two dense 6×6 products.
    pub fn transport_inertia_matrix(&self, ia: &Matrix6<f64>) -> Matrix6<f64> {
        let r = &self.rotation;
        let rt = r.transpose();
        let a = ia.fixed_view::<3, 3>(0, 0);
        let b = ia.fixed_view::<3, 3>(0, 3);
        let d = ia.fixed_view::<3, 3>(3, 3);
        let a1 = r * a * rt;
        let b1 = r * b * rt;
        let d1 = r * d * rt;
        let p = skew(&self.translation);
        let b2 = b1 - a1 * p;
        let d2 = d1 - b1.transpose() * p + p * b2;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&a1);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&b2);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&b2.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&d2);
        out
    }
}

/// A spatial motion vector (twist or spatial acceleration).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Motion {
    pub const fn zero() -> Self {
        Self { linear: Vector3::new(0.0, 0.0, 0.0), angular: Vector3::new(0.0, 0.0, 0.0) }
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self { linear: Vector3::new(v[0], v[1], v[2]), angular: Vector3::new(v[3], v[4], v[5]) }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    /// Motion cross product `self × m`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Force cross product `self ×* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// Linear velocity of the point `r` (same coordinates) of a body moving with this twist.
    #[inline]
    pub fn point_velocity(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.linear + self.angular.cross(r)
    }

    #[inline]
    pub fn dot_force(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion { linear: self.linear + o.linear, angular: self.angular + o.angular }
    }
}

impl std::ops::AddAssign for Motion {
    #[inline]
    fn add_assign(&mut self, o: Motion) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Mul<f64> for Motion {
    type Output = Motion;
    #[inline]
    fn mul(self, s: f64) -> Motion {
        Motion { linear: self.linear * s, angular: self.angular * s }
    }
}

/// A spatial force vector (wrench), `[force; moment]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Force {
    pub const fn zero() -> Self {
        Self { linear: Vector3::new(0.0, 0.0, 0.0), angular: Vector3::new(0.0, 0.0, 0.0) }
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self { linear: Vector3::new(v[0], v[1], v[2]), angular: Vector3::new(v[3], v[4], v[5]) }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force { linear: self.linear + o.linear, angular: self.angular + o.angular }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    #[inline]
    fn sub(self, o: Force) -> Force {
        Force { linear: self.linear - o.linear, angular: self.angular - o.angular }
    }
}

/// Spatial inertia stored as mass `m`, first moment `h = m c` and rotational
/// inertia about the frame origin `I_o`. In this form, transport between frames
/// and the sum of two bodies need no division, so massless bodies are harmless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    pub fn zero() -> Self {
        Self { mass: 0.0, first_moment: Vector3::zeros(), rotational: Matrix3::zeros() }
    }

    /// From mass, centre of mass and the rotational inertia about the centre of mass.
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_at_com: Matrix3<f64>) -> Self {
        let c = skew(&com);
        Self { mass, first_moment: com * mass, rotational: inertia_at_com - c * c * mass }
    }

    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 { self.first_moment / self.mass } else { Vector3::zeros() }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_at_com(&self) -> Matrix3<f64> {
        if self.mass > 0.0 {
            let c = skew(&self.com());
            self.rotational + c * c * self.mass
        } else {
            self.rotational
        }
    }

    /// Momentum `I v` of a body moving with twist `v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            linear: v.linear * self.mass - self.first_moment.cross(&v.angular),
            angular: self.first_moment.cross(&v.linear) + self.rotational * v.angular,
        }
    }

    /// The same body expressed in the parent frame of placement `x`.
    ///
    /// Written out with the identity `[a]×[b]× = b aᵀ − (a·b) I`, so only the
    /// six distinct entries of the symmetric result are formed and
    /// `R I Rᵀ` costs one full product plus a half one: this transport runs
    /// once per body in CRBA and in every world-frame pass.
    #[inline]
    pub fn transformed(&self, x: &Se3) -> Inertia {
        let r = &x.rotation;
        let h = r * self.first_moment;
        let p = &x.translation;
        let m = self.mass;
        let ri = r * self.rotational;
        // rot = (R I) Rᵀ, symmetric: row a of RI dotted with row b of R.
        let rr = |a: usize, b: usize| {
            ri[(a, 0)] * r[(b, 0)] + ri[(a, 1)] * r[(b, 1)] + ri[(a, 2)] * r[(b, 2)]
        };
        // I' = R I Rᵀ − (p hᵀ + h pᵀ) + 2 (h·p) I − m (p pᵀ − (p·p) I)
        let diag = 2.0 * h.dot(p) + m * p.norm_squared();
        let e = |a: usize, b: usize| rr(a, b) - (p[a] * h[b] + h[a] * p[b]) - m * p[a] * p[b];
        let (xx, yy, zz) = (e(0, 0) + diag, e(1, 1) + diag, e(2, 2) + diag);
        let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
        Inertia {
            mass: m,
            first_moment: h + p * m,
            rotational: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }

    /// The 6×6 matrix of the inertia, `[m I, -[h]×; [h]×, I_o]`.
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let sh = skew(&self.first_moment);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sh));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&sh);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotational);
        m
    }
}

impl std::ops::AddAssign for Inertia {
    #[inline]
    fn add_assign(&mut self, o: Inertia) {
        self.mass += o.mass;
        self.first_moment += o.first_moment;
        self.rotational += o.rotational;
    }
}

/// SO(3) exponential of a rotation vector.
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    *UnitQuaternion::from_scaled_axis(*w).to_rotation_matrix().matrix()
}

/// SE(3) exponential of a twist `[v; ω]` (body frame), as Pinocchio's `exp6`.
pub fn exp_se3(m: &Motion) -> Se3 {
    let w = &m.angular;
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let sw = skew(w);
    // V = I + (1 - cos t)/t² [w]× + (t - sin t)/t³ [w]×²
    let (a, b) = if t < 1e-4 {
        (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0)
    } else {
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let v = Matrix3::identity() + sw * a + sw * sw * b;
    Se3 { rotation: exp_so3(w), translation: v * m.linear }
}

/// SO(3) logarithm: the rotation vector of `r`, robust near 0 and π.
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    UnitQuaternion::from_rotation_matrix(&rot).scaled_axis()
}

/// SE(3) logarithm, inverse of [`exp_se3`].
pub fn log_se3(x: &Se3) -> Motion {
    let w = log_so3(&x.rotation);
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let sw = skew(&w);
    // V⁻¹ = I - ½[w]× + (1/t²)(1 - t sin t / (2(1 - cos t))) [w]×²
    let c = if t < 1e-4 {
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        (1.0 - t * t.sin() / (2.0 * (1.0 - t.cos()))) / t2
    };
    let v_inv = Matrix3::identity() - sw * 0.5 + sw * sw * c;
    Motion { linear: v_inv * x.translation, angular: w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn inertia_transport_matches_matrix_congruence() {
        let i = Inertia::from_com(
            2.5,
            Vector3::new(0.1, -0.2, 0.3),
            Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, 0.03, 0.02, 0.03, 0.1),
        );
        let x = Se3::from_xyz_rpy([0.3, -0.1, 0.7], [0.4, -0.2, 1.1]);
        // I_parent = X*ᵀ... in matrix form: Xinv_motionᵀ I Xinv_motion
        let xm = x.inverse_motion_matrix();
        let expected = xm.transpose() * i.matrix() * xm;
        assert_relative_eq!(i.transformed(&x).matrix(), expected, epsilon = 1e-12);
    }

    #[test]
    fn articulated_inertia_transport_matches_the_dense_products() {
        let i = Inertia::from_com(
            1.5,
            Vector3::new(-0.1, 0.2, 0.05),
            Matrix3::new(0.2, 0.02, 0.01, 0.02, 0.3, 0.04, 0.01, 0.04, 0.15),
        );
        // An articulated inertia: the rigid one minus a rank-one term.
        let u = i.matrix() * Vector6::new(0.0, 0.0, 0.0, 0.3, -0.8, 0.52);
        let ia = i.matrix() - u * u.transpose() / (2.0 * u.norm());
        let x = Se3::from_xyz_rpy([0.3, -0.1, 0.7], [0.4, -0.2, 1.1]);
        let xm = x.inverse_motion_matrix();
        assert_relative_eq!(
            x.transport_inertia_matrix(&ia),
            xm.transpose() * ia * xm,
            epsilon = 1e-12
        );
    }

    #[test]
    fn exp_log_se3_round_trip() {
        for k in 0..50 {
            let s = k as f64 * 0.13;
            let m = Motion {
                linear: Vector3::new(0.3 * s, -0.2, 0.5),
                angular: Vector3::new(0.1 * s, 0.2 * s.sin(), -0.3 * s.cos()),
            };
            let back = log_se3(&exp_se3(&m));
            assert_relative_eq!(back.to_vector(), m.to_vector(), epsilon = 1e-10);
        }
    }

    #[test]
    fn motion_and_force_transforms_preserve_power() {
        let x = Se3::from_xyz_rpy([0.3, -0.1, 0.7], [0.4, -0.2, 1.1]);
        let v =
            Motion { linear: Vector3::new(1.0, 2.0, 3.0), angular: Vector3::new(-0.5, 0.2, 0.9) };
        let f =
            Force { linear: Vector3::new(0.3, -2.0, 1.0), angular: Vector3::new(0.7, 0.1, -0.4) };
        assert_relative_eq!(
            x.act_motion(&v).dot_force(&x.act_force(&f)),
            v.dot_force(&f),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            x.act_inv_motion(&x.act_motion(&v)).to_vector(),
            v.to_vector(),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            x.act_inv_force(&x.act_force(&f)).to_vector(),
            f.to_vector(),
            epsilon = 1e-12
        );
    }
}
