//! `waves`: h = z0 + A·sin(kx·x + φx)·sin(ky·y + φy). Strongly couples the x
//! and y motions through λ, which is what breaks two separate 1-D searches
//! (BRIEF §1, paper §V).

use serde::{Deserialize, Serialize};

use super::{HeightSurface, LANES, SurfaceBatch, SurfacePlugin, SurfacePoint};
use crate::params::{ParamKind, ParamSpec, PluginParams};
use crate::trig;

/// h(x, y) = z0 + amplitude·sin(kx·x + phase_x)·sin(ky·y + phase_y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Waves {
    pub z0: f64,
    pub amplitude: f64,
    pub kx: f64,
    pub ky: f64,
    pub phase_x: f64,
    pub phase_y: f64,
}

impl Default for Waves {
    fn default() -> Self {
        Self { z0: 0.85, amplitude: 0.03, kx: 3.0, ky: 3.0, phase_x: 0.0, phase_y: 1.0 }
    }
}

impl PluginParams for Waves {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("z0", ParamKind::Number, "mean height (m)").range(-100.0, 100.0),
        ParamSpec::new("amplitude", ParamKind::Number, "A (m)").range(-10.0, 10.0),
        ParamSpec::new("kx", ParamKind::Number, "wave number along x (rad/m)")
            .range(-1000.0, 1000.0),
        ParamSpec::new("ky", ParamKind::Number, "wave number along y (rad/m)")
            .range(-1000.0, 1000.0),
        ParamSpec::new("phase_x", ParamKind::Number, "phase along x (rad)").range(-1000.0, 1000.0),
        ParamSpec::new("phase_y", ParamKind::Number, "phase along y (rad)").range(-1000.0, 1000.0),
    ];
}

impl SurfacePlugin for Waves {
    const NAME: &'static str = "waves";
    const SUMMARY: &'static str =
        "z0 + amplitude sin(kx x + phase_x) sin(ky y + phase_y), coupled in x and y";
}

impl Waves {
    /// h and its derivatives from the two (sin, cos) pairs; shared by the
    /// scalar and the batch evaluation so that they agree bit for bit.
    #[inline(always)]
    fn point(&self, (sa, ca): (f64, f64), (sb, cb): (f64, f64)) -> SurfacePoint {
        let a = self.amplitude;
        SurfacePoint {
            h: self.z0 + a * sa * sb,
            hx: a * self.kx * ca * sb,
            hy: a * self.ky * sa * cb,
            hxx: -a * self.kx * self.kx * sa * sb,
            hxy: a * self.kx * self.ky * ca * cb,
            hyy: -a * self.ky * self.ky * sa * sb,
        }
    }
}

impl HeightSurface for Waves {
    #[inline(always)]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        // Both pairs in one two-lane sin_cos (lane by lane `trig::sin_cos`).
        let (s, c) = trig::sin_cos_batch(&[self.kx * x + self.phase_x, self.ky * y + self.phase_y]);
        self.point((s[0], c[0]), (s[1], c[1]))
    }
    #[inline(always)]
    fn eval_batch(&self, x: &[f64; LANES], y: &[f64; LANES]) -> SurfaceBatch {
        // One 2·LANES-wide sin_cos for both arguments.
        let mut u = [0.0; 2 * LANES];
        for i in 0..LANES {
            u[i] = self.kx * x[i] + self.phase_x;
            u[LANES + i] = self.ky * y[i] + self.phase_y;
        }
        let (s, c) = trig::sin_cos_batch(&u);
        let mut b = SurfaceBatch::default();
        for i in 0..LANES {
            b.set(i, self.point((s[i], c[i]), (s[LANES + i], c[LANES + i])));
        }
        b
    }
    fn flat_height(&self) -> Option<f64> {
        (self.amplitude == 0.0).then_some(self.z0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::testing::check_derivatives;

    #[test]
    fn derivatives_match_finite_differences() {
        let w = Waves { kx: 4.0, ky: -2.5, phase_x: 0.3, ..Waves::default() };
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.7), (1.9, 2.2), (-3.0, 0.1)] {
            check_derivatives(&w, x, y, 1e-6);
        }
    }

    /// The batch evaluation is the scalar one, lane by lane, bit for bit.
    #[test]
    fn batch_equals_scalar_bitwise() {
        let w = Waves { kx: 4.0, ky: -2.5, phase_x: 0.3, ..Waves::default() };
        let pts = [(0.0, 0.0), (0.3, -0.7), (1.9, 2.2), (-3.0, 0.1), (1e7, 2.0)];
        let xs: [f64; LANES] = std::array::from_fn(|i| pts[i % pts.len()].0 + i as f64);
        let ys: [f64; LANES] = std::array::from_fn(|i| pts[i % pts.len()].1);
        let b = w.eval_batch(&xs, &ys);
        for i in 0..LANES {
            assert_eq!(b.get(i), w.eval(xs[i], ys[i]));
        }
    }

    /// The vectorizable sin/cos changes h by at most a few ulp against libm.
    #[test]
    fn close_to_libm_evaluation() {
        let w = Waves::default();
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.7), (1.9, 2.2), (-3.0, 0.1)] {
            let p = w.eval(x, y);
            let (sa, sb) = ((w.kx * x + w.phase_x).sin(), (w.ky * y + w.phase_y).sin());
            assert!((p.h - (w.z0 + w.amplitude * sa * sb)).abs() <= 1e-15, "{x} {y}");
        }
    }
}
