//! Planner tests against oracles: the LIPM closed form on flat ground, an
//! independent Dormand-Prince integration elsewhere, and identities between
//! solvers (qp with ρ = 0 ≡ newton at a reachable root).

mod common;

use common::{dopri, planner, surface};
use pointfoot_plugins::planner::PlanFailure;
use pointfoot_plugins::{PipState, PlanError, PlanRequest, Side, StepLimits};
use serde_json::json;

fn request(state: PipState, stance: [f64; 3], swing: Side) -> PlanRequest {
    PlanRequest {
        state,
        stance,
        time_to_switch: 0.12,
        t_reversal: Some([0.2, 0.17]),
        swing_side: swing,
        limits: Some(StepLimits { step_x: [-0.8, 0.8], step_y: [0.0, 0.8] }),
        goal: None,
        heading: 0.0,
    }
}

fn walking_states() -> Vec<(PipState, [f64; 3], Side)> {
    vec![
        (PipState::new(0.02, 0.35, -0.04, 0.18), [0.0, -0.1, 0.0], Side::Left),
        (PipState::new(0.1, 0.6, 0.05, -0.25), [0.05, 0.12, 0.0], Side::Right),
        (PipState::new(-0.05, -0.3, 0.0, 0.3), [0.0, -0.09, 0.02], Side::Left),
        (PipState::new(1.3, 0.1, -0.8, 0.22), [1.25, -0.9, -0.03], Side::Left),
    ]
}

/// Every numerical planner matches the closed form on flat ground within 1e-6 m
/// (measured: ≤ 1e-8 m; the difference is RK4 error and the 1e-8 m/s tolerance).
#[test]
fn numerical_planners_match_lipm_on_flat() {
    let com = surface("flat", json!({"z0": 0.85}));
    for terrain_z in [0.0, 0.03] {
        let ground = surface("flat", json!({"z0": terrain_z}));
        let lipm = planner("lipm", json!({}));
        for kind in ["bisection", "newton", "qp"] {
            let p = planner(kind, json!({}));
            for (s, st, side) in walking_states() {
                let req = request(s, st, side);
                let a = lipm.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
                let b = p.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
                assert!(a.converged && b.converged, "{kind}: {a:?} {b:?}");
                for i in 0..3 {
                    assert!(
                        (a.footstep[i] - b.footstep[i]).abs() < 1e-6,
                        "{kind} footstep[{i}]: lipm {} vs {}",
                        a.footstep[i],
                        b.footstep[i]
                    );
                }
                assert!((a.switch_state.x - b.switch_state.x).abs() < 1e-9);
                assert!((a.switch_state.yd - b.switch_state.yd).abs() < 1e-9);
            }
        }
    }
}

/// On planes newton needs at most 2 iterations, with flat and with parallel terrain.
#[test]
fn newton_converges_in_two_iterations_on_planes() {
    let newton = planner("newton", json!({}));
    for (sx, sy) in [(0.1, 0.0), (-0.08, 0.05), (0.2, -0.15)] {
        let com = surface("plane", json!({"z0": 0.85, "slope_x": sx, "slope_y": sy}));
        let flat_ground = surface("flat", json!({"z0": 0.0}));
        let parallel = surface("plane", json!({"z0": 0.0, "slope_x": sx, "slope_y": sy}));
        for ground in [&flat_ground, &parallel] {
            for (s, st, side) in walking_states() {
                let st = [st[0], st[1], ground.height(st[0], st[1])];
                let plan =
                    newton.plan(&request(s, st, side), com.as_ref(), ground.as_ref()).unwrap();
                assert!(plan.converged, "{plan:?}");
                assert!(
                    plan.iterations <= 2,
                    "{} iterations on plane ({sx}, {sy})",
                    plan.iterations
                );
            }
        }
    }
}

/// The plan's footstep reverses the velocities under an independent
/// integration (Dormand-Prince, tolerance 1e-12) on non-flat surfaces.
/// Planners at their default dt = 5 ms. Tolerances: smooth surfaces 1e-7 m/s
/// on the switching state and on the reversal velocities (RK4 is fourth
/// order there); the C¹ platform and grid 1e-4 m/s, because their Hessian jumps at
/// piece boundaries and fixed-step RK4 drops to low order across a jump
/// (measured at dt = 5 ms: ≤ 4e-5 m/s).
#[test]
fn plans_reverse_velocity_under_independent_integration() {
    let cases = [
        (
            surface(
                "waves",
                json!({"z0": 0.85, "amplitude": 0.04, "kx": 3.0, "ky": 2.5, "phase_x": 0.4, "phase_y": 1.1}),
            ),
            1e-7,
            1e-7,
        ),
        (
            surface(
                "platform",
                json!({"direction": [1.0, 0.7], "start": 0.0, "ramp": 0.3, "top": 0.4}),
            ),
            1e-4,
            1e-4,
        ),
        (surface("plane", json!({"slope_x": 0.15, "slope_y": -0.1})), 1e-7, 1e-7),
        (
            surface(
                "grid",
                json!({"origin": [-1.0, -1.0], "spacing": 0.5, "heights": [
                    [0.85, 0.86, 0.88, 0.87, 0.85],
                    [0.84, 0.90, 0.93, 0.89, 0.86],
                    [0.85, 0.88, 0.95, 0.90, 0.84],
                    [0.86, 0.85, 0.87, 0.86, 0.85],
                    [0.85, 0.85, 0.85, 0.86, 0.85]]}),
            ),
            1e-4,
            1e-4,
        ),
    ];
    let terrain = surface("waves", json!({"z0": 0.0, "amplitude": 0.02, "kx": 2.0, "ky": 1.0}));
    for kind in ["newton", "qp"] {
        let p = planner(kind, json!({}));
        for (com, tol_switch, tol_rev) in &cases {
            for (s, st, side) in walking_states().into_iter().take(3) {
                let st = [st[0], st[1], terrain.height(st[0], st[1])];
                let req = request(s, st, side);
                let plan = p.plan(&req, com.as_ref(), terrain.as_ref()).unwrap();
                assert!(plan.converged, "{kind} {com:?}: {plan:?}");
                let sw = dopri(com.as_ref(), st, s, req.time_to_switch);
                let dsw =
                    (sw.x - plan.switch_state.x).abs().max((sw.yd - plan.switch_state.yd).abs());
                assert!(dsw < *tol_switch, "{kind} {com:?}: switching state off by {dsw:e}");
                let f = plan.footstep;
                let ax = dopri(com.as_ref(), f, sw, 0.2);
                let ay = dopri(com.as_ref(), f, sw, 0.17);
                let rev = ax.xd.abs().max(ay.yd.abs());
                assert!(rev < *tol_rev, "{kind} {com:?}: reversal velocity {rev:e}");
            }
        }
    }
}

/// With ρ = 0 and a reachable root, qp and newton find the same step (1e-7 m).
#[test]
fn qp_agrees_with_newton_at_reachable_roots() {
    let com = surface("waves", json!({"amplitude": 0.05, "kx": 4.0, "ky": 4.0}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let newton = planner("newton", json!({}));
    let qp = planner("qp", json!({"rho": 0.0}));
    for (s, st, side) in walking_states() {
        let req = request(s, st, side);
        let a = newton.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
        let b = qp.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
        assert!(a.converged && b.converged, "{a:?} {b:?}");
        assert!(
            (a.footstep[0] - b.footstep[0]).abs() < 1e-7
                && (a.footstep[1] - b.footstep[1]).abs() < 1e-7
        );
    }
}

/// Unreachable root (experiment e, docs/examples/e-unreachable-*.json): the
/// lateral root is out of reach. Clamping the Newton root leaves the x
/// reversal error that the coupling causes; qp re-solves x on the boundary.
/// Measured: |ẋ(t′x)| 1.03e-2 → 6.5e-5 m/s, and a lower total error.
#[test]
fn qp_beats_clamped_newton_when_root_is_unreachable() {
    let com = surface("waves", json!({"amplitude": 0.05, "kx": 4.0, "ky": 3.0, "phase_y": 0.3}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let mut req = request(PipState::new(0.05, 0.4, 0.0, 0.35), [0.0, -0.1, 0.0], Side::Left);
    req.limits = Some(StepLimits { step_x: [-0.6, 0.6], step_y: [0.08, 0.2] });
    let newton = planner("newton", json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    let qp = planner("qp", json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    assert_eq!(newton.failure, Some(PlanFailure::Unreachable));
    assert_eq!(qp.failure, Some(PlanFailure::Unreachable));
    let n = |r: [f64; 2]| r[0].hypot(r[1]);
    assert!(
        n(qp.residual) < n(newton.residual),
        "qp {:?} newton {:?}",
        qp.residual,
        newton.residual
    );
    assert!(
        qp.residual[0].abs() * 100.0 < newton.residual[0].abs(),
        "qp {:?} newton {:?}",
        qp.residual,
        newton.residual
    );
    assert!((qp.footstep[1] - req.stance[1] - 0.2).abs() < 1e-9, "lateral limit active");
}

/// Decoupled bisection is biased on a coupled surface (paper §V) and says so.
#[test]
fn bisection_is_biased_on_coupled_surface() {
    let com = surface("waves", json!({"amplitude": 0.05, "kx": 4.0, "ky": 4.0, "phase_y": 0.7}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let req = request(PipState::new(0.02, 0.5, -0.04, 0.25), [0.0, -0.1, 0.0], Side::Left);
    let b = planner("bisection", json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    let n = planner("newton", json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    assert!(n.converged && n.residual[0].abs().max(n.residual[1].abs()) <= 1e-8);
    assert_eq!(b.failure, Some(PlanFailure::NotConverged));
    // Measured: |ẋ(t′x)| ≈ 7.6e-5 m/s, four orders above the tolerance.
    assert!(b.residual[0].abs() > 1e-5, "bisection x residual {:?}", b.residual);
}

#[test]
fn lipm_refuses_non_flat_surfaces() {
    let lipm = planner("lipm", json!({}));
    let req = request(PipState::new(0.0, 0.3, 0.0, 0.1), [0.0, -0.1, 0.0], Side::Left);
    let flat = surface("flat", json!({"z0": 0.0}));
    let waves = surface("waves", json!({}));
    let e = lipm.plan(&req, waves.as_ref(), flat.as_ref()).unwrap_err();
    assert!(matches!(e, PlanError::NonFlatSurface { which, .. } if which.contains("CoM")), "{e}");
    let com = surface("flat", json!({}));
    let e = lipm.plan(&req, com.as_ref(), waves.as_ref()).unwrap_err();
    assert!(e.to_string().contains("terrain"), "{e}");
}

/// The goal bias moves the foot away from the goal by κ(goal − cs), saturated.
#[test]
fn goal_bias_is_saturated_and_signed() {
    let com = surface("flat", json!({}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let p = planner("newton", json!({"goal_gain": -0.2, "goal_saturation": [0.05, 0.05]}));
    let mut req = request(PipState::new(0.0, 0.3, 0.0, 0.1), [0.0, -0.1, 0.0], Side::Left);
    let plain = p.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    req.goal = Some([10.0, plain.switch_state.y + 0.1]);
    let biased = p.plan(&req, com.as_ref(), ground.as_ref()).unwrap();
    assert!((biased.footstep[0] - (plain.footstep[0] - 0.05)).abs() < 1e-12);
    assert!((biased.footstep[1] - (plain.footstep[1] - 0.02)).abs() < 1e-9);
    assert!(biased.residual[0] > 0.0, "the CoM keeps moving towards the goal");
}

#[test]
fn infeasible_switch_is_a_typed_error() {
    let com = surface("flat", json!({"z0": 0.1}));
    let ground = surface("flat", json!({"z0": 0.0}));
    let req = request(PipState::new(0.0, 0.3, 0.0, 0.1), [0.0, -0.1, 0.3], Side::Left);
    for kind in ["lipm", "bisection", "newton", "qp"] {
        let e = planner(kind, json!({})).plan(&req, com.as_ref(), ground.as_ref()).unwrap_err();
        assert!(matches!(e, PlanError::Switching(_)), "{kind}: {e}");
    }
}

#[test]
fn bad_planner_parameters_name_the_field() {
    use pointfoot_plugins::{PLANNERS, PluginSpec};
    let cases = [
        ("newton", json!({"dt": 0.0}), "`dt`"),
        ("qp", json!({"rho": -1.0}), "`rho`"),
        ("qp", json!({"trust_radius": 2.0}), "`trust_radius`"),
        ("bisection", json!({"step_x": [0.5, -0.5]}), "`step_x`"),
        ("lipm", json!({"fd_step": 1e-6}), "`fd_step`"),
        ("newton", json!({"max_iterations": 2.5}), "`max_iterations`"),
    ];
    for (kind, params, field) in cases {
        let e = PLANNERS.build(&PluginSpec::with_params(kind, params)).unwrap_err().to_string();
        assert!(e.contains(field), "{kind}: {e}");
    }
}

/// `Turned`: its gradient and Hessian are the finite differences of its
/// heights (central, step 1e-4: within 1e-6), on a surface with every
/// second derivative non-zero.
#[test]
fn a_turned_surface_has_the_derivatives_of_its_heights() {
    use pointfoot_plugins::HeightSurface;
    use pointfoot_plugins::planner::Turned;
    let waves = surface(
        "waves",
        json!({"z0": 0.85, "amplitude": 0.05, "kx": 4.8, "ky": 7.0, "phase_x": 0.3}),
    );
    for (heading, origin) in [(0.7, [0.3, -0.2]), (-2.4, [1.0, 0.5]), (3.0, [0.0, 0.0])] {
        let t = Turned::new(waves.as_ref(), heading, origin);
        for (x, y) in [(0.1, 0.2), (-0.4, 0.35), (0.9, -0.7)] {
            let [wx, wy] = t.to_world(x, y);
            assert!((t.height(x, y) - waves.height(wx, wy)).abs() < 1e-15);
            let back = t.from_world(wx, wy);
            assert!((back[0] - x).abs() < 1e-12 && (back[1] - y).abs() < 1e-12);
            let d = 1e-4;
            let h = |x: f64, y: f64| t.height(x, y);
            let g = t.gradient(x, y);
            let fd =
                [(h(x + d, y) - h(x - d, y)) / (2.0 * d), (h(x, y + d) - h(x, y - d)) / (2.0 * d)];
            let hx = |x: f64, y: f64| t.gradient(x, y);
            let hs = t.hessian(x, y);
            let fdh = [
                [
                    (hx(x + d, y)[0] - hx(x - d, y)[0]) / (2.0 * d),
                    (hx(x, y + d)[0] - hx(x, y - d)[0]) / (2.0 * d),
                ],
                [
                    (hx(x + d, y)[1] - hx(x - d, y)[1]) / (2.0 * d),
                    (hx(x, y + d)[1] - hx(x, y - d)[1]) / (2.0 * d),
                ],
            ];
            for k in 0..2 {
                assert!(
                    (g[k] - fd[k]).abs() < 1e-6,
                    "heading {heading}: gradient {g:?} against {fd:?}"
                );
                for j in 0..2 {
                    assert!(
                        (hs[k][j] - fdh[k][j]).abs() < 1e-6,
                        "heading {heading}: Hessian {hs:?} against {fdh:?}"
                    );
                }
            }
        }
    }
}

/// `plan_facing` against a problem turned by hand: the same walk seen by a
/// robot facing ψ (its state, stance and goal turned by ψ about the world
/// origin, the same flat ground) gets the same footstep, turned, as the
/// robot facing +x, to 1e-9 m; t′ and the step limits are sagittal and
/// lateral in both.
#[test]
fn a_plan_facing_another_way_is_the_same_plan_turned() {
    use pointfoot_plugins::planner::plan_facing;
    let flat = surface("flat", json!({"z0": 0.85}));
    let ground = surface("flat", json!({"z0": 0.0}));
    for kind in ["lipm", "newton", "bisection"] {
        let p = planner(kind, json!({}));
        for (state, stance, swing) in walking_states() {
            let mut base = request(state, stance, swing);
            base.goal = Some([0.4, -0.2]);
            let straight =
                plan_facing(&base, flat.as_ref(), ground.as_ref(), |r, s, t| p.plan(r, s, t))
                    .unwrap();
            for psi in [0.5_f64, 2.07, -1.3] {
                let (s, c) = psi.sin_cos();
                let turn = |v: [f64; 2]| [c * v[0] - s * v[1], s * v[0] + c * v[1]];
                let [x, y] = turn([state.x, state.y]);
                let [xd, yd] = turn([state.xd, state.yd]);
                let [sx, sy] = turn([stance[0], stance[1]]);
                let turned = PlanRequest {
                    state: PipState::new(x, xd, y, yd),
                    stance: [sx, sy, stance[2]],
                    goal: base.goal.map(turn),
                    heading: psi,
                    ..base
                };
                let plan =
                    plan_facing(&turned, flat.as_ref(), ground.as_ref(), |r, s, t| p.plan(r, s, t))
                        .unwrap();
                let want = turn([straight.footstep[0], straight.footstep[1]]);
                for k in 0..2 {
                    assert!(
                        (plan.footstep[k] - want[k]).abs() < 1e-9,
                        "{kind}, ψ {psi}: {:?} against {want:?}",
                        plan.footstep
                    );
                }
                let w = turn([straight.switch_state.x, straight.switch_state.y]);
                assert!(
                    (plan.switch_state.x - w[0]).abs() < 1e-9
                        && (plan.switch_state.y - w[1]).abs() < 1e-9
                );
                assert_eq!(plan.converged, straight.converged, "{kind}, ψ {psi}");
            }
        }
    }
}
