//! Failure paths: typed errors with t, h and the variable, and the
//! trajectory up to the failure.

use hydro::{simulate, Method, Model, OutputTimes, SimulationOptions, SolverError, SolverOptions};

/// Every test runs with both families of methods.
const METHODS: [Method; 2] = [Method::Ndf, Method::Radau5];

fn opts(t_end: f64, method: Method) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Intervals(100),
        solver: SolverOptions {
            method,
            ..SolverOptions::default()
        },
    }
}

/// The sizes, names, start value and output of a model with one state
/// `$name`, starting at `$start`, that is also its one output.
macro_rules! one_state {
    ($name:literal, $start:expr) => {
        fn n_states(&self) -> usize {
            1
        }
        fn n_outputs(&self) -> usize {
            1
        }
        fn state_name(&self, _i: usize) -> &str {
            $name
        }
        fn output_name(&self, _i: usize) -> &str {
            $name
        }
        fn start(&self, x: &mut [f64], _z: &mut [f64]) {
            x[0] = $start;
        }
        fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
            y[0] = x[0];
        }
    };
}

/// `y' = -y` that returns NaN once `t > 0.5`.
struct NanAfterHalf;

impl Model for NanAfterHalf {
    one_state!("y", 1.0);
    fn eval(&self, t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = if t > 0.5 { f64::NAN } else { -y[0] };
    }
}

#[test]
fn nan_model_fails_with_non_finite() {
    for method in METHODS {
        nan_model_fails_with_non_finite_with(method);
    }
}

fn nan_model_fails_with_non_finite_with(method: Method) {
    println!("{method:?}");
    let (err, tr) = match simulate(&NanAfterHalf, &opts(1.0, method)) {
        Ok(_) => panic!("a NaN model must fail"),
        Err(v) => v,
    };
    println!("{err}; stats {:?}", tr.stats);
    assert!(matches!(err, SolverError::NonFinite { .. }), "{err:?}");
    assert_eq!(err.variable(), "y");
    assert!((err.t() - 0.5).abs() < 1e-9, "t = {}", err.t());
    // the trajectory up to the failure (just short of 0.5): outputs 0,
    // 0.01, …, 0.49
    assert_eq!(tr.len(), 50);
    let y = tr.last("y").unwrap_or(f64::NAN);
    assert!((y - (-0.49f64).exp()).abs() < 1e-4, "y(0.49) = {y}");
    assert!((tr.t_reached - 0.5).abs() < 1e-9);
}

/// `a' = -a + c/10`, `b' = -b + c/10`, `c' = -c`, with `c'` NaN once
/// `t > 0.5`: the iteration matrix couples `c` into `a` and `b`, so the LU
/// solve spreads the NaN over every component of the Newton correction.
struct NanInThird;

impl Model for NanInThird {
    fn n_states(&self) -> usize {
        3
    }
    fn n_outputs(&self) -> usize {
        3
    }
    fn state_name(&self, i: usize) -> &str {
        ["a", "b", "c"][i.min(2)]
    }
    fn output_name(&self, i: usize) -> &str {
        self.state_name(i)
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x.copy_from_slice(&[1.0, 2.0, 3.0]);
    }
    fn eval(&self, t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = -y[0] + 0.1 * y[2];
        f[1] = -y[1] + 0.1 * y[2];
        f[2] = if t > 0.5 { f64::NAN } else { -y[2] };
    }
    fn jacobian_dense(&self, _t: f64, _y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        // column-major: ∂f/∂a, ∂f/∂b, ∂f/∂c
        j.copy_from_slice(&[-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.1, 0.1, -1.0]);
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

#[test]
fn non_finite_failure_names_the_state_whose_derivative_is_nan() {
    for method in METHODS {
        non_finite_failure_names_the_state_whose_derivative_is_nan_with(method);
    }
}

fn non_finite_failure_names_the_state_whose_derivative_is_nan_with(method: Method) {
    println!("{method:?}");
    let (err, _) = match simulate(&NanInThird, &opts(1.0, method)) {
        Ok(_) => panic!("a NaN model must fail"),
        Err(v) => v,
    };
    assert!(matches!(err, SolverError::NonFinite { .. }), "{err:?}");
    // not `a`, the first non-finite component of the correction
    assert_eq!(err.variable(), "c", "{err}");
    assert!((err.t() - 0.5).abs() < 1e-9, "t = {}", err.t());
}

/// `y' = y²`, `y(0) = 1`: blows up at t = 1.
struct BlowUp;

impl Model for BlowUp {
    one_state!("y", 1.0);
    fn eval(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = y[0] * y[0];
    }
    fn jacobian_dense(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        j[0] = 2.0 * y[0];
        true
    }
}

#[test]
fn blow_up_underflows_the_step_size() {
    for method in METHODS {
        blow_up_underflows_the_step_size_with(method);
    }
}

fn blow_up_underflows_the_step_size_with(method: Method) {
    println!("{method:?}");
    let (err, tr) = match simulate(&BlowUp, &opts(2.0, method)) {
        Ok(_) => panic!("a blow-up must fail"),
        Err(v) => v,
    };
    println!("{err}; stats {:?}", tr.stats);
    assert!(
        matches!(err, SolverError::StepSizeUnderflow { .. }),
        "{err:?}"
    );
    // y = 1/(1 - t) blows up at t = 1; the step shrinks with the distance
    // to the pole until it reaches the round-off limit of t
    assert!((err.t() - 1.0).abs() < 1e-3, "t = {}", err.t());
    assert!(err.h() > 0.0 && err.h() < 1e-12, "h = {}", err.h());
    assert_eq!(err.variable(), "y");
    // every output time up to the failure was recorded, none after it:
    // 0, 0.02, …, 0.98 (and 1.0 where the numerical pole lies just
    // beyond the exact one)
    let due = (0..=100).filter(|&i| 0.02 * i as f64 <= err.t()).count();
    assert!((50..=51).contains(&due), "t = {}", err.t());
    assert_eq!(tr.len(), due);
}

/// `y' = 0` up to t = 0.5, then `y' = 1e4`: a jump that no zero-crossing
/// function reports, so the error test must find it.
struct UnreportedJump;

impl Model for UnreportedJump {
    one_state!("y", 1.0);
    fn eval(&self, t: f64, _y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = if t > 0.5 { 1e4 } else { 0.0 };
    }
    fn jacobian_dense(&self, _t: f64, _y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        j[0] = 0.0;
        true
    }
}

#[test]
fn too_many_failures_on_one_step_are_reported() {
    for method in METHODS {
        too_many_failures_on_one_step_are_reported_with(method);
    }
}

fn too_many_failures_on_one_step_are_reported_with(method: Method) {
    println!("{method:?}");
    // the step across the jump fails the error test; at most two failures
    // per step stop the run there, before the step could shrink onto it
    let mut o = opts(1.0, method);
    o.solver.max_failures = 2;
    let (err, tr) = match simulate(&UnreportedJump, &o) {
        Ok(_) => panic!("two failures per step cannot cross the jump"),
        Err(v) => v,
    };
    println!("{err}; stats {:?}", tr.stats);
    let SolverError::TooManyFailures { failures, kind, .. } = &err else {
        panic!("expected TooManyFailures, got {err:?}");
    };
    assert_eq!(*failures, 2);
    assert_eq!(*kind, "error test");
    // stopped at the jump: at the start of the failing step, within the
    // steps of a few ms that the failures cut around it
    assert!(
        (0.45..0.52).contains(&err.t()),
        "t = {}, h = {}",
        err.t(),
        err.h()
    );
    assert_eq!(err.variable(), "y");
    // the trajectory up to the failure: y = 1 exactly before the jump
    assert!(!tr.is_empty());
    for i in 0..tr.len() {
        assert!(tr.t[i] <= err.t() + 1e-12);
        if tr.t[i] <= 0.5 {
            assert!(
                (tr.row(i)[0] - 1.0).abs() < 1e-12,
                "y({}) = {}",
                tr.t[i],
                tr.row(i)[0]
            );
        }
    }
}

/// `x' = -sqrt(x)` for `x(0) = 1`, NaN for `x < 0` (as `sqrt` is). Exact:
/// `x = (1 - t/2)²` until `x` reaches 0 at `t = 2`. A trial step that
/// overshoots below 0 makes the model return NaN; the step must fail and
/// shrink, not the run. Counts the evaluations that returned NaN.
#[derive(Default)]
struct SqrtDecay {
    nan_evals: std::sync::atomic::AtomicUsize,
}

impl Model for SqrtDecay {
    one_state!("x", 1.0);
    fn eval(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = -y[0].sqrt();
        if f[0].is_nan() {
            self.nan_evals
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
    fn jacobian_dense(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        j[0] = -0.5 / y[0].sqrt();
        true
    }
}

#[test]
fn a_nan_in_a_trial_step_shrinks_the_step_not_the_run() {
    for method in METHODS {
        a_nan_in_a_trial_step_shrinks_the_step_not_the_run_with(method);
    }
}

fn a_nan_in_a_trial_step_shrinks_the_step_not_the_run_with(method: Method) {
    println!("{method:?}");
    // towards t = 2 the solution approaches 0 and Newton iterates of the
    // longer trial steps overshoot below it, where sqrt gives NaN
    // (Radau's extrapolated starting values overshoot only closer to 2)
    let t_end = if method == Method::Radau5 {
        1.9999
    } else {
        1.99
    };
    let mut o = opts(t_end, method);
    o.solver.rtol = hydro::Tolerance::Scalar(1e-3);
    o.solver.atol = hydro::Tolerance::Scalar(1e-6);
    let model = SqrtDecay::default();
    let tr = match simulate(&model, &o) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    let nans = model.nan_evals.load(std::sync::atomic::Ordering::Relaxed);
    println!("{nans} NaN evaluations; stats {:?}", tr.stats);
    assert!(nans > 0, "no trial produced NaN: the test does not test");
    // NaN trials were rejected as convergence failures and recovered from
    assert!(tr.stats.rejected_convergence > 0, "{:?}", tr.stats);
    for i in 0..tr.len() {
        let t = tr.t[i];
        let exact = (1.0 - 0.5 * t).powi(2);
        assert!(
            (tr.row(i)[0] - exact).abs() < 2e-3,
            "x({t}) = {}",
            tr.row(i)[0]
        );
    }
    assert!((tr.t[tr.len() - 1] - t_end).abs() < 1e-12);
}

/// The sizes and names of a DAE with one state `x` and one algebraic
/// unknown `z`, both output.
macro_rules! one_state_x_one_algebraic_z {
    () => {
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
    };
}

/// `x' = -x`, `0 = z² + 1`: no real consistent `z`.
struct NoConsistentZ;

impl Model for NoConsistentZ {
    one_state_x_one_algebraic_z!();
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        x[0] = 1.0;
        z[0] = 0.3;
    }
    fn eval(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], f: &mut [f64], g: &mut [f64]) {
        f[0] = -x[0];
        g[0] = z[0] * z[0] + 1.0;
    }
    fn outputs(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
        y[1] = z[0];
    }
}

#[test]
fn inconsistent_dae_start_is_reported() {
    for method in METHODS {
        inconsistent_dae_start_is_reported_with(method);
    }
}

fn inconsistent_dae_start_is_reported_with(method: Method) {
    println!("{method:?}");
    let (err, tr) = match simulate(&NoConsistentZ, &opts(1.0, method)) {
        Ok(_) => panic!("no consistent start exists"),
        Err(v) => v,
    };
    println!("{err}");
    match &err {
        SolverError::InconsistentInitialization { t, residual, .. } => {
            assert_eq!(*t, 0.0);
            assert!(*residual >= 1.0, "z² + 1 >= 1, got {residual}");
        }
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(err.variable(), "z");
    assert!(tr.is_empty());
}

#[test]
fn max_steps_returns_the_partial_trajectory() {
    for method in METHODS {
        max_steps_returns_the_partial_trajectory_with(method);
    }
}

fn max_steps_returns_the_partial_trajectory_with(method: Method) {
    println!("{method:?}");
    let mut o = opts(1.0, method);
    o.solver.max_steps = 5;
    let (err, tr) = match simulate(&BlowUp, &o) {
        Ok(_) => panic!("5 steps cannot reach the end"),
        Err(v) => v,
    };
    assert!(
        matches!(err, SolverError::MaxSteps { max_steps: 5, .. }),
        "{err:?}"
    );
    assert_eq!(tr.stats.steps, 5);
    assert!(tr.t_reached > 0.0 && tr.t_reached < 1.0);
    assert!(tr.t.iter().all(|&t| t <= tr.t_reached));
}

#[test]
fn invalid_tolerances_are_rejected() {
    for method in METHODS {
        invalid_tolerances_are_rejected_with(method);
    }
}

fn invalid_tolerances_are_rejected_with(method: Method) {
    println!("{method:?}");
    let mut o = opts(1.0, method);
    o.solver.rtol = hydro::Tolerance::Vector(vec![1e-6, 1e-6]);
    o.solver.atol = hydro::Tolerance::Scalar(-1.0);
    match simulate(&BlowUp, &o) {
        Err((SolverError::Invalid(msg), _)) => assert!(msg.contains('y'), "{msg}"),
        other => panic!("unexpected {other:?}"),
    }
}

/// `x' = -1`, `0 = s(x)·(z - x)` with `s(x) = max(x - 0.5, 0)`: for
/// `x <= 0.5` (from t = 0.5 on) the algebraic equation no longer depends on
/// `z`, so the iteration matrix is singular in the column of `z`.
struct LosesItsAlgebraicVariable;

impl Model for LosesItsAlgebraicVariable {
    one_state_x_one_algebraic_z!();
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        x[0] = 1.0;
        z[0] = 1.0;
    }
    fn eval(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], f: &mut [f64], g: &mut [f64]) {
        f[0] = -1.0;
        g[0] = (x[0] - 0.5).max(0.0) * (z[0] - x[0]);
    }
    fn jacobian_dense(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], j: &mut [f64]) -> bool {
        // column-major [x, z] × [x, z]
        let s = (x[0] - 0.5).max(0.0);
        let ds = if x[0] > 0.5 { 1.0 } else { 0.0 };
        j[0] = 0.0;
        j[1] = ds * (z[0] - x[0]) - s;
        j[2] = 0.0;
        j[3] = s;
        true
    }
    fn outputs(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
        y[1] = z[0];
    }
}

#[test]
fn singular_iteration_matrix_is_reported() {
    for method in METHODS {
        singular_iteration_matrix_is_reported_with(method);
    }
}

fn singular_iteration_matrix_is_reported_with(method: Method) {
    println!("{method:?}");
    let mut o = opts(2.0, method);
    // many steps, so that the Jacobian is re-evaluated (every 50 steps) at
    // a point past t = 0.5
    o.solver.max_step = 0.005;
    let (err, tr) = match simulate(&LosesItsAlgebraicVariable, &o) {
        Ok(_) => panic!("a singular iteration matrix must stop the run"),
        Err(v) => v,
    };
    println!("{err}; stats {:?}", tr.stats);
    let SolverError::SingularMatrix { t, h, ref variable } = err else {
        panic!("expected SingularMatrix, got {err:?}");
    };
    assert_eq!(variable, "z");
    assert_eq!(err.variable(), "z");
    // singular only where x = 1 - t <= 0.5; reported at the start of the
    // step, within at most 50 steps of 0.005 (plus the cuts) past it
    assert!((0.5..=0.75).contains(&t), "t = {t}");
    assert!(h > 0.0 && h <= 0.005, "h = {h}");
    assert!((tr.t_reached - t).abs() < 1e-12);
    // the trajectory up to the failure: x = 1 - t exactly (BDF is exact
    // on linear solutions), z = x while the equation determines it
    assert!(!tr.is_empty());
    for i in 0..tr.len() {
        let (ti, row) = (tr.t[i], tr.row(i));
        assert!(ti <= t + 1e-12);
        assert!((row[0] - (1.0 - ti)).abs() < 1e-9, "x({ti}) = {}", row[0]);
        if ti < 0.45 {
            assert!((row[1] - row[0]).abs() < 1e-6, "z({ti}) = {}", row[1]);
        }
    }
    // outputs every 0.02 up to the failure
    assert_eq!(tr.len(), (t / 0.02).floor() as usize + 1);
}

/// Two states: `a' = 0` and `b'` jumping at t = 0.5 (no zero crossing
/// reports it): the failure must name `b`, not the first state.
struct JumpInSecond;

impl Model for JumpInSecond {
    fn n_states(&self) -> usize {
        2
    }
    fn n_outputs(&self) -> usize {
        2
    }
    fn state_name(&self, i: usize) -> &str {
        ["a", "b"][i]
    }
    fn output_name(&self, i: usize) -> &str {
        ["a", "b"][i]
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x.fill(1.0);
    }
    fn eval(&self, t: f64, _y: &[f64], _z: &[f64], _m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = 0.0;
        f[1] = if t > 0.5 { 1e4 } else { 0.0 };
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

#[test]
fn too_many_failures_name_the_variable_at_fault() {
    for method in METHODS {
        let mut o = opts(1.0, method);
        o.solver.max_failures = 2;
        let (err, _) = match simulate(&JumpInSecond, &o) {
            Ok(_) => panic!("{method:?}: two failures per step cannot cross the jump"),
            Err(v) => v,
        };
        println!("{method:?}: {err}");
        assert!(
            matches!(err, SolverError::TooManyFailures { .. }),
            "{err:?}"
        );
        assert_eq!(err.variable(), "b", "{method:?}: {err}");
    }
}

#[test]
fn an_invalid_step_growth_is_rejected() {
    for method in METHODS {
        for growth in [f64::NAN, 0.5] {
            let mut o = opts(1.0, method);
            o.solver.max_step_growth = growth;
            match simulate(&BlowUp, &o) {
                Err((SolverError::Invalid(msg), _)) => {
                    assert!(msg.contains("max_step_growth"), "{msg}")
                }
                other => panic!("{method:?}, growth {growth}: unexpected {other:?}"),
            }
        }
    }
}
