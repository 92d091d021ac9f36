//! The Modelica idioms of `tests/idioms/`, each against an independent
//! reference: a closed form (stated in the model file's header), or the
//! text a rule of the specification gives. Several of them gave a wrong
//! answer without a word before hydro supported the idiom: a record bound
//! as a whole kept its defaults, assertions and ranges were never checked,
//! nominal values were dropped.

use std::path::PathBuf;

use hydro::interpreted::InterpretedModel;
use hydro::{Model, SimulationOptions, SolverError, Trajectory};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::flatten::Options;
use hydro_dsl::library::Library;

fn file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("idioms")
        .join(name)
}

/// `model` of idiom file `name` (with the built-in library), flattened with
/// `options`.
fn compile_with(name: &str, model: &str, options: &Options) -> InterpretedModel {
    let path = file(name);
    let lib = Library::for_file_on(&path, name, &[]);
    assert!(
        lib.diagnostics.is_empty(),
        "{}",
        render_all(&lib.diagnostics, &lib.sources, false)
    );
    match InterpretedModel::compile_with(&lib, model, options) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

fn compile(name: &str, model: &str) -> InterpretedModel {
    compile_with(name, model, &Options::default())
}

fn options(t_end: f64, dt: f64, rtol: f64) -> SimulationOptions {
    hydro_tests::harness::options(t_end, dt, rtol, rtol * 1e-2)
}

fn run(m: &InterpretedModel, t_end: f64, dt: f64, rtol: f64) -> Trajectory {
    hydro_tests::harness::run(m, &options(t_end, dt, rtol))
}

fn fail(m: &InterpretedModel, t_end: f64, dt: f64) -> (SolverError, Trajectory) {
    match hydro::simulate(m, &options(t_end, dt, 1e-8)) {
        Ok(_) => panic!("the run must fail"),
        Err(x) => x,
    }
}

/// The largest deviation of column `name` from `f(t)`.
fn deviation(traj: &Trajectory, name: &str, f: impl Fn(f64) -> f64) -> f64 {
    let col = traj
        .column(name)
        .unwrap_or_else(|| panic!("no column {name}"));
    traj.t
        .iter()
        .zip(&col)
        .map(|(&t, &v)| (v - f(t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_record_reaches_its_component_as_one_binding_a_constructor_or_fields() {
    let mut m = compile("record_binding.hyd", "RecordBinding");
    let traj = run(&m, 2.0, 0.01, 1e-9);
    for osc in ["whole", "constructed", "fields"] {
        let dev = deviation(&traj, &format!("{osc}.x"), |t| (5.0 * t).cos());
        assert!(dev < 1e-5, "{osc}: x deviates from cos(5t) by {dev}");
        let w = m.parameter(
            m.parameter_index(&format!("{osc}.data.w"))
                .expect("a parameter"),
        );
        assert!((w - 5.0).abs() < 1e-12, "{osc}.data.w = {w}");
    }
    // a field of the record parameter, set: the component bound to it follows
    hydro::model::set_parameter_by_name(&mut m, "d1.m", 8.0).expect("settable");
    let traj = run(&m, 2.0, 0.01, 1e-9);
    let dev = deviation(&traj, "whole.x", |t| (2.5 * t).cos());
    assert!(dev < 1e-5, "whole.x deviates from cos(2.5t) by {dev}");
    // and the record bound by a constructor keeps its own values
    let dev = deviation(&traj, "constructed.x", |t| (5.0 * t).cos());
    assert!(dev < 1e-5, "{dev}");
}

#[test]
fn records_pass_through_functions_and_nest() {
    let m = compile("record_function.hyd", "RecordFunction");
    let traj = run(&m, 1.0, 0.1, 1e-8);
    let pi = std::f64::consts::PI;
    let (d, r) = (0.1f64, 0.056f64);
    let piston = pi / 4.0 * d * d;
    let annulus = pi / 4.0 * (d * d - r * r);
    let p = |name: &str| m.parameter(m.parameter_index(name).expect("a parameter"));
    assert!((p("A.piston") - piston).abs() < 1e-15);
    assert!((p("A.annulus") - annulus).abs() < 1e-15);
    assert_eq!(p("cyl.geo.D"), 0.1);
    assert_eq!(p("cyl.stroke"), 0.5);
    assert!(deviation(&traj, "p1", |t| 1000.0 * t / piston) < 1e-6);
    assert!(deviation(&traj, "p2", |t| 1000.0 * t / annulus) < 1e-6);
}

#[test]
fn assertions_act_before_the_run_at_initialization_during_it_and_in_functions() {
    // on parameters: before the run, with nothing computed
    let (e, traj) = fail(&compile("assertions.hyd", "ParameterAssert"), 1.0, 0.1);
    let SolverError::Assertion {
        t,
        message,
        location,
        ..
    } = &e
    else {
        panic!("{e}");
    };
    assert_eq!(*t, 0.0);
    assert_eq!(
        message,
        "rod diameter 0.056 must be smaller than the bore 0.05"
    );
    assert!(location.ends_with("assertions.hyd:14:3"), "{location}");
    assert!(traj.is_empty());
    // at initialization
    let (e, traj) = fail(&compile("assertions.hyd", "InitialAssert"), 1.0, 0.1);
    let SolverError::Assertion { t, message, .. } = &e else {
        panic!("{e}");
    };
    assert_eq!((*t, message.as_str()), (0.0, "x = 2 starts above 1"));
    assert!(traj.is_empty());
    // during the run: at the instant the limit is reached, the results up
    // to it kept
    let (e, traj) = fail(&compile("assertions.hyd", "RunAssert"), 1.0, 0.01);
    let SolverError::Assertion { t, message, .. } = &e else {
        panic!("{e}");
    };
    assert!((t - 0.35).abs() < 1e-9, "at t = {t}");
    assert_eq!(message, "x = 0.7 reached the limit");
    assert!((traj.t_reached - 0.35).abs() < 1e-9);
    let last = *traj.t.last().expect("rows");
    assert!((0.34..=0.35).contains(&last), "last row at {last}");
    // inside a function
    let (e, _) = fail(&compile("assertions.hyd", "FunctionAssert"), 2.0, 0.01);
    let SolverError::Assertion { t, message, .. } = &e else {
        panic!("{e}");
    };
    assert!((t - 1.0).abs() < 1e-9, "at t = {t}");
    assert!(
        message.starts_with("safeSqrt of the negative number -"),
        "{message}"
    );
    // a warning: once, and the run goes on
    let traj = run(&compile("assertions.hyd", "WarningAssert"), 1.0, 0.01, 1e-8);
    assert_eq!(traj.warnings.len(), 1, "{:?}", traj.warnings);
    assert!((traj.warnings[0].t - 0.25).abs() < 1e-9);
    assert_eq!(traj.warnings[0].message, "x passed 0.25");
    assert_eq!(traj.t_reached, 1.0);
}

#[test]
fn string_writes_each_type_as_c_printf_does() {
    let (e, _) = fail(&compile("string_format.hyd", "Formats"), 1.0, 0.1);
    let SolverError::Assertion { message, .. } = &e else {
        panic!("{e}");
    };
    // python3: '[%g|%.3g|%-10g|%10g|%g|%d|%s|%s|%8.3f|%g]' % (x, x, x, x,
    // 1.5e-7, 42, 'true', 'hold', x, 123456789.0) with x = 3.14159265358979
    assert_eq!(
        message,
        "[3.14159|3.14|3.14159   |   3.14159|1.5e-07|42|true|hold|   3.142|1.23457e+08]"
    );
}

#[test]
fn ranges_warn_for_variables_and_stop_for_parameters() {
    let mut m = compile("ranges.hyd", "Ranges");
    let traj = run(&m, 5.0, 0.01, 1e-9);
    let above = (2.0f64 / 3.0).asin();
    let below = std::f64::consts::PI + above;
    assert_eq!(traj.warnings.len(), 2, "{:?}", traj.warnings);
    assert!(
        (traj.warnings[0].t - above).abs() < 1e-6,
        "{:?}",
        traj.warnings[0]
    );
    assert!(
        traj.warnings[0].message.contains("`p`")
            && traj.warnings[0].message.contains("above its maximum 2")
    );
    assert!(
        (traj.warnings[1].t - below).abs() < 1e-6,
        "{:?}",
        traj.warnings[1]
    );
    assert!(traj.warnings[1].message.contains("below its minimum 0"));
    assert_eq!(traj.t_reached, 5.0);
    // a parameter out of range: an error before the run
    let i = m.parameter_index("V").expect("a parameter");
    m.set_parameter(i, -1.0);
    let (e, traj) = fail(&m, 5.0, 0.01);
    let SolverError::Assertion {
        t,
        message,
        variable,
        ..
    } = &e
    else {
        panic!("{e}");
    };
    assert_eq!((*t, variable.as_str()), (0.0, "V"));
    assert!(message.contains("below its minimum 0"), "{message}");
    assert!(traj.is_empty());
}

#[test]
fn nominal_scales_the_absolute_tolerance() {
    let m = compile("nominal.hyd", "Nominal");
    let exact = |t: f64| 1e-9 * (-t).exp();
    let rel = |traj: &Trajectory| deviation(traj, "c", exact) / 1e-9;
    let traj = run(&m, 5.0, 0.05, 1e-6);
    assert!(
        rel(&traj) < 1e-4,
        "relative error {} with the nominal",
        rel(&traj)
    );
    // the same run without the nominal: the default absolute tolerance is
    // ten times the variable, and the answer has no digit
    let mut o = options(5.0, 0.05, 1e-6);
    o.solver.atol_from_nominal = false;
    let traj = hydro::simulate(&m, &o).map_err(|e| e.0).expect("runs");
    assert!(
        rel(&traj) > 1e-2,
        "relative error {} without it",
        rel(&traj)
    );
}

#[test]
fn a_conditional_component_goes_with_its_connections() {
    let (q, v, b, g, gl) = (1e-4, 1e-3, 1e9, 1e-11, 4e-11);
    let exact = |gt: f64| move |t: f64| q / gt * (1.0 - (-gt * b / v * t).exp());
    let with = compile("conditional.hyd", "Conditional");
    let traj = run(&with, 0.2, 0.002, 1e-9);
    let dev = deviation(&traj, "volume.p", exact(g + gl));
    assert!(dev < 1e-3 * q / (g + gl), "{dev}");
    assert!(traj.index_of("leak.q").is_some());
    // useLeak is structural: flattened again without the leak
    let m = compile("conditional.hyd", "Conditional");
    let i = m.parameter_index("useLeak").expect("a parameter");
    assert!(m.parameter_is_structural(i));
    let options = Options {
        overrides: vec![("useLeak".into(), 0.0)],
        ..Options::default()
    };
    let without = compile_with("conditional.hyd", "Conditional", &options);
    let traj = run(&without, 0.2, 0.002, 1e-9);
    let dev = deviation(&traj, "volume.p", exact(g));
    assert!(dev < 1e-3 * q / g, "{dev}");
    assert!(traj.index_of("leak.q").is_none());
}

#[test]
fn replaceable_classes_and_components_take_their_redeclarations() {
    let laminar = |g: f64, dp: f64| g * dp;
    let turbulent = |k: f64, dp: f64| k * dp.signum() * dp.abs().sqrt();
    let m = compile("replaceable.hyd", "Circuit");
    let traj = run(&m, 1.0, 0.05, 1e-8);
    assert!(deviation(&traj, "laminar.q", |t| laminar(1e-10, 1e5 * t)) < 1e-15);
    assert!(deviation(&traj, "turbulent.q", |t| turbulent(2e-6, 1e5 * t)) < 1e-12);
    assert!(deviation(&traj, "direct.q", |_| laminar(1e-10, 2e5)) < 1e-15);
    assert!(deviation(&traj, "tight.q", |_| laminar(5e-11, 1e5)) < 1e-15);
    let m = compile("replaceable.hyd", "Redeclared");
    let traj = run(&m, 1.0, 0.05, 1e-8);
    assert!(deviation(&traj, "direct.q", |_| turbulent(3e-6, 4e4)) < 1e-15);
    assert!(traj.index_of("direct.G").is_none());
}

#[test]
fn enumerations_choose_modes_and_set_by_literal() {
    let mut m = compile("enumeration.hyd", "Modes.Circuit");
    let traj = run(&m, 1.0, 0.1, 1e-8);
    for (valve, opening, code) in [
        ("up", 1.0, 1.0),
        ("still", 0.0, 2.0),
        ("down", -0.5, 3.0),
        ("chosen", 0.0, 2.0),
    ] {
        assert!(
            deviation(&traj, &format!("{valve}.y"), |t| opening * t) < 1e-12,
            "{valve}"
        );
        assert_eq!(traj.last(&format!("{valve}.code")), Some(code), "{valve}");
    }
    let i = m.parameter_index("mode").expect("a parameter");
    let lower = hydro::model::parse_parameter_value(&m, i, "Mode.lower").expect("a literal");
    assert_eq!(lower, 3.0);
    assert_eq!(
        hydro::model::parse_parameter_value(&m, i, "Modes.Mode.lift"),
        Some(1.0)
    );
    assert_eq!(hydro::model::parse_parameter_value(&m, i, "sideways"), None);
    hydro::model::set_parameter_by_name(&mut m, "mode", lower).expect("settable");
    let traj = run(&m, 1.0, 0.1, 1e-8);
    assert!(deviation(&traj, "chosen.y", |t| -0.5 * t) < 1e-12);
    assert!(hydro::model::set_parameter_by_name(&mut m, "mode", 4.0).is_err());
}

#[test]
fn a_parameter_with_fixed_false_is_determined_at_initialization() {
    let m = compile("initial_parameter.hyd", "Preload");
    let traj = run(&m, 1.0, 0.1, 1e-9);
    assert!(deviation(&traj, "L0", |_| 0.7) < 1e-9);
    assert!(deviation(&traj, "L_half", |_| 0.35) < 1e-9);
    assert!(deviation(&traj, "x", |_| 0.2) < 1e-9);
}

#[test]
fn der_of_an_expression_follows_the_chain_rule() {
    let m = compile("derivative.hyd", "Derivative");
    let traj = run(&m, 2.0, 0.1, 1e-9);
    assert!(deviation(&traj, "v", |t| 3.0 / 2.0 * t) < 1e-7);
    assert!(deviation(&traj, "y", |t| 1.0 / (1.0 + t)) < 1e-6);
    assert!(deviation(&traj, "z", |t| (1.0 + t) * (1.0 + t)) < 1e-6);
}

#[test]
fn functions_with_loops_returns_and_several_outputs_inline_exactly() {
    let m = compile("functions.hyd", "Functions.Use");
    let traj = run(&m, 1.0, 0.05, 1e-8);
    assert!(deviation(&traj, "s", |_| 10.0) == 0.0);
    assert!(deviation(&traj, "k", |_| 4.0) == 0.0);
    assert!(deviation(&traj, "c", |t| (t - 0.5).clamp(0.0, 0.2)) < 1e-12);
    assert!(deviation(&traj, "lo", |t| t.min(1.0 - t)) < 1e-12);
    assert!(deviation(&traj, "hi", |t| t.max(1.0 - t)) < 1e-12);
    // a while loop whose iterations depend on its input
    assert!(deviation(&traj, "r", |t| (1.0 + 100.0 * t).sqrt()) < 1e-10);
    // n is structural (the loops unroll for it): a new value needs a new
    // translation, which gives the new sum
    let i = m.parameter_index("n").expect("a parameter");
    assert!(m.parameter_is_structural(i));
    let options = Options {
        overrides: vec![("n".into(), 6.0)],
        ..Options::default()
    };
    let m = compile_with("functions.hyd", "Functions.Use", &options);
    let traj = run(&m, 1.0, 0.05, 1e-8);
    assert_eq!(traj.last("s"), Some(21.0));
}

// The same idioms compiled to Rust: the native backend gives the same
// checks, messages and types, and a compiled model refuses to set a
// structural parameter.
hydro::hydro_model!(NativeConditional = Conditional from "idioms/conditional.hyd");
hydro::hydro_model!(NativeRanges = Ranges from "idioms/ranges.hyd");
hydro::hydro_model!(NativeFormats = Formats from "idioms/string_format.hyd");
hydro::hydro_model!(NativeModes = Modes.Circuit from "idioms/enumeration.hyd");

#[test]
fn a_compiled_model_refuses_to_set_a_structural_parameter() {
    let mut m = NativeConditional::default();
    let e = m.set("useLeak", 0.0).expect_err("structural");
    assert!(
        matches!(e, hydro::model::ParameterError::Structural(ref n) if n == "useLeak"),
        "{e}"
    );
    assert!(e.to_string().contains("structural"), "{e}");
    // a parameter that is not structural is set as usual
    m.set("q", 2e-4).expect("settable");
}

#[test]
fn native_and_interpreted_checks_agree() {
    // ranges: the same warnings at the same instants
    let a = run_native(&NativeRanges::default(), 5.0, 0.01);
    let b = run(&compile("ranges.hyd", "Ranges"), 5.0, 0.01, 1e-9);
    // (the same file, named as each backend loaded it)
    let strip = |t: &Trajectory| -> Vec<(f64, String)> {
        t.warnings
            .iter()
            .map(|w| (w.t, w.message.clone()))
            .collect()
    };
    assert_eq!(strip(&a), strip(&b));
    assert_eq!(a.warnings.len(), 2);
    assert!(a.warnings[0].location.ends_with("ranges.hyd:10:8"));
    // messages built by the generated code, and by the interpreter
    let native = hydro::simulate(&NativeFormats::default(), &options(1.0, 0.1, 1e-8));
    let interp = hydro::simulate(
        &compile("string_format.hyd", "Formats"),
        &options(1.0, 0.1, 1e-8),
    );
    let (
        Err((SolverError::Assertion { message: x, .. }, _)),
        Err((SolverError::Assertion { message: y, .. }, _)),
    ) = (native, interp)
    else {
        panic!("both fail their assertion");
    };
    assert_eq!(x, y);
    assert_eq!(
        x,
        "[3.14159|3.14|3.14159   |   3.14159|1.5e-07|42|true|hold|   3.142|1.23457e+08]"
    );
    // types: an enumeration parameter and Integer outputs
    let n = NativeModes::default();
    let i = compile("enumeration.hyd", "Modes.Circuit");
    let k = n.parameter_index("mode").expect("a parameter");
    assert_eq!(n.parameter_type(k), i.parameter_type(k));
    assert!(matches!(
        n.parameter_type(k),
        hydro::model::ValueType::Enumeration(_)
    ));
    assert_eq!(
        hydro::model::parse_parameter_value(&n, k, "lower"),
        Some(3.0)
    );
    for o in 0..n.n_outputs() {
        assert_eq!(n.output_type(o), i.output_type(o), "{}", n.output_name(o));
    }
}

fn run_native<M: Model>(m: &M, t_end: f64, dt: f64) -> Trajectory {
    match hydro::simulate(m, &options(t_end, dt, 1e-9)) {
        Ok(t) => t,
        Err((e, _)) => panic!("the run fails: {e}"),
    }
}

// ---------------------------------------------------------------- arrays

use nalgebra::{DMatrix, DVector};

/// The solution of der(x) = M x + b from x0 at t: e^{Mt} x0 + M^-1 (e^{Mt} - I) b.
fn linear_solution(m: &DMatrix<f64>, b: &DVector<f64>, x0: &DVector<f64>, t: f64) -> DVector<f64> {
    let e = (m * t).exp();
    let n = m.nrows();
    let forced = m
        .clone()
        .lu()
        .solve(&((&e - DMatrix::identity(n, n)) * b))
        .expect("M is invertible");
    &e * x0 + forced
}

/// The largest deviation of columns `names` from the linear solution, over
/// the output instants, relative to `scale`.
fn linear_deviation(
    traj: &Trajectory,
    names: &[String],
    m: &DMatrix<f64>,
    b: &DVector<f64>,
    x0: &DVector<f64>,
) -> f64 {
    let cols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| traj.column(n).unwrap_or_else(|| panic!("no column {n}")))
        .collect();
    let mut worst = 0.0f64;
    for (k, &t) in traj.t.iter().enumerate() {
        let x = linear_solution(m, b, x0, t);
        for (i, c) in cols.iter().enumerate() {
            worst = worst.max((c[k] - x[i]).abs());
        }
    }
    worst
}

#[test]
fn a_state_space_model_with_matrices_follows_its_matrix_exponential() {
    let m = compile("arrays.hyd", "StateSpace");
    let traj = run(&m, 3.0, 0.05, 1e-9);
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, -2.0, -1.0, 0.5, 0.0, 0.0, -3.0]);
    let b = DVector::from_vec(vec![0.0, 2.0, 4.0]); // B u
    let x0 = DVector::from_vec(vec![1.0, 0.0, -1.0]);
    let names: Vec<String> = (1..=3).map(|i| format!("x[{i}]")).collect();
    let dev = linear_deviation(&traj, &names, &a, &b, &x0);
    assert!(dev < 1e-6, "x deviates from e^(At) by {dev}");
    // y = C x
    let (x1, x3, y) = (
        traj.column("x[1]").expect("x[1]"),
        traj.column("x[3]").expect("x[3]"),
        traj.column("y[1]").expect("y[1]"),
    );
    for k in 0..traj.len() {
        assert!((y[k] - (x1[k] + x3[k])).abs() < 1e-12);
    }
}

#[test]
fn a_heat_rod_of_for_equations_follows_its_matrix_exponential() {
    let mut m = compile("arrays.hyd", "HeatRod");
    let traj = run(&m, 20.0, 0.5, 1e-9);
    let rod = |n: usize, alpha: f64, t_left: f64| {
        let k = alpha * (n as f64).powi(2); // alpha/dx^2 with L = 1
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n {
            a[(i, i)] = if i == n - 1 { -k } else { -2.0 * k };
            if i > 0 {
                a[(i, i - 1)] = k;
            }
            if i + 1 < n {
                a[(i, i + 1)] = k;
            }
        }
        let mut b = DVector::zeros(n);
        b[0] = k * t_left;
        (a, b)
    };
    let (a, b) = rod(10, 1e-2, 100.0);
    let names: Vec<String> = (1..=10).map(|i| format!("T[{i}]")).collect();
    let dev = linear_deviation(&traj, &names, &a, &b, &DVector::zeros(10));
    assert!(dev < 1e-4, "T deviates from the exponential by {dev} K");
    // the reductions: E = sum(T) dx, T_max = max(T) (the cell next to the
    // held end, as heat flows from it)
    let last = linear_solution(&a, &b, &DVector::zeros(10), 20.0);
    let e = traj.last("E").expect("E");
    assert!((e - last.sum() * 0.1).abs() < 1e-5, "E = {e}");
    assert!((traj.last("T_max").expect("T_max") - last.max()).abs() < 1e-4);
    // the held temperature is a parameter as any other
    hydro::model::set_parameter_by_name(&mut m, "T_left", 50.0).expect("settable");
    let traj = run(&m, 20.0, 0.5, 1e-9);
    let (a, b) = rod(10, 1e-2, 50.0);
    assert!(linear_deviation(&traj, &names, &a, &b, &DVector::zeros(10)) < 1e-4);
}

#[test]
fn the_size_of_a_rod_is_structural_and_a_new_one_translates_anew() {
    let m = compile("arrays.hyd", "HeatRod");
    let i = m.parameter_index("n").expect("a parameter");
    assert!(m.parameter_is_structural(i));
    assert_eq!(m.n_states(), 10);
    let options = Options {
        overrides: vec![("n".into(), 25.0)],
        ..Options::default()
    };
    let m = compile_with("arrays.hyd", "HeatRod", &options);
    assert_eq!(m.n_states(), 25);
    let traj = run(&m, 5.0, 0.5, 1e-9);
    assert!(traj.column("T[25]").is_some());
}

#[test]
fn robertson_written_with_a_vector_matches_the_published_reference() {
    let m = compile("arrays.hyd", "Robertson");
    let traj = run(&m, 40.0, 4.0, 1e-10);
    // Hairer and Wanner, Solving ODEs II; the same values in the test set
    // of Mazzia and Magherini (ROBER at t = 40)
    let want = [0.715_827_068_7, 9.185_534_765e-6, 0.284_163_745_7];
    for (i, w) in want.iter().enumerate() {
        let got = traj.last(&format!("y[{}]", i + 1)).expect("a column");
        assert!(
            (got - w).abs() <= 2e-6 * w,
            "y[{}] = {got}, the reference {w}",
            i + 1
        );
    }
    // the mass is conserved: sum(y) = 1
    assert!(deviation(&traj, "total", |_| 1.0) < 1e-9);
}

#[test]
fn a_line_of_arrays_of_components_follows_its_matrix_exponential() {
    let m = compile("arrays.hyd", "SegmentedLine");
    let traj = run(&m, 5.0, 0.05, 1e-9);
    // the states [q_1..q_n, p_1..p_n]: L dq_i = p_(i-1) - p_i - R q_i
    // (p_0 = 1, the source), C_i dp_i = q_i - q_(i+1) (q_(n+1) = 0)
    let (n, l, r) = (8usize, 1.0, 2.0);
    let c: Vec<f64> = (0..n)
        .map(|i| 1e-3 + (2e-3 - 1e-3) * i as f64 / (n - 1) as f64)
        .collect();
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    let mut b = DVector::zeros(2 * n);
    for i in 0..n {
        a[(i, i)] = -r / l;
        a[(i, n + i)] = -1.0 / l;
        if i > 0 {
            a[(i, n + i - 1)] = 1.0 / l;
        }
        a[(n + i, i)] = 1.0 / c[i];
        if i + 1 < n {
            a[(n + i, i + 1)] = -1.0 / c[i];
        }
    }
    b[0] = 1.0 / l;
    let mut names: Vec<String> = (1..=n).map(|i| format!("b[{i}].q")).collect();
    names.extend((1..=n).map(|i| format!("c[{i}].p")));
    let dev = linear_deviation(&traj, &names, &a, &b, &DVector::zeros(2 * n));
    assert!(
        dev < 1e-5,
        "the line deviates from the exponential by {dev}"
    );
    // the connections: b[i].b and c[i].port share one pressure, and the
    // flow of each set sums to zero
    for i in 1..n {
        let pb = traj.column(&format!("b[{i}].b.p")).expect("b.p");
        let pc = traj.column(&format!("c[{i}].port.p")).expect("port.p");
        let pa = traj.column(&format!("b[{}].a.p", i + 1)).expect("a.p");
        assert_eq!(pb, pc);
        assert_eq!(pb, pa);
    }
}

#[test]
fn functions_loop_over_arrays_and_assign_elements_and_slices() {
    let m = compile("arrays.hyd", "ArrayFunctions");
    let traj = run(&m, 1.0, 0.05, 1e-8);
    let c = [1.0, -2.0, 0.5, 3.0];
    assert!(
        deviation(&traj, "p", |t| c[0]
            + c[1] * t
            + c[2] * t * t
            + c[3] * t.powi(3))
            < 1e-12
    );
    for i in 0..4 {
        let want = |t: f64| c[..=i].iter().sum::<f64>() * t;
        assert!(deviation(&traj, &format!("s[{}]", i + 1), want) < 1e-12);
        assert!(deviation(&traj, &format!("ramp[{}]", i + 1), |t| (i + 1) as f64 * t) < 1e-12);
    }
    for i in 0..5 {
        let want = |t: f64| {
            let mut v = [3.0 * t, 1.0, -t, 2.0, 0.5];
            v.sort_by(f64::total_cmp);
            v[i]
        };
        assert!(deviation(&traj, &format!("sorted[{}]", i + 1), want) < 1e-12);
    }
    assert!(deviation(&traj, "y[1]", |t| t + 2.0 - 3.0) < 1e-12);
    assert!(deviation(&traj, "y[2]", |t| 4.0 * t + 5.0 - 6.0) < 1e-12);
    for (i, k) in [1.0, 2.0, 4.0, 5.0].iter().enumerate() {
        assert!(deviation(&traj, &format!("e[{}]", i + 1), |t| k * t) < 1e-12);
    }
    assert!(deviation(&traj, "squares", |_| c.iter().map(|x| x * x).sum()) < 1e-12);
    // a matrix of variables and parameters, named by its two subscripts
    assert!(deviation(&traj, "M[1,1]", |t| t) == 0.0);
    assert!(deviation(&traj, "M[1,2]", |_| c[0]) == 0.0);
    assert!(deviation(&traj, "M[2,1]", |t| 2.0 * t) < 1e-15);
    assert!(deviation(&traj, "M[2,2]", |_| c[1]) == 0.0);
}
