//! Height surfaces z = h(x, y) (BRIEF §1 "Height surfaces the paper needs").
//!
//! The same trait serves the CoM surface the controller tracks and the
//! terrain that gives a footstep its height. Each surface returns h, ∇h and
//! the Hessian together in one call, because the PIP needs all of them at
//! every integration stage; all are analytic.

use serde_json::Value;

use crate::error::PluginError;
use crate::params::{PluginParams, parse_params, schema_for};
use crate::pip::{self, PipError, PipState};
use crate::registry::{PluginEntry, Registry};

mod fitted;
mod flat;
mod grid;
mod plane;
mod platform;
mod waves;

pub use fitted::{FitInfo, Fitted, MAX_UNKNOWNS, parse_samples};
pub use flat::Flat;
pub use grid::Grid;
pub use plane::Plane;
pub use platform::Platform;
pub use waves::Waves;

/// h and its first and second partial derivatives at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfacePoint {
    pub h: f64,
    pub hx: f64,
    pub hy: f64,
    pub hxx: f64,
    pub hxy: f64,
    pub hyy: f64,
}

/// Points evaluated together by [`HeightSurface::eval_batch`] (and
/// trajectories integrated together by the batch PIP kernels). Eight: the
/// Newton start needs five (F and the four central differences); measured
/// on the 2-core AVX2 VM, 8 lanes (two AVX2 registers) beat 6 and 4.
pub const LANES: usize = 8;

/// [`SurfacePoint`]s at [`LANES`] points, one array per quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfaceBatch {
    pub h: [f64; LANES],
    pub hx: [f64; LANES],
    pub hy: [f64; LANES],
    pub hxx: [f64; LANES],
    pub hxy: [f64; LANES],
    pub hyy: [f64; LANES],
}

impl SurfaceBatch {
    /// Store `p` as lane `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, p: SurfacePoint) {
        self.h[i] = p.h;
        self.hx[i] = p.hx;
        self.hy[i] = p.hy;
        self.hxx[i] = p.hxx;
        self.hxy[i] = p.hxy;
        self.hyy[i] = p.hyy;
    }
    /// Lane `i`.
    #[inline(always)]
    pub fn get(&self, i: usize) -> SurfacePoint {
        SurfacePoint {
            h: self.h[i],
            hx: self.hx[i],
            hy: self.hy[i],
            hxx: self.hxx[i],
            hxy: self.hxy[i],
            hyy: self.hyy[i],
        }
    }
}

/// A height surface: immutable after construction, shareable across threads.
pub trait HeightSurface: Send + Sync + std::fmt::Debug {
    /// h, ∇h and the Hessian at (x, y).
    fn eval(&self, x: f64, y: f64) -> SurfacePoint;

    /// [`HeightSurface::eval`] at [`LANES`] points. Lane `i` must be exactly
    /// (bit for bit) `eval(x[i], y[i])`: the batch PIP kernels rely on it to
    /// reproduce the scalar trajectories. The default calls `eval` per lane;
    /// surfaces override it with a form that vectorizes (and mark it
    /// `#[inline(always)]`, so that it is compiled into the AVX2 copy of the
    /// batch kernel, see [`crate::pip::reversal_velocities_batch_dispatch`]).
    ///
    /// The default also skips lanes that repeat lane 0's point bit for bit
    /// (the padding of a batch with fewer trajectories than lanes), which
    /// matters for surfaces as costly as `grid`.
    #[inline(always)]
    fn eval_batch(&self, x: &[f64; LANES], y: &[f64; LANES]) -> SurfaceBatch {
        let mut b = SurfaceBatch::default();
        let first = self.eval(x[0], y[0]);
        b.set(0, first);
        let (x0, y0) = (x[0].to_bits(), y[0].to_bits());
        for i in 1..LANES {
            let repeat = x[i].to_bits() == x0 && y[i].to_bits() == y0;
            b.set(i, if repeat { first } else { self.eval(x[i], y[i]) });
        }
        b
    }

    /// h(x, y).
    fn height(&self, x: f64, y: f64) -> f64 {
        self.eval(x, y).h
    }

    /// ∇h = [hx, hy].
    fn gradient(&self, x: f64, y: f64) -> [f64; 2] {
        let p = self.eval(x, y);
        [p.hx, p.hy]
    }

    /// [[hxx, hxy], [hxy, hyy]].
    fn hessian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let p = self.eval(x, y);
        [[p.hxx, p.hxy], [p.hxy, p.hyy]]
    }

    /// `Some(z0)` when the surface is the constant z0 everywhere; the `lipm`
    /// planner's closed form exists only then.
    fn flat_height(&self) -> Option<f64> {
        None
    }

    /// PIP integration (see [`crate::pip::integrate`]). The default body is
    /// compiled once per implementing type, so `eval` is a static, inlinable
    /// call inside the RK4 loop even when the surface is held as `dyn`.
    /// Implementations do not override it.
    fn pip_integrate(
        &self,
        foot: &[f64; 3],
        s0: &PipState,
        duration: f64,
        dt: f64,
    ) -> Result<PipState, PipError> {
        pip::integrate_observed(self, foot, s0, 0.0, duration, dt, |_, _| {})
    }

    /// The reversal residual (see [`crate::pip::reversal_velocities`]),
    /// monomorphized like [`HeightSurface::pip_integrate`].
    fn pip_reversal_velocities(
        &self,
        foot: &[f64; 3],
        switch: &PipState,
        t_reversal: [f64; 2],
        dt: f64,
    ) -> Result<[f64; 2], PipError> {
        pip::reversal_velocities_generic(self, foot, switch, t_reversal, dt)
    }

    /// The reversal residual for [`LANES`] feet at once (see
    /// [`crate::pip::reversal_velocities_batch`]), monomorphized like
    /// [`HeightSurface::pip_integrate`].
    fn pip_reversal_velocities_batch(
        &self,
        feet: &[[f64; 3]; LANES],
        switch: &PipState,
        t_reversal: [f64; 2],
        dt: f64,
    ) -> Result<[[f64; 2]; LANES], PipError> {
        pip::reversal_velocities_batch_dispatch(self, feet, switch, t_reversal, dt)
    }
}

/// Smart pointers to a surface are surfaces: every method forwards, so the
/// fast paths (batch kernels, closed forms) of the pointee are kept.
macro_rules! forward_height_surface {
    ($($ptr:ident)::+) => {
        impl<T: HeightSurface + ?Sized> HeightSurface for $($ptr)::+<T> {
            fn eval(&self, x: f64, y: f64) -> SurfacePoint {
                (**self).eval(x, y)
            }
            fn flat_height(&self) -> Option<f64> {
                (**self).flat_height()
            }
            fn pip_integrate(
                &self,
                foot: &[f64; 3],
                s0: &PipState,
                duration: f64,
                dt: f64,
            ) -> Result<PipState, PipError> {
                (**self).pip_integrate(foot, s0, duration, dt)
            }
            fn pip_reversal_velocities(
                &self,
                foot: &[f64; 3],
                switch: &PipState,
                t_reversal: [f64; 2],
                dt: f64,
            ) -> Result<[f64; 2], PipError> {
                (**self).pip_reversal_velocities(foot, switch, t_reversal, dt)
            }
            fn pip_reversal_velocities_batch(
                &self,
                feet: &[[f64; 3]; LANES],
                switch: &PipState,
                t_reversal: [f64; 2],
                dt: f64,
            ) -> Result<[[f64; 2]; LANES], PipError> {
                (**self).pip_reversal_velocities_batch(feet, switch, t_reversal, dt)
            }
            fn eval_batch(&self, x: &[f64; LANES], y: &[f64; LANES]) -> SurfaceBatch {
                (**self).eval_batch(x, y)
            }
        }
    };
}

forward_height_surface!(Box);
forward_height_surface!(std::sync::Arc);

/// A surface whose parameter struct is its own configuration.
pub(crate) trait SurfacePlugin: PluginParams + HeightSurface + 'static {
    const NAME: &'static str;
    const SUMMARY: &'static str;
    /// Derived state computed once at build time (normalizations, slopes).
    fn prepare(self) -> Result<Self, PluginError> {
        Ok(self)
    }
}

pub(crate) const fn entry<S: SurfacePlugin>() -> PluginEntry<dyn HeightSurface> {
    PluginEntry {
        name: S::NAME,
        summary: S::SUMMARY,
        schema: || schema_for::<S>(S::NAME, S::SUMMARY),
        build: |v: &Value| {
            let s: S = parse_params(S::NAME, v)?;
            Ok(Box::new(s.prepare()?) as Box<dyn HeightSurface>)
        },
    }
}

static ENTRIES: [PluginEntry<dyn HeightSurface>; 6] = [
    entry::<Flat>(),
    entry::<Plane>(),
    entry::<Platform>(),
    entry::<Waves>(),
    entry::<Grid>(),
    entry::<Fitted>(),
];

/// Every height surface, by name.
pub static SURFACES: Registry<dyn HeightSurface> = Registry::new("surface", &ENTRIES);

#[cfg(test)]
pub(crate) mod testing {
    use super::HeightSurface;

    /// Check ∇h and the Hessian against central differences of h and ∇h.
    pub fn check_derivatives(s: &dyn HeightSurface, x: f64, y: f64, tol: f64) {
        let e = 1e-5;
        let p = s.eval(x, y);
        let fx = (s.height(x + e, y) - s.height(x - e, y)) / (2.0 * e);
        let fy = (s.height(x, y + e) - s.height(x, y - e)) / (2.0 * e);
        let gxp = s.gradient(x + e, y);
        let gxm = s.gradient(x - e, y);
        let gyp = s.gradient(x, y + e);
        let gym = s.gradient(x, y - e);
        let fxx = (gxp[0] - gxm[0]) / (2.0 * e);
        let fxy = (gyp[0] - gym[0]) / (2.0 * e);
        let fyx = (gxp[1] - gxm[1]) / (2.0 * e);
        let fyy = (gyp[1] - gym[1]) / (2.0 * e);
        let ok = |a: f64, b: f64| (a - b).abs() <= tol * (1.0 + b.abs());
        assert!(ok(p.hx, fx), "{s:?} hx at ({x},{y}): {} vs fd {fx}", p.hx);
        assert!(ok(p.hy, fy), "{s:?} hy at ({x},{y}): {} vs fd {fy}", p.hy);
        assert!(ok(p.hxx, fxx), "{s:?} hxx at ({x},{y}): {} vs fd {fxx}", p.hxx);
        assert!(ok(p.hxy, fxy), "{s:?} hxy at ({x},{y}): {} vs fd {fxy}", p.hxy);
        assert!(ok(p.hxy, fyx), "{s:?} hyx at ({x},{y}): {} vs fd {fyx}", p.hxy);
        assert!(ok(p.hyy, fyy), "{s:?} hyy at ({x},{y}): {} vs fd {fyy}", p.hyy);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::PluginSpec;
    use serde_json::json;

    #[test]
    fn registry_builds_every_surface_with_defaults() {
        for name in SURFACES.names() {
            let s = SURFACES.build(&PluginSpec::new(name)).unwrap();
            testing::check_derivatives(s.as_ref(), 0.37, -0.21, 1e-6);
        }
    }

    #[test]
    fn unknown_kind_and_field_are_named() {
        let e = SURFACES.build(&PluginSpec::new("cliff")).unwrap_err().to_string();
        assert!(e.contains("cliff") && e.contains("waves"), "{e}");
        let e = SURFACES
            .build(&PluginSpec::with_params("waves", json!({"amplitud": 0.1})))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`amplitud`") && e.contains("amplitude"), "{e}");
        let e = SURFACES
            .build(&PluginSpec::with_params("waves", json!({"kx": "two"})))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`kx`") && e.contains("number"), "{e}");
        let e = SURFACES
            .build(&PluginSpec::with_params("platform", json!({"ramp": -0.1})))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`ramp`") && e.contains("outside"), "{e}");
    }

    #[test]
    fn toml_parameters_build_the_same_surface() {
        let t: toml::Value = toml::from_str("z0 = 0.8\namplitude = 0.02\nkx = 3.0").unwrap();
        let v = serde_json::to_value(t).unwrap();
        let s = SURFACES.build(&PluginSpec::with_params("waves", v)).unwrap();
        let j = SURFACES
            .build(&PluginSpec::with_params(
                "waves",
                json!({"z0": 0.8, "amplitude": 0.02, "kx": 3.0}),
            ))
            .unwrap();
        assert_eq!(s.eval(0.3, 0.4), j.eval(0.3, 0.4));
    }

    #[test]
    fn schema_lists_every_parameter_with_default() {
        for d in SURFACES.describe() {
            let props = d.params["properties"].as_object().unwrap();
            assert!(!props.is_empty(), "{}", d.name);
            for (k, p) in props {
                assert!(p.get("default").is_some(), "{}.{k} has no default", d.name);
            }
            assert_eq!(d.params["additionalProperties"], json!(false));
        }
    }
}
