//! The prismatic inverted pendulum (BRIEF §1) on a height surface, integrated
//! with fixed-step RK4 (BRIEF §2, "Integrator").
//!
//! The CoM is constrained to z = h(x, y); eliminating the leg force gives the
//! closed-form multiplier
//!
//! ```text
//! λ = (g + Q) / (h − pz − hx (x − px) − hy (y − py)),   Q = hxx ẋ² + 2 hxy ẋ ẏ + hyy ẏ²
//! ẍ = λ (x − px),   ÿ = λ (y − py)
//! ```
//!
//! A non-positive denominator means the CoM is not above the foot along the
//! surface: the step is infeasible, reported as [`PipError::Infeasible`],
//! never as NaN. Everything here works on stack values and allocates nothing,
//! because the planners call it thousands of times per plan.

use serde::{Deserialize, Serialize};

use crate::surface::{HeightSurface, LANES};

/// Gravity along −z (BRIEF conventions).
pub const GRAVITY: f64 = 9.81;

/// Smallest leg denominator (m) accepted as feasible. Below this the leg is
/// (numerically) tangent to the surface and λ would overflow.
pub const MIN_DENOMINATOR: f64 = 1e-6;

/// Horizontal CoM state; z follows from the height surface.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipState {
    pub x: f64,
    pub xd: f64,
    pub y: f64,
    pub yd: f64,
}

impl PipState {
    pub const fn new(x: f64, xd: f64, y: f64, yd: f64) -> Self {
        Self { x, xd, y, yd }
    }
    fn axpy(&self, h: f64, d: &[f64; 4]) -> Self {
        Self::new(self.x + h * d[0], self.xd + h * d[1], self.y + h * d[2], self.yd + h * d[3])
    }
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.xd.is_finite() && self.y.is_finite() && self.yd.is_finite()
    }
}

/// Why the PIP could not be integrated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PipError {
    /// The CoM is not above the foot along the surface (BRIEF §1).
    #[error(
        "infeasible PIP state at t = {time:.4} s: leg denominator {denominator:.3e} m is not positive"
    )]
    Infeasible { time: f64, denominator: f64 },
    /// The state left the finite numbers (λ overflowed).
    #[error("PIP state became non-finite at t = {time:.4} s")]
    NonFinite { time: f64 },
}

/// λ of BRIEF §1 at state `s` with the foot at `foot`, or the offending
/// denominator when it is not positive.
#[inline(always)]
pub fn multiplier<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    s: &PipState,
) -> Result<f64, f64> {
    let p = surface.eval(s.x, s.y);
    let dx = s.x - foot[0];
    let dy = s.y - foot[1];
    let denominator = p.h - foot[2] - p.hx * dx - p.hy * dy;
    if denominator.is_nan() || denominator < MIN_DENOMINATOR {
        return Err(denominator);
    }
    let q = p.hxx * s.xd * s.xd + 2.0 * p.hxy * s.xd * s.yd + p.hyy * s.yd * s.yd;
    Ok((GRAVITY + q) / denominator)
}

/// Time derivative of the state: [ẋ, ẍ, ẏ, ÿ].
#[inline(always)]
pub fn derivative<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    s: &PipState,
) -> Result<[f64; 4], f64> {
    let lambda = multiplier(surface, foot, s)?;
    Ok([s.xd, lambda * (s.x - foot[0]), s.yd, lambda * (s.y - foot[1])])
}

/// One classical RK4 step of length `h`.
#[inline(always)]
pub fn rk4_step<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    s: &PipState,
    h: f64,
) -> Result<PipState, f64> {
    let k1 = derivative(surface, foot, s)?;
    let k2 = derivative(surface, foot, &s.axpy(0.5 * h, &k1))?;
    let k3 = derivative(surface, foot, &s.axpy(0.5 * h, &k2))?;
    let k4 = derivative(surface, foot, &s.axpy(h, &k3))?;
    let mut d = [0.0; 4];
    for i in 0..4 {
        d[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0;
    }
    Ok(s.axpy(h, &d))
}

/// Number of equal RK4 steps that cover `duration` with steps no longer than `dt`.
#[inline]
pub fn step_count(duration: f64, dt: f64) -> usize {
    if duration <= 0.0 { 0 } else { ((duration / dt) - 1e-9).ceil().max(1.0) as usize }
}

/// Integrate for `duration` seconds from `s0` (starting at time `t0`), with
/// equal steps no longer than `dt`, calling `observe(t, &state)` after each
/// step. The fixed horizon needs no event detection (BRIEF §2).
pub fn integrate_observed<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    s0: &PipState,
    t0: f64,
    duration: f64,
    dt: f64,
    mut observe: impl FnMut(f64, &PipState),
) -> Result<PipState, PipError> {
    let n = step_count(duration, dt);
    if n == 0 {
        return Ok(*s0);
    }
    let h = duration / n as f64;
    let mut s = *s0;
    for k in 0..n {
        let t = t0 + k as f64 * h;
        s = rk4_step(surface, foot, &s, h)
            .map_err(|denominator| PipError::Infeasible { time: t, denominator })?;
        if !s.is_finite() {
            return Err(PipError::NonFinite { time: t + h });
        }
        observe(t + h, &s);
    }
    Ok(s)
}

/// The predicted path from `s0` over `foot` for `horizon` seconds, `s0`
/// first, then every step no longer than `dt`; it ends early where the PIP
/// leaves the surface's feasible region (what the plots and the dashboard
/// draw after each switch).
pub fn path<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    s0: &PipState,
    horizon: f64,
    dt: f64,
) -> Vec<PipState> {
    let mut out = vec![*s0];
    let _ = integrate_observed(surface, foot, s0, 0.0, horizon, dt, |_, s| out.push(*s));
    out
}

/// [`integrate_observed`] without an observer, monomorphized for the
/// surface's concrete type through [`HeightSurface::pip_integrate`] so that
/// `eval` inlines into the RK4 loop.
#[inline]
pub fn integrate(
    surface: &dyn HeightSurface,
    foot: &[f64; 3],
    s0: &PipState,
    duration: f64,
    dt: f64,
) -> Result<PipState, PipError> {
    surface.pip_integrate(foot, s0, duration, dt)
}

/// The switching state ◇ (BRIEF §2 step 1): the CoM state when the feet
/// swap roles, `time_to_switch` from now, with the current stance foot.
#[inline]
pub fn switching_state(
    surface: &dyn HeightSurface,
    stance: &[f64; 3],
    now: &PipState,
    time_to_switch: f64,
    dt: f64,
) -> Result<PipState, PipError> {
    integrate(surface, stance, now, time_to_switch, dt)
}

/// The reversal residual F(p1) of BRIEF §2 step 2: [ẋ(t′x), ẏ(t′y)] after the
/// switch with stance `foot` (monomorphized per surface like [`integrate`]).
#[inline]
pub fn reversal_velocities(
    surface: &dyn HeightSurface,
    foot: &[f64; 3],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[f64; 2], PipError> {
    surface.pip_reversal_velocities(foot, switch, t_reversal, dt)
}

/// The kernel behind [`reversal_velocities`]: integrates once to the later of
/// the two times, splitting the horizon at the earlier one so both are hit
/// exactly.
#[inline]
pub fn reversal_velocities_generic<S: HeightSurface + ?Sized>(
    surface: &S,
    foot: &[f64; 3],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[f64; 2], PipError> {
    let [tx, ty] = t_reversal;
    let (first, second) = if tx <= ty { (tx, ty) } else { (ty, tx) };
    let a = integrate_observed(surface, foot, switch, 0.0, first, dt, |_, _| {})?;
    let b = integrate_observed(surface, foot, &a, first, second - first, dt, |_, _| {})?;
    Ok(if tx <= ty { [a.xd, b.yd] } else { [b.xd, a.yd] })
}

/// [`LANES`] PIP states side by side, one array per component, integrated
/// in lockstep by the batch kernels below.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Lanes {
    x: [f64; LANES],
    xd: [f64; LANES],
    y: [f64; LANES],
    yd: [f64; LANES],
}

impl Lanes {
    fn splat(s: &PipState) -> Self {
        Self { x: [s.x; LANES], xd: [s.xd; LANES], y: [s.y; LANES], yd: [s.yd; LANES] }
    }
    /// self + h·d, lane by lane, as [`PipState::axpy`] does it.
    #[inline(always)]
    fn axpy(&self, h: f64, d: &Self) -> Self {
        let mut o = *self;
        for i in 0..LANES {
            o.x[i] = self.x[i] + h * d.x[i];
            o.xd[i] = self.xd[i] + h * d.xd[i];
            o.y[i] = self.y[i] + h * d.y[i];
            o.yd[i] = self.yd[i] + h * d.yd[i];
        }
        o
    }
    #[inline(always)]
    fn all_finite(&self) -> bool {
        let mut ok = true;
        for i in 0..LANES {
            ok &= self.x[i].is_finite()
                & self.xd[i].is_finite()
                & self.y[i].is_finite()
                & self.yd[i].is_finite();
        }
        ok
    }
}

/// Feet of the lanes, one array per coordinate.
#[derive(Debug, Clone, Copy)]
struct Feet {
    x: [f64; LANES],
    y: [f64; LANES],
    z: [f64; LANES],
}

/// [`derivative`] of every lane: the same operations in the same order, so
/// each lane is bit for bit the scalar result (given that
/// [`HeightSurface::eval_batch`] is lane by lane `eval`). On an infeasible
/// lane, the denominator of the first such lane.
#[inline(always)]
fn derivative_batch<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &Feet,
    s: &Lanes,
) -> Result<Lanes, f64> {
    let p = surface.eval_batch(&s.x, &s.y);
    let mut d = Lanes::default();
    let mut den = [0.0; LANES];
    let mut ok = true;
    for i in 0..LANES {
        let dx = s.x[i] - feet.x[i];
        let dy = s.y[i] - feet.y[i];
        den[i] = p.h[i] - feet.z[i] - p.hx[i] * dx - p.hy[i] * dy;
        // `!(den >= MIN)` also catches NaN, like `multiplier`.
        ok &= den[i] >= MIN_DENOMINATOR;
        let q = p.hxx[i] * s.xd[i] * s.xd[i]
            + 2.0 * p.hxy[i] * s.xd[i] * s.yd[i]
            + p.hyy[i] * s.yd[i] * s.yd[i];
        let lambda = (GRAVITY + q) / den[i];
        d.x[i] = s.xd[i];
        d.xd[i] = lambda * dx;
        d.y[i] = s.yd[i];
        d.yd[i] = lambda * dy;
    }
    if ok {
        Ok(d)
    } else {
        Err(den.into_iter().find(|v| !(*v >= MIN_DENOMINATOR)).unwrap_or(f64::NAN))
    }
}

/// [`rk4_step`] of every lane.
#[inline(always)]
fn rk4_step_batch<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &Feet,
    s: &Lanes,
    h: f64,
) -> Result<Lanes, f64> {
    let k1 = derivative_batch(surface, feet, s)?;
    let k2 = derivative_batch(surface, feet, &s.axpy(0.5 * h, &k1))?;
    let k3 = derivative_batch(surface, feet, &s.axpy(0.5 * h, &k2))?;
    let k4 = derivative_batch(surface, feet, &s.axpy(h, &k3))?;
    let mut d = Lanes::default();
    for i in 0..LANES {
        d.x[i] = (k1.x[i] + 2.0 * k2.x[i] + 2.0 * k3.x[i] + k4.x[i]) / 6.0;
        d.xd[i] = (k1.xd[i] + 2.0 * k2.xd[i] + 2.0 * k3.xd[i] + k4.xd[i]) / 6.0;
        d.y[i] = (k1.y[i] + 2.0 * k2.y[i] + 2.0 * k3.y[i] + k4.y[i]) / 6.0;
        d.yd[i] = (k1.yd[i] + 2.0 * k2.yd[i] + 2.0 * k3.yd[i] + k4.yd[i]) / 6.0;
    }
    Ok(s.axpy(h, &d))
}

/// [`integrate_observed`] of every lane, without an observer.
#[inline(always)]
fn integrate_batch<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &Feet,
    s0: &Lanes,
    t0: f64,
    duration: f64,
    dt: f64,
) -> Result<Lanes, PipError> {
    let n = step_count(duration, dt);
    if n == 0 {
        return Ok(*s0);
    }
    let h = duration / n as f64;
    let mut s = *s0;
    for k in 0..n {
        let t = t0 + k as f64 * h;
        s = rk4_step_batch(surface, feet, &s, h)
            .map_err(|denominator| PipError::Infeasible { time: t, denominator })?;
        if !s.all_finite() {
            return Err(PipError::NonFinite { time: t + h });
        }
    }
    Ok(s)
}

/// [`reversal_velocities_generic`] for [`LANES`] feet at once, from the same
/// switching state: the trajectories advance in lockstep, so their
/// independent dependency chains overlap and the surface is evaluated for all
/// lanes together ([`HeightSurface::eval_batch`], which vectorizes).
///
/// Lane `i` equals `reversal_velocities_generic(surface, &feet[i], ..)` bit
/// for bit. If any lane is infeasible the whole batch fails, with the error
/// of the first lane (in lane order) to fail in the earliest step; the
/// scalar calls made one after the other could report a different lane's
/// error, never a different outcome.
#[inline(always)]
pub fn reversal_velocities_batch_generic<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &[[f64; 3]; LANES],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[[f64; 2]; LANES], PipError> {
    let f = Feet { x: feet.map(|p| p[0]), y: feet.map(|p| p[1]), z: feet.map(|p| p[2]) };
    let [tx, ty] = t_reversal;
    let (first, second) = if tx <= ty { (tx, ty) } else { (ty, tx) };
    let a = integrate_batch(surface, &f, &Lanes::splat(switch), 0.0, first, dt)?;
    let b = integrate_batch(surface, &f, &a, first, second - first, dt)?;
    let mut out = [[0.0; 2]; LANES];
    for i in 0..LANES {
        out[i] = if tx <= ty { [a.xd[i], b.yd[i]] } else { [b.xd[i], a.yd[i]] };
    }
    Ok(out)
}

/// [`reversal_velocities_batch_generic`], compiled a second time for AVX2 and
/// chosen at run time when the CPU has it (the lane loops then use 4-wide
/// registers instead of SSE2's 2-wide ones). Rust never fuses a multiply
/// and an add on its own, so both versions perform the same IEEE operations
/// and return the same bits.
#[inline]
pub fn reversal_velocities_batch_dispatch<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &[[f64; 3]; LANES],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[[f64; 2]; LANES], PipError> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the only requirement of a `target_feature` function is that
        // the CPU supports the feature, checked just above.
        return unsafe { reversal_velocities_batch_avx2(surface, feet, switch, t_reversal, dt) };
    }
    reversal_velocities_batch_generic(surface, feet, switch, t_reversal, dt)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reversal_velocities_batch_avx2<S: HeightSurface + ?Sized>(
    surface: &S,
    feet: &[[f64; 3]; LANES],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[[f64; 2]; LANES], PipError> {
    reversal_velocities_batch_generic(surface, feet, switch, t_reversal, dt)
}

/// [`reversal_velocities_batch_dispatch`] monomorphized per surface through
/// [`HeightSurface::pip_reversal_velocities_batch`].
#[inline]
pub fn reversal_velocities_batch(
    surface: &dyn HeightSurface,
    feet: &[[f64; 3]; LANES],
    switch: &PipState,
    t_reversal: [f64; 2],
    dt: f64,
) -> Result<[[f64; 2]; LANES], PipError> {
    surface.pip_reversal_velocities_batch(feet, switch, t_reversal, dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{Flat, Plane};

    /// RK4 against the LIPM closed form (BRIEF §1) on flat ground.
    #[test]
    fn rk4_matches_lipm_closed_form() {
        let flat = Flat { z0: 0.85 };
        let foot = [0.1, -0.05, 0.02];
        let s0 = PipState::new(0.0, 0.4, 0.03, -0.2);
        let w = (GRAVITY / (0.85 - 0.02)).sqrt();
        let t: f64 = 0.45;
        let s = integrate(&flat, &foot, &s0, t, 1e-3).unwrap();
        let x = foot[0] + (s0.x - foot[0]) * (w * t).cosh() + s0.xd / w * (w * t).sinh();
        let xd = w * (s0.x - foot[0]) * (w * t).sinh() + s0.xd * (w * t).cosh();
        let y = foot[1] + (s0.y - foot[1]) * (w * t).cosh() + s0.yd / w * (w * t).sinh();
        let yd = w * (s0.y - foot[1]) * (w * t).sinh() + s0.yd * (w * t).cosh();
        assert!((s.x - x).abs() < 1e-11, "{} vs {x}", s.x);
        assert!((s.xd - xd).abs() < 1e-10);
        assert!((s.y - y).abs() < 1e-11);
        assert!((s.yd - yd).abs() < 1e-10);
    }

    /// On a plane λ is constant: g / (h(p) − pz), the LIPM with a shifted height.
    #[test]
    fn plane_is_lipm_with_height_above_foot() {
        let plane = Plane { z0: 0.8, slope_x: 0.1, slope_y: -0.05 };
        let foot = [0.2, 0.1, 0.0];
        let s = PipState::new(0.0, 0.3, 0.0, 0.1);
        let lambda = multiplier(&plane, &foot, &s).unwrap();
        let expected = GRAVITY / (0.8 + 0.1 * 0.2 - 0.05 * 0.1);
        assert!((lambda - expected).abs() < 1e-12);
    }

    #[test]
    fn non_positive_denominator_is_typed_error() {
        let flat = Flat { z0: 0.0 };
        let err = integrate(&flat, &[0.0, 0.0, 0.1], &PipState::default(), 0.1, 1e-3).unwrap_err();
        assert!(matches!(err, PipError::Infeasible { denominator, .. } if denominator < 0.0));
    }

    #[test]
    fn reversal_velocities_hit_both_times() {
        let flat = Flat { z0: 0.85 };
        let foot = [0.3, 0.1, 0.0];
        let s = PipState::new(0.0, 0.5, 0.0, 0.2);
        let v = reversal_velocities(&flat, &foot, &s, [0.25, 0.12], 1e-3).unwrap();
        let w = (GRAVITY / 0.85).sqrt();
        let vx = w * (0.0 - 0.3) * (w * 0.25).sinh() + 0.5 * (w * 0.25).cosh();
        let vy = w * (0.0 - 0.1) * (w * 0.12).sinh() + 0.2 * (w * 0.12).cosh();
        assert!((v[0] - vx).abs() < 1e-10 && (v[1] - vy).abs() < 1e-10);
    }
}
