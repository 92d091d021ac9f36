//! Cross-crate tests live in tests/tests/; this library holds the test
//! problems shared by tests and benches.

pub mod harness;
pub mod lifting_spec;
pub mod platform_spec;
pub mod problems;

use hydro::{SimulationOptions, SolverOptions, Tolerance};

/// Run a test-set problem to its end with the given tolerances and return
/// the solution at the end and the statistics.
pub fn run_problem<M: hydro::Model>(
    p: &problems::Problem<M>,
    rtol: f64,
    atol: f64,
) -> Result<(Vec<f64>, hydro::Stats), hydro::SolverError> {
    run_problem_with(p, rtol, atol, SolverOptions::default().method)
}

/// [`run_problem`] with the given method.
pub fn run_problem_with<M: hydro::Model>(
    p: &problems::Problem<M>,
    rtol: f64,
    atol: f64,
    method: hydro::Method,
) -> Result<(Vec<f64>, hydro::Stats), hydro::SolverError> {
    let opts = SimulationOptions {
        t0: 0.0,
        t_end: p.t_end,
        output: hydro::OutputTimes::Times(vec![p.t_end]),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Scalar(atol),
            method,
            ..Default::default()
        },
    };
    match hydro::simulate(&p.model, &opts) {
        Ok(tr) => Ok((tr.final_state, tr.stats)),
        Err((e, _)) => Err(e),
    }
}

/// Run `f` on a thread with a 1 GiB stack, as the command line and
/// `hydro_model!` run the compiler: its phases recurse over expression
/// trees, and the test data holds an expression 10,000 deep
/// (`tests/tests/data/deep_sum.hyd`), too deep for a test thread's stack.
pub fn with_large_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    match std::thread::Builder::new()
        .stack_size(1 << 30)
        .spawn(f)
        .expect("a thread")
        .join()
    {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}
