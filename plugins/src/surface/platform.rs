//! `platform`: the paper's height surface (§V.A): three constant pieces joined
//! by two sinusoidal C¹ blends, along a configurable direction.
//!
//! With s = d·(x, y) and d the normalized `direction`:
//! z0 before `start`; z0 + rise·(1 − cos(π(s − start)/ramp))/2 over the
//! up-ramp; z0 + rise for `top` metres; the mirror blend down over the next
//! `ramp`; z0 after. h and ∇h are continuous; the Hessian jumps at the four
//! piece boundaries (C¹, as in the paper).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::{HeightSurface, SurfacePlugin, SurfacePoint};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};

/// The paper's raised platform surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Platform {
    pub z0: f64,
    pub rise: f64,
    pub direction: [f64; 2],
    pub start: f64,
    pub ramp: f64,
    pub top: f64,
    /// `direction` normalized at build time.
    #[serde(skip)]
    unit: [f64; 2],
}

impl Default for Platform {
    fn default() -> Self {
        Self {
            z0: 0.85,
            rise: 0.07,
            direction: [1.0, 0.0],
            start: 0.5,
            ramp: 0.3,
            top: 0.6,
            unit: [1.0, 0.0],
        }
    }
}

impl PluginParams for Platform {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("z0", ParamKind::Number, "height away from the platform (m)")
            .range(-100.0, 100.0),
        ParamSpec::new("rise", ParamKind::Number, "height of the middle piece above z0 (m)")
            .range(-10.0, 10.0),
        ParamSpec::new(
            "direction",
            ParamKind::Pair,
            "direction of travel [dx, dy], normalized on build",
        )
        .range(-1e6, 1e6),
        ParamSpec::new("start", ParamKind::Number, "s where the up-ramp begins (m)")
            .range(-1e6, 1e6),
        ParamSpec::new("ramp", ParamKind::Number, "length of each sinusoidal blend (m)")
            .positive_range(0.0, 1e6),
        ParamSpec::new("top", ParamKind::Number, "length of the raised piece (m)").range(0.0, 1e6),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        let n = self.direction[0].hypot(self.direction[1]);
        if n.is_nan() || n <= 1e-12 {
            return Err(PluginError::invalid(plugin, "direction", "must not be the zero vector"));
        }
        Ok(())
    }
}

impl SurfacePlugin for Platform {
    const NAME: &'static str = "platform";
    const SUMMARY: &'static str = "the paper's platform: z0, a sinusoidal C1 ramp up by rise, a flat top, a ramp down, along direction";
    fn prepare(mut self) -> Result<Self, PluginError> {
        let n = self.direction[0].hypot(self.direction[1]);
        self.unit = [self.direction[0] / n, self.direction[1] / n];
        Ok(self)
    }
}

impl Platform {
    /// A platform with its direction normalized (the registry does this on build).
    pub fn new(
        z0: f64,
        rise: f64,
        direction: [f64; 2],
        start: f64,
        ramp: f64,
        top: f64,
    ) -> Result<Self, PluginError> {
        let p = Self { z0, rise, direction, start, ramp, top, unit: [1.0, 0.0] };
        p.check("platform")?;
        p.prepare()
    }

    /// The profile f(s) and its first two derivatives.
    #[inline]
    fn profile(&self, s: f64) -> (f64, f64, f64) {
        let k = PI / self.ramp;
        let up_end = self.start + self.ramp;
        let down_start = up_end + self.top;
        let down_end = down_start + self.ramp;
        let r = self.rise;
        if s <= self.start || s >= down_end {
            (0.0, 0.0, 0.0)
        } else if s < up_end {
            let (sn, cs) = (k * (s - self.start)).sin_cos();
            (r * (1.0 - cs) / 2.0, r * k * sn / 2.0, r * k * k * cs / 2.0)
        } else if s <= down_start {
            (r, 0.0, 0.0)
        } else {
            let (sn, cs) = (k * (s - down_start)).sin_cos();
            (r * (1.0 + cs) / 2.0, -r * k * sn / 2.0, -r * k * k * cs / 2.0)
        }
    }
}

impl HeightSurface for Platform {
    #[inline]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let [dx, dy] = self.unit;
        let (f, f1, f2) = self.profile(dx * x + dy * y);
        SurfacePoint {
            h: self.z0 + f,
            hx: f1 * dx,
            hy: f1 * dy,
            hxx: f2 * dx * dx,
            hxy: f2 * dx * dy,
            hyy: f2 * dy * dy,
        }
    }
    fn flat_height(&self) -> Option<f64> {
        (self.rise == 0.0).then_some(self.z0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::testing::check_derivatives;

    fn diagonal() -> Platform {
        Platform::new(0.85, 0.07, [1.0, 1.0], 0.4, 0.25, 0.5).unwrap()
    }

    #[test]
    fn derivatives_match_finite_differences_inside_pieces() {
        let p = diagonal();
        // s = (x + y)/√2; sample every piece away from the boundaries.
        for s in [0.1, 0.5, 0.6, 0.9, 1.2, 1.3, 1.6] {
            let x = s / 2f64.sqrt() + 0.05;
            let y = s / 2f64.sqrt() - 0.05;
            check_derivatives(&p, x, y, 1e-6);
        }
    }

    /// h and ∇h are continuous at each boundary (C¹), and the levels are right.
    #[test]
    fn c1_at_piece_boundaries() {
        let p = Platform::new(0.85, 0.07, [1.0, 0.0], 0.4, 0.25, 0.5).unwrap();
        let e = 1e-9;
        for b in [0.4, 0.65, 1.15, 1.4] {
            let (l, r) = (p.eval(b - e, 0.0), p.eval(b + e, 0.0));
            assert!((l.h - r.h).abs() < 1e-9, "h jumps at {b}");
            assert!((l.hx - r.hx).abs() < 1e-7, "hx jumps at {b}: {} {}", l.hx, r.hx);
        }
        assert!((p.height(0.0, 3.0) - 0.85).abs() < 1e-15);
        assert!((p.height(0.9, -2.0) - 0.92).abs() < 1e-15);
        assert!((p.height(0.525, 0.0) - 0.885).abs() < 1e-12);
        assert!((p.height(5.0, 0.0) - 0.85).abs() < 1e-15);
    }

    #[test]
    fn zero_direction_is_rejected() {
        let e = Platform::new(0.85, 0.07, [0.0, 0.0], 0.0, 0.2, 0.2).unwrap_err();
        assert!(e.to_string().contains("`direction`"));
    }
}
