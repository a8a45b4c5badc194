//! `plane`: h = z0 + slope_x·x + slope_y·y. Q = 0 and, for a fixed foot, the
//! PIP is linear (paper §III).

use serde::{Deserialize, Serialize};

use super::{HeightSurface, LANES, SurfaceBatch, SurfacePlugin, SurfacePoint};
use crate::params::{ParamKind, ParamSpec, PluginParams};

/// h(x, y) = z0 + slope_x·x + slope_y·y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Plane {
    pub z0: f64,
    pub slope_x: f64,
    pub slope_y: f64,
}

impl Default for Plane {
    fn default() -> Self {
        Self { z0: 0.85, slope_x: 0.0, slope_y: 0.0 }
    }
}

impl PluginParams for Plane {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("z0", ParamKind::Number, "height at the origin (m)").range(-100.0, 100.0),
        ParamSpec::new("slope_x", ParamKind::Number, "dh/dx").range(-10.0, 10.0),
        ParamSpec::new("slope_y", ParamKind::Number, "dh/dy").range(-10.0, 10.0),
    ];
}

impl SurfacePlugin for Plane {
    const NAME: &'static str = "plane";
    const SUMMARY: &'static str = "inclined plane z0 + slope_x x + slope_y y";
}

impl HeightSurface for Plane {
    #[inline]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        SurfacePoint {
            h: self.z0 + self.slope_x * x + self.slope_y * y,
            hx: self.slope_x,
            hy: self.slope_y,
            ..SurfacePoint::default()
        }
    }
    /// Lane by lane `eval`, in a loop that vectorizes.
    #[inline(always)]
    fn eval_batch(&self, x: &[f64; LANES], y: &[f64; LANES]) -> SurfaceBatch {
        let mut b = SurfaceBatch::default();
        for i in 0..LANES {
            b.set(i, self.eval(x[i], y[i]));
        }
        b
    }
    fn flat_height(&self) -> Option<f64> {
        (self.slope_x == 0.0 && self.slope_y == 0.0).then_some(self.z0)
    }
}
