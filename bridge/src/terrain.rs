//! Terrain: a ground (plane or heightmap) and boxes on it, each with its own
//! friction coefficient. Contacts see the terrain locally as a plane: the
//! surface point under the foot and its normal.

use nalgebra::Vector3;

use crate::config::{GroundConfig, TerrainConfig};

/// The local plane under a foot and the foot's penetration into it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Penetration depth along the normal, m (> 0 in contact).
    pub depth: f64,
    /// Unit outward normal of the surface.
    pub normal: Vector3<f64>,
    /// Contact point: the deepest point of the foot sphere.
    pub point: Vector3<f64>,
    /// Coulomb friction coefficient of the surface (after any run-time scale).
    pub friction: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Ground {
    None,
    Plane { height: f64, slope: [f64; 2] },
    Heightmap { origin: [f64; 2], spacing: f64, rows: usize, cols: usize, heights: Vec<f64> },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct BoxTop {
    lo: [f64; 2],
    hi: [f64; 2],
    height: f64,
    friction: f64,
}

/// A box top deeper than this under the foot is a side wall hit, which a
/// height-field contact cannot represent; such a box is ignored (a foot
/// that walks into a box side passes through it).
const BOX_MAX_DEPTH: f64 = 0.02;

/// The terrain the feet touch.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    ground: Ground,
    ground_friction: f64,
    boxes: Vec<BoxTop>,
    /// Run-time friction override (a fault): multiplies every coefficient.
    friction_scale: f64,
}

impl Terrain {
    /// Builds the terrain of a validated config.
    pub fn new(cfg: &TerrainConfig) -> Terrain {
        let ground = match &cfg.ground {
            GroundConfig::None => Ground::None,
            GroundConfig::Plane { height, slope } => {
                Ground::Plane { height: *height, slope: *slope }
            }
            GroundConfig::Heightmap { origin, spacing, heights } => Ground::Heightmap {
                origin: *origin,
                spacing: *spacing,
                rows: heights.len(),
                cols: heights[0].len(),
                heights: heights.iter().flatten().copied().collect(),
            },
        };
        let boxes = cfg
            .boxes
            .iter()
            .map(|b| BoxTop {
                lo: [b.center[0] - 0.5 * b.size[0], b.center[1] - 0.5 * b.size[1]],
                hi: [b.center[0] + 0.5 * b.size[0], b.center[1] + 0.5 * b.size[1]],
                height: b.height,
                friction: b.friction,
            })
            .collect();
        Terrain { ground, ground_friction: cfg.friction, boxes, friction_scale: 1.0 }
    }

    /// No ground and no boxes.
    pub fn none() -> Terrain {
        Terrain {
            ground: Ground::None,
            ground_friction: 0.0,
            boxes: Vec::new(),
            friction_scale: 1.0,
        }
    }

    /// Scales every friction coefficient (1 restores the configured ones).
    pub fn set_friction_scale(&mut self, scale: f64) {
        self.friction_scale = scale;
    }

    pub fn friction_scale(&self) -> f64 {
        self.friction_scale
    }

    /// Ground height and gradient at (x, y), if there is a ground.
    fn ground_plane(&self, x: f64, y: f64) -> Option<(f64, [f64; 2])> {
        match &self.ground {
            Ground::None => None,
            Ground::Plane { height, slope } => Some((height + slope[0] * x + slope[1] * y, *slope)),
            Ground::Heightmap { origin, spacing, rows, cols, heights } => {
                // Bilinear on the cell containing (x, y), clamped at the edges.
                let u = ((x - origin[0]) / spacing).clamp(0.0, (*cols - 1) as f64);
                let w = ((y - origin[1]) / spacing).clamp(0.0, (*rows - 1) as f64);
                let j = (u.floor() as usize).min(cols - 2);
                let i = (w.floor() as usize).min(rows - 2);
                let (fu, fw) = (u - j as f64, w - i as f64);
                let h = |r: usize, c: usize| heights[r * cols + c];
                let (h00, h01, h10, h11) = (h(i, j), h(i, j + 1), h(i + 1, j), h(i + 1, j + 1));
                let z = h00 * (1.0 - fu) * (1.0 - fw)
                    + h01 * fu * (1.0 - fw)
                    + h10 * (1.0 - fu) * fw
                    + h11 * fu * fw;
                let dx = ((h01 - h00) * (1.0 - fw) + (h11 - h10) * fw) / spacing;
                let dy = ((h10 - h00) * (1.0 - fu) + (h11 - h01) * fu) / spacing;
                Some((z, [dx, dy]))
            }
        }
    }

    /// Terrain height at (x, y) (ground and boxes), `None` with no terrain there.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        let mut best = self.ground_plane(x, y).map(|(h, _)| h);
        for b in &self.boxes {
            if (b.lo[0]..=b.hi[0]).contains(&x) && (b.lo[1]..=b.hi[1]).contains(&y) {
                best = Some(best.map_or(b.height, |h: f64| h.max(b.height)));
            }
        }
        best
    }

    /// The deepest surface that a foot sphere (centre `c`, radius `r`) touches, if any.
    pub fn contact(&self, c: &Vector3<f64>, r: f64) -> Option<ContactGeometry> {
        let mut best: Option<ContactGeometry> = None;
        let mut consider =
            |point_on: Vector3<f64>, normal: Vector3<f64>, friction: f64, max_depth: f64| {
                let depth = r - normal.dot(&(c - point_on));
                if depth > 0.0 && depth <= max_depth && best.is_none_or(|b| depth > b.depth) {
                    best = Some(ContactGeometry {
                        depth,
                        normal,
                        point: c - normal * r,
                        friction: friction * self.friction_scale,
                    });
                }
            };
        if let Some((h, [gx, gy])) = self.ground_plane(c.x, c.y) {
            let normal = Vector3::new(-gx, -gy, 1.0).normalize();
            consider(Vector3::new(c.x, c.y, h), normal, self.ground_friction, f64::INFINITY);
        }
        for b in &self.boxes {
            if (b.lo[0]..=b.hi[0]).contains(&c.x) && (b.lo[1]..=b.hi[1]).contains(&c.y) {
                consider(
                    Vector3::new(c.x, c.y, b.height),
                    Vector3::z(),
                    b.friction,
                    BOX_MAX_DEPTH + r,
                );
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BoxConfig;

    #[test]
    fn plane_incline_and_box_geometry() {
        let cfg = TerrainConfig {
            ground: GroundConfig::Plane { height: 0.1, slope: [0.5, 0.0] },
            friction: 0.7,
            boxes: vec![BoxConfig {
                center: [5.0, 0.0],
                size: [1.0, 1.0],
                height: 3.0,
                friction: 0.3,
            }],
        };
        let t = Terrain::new(&cfg);
        // Sphere of radius 0.1 whose centre lies 0.05 from the inclined plane along its normal.
        let n = Vector3::new(-0.5, 0.0, 1.0).normalize();
        let c = Vector3::new(1.0, 2.0, 0.6) + n * 0.05;
        let g = t.contact(&c, 0.1).unwrap();
        assert!((g.depth - 0.05).abs() < 1e-12);
        assert!((g.normal - n).norm() < 1e-12);
        assert!((g.friction - 0.7).abs() < 1e-15);
        // On the box top (height 3.0 > ground 2.6).
        let g = t.contact(&Vector3::new(5.0, 0.0, 3.09), 0.1).unwrap();
        assert!((g.depth - 0.01).abs() < 1e-12 && (g.friction - 0.3).abs() < 1e-15);
        assert_eq!(t.height(5.0, 0.0), Some(3.0));
        assert!(t.contact(&Vector3::new(1.0, 0.0, 1.0), 0.1).is_none());
    }

    #[test]
    fn heightmap_is_bilinear() {
        let cfg = TerrainConfig {
            ground: GroundConfig::Heightmap {
                origin: [0.0, 0.0],
                spacing: 1.0,
                heights: vec![vec![0.0, 1.0], vec![2.0, 3.0]],
            },
            friction: 0.5,
            boxes: vec![],
        };
        let t = Terrain::new(&cfg);
        // h = x + 2 y on this grid: exactly bilinear (and planar).
        assert!((t.height(0.25, 0.5).unwrap() - 1.25).abs() < 1e-12);
        let g = t.contact(&Vector3::new(0.5, 0.5, 1.5), 0.0);
        assert!(g.is_none());
        let g = t.contact(&Vector3::new(0.5, 0.5, 1.4), 0.0).unwrap();
        let n = Vector3::new(-1.0, -2.0, 1.0).normalize();
        assert!((g.normal - n).norm() < 1e-12);
        assert!((g.depth - 0.1 * n.z).abs() < 1e-12);
    }

    /// A sampled function is met within the bilinear bound
    /// max(|hxx| + |hyy|)·spacing²/8, exactly at the nodes, and clamped to
    /// the edge heights outside.
    #[test]
    fn a_sampled_ground_is_within_the_bilinear_bound() {
        let f = |x: f64, y: f64| 0.03 * (3.0 * x).sin() * (2.0 * y + 1.0).sin();
        let spacing = 0.02;
        let ground = GroundConfig::sampled([-1.0, -0.5], spacing, 51, 101, f);
        let t = Terrain::new(&TerrainConfig { ground, friction: 0.8, boxes: vec![] });
        let kappa = 0.03 * (9.0 + 4.0);
        let bound = kappa * spacing * spacing / 8.0;
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            let (x, y) = (-1.0 + 2.0 * (i as f64 * 0.618_034).fract(), -0.5 + i as f64 / 400.0);
            worst = worst.max((t.height(x, y).unwrap() - f(x, y)).abs());
        }
        assert!(worst <= bound, "{worst} > {bound}");
        assert!(worst > 0.1 * bound, "the check is too easy: {worst}");
        assert!((t.height(-0.98, -0.46).unwrap() - f(-0.98, -0.46)).abs() < 1e-15);
        assert!((t.height(5.0, 0.0).unwrap() - t.height(1.0, 0.0).unwrap()).abs() < 1e-15);
    }
}
