//! `flat`: h = z0. With it the PIP is the LIPM (BRIEF §1).

use serde::{Deserialize, Serialize};

use super::{HeightSurface, LANES, SurfaceBatch, SurfacePlugin, SurfacePoint};
use crate::params::{ParamKind, ParamSpec, PluginParams};

/// h(x, y) = z0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Flat {
    pub z0: f64,
}

impl Default for Flat {
    fn default() -> Self {
        Self { z0: 0.85 }
    }
}

impl PluginParams for Flat {
    const SPECS: &'static [ParamSpec] =
        &[ParamSpec::new("z0", ParamKind::Number, "height (m)").range(-100.0, 100.0)];
}

impl SurfacePlugin for Flat {
    const NAME: &'static str = "flat";
    const SUMMARY: &'static str = "constant height z0";
}

impl HeightSurface for Flat {
    #[inline]
    fn eval(&self, _x: f64, _y: f64) -> SurfacePoint {
        SurfacePoint { h: self.z0, ..SurfacePoint::default() }
    }
    #[inline(always)]
    fn eval_batch(&self, _x: &[f64; LANES], _y: &[f64; LANES]) -> SurfaceBatch {
        SurfaceBatch { h: [self.z0; LANES], ..SurfaceBatch::default() }
    }
    fn flat_height(&self) -> Option<f64> {
        Some(self.z0)
    }
}
