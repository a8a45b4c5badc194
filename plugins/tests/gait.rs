//! The PIP-only walk: the step-to-step map's eigenvalues against the closed
//! form (BRIEF §2 item 6), and a long flat walk (experiment a).

mod common;

use common::{planner, surface};
use pointfoot_plugins::gait::{
    WalkTiming, lipm_step_eigenvalue, step_map_linearization, walk_step,
};
use pointfoot_plugins::pip::GRAVITY;
use pointfoot_plugins::{PipState, Side};
use serde_json::json;

const TIMING: WalkTiming = WalkTiming { step_time: 0.33, plan_fraction: 0.65, dt: 0.001 };

/// Numerical eigenvalues of the linearized map (newton in the loop) equal the
/// closed form −sinh(ω(T − t′))/sinh(ωt′) per axis, and two are zero.
#[test]
fn step_map_eigenvalues_match_closed_form_on_flat() {
    let com = surface("flat", json!({"z0": 0.85}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let w = (GRAVITY / 0.85).sqrt();
    for (tx, ty) in [(0.2, 0.17), (0.12, 0.25), (0.3, 0.165)] {
        let p = planner(
            "newton",
            json!({"t_reversal": [tx, ty], "dt": 0.001, "step_y": [-2.0, 2.0], "step_x": [-2.0, 2.0]}),
        );
        let ev = step_map_linearization(
            p.as_ref(),
            com.as_ref(),
            ground.as_ref(),
            [0.0, 0.0, 0.0],
            [-0.05, 0.3, 0.05, -0.1],
            Side::Left,
            &TIMING,
        )
        .unwrap()
        .eigenvalues;
        let mut got: Vec<f64> = ev.iter().map(|e| e.0).collect();
        got.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
        let mut want = vec![lipm_step_eigenvalue(w, 0.33, tx), lipm_step_eigenvalue(w, 0.33, ty)];
        want.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
        assert!(got[0].abs() < 1e-5 && got[1].abs() < 1e-5, "{got:?}");
        assert!(
            (got[2] - want[0]).abs() < 1e-5 && (got[3] - want[1]).abs() < 1e-5,
            "{got:?} vs {want:?}"
        );
        assert!(ev.iter().all(|e| e.1.abs() < 1e-6));
    }
    // The stable band is t′ > T/2.
    assert!(lipm_step_eigenvalue(w, 0.33, 0.166).abs() < 1.0);
    assert!(lipm_step_eigenvalue(w, 0.33, 0.164).abs() > 1.0);
}

/// Experiment (a): 10 000 steps on flat ground towards a goal moving at
/// 0.25 m/s, with the no-overlap width active; step length and width stay bounded.
#[test]
fn ten_thousand_flat_steps_stay_bounded() {
    let com = surface("flat", json!({"z0": 0.85}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let p = planner(
        "newton",
        json!({"t_reversal": [0.2, 0.17], "min_width": 0.08, "step_x": [-0.5, 0.5], "step_y": [0.0, 0.5],
               "goal_gain": -0.2, "goal_saturation": [0.1, 0.1]}),
    );
    let mut stance = [0.0, -0.1, 0.0];
    let mut state = PipState::new(0.0, 0.0, -0.05, 0.1);
    let mut side = Side::Left;
    let (mut max_len, mut max_width): (f64, f64) = (0.0, 0.0);
    let mut t = 0.0;
    for k in 0..10_000 {
        let goal = [0.25 * t, 0.0];
        let out = walk_step(
            p.as_ref(),
            com.as_ref(),
            ground.as_ref(),
            stance,
            state,
            side,
            Some(goal),
            &TIMING,
            t,
            |_, _| {},
        )
        .unwrap();
        let f = out.plan.footstep;
        if k > 20 {
            max_len = max_len.max((f[0] - stance[0]).abs());
            max_width = max_width.max((f[1] - stance[1]).abs());
        }
        assert!((out.switch_state.x - f[0]).abs() < 0.5, "step {k}: CoM far from the foot");
        stance = f;
        state = out.switch_state;
        side = side.other();
        t += TIMING.step_time;
    }
    assert!(max_len < 0.5 && max_width < 0.5, "length {max_len} width {max_width}");
    assert!(max_width >= 0.08 - 1e-9, "no-overlap width respected: {max_width}");
    // Tracks the moving goal: within a metre after 3300 s of walking.
    assert!((state.x - 0.25 * t).abs() < 1.0, "CoM {} goal {}", state.x, 0.25 * t);
}
