//! The speed-ups of the planners change no answer:
//!
//! - the lockstep batch integration (the Newton/Gauss-Newton Jacobian) gives,
//!   lane by lane, bit for bit the scalar reversal residual, on every surface;
//! - the vectorizable sin/cos of `waves` and `platform` (≤ 2 ulp from libm)
//!   moves `newton`'s and `qp`'s footsteps by at most 1e-12 m against the
//!   same surfaces evaluated with libm's sin/cos (written out below as they
//!   were before the change), on random requests.

mod common;

use std::f64::consts::PI;

use common::{planner, surface};
use pointfoot_plugins::pip::{self, PipError};
use pointfoot_plugins::surface::LANES;
use pointfoot_plugins::{HeightSurface, PipState, PlanRequest, Side, StepLimits, SurfacePoint};
use proptest::prelude::*;
use serde_json::json;

/// `waves` with libm's sin_cos.
#[derive(Debug)]
struct LibmWaves {
    z0: f64,
    a: f64,
    kx: f64,
    ky: f64,
    px: f64,
    py: f64,
}

impl HeightSurface for LibmWaves {
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let (sa, ca) = (self.kx * x + self.px).sin_cos();
        let (sb, cb) = (self.ky * y + self.py).sin_cos();
        let a = self.a;
        SurfacePoint {
            h: self.z0 + a * sa * sb,
            hx: a * self.kx * ca * sb,
            hy: a * self.ky * sa * cb,
            hxx: -a * self.kx * self.kx * sa * sb,
            hxy: a * self.kx * self.ky * ca * cb,
            hyy: -a * self.ky * self.ky * sa * sb,
        }
    }
}

/// `platform` with libm's sin_cos and its knots recomputed per call.
#[derive(Debug)]
struct LibmPlatform {
    z0: f64,
    rise: f64,
    unit: [f64; 2],
    start: f64,
    ramp: f64,
    top: f64,
}

impl HeightSurface for LibmPlatform {
    fn eval(&self, x: f64, y: f64) -> SurfacePoint {
        let [dx, dy] = self.unit;
        let s = dx * x + dy * y;
        let k = PI / self.ramp;
        let up_end = self.start + self.ramp;
        let down_start = up_end + self.top;
        let down_end = down_start + self.ramp;
        let r = self.rise;
        let (f, f1, f2) = if s <= self.start || s >= down_end {
            (0.0, 0.0, 0.0)
        } else if s < up_end {
            let (sn, cs) = (k * (s - self.start)).sin_cos();
            (r * (1.0 - cs) / 2.0, r * k * sn / 2.0, r * k * k * cs / 2.0)
        } else if s <= down_start {
            (r, 0.0, 0.0)
        } else {
            let (sn, cs) = (k * (s - down_start)).sin_cos();
            (r * (1.0 + cs) / 2.0, -r * k * sn / 2.0, -r * k * k * cs / 2.0)
        };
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

fn grid() -> Box<dyn HeightSurface> {
    let heights: Vec<Vec<f64>> =
        (0..9).map(|j| (0..9).map(|i| 0.85 + 0.02 * ((i * j) % 3) as f64).collect()).collect();
    surface("grid", json!({"origin": [-1.0, -1.0], "spacing": 0.25, "heights": heights}))
}

fn every_surface() -> Vec<Box<dyn HeightSurface>> {
    vec![
        surface("flat", json!({"z0": 0.85})),
        surface("plane", json!({"slope_x": 0.1, "slope_y": -0.05})),
        surface(
            "platform",
            json!({"direction": [1.0, 0.3], "start": 0.0, "ramp": 0.3, "top": 0.2}),
        ),
        surface("waves", json!({"amplitude": 0.03, "kx": 3.0, "ky": 2.0, "phase_y": 1.0})),
        grid(),
    ]
}

/// Each lane of the batch is the scalar residual bit for bit, for both
/// orders of t′x and t′y and with a lane on the far side of a ramp.
#[test]
fn batch_residual_equals_scalar_bitwise() {
    let switch = PipState::new(0.05, 0.4, -0.03, 0.2);
    let some = [[0.31, 0.02, 0.0], [0.29, 0.02, 0.01], [0.3, 0.05, -0.02], [0.6, -0.01, 0.0]];
    let feet: [[f64; 3]; LANES] =
        std::array::from_fn(|i| [some[i % 4][0] + 0.01 * i as f64, some[i % 4][1], some[i % 4][2]]);
    for s in every_surface() {
        for t in [[0.2, 0.17], [0.15, 0.25], [0.2, 0.2]] {
            for dt in [0.005, 0.0013] {
                let batch =
                    pip::reversal_velocities_batch(s.as_ref(), &feet, &switch, t, dt).unwrap();
                for i in 0..LANES {
                    let one =
                        pip::reversal_velocities(s.as_ref(), &feet[i], &switch, t, dt).unwrap();
                    assert_eq!(batch[i].map(f64::to_bits), one.map(f64::to_bits), "{s:?} lane {i}");
                }
            }
        }
    }
}

/// The baseline (SSE2) build of the batch kernel and the copy the run-time
/// dispatch picks on this CPU (AVX2 when present) return the same bits.
#[test]
fn dispatched_batch_equals_baseline_build() {
    let switch = PipState::new(0.05, 0.4, -0.03, 0.2);
    let feet: [[f64; 3]; LANES] = std::array::from_fn(|i| [0.25 + 0.01 * i as f64, 0.03, 0.0]);
    for s in every_surface() {
        // The generic kernel on `dyn HeightSurface`: compiled for the
        // baseline target, calling the surface's baseline `eval_batch`.
        let base =
            pip::reversal_velocities_batch_generic(s.as_ref(), &feet, &switch, [0.2, 0.17], 0.005)
                .unwrap();
        let fast =
            pip::reversal_velocities_batch(s.as_ref(), &feet, &switch, [0.2, 0.17], 0.005).unwrap();
        for i in 0..LANES {
            assert_eq!(base[i].map(f64::to_bits), fast[i].map(f64::to_bits), "{s:?} lane {i}");
        }
    }
}

/// One infeasible lane (foot above the CoM surface) fails the batch with
/// the typed error, as its scalar residual fails.
#[test]
fn batch_with_an_infeasible_lane_is_a_typed_error() {
    let s = surface("flat", json!({"z0": 0.85}));
    let switch = PipState::new(0.0, 0.3, 0.0, 0.1);
    let mut feet = [[0.2, 0.05, 0.0]; LANES];
    feet[2][2] = 0.9;
    let e =
        pip::reversal_velocities_batch(s.as_ref(), &feet, &switch, [0.2, 0.2], 0.005).unwrap_err();
    assert!(matches!(e, PipError::Infeasible { denominator, .. } if denominator < 0.0), "{e:?}");
    assert!(pip::reversal_velocities(s.as_ref(), &feet[2], &switch, [0.2, 0.2], 0.005).is_err());
}

fn any_request() -> impl Strategy<Value = PlanRequest> {
    (
        (-0.2..0.2f64, -1.0..1.0f64, -0.2..0.2f64, -0.6..0.6f64),
        (-0.2..0.2f64, -0.2..0.2f64),
        0.0..0.25f64,
        (0.1..0.35f64, 0.1..0.35f64),
        any::<bool>(),
    )
        .prop_map(|((x, xd, y, yd), (px, py), t, (tx, ty), left)| PlanRequest {
            state: PipState::new(x, xd, y, yd),
            stance: [px, py, 0.0],
            time_to_switch: t,
            t_reversal: Some([tx, ty]),
            swing_side: if left { Side::Left } else { Side::Right },
            limits: Some(StepLimits { step_x: [-1.0, 1.0], step_y: [-1.0, 1.0] }),
            goal: None,
            heading: 0.0,
        })
}

fn same_footstep(
    req: &PlanRequest,
    fast: &dyn HeightSurface,
    libm: &dyn HeightSurface,
) -> Result<(), TestCaseError> {
    let ground = surface("flat", json!({"z0": 0.0}));
    for kind in ["newton", "qp"] {
        let p = planner(kind, json!({}));
        let (a, b) = (p.plan(req, fast, ground.as_ref()), p.plan(req, libm, ground.as_ref()));
        let (Ok(a), Ok(b)) = (a, b) else {
            continue;
        };
        // Only converged answers are pinned down to the root; a search that
        // stalls may stall anywhere (both must agree on whether it converged
        // when the root is well-conditioned, which it is here).
        prop_assert_eq!(a.converged, b.converged, "{}: {:?} vs {:?}", kind, a, b);
        if a.converged {
            let d =
                (a.footstep[0] - b.footstep[0]).abs().max((a.footstep[1] - b.footstep[1]).abs());
            prop_assert!(d <= 1e-12, "{}: footsteps differ by {:e} m", kind, d);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn fast_trig_waves_keeps_footsteps(
        req in any_request(),
        (a, kx, ky, px, py) in (0.0..0.05f64, 0.5..5.0f64, 0.5..5.0f64, -3.0..3.0f64, -3.0..3.0f64),
    ) {
        let fast = surface("waves", json!({"amplitude": a, "kx": kx, "ky": ky, "phase_x": px, "phase_y": py}));
        let libm = LibmWaves { z0: 0.85, a, kx, ky, px, py };
        same_footstep(&req, fast.as_ref(), &libm)?;
    }

    #[test]
    fn fast_trig_platform_keeps_footsteps(
        req in any_request(),
        (rise, dx, dy, start, ramp) in (-0.1..0.1f64, 0.5..2.5f64, -1.0..1.0f64, -0.3..0.3f64, 0.1..0.5f64),
    ) {
        let fast = surface("platform", json!({"rise": rise, "direction": [dx, dy], "start": start, "ramp": ramp, "top": 0.3}));
        let n = dx.hypot(dy);
        let libm = LibmPlatform { z0: 0.85, rise, unit: [dx / n, dy / n], start, ramp, top: 0.3 };
        same_footstep(&req, fast.as_ref(), &libm)?;
    }
}
