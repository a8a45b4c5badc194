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

use super::{HeightSurface, LANES, SurfaceBatch, SurfacePlugin, SurfacePoint};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};
use crate::trig;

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
    /// Derived at build time, so that an evaluation does no division.
    #[serde(skip)]
    knots: Knots,
}

/// π/ramp and the piece boundaries along s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Knots {
    k: f64,
    up_end: f64,
    down_start: f64,
    down_end: f64,
}

impl Knots {
    fn of(p: &Platform) -> Self {
        let up_end = p.start + p.ramp;
        let down_start = up_end + p.top;
        Self { k: PI / p.ramp, up_end, down_start, down_end: down_start + p.ramp }
    }
}

impl Default for Platform {
    fn default() -> Self {
        let mut p = Self {
            z0: 0.85,
            rise: 0.07,
            direction: [1.0, 0.0],
            start: 0.5,
            ramp: 0.3,
            top: 0.6,
            unit: [1.0, 0.0],
            knots: Knots::default(),
        };
        p.knots = Knots::of(&p);
        p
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
        self.knots = Knots::of(&self);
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
        let p = Self {
            z0,
            rise,
            direction,
            start,
            ramp,
            top,
            unit: [1.0, 0.0],
            knots: Knots::default(),
        };
        p.check("platform")?;
        p.prepare()
    }

    /// The profile f(s) and its first two derivatives.
    #[inline(always)]
    fn profile(&self, s: f64) -> (f64, f64, f64) {
        let Knots { k, up_end, down_start, down_end } = self.knots;
        let r = self.rise;
        if s <= self.start || s >= down_end {
            (0.0, 0.0, 0.0)
        } else if s < up_end {
            let (sn, cs) = trig::sin_cos(k * (s - self.start));
            (r * (1.0 - cs) / 2.0, r * k * sn / 2.0, r * k * k * cs / 2.0)
        } else if s <= down_start {
            (r, 0.0, 0.0)
        } else {
            let (sn, cs) = trig::sin_cos(k * (s - down_start));
            (r * (1.0 + cs) / 2.0, -r * k * sn / 2.0, -r * k * k * cs / 2.0)
        }
    }

    #[inline(always)]
    fn point(&self, (f, f1, f2): (f64, f64, f64)) -> SurfacePoint {
        let [dx, dy] = self.unit;
        SurfacePoint {
            h: self.z0 + f,
            hx: f1 * dx,
            hy: f1 * dy,
            hxx: f2 * dx * dx,
            hxy: f2 * dx * dy,
            hyy: f2 * dy * dy,
        }
    }
}

impl HeightSurface for Platform {
    #[inline(always)]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let [dx, dy] = self.unit;
        self.point(self.profile(dx * x + dy * y))
    }

    /// [`Platform::profile`] without branches: every lane takes one
    /// (sin, cos) of its ramp argument (0 off the ramps), then selects its
    /// piece. Lane by lane the same operations as `eval`.
    #[inline(always)]
    fn eval_batch(&self, x: &[f64; LANES], y: &[f64; LANES]) -> SurfaceBatch {
        let [dx, dy] = self.unit;
        let Knots { k, up_end, down_start, down_end } = self.knots;
        let (r, start) = (self.rise, self.start);
        // Non-short-circuiting `&`/`|` and selects only, so that the lane
        // loops vectorize.
        let mut s = [0.0; LANES];
        let mut u = [0.0; LANES];
        for i in 0..LANES {
            s[i] = dx * x[i] + dy * y[i];
            let outside = (s[i] <= start) | (s[i] >= down_end);
            let on_top = (s[i] >= up_end) & (s[i] <= down_start);
            let ramp = if s[i] < up_end { k * (s[i] - start) } else { k * (s[i] - down_start) };
            u[i] = if outside | on_top { 0.0 } else { ramp };
        }
        let (sn, cs) = trig::sin_cos_batch(&u);
        let mut b = SurfaceBatch::default();
        for i in 0..LANES {
            let outside = (s[i] <= start) | (s[i] >= down_end);
            let rising = s[i] < up_end;
            let on_top = s[i] <= down_start;
            let (uf, uf1, uf2) =
                (r * (1.0 - cs[i]) / 2.0, r * k * sn[i] / 2.0, r * k * k * cs[i] / 2.0);
            let (df, df1, df2) =
                (r * (1.0 + cs[i]) / 2.0, -r * k * sn[i] / 2.0, -r * k * k * cs[i] / 2.0);
            let pick = |up: f64, top: f64, down: f64| {
                let v = if rising {
                    up
                } else if on_top {
                    top
                } else {
                    down
                };
                if outside { 0.0 } else { v }
            };
            let (f, f1, f2) = (pick(uf, r, df), pick(uf1, 0.0, df1), pick(uf2, 0.0, df2));
            b.h[i] = self.z0 + f;
            b.hx[i] = f1 * dx;
            b.hy[i] = f1 * dy;
            b.hxx[i] = f2 * dx * dx;
            b.hxy[i] = f2 * dx * dy;
            b.hyy[i] = f2 * dy * dy;
        }
        b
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

    /// The batch evaluation is the scalar one, lane by lane, bit for bit, in
    /// every piece, at the boundaries and for a NaN coordinate.
    #[test]
    fn batch_equals_scalar_bitwise() {
        let p = diagonal();
        let r2 = 2f64.sqrt();
        let mut pts: Vec<(f64, f64)> = [0.1, 0.4, 0.5, 0.65, 0.9, 1.15, 1.3, 1.4, 1.6, 1e7]
            .iter()
            .map(|s| (s / r2 + 0.05, s / r2 - 0.05))
            .collect();
        pts.extend([(0.4 / r2, 0.4 / r2), (1.4 / r2, 1.4 / r2), (f64::NAN, 0.0), (-3.0, 1.0)]);
        let same = |a: SurfacePoint, b: SurfacePoint| {
            let bits = |p: SurfacePoint| [p.h, p.hx, p.hy, p.hxx, p.hxy, p.hyy].map(f64::to_bits);
            bits(a) == bits(b)
        };
        for w in pts.windows(LANES) {
            let xs: [f64; LANES] = std::array::from_fn(|i| w[i].0);
            let ys: [f64; LANES] = std::array::from_fn(|i| w[i].1);
            let b = p.eval_batch(&xs, &ys);
            for i in 0..LANES {
                assert!(same(b.get(i), p.eval(xs[i], ys[i])), "lane {i} at {:?}", (xs[i], ys[i]));
            }
        }
    }

    /// Against the direct formula with libm's cos (issue 3 table), on the ramps.
    #[test]
    fn close_to_libm_formula() {
        let p = Platform::new(0.85, 0.07, [1.0, 0.0], 0.4, 0.25, 0.5).unwrap();
        for i in 0..=100 {
            let s = 0.4 + 0.25 * i as f64 / 100.0;
            let direct = 0.85 + 0.07 * (1.0 - (PI * (s - 0.4) / 0.25).cos()) / 2.0;
            assert!((p.height(s, 0.3) - direct).abs() <= 1e-15, "{s}");
        }
    }

    #[test]
    fn zero_direction_is_rejected() {
        let e = Platform::new(0.85, 0.07, [0.0, 0.0], 0.0, 0.2, 0.2).unwrap_err();
        assert!(e.to_string().contains("`direction`"));
    }
}
