//! `grid`: a heightmap with C¹ bicubic (Catmull-Rom / cubic Hermite)
//! interpolation, BRIEF §1 "grids (heightmaps) with at least C¹ interpolation".
//!
//! heights[j][i] is the height at (x0 + i·spacing, y0 + j·spacing). Slopes at
//! the nodes are central differences (one-sided at the edges); each cell is a
//! tensor-product cubic Hermite patch, so h and ∇h are continuous across cell
//! edges. Outside the grid the surface continues linearly with the edge
//! slope, which keeps it C¹ everywhere.

use serde::{Deserialize, Serialize};

use super::{HeightSurface, SurfacePlugin, SurfacePoint};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};

/// A bicubic heightmap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Grid {
    pub origin: [f64; 2],
    pub spacing: f64,
    /// Rows along y, columns along x.
    pub heights: Vec<Vec<f64>>,
}

impl Default for Grid {
    fn default() -> Self {
        Self { origin: [-1.0, -1.0], spacing: 1.0, heights: vec![vec![0.85; 3]; 3] }
    }
}

impl PluginParams for Grid {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new("origin", ParamKind::Pair, "[x0, y0] of heights[0][0] (m)").range(-1e6, 1e6),
        ParamSpec::new("spacing", ParamKind::Number, "distance between nodes along x and y (m)")
            .positive_range(0.0, 1e6),
        ParamSpec::new(
            "heights",
            ParamKind::Matrix,
            "heights (m), rows along y, columns along x, at least 2 x 2",
        )
        .range(-100.0, 100.0),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        if self.heights.len() < 2 || self.heights[0].len() < 2 {
            return Err(PluginError::invalid(
                plugin,
                "heights",
                "needs at least 2 rows and 2 columns",
            ));
        }
        Ok(())
    }
}

impl SurfacePlugin for Grid {
    const NAME: &'static str = "grid";
    const SUMMARY: &'static str =
        "heightmap heights[j][i] at origin + (i, j) spacing, C1 bicubic interpolation";
}

/// Weights of a 1-D C¹ Hermite interpolant with Catmull-Rom slopes on nodes
/// `0..n`, at coordinate `u` in node units: (node, weight for value, for
/// d/du, for d²/du²). At most 6 entries, node indices may repeat.
struct Weights {
    len: usize,
    node: [usize; 6],
    w: [[f64; 3]; 6],
}

impl Weights {
    fn push(&mut self, node: usize, w0: f64, w1: f64, w2: f64) {
        self.node[self.len] = node;
        self.w[self.len] = [w0, w1, w2];
        self.len += 1;
    }

    /// Node slope m_i as weights over node values, scaled by (c0, c1, c2).
    fn push_slope(&mut self, n: usize, i: usize, c: [f64; 3]) {
        let (a, b, scale) = if i == 0 {
            (0, 1, 1.0)
        } else if i == n - 1 {
            (n - 2, n - 1, 1.0)
        } else {
            (i - 1, i + 1, 0.5)
        };
        self.push(b, scale * c[0], scale * c[1], scale * c[2]);
        self.push(a, -scale * c[0], -scale * c[1], -scale * c[2]);
    }

    fn at(n: usize, u: f64) -> Self {
        let mut w = Weights { len: 0, node: [0; 6], w: [[0.0; 3]; 6] };
        let last = (n - 1) as f64;
        if u < 0.0 {
            // Linear continuation: f(0) + m0·u.
            w.push(0, 1.0, 0.0, 0.0);
            w.push_slope(n, 0, [u, 1.0, 0.0]);
            return w;
        }
        if u > last {
            w.push(n - 1, 1.0, 0.0, 0.0);
            w.push_slope(n, n - 1, [u - last, 1.0, 0.0]);
            return w;
        }
        let i = (u.floor() as usize).min(n - 2);
        let t = u - i as f64;
        let (t2, t3) = (t * t, t * t * t);
        // Hermite basis and its derivatives.
        let h00 = [2.0 * t3 - 3.0 * t2 + 1.0, 6.0 * t2 - 6.0 * t, 12.0 * t - 6.0];
        let h10 = [t3 - 2.0 * t2 + t, 3.0 * t2 - 4.0 * t + 1.0, 6.0 * t - 4.0];
        let h01 = [-2.0 * t3 + 3.0 * t2, -6.0 * t2 + 6.0 * t, -12.0 * t + 6.0];
        let h11 = [t3 - t2, 3.0 * t2 - 2.0 * t, 6.0 * t - 2.0];
        w.push(i, h00[0], h00[1], h00[2]);
        w.push(i + 1, h01[0], h01[1], h01[2]);
        w.push_slope(n, i, h10);
        w.push_slope(n, i + 1, h11);
        w
    }
}

impl HeightSurface for Grid {
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let nx = self.heights[0].len();
        let ny = self.heights.len();
        let inv = 1.0 / self.spacing;
        let wx = Weights::at(nx, (x - self.origin[0]) * inv);
        let wy = Weights::at(ny, (y - self.origin[1]) * inv);
        let mut acc = [0.0; 6]; // h, hu, hv, huu, huv, hvv in node units
        for b in 0..wy.len {
            let row = &self.heights[wy.node[b]];
            let [vy0, vy1, vy2] = wy.w[b];
            for a in 0..wx.len {
                let f = row[wx.node[a]];
                let [vx0, vx1, vx2] = wx.w[a];
                acc[0] += f * vx0 * vy0;
                acc[1] += f * vx1 * vy0;
                acc[2] += f * vx0 * vy1;
                acc[3] += f * vx2 * vy0;
                acc[4] += f * vx1 * vy1;
                acc[5] += f * vx0 * vy2;
            }
        }
        SurfacePoint {
            h: acc[0],
            hx: acc[1] * inv,
            hy: acc[2] * inv,
            hxx: acc[3] * inv * inv,
            hxy: acc[4] * inv * inv,
            hyy: acc[5] * inv * inv,
        }
    }
    fn flat_height(&self) -> Option<f64> {
        let z = self.heights[0][0];
        self.heights.iter().flatten().all(|&h| h.to_bits() == z.to_bits()).then_some(z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::testing::check_derivatives;

    fn bumpy() -> Grid {
        Grid {
            origin: [-0.5, -0.3],
            spacing: 0.25,
            heights: vec![
                vec![0.85, 0.86, 0.88, 0.87, 0.85],
                vec![0.84, 0.90, 0.93, 0.89, 0.86],
                vec![0.85, 0.88, 0.95, 0.90, 0.84],
                vec![0.86, 0.85, 0.87, 0.86, 0.85],
            ],
        }
    }

    #[test]
    fn interpolates_nodes() {
        let g = bumpy();
        for (j, row) in g.heights.iter().enumerate() {
            for (i, &h) in row.iter().enumerate() {
                let (x, y) = (-0.5 + 0.25 * i as f64, -0.3 + 0.25 * j as f64);
                assert!((g.height(x, y) - h).abs() < 1e-13, "node ({i},{j})");
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences_inside_cells_and_outside() {
        let g = bumpy();
        for &(x, y) in
            &[(-0.41, -0.22), (0.07, 0.11), (0.33, 0.39), (-0.9, 0.0), (1.2, 0.8), (0.1, -1.0)]
        {
            check_derivatives(&g, x, y, 1e-6);
        }
    }

    /// C¹: h and ∇h continuous across cell edges and the grid border.
    #[test]
    fn c1_across_cell_edges_and_border() {
        let g = bumpy();
        let e = 1e-9;
        for &(x, y) in &[(-0.25, 0.01), (0.0, 0.07), (0.25, 0.13), (0.5, -0.1), (-0.5, 0.2)] {
            let (l, r) = (g.eval(x - e, y), g.eval(x + e, y));
            assert!(
                (l.h - r.h).abs() < 1e-9
                    && (l.hx - r.hx).abs() < 1e-6
                    && (l.hy - r.hy).abs() < 1e-6
            );
        }
        for &(x, y) in &[(0.1, -0.05), (0.2, 0.2), (-0.3, 0.45), (0.0, -0.3)] {
            let (l, r) = (g.eval(x, y - e), g.eval(x, y + e));
            assert!(
                (l.h - r.h).abs() < 1e-9
                    && (l.hx - r.hx).abs() < 1e-6
                    && (l.hy - r.hy).abs() < 1e-6
            );
        }
    }

    /// A grid sampled from a plane reproduces the plane exactly.
    #[test]
    fn reproduces_planes() {
        let heights = (0..4)
            .map(|j| (0..5).map(|i| 0.8 + 0.1 * i as f64 * 0.2 - 0.05 * j as f64 * 0.2).collect())
            .collect();
        let g = Grid { origin: [0.0, 0.0], spacing: 0.2, heights };
        for &(x, y) in &[(0.13, 0.41), (0.79, 0.02), (-0.3, 0.9)] {
            let p = g.eval(x, y);
            assert!((p.h - (0.8 + 0.1 * x - 0.05 * y)).abs() < 1e-12);
            assert!((p.hx - 0.1).abs() < 1e-12 && (p.hy + 0.05).abs() < 1e-12);
        }
    }
}
