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

/// The classic fourth-order Runge–Kutta method with the fixed step `h`
/// from `y0` at `t = 0`, the solution at each of `times` (increasing; a
/// time between steps gets the step nearest below it, so `h` should divide
/// them). For the independent references of the tests.
pub fn rk4<const N: usize>(
    mut f: impl FnMut(f64, &[f64; N]) -> [f64; N],
    y0: [f64; N],
    times: &[f64],
    h: f64,
) -> Vec<[f64; N]> {
    let axpy = |y: &[f64; N], a: f64, k: &[f64; N]| -> [f64; N] {
        std::array::from_fn(|i| y[i] + a * k[i])
    };
    let (mut t, mut y) = (0.0f64, y0);
    let mut out = Vec::with_capacity(times.len());
    for &tq in times {
        while t < tq - 0.5 * h {
            let k1 = f(t, &y);
            let k2 = f(t + 0.5 * h, &axpy(&y, 0.5 * h, &k1));
            let k3 = f(t + 0.5 * h, &axpy(&y, 0.5 * h, &k2));
            let k4 = f(t + h, &axpy(&y, h, &k3));
            y = std::array::from_fn(|i| {
                y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
            t += h;
        }
        out.push(y);
    }
    out
}

/// The largest difference of `name` between `a` and the reference `b` at
/// their common output instants, relative to the variable's range in `b`.
pub fn range_deviation(a: &Trajectory, b: &Trajectory, name: &str) -> f64 {
    let (ca, cb) = (col(a, name), col(b, name));
    let lo = cb.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = cb.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let range = (hi - lo).max(1e-12);
    ca.iter()
        .zip(&cb)
        .map(|(x, y)| (x - y).abs() / range)
        .fold(0.0, f64::max)
}

/// A line of `n` library volumes joined by orifices, from a 10 MPa source
/// to a tank, as `.hyd` text (model `Line`): the scale benchmark's model
/// and the sparse LU's test.
pub fn line_text(n: usize) -> String {
    format!(
        "model Line \"A line of {n} volumes joined by orifices\"\n  \
         Hydro.Sources.Tank src(p = 10e6);\n  Hydro.Sources.Tank tank(p = 0);\n  \
         Hydro.Volumes.Volume v[{n}](each V = 1e-4, each B = 1e9, each p_start = 0);\n  \
         Hydro.Valves.Orifice o[{m}](each A = 1e-5);\n\
         equation\n  connect(src.port, o[1].port_a);\n  \
         for k in 1:{n} loop\n    connect(o[k].port_b, v[k].port);\n    connect(v[k].port, o[k + 1].port_a);\n  end for;\n  \
         connect(o[{m}].port_b, tank.port);\nend Line;\n",
        m = n + 1
    )
}

/// The `.hyd` files of the test data, sorted in each directory: the tests'
/// own (`tests/data`) and the compiler's flattening and code-generation
/// cases.
pub fn test_data_files() -> Vec<PathBuf> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in [
        root.join("tests/data"),
        root.join("../hydro-dsl/tests/data/codegen"),
        root.join("../hydro-dsl/tests/data/flatten"),
    ] {
        let mut in_dir: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "hyd"))
            .collect();
        in_dir.sort();
        files.extend(in_dir);
    }
    files
}
