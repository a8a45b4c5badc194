//! `waves`: h = z0 + A·sin(kx·x + φx)·sin(ky·y + φy). Strongly couples the x
//! and y motions through λ, which is what breaks two separate 1-D searches
//! (BRIEF §1, paper §V).

use serde::{Deserialize, Serialize};

use super::{HeightSurface, SurfacePlugin, SurfacePoint};
use crate::params::{ParamKind, ParamSpec, PluginParams};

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

impl HeightSurface for Waves {
    #[inline]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let (sa, ca) = (self.kx * x + self.phase_x).sin_cos();
        let (sb, cb) = (self.ky * y + self.phase_y).sin_cos();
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
}
