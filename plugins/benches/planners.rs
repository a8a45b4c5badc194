//! Planner × surface timings (issue 3 item 8). Targets: newton p99 ≤ 50 µs on
//! `platform` and `waves`, qp ≤ 0.5 ms. Figures go to bench/README.md.
//!
//! Run: `cargo bench -p pointfoot-plugins --bench planners`.

use divan::{Bencher, black_box};
use pointfoot_plugins::surface::LANES;
use pointfoot_plugins::{
    FootstepPlanner, HeightSurface, PLANNERS, PipState, PlanRequest, PluginSpec, SURFACES, Side,
    pip,
};
use serde_json::json;

fn main() {
    divan::main();
}

fn surface(kind: &str) -> Box<dyn HeightSurface> {
    let params = match kind {
        "flat" => json!({"z0": 0.85}),
        "plane" => json!({"slope_x": 0.1, "slope_y": -0.05}),
        "platform" => json!({"direction": [1.0, 0.0], "start": 0.0, "ramp": 0.3, "top": 0.6}),
        "waves" => json!({"amplitude": 0.03, "kx": 3.0, "ky": 3.0, "phase_y": 1.0}),
        _ => json!({"origin": [-1.0, -1.0], "spacing": 0.25,
                    "heights": (0..9).map(|j| (0..9).map(|i| 0.85 + 0.02 * ((i * j) % 3) as f64).collect::<Vec<_>>()).collect::<Vec<_>>()}),
    };
    SURFACES.build(&PluginSpec::with_params(kind, params)).unwrap()
}

fn planner(kind: &str) -> Box<dyn FootstepPlanner> {
    PLANNERS.build(&PluginSpec::new(kind)).unwrap()
}

/// The bench request (also used by bench/planner/compare.py).
pub fn request() -> PlanRequest {
    PlanRequest {
        state: PipState::new(0.02, 0.35, -0.04, 0.18),
        stance: [0.0, -0.1, 0.0],
        time_to_switch: 0.12,
        t_reversal: Some([0.2, 0.17]),
        swing_side: Side::Left,
        limits: None,
        goal: None,
        heading: 0.0,
    }
}

#[divan::bench(args = ["flat", "plane", "platform", "waves", "grid"])]
fn newton(b: Bencher, kind: &str) {
    run(b, "newton", kind);
}

#[divan::bench(args = ["flat", "plane", "platform", "waves", "grid"])]
fn qp(b: Bencher, kind: &str) {
    run(b, "qp", kind);
}

#[divan::bench(args = ["flat", "plane", "platform", "waves", "grid"])]
fn bisection(b: Bencher, kind: &str) {
    run(b, "bisection", kind);
}

#[divan::bench(args = ["flat"])]
fn lipm(b: Bencher, kind: &str) {
    run(b, "lipm", kind);
}

/// One reversal residual (40 RK4 steps at the bench request's t′ = (0.2,
/// 0.17) s and dt = 5 ms), scalar: the cost of one Newton line-search trial.
#[divan::bench(args = ["flat", "platform", "waves"])]
fn residual_scalar(b: Bencher, kind: &str) {
    let s = surface(kind);
    let switch = PipState::new(0.06, 0.38, -0.02, 0.1);
    let foot = [0.3, 0.05, 0.0];
    b.bench(|| {
        pip::reversal_velocities(s.as_ref(), black_box(&foot), &switch, [0.2, 0.17], 0.005).unwrap()
    });
}

/// The same for `LANES` feet integrated together (the Jacobian batch).
#[divan::bench(args = ["flat", "platform", "waves"])]
fn residual_batch(b: Bencher, kind: &str) {
    let s = surface(kind);
    let switch = PipState::new(0.06, 0.38, -0.02, 0.1);
    let feet: [[f64; 3]; LANES] = std::array::from_fn(|i| [0.3 + 1e-6 * i as f64, 0.05, 0.0]);
    b.bench(|| {
        pip::reversal_velocities_batch(s.as_ref(), black_box(&feet), &switch, [0.2, 0.17], 0.005)
            .unwrap()
    });
}

fn run(b: Bencher, planner_kind: &str, surface_kind: &str) {
    let s = surface(surface_kind);
    let ground = surface("flat");
    let ground = if surface_kind == "flat" {
        SURFACES.build(&PluginSpec::with_params("flat", json!({"z0": 0.0}))).unwrap()
    } else {
        drop(ground);
        SURFACES.build(&PluginSpec::with_params("flat", json!({"z0": 0.0}))).unwrap()
    };
    let p = planner(planner_kind);
    let req = request();
    b.bench(|| black_box(p.plan(black_box(&req), s.as_ref(), ground.as_ref()).unwrap()));
}
