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
    /// Friction patches of the ground: (lo, hi, friction).
    patches: Vec<([f64; 2], [f64; 2], f64)>,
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
        let patches = cfg
            .patches
            .iter()
            .map(|q| {
                let half = [0.5 * q.size[0], 0.5 * q.size[1]];
                (
                    [q.center[0] - half[0], q.center[1] - half[1]],
                    [q.center[0] + half[0], q.center[1] + half[1]],
                    q.friction,
                )
            })
            .collect();
        Terrain { ground, ground_friction: cfg.friction, boxes, patches, friction_scale: 1.0 }
    }

    /// No ground and no boxes.
    pub fn none() -> Terrain {
        Terrain {
            ground: Ground::None,
            ground_friction: 0.0,
            boxes: Vec::new(),
            patches: Vec::new(),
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

    /// The ground's friction coefficient at (x, y): the last patch there, or the ground's.
    fn ground_friction_at(&self, x: f64, y: f64) -> f64 {
        let inside = |(lo, hi, _): &&([f64; 2], [f64; 2], f64)| {
            (lo[0]..=hi[0]).contains(&x) && (lo[1]..=hi[1]).contains(&y)
        };
        self.patches.iter().rev().find(inside).map_or(self.ground_friction, |p| p.2)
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
            consider(
                Vector3::new(c.x, c.y, h),
                normal,
                self.ground_friction_at(c.x, c.y),
                f64::INFINITY,
            );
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
    use crate::config::{BoxConfig, PatchConfig};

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
            patches: vec![],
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

    /// A patch changes the ground's friction inside it (the last one wins),
    /// not its shape; a box on it keeps its own.
    #[test]
    fn friction_patches_override_the_ground_inside_them() {
        let patch =
            |center: [f64; 2], friction: f64| PatchConfig { center, size: [1.0, 0.5], friction };
        let cfg = TerrainConfig {
            ground: GroundConfig::Plane { height: 0.0, slope: [0.0, 0.0] },
            friction: 0.8,
            boxes: vec![BoxConfig {
                center: [1.2, 0.0],
                size: [0.2, 0.2],
                height: 0.05,
                friction: 0.6,
            }],
            patches: vec![patch([1.0, 0.0], 0.2), patch([1.4, 0.0], 0.35)],
        };
        let t = Terrain::new(&cfg);
        let mu = |x: f64, y: f64, z: f64| t.contact(&Vector3::new(x, y, z), 0.02).unwrap().friction;
        assert_eq!(mu(0.0, 0.0, 0.01), 0.8);
        assert_eq!(mu(0.7, 0.2, 0.01), 0.2);
        assert_eq!(mu(1.45, -0.2, 0.01), 0.35, "the later patch wins where they overlap");
        assert_eq!(mu(1.2, 0.0, 0.06), 0.6, "a box keeps its own");
        assert_eq!(mu(0.7, 0.3, 0.01), 0.8, "outside in y");
        let depth = t.contact(&Vector3::new(0.7, 0.2, 0.01), 0.02).unwrap().depth;
        assert!((depth - 0.01).abs() < 1e-15);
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
            patches: vec![],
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
        let t =
            Terrain::new(&TerrainConfig { ground, friction: 0.8, boxes: vec![], patches: vec![] });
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
