//! Solver benchmark: the Test Set for IVP Solvers problems and the paper's
//! Fig16 case at rtol 1e-4, 1e-6, 1e-8, with achieved accuracy, work
//! counters and wall time; with `--features diffsol`, the same for the
//! diffsol crate's BDF driven by the very same model functions.
//!
//! Run: `cargo bench -p hydro-tests --bench solvers [--features diffsol]`
//!
//! Environment: `REPS` (runs per case, best wall time kept; default 5 for
//! the test set, 3 for Fig16, the same for both solvers), `RTOL` (only these
//! tolerances, e.g. `1e-6` or `1e-6,2e-6`), `VARIANT` (only this variant of
//! Fig16: a hydro one or `diffsol`), `REF_RTOL` (tolerance of Fig16's
//! reference run), `ERR_AT` (also print where each Fig16 run's largest
//! error is: output instant and state), `NEWTON_TOL` (the corrector
//! tolerance of every hydro variant, for experiments), `MAX_ORDER` (their
//! highest order). Every test-set problem runs with NDF (`hydro`) and
//! Radau IIA (`hydro-radau5`). Without `VARIANT`, a ladder of runs of each
//! (four tolerances per decade) gives the comparison with diffsol's wall
//! time and CVODE's published steps at equal achieved error, the measure
//! the aims are about. The measured
//! runs go through `measured`, so that `valgrind --tool=callgrind
//! --toggle-collect='*measured*'` counts the instructions of those alone.

// `simulate`'s error carries the partial trajectory by design
#![allow(clippy::result_large_err)]

use std::time::Instant;

use hydro::{simulate, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_tests::lifting_spec::LiftingSystem;
use hydro_tests::problems::{self, mescd, scd, Problem};

#[cfg(feature = "diffsol")]
#[path = "common/peer.rs"]
mod peer;

const RTOLS: [f64; 3] = [1e-4, 1e-6, 1e-8];

/// Runs per case (`REPS`, else `default`).
pub fn reps(default: usize) -> usize {
    std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
        .max(1)
}

/// The tolerances to run (`RTOL` selects one).
fn rtols() -> Vec<f64> {
    match std::env::var("RTOL") {
        Ok(list) => list
            .split(',')
            .filter_map(|v| v.trim().parse::<f64>().ok())
            .collect(),
        Err(_) => RTOLS.to_vec(),
    }
}

/// A measured run (not inlined: the name is a callgrind toggle).
#[inline(never)]
pub fn measured<T>(f: impl FnOnce() -> T) -> T {
    std::hint::black_box(f())
}

fn header() {
    println!(
        "{:<10} {:<12} {:>6} {:>7} {:>7} {:>8} {:>7} {:>7} {:>6} {:>6} {:>9}",
        "problem", "solver", "rtol", "scd", "mescd", "steps", "rej", "f", "jac", "LU", "ms"
    );
}

#[allow(clippy::too_many_arguments)]
fn line(
    name: &str,
    solver: &str,
    rtol: f64,
    acc: (f64, f64),
    steps: usize,
    rej: usize,
    f: usize,
    jac: usize,
    lu: usize,
    ms: f64,
) {
    println!(
        "{name:<10} {solver:<12} {rtol:>6.0e} {:>7.2} {:>7.2} {steps:>8} {rej:>7} {f:>7} {jac:>6} {lu:>6} {ms:>9.3}",
        acc.0, acc.1
    );
}

/// Best of `reps` runs (wall time), counters of the last.
fn run_testset<M: Model>(p: &Problem<M>, atol_factor: f64) {
    let variants = [
        ("hydro", hydro::Method::Ndf),
        ("hydro-radau5", hydro::Method::Radau5),
    ];
    for rtol in rtols() {
        let atol = rtol * atol_factor;
        for (name, method) in variants {
            if std::env::var("VARIANT").is_ok_and(|v| v != name) {
                continue;
            }
            let opts = SimulationOptions {
                t0: 0.0,
                t_end: p.t_end,
                output: OutputTimes::Times(vec![p.t_end]),
                solver: SolverOptions {
                    rtol: Tolerance::Scalar(rtol),
                    atol: Tolerance::Scalar(atol),
                    method,
                    ..Default::default()
                },
            };
            let mut best = f64::INFINITY;
            let mut last = None;
            for _ in 0..reps(5) {
                let start = Instant::now();
                let r = measured(|| simulate(&p.model, &opts));
                best = best.min(start.elapsed().as_secs_f64() * 1e3);
                last = Some(r);
            }
            match last {
                Some(Ok(tr)) => {
                    let y = &tr.final_state;
                    let s = &tr.stats;
                    line(
                        p.name,
                        name,
                        rtol,
                        (scd(y, &p.reference), mescd(y, &p.reference, rtol, atol)),
                        s.steps,
                        s.rejected_error_test + s.rejected_convergence,
                        s.f_evals + s.f_evals_jacobian,
                        s.jac_evals,
                        s.lu_factorizations,
                        best,
                    );
                }
                Some(Err((e, _))) => println!("{:<10} {name:<14} {rtol:>6.0e} FAILED: {e}", p.name),
                None => {}
            }
        }
        #[cfg(feature = "diffsol")]
        if std::env::var("VARIANT").is_err() {
            peer::run_testset(p, rtol, atol);
        }
    }
}

/// Largest error over the 11 states at the output times, relative to each
/// state's range over the reference trajectory.
fn range_error(tr: &hydro::Trajectory, reference: &hydro::Trajectory) -> f64 {
    let mut worst: f64 = 0.0;
    let mut at = (0, 0);
    for j in 0..11 {
        let col: Vec<f64> = (0..reference.len()).map(|i| reference.row(i)[j]).collect();
        let (lo, hi) = col
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let range = (hi - lo).max(1e-300);
        for (i, c) in col.iter().enumerate().take(tr.len()) {
            let e = (tr.row(i)[j] - c).abs() / range;
            if e > worst {
                worst = e;
                at = (i, j);
            }
        }
    }
    if std::env::var("ERR_AT").is_ok() {
        let (i, j) = at;
        println!(
            "  largest error at output {i} (t = {}), state {j} ({}), error {worst:.2e}",
            tr.t.get(i).copied().unwrap_or(f64::NAN),
            tr.names.get(j).map_or("?", |n| n.as_str())
        );
    }
    worst
}

fn fig16_opts(rtol: f64, ranges: &[f64]) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end: 5.0,
        output: OutputTimes::Intervals(1000),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Vector(ranges.iter().map(|r| rtol * r).collect()),
            ..Default::default()
        },
    }
}

fn run_fig16() {
    let model = LiftingSystem::fig16();
    {
        // cost of the model functions alone, for the split of the wall time
        let mut x = [0.0; 11];
        model.start(&mut x, &mut []);
        x[0] = 7e6;
        x[1] = 6.5e6;
        x[2] = 6.0e6;
        x[5] = 4.9e6;
        x[8] = 2.5e6;
        let modes = [
            true, false, true, true, false, false, false, false, false, false, false, false,
        ];
        let mut f = [0.0; 11];
        let mut jac = [0.0; 121];
        let n = 200_000;
        let start = Instant::now();
        for i in 0..n {
            x[4] = 1e-9 * i as f64;
            model.eval(0.3, &x, &[], &modes, &mut f, &mut []);
            std::hint::black_box(&f);
        }
        let fe = start.elapsed().as_secs_f64() / n as f64;
        let start = Instant::now();
        for i in 0..n / 10 {
            x[4] = 1e-9 * i as f64;
            model.jacobian_dense(0.3, &x, &[], &modes, &mut jac);
            std::hint::black_box(&jac);
        }
        let je = start.elapsed().as_secs_f64() / (n / 10) as f64;
        // and of one factorization and one solve of the iteration matrix
        use hydro::solver::linear::{DenseLu, LinearSolver};
        let mut a = nalgebra::DMatrix::<f64>::from_column_slice(11, 11, &jac);
        for i in 0..11 {
            for j in 0..11 {
                a[(i, j)] = if i == j { 1.0 } else { 0.0 } - 1e-6 * a[(i, j)];
            }
        }
        let mut lu = DenseLu::new();
        let m = 20_000;
        let start = Instant::now();
        for _ in 0..m {
            let _ = lu.factor(std::hint::black_box(&a));
        }
        let le = start.elapsed().as_secs_f64() / m as f64;
        let mut b = nalgebra::DVector::<f64>::from_element(11, 1.0);
        let start = Instant::now();
        for _ in 0..m {
            lu.solve_in_place(&mut b);
            std::hint::black_box(&b);
        }
        let se = start.elapsed().as_secs_f64() / m as f64;
        println!(
            "fig16 model: f {:.0} ns, dense Jacobian {:.0} ns; LU {:.0} ns, solve {:.0} ns",
            fe * 1e9,
            je * 1e9,
            le * 1e9,
            se * 1e9
        );
    }
    // reference: the same equations at a much tighter tolerance
    let coarse_ranges = [1e7, 1e7, 1e7, 1e-3, 1e-1, 1e7, 0.2, 0.1, 1e7, 0.2, 0.1];
    let ref_rtol: f64 = std::env::var("REF_RTOL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1e-11);
    let mut ref_opts = fig16_opts(ref_rtol, &coarse_ranges);
    ref_opts.solver.stability_limit_detection = false;
    let reference = match simulate(&model, &ref_opts) {
        Ok(t) => t,
        Err((e, _)) => {
            println!("fig16 reference failed: {e}");
            return;
        }
    };
    println!(
        "fig16 reference (rtol {ref_rtol:e}): {} steps, {} events, {:?}",
        reference.stats.steps, reference.stats.events, reference.stats
    );
    let ranges: Vec<f64> = (0..11)
        .map(|j| {
            let col: Vec<f64> = (0..reference.len()).map(|i| reference.row(i)[j]).collect();
            let (lo, hi) = col
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            (hi - lo).max(1e-12)
        })
        .collect();
    // the defaults (NDF, Newton tolerance 0.02), BDF proper, and the loose
    // Newton tolerance of CVODE-like settings for comparison
    let variants: [(&str, hydro::Method, f64, bool); 5] = [
        ("hydro", hydro::Method::Ndf, 0.02, false),
        ("hydro-radau5", hydro::Method::Radau5, 0.02, false),
        ("hydro-stld", hydro::Method::Ndf, 0.02, true),
        ("hydro-bdf", hydro::Method::Bdf, 0.02, false),
        ("hydro-nt0.2", hydro::Method::Ndf, 0.2, false),
    ];
    // diffsol's (rtol, achieved error, wall ms), for the equal-error comparison
    #[cfg_attr(not(feature = "diffsol"), allow(unused_mut))]
    let mut peers: Vec<(f64, f64, f64)> = Vec::new();
    let newton_tol_env = std::env::var("NEWTON_TOL")
        .ok()
        .and_then(|v| v.parse::<f64>().ok());
    let max_order_env = std::env::var("MAX_ORDER")
        .ok()
        .and_then(|v| v.parse::<usize>().ok());
    for rtol in rtols() {
        for (name, method, newton_tol, stald) in variants {
            if let Ok(v) = std::env::var("VARIANT") {
                if v != name {
                    continue;
                }
            }
            let mut opts = fig16_opts(rtol, &ranges);
            opts.solver.method = method;
            opts.solver.newton_tol = newton_tol_env.unwrap_or(newton_tol);
            if let Some(k) = max_order_env {
                opts.solver.max_order = k;
            }
            opts.solver.stability_limit_detection = stald;
            fig16_hydro(&model, name, rtol, &opts, &reference);
        }
        #[cfg(feature = "diffsol")]
        if std::env::var("VARIANT").map_or(true, |v| v == "diffsol") {
            if let Some((err, ms)) = peer::run_fig16(&model, rtol, &ranges, &reference, range_error)
            {
                peers.push((rtol, err, ms));
            }
        }
    }
    // (a run restricted to one variant, e.g. for callgrind, skips it)
    if !peers.is_empty() && std::env::var("VARIANT").is_err() {
        equal_error(&model, &ranges, &reference, &peers);
    }
}

/// One Fig16 variant of hydro at `rtol`: prints its row, returns the
/// achieved error, the best wall time in ms and the steps.
fn fig16_hydro(
    model: &LiftingSystem,
    name: &str,
    rtol: f64,
    opts: &SimulationOptions,
    reference: &hydro::Trajectory,
) -> Option<(f64, f64, f64)> {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..reps(3) {
        let start = Instant::now();
        let r = measured(|| simulate(model, opts));
        best = best.min(start.elapsed().as_secs_f64() * 1e3);
        last = Some(r);
    }
    match last {
        Some(Ok(tr)) => {
            let err = range_error(&tr, reference);
            let s = &tr.stats;
            println!(
                "{:<10} {name:<12} {rtol:>6.0e} err {err:>9.2e} {:>8} {:>7} {:>7} {:>6} {:>6} {best:>9.3}  orders {:?} events {}",
                "fig16",
                s.steps,
                s.rejected_error_test + s.rejected_convergence,
                s.f_evals + s.f_evals_jacobian,
                s.jac_evals,
                s.lu_factorizations,
                s.order_steps,
                s.events
            );
            Some((err, best, s.steps as f64))
        }
        Some(Err((e, _))) => {
            println!("fig16      {name:<12} {rtol:>6.0e} FAILED: {e}");
            None
        }
        None => None,
    }
}

/// CVODE's Fig16 runs as the issue states them: (rtol, achieved error,
/// steps). CVODE is not run here; its figures are the published ones.
const CVODE_FIG16: [(f64, f64, f64); 2] = [(1e-6, 7.9e-4, 13.7e3), (1e-8, 1.0e-5, 25.7e3)];

/// `y` at `x` by log-log interpolation between the two points of
/// `(x, y)` (sorted by falling `x`) that bracket it.
fn at_error(points: &[(f64, f64)], x: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (x0 >= x && x >= x1 && x0 > x1).then(|| {
            let s = (x.ln() - x0.ln()) / (x1.ln() - x0.ln());
            (y0.ln() + s * (y1.ln() - y0.ln())).exp()
        })
    })
}

/// The comparison at equal achieved error that the aims are about: each
/// hydro method (NDF, the default, and Radau IIA) runs on a ladder of
/// tolerances, four per decade; its wall time at each diffsol run's
/// achieved error, and its steps at each of CVODE's, are interpolated
/// (log-log, between the two ladder runs whose errors bracket it).
fn equal_error(
    model: &LiftingSystem,
    ranges: &[f64],
    reference: &hydro::Trajectory,
    peers: &[(f64, f64, f64)],
) {
    let lo = peers.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let hi = peers.iter().map(|p| p.0).fold(0.0, f64::max);
    // from 30× looser than the loosest to 10× tighter than the tightest
    // (NDF is less accurate than diffsol at equal rtol near 1e-8, Radau
    // more accurate)
    let mut ladder = Vec::new();
    let mut e = (30.0 * hi).log10();
    while e >= (lo / 10.0).log10() - 1e-9 {
        ladder.push(10f64.powf(e));
        e -= 0.25;
    }
    for (name, method) in [
        ("hydro", hydro::Method::Ndf),
        ("hydro-radau5", hydro::Method::Radau5),
    ] {
        println!("fig16 {name} on a ladder of tolerances, for the comparison at equal error:");
        let mut points = Vec::new();
        for &rtol in &ladder {
            let mut opts = fig16_opts(rtol, ranges);
            opts.solver.method = method;
            if let Some(p) = fig16_hydro(model, name, rtol, &opts, reference) {
                points.push(p);
            }
        }
        let wall: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
        let steps: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.2)).collect();
        for &(rtol, err, ms) in peers {
            match at_error(&wall, err) {
                Some(t) => println!(
                    "fig16 at equal error {err:.2e} (diffsol's at rtol {rtol:.0e}): {name} {t:.3} ms, diffsol {ms:.3} ms, ratio {:.2}",
                    t / ms
                ),
                None => println!(
                    "fig16 at equal error {err:.2e} (diffsol's at rtol {rtol:.0e}): outside {name}'s ladder"
                ),
            }
        }
        for (rtol, err, cvode) in CVODE_FIG16 {
            match at_error(&steps, err) {
                Some(n) => println!(
                    "fig16 at equal error {err:.2e} (CVODE's at rtol {rtol:.0e}, published): {name} {n:.0} steps, CVODE {cvode:.0}, ratio {:.2}",
                    n / cvode
                ),
                None => println!(
                    "fig16 at equal error {err:.2e} (CVODE's at rtol {rtol:.0e}): outside {name}'s ladder"
                ),
            }
        }
    }
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument selects problems
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let want = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    header();
    if want("rober") {
        run_testset(&problems::robertson::ode(), 1e-4);
        run_testset(&problems::robertson::dae(), 1e-4);
    }
    if want("vdpol") {
        run_testset(&problems::vdpol::problem(), 1.0);
    }
    if want("hires") {
        run_testset(&problems::hires::problem(), 1e-3);
    }
    if want("pollu") {
        run_testset(&problems::pollution::problem(), 1e-3);
    }
    if want("orego") {
        run_testset(&problems::orego::problem(), 1e-3);
    }
    if want("chemakzo") {
        run_testset(&problems::akzo::problem(), 1e-3);
    }
    if want("fig16") {
        run_fig16();
    }
}
