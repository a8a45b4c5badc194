//! `fitted`: a smooth surface fitted to noisy elevation samples, the ground
//! as a robot sees it (an elevation map), not as a formula.
//!
//! The surface is a uniform bicubic B-spline, C² everywhere inside its knot
//! box, fitted by penalized least squares (a P-spline with a thin-plate
//! penalty). With N samples (x_k, y_k, z_k), knot spacing d, knot box area A
//! and smoothness λ, the coefficients c minimize
//!
//! ```text
//! J(c) = (A/N) Σ_k (s(x_k, y_k) − z_k)²
//!      + λ Σ (‖Δxx c‖² + 2 ‖Δxy c‖² + ‖Δyy c‖²) / d²
//! ```
//!
//! where Δxx, Δyy are second differences of the coefficient grid along x
//! and y and Δxy the mixed first difference. Δxx c / d² ≈ s_xx (and so on),
//! and each coefficient stands for an area d², so the penalty is the
//! thin-plate energy λ ∫∫ (s_xx² + 2 s_xy² + s_yy²) dA; the data term, with
//! samples spread evenly over the box, is ∫∫ (s − z)² dA. Neither depends on
//! the knot spacing or the sample density, and so λ does not either: it has
//! units of m⁴, and for dense samples, away from the box edges, a height
//! component of wave vector k is kept scaled by 1 / (1 + λ |k|⁴). λ^(-1/4)
//! is the cut-off wave number: the default 1e-5 m⁴ passes 17.8 rad/m
//! (wavelength 0.35 m) at half amplitude and keeps the 3 rad/m `waves`
//! within 0.3 %.
//!
//! The penalty does not see planes (its null space is exactly the planes;
//! the mixed term removes the x·y twist that the two second differences
//! alone would leave free), so a plane is reproduced exactly at any λ, and
//! three samples off one line determine the fit when λ > 0. λ = 0 is plain
//! least squares on the spline and needs enough samples in every knot cell.
//!
//! The normal equations (BᵀB + μ P) c = Bᵀz, with μ = λ N / (A d²), are
//! sparse (each coefficient couples with its 7 × 7 neighbourhood) and are
//! solved by faer's sparse Cholesky factorization (AMD ordering) after a
//! Jacobi scaling to a unit diagonal; a pivot below 1e-10 of its diagonal
//! (or a non-positive one) means that the samples do not determine the fit,
//! and the build fails naming `smoothness` or the samples.
//!
//! The knot box: cells of exactly `knot_spacing`, as many as cover the
//! samples' bounding box, centred on it. Outside the knot box each axis's
//! basis continues linearly from the box edge, so h continues with its edge
//! gradient along the outward normal: C¹ across the edge, with the second
//! derivative along that axis 0 outside (as `grid` does).
//!
//! The measured fit error on the `waves` surface and the fit time are in
//! the tests below and in `plugins/README.md`.

use std::fmt;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky, supernodal::SupernodalLltRef,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{HeightSurface, SurfacePlugin, SurfacePoint};
use crate::error::PluginError;
use crate::params::{ParamKind, ParamSpec, PluginParams};

/// The largest knot grid fitted: (cells along x + 3) · (cells along y + 3)
/// coefficients. At the cap the factorization takes a few seconds and about
/// a gigabyte (plugins/README.md); a finer map wants a larger
/// `knot_spacing` or tiles.
pub const MAX_UNKNOWNS: usize = 250_000;

/// A pivot of the scaled normal matrix below this (its diagonal is 1) means
/// the samples do not determine the fit: the condition number would exceed
/// 1e10.
const MIN_PIVOT: f64 = 1e-10;

/// Bound on every sample coordinate (m), as the `samples` range.
const MAX_COORDINATE: f64 = 1e6;

/// Height of the default ground (no samples and no file).
const DEFAULT_HEIGHT: f64 = 0.85;

/// A B-spline surface fitted to elevation samples; see the module doc for
/// what `smoothness` means.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fitted {
    /// Samples `[x, y, z]` (m). Empty: read them from `file`; both empty:
    /// a flat ground at 0.85 m (3 × 3 samples over [−1, 1]²).
    pub samples: Vec<Vec<f64>>,
    /// A text file of samples, one `x y z` or `x,y,z` per line; `#` starts
    /// a comment, blank lines are skipped. A relative path is taken from the
    /// process's working directory.
    pub file: String,
    /// Spacing of the uniform knot grid (m).
    pub knot_spacing: f64,
    /// λ (m⁴): weight of the thin-plate energy against the mean squared
    /// residual.
    pub smoothness: f64,
    /// Added to the fitted surface (m), so that a ground map can be raised
    /// to a CoM surface.
    pub z0: f64,
    #[serde(skip)]
    fit: Fit,
}

/// The fitted spline: knot box, coefficients and what the fit achieved.
#[derive(Clone)]
struct Fit {
    /// Lower corner of the knot box.
    origin: [f64; 2],
    inv_spacing: f64,
    /// Knot cells along x and y.
    cells: [usize; 2],
    /// Coefficients, `coef[j * (cells[0] + 3) + i]` for basis i along x,
    /// j along y.
    coef: Vec<f64>,
    info: FitInfo,
}

impl Default for Fit {
    /// One 2 m cell over [−1, 1]² with every coefficient at the default
    /// height: the flat default ground (B-splines sum to 1), so that even an
    /// unprepared `Fitted::default()` evaluates.
    fn default() -> Self {
        Self {
            origin: [-1.0, -1.0],
            inv_spacing: 0.5,
            cells: [1, 1],
            coef: vec![DEFAULT_HEIGHT; 16],
            info: FitInfo {
                samples: 0,
                knot_box: [[-1.0, -1.0], [1.0, 1.0]],
                cells: [1, 1],
                unknowns: 16,
                rms_residual: 0.0,
                max_residual: 0.0,
            },
        }
    }
}

/// What a fit was and how well it matches its samples.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FitInfo {
    /// Samples fitted.
    pub samples: usize,
    /// `[[x_min, y_min], [x_max, y_max]]` of the knot box (m).
    pub knot_box: [[f64; 2]; 2],
    /// Knot cells along x and y.
    pub cells: [usize; 2],
    /// Coefficients solved for, (cells[0] + 3)(cells[1] + 3).
    pub unknowns: usize,
    /// RMS of fitted − sample height over the samples (m).
    pub rms_residual: f64,
    /// Largest |fitted − sample height| (m).
    pub max_residual: f64,
}

impl fmt::Debug for Fitted {
    /// The parameters and the fit's shape, not thousands of numbers.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fitted")
            .field("samples", &format_args!("{} rows", self.samples.len()))
            .field("file", &self.file)
            .field("knot_spacing", &self.knot_spacing)
            .field("smoothness", &self.smoothness)
            .field("z0", &self.z0)
            .field("fit", &self.fit.info)
            .finish()
    }
}

impl Default for Fitted {
    fn default() -> Self {
        Self {
            samples: Vec::new(),
            file: String::new(),
            knot_spacing: 0.1,
            smoothness: 1e-5,
            z0: 0.0,
            fit: Fit::default(),
        }
    }
}

impl PluginParams for Fitted {
    const SPECS: &'static [ParamSpec] = &[
        ParamSpec::new(
            "samples",
            ParamKind::Matrix,
            "elevation samples [[x, y, z], ...] (m); empty: read `file`; both empty: flat ground at 0.85 m",
        )
        .range(-MAX_COORDINATE, MAX_COORDINATE),
        ParamSpec::new(
            "file",
            ParamKind::Text,
            "text file of samples, `x y z` or `x,y,z` per line, # comments; empty: use `samples`",
        ),
        ParamSpec::new("knot_spacing", ParamKind::Number, "spacing of the uniform knot grid (m)")
            .positive_range(0.0, 1e4),
        ParamSpec::new(
            "smoothness",
            ParamKind::Number,
            "lambda (m^4): a height component of wave number k is kept by 1/(1 + lambda k^4)",
        )
        .range(0.0, 1e6),
        ParamSpec::new("z0", ParamKind::Number, "added to the fitted surface (m)")
            .range(-100.0, 100.0),
    ];

    fn check(&self, plugin: &'static str) -> Result<(), PluginError> {
        for (j, row) in self.samples.iter().enumerate() {
            if row.len() != 3 {
                return Err(PluginError::invalid(
                    plugin,
                    format!("samples[{j}]"),
                    format!("expected 3 numbers [x, y, z], got {}", row.len()),
                ));
            }
        }
        if !self.samples.is_empty() && !self.file.is_empty() {
            return Err(PluginError::invalid(
                plugin,
                "file",
                "give either `samples` or `file`, not both",
            ));
        }
        Ok(())
    }
}

impl SurfacePlugin for Fitted {
    const NAME: &'static str = "fitted";
    const SUMMARY: &'static str = "C2 bicubic B-spline fitted to elevation samples (inline or a file) by penalized least squares, plus z0";

    fn prepare(mut self) -> Result<Self, PluginError> {
        let (points, field) = if !self.file.is_empty() {
            (read_samples(&self.file)?, "file")
        } else if self.samples.is_empty() {
            (default_samples(), "samples")
        } else {
            (self.samples.iter().map(|r| [r[0], r[1], r[2]]).collect(), "samples")
        };
        self.fit = fit(&points, self.knot_spacing, self.smoothness, field)?;
        Ok(self)
    }
}

/// The default ground's samples: 3 × 3 at 0.85 m over [−1, 1]².
fn default_samples() -> Vec<[f64; 3]> {
    let mut s = Vec::with_capacity(9);
    for y in [-1.0, 0.0, 1.0] {
        for x in [-1.0, 0.0, 1.0] {
            s.push([x, y, DEFAULT_HEIGHT]);
        }
    }
    s
}

impl Fitted {
    /// Fit a surface to `samples` (`[x, y, z]`, m), as the registry does
    /// with the same parameters inline; errors name the parameter.
    pub fn from_samples(
        samples: Vec<[f64; 3]>,
        knot_spacing: f64,
        smoothness: f64,
        z0: f64,
    ) -> Result<Self, PluginError> {
        let name = <Self as SurfacePlugin>::NAME;
        for (field, v) in [("knot_spacing", knot_spacing), ("smoothness", smoothness), ("z0", z0)] {
            if !v.is_finite() {
                return Err(PluginError::invalid(name, field, format!("{v} is not finite")));
            }
            if let Some(spec) = Self::SPECS.iter().find(|s| s.name == field) {
                spec.check(name, &json!(v))?;
            }
        }
        let fit = fit(&samples, knot_spacing, smoothness, "samples")?;
        Ok(Self {
            samples: samples.iter().map(|s| s.to_vec()).collect(),
            file: String::new(),
            knot_spacing,
            smoothness,
            z0,
            fit,
        })
    }

    /// The fit's knot box, size and residuals.
    pub fn info(&self) -> &FitInfo {
        &self.fit.info
    }
}

/// Read samples from a text file; errors name `file` and the line.
fn read_samples(path: &str) -> Result<Vec<[f64; 3]>, PluginError> {
    let name = <Fitted as SurfacePlugin>::NAME;
    let text = std::fs::read_to_string(path)
        .map_err(|e| PluginError::invalid(name, "file", format!("cannot read `{path}`: {e}")))?;
    parse_samples(&text).map_err(|(line, reason)| {
        PluginError::invalid(name, "file", format!("`{path}` line {line}: {reason}"))
    })
}

/// Samples from text, one `x y z` or `x,y,z` per line; on error, the
/// 1-based line number and why.
pub fn parse_samples(text: &str) -> Result<Vec<[f64; 3]>, (usize, String)> {
    let mut out = Vec::new();
    for (k, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = if line.contains(',') {
            line.split(',').map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        if fields.len() != 3 {
            return Err((k + 1, format!("expected 3 numbers `x y z`, got {}", fields.len())));
        }
        let mut p = [0.0f64; 3];
        // Errors name the column, never the text: a file named over the API
        // must not have its content echoed back.
        for (c, (v, f)) in p.iter_mut().zip(&fields).enumerate() {
            let column = ["x", "y", "z"][c];
            *v = f.parse().map_err(|_| (k + 1, format!("{column} is not a number")))?;
            if !v.is_finite() {
                return Err((k + 1, format!("{column} is not finite")));
            }
            if v.abs() > MAX_COORDINATE {
                return Err((k + 1, format!("{column} is beyond ±{MAX_COORDINATE:e} m")));
            }
        }
        out.push(p);
    }
    Ok(out)
}

/// Cubic B-spline basis on one knot interval at t ∈ [0, 1]: the weights of
/// the four coefficients that are nonzero there, and their first and second
/// derivatives in knot units.
#[inline(always)]
fn basis(t: f64) -> [[f64; 4]; 3] {
    let s = 1.0 - t;
    let (t2, t3) = (t * t, t * t * t);
    let sixth = 1.0 / 6.0;
    [
        [
            s * s * s * sixth,
            (3.0 * t3 - 6.0 * t2 + 4.0) * sixth,
            (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) * sixth,
            t3 * sixth,
        ],
        [-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2],
        [s, 3.0 * t - 2.0, 1.0 - 3.0 * t, t],
    ]
}

/// The first of the four coefficients along one axis and their weights
/// (value, d/du, d²/du²) at u (knot units from the box's lower edge, on
/// `cells` cells). Outside [0, cells] the basis continues linearly from the
/// edge.
#[inline(always)]
fn axis(u: f64, cells: usize) -> (usize, [[f64; 4]; 3]) {
    let last = cells as f64;
    if u < 0.0 {
        (0, extend(basis(0.0), u))
    } else if u > last {
        (cells - 1, extend(basis(1.0), u - last))
    } else {
        // `as` saturates (NaN → 0), and the min keeps u = cells in the last cell.
        let k = (u as usize).min(cells - 1);
        (k, basis(u - k as f64))
    }
}

/// The edge weights continued linearly by `du` knot units.
#[inline(always)]
fn extend([v, d, _]: [[f64; 4]; 3], du: f64) -> [[f64; 4]; 3] {
    [std::array::from_fn(|a| v[a] + d[a] * du), d, [0.0; 4]]
}

impl Fit {
    /// The spline (without z0) with the per-axis weights already chosen.
    #[inline(always)]
    fn combine(
        &self,
        (i0, wx): (usize, [[f64; 4]; 3]),
        (j0, wy): (usize, [[f64; 4]; 3]),
    ) -> [f64; 6] {
        let stride = self.cells[0] + 3;
        let mut acc = [0.0; 6]; // h, hu, hv, huu, huv, hvv in knot units
        for b in 0..4 {
            let start = (j0 + b) * stride + i0;
            let row = &self.coef[start..start + 4];
            let (vy0, vy1, vy2) = (wy[0][b], wy[1][b], wy[2][b]);
            for a in 0..4 {
                let f = row[a];
                let (vx0, vx1, vx2) = (wx[0][a], wx[1][a], wx[2][a]);
                acc[0] += f * vx0 * vy0;
                acc[1] += f * vx1 * vy0;
                acc[2] += f * vx0 * vy1;
                acc[3] += f * vx2 * vy0;
                acc[4] += f * vx1 * vy1;
                acc[5] += f * vx0 * vy2;
            }
        }
        acc
    }

    #[inline(always)]
    fn point(&self, acc: [f64; 6], z0: f64) -> SurfacePoint {
        let inv = self.inv_spacing;
        SurfacePoint {
            h: z0 + acc[0],
            hx: acc[1] * inv,
            hy: acc[2] * inv,
            hxx: acc[3] * inv * inv,
            hxy: acc[4] * inv * inv,
            hyy: acc[5] * inv * inv,
        }
    }

    #[inline(always)]
    fn knot_units(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.origin[0]) * self.inv_spacing, (y - self.origin[1]) * self.inv_spacing)
    }

    #[inline(always)]
    fn eval(&self, x: f64, y: f64, z0: f64) -> SurfacePoint {
        let (u, v) = self.knot_units(x, y);
        self.point(self.combine(axis(u, self.cells[0]), axis(v, self.cells[1])), z0)
    }
}

impl HeightSurface for Fitted {
    #[inline]
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        self.fit.eval(x, y, self.z0)
    }
}

/// The sparsity of the normal matrix: a coefficient couples with those at
/// most 3 cells away along each axis. Of the 7 × 7 neighbours, the upper
/// triangle (rows ≤ the column in the x-fastest numbering) are 25:
/// offsets (di, dj) with dj ∈ −3..0 and any di, then dj = 0 and di ∈ −3..=0,
/// numbered (dj + 3)·7 + (di + 3); the diagonal is the last, 24.
const BAND: usize = 25;
const DIAGONAL: usize = BAND - 1;

/// The upper triangle of the normal matrix, `BAND` slots per column.
struct Normal {
    stride: usize,
    band: Vec<f64>,
}

impl Normal {
    /// Add w to entry (p, q) (and so (q, p)), coefficient grid positions
    /// with q after p or equal.
    #[inline(always)]
    fn add(&mut self, p: [usize; 2], q: [usize; 2], w: f64) {
        let col = q[1] * self.stride + q[0];
        let slot = (p[1] + 3 - q[1]) * 7 + (p[0] + 3 - q[0]);
        self.band[col * BAND + slot] += w;
    }

    /// Add the outer product of one row (of B or of a difference operator),
    /// given as (position, weight), scaled by `scale`.
    fn add_row(&mut self, row: &[([usize; 2], f64)], scale: f64) {
        let stride = self.stride;
        let linear = |p: [usize; 2]| p[1] * stride + p[0];
        for &(q, wq) in row {
            for &(p, wp) in row {
                if linear(p) <= linear(q) {
                    self.add(p, q, scale * wp * wq);
                }
            }
        }
    }
}

/// Fit the spline to `points`; `field` names the samples' parameter in errors.
fn fit(
    points: &[[f64; 3]],
    knot_spacing: f64,
    smoothness: f64,
    field: &'static str,
) -> Result<Fit, PluginError> {
    let name = <Fitted as SurfacePlugin>::NAME;
    let invalid = |f: &'static str, reason: String| PluginError::invalid(name, f, reason);
    if !(knot_spacing.is_finite() && knot_spacing > 0.0) {
        return Err(invalid("knot_spacing", format!("{knot_spacing} must be a positive length")));
    }
    if !(smoothness.is_finite() && smoothness >= 0.0) {
        return Err(invalid("smoothness", format!("{smoothness} must be ≥ 0")));
    }
    if let Some(k) = points.iter().position(|p| !p.iter().all(|v| v.abs() <= MAX_COORDINATE)) {
        return Err(invalid(
            field,
            format!("sample {k} {:?} is not finite or beyond ±{MAX_COORDINATE:e} m", points[k]),
        ));
    }
    let mut positions: Vec<(u64, u64)> =
        points.iter().map(|p| ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())).collect();
    positions.sort_unstable();
    positions.dedup();
    if positions.len() < 3 {
        return Err(invalid(
            field,
            format!(
                "{} distinct sample positions (x, y); a surface needs at least 3 off one line",
                positions.len()
            ),
        ));
    }

    // Bounding box, and whether the positions span a plane.
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    for (a, axis_name) in [(0, "x"), (1, "y")] {
        if hi[a] == lo[a] {
            return Err(invalid(
                field,
                format!(
                    "every sample has {axis_name} = {}: the bounding box has zero width along {axis_name}",
                    lo[a]
                ),
            ));
        }
    }
    let n_points = points.len() as f64;
    let mean = [0, 1].map(|a| points.iter().map(|p| p[a]).sum::<f64>() / n_points);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - mean[0], p[1] - mean[1]);
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    if cxx * cyy - cxy * cxy <= 1e-12 * (cxx + cyy) * (cxx + cyy) {
        return Err(invalid(
            field,
            "every sample position (x, y) lies on one line; a surface needs samples off it".into(),
        ));
    }

    // The knot grid: whole cells of `knot_spacing` covering the box, centred.
    let mut cells = [0usize; 2];
    let mut origin = [0.0; 2];
    let mut count = [0.0f64; 2];
    for a in 0..2 {
        // The small allowance keeps 4.0 / 0.1 at 40 cells, not 41.
        count[a] = ((hi[a] - lo[a]) / knot_spacing - 1e-9).ceil().max(1.0);
    }
    let unknowns = (count[0] + 3.0) * (count[1] + 3.0);
    if !(unknowns <= MAX_UNKNOWNS as f64) {
        return Err(invalid(
            "knot_spacing",
            format!(
                "{knot_spacing} m knots over the samples' {:.3} × {:.3} m box make {unknowns:.0} coefficients, more than the {MAX_UNKNOWNS} a fit may have; raise knot_spacing",
                hi[0] - lo[0],
                hi[1] - lo[1]
            ),
        ));
    }
    for a in 0..2 {
        cells[a] = count[a] as usize;
        origin[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * count[a] * knot_spacing;
    }
    let stride = cells[0] + 3;
    let n = stride * (cells[1] + 3);
    let inv_spacing = 1.0 / knot_spacing;

    // Normal equations: BᵀB + μ P, Bᵀz.
    let mut normal = Normal { stride, band: vec![0.0; n * BAND] };
    let mut rhs = vec![0.0; n];
    let mut row = [([0usize; 2], 0.0); 16];
    for p in points {
        let (i0, wx) = axis((p[0] - origin[0]) * inv_spacing, cells[0]);
        let (j0, wy) = axis((p[1] - origin[1]) * inv_spacing, cells[1]);
        for b in 0..4 {
            for a in 0..4 {
                row[b * 4 + a] = ([i0 + a, j0 + b], wx[0][a] * wy[0][b]);
            }
        }
        normal.add_row(&row, 1.0);
        for &(q, w) in &row {
            rhs[q[1] * stride + q[0]] += w * p[2];
        }
    }
    let area = count[0] * count[1] * knot_spacing * knot_spacing;
    let mu = smoothness * n_points / (area * knot_spacing * knot_spacing);
    if mu > 0.0 {
        let (nx, ny) = (stride, cells[1] + 3);
        for j in 0..ny {
            for i in 0..nx {
                if i + 2 < nx {
                    normal.add_row(&[([i, j], 1.0), ([i + 1, j], -2.0), ([i + 2, j], 1.0)], mu);
                }
                if j + 2 < ny {
                    normal.add_row(&[([i, j], 1.0), ([i, j + 1], -2.0), ([i, j + 2], 1.0)], mu);
                }
                if i + 1 < nx && j + 1 < ny {
                    let twist = [
                        ([i, j], 1.0),
                        ([i + 1, j], -1.0),
                        ([i, j + 1], -1.0),
                        ([i + 1, j + 1], 1.0),
                    ];
                    normal.add_row(&twist, 2.0 * mu);
                }
            }
        }
    }

    let singular = |what: String| {
        if smoothness == 0.0 {
            invalid(
                "smoothness",
                format!(
                    "0 leaves the fit singular ({what}): some of the {}×{} knot cells have too few samples; give smoothness > 0 or a larger knot_spacing",
                    cells[0], cells[1]
                ),
            )
        } else {
            invalid(
                field,
                format!(
                    "the samples do not determine the fit ({what}); give more samples, or a larger smoothness or knot_spacing"
                ),
            )
        }
    };

    // Jacobi scaling to a unit diagonal, then the upper triangle as CSC.
    let mut scale = vec![0.0; n];
    for k in 0..n {
        let d = normal.band[k * BAND + DIAGONAL];
        if !(d > 0.0) {
            return Err(singular(format!("coefficient {} has no weight", k)));
        }
        scale[k] = 1.0 / d.sqrt();
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(n * BAND);
    let mut values = Vec::with_capacity(n * BAND);
    col_ptr.push(0usize);
    for q in 0..n {
        let (qi, qj) = (q % stride, q / stride);
        for slot in 0..BAND {
            let (di, dj) = ((slot % 7) as isize - 3, (slot / 7) as isize - 3);
            let (pi, pj) = (qi as isize + di, qj as isize + dj);
            if pi < 0 || pi >= stride as isize || pj < 0 {
                continue;
            }
            let p = pj as usize * stride + pi as usize;
            row_idx.push(p);
            values.push(normal.band[q * BAND + slot] * scale[p] * scale[q]);
        }
        col_ptr.push(row_idx.len());
    }
    drop(normal);

    let oom = || invalid(field, format!("out of memory factorizing {n} coefficients"));
    let symbolic_mat = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let symbolic = factorize_symbolic_cholesky(
        symbolic_mat,
        Side::Upper,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams::default(),
    )
    .map_err(|_| oom())?;
    let mut factor = vec![0.0; symbolic.len_val()];
    let mut mem = MemBuffer::try_new(faer::dyn_stack::StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
    ]))
    .map_err(|_| oom())?;
    let stack = MemStack::new(&mut mem);
    let matrix = SparseColMatRef::new(symbolic_mat, &values);
    symbolic
        .factorize_numeric_llt(
            &mut factor,
            matrix,
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .map_err(|_| singular("a Cholesky pivot is not positive".into()))?;
    let pivot = min_pivot(&symbolic, &factor);
    if !(pivot >= MIN_PIVOT) {
        return Err(singular(format!(
            "a Cholesky pivot is {pivot:.1e} of its diagonal, below {MIN_PIVOT:.0e}"
        )));
    }
    for k in 0..n {
        rhs[k] *= scale[k];
    }
    LltRef::new(&symbolic, &factor).solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut rhs, n, 1),
        Par::Seq,
        stack,
    );
    for k in 0..n {
        rhs[k] *= scale[k];
    }

    let mut fit = Fit {
        origin,
        inv_spacing,
        cells,
        coef: rhs,
        info: FitInfo {
            samples: points.len(),
            knot_box: [
                origin,
                [origin[0] + count[0] * knot_spacing, origin[1] + count[1] * knot_spacing],
            ],
            cells,
            unknowns: n,
            rms_residual: 0.0,
            max_residual: 0.0,
        },
    };
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for p in points {
        let r = fit.eval(p[0], p[1], 0.0).h - p[2];
        sum += r * r;
        max = max.max(r.abs());
    }
    fit.info.rms_residual = (sum / n_points).sqrt();
    fit.info.max_residual = max;
    Ok(fit)
}

/// The smallest pivot L_kk² of the factor `values` (the scaled matrix has
/// a unit diagonal, so each is the fraction of its diagonal that the
/// elimination left).
fn min_pivot(symbolic: &SymbolicCholesky<usize>, values: &[f64]) -> f64 {
    let mut min = f64::INFINITY;
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            // The diagonal comes first in each column of a simplicial factor.
            let ptr = s.col_ptr();
            for k in 0..s.ncols() {
                let l = values[ptr[k]];
                min = min.min(l * l);
            }
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            // Each supernode's block starts with its dense diagonal block.
            let factor = SupernodalLltRef::new(s, values);
            for sn in 0..s.n_supernodes() {
                let block = factor.supernode(sn).val();
                for k in 0..block.ncols() {
                    let l = block[(k, k)];
                    min = min.min(l * l);
                }
            }
        }
    }
    min
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::Waves;
    use crate::surface::testing::check_derivatives;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `f` sampled every `step` m over [−half, half]², plus seeded Gaussian
    /// noise of standard deviation `noise` (m).
    fn sampled(
        f: impl Fn(f64, f64) -> f64,
        half: f64,
        step: f64,
        noise: f64,
        seed: u64,
    ) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = (2.0 * half / step).round() as usize;
        let mut s = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (-half + step * i as f64, -half + step * j as f64);
                // Box-Muller.
                let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                s.push([x, y, f(x, y) + noise * g]);
            }
        }
        s
    }

    /// RMS and max over [−half, half]² (step 2 cm) of |h − h_true| and of
    /// |∇h − ∇h_true|.
    fn errors(s: &dyn HeightSurface, truth: &dyn HeightSurface, half: f64) -> [f64; 4] {
        let n = (2.0 * half / 0.02).round() as usize;
        let (mut sh, mut mh, mut sg, mut mg) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (-half + 0.02 * i as f64, -half + 0.02 * j as f64);
                let (p, q) = (s.eval(x, y), truth.eval(x, y));
                let eh = (p.h - q.h).abs();
                let eg = (p.hx - q.hx).hypot(p.hy - q.hy);
                sh += eh * eh;
                sg += eg * eg;
                mh = mh.max(eh);
                mg = mg.max(eg);
            }
        }
        let m = ((n + 1) * (n + 1)) as f64;
        [(sh / m).sqrt(), mh, (sg / m).sqrt(), mg]
    }

    /// The piece of cell `cell` of the spline (its polynomial, continued
    /// past the cell's edges), at (x, y).
    fn piece(f: &Fitted, x: f64, y: f64, cell: [usize; 2]) -> SurfacePoint {
        let (u, v) = f.fit.knot_units(x, y);
        let wx = (cell[0], basis(u - cell[0] as f64));
        let wy = (cell[1], basis(v - cell[1] as f64));
        f.fit.point(f.fit.combine(wx, wy), f.z0)
    }

    fn close(a: SurfacePoint, b: SurfacePoint, tol: f64) -> bool {
        let d = [a.h - b.h, a.hx - b.hx, a.hy - b.hy, a.hxx - b.hxx, a.hxy - b.hxy, a.hyy - b.hyy];
        d.iter().all(|e| e.abs() <= tol)
    }

    fn noisy_waves() -> (Fitted, Waves) {
        let w = Waves::default();
        let s = sampled(|x, y| w.height(x, y), 1.0, 0.05, 0.002, 3);
        (Fitted::from_samples(s, 0.1, 1e-5, 0.0).unwrap(), w)
    }

    fn temp_file(name: &str, text: &str) -> String {
        let p =
            std::env::temp_dir().join(format!("pointfoot-fitted-{}-{name}", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    }

    fn build(params: serde_json::Value) -> Result<Box<dyn HeightSurface>, PluginError> {
        crate::SURFACES.build(&crate::PluginSpec::with_params("fitted", params))
    }

    /// The penalty does not see planes: noise-free samples of a plane, at
    /// scattered positions, give the plane back (inside the knot box and,
    /// through the linear continuation, outside it) at any smoothness.
    #[test]
    fn reproduces_planes() {
        let plane = |x: f64, y: f64| 0.8 + 0.12 * x - 0.07 * y;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let samples: Vec<[f64; 3]> = (0..300)
            .map(|_| {
                let (x, y) = (rng.random_range(-1.0..1.3), rng.random_range(-0.7..0.9));
                [x, y, plane(x, y)]
            })
            .collect();
        for lambda in [1e-7, 1e-5, 1e-2, 10.0] {
            let f = Fitted::from_samples(samples.clone(), 0.1, lambda, 0.0).unwrap();
            for &(x, y) in
                &[(0.0, 0.0), (-0.93, 0.81), (1.25, -0.66), (0.31, 0.02), (3.0, -2.0), (-4.0, 0.3)]
            {
                let p = f.eval(x, y);
                assert!(
                    (p.h - plane(x, y)).abs() < 1e-9,
                    "λ {lambda} at ({x}, {y}): {}",
                    p.h - plane(x, y)
                );
                assert!(
                    (p.hx - 0.12).abs() < 1e-9 && (p.hy + 0.07).abs() < 1e-9,
                    "λ {lambda}: {p:?}"
                );
                assert!(
                    p.hxx.abs() < 1e-8 && p.hxy.abs() < 1e-8 && p.hyy.abs() < 1e-8,
                    "λ {lambda}: {p:?}"
                );
            }
            assert!(f.info().max_residual < 1e-9);
        }
    }

    /// The error table of plugins/README.md: the default `waves` (3 cm,
    /// 3 rad/m) sampled every 5 cm over [−2, 2]² (6561 samples), seeded
    /// Gaussian noise, 0.1 m knots (1849 coefficients); errors over
    /// [−1.8, 1.8]² every 2 cm. Columns: noise (mm), λ (m⁴), then RMS and
    /// max of |h − h_true| (mm) and of |∇h − ∇h_true| (m/m). Each bound is
    /// the measured value plus 20 %.
    ///
    /// ```text
    /// noise  λ      h RMS  h max   ∇h RMS  ∇h max
    /// 0      0      0.000  0.001   0.0000  0.0000
    /// 0      1e-7   0.001  0.010   0.0000  0.0002
    /// 0      1e-6   0.005  0.012   0.0000  0.0002
    /// 0      1e-5   0.057  0.223   0.0003  0.0017
    /// 0      1e-4   0.577  1.587   0.0026  0.0077
    /// 0      1e-3   3.876  7.838   0.0178  0.0381
    /// 2      0      0.959  4.173   0.0248  0.0773
    /// 2      1e-7   0.771  2.800   0.0163  0.0464
    /// 2      1e-6   0.568  2.052   0.0093  0.0271
    /// 2      1e-5   0.383  1.367   0.0042  0.0119
    /// 2      1e-4   0.642  1.895   0.0032  0.0083
    /// 2      1e-3   3.899  7.973   0.0179  0.0382
    /// 5      0      2.398  10.433  0.0621  0.1933
    /// 5      1e-7   1.926  7.005   0.0407  0.1160
    /// 5      1e-6   1.420  5.128   0.0232  0.0677
    /// 5      1e-5   0.942  3.411   0.0105  0.0298
    /// 5      1e-4   0.847  2.745   0.0050  0.0141
    /// 5      1e-3   3.941  8.226   0.0180  0.0384
    /// ```
    ///
    /// Without noise the error is the penalty's bias, growing with λ as
    /// 1/(1 + λ|k|⁴) predicts (0.3 % of the wave at 1e-5, 3 % at 1e-4, 24 %
    /// at 1e-3); with noise, small λ passes it through (the spline alone
    /// averages about four samples per coefficient) and the best λ moves up
    /// with the noise: 1e-5 for h at 2 mm, 1e-4 at 5 mm, 1e-4 for ∇h.
    #[test]
    fn waves_fit_error_against_noise_and_smoothness() {
        const LAMBDAS: [f64; 6] = [0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3];
        const TABLE: [[[f64; 4]; 6]; 3] = [
            [
                [0.000, 0.001, 0.0000, 0.0000],
                [0.001, 0.010, 0.0000, 0.0002],
                [0.005, 0.012, 0.0000, 0.0002],
                [0.057, 0.223, 0.0003, 0.0017],
                [0.577, 1.587, 0.0026, 0.0077],
                [3.876, 7.838, 0.0178, 0.0381],
            ],
            [
                [0.959, 4.173, 0.0248, 0.0773],
                [0.771, 2.800, 0.0163, 0.0464],
                [0.568, 2.052, 0.0093, 0.0271],
                [0.383, 1.367, 0.0042, 0.0119],
                [0.642, 1.895, 0.0032, 0.0083],
                [3.899, 7.973, 0.0179, 0.0382],
            ],
            [
                [2.398, 10.433, 0.0621, 0.1933],
                [1.926, 7.005, 0.0407, 0.1160],
                [1.420, 5.128, 0.0232, 0.0677],
                [0.942, 3.411, 0.0105, 0.0298],
                [0.847, 2.745, 0.0050, 0.0141],
                [3.941, 8.226, 0.0180, 0.0384],
            ],
        ];
        let w = Waves::default();
        let mut measured = [[[0.0; 4]; 6]; 3];
        for (a, noise) in [0.0, 0.002, 0.005].into_iter().enumerate() {
            let s = sampled(|x, y| w.height(x, y), 2.0, 0.05, noise, 7);
            for (b, lambda) in LAMBDAS.into_iter().enumerate() {
                let f = Fitted::from_samples(s.clone(), 0.1, lambda, 0.0).unwrap();
                assert_eq!(f.info().unknowns, 43 * 43);
                let [hr, hm, gr, gm] = errors(&f, &w, 1.8);
                let e = [hr * 1e3, hm * 1e3, gr, gm];
                println!(
                    "noise {:.0} mm, λ {lambda:.0e}: h {:.3} {:.3} mm, ∇h {:.4} {:.4}",
                    noise * 1e3,
                    e[0],
                    e[1],
                    e[2],
                    e[3]
                );
                for c in 0..4 {
                    let bound = 1.2 * TABLE[a][b][c] + if c < 2 { 0.002 } else { 0.0001 };
                    assert!(
                        e[c] <= bound,
                        "noise {noise} λ {lambda} column {c}: {} > {bound}",
                        e[c]
                    );
                }
                measured[a][b] = e;
            }
        }
        for b in 0..6 {
            // More noise, more error, at every λ.
            assert!(measured[0][b][0] < measured[1][b][0] && measured[1][b][0] < measured[2][b][0]);
        }
        for b in 1..6 {
            // Without noise: the bias grows with λ.
            assert!(measured[0][b - 1][0] < measured[0][b][0]);
        }
        // With noise: a λ inside the range beats both ends (variance at
        // small λ, bias at large λ), for h and for ∇h.
        for a in 1..3 {
            for c in [0, 2] {
                let best = (0..6).min_by(|&i, &j| measured[a][i][c].total_cmp(&measured[a][j][c]));
                assert!(matches!(best, Some(3 | 4)), "noise row {a} column {c}: best λ {best:?}");
            }
        }
    }

    /// Off the knot lines to 1e-6 (relative); on them to 1e-5, because the
    /// central differences (1e-5 m) straddle a jump of the third derivative.
    #[test]
    fn derivatives_match_finite_differences() {
        let (f, _) = noisy_waves();
        let [[x0, y0], [x1, y1]] = f.info().knot_box;
        for &(x, y) in &[
            (0.037, 0.021),
            (0.37, -0.21),
            (-0.61, 0.83),
            (x0 + 0.013, y1 - 0.02),
            // Outside, beyond each edge and a corner.
            (x0 - 0.3, 0.23),
            (x1 + 0.4, -0.51),
            (0.11, y0 - 0.25),
            (-0.22, y1 + 0.1),
            (x1 + 0.2, y1 + 0.3),
        ] {
            check_derivatives(&f, x, y, 1e-6);
        }
        // On a knot line along y (x = −1 + 13 · 0.1) and at a knot point.
        for &(x, y) in &[(0.3, 0.55), (0.0, 0.0)] {
            check_derivatives(&f, x, y, 1e-5);
        }
    }

    /// C² across every interior knot line: the pieces on either side agree
    /// in h, ∇h and the Hessian at the line; and evaluations 1e-9 m either
    /// side agree in h and ∇h to 1e-9.
    #[test]
    fn c2_across_knot_lines() {
        let (f, _) = noisy_waves();
        let [[x0, y0], _] = f.info().knot_box;
        let [cx, cy] = f.info().cells;
        let d = 0.1;
        let e = 1e-9;
        for m in 1..cx {
            let x = x0 + m as f64 * d;
            for &frac in &[0.13, 0.5, 0.91] {
                let j = (m * 7) % cy;
                let y = y0 + (j as f64 + frac) * d;
                let (l, r) = (piece(&f, x, y, [m - 1, j]), piece(&f, x, y, [m, j]));
                assert!(close(l, r, 1e-9), "x knot {m}: {l:?} vs {r:?}");
                let (l, r) = (f.eval(x - e, y), f.eval(x + e, y));
                assert!(
                    (l.h - r.h).abs() < 1e-9
                        && (l.hx - r.hx).abs() < 1e-9
                        && (l.hy - r.hy).abs() < 1e-9
                );
            }
        }
        for m in 1..cy {
            let y = y0 + m as f64 * d;
            let i = (m * 5) % cx;
            let x = x0 + (i as f64 + 0.37) * d;
            let (l, r) = (piece(&f, x, y, [i, m - 1]), piece(&f, x, y, [i, m]));
            assert!(close(l, r, 1e-9), "y knot {m}: {l:?} vs {r:?}");
            let (l, r) = (f.eval(x, y - e), f.eval(x, y + e));
            assert!(
                (l.h - r.h).abs() < 1e-9
                    && (l.hx - r.hx).abs() < 1e-9
                    && (l.hy - r.hy).abs() < 1e-9
            );
        }
        // The knot lines cross: the four pieces at a knot point agree.
        let (x, y) = (x0 + 4.0 * d, y0 + 9.0 * d);
        let p = piece(&f, x, y, [4, 9]);
        for c in [[3, 8], [3, 9], [4, 8]] {
            assert!(close(p, piece(&f, x, y, c), 1e-9));
        }
    }

    /// At the knot box's edge h and ∇h are continuous and the surface goes
    /// on linearly along the outward normal, with that axis's second
    /// derivative 0.
    #[test]
    fn c1_at_the_box_edge_and_linear_outside() {
        let (f, _) = noisy_waves();
        let [[x0, y0], [x1, y1]] = f.info().knot_box;
        let e = 1e-9;
        for &(x, y, dx, dy) in &[
            (x1, 0.23, 1.0, 0.0),
            (x0, -0.41, -1.0, 0.0),
            (0.17, y1, 0.0, 1.0),
            (-0.66, y0, 0.0, -1.0),
        ] {
            let (inside, outside) =
                (f.eval(x - e * dx, y - e * dy), f.eval(x + e * dx, y + e * dy));
            assert!((inside.h - outside.h).abs() < 1e-9, "h at ({x}, {y})");
            assert!((inside.hx - outside.hx).abs() < 1e-9 && (inside.hy - outside.hy).abs() < 1e-9);
            let edge = f.eval(x, y);
            let normal_slope = edge.hx * dx + edge.hy * dy;
            for t in [0.01, 0.3, 2.0] {
                let p = f.eval(x + t * dx, y + t * dy);
                assert!((p.h - (edge.h + normal_slope * t)).abs() < 1e-12, "linear at {t}");
                assert!(((p.hx * dx + p.hy * dy) - normal_slope).abs() < 1e-12);
                let normal_curvature = p.hxx * dx * dx + p.hyy * dy * dy;
                assert_eq!(normal_curvature, 0.0);
            }
        }
    }

    /// The default (no samples, no file) is a flat ground at 0.85 m; z0 is
    /// added; `info` describes the fit.
    #[test]
    fn default_is_flat_and_z0_raises_it() {
        let s = build(serde_json::Value::Null).unwrap();
        for &(x, y) in &[(0.0, 0.0), (0.7, -0.4), (5.0, 5.0)] {
            let p = s.eval(x, y);
            // 9 samples for 529 coefficients: exact up to the rounding of a
            // weakly penalized system (1e-12 here).
            assert!((p.h - 0.85).abs() < 1e-9 && p.hx.abs() < 1e-9 && p.hy.abs() < 1e-9, "{p:?}");
        }
        let raised = build(json!({"z0": 0.1})).unwrap();
        assert!((raised.height(0.3, 0.2) - 0.95).abs() < 1e-9);
        assert_eq!(raised.height(0.3, 0.2) - 0.1, s.height(0.3, 0.2));
        // Unprepared, the struct is the same flat ground.
        assert!((Fitted::default().height(0.4, 0.1) - 0.85).abs() < 1e-12);
        let f = Fitted::from_samples(default_samples(), 0.1, 1e-5, 0.0).unwrap();
        let info = *f.info();
        assert_eq!((info.samples, info.cells, info.unknowns), (9, [20, 20], 23 * 23));
        assert_eq!(info.knot_box, [[-1.0, -1.0], [1.0, 1.0]]);
        assert!(format!("{f:?}").len() < 400, "{f:?}");
    }

    /// A file with comments, blank lines, commas and spaces gives the same
    /// surface as the same samples inline; the scenario's way of filling
    /// defaults (every field present, `samples` empty) builds from a file.
    #[test]
    fn file_samples_equal_inline_samples() {
        let (w, inline) =
            (Waves::default(), sampled(|x, y| Waves::default().height(x, y), 0.5, 0.1, 0.0, 1));
        let mut text = String::from("# x y z, metres\n\n");
        for (k, p) in inline.iter().enumerate() {
            if k % 2 == 0 {
                text.push_str(&format!("{:?} {:?}\t{:?}  # sample {k}\n", p[0], p[1], p[2]));
            } else {
                text.push_str(&format!(" {:?}, {:?},{:?}\n", p[0], p[1], p[2]));
            }
        }
        let path = temp_file("ok.txt", &text);
        let rows: Vec<Vec<f64>> = inline.iter().map(|p| p.to_vec()).collect();
        let from_file = build(json!({"file": path, "samples": [], "knot_spacing": 0.1, "smoothness": 1e-5, "z0": 0.0})).unwrap();
        let from_inline = build(json!({"samples": rows})).unwrap();
        for &(x, y) in &[(0.1, 0.2), (-0.33, 0.41), (0.9, -0.9)] {
            assert_eq!(from_file.eval(x, y), from_inline.eval(x, y));
        }
        assert!((from_inline.height(0.1, 0.2) - w.height(0.1, 0.2)).abs() < 1e-3);
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn bad_files_are_named_with_the_line() {
        let cases = [
            ("short.txt", "0 0 1\n# fine\n0.1 0.2\n", "line 3", "expected 3 numbers"),
            ("word.txt", "0 0 1\n1 0 1\n0 1 abc\n", "line 3", "z is not a number"),
            ("nan.txt", "0 0 1\n\n1 0 NaN\n0 1 1\n", "line 3", "not finite"),
            ("inf.txt", "0,0,1\n1,inf,1\n", "line 2", "not finite"),
            ("far.txt", "0 0 1\n1 0 1\n0 1 2e7\n", "line 3", "beyond"),
            ("mixed.txt", "0 0 1\n1, 0 1\n", "line 2", "expected 3 numbers"),
        ];
        for (name, text, line, reason) in cases {
            let path = temp_file(name, text);
            let e = build(json!({"file": path})).unwrap_err().to_string();
            assert!(e.contains("`file`") && e.contains(line) && e.contains(reason), "{name}: {e}");
            std::fs::remove_file(path).ok();
        }
        let e = build(json!({"file": "/nonexistent/terrain.txt"})).unwrap_err().to_string();
        assert!(
            e.contains("`file`") && e.contains("cannot read `/nonexistent/terrain.txt`"),
            "{e}"
        );
        let path = temp_file("empty.txt", "# nothing\n");
        let e = build(json!({"file": path})).unwrap_err().to_string();
        assert!(e.contains("`file`") && e.contains("0 distinct"), "{e}");
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn bad_parameters_are_named() {
        let path = temp_file("both.txt", "0 0 0\n1 0 0\n0 1 0\n");
        let e = build(json!({"file": path, "samples": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`file`") && e.contains("not both"), "{e}");
        std::fs::remove_file(path).ok();
        let e = build(json!({"file": 3})).unwrap_err().to_string();
        assert!(e.contains("`file`") && e.contains("string"), "{e}");
        let e = build(json!({"samples": [[0, 0], [1, 0], [0, 1]]})).unwrap_err().to_string();
        assert!(e.contains("`samples[0]`") && e.contains("3 numbers"), "{e}");
        let e =
            build(json!({"samples": [[0, 0, 1], [0, 0, 2], [1, 0, 1]]})).unwrap_err().to_string();
        assert!(e.contains("`samples`") && e.contains("2 distinct"), "{e}");
        let e = build(json!({"samples": [[0.5, 0, 1], [0.5, 1, 2], [0.5, 2, 1]]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`samples`") && e.contains("zero width along x"), "{e}");
        let e = build(json!({"samples": [[0, 0, 1], [1, 1, 2], [2, 2, 1], [3, 3, 0]]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`samples`") && e.contains("one line"), "{e}");
        let e = build(json!({"knot_spacing": 0.001})).unwrap_err().to_string();
        assert!(
            e.contains("`knot_spacing`") && e.contains("4012009") && e.contains("250000"),
            "{e}"
        );
        let e = build(json!({"smoothness": -1.0})).unwrap_err().to_string();
        assert!(e.contains("`smoothness`") && e.contains("outside"), "{e}");
        let e = build(json!({"knot_spacing": 0.0})).unwrap_err().to_string();
        assert!(e.contains("`knot_spacing`"), "{e}");
        let e = build(json!({"knots": 3})).unwrap_err().to_string();
        assert!(e.contains("`knots`"), "{e}");
        // The constructor checks the same.
        let mut s = default_samples();
        s[4][2] = f64::NAN;
        let e = Fitted::from_samples(s, 0.1, 1e-5, 0.0).unwrap_err().to_string();
        assert!(e.contains("`samples`") && e.contains("sample 4"), "{e}");
        let mut s = default_samples();
        s[2][0] = 1e300;
        let e = Fitted::from_samples(s, 0.1, 1e-5, 0.0).unwrap_err().to_string();
        assert!(e.contains("`samples`") && e.contains("sample 2") && e.contains("beyond"), "{e}");
        let e = Fitted::from_samples(default_samples(), 0.0, 1e-5, 0.0).unwrap_err().to_string();
        assert!(e.contains("`knot_spacing`") && e.contains("outside"), "{e}");
        let e = Fitted::from_samples(default_samples(), f64::INFINITY, 1e-5, 0.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`knot_spacing`"), "{e}");
        let e =
            Fitted::from_samples(default_samples(), 0.1, f64::NAN, 0.0).unwrap_err().to_string();
        assert!(e.contains("`smoothness`"), "{e}");
    }

    /// With smoothness 0 the fit needs samples in every knot cell: 9
    /// samples cannot set 529 (or 25) coefficients, and the error says so;
    /// 5 cm samples on 0.1 m knots can.
    #[test]
    fn singular_fits_are_refused() {
        let e = build(json!({"smoothness": 0.0})).unwrap_err().to_string();
        assert!(e.contains("`smoothness`") && e.contains("singular"), "{e}");
        // Every coefficient has weight, but 9 samples for 25 coefficients:
        // the pivot check refuses it.
        let e = build(json!({"smoothness": 0.0, "knot_spacing": 1.0})).unwrap_err().to_string();
        assert!(e.contains("`smoothness`") && e.contains("singular") && e.contains("pivot"), "{e}");
        let w = Waves::default();
        let s = sampled(|x, y| w.height(x, y), 0.5, 0.05, 0.0, 1);
        let f = Fitted::from_samples(s, 0.1, 0.0, 0.0).unwrap();
        assert!(f.info().rms_residual < 1e-5);
    }
}
