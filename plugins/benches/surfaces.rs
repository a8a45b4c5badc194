//! Height-surface timings: the `fitted` surface's fit (a 4 m × 4 m map of
//! the default `waves` sampled every 5 cm, 6561 samples, on 0.1 m knots:
//! 1849 coefficients) and its `eval` beside `waves` and an 81 × 81 `grid`.
//! Figures go to plugins/README.md.
//!
//! Run: `cargo bench -p pointfoot-plugins --bench surfaces`.

use divan::{Bencher, black_box};
use pointfoot_plugins::surface::{Fitted, Waves};
use pointfoot_plugins::{HeightSurface, PluginSpec, SURFACES};
use serde_json::json;

fn main() {
    divan::main();
}

/// The default `waves` (3 cm, 3 rad/m) sampled every `step` m over
/// [−half, half]².
fn map(half: f64, step: f64) -> Vec<[f64; 3]> {
    let w = Waves::default();
    let n = (2.0 * half / step).round() as usize;
    let mut s = Vec::with_capacity((n + 1) * (n + 1));
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (-half + step * i as f64, -half + step * j as f64);
            s.push([x, y, w.height(x, y)]);
        }
    }
    s
}

/// The fit of a 4 m map at 5 cm samples, for three knot spacings.
#[divan::bench(args = [0.2, 0.1, 0.05], sample_count = 20)]
fn fit(b: Bencher, knot_spacing: f64) {
    let samples = map(2.0, 0.05);
    b.with_inputs(|| samples.clone())
        .bench_values(|s| Fitted::from_samples(s, knot_spacing, 1e-5, 0.0).unwrap());
}

fn surface(kind: &str) -> Box<dyn HeightSurface> {
    match kind {
        "fitted" => Box::new(Fitted::from_samples(map(2.0, 0.05), 0.1, 1e-5, 0.0).unwrap()),
        "waves" => SURFACES.build(&PluginSpec::new("waves")).unwrap(),
        _ => SURFACES
            .build(&PluginSpec::with_params(
                "grid",
                json!({"origin": [-2.0, -2.0], "spacing": 0.05,
                       "heights": (0..81).map(|j| (0..81).map(|i| 0.85 + 0.02 * ((i * j) % 3) as f64).collect::<Vec<_>>()).collect::<Vec<_>>()}),
            ))
            .unwrap(),
    }
}

/// 64 evals at points spread over the map (through `dyn`, as the planners
/// and the state machine call it); divide by 64 for one.
#[divan::bench(args = ["waves", "grid", "fitted"])]
fn eval_64(b: Bencher, kind: &str) {
    let s = surface(kind);
    let points: Vec<(f64, f64)> =
        (0..64).map(|k| (-1.9 + 0.059 * k as f64, 1.7 - 0.053 * k as f64)).collect();
    b.bench_local(|| {
        let mut acc = 0.0;
        for &(x, y) in black_box(&points) {
            let p = s.eval(x, y);
            acc += p.h + p.hx + p.hy + p.hxx + p.hxy + p.hyy;
        }
        acc
    });
}
