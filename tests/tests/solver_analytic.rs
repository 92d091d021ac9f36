//! Analytic solutions: linear systems with known exponentials, and the
//! convergence order of the BDF formulas at fixed order and step.

use hydro::solver::bdf::Bdf;
use hydro::solver::radau::Radau5;
use hydro::solver::stepper::Stepper;
use hydro::{simulate, Method, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};

/// `y' = A y` with `A = [[-a, w, 0], [-w, -a, 0], [0, 0, -lambda]]`: a damped
/// rotation and a stiff decay, `y(0) = (1, 0, 1)`. Exact:
/// `y = (e^{-at} cos wt, -e^{-at} sin wt, e^{-lambda t})`.
struct Linear {
    a: f64,
    w: f64,
    lambda: f64,
}

impl Linear {
    fn exact(&self, t: f64) -> [f64; 3] {
        let e = (-self.a * t).exp();
        [
            e * (self.w * t).cos(),
            -e * (self.w * t).sin(),
            (-self.lambda * t).exp(),
        ]
    }
}

const NAMES: [&str; 3] = ["u", "v", "s"];

impl Model for Linear {
    fn n_states(&self) -> usize {
        3
    }
    fn n_outputs(&self) -> usize {
        3
    }
    fn state_name(&self, i: usize) -> &str {
        NAMES[i]
    }
    fn output_name(&self, i: usize) -> &str {
        NAMES[i]
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x.copy_from_slice(&[1.0, 0.0, 1.0]);
    }
    fn eval(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = -self.a * y[0] + self.w * y[1];
        f[1] = -self.w * y[0] - self.a * y[1];
        f[2] = -self.lambda * y[2];
    }
    fn jacobian_dense(&self, _t: f64, _y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        j[0] = -self.a;
        j[1] = -self.w;
        j[3] = self.w;
        j[4] = -self.a;
        j[8] = -self.lambda;
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

fn run_linear(m: &Linear, rtol: f64, analytic: bool) -> (f64, hydro::Stats) {
    let (worst, stats) = run_linear_with(
        m,
        OutputTimes::Intervals(100),
        Tolerance::Scalar(rtol),
        Tolerance::Scalar(rtol * 1e-3),
        analytic,
    );
    (worst.into_iter().fold(0.0, f64::max), stats)
}

/// The worst error of each component over all output times (dense output
/// included), and the statistics.
fn run_linear_with(
    m: &Linear,
    output: OutputTimes,
    rtol: Tolerance,
    atol: Tolerance,
    analytic: bool,
) -> ([f64; 3], hydro::Stats) {
    run_model(m, m, output, rtol, atol, analytic)
}

/// [`run_linear_with`] for `model`, a form of the linear system `m`.
fn run_model<M: Model>(
    model: &M,
    m: &Linear,
    output: OutputTimes,
    rtol: Tolerance,
    atol: Tolerance,
    analytic: bool,
) -> ([f64; 3], hydro::Stats) {
    let method = SolverOptions::default().method;
    run_model_with(model, m, output, rtol, atol, analytic, method)
}

/// [`run_model`] with the given method.
fn run_model_with<M: Model>(
    model: &M,
    m: &Linear,
    output: OutputTimes,
    rtol: Tolerance,
    atol: Tolerance,
    analytic: bool,
    method: Method,
) -> ([f64; 3], hydro::Stats) {
    let opts = SimulationOptions {
        t0: 0.0,
        t_end: 10.0,
        output,
        solver: SolverOptions {
            rtol,
            atol,
            analytic_jacobian: analytic,
            method,
            ..Default::default()
        },
    };
    let tr = match simulate(model, &opts) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    let mut worst = [0.0f64; 3];
    for i in 0..tr.len() {
        let ex = m.exact(tr.t[i]);
        for ((w, a), b) in worst.iter_mut().zip(tr.row(i)).zip(ex) {
            *w = w.max((a - b).abs());
        }
    }
    (worst, tr.stats)
}

#[test]
fn output_times_come_from_the_interpolant_without_forcing_steps() {
    let m = Linear {
        a: 0.1,
        w: 2.0,
        lambda: 1e4,
    };
    let run = |k| {
        run_linear_with(
            &m,
            OutputTimes::Intervals(k),
            Tolerance::Scalar(1e-6),
            Tolerance::Scalar(1e-9),
            true,
        )
    };
    let (e1, s1) = run(1);
    let (e1000, s1000) = run(1000);
    println!(
        "1 interval: {} steps; 1000 intervals: {} steps",
        s1.steps, s1000.steps
    );
    // the same step sequence, whatever the number of outputs
    assert_eq!(s1.steps, s1000.steps);
    assert_eq!(s1.f_evals, s1000.f_evals);
    // and the values between the steps are as accurate as the steps
    let worst = e1000.into_iter().fold(0.0, f64::max);
    assert!(worst < 2e-4, "error {worst:e} at 1000 outputs");
    assert!(e1.into_iter().fold(0.0, f64::max) <= worst);
}

#[test]
fn a_tolerance_per_variable_controls_that_variable() {
    // `s` decays from 1 to 0 within 1 ms; afterwards only its absolute
    // tolerance bounds its error, while `u` and `v` keep theirs
    let m = Linear {
        a: 0.1,
        w: 2.0,
        lambda: 1e4,
    };
    let run = |atol_s: f64| {
        run_linear_with(
            &m,
            OutputTimes::Intervals(100),
            Tolerance::Scalar(1e-6),
            Tolerance::Vector(vec![1e-9, 1e-9, atol_s]),
            true,
        )
        .0
    };
    let loose = run(1e-3);
    let tight = run(1e-12);
    println!("atol(s) 1e-3: errors {loose:?}; atol(s) 1e-12: errors {tight:?}");
    assert!(loose[2] < 1e-2, "s within its loose tolerance: {loose:?}");
    assert!(
        tight[2] < 1e-3 * loose[2],
        "s follows its own atol: {loose:?} {tight:?}"
    );
    // u and v stay within what their unchanged tolerances ask
    for e in [loose[0], loose[1], tight[0], tight[1]] {
        assert!(e < 2e-4, "u, v: {loose:?} {tight:?}");
    }
}

#[test]
fn linear_system_error_follows_the_tolerance() {
    let m = Linear {
        a: 0.1,
        w: 2.0,
        lambda: 1e4,
    };
    for method in [Method::Ndf, Method::Radau5] {
        let mut last = f64::INFINITY;
        for rtol in [1e-4, 1e-6, 1e-8] {
            let (worst, stats) = run_model_with(
                &m,
                &m,
                OutputTimes::Intervals(100),
                Tolerance::Scalar(rtol),
                Tolerance::Scalar(rtol * 1e-3),
                true,
                method,
            );
            let err = worst.into_iter().fold(0.0, f64::max);
            println!(
                "{method:?} rtol {rtol:e}: max error {err:e} (dense output included), {} steps",
                stats.steps
            );
            // global error within a modest multiple of the tolerance
            assert!(
                err < 200.0 * rtol,
                "{method:?} rtol {rtol:e}: error {err:e}"
            );
            assert!(err < last, "error must fall with the tolerance");
            last = err;
        }
    }
}

/// [`Linear`] with the Jacobian only in sparse form (a fixed pattern and
/// its values), as a large generated model offers it.
struct SparseOnly<'a>(&'a Linear);

const PATTERN: [(usize, usize); 5] = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 2)];

impl Model for SparseOnly<'_> {
    fn n_states(&self) -> usize {
        3
    }
    fn n_outputs(&self) -> usize {
        3
    }
    fn state_name(&self, i: usize) -> &str {
        NAMES[i]
    }
    fn output_name(&self, i: usize) -> &str {
        NAMES[i]
    }
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        self.0.start(x, z)
    }
    fn eval(&self, t: f64, y: &[f64], z: &[f64], m: &[bool], f: &mut [f64], g: &mut [f64]) {
        self.0.eval(t, y, z, m, f, g)
    }
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &PATTERN
    }
    fn jacobian_sparse(&self, _t: f64, _x: &[f64], _z: &[f64], _m: &[bool], v: &mut [f64]) -> bool {
        let l = &self.0;
        v.copy_from_slice(&[-l.a, -l.w, l.w, -l.a, -l.lambda]);
        true
    }
    fn outputs(&self, t: f64, x: &[f64], z: &[f64], m: &[bool], y: &mut [f64]) {
        self.0.outputs(t, x, z, m, y)
    }
}

#[test]
fn sparse_jacobian_drives_the_solver_like_the_dense_one() {
    let m = Linear {
        a: 0.1,
        w: 2.0,
        lambda: 1e4,
    };
    let (err_dense, dense) = run_linear(&m, 1e-6, true);
    let (err, sparse) = run_model(
        &SparseOnly(&m),
        &m,
        OutputTimes::Intervals(100),
        Tolerance::Scalar(1e-6),
        Tolerance::Scalar(1e-9),
        true,
    );
    let err = err.into_iter().fold(0.0, f64::max);
    // the same matrix, so the same run: no finite differences
    assert_eq!(sparse.f_evals_jacobian, 0, "{sparse:?}");
    assert_eq!(sparse.steps, dense.steps);
    assert_eq!(sparse.jac_evals, dense.jac_evals);
    assert_eq!(err, err_dense);
    assert!(err < 2e-4, "error {err:e}");
}

#[test]
fn finite_difference_jacobian_gives_the_same_accuracy() {
    let m = Linear {
        a: 0.1,
        w: 2.0,
        lambda: 1e4,
    };
    let (err, stats) = run_linear(&m, 1e-6, false);
    assert!(err < 2e-4, "error {err:e}");
    assert!(stats.f_evals_jacobian > 0, "finite differences were used");
}

/// `y' = -2 (y - cos t) - sin t`, exact `y = cos t` for `y(0) = 1`.
struct Forced;

impl Model for Forced {
    fn n_states(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        1
    }
    fn state_name(&self, _i: usize) -> &str {
        "y"
    }
    fn output_name(&self, _i: usize) -> &str {
        "y"
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x[0] = 1.0;
    }
    fn eval(&self, t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = -2.0 * (y[0] - t.cos()) - t.sin();
    }
    fn jacobian_dense(&self, _t: f64, _y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        j[0] = -2.0;
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
    }
}

/// Global error at t = 1 of BDF-k (or NDF-k) at constant step `h`, started
/// from exact values.
fn fixed_step_error(method: Method, k: usize, h: f64) -> f64 {
    let model = Forced;
    let opts = SolverOptions {
        max_order: 5,
        method,
        ..Default::default()
    };
    let mut bdf = match Bdf::new(&model, &opts) {
        Ok(b) => b,
        Err(e) => panic!("{e}"),
    };
    bdf.accept_all = true;
    let past: Vec<Vec<f64>> = (0..=k).map(|j| vec![(-(j as f64) * h).cos()]).collect();
    bdf.set_history(0.0, h, &past);
    let steps = (1.0 / h).round() as usize;
    for _ in 0..steps {
        if let Err(e) = bdf.step(f64::INFINITY) {
            panic!("{e}");
        }
        assert_eq!(bdf.k_used, k);
    }
    (bdf.y()[0] - bdf.t.cos()).abs()
}

/// Global error at t = 1 of Radau IIA at constant step `h`.
fn radau_fixed_step_error(h: f64) -> f64 {
    let model = Forced;
    let opts = SolverOptions {
        method: Method::Radau5,
        ..Default::default()
    };
    let mut radau = match Radau5::new(&model, &opts) {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    };
    radau.fixed_step = true;
    if let Err(e) = radau.restart(0.0, &[1.0], h) {
        panic!("{e}");
    }
    let steps = (1.0 / h).round() as usize;
    for _ in 0..steps {
        if let Err(e) = radau.step(f64::INFINITY) {
            panic!("{e}");
        }
        assert!((radau.h_used - h).abs() < 1e-15);
    }
    (radau.y()[0] - radau.t.cos()).abs()
}

#[test]
fn radau_iia_converges_at_order_5() {
    let e1 = radau_fixed_step_error(1.0 / 10.0);
    let e2 = radau_fixed_step_error(1.0 / 20.0);
    let order = (e1 / e2).log2();
    println!("Radau IIA: error {e1:e} -> {e2:e}, observed order {order:.2}");
    assert!((order - 5.0).abs() < 0.3, "observed order {order:.2}");
}

#[test]
fn convergence_order_at_fixed_order() {
    for method in [Method::Bdf, Method::Ndf] {
        for k in 1..=5 {
            let e1 = fixed_step_error(method, k, 1.0 / 40.0);
            let e2 = fixed_step_error(method, k, 1.0 / 80.0);
            let order = (e1 / e2).log2();
            println!("{method:?}{k}: error {e1:e} -> {e2:e}, observed order {order:.2}");
            assert!(
                (order - k as f64).abs() < 0.3,
                "{method:?}{k}: observed order {order:.2}"
            );
        }
    }
}

/// No step is longer than `max_step`, also where the step is stretched
/// onto a stop time (up to 25 % beyond the step the controller chose).
#[test]
fn max_step_bounds_every_step_including_the_last_before_a_stop() {
    // slow enough that the controller wants far longer steps than 0.3
    let m = Linear {
        a: 0.1,
        w: 0.2,
        lambda: 1.0,
    };
    let max_step = 0.3;
    let opts = SolverOptions {
        rtol: Tolerance::Scalar(1e-3),
        atol: Tolerance::Scalar(1e-6),
        max_step,
        ..Default::default()
    };
    let mut bdf = match Bdf::new(&m, &opts) {
        Ok(b) => b,
        Err(e) => panic!("{e}"),
    };
    if let Err(e) = bdf.restart(0.0, &[1.0, 0.0, 1.0], 0.01) {
        panic!("{e}");
    }
    let (mut longest, mut steps) = (0.0f64, 0);
    // each stop 0.35 after a point the steps reach at max_step, so that the
    // old stretch (1.25 · 0.3 ≥ 0.35) would have taken a step of 0.35
    for t_stop in [0.35, 3.35, 6.05, 9.35] {
        while bdf.t < t_stop {
            if let Err(e) = bdf.step(t_stop) {
                panic!("{e}");
            }
            longest = longest.max(bdf.h_used);
            steps += 1;
            // (as the driver does after every kept step)
            bdf.select_next();
        }
        assert!(
            (bdf.t - t_stop).abs() < 1e-12,
            "stopped at {} for {t_stop}",
            bdf.t
        );
        let ex = m.exact(bdf.t);
        for (a, b) in bdf.y().iter().zip(ex) {
            assert!((a - b).abs() < 1e-2, "at {}: {a} against {b}", bdf.t);
        }
    }
    println!("{steps} steps, longest {longest}");
    assert!(
        longest <= max_step * (1.0 + 1e-12),
        "a step of {longest} > max_step {max_step}"
    );
    // the bound was reached, so the test exercises it
    assert!(longest > 0.99 * max_step, "longest step {longest}");
}

/// `x' = -x`, `0 = z - sin 5t`: an algebraic unknown the states do not
/// depend on. Its values between the steps come from the interpolant, and
/// its accuracy there must be controlled too (events are located on it).
struct DrivenAlgebraic;

impl Model for DrivenAlgebraic {
    fn n_states(&self) -> usize {
        1
    }
    fn n_algebraic(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        2
    }
    fn state_name(&self, _i: usize) -> &str {
        "x"
    }
    fn algebraic_name(&self, _i: usize) -> &str {
        "z"
    }
    fn output_name(&self, i: usize) -> &str {
        ["x", "z"][i]
    }
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        x[0] = 1.0;
        z[0] = 0.0;
    }
    fn eval(&self, t: f64, x: &[f64], z: &[f64], _m: &[bool], f: &mut [f64], g: &mut [f64]) {
        f[0] = -x[0];
        g[0] = z[0] - (5.0 * t).sin();
    }
    fn jacobian_dense(&self, _t: f64, _x: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        // column-major [x, z] × [x, z]
        j.copy_from_slice(&[-1.0, 0.0, 0.0, 1.0]);
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
        y[1] = z[0];
    }
}

#[test]
fn an_algebraic_unknown_the_states_ignore_is_still_accurate_between_steps() {
    for method in [Method::Ndf, Method::Radau5] {
        for rtol in [1e-4, 1e-7] {
            let opts = SimulationOptions {
                t0: 0.0,
                t_end: 10.0,
                output: OutputTimes::Intervals(1000),
                solver: SolverOptions {
                    rtol: Tolerance::Scalar(rtol),
                    atol: Tolerance::Scalar(rtol),
                    method,
                    ..Default::default()
                },
            };
            let tr = match simulate(&DrivenAlgebraic, &opts) {
                Ok(t) => t,
                Err((e, _)) => panic!("{e}"),
            };
            let (mut ex, mut ez) = (0.0f64, 0.0f64);
            for i in 0..tr.len() {
                let t = tr.t[i];
                ex = ex.max((tr.row(i)[0] - (-t).exp()).abs());
                ez = ez.max((tr.row(i)[1] - (5.0 * t).sin()).abs());
            }
            println!(
                "{method:?} rtol {rtol:e}: x error {ex:.2e}, z error {ez:.2e}, {} steps",
                tr.stats.steps
            );
            assert!(ex < 100.0 * rtol, "{method:?} {rtol:e}: x error {ex:e}");
            assert!(ez < 100.0 * rtol, "{method:?} {rtol:e}: z error {ez:e}");
        }
    }
}

/// A failed step that ended on the stop time is retried shorter, not
/// stretched back onto the stop and failed again until the run gives up
/// (Radau's cut after a narrow failure is milder than the stretch of
/// 1.25): every one of 200 end times of [`Forced`] is reached, at three
/// tolerances.
#[test]
fn every_end_time_is_reached() {
    for method in [Method::Ndf, Method::Radau5] {
        for rtol in [1e-3, 1e-6, 1e-9] {
            for k in 0..200 {
                let t_end = 1.0 + 0.005 * k as f64 + 1e-4;
                let opts = SimulationOptions {
                    t0: 0.0,
                    t_end,
                    output: OutputTimes::Times(vec![t_end]),
                    solver: SolverOptions {
                        rtol: Tolerance::Scalar(rtol),
                        atol: Tolerance::Scalar(rtol),
                        method,
                        ..Default::default()
                    },
                };
                if let Err((e, _)) = simulate(&Forced, &opts) {
                    panic!("{method:?} rtol {rtol:e}, t_end {t_end}: {e}");
                }
            }
        }
    }
}

/// `x' = -x + z`, `0 = z² - 4`, starting from `z = z0`.
struct SquareRoot {
    z0: f64,
}

impl Model for SquareRoot {
    fn n_states(&self) -> usize {
        1
    }
    fn n_algebraic(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        1
    }
    fn state_name(&self, _i: usize) -> &str {
        "x"
    }
    fn algebraic_name(&self, _i: usize) -> &str {
        "z"
    }
    fn output_name(&self, _i: usize) -> &str {
        "x"
    }
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        x[0] = 1.0;
        z[0] = self.z0;
    }
    fn eval(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], f: &mut [f64], g: &mut [f64]) {
        f[0] = -x[0] + z[0];
        g[0] = z[0] * z[0] - 4.0;
    }
    fn jacobian_dense(&self, _t: f64, _x: &[f64], z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        // column-major [x, z] × [x, z]
        j.copy_from_slice(&[-1.0, 0.0, 1.0, 2.0 * z[0]]);
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
    }
}

/// The Newton iterations of the consistent initialization count in the
/// statistics: from an inconsistent start the same run costs exactly those
/// iterations (each with a Jacobian and an LU) more than from a consistent
/// one.
#[test]
fn the_work_of_consistent_initialization_is_counted() {
    for method in [Method::Ndf, Method::Radau5] {
        let stats = |z0: f64| {
            let opts = SimulationOptions {
                t0: 0.0,
                t_end: 1.0,
                output: OutputTimes::Intervals(10),
                solver: SolverOptions {
                    method,
                    ..Default::default()
                },
            };
            match simulate(&SquareRoot { z0 }, &opts) {
                Ok(t) => t.stats,
                Err((e, _)) => panic!("{e}"),
            }
        };
        let (near, far) = (stats(2.0), stats(1.0));
        println!("{method:?}: consistent start {near:?}\ninconsistent start {far:?}");
        assert_eq!(near.steps, far.steps);
        let extra = far.newton_iterations - near.newton_iterations;
        assert!(extra >= 2, "{method:?}: {extra} more Newton iterations");
        assert_eq!(far.lu_factorizations - near.lu_factorizations, extra);
        assert_eq!(far.jac_evals - near.jac_evals, extra);
        assert!(far.f_evals > near.f_evals);
    }
}
