//! `[elevation_map]`: the robot knows its ground only as a noisy elevation
//! map, not as the formula the simulated world is built from. The map is
//! sampled from the scenario's `[terrain]` on a square grid with Gaussian
//! height noise (or read from a file), and the `fitted` surface (a
//! penalized tensor-product B-spline, solved with faer's sparse Cholesky)
//! is fitted to it. That fit is the ground model of the state machine and
//! the planner, and, raised by `com_height`, the CoM height surface; the
//! simulated feet still touch the true terrain.

use std::path::Path;

use anyhow::{Result, bail};
use pointfoot_plugins::HeightSurface;
use pointfoot_plugins::surface::Fitted;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// `[elevation_map]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElevationMap {
    /// Centre of the sampled square, m.
    pub center: [f64; 2],
    /// Half its side, m.
    pub half_size: f64,
    /// Distance between samples along x and y, m.
    pub spacing: f64,
    /// Standard deviation of the height noise added to every sample, m
    /// (seeded by the scenario's `seed`).
    pub noise: f64,
    /// Samples from this file (`x y z` per line, relative to the scenario)
    /// instead of the terrain; `noise` is then not added.
    pub file: Option<String>,
    /// The fit: knot spacing, m, and smoothness λ, m⁴ (the `fitted` surface's
    /// parameters).
    pub knot_spacing: f64,
    pub smoothness: f64,
}

impl Default for ElevationMap {
    fn default() -> Self {
        Self {
            center: [0.0, 0.0],
            half_size: 3.0,
            spacing: 0.05,
            noise: 0.0,
            file: None,
            knot_spacing: 0.1,
            smoothness: 1e-4,
        }
    }
}

/// How well the fit matches the true terrain, for the walk summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitReport {
    pub samples: usize,
    pub unknowns: usize,
    /// RMS of (fit − sample) at the samples, m.
    pub sample_rms: f64,
    /// RMS and max of (fit − true terrain) over the sampled square (1 cm
    /// grid, 10 cm in from its edge), m; |∇fit − ∇terrain| RMS.
    pub truth_rms: f64,
    pub truth_max: f64,
    pub gradient_rms: f64,
}

/// Noise stream of the map: its own, so adding a map changes no other draw.
const NOISE_STREAM: u64 = 0x656c_6576_6d61_7021;

impl ElevationMap {
    /// The fitted ground (z0 = 0 over the world's heights) and how it
    /// compares with `world`.
    pub fn fit(
        &self,
        world: &dyn HeightSurface,
        dir: &Path,
        seed: u64,
    ) -> Result<(Fitted, FitReport)> {
        let samples = match &self.file {
            Some(f) => {
                let path = dir.join(f);
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    anyhow::anyhow!(
                        "scenario field `elevation_map.file`: cannot read {}: {e}",
                        path.display()
                    )
                })?;
                pointfoot_plugins::surface::parse_samples(&text).map_err(|(line, reason)| {
                    anyhow::anyhow!(
                        "scenario field `elevation_map.file`: {} line {line}: {reason}",
                        path.display()
                    )
                })?
            }
            None => self.sample(world, seed)?,
        };
        let fitted = Fitted::from_samples(samples, self.knot_spacing, self.smoothness, 0.0)
            .map_err(|e| anyhow::anyhow!("scenario [elevation_map]: {e}"))?;
        let report = self.compare(&fitted, world);
        Ok((fitted, report))
    }

    fn sample(&self, world: &dyn HeightSurface, seed: u64) -> Result<Vec<[f64; 3]>> {
        let n = super::scenario::square_nodes("elevation_map", self.half_size, self.spacing, 1001)?;
        if !(self.noise.is_finite() && (0.0..=0.1).contains(&self.noise)) {
            bail!("scenario field `elevation_map.noise`: {} must be in [0, 0.1] m", self.noise);
        }
        if !self.center.iter().all(|c| c.is_finite()) {
            bail!("scenario field `elevation_map.center`: {:?} must be finite", self.center);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ NOISE_STREAM);
        let [cx, cy] = self.center;
        let mut out = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let x = cx - self.half_size + i as f64 * self.spacing;
                let y = cy - self.half_size + j as f64 * self.spacing;
                out.push([x, y, world.height(x, y) + self.noise * gaussian(&mut rng)]);
            }
        }
        Ok(out)
    }

    fn compare(&self, fitted: &Fitted, world: &dyn HeightSurface) -> FitReport {
        let info = fitted.info();
        let [[x0, y0], [x1, y1]] = info.knot_box;
        let (mut sum, mut max, mut gsum, mut count) = (0.0f64, 0.0f64, 0.0f64, 0usize);
        let inset = 0.1;
        let (nx, ny) =
            (((x1 - x0 - 2.0 * inset) / 0.01).max(0.0), ((y1 - y0 - 2.0 * inset) / 0.01).max(0.0));
        for j in 0..=(ny as usize) {
            for i in 0..=(nx as usize) {
                let (x, y) = (x0 + inset + i as f64 * 0.01, y0 + inset + j as f64 * 0.01);
                let (f, w) = (fitted.eval(x, y), world.eval(x, y));
                let e = f.h - w.h;
                sum += e * e;
                max = max.max(e.abs());
                gsum += (f.hx - w.hx).powi(2) + (f.hy - w.hy).powi(2);
                count += 1;
            }
        }
        let n = count.max(1) as f64;
        FitReport {
            samples: info.samples,
            unknowns: info.unknowns,
            sample_rms: info.rms_residual,
            truth_rms: (sum / n).sqrt(),
            truth_max: max,
            gradient_rms: (gsum / n).sqrt(),
        }
    }
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut impl Rng) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
