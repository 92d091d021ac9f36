//! The sparse LU (`solver::sparse`, faer's) against the dense LU on the same
//! models: ODEs, index-1 DAEs (the transistor amplifier, whose algebraic
//! rows and `z'` at restarts go through the sparse path), an index-reduced
//! pendulum, and the paper's Fig16 with its events. The two factorizations
//! differ only in rounding, but that may change the step sequence: each run
//! is measured against a reference at a thousandth of the tolerance, and
//! the sparse one must be as accurate as the dense one. Also: a line of volumes large enough for the automatic choice
//! to take the sparse LU, the finite-difference Jacobian on the sparse
//! pattern, and mass conservation of the large line.

use hydro::solver::LinearSolverKind;
use hydro::{Model, OutputTimes, SimulationOptions, Tolerance, Trajectory};
use hydro_tests::harness::{idiom, options, run, system};

/// The line of `n` volumes of the scale benchmark, interpreted.
fn line(n: usize) -> hydro::interpreted::InterpretedModel {
    let mut lib = hydro_dsl::library::Library::new();
    lib.load(&hydro_dsl::library::Library::builtin_dir());
    lib.load_text("line.hyd", &hydro_tests::harness::line_text(n));
    hydro_tests::harness::compile(&lib, "Line").0
}

fn with(mut opts: SimulationOptions, kind: LinearSolverKind) -> SimulationOptions {
    opts.solver.linear_solver = kind;
    opts
}

/// The largest difference of the two runs over every output and instant,
/// relative to each output's range (and 1e-12 of its size).
fn deviation(a: &Trajectory, b: &Trajectory) -> f64 {
    assert_eq!(a.names, b.names);
    assert_eq!(a.t.len(), b.t.len());
    let m = a.names.len();
    let mut worst: f64 = 0.0;
    for j in 0..m {
        let col = |t: &Trajectory| {
            (0..t.len())
                .map(|k| t.values[k * m + j])
                .collect::<Vec<_>>()
        };
        let (x, y) = (col(a), col(b));
        let lo = x.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let scale = (hi - lo)
            .max(1e-12 * lo.abs().max(hi.abs()))
            .max(f64::MIN_POSITIVE);
        for (p, q) in x.iter().zip(&y) {
            worst = worst.max((p - q).abs() / scale);
        }
    }
    worst
}

/// Dense and sparse runs of `m` at `opts`, each against a reference run
/// at a thousandth of the tolerances: the two factorizations differ only in
/// rounding, which may change the step sequence, so the sparse run must be
/// as accurate as the dense one, not equal to it.
fn agree<M: Model>(m: &M, opts: &SimulationOptions) -> (Trajectory, Trajectory) {
    let d = run(m, &with(opts.clone(), LinearSolverKind::Dense));
    let s = run(m, &with(opts.clone(), LinearSolverKind::Sparse));
    assert_eq!(d.stats.sparse_nnz, 0);
    assert!(s.stats.sparse_nnz > 0, "the sparse LU was used");
    let mut tight = opts.clone();
    for tol in [&mut tight.solver.rtol, &mut tight.solver.atol] {
        if let Tolerance::Scalar(v) = tol {
            *v *= 1e-3;
        }
    }
    let reference = run(m, &tight);
    let (err_d, err_s) = (deviation(&reference, &d), deviation(&reference, &s));
    assert!(
        err_s <= 2.0 * err_d + 1e-9,
        "the sparse run's error {err_s:e} against the dense run's {err_d:e}"
    );
    let (a, b) = (d.stats.steps as f64, s.stats.steps as f64);
    assert!((a - b).abs() <= 0.1 * a, "steps: dense {a}, sparse {b}");
    (d, s)
}

#[test]
fn an_ode_runs_the_same_on_both() {
    let m = line(40);
    let (d, s) = agree(&m, &options(0.1, 1e-3, 1e-6, 1e-8));
    assert_eq!(d.stats.steps, s.stats.steps);
    assert!(deviation(&d, &s) <= 1e-7);
    // 40 volumes and the diagonal: a tridiagonal pattern
    assert_eq!(s.stats.sparse_nnz, 3 * 40 - 2);
}

#[test]
fn index_one_daes_run_the_same_on_both() {
    // the transistor amplifier: 8 unknowns, 3 of them algebraic
    let m = idiom("dae.hyd", "Dae.TransistorAmplifier");
    assert!(m.n_algebraic() > 0);
    agree(&m, &options(0.05, 1e-4, 1e-6, 1e-6));
    let m = idiom("dae.hyd", "Dae.OrificeChain");
    assert!(m.n_algebraic() > 0);
    agree(&m, &options(0.2, 1e-3, 1e-6, 1e-8));
}

#[test]
fn an_index_reduced_pendulum_runs_the_same_on_both() {
    let m = idiom("dae.hyd", "Dae.Pendulum");
    agree(&m, &options(2.0, 1e-2, 1e-6, 1e-8));
}

#[test]
fn fig16_with_its_events_runs_the_same_on_both() {
    let (m, _) = system("Fig16");
    let (d, _) = agree(&m, &options(5.0, 1e-2, 1e-6, 1e-8));
    assert!(d.stats.events > 0);
}

#[test]
fn the_automatic_choice_takes_the_sparse_lu_for_a_long_line() {
    let m = line(150);
    let opts = options(0.1, 1e-3, 1e-6, 1e-8);
    let auto = run(&m, &opts);
    assert_eq!(auto.stats.sparse_nnz, 3 * 150 - 2);
    let dense = run(&m, &with(opts.clone(), LinearSolverKind::Dense));
    assert!(deviation(&auto, &dense) <= 1e-7);
    // below the threshold it stays dense
    let small = run(&line(20), &opts);
    assert_eq!(small.stats.sparse_nnz, 0);
}

#[test]
fn finite_differences_fill_the_sparse_pattern() {
    let m = line(30);
    let mut fd = with(options(0.1, 1e-3, 1e-6, 1e-8), LinearSolverKind::Sparse);
    fd.solver.analytic_jacobian = false;
    let a = run(
        &m,
        &with(options(0.1, 1e-3, 1e-6, 1e-8), LinearSolverKind::Sparse),
    );
    let f = run(&m, &fd);
    assert!(f.stats.f_evals_jacobian > 0);
    assert_eq!(a.stats.f_evals_jacobian, 0);
    let mut dense_fd = with(options(0.1, 1e-3, 1e-6, 1e-8), LinearSolverKind::Dense);
    dense_fd.solver.analytic_jacobian = false;
    let g = run(&m, &dense_fd);
    // the same finite differences as the dense path, entry by entry
    assert_eq!(f.stats.steps, g.stats.steps);
    let dev = deviation(&f, &g);
    assert!(dev <= 1e-6, "sparse and dense finite differences: {dev:e}");
}

/// The oil that entered the line, less what left it, is what its volumes
/// hold: Σ V/B (p_k(T) − p_k(0)) = ∫ (q_in − q_out) dt.
#[test]
fn a_long_line_on_the_sparse_lu_conserves_mass() {
    let n = 400;
    let m = line(n);
    let opts = SimulationOptions {
        output: OutputTimes::Every(1e-5),
        ..options(0.02, 1e-5, 1e-8, 1e-6)
    };
    let t = run(&m, &opts);
    assert!(t.stats.sparse_nnz > 0);
    let col = |name: &str| hydro_tests::harness::col(&t, name);
    let (q_in, q_out) = (col("o[1].port_a.q"), col(&format!("o[{}].port_b.q", n + 1)));
    // trapezoidal rule; q_out is the flow out of the last orifice's port_b
    // (into the tank: the port's flow is positive into the component)
    let mut net = 0.0;
    for k in 1..t.t.len() {
        let dt = t.t[k] - t.t[k - 1];
        net += 0.5 * dt * ((q_in[k] + q_out[k]) + (q_in[k - 1] + q_out[k - 1]));
    }
    let v_over_b = 1e-4 / 1e9;
    let stored: f64 = (1..=n)
        .map(|k| {
            let p = col(&format!("v[{k}].p"));
            v_over_b * (p[p.len() - 1] - p[0])
        })
        .sum();
    assert!(stored > 0.0);
    assert!(
        (stored - net).abs() <= 1e-4 * stored,
        "stored {stored:e} m³, net inflow {net:e} m³"
    );
}

/// Radau IIA is dense: a model too large for its matrices is refused with
/// a message, not left to exhaust the memory.
#[test]
fn radau_refuses_a_model_too_large_for_its_dense_matrices() {
    let m = line(hydro::solver::radau::RADAU_DENSE_MAX + 1);
    let mut opts = options(1e-3, 1e-3, 1e-6, 1e-8);
    opts.solver.method = hydro::Method::Radau5;
    match hydro::simulate(&m, &opts) {
        Ok(_) => panic!("Radau IIA ran a model of {} unknowns", m.n_states()),
        Err((e, _)) => {
            let msg = e.to_string();
            assert!(
                msg.contains("Radau IIA factors dense matrices") && msg.contains("--method ndf"),
                "{msg}"
            );
        }
    }
}
