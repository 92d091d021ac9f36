//! What the simulation tests share: compiling a model of `tests/idioms/`,
//! the run options, running (a failure panics with the solver's message),
//! running both backends (they must agree to 1e-12), and columns by name.

use std::path::PathBuf;

use hydro::dsl::diagnostic::render_all;
use hydro::dsl::flat::FlatModel;
use hydro::dsl::library::Library;
use hydro::interpreted::InterpretedModel;
use hydro::{Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance, Trajectory};

/// The library for `tests/idioms/<file>`.
pub fn idiom_library(file: &str) -> Library {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("idioms")
        .join(file);
    Library::for_file_on(&path, file, &[])
}

/// Compile `model` of `lib` for the interpreter (a diagnostic panics).
pub fn compile(lib: &Library, model: &str) -> (InterpretedModel, FlatModel) {
    match InterpretedModel::compile(lib, model) {
        Ok(x) => x,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

/// `model` of `tests/idioms/<file>`, interpreted.
pub fn idiom(file: &str, model: &str) -> InterpretedModel {
    compile(&idiom_library(file), model).0
}

/// `model` of the built-in library and the system models, interpreted.
pub fn system(model: &str) -> (InterpretedModel, FlatModel) {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    assert!(lib.diagnostics.is_empty());
    compile(&lib, model)
}

/// From 0 to `t_end`, outputs every `dt`, the default method at the given
/// tolerances.
pub fn options(t_end: f64, dt: f64, rtol: f64, atol: f64) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(dt),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Scalar(atol),
            ..SolverOptions::default()
        },
    }
}

/// Simulate; a failure panics with its message.
pub fn run<M: Model>(m: &M, opts: &SimulationOptions) -> Trajectory {
    match hydro::simulate(m, opts) {
        Ok(t) => t,
        Err((e, _)) => panic!("the run fails: {e}"),
    }
}

/// Both backends, the generated code `native` and the interpreted tape
/// `interp`, which must agree to 1e-12 on every output; the native run.
pub fn both<N: Model, I: Model>(native: &N, interp: &I, opts: &SimulationOptions) -> Trajectory {
    let a = run(native, opts);
    let b = run(interp, opts);
    assert_eq!(a.names, b.names);
    assert_eq!(a.values.len(), b.values.len());
    for (k, (p, q)) in a.values.iter().zip(&b.values).enumerate() {
        let name = &a.names[k % a.names.len()];
        assert!(
            (p - q).abs() <= 1e-12 * (1.0 + p.abs().max(q.abs())),
            "`{name}`: {p} (native) vs {q} (interpreted)"
        );
    }
    a
}

/// The column `name` (panics if there is none).
pub fn col(t: &Trajectory, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_else(|| panic!("no column {name}"))
}
