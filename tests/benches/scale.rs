//! Scale benchmark: a line of N library volumes joined by orifices, from a
//! 10 MPa source to a tank (N states, about 20·N flat equations), compiled
//! (each phase timed) and simulated for 0.1 s with the dense and the sparse
//! LU. It prints the figures behind the sparse threshold
//! (`solver::sparse::SPARSE_MIN`) and the growth exponents of compile and
//! simulation from N = 10³ to 10⁴.
//!
//! Run: `cargo bench -p hydro-tests --bench scale` (`SIZES=50,100,…` to
//! choose the sizes, `REPS` runs per case, best kept; `DENSE_MAX` the largest
//! size run with the dense LU, 3000 by default: it takes N² memory).

// `simulate`'s error carries the partial trajectory by design
#![allow(clippy::result_large_err)]

use std::time::Instant;

use hydro::interpreted::InterpretedModel;
use hydro::solver::LinearSolverKind;
use hydro::{simulate, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_dsl::library::Library;
use hydro_dsl::{analysis, flatten, ir};

fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut t_best = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let r = f();
        t_best = t_best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (t_best, out.expect("at least one run"))
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let sizes: Vec<usize> = match std::env::var("SIZES") {
        Ok(list) => list
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect(),
        Err(_) => vec![50, 100, 150, 200, 300, 1000, 3000, 10000],
    };
    let reps = env_usize("REPS", 3);
    let dense_max = env_usize("DENSE_MAX", 3000);
    println!(
        "{:>6} {:>7} {:>9} {:>9} {:>9} {:>9} {:>6} {:>11} {:>11} {:>8}",
        "N", "eqs", "flat s", "sort s", "lower s", "us/eq", "steps", "dense s", "sparse s", "ratio"
    );
    let mut rows = Vec::new();
    for &n in &sizes {
        let mut lib = Library::new();
        lib.load(&Library::builtin_dir());
        lib.load_text("line.hyd", &hydro_tests::harness::line_text(n));
        let (t_flat, flat) = best(1, || flatten::flatten(&lib, "Line"));
        let Ok(mut flat) = flat else {
            println!("{n:>6} flattening failed");
            continue;
        };
        let (t_sort, sorted) = best(1, || analysis::analyse(&mut flat));
        let Ok(sorted) = sorted else {
            println!("{n:>6} analysis failed");
            continue;
        };
        let (t_lower, tape) = best(1, || ir::lower(&flat, &sorted));
        let Ok(tape) = tape else {
            println!("{n:>6} lowering failed");
            continue;
        };
        let eqs = flat.equations.len();
        let model = InterpretedModel::new(tape);
        let run = |kind: LinearSolverKind| {
            let opts = SimulationOptions {
                t0: 0.0,
                t_end: 0.1,
                output: OutputTimes::Times(vec![0.1]),
                solver: SolverOptions {
                    rtol: Tolerance::Scalar(1e-6),
                    atol: Tolerance::Scalar(1e-8),
                    linear_solver: kind,
                    ..Default::default()
                },
            };
            best(reps, || simulate(&model, &opts))
        };
        let (t_sparse, r_sparse) = run(LinearSolverKind::Sparse);
        let steps = r_sparse.as_ref().map_or(0, |t| t.stats.steps);
        let dense = (n <= dense_max).then(|| run(LinearSolverKind::Dense));
        let compile = t_flat + t_sort + t_lower;
        let (d_text, ratio) = match &dense {
            Some((t, Ok(_))) => (format!("{t:.4}"), format!("{:.2}", t_sparse / t)),
            Some((_, Err(_))) => ("failed".into(), "-".into()),
            None => ("-".into(), "-".into()),
        };
        let s_text = if r_sparse.is_ok() {
            format!("{t_sparse:.4}")
        } else {
            "failed".into()
        };
        println!(
            "{n:>6} {eqs:>7} {t_flat:>9.4} {t_sort:>9.4} {t_lower:>9.4} {:>9.2} {steps:>6} {d_text:>11} {s_text:>11} {ratio:>8}",
            compile / eqs as f64 * 1e6,
        );
        let _ = model.n_states();
        rows.push((n, compile, t_sparse));
    }
    // growth exponents between 10³ and 10⁴
    let at = |n: usize| rows.iter().find(|r| r.0 == n);
    if let (Some(a), Some(b)) = (at(1000), at(10000)) {
        let e = |x: f64, y: f64| (y / x).ln() / 10f64.ln();
        println!(
            "\nfrom N = 1000 to 10000: compile grows as N^{:.2}, the sparse simulation as N^{:.2}",
            e(a.1, b.1),
            e(a.2, b.2)
        );
    }
}
