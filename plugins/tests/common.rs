//! Shared helpers of the integration tests: builders and an independent
//! high-accuracy integrator (adaptive Dormand-Prince 5(4)) used as the oracle
//! for the RK4 planners on non-flat surfaces.

#![allow(dead_code)]

use pointfoot_plugins::pip::GRAVITY;
use pointfoot_plugins::{FootstepPlanner, HeightSurface, PLANNERS, PipState, PluginSpec, SURFACES};
use serde_json::Value;

pub fn surface(kind: &str, params: Value) -> Box<dyn HeightSurface> {
    SURFACES.build(&PluginSpec::with_params(kind, params)).unwrap()
}

pub fn planner(kind: &str, params: Value) -> Box<dyn FootstepPlanner> {
    PLANNERS.build(&PluginSpec::with_params(kind, params)).unwrap()
}

/// PIP right-hand side written out again from BRIEF §1 (not the crate's).
fn rhs(s: &dyn HeightSurface, foot: [f64; 3], y: [f64; 4]) -> [f64; 4] {
    let p = s.eval(y[0], y[2]);
    let (dx, dy) = (y[0] - foot[0], y[2] - foot[1]);
    let q = p.hxx * y[1] * y[1] + 2.0 * p.hxy * y[1] * y[3] + p.hyy * y[3] * y[3];
    let lambda = (GRAVITY + q) / (p.h - foot[2] - p.hx * dx - p.hy * dy);
    [y[1], lambda * dx, y[3], lambda * dy]
}

/// Adaptive Dormand-Prince 5(4) with a tight tolerance, stepping exactly to `t_end`.
pub fn dopri(s: &dyn HeightSurface, foot: [f64; 3], s0: PipState, t_end: f64) -> PipState {
    const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
        [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ];
    const B5: [f64; 7] =
        [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];
    const B4: [f64; 7] = [
        5179.0 / 57600.0,
        0.0,
        7571.0 / 16695.0,
        393.0 / 640.0,
        -92097.0 / 339200.0,
        187.0 / 2100.0,
        1.0 / 40.0,
    ];
    let _ = C;
    let mut y = [s0.x, s0.xd, s0.y, s0.yd];
    let mut t = 0.0;
    let mut h: f64 = 1e-3;
    while t < t_end {
        h = h.min(t_end - t);
        let mut k = [[0.0; 4]; 7];
        for i in 0..7 {
            let mut yi = y;
            for j in 0..i {
                for d in 0..4 {
                    yi[d] += h * A[i][j] * k[j][d];
                }
            }
            k[i] = rhs(s, foot, yi);
        }
        let mut y5 = y;
        let mut err: f64 = 0.0;
        for d in 0..4 {
            let mut e = 0.0;
            for i in 0..7 {
                y5[d] += h * B5[i] * k[i][d];
                e += h * (B5[i] - B4[i]) * k[i][d];
            }
            err = err.max(e.abs() / (1e-13 + 1e-12 * y5[d].abs()));
        }
        if err <= 1.0 {
            t += h;
            y = y5;
        }
        h *= (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 5.0);
    }
    PipState::new(y[0], y[1], y[2], y[3])
}
