//! Property tests over random states, surfaces and limits: no NaN ever leaves
//! a planner; converged ⇒ |residual| ≤ tolerance and the footstep is reachable.

mod common;

use common::{planner, surface};
use pointfoot_plugins::{HeightSurface, PipState, PlanRequest, Side, StepLimits};
use proptest::prelude::*;
use serde_json::json;

fn any_surface() -> impl Strategy<Value = Box<dyn HeightSurface>> {
    prop_oneof![
        (0.6..1.0f64).prop_map(|z0| surface("flat", json!({ "z0": z0 }))),
        (-0.2..0.2f64, -0.2..0.2f64).prop_map(|(a, b)| surface("plane", json!({"slope_x": a, "slope_y": b}))),
        (0.0..0.06f64, 0.5..5.0f64, 0.5..5.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(a, kx, ky, px, py)| {
            surface("waves", json!({"amplitude": a, "kx": kx, "ky": ky, "phase_x": px, "phase_y": py}))
        }),
        (-0.1..0.1f64, -1.0..1.0f64, -1.0..1.0f64, -0.5..0.5f64, 0.1..0.5f64).prop_map(|(r, dx, dy, s, ramp)| {
            surface(
                "platform",
                json!({"rise": r, "direction": [dx + 1.5, dy], "start": s, "ramp": ramp, "top": 0.3}),
            )
        }),
    ]
}

fn any_request() -> impl Strategy<Value = PlanRequest> {
    (
        (-0.2..0.2f64, -1.2..1.2f64, -0.2..0.2f64, -0.8..0.8f64),
        (-0.2..0.2f64, -0.2..0.2f64, -0.05..0.05f64),
        0.0..0.25f64,
        (0.08..0.35f64, 0.08..0.35f64),
        any::<bool>(),
        (-0.6..-0.1f64, 0.1..0.6f64, 0.0..0.1f64, 0.2..0.6f64),
    )
        .prop_map(
            |((x, xd, y, yd), (px, py, pz), t, (tx, ty), left, (xmin, xmax, ymin, ymax))| {
                PlanRequest {
                    state: PipState::new(x, xd, y, yd),
                    stance: [px, py, pz],
                    time_to_switch: t,
                    t_reversal: Some([tx, ty]),
                    swing_side: if left { Side::Left } else { Side::Right },
                    limits: Some(StepLimits { step_x: [xmin, xmax], step_y: [ymin, ymax] }),
                    goal: None,
                    heading: 0.0,
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn planners_never_emit_nan_and_converged_means_solved(
        com in any_surface(),
        req in any_request(),
    ) {
        let ground = surface("flat", json!({"z0": 0.0}));
        for kind in ["bisection", "newton", "qp"] {
            let p = planner(kind, json!({}));
            let tol = p.common().tolerance;
            let Ok(plan) = p.plan(&req, com.as_ref(), ground.as_ref()) else { continue };
            prop_assert!(plan.footstep.iter().all(|v| v.is_finite()), "{kind}: {plan:?}");
            prop_assert!(plan.residual.iter().all(|v| !v.is_nan()), "{kind}: {plan:?}");
            prop_assert!(plan.switch_state.is_finite());
            let l = req.limits.unwrap();
            let dx = plan.footstep[0] - req.stance[0];
            let lat = req.swing_side.lateral_sign() * (plan.footstep[1] - req.stance[1]);
            // Every answer, converged or not, is reachable.
            prop_assert!(dx >= l.step_x[0] - 1e-9 && dx <= l.step_x[1] + 1e-9, "{kind}: dx {dx}");
            prop_assert!(lat >= l.step_y[0] - 1e-9 && lat <= l.step_y[1] + 1e-9, "{kind}: lateral {lat}");
            if plan.converged {
                prop_assert!(plan.residual[0].abs() <= tol && plan.residual[1].abs() <= tol, "{kind}: {plan:?}");
                prop_assert!(plan.failure.is_none());
            } else {
                prop_assert!(plan.failure.is_some());
            }
        }
    }

    /// On flat ground, newton and qp agree with the closed form wherever the root is reachable.
    #[test]
    fn flat_ground_agrees_with_closed_form(req in any_request(), z0 in 0.7..1.0f64) {
        let mut req = req;
        req.limits = Some(StepLimits { step_x: [-2.0, 2.0], step_y: [-2.0, 2.0] });
        let com = surface("flat", json!({ "z0": z0 }));
        let ground = surface("flat", json!({"z0": 0.0}));
        let Ok(reference) = planner("lipm", json!({})).plan(&req, com.as_ref(), ground.as_ref()) else {
            return Ok(());
        };
        prop_assume!(reference.converged);
        for kind in ["bisection", "newton", "qp"] {
            let plan = planner(kind, json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap();
            prop_assert!(plan.converged, "{kind}: {plan:?}");
            prop_assert!((plan.footstep[0] - reference.footstep[0]).abs() < 1e-6);
            prop_assert!((plan.footstep[1] - reference.footstep[1]).abs() < 1e-6);
        }
    }
}
