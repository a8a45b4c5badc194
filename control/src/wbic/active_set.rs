//! A small dense QP solver: the dual active-set method of Goldfarb and
//! Idnani (1983), the method of `quadprog`, for
//!
//! `min ½ xᵀ G x + qᵀ x` s.t. `aᵢᵀ x = bᵢ` (the first `meq` rows) and
//! `aᵢᵀ x ≤ bᵢ` (the rest), with `G` symmetric positive definite.
//!
//! It starts from the unconstrained minimum (on the equalities) and adds the
//! most violated constraint until none is, dropping any whose multiplier
//! would turn negative. Each iteration solves the working set's equations
//! anew from one Cholesky factor of `G` (`Y = L⁻¹ Aᵀ`, `M = Y_Wᵀ Y_W`):
//! at 18 unknowns and a handful of active rows that is a few thousand
//! flops, and there is no factor update to lose accuracy in. Fixed-size
//! arrays: nothing allocates.
//!
//! The contact-force QP of `wbic` rarely has more than two active
//! inequalities, so a solve is the unconstrained step and one or two
//! additions.

/// Unknowns.
pub const N: usize = 18;
/// Rows (equalities and inequalities).
pub const M: usize = 40;

/// Why a solve gave no answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ActiveSetError {
    #[error("G is not positive definite")]
    NotPositiveDefinite,
    #[error("the constraints are infeasible")]
    Infeasible,
    #[error("no convergence in {0} iterations")]
    MaxIterations(usize),
    #[error("the equality rows are linearly dependent")]
    DependentEqualities,
}

/// The solution and how it was reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSetSolution {
    pub x: [f64; N],
    /// Multipliers, one per row (zero for an inactive inequality).
    pub multipliers: [f64; M],
    pub iterations: usize,
    pub active: usize,
}

/// Work space of one solver.
#[derive(Debug, Clone)]
pub struct ActiveSet {
    /// Cholesky factor of G (lower).
    l: [[f64; N]; N],
    /// `Y = L⁻¹ Aᵀ`, one row of `A` per entry.
    y: [[f64; N]; M],
    /// `L⁻¹ q`.
    lq: [f64; N],
    working: [usize; N],
    /// Relative tolerance on a violation, on the row's scale.
    pub tolerance: f64,
}

impl Default for ActiveSet {
    fn default() -> Self {
        ActiveSet {
            l: [[0.0; N]; N],
            y: [[0.0; N]; M],
            lq: [0.0; N],
            working: [0; N],
            tolerance: 1e-10,
        }
    }
}

/// `L⁻ᵀ v` for the lower factor `l` (back substitution).
fn solve_lt(l: &[[f64; N]; N], v: &[f64; N], n: usize) -> [f64; N] {
    let mut x = [0.0; N];
    for i in (0..n).rev() {
        let mut s = v[i];
        for k in i + 1..n {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

/// `L⁻¹ v` (forward substitution).
fn solve_l(l: &[[f64; N]; N], v: &[f64], n: usize) -> [f64; N] {
    let mut x = [0.0; N];
    for i in 0..n {
        let mut s = v[i];
        for k in 0..i {
            s -= l[i][k] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

fn dot(a: &[f64; N], b: &[f64; N], n: usize) -> f64 {
    (0..n).map(|k| a[k] * b[k]).sum()
}

/// Solves the `k × k` SPD system `S u = r` in place by Cholesky; `false` if
/// `S` is not positive definite.
fn chol_solve(s: &mut [[f64; N]; N], r: &mut [f64; N], k: usize) -> bool {
    for j in 0..k {
        let mut d = s[j][j];
        for p in 0..j {
            d -= s[j][p] * s[j][p];
        }
        if !(d > 1e-14 * (1.0 + s[j][j].abs())) {
            return false;
        }
        let d = d.sqrt();
        s[j][j] = d;
        for i in j + 1..k {
            let mut v = s[i][j];
            for p in 0..j {
                v -= s[i][p] * s[j][p];
            }
            s[i][j] = v / d;
        }
    }
    for i in 0..k {
        let mut v = r[i];
        for p in 0..i {
            v -= s[i][p] * r[p];
        }
        r[i] = v / s[i][i];
    }
    for i in (0..k).rev() {
        let mut v = r[i];
        for p in i + 1..k {
            v -= s[p][i] * r[p];
        }
        r[i] = v / s[i][i];
    }
    true
}

impl ActiveSet {
    /// Solves the QP: `g` is `n × n` (its lower triangle is read), `a` has
    /// `m` rows of length `n`, the first `meq` of them equalities.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        n: usize,
        g: &[[f64; N]; N],
        q: &[f64; N],
        m: usize,
        a: &[[f64; N]; M],
        b: &[f64; M],
        meq: usize,
    ) -> Result<ActiveSetSolution, ActiveSetError> {
        assert!(n <= N && m <= M && meq <= m.min(n));
        // G = L Lᵀ.
        for j in 0..n {
            let mut d = g[j][j];
            for k in 0..j {
                d -= self.l[j][k] * self.l[j][k];
            }
            if !(d > 0.0) {
                return Err(ActiveSetError::NotPositiveDefinite);
            }
            let d = d.sqrt();
            self.l[j][j] = d;
            for i in j + 1..n {
                let mut v = g[i][j];
                for k in 0..j {
                    v -= self.l[i][k] * self.l[j][k];
                }
                self.l[i][j] = v / d;
            }
            for i in 0..j {
                self.l[i][j] = 0.0;
            }
        }
        for r in 0..m {
            self.y[r] = solve_l(&self.l, &a[r], n);
        }
        self.lq = solve_l(&self.l, q, n);
        let scale: [f64; M] = std::array::from_fn(|r| {
            if r < m { 1.0 + (0..n).map(|k| a[r][k].abs()).fold(b[r].abs(), f64::max) } else { 1.0 }
        });

        // Working set: the equalities first; (W, u_W) and the constraint
        // being added, p, with its multiplier u_p.
        let mut nw = 0;
        for r in 0..meq {
            self.working[nw] = r;
            nw += 1;
        }
        let mut u_p = 0.0;
        let mut adding: Option<usize> = None;
        let mut multipliers = [0.0; M];
        let max_iterations = 3 * m + 10;
        for iteration in 0..max_iterations {
            // u_W from A_W x = b_W with x = −L⁻ᵀ (L⁻¹q + Y_W u_W + Y_p u_p).
            let (u_w, x) = self.stationary(n, nw, adding.map(|p| (p, u_p)), b)?;
            if adding.is_none() {
                // Most violated inequality, if any.
                let mut worst = None;
                let mut worst_v = 0.0;
                for r in meq..m {
                    if self.working[..nw].contains(&r) {
                        continue;
                    }
                    let v = (0..n).map(|k| a[r][k] * x[k]).sum::<f64>() - b[r];
                    let rel = v / scale[r];
                    if rel > self.tolerance && rel > worst_v {
                        worst_v = rel;
                        worst = Some(r);
                    }
                }
                match worst {
                    None => {
                        for (i, &r) in self.working[..nw].iter().enumerate() {
                            multipliers[r] = u_w[i];
                        }
                        return Ok(ActiveSetSolution {
                            x,
                            multipliers,
                            iterations: iteration,
                            active: nw - meq,
                        });
                    }
                    Some(p) => {
                        adding = Some(p);
                        u_p = 0.0;
                    }
                }
            }
            let p = adding.unwrap_or_default();
            let s_p = (0..n).map(|k| a[p][k] * x[k]).sum::<f64>() - b[p];
            // r = M⁻¹ Y_Wᵀ Y_p, z' = Y_p − Y_W r (z = L⁻ᵀ z').
            let mut r = [0.0; N];
            for i in 0..nw {
                r[i] = dot(&self.y[self.working[i]], &self.y[p], n);
            }
            self.working_solve(n, nw, &mut r)?;
            let mut zp = self.y[p];
            for i in 0..nw {
                let yi = &self.y[self.working[i]];
                for k in 0..n {
                    zp[k] -= r[i] * yi[k];
                }
            }
            // a_pᵀ z = z'ᵀ z'.
            let curvature = dot(&zp, &zp, n);
            let t_full = if curvature > 1e-14 * (1.0 + dot(&self.y[p], &self.y[p], n)) {
                Some(s_p / curvature)
            } else {
                None
            };
            // Dual feasibility: u_j − t r_j ≥ 0 for the inequalities in W.
            let mut t_partial = f64::INFINITY;
            let mut drop = None;
            for i in 0..nw {
                if self.working[i] >= meq && r[i] > 0.0 {
                    let t = u_w[i] / r[i];
                    if t < t_partial {
                        t_partial = t;
                        drop = Some(i);
                    }
                }
            }
            match (t_full, drop) {
                (None, None) => return Err(ActiveSetError::Infeasible),
                (Some(t), _) if t <= t_partial => {
                    // Full step: p joins the working set.
                    if nw >= n {
                        return Err(ActiveSetError::Infeasible);
                    }
                    self.working[nw] = p;
                    nw += 1;
                    adding = None;
                    let _ = t;
                }
                (_, Some(i)) => {
                    // Partial step: the constraint whose multiplier hits zero leaves.
                    u_p += t_partial;
                    for k in i..nw - 1 {
                        self.working[k] = self.working[k + 1];
                    }
                    nw -= 1;
                }
                (Some(_), None) => {
                    unreachable!("a full step is taken when no multiplier limits it")
                }
            }
        }
        Err(ActiveSetError::MaxIterations(max_iterations))
    }

    /// Solves `M u = rhs` in place, `M = Y_Wᵀ Y_W` the working set's Gram
    /// matrix (`A_W G⁻¹ A_Wᵀ`).
    fn working_solve(&self, n: usize, nw: usize, rhs: &mut [f64; N]) -> Result<(), ActiveSetError> {
        let mut mm = [[0.0; N]; N];
        for i in 0..nw {
            let yi = &self.y[self.working[i]];
            for j in 0..=i {
                mm[i][j] = dot(yi, &self.y[self.working[j]], n);
            }
        }
        if nw > 0 && !chol_solve(&mut mm, rhs, nw) {
            return Err(ActiveSetError::DependentEqualities);
        }
        Ok(())
    }

    /// The multipliers of the working set and the point, given the
    /// constraint being added and its multiplier so far.
    fn stationary(
        &self,
        n: usize,
        nw: usize,
        adding: Option<(usize, f64)>,
        b: &[f64; M],
    ) -> Result<([f64; N], [f64; N]), ActiveSetError> {
        // w = L⁻¹q + Y_p u_p; u_W = M⁻¹ (−Y_Wᵀ w − b_W); x = −L⁻ᵀ (w + Y_W u_W).
        let mut w = self.lq;
        if let Some((p, u)) = adding {
            for k in 0..n {
                w[k] += self.y[p][k] * u;
            }
        }
        let mut u = [0.0; N];
        for i in 0..nw {
            u[i] = -dot(&self.y[self.working[i]], &w, n) - b[self.working[i]];
        }
        self.working_solve(n, nw, &mut u)?;
        for i in 0..nw {
            let yi = &self.y[self.working[i]];
            for k in 0..n {
                w[k] += yi[k] * u[i];
            }
        }
        let mut x = solve_lt(&self.l, &w, n);
        for v in x.iter_mut().take(n) {
            *v = -*v;
        }
        Ok((u, x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the KKT conditions on random strictly convex QPs with
    /// equalities and inequalities: feasibility, stationarity,
    /// complementarity and the signs of the multipliers, to 1e-9.
    #[test]
    fn random_qps_meet_the_kkt_conditions() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut solver = ActiveSet::default();
        let (mut solved, mut with_active) = (0, 0);
        for _ in 0..300 {
            let n = 12;
            let (meq, m) = (3, 20);
            let mut r = [[0.0; N]; N];
            for i in 0..n {
                for j in 0..n {
                    r[i][j] = rnd();
                }
            }
            let mut g = [[0.0; N]; N];
            for i in 0..n {
                for j in 0..n {
                    g[i][j] = (0..n).map(|k| r[i][k] * r[j][k]).sum::<f64>();
                }
                g[i][i] += 0.5;
            }
            let q: [f64; N] = std::array::from_fn(|i| if i < n { 3.0 * rnd() } else { 0.0 });
            let mut a = [[0.0; N]; M];
            let mut b = [0.0; M];
            // Feasible by construction: rows satisfied (inequalities with slack) at x0.
            let x0: [f64; N] = std::array::from_fn(|i| if i < n { rnd() } else { 0.0 });
            for row in 0..m {
                for k in 0..n {
                    a[row][k] = rnd();
                }
                let v: f64 = (0..n).map(|k| a[row][k] * x0[k]).sum();
                b[row] = if row < meq { v } else { v + 0.5 * rnd().abs() };
            }
            let s = solver.solve(n, &g, &q, m, &a, &b, meq).expect("feasible QP");
            solved += 1;
            with_active += usize::from(s.active > 0);
            // Stationarity: G x + q + Aᵀ u = 0.
            for i in 0..n {
                let mut v = q[i];
                for k in 0..n {
                    v += g[i][k] * s.x[k];
                }
                for row in 0..m {
                    v += a[row][i] * s.multipliers[row];
                }
                assert!(v.abs() < 1e-9, "stationarity {v}");
            }
            for row in 0..m {
                let c: f64 = (0..n).map(|k| a[row][k] * s.x[k]).sum::<f64>() - b[row];
                if row < meq {
                    assert!(c.abs() < 1e-9, "equality {row}: {c}");
                } else {
                    assert!(c < 1e-9, "inequality {row} violated by {c}");
                    assert!(s.multipliers[row] >= -1e-12, "negative multiplier");
                    assert!((s.multipliers[row] * c).abs() < 1e-9, "complementarity");
                }
            }
        }
        assert_eq!(solved, 300);
        assert!(with_active > 200, "only {with_active} QPs had an active inequality");
    }

    #[test]
    fn an_infeasible_pair_is_reported() {
        let mut g = [[0.0; N]; N];
        g[0][0] = 1.0;
        let q = [0.0; N];
        let mut a = [[0.0; N]; M];
        let mut b = [0.0; M];
        // x ≤ −1 and −x ≤ −1 (x ≥ 1).
        a[0][0] = 1.0;
        b[0] = -1.0;
        a[1][0] = -1.0;
        b[1] = -1.0;
        let e = ActiveSet::default().solve(1, &g, &q, 2, &a, &b, 0).unwrap_err();
        assert_eq!(e, ActiveSetError::Infeasible);
    }
}
