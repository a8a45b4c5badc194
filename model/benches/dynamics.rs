//! Benchmarks of the dynamics routines on Hume at fixed random states.
//!
//! `cargo bench -p pointfoot-model --bench dynamics` runs them under divan.
//!
//! With `POINTFOOT_BENCH_SIDE_BY_SIDE=FILE` set, the binary instead writes its
//! states to FILE and times the routines with the plain scheme that
//! `bench/pinocchio/pinocchio_bench.cpp` uses on the same states (median of
//! samples of calls cycling through the states), printing `name<TAB>ns` lines;
//! `bench/pinocchio/run.sh` puts the two sides in one table.

use std::cell::Cell;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use divan::Bencher;
use nalgebra::Matrix6xX;
use pointfoot_model::configuration::{integrate, random_configuration};
use pointfoot_model::dynamics as dy;
use pointfoot_model::{Data, Model, model_from_urdf_file};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How many distinct states each routine cycles through, so that no branch
/// or cache pattern of a single state flatters the figures.
const N_STATES: usize = 64;
/// Time step for `integrate`.
const DT: f64 = 1e-3;

struct State {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
}

/// The model, its workspace, the states and the foot frames.
struct Fixture {
    model: Model,
    data: Data,
    states: Vec<State>,
    r_foot: usize,
    l_foot: usize,
    jr: Matrix6xX<f64>,
    jl: Matrix6xX<f64>,
    q_out: Vec<f64>,
    next: Cell<usize>,
}

fn urdf_path() -> std::path::PathBuf {
    match std::env::var_os("POINTFOOT_BENCH_URDF") {
        Some(p) => p.into(),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/robots/hume/hume.urdf"),
    }
}

impl Fixture {
    fn new() -> Fixture {
        let path = urdf_path();
        let model = model_from_urdf_file(&path)
            .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()));
        let data = Data::new(&model);
        let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_b1ed);
        let states = (0..N_STATES)
            .map(|_| {
                let q = random_configuration(&model, || rng.random::<f64>());
                let mut uniform = |n: usize| -> Vec<f64> {
                    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
                };
                let (v, a, tau) = (uniform(model.nv), uniform(model.nv), uniform(model.nv));
                State { q, v, a, tau }
            })
            .collect();
        let r_foot = model.frame_id("r_foot").expect("frame r_foot");
        let l_foot = model.frame_id("l_foot").expect("frame l_foot");
        let nv = model.nv;
        let nq = model.nq;
        Fixture {
            model,
            data,
            states,
            r_foot,
            l_foot,
            jr: Matrix6xX::zeros(nv),
            jl: Matrix6xX::zeros(nv),
            q_out: vec![0.0; nq],
            next: Cell::new(0),
        }
    }

    /// Index of the next state in the cycle.
    #[inline]
    fn step(&self) -> usize {
        let i = self.next.get();
        self.next.set((i + 1) % N_STATES);
        i
    }

    /// The states as text: a header line, then per state `q`, `v`, `a`, `tau`, one line each.
    fn states_text(&self) -> String {
        let mut s = format!(
            "pointfoot-bench-states {} {} {} {:e}\n",
            self.states.len(),
            self.model.nq,
            self.model.nv,
            DT
        );
        for st in &self.states {
            for x in [&st.q, &st.v, &st.a, &st.tau] {
                let line: Vec<String> = x.iter().map(|v| format!("{v:.17e}")).collect();
                writeln!(s, "{}", line.join(" ")).unwrap();
            }
        }
        s
    }
}

/// The routines benchmarked, by the names both sides print.
type Routine = fn(&mut Fixture, usize);

fn rnea(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    black_box(dy::rnea(&f.model, &mut f.data, &s.q, &s.v, &s.a));
}

fn nonlinear_effects(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    black_box(dy::nonlinear_effects(&f.model, &mut f.data, &s.q, &s.v));
}

fn gravity(f: &mut Fixture, i: usize) {
    black_box(dy::gravity(&f.model, &mut f.data, &f.states[i].q));
}

fn crba(f: &mut Fixture, i: usize) {
    black_box(dy::crba(&f.model, &mut f.data, &f.states[i].q));
}

fn aba(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    black_box(dy::aba(&f.model, &mut f.data, &s.q, &s.v, &s.tau));
}

fn minv(f: &mut Fixture, i: usize) {
    black_box(dy::minv(&f.model, &mut f.data, &f.states[i].q));
}

fn forward_kinematics(f: &mut Fixture, i: usize) {
    dy::forward_kinematics(&f.model, &mut f.data, &f.states[i].q);
    black_box(&f.data.o_m_i);
}

fn joint_jacobians_two_feet(f: &mut Fixture, i: usize) {
    dy::compute_joint_jacobians(&f.model, &mut f.data, &f.states[i].q);
    dy::frame_jacobian(&f.model, &f.data, f.r_foot, &mut f.jr);
    dy::frame_jacobian(&f.model, &f.data, f.l_foot, &mut f.jl);
    black_box((&f.jr, &f.jl));
}

fn com_jacobian(f: &mut Fixture, i: usize) {
    dy::compute_joint_jacobians(&f.model, &mut f.data, &f.states[i].q);
    black_box(dy::com_jacobian(&f.model, &mut f.data));
}

fn frame_acceleration_bias(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    black_box(dy::frame_acceleration_bias(&f.model, &mut f.data, &s.q, &s.v, f.r_foot));
}

fn integrate_q(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    integrate(&f.model, &s.q, &s.v, DT, &mut f.q_out);
    black_box(&f.q_out);
}

/// What a whole-body controller needs every tick: M, b + g, both foot
/// Jacobians and the CoM Jacobian, through the fused pass.
fn control_tick(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    dy::compute_all_terms(&f.model, &mut f.data, &s.q, &s.v);
    dy::frame_jacobian(&f.model, &f.data, f.r_foot, &mut f.jr);
    dy::frame_jacobian(&f.model, &f.data, f.l_foot, &mut f.jl);
    black_box((&f.data.mass_matrix, &f.data.nle, &f.data.com_jacobian, &f.jr, &f.jl));
}

/// The same tick as separate calls (three kinematics passes).
fn control_tick_separate(f: &mut Fixture, i: usize) {
    let s = &f.states[i];
    dy::crba(&f.model, &mut f.data, &s.q);
    dy::nonlinear_effects(&f.model, &mut f.data, &s.q, &s.v);
    dy::compute_joint_jacobians(&f.model, &mut f.data, &s.q);
    dy::frame_jacobian(&f.model, &f.data, f.r_foot, &mut f.jr);
    dy::frame_jacobian(&f.model, &f.data, f.l_foot, &mut f.jl);
    dy::com_jacobian(&f.model, &mut f.data);
    black_box((&f.data.mass_matrix, &f.data.nle, &f.data.com_jacobian, &f.jr, &f.jl));
}

const ROUTINES: &[(&str, Routine)] = &[
    ("rnea", rnea),
    ("nonlinear_effects", nonlinear_effects),
    ("gravity", gravity),
    ("crba", crba),
    ("aba", aba),
    ("minv", minv),
    ("forward_kinematics", forward_kinematics),
    ("joint_jacobians+2_feet", joint_jacobians_two_feet),
    ("com_jacobian", com_jacobian),
    ("frame_acceleration_bias", frame_acceleration_bias),
    ("integrate", integrate_q),
    ("control_tick", control_tick),
    ("control_tick_separate", control_tick_separate),
];

fn run(bencher: Bencher, routine: Routine) {
    let mut f = Fixture::new();
    bencher.bench_local(move || {
        let i = f.step();
        routine(&mut f, i)
    });
}

#[divan::bench(name = "rnea")]
fn bench_rnea(b: Bencher) {
    run(b, rnea)
}
#[divan::bench(name = "nonlinear_effects")]
fn bench_nonlinear_effects(b: Bencher) {
    run(b, nonlinear_effects)
}
#[divan::bench(name = "gravity")]
fn bench_gravity(b: Bencher) {
    run(b, gravity)
}
#[divan::bench(name = "crba")]
fn bench_crba(b: Bencher) {
    run(b, crba)
}
#[divan::bench(name = "aba")]
fn bench_aba(b: Bencher) {
    run(b, aba)
}
#[divan::bench(name = "minv")]
fn bench_minv(b: Bencher) {
    run(b, minv)
}
#[divan::bench(name = "forward_kinematics")]
fn bench_forward_kinematics(b: Bencher) {
    run(b, forward_kinematics)
}
#[divan::bench(name = "joint_jacobians_two_feet")]
fn bench_joint_jacobians_two_feet(b: Bencher) {
    run(b, joint_jacobians_two_feet)
}
#[divan::bench(name = "com_jacobian")]
fn bench_com_jacobian(b: Bencher) {
    run(b, com_jacobian)
}
#[divan::bench(name = "frame_acceleration_bias")]
fn bench_frame_acceleration_bias(b: Bencher) {
    run(b, frame_acceleration_bias)
}
#[divan::bench(name = "integrate")]
fn bench_integrate(b: Bencher) {
    run(b, integrate_q)
}
#[divan::bench(name = "control_tick")]
fn bench_control_tick(b: Bencher) {
    run(b, control_tick)
}
#[divan::bench(name = "control_tick_separate")]
fn bench_control_tick_separate(b: Bencher) {
    run(b, control_tick_separate)
}

/// A weighted sum of the control tick's outputs (upper triangle of M
/// row-major, b + g, the two foot Jacobians and the CoM Jacobian, each
/// column-major), computed identically by `pinocchio_bench.cpp`, so that the
/// script can check that both sides computed the same quantities.
fn tick_checksum(f: &Fixture) -> f64 {
    let nv = f.model.nv;
    let m = &f.data.mass_matrix;
    let upper = (0..nv).flat_map(|r| (r..nv).map(move |c| m[(r, c)]));
    let values = upper
        .chain(f.data.nle.iter().copied())
        .chain(f.jr.iter().copied())
        .chain(f.jl.iter().copied())
        .chain(f.data.com_jacobian.iter().copied());
    values.enumerate().map(|(k, x)| x * (1.0 + (k % 97) as f64 * 0.01)).sum()
}

/// The side-by-side scheme, mirrored in `pinocchio_bench.cpp`: a warm-up
/// cycle, then `samples` samples of `4 × N_STATES` calls, median per-call time.
fn side_by_side(states_file: &Path) -> std::io::Result<()> {
    let mut f = Fixture::new();
    std::fs::write(states_file, f.states_text())?;
    control_tick(&mut f, 0);
    println!("checksum\t{:.15e}", tick_checksum(&f));
    let samples: usize =
        std::env::var("BENCH_SAMPLES").ok().and_then(|s| s.parse().ok()).unwrap_or(301);
    let iters = 4 * N_STATES;
    for &(name, routine) in ROUTINES {
        for k in 0..iters {
            routine(&mut f, k % N_STATES);
        }
        let mut per_call: Vec<f64> = (0..samples)
            .map(|_| {
                let t0 = Instant::now();
                for k in 0..iters {
                    routine(&mut f, k % N_STATES);
                }
                t0.elapsed().as_secs_f64() * 1e9 / iters as f64
            })
            .collect();
        let mid = samples / 2;
        per_call.select_nth_unstable_by(mid, f64::total_cmp);
        println!("{name}\t{:.1}", per_call[mid]);
    }
    Ok(())
}

fn main() {
    if let Some(path) = std::env::var_os("POINTFOOT_BENCH_SIDE_BY_SIDE") {
        let path = std::path::PathBuf::from(path);
        if let Err(e) = side_by_side(&path) {
            eprintln!("dynamics bench: cannot write {}: {e}", path.display());
            std::process::exit(1);
        }
        return;
    }
    divan::main();
}
