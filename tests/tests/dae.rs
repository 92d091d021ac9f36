//! An implicit equation the compiler cannot solve symbolically becomes an
//! algebraic unknown of an index-1 DAE; both backends (the native type from
//! the inline form of `hydro_model!`, and the interpreted tape) integrate it,
//! and the result is checked against an independent RK4 integration with a
//! Newton solve of the constraint.

use hydro::interpreted::InterpretedModel;
use hydro::{hydro_model, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_dsl::library::Library;

const SOURCE: &str = r#"
model Implicit "x' = -y with y + y^3 = x: y is an algebraic unknown"
  parameter Real k = 2;
  Real x(start = 2, fixed = true), y(start = 1);
equation
  der(x) = -k * y;
  y + y ^ 3 = x;
end Implicit;
"#;

hydro_model!(
    Implicit,
    r#"
model Implicit "x' = -y with y + y^3 = x: y is an algebraic unknown"
  parameter Real k = 2;
  Real x(start = 2, fixed = true), y(start = 1);
equation
  der(x) = -k * y;
  y + y ^ 3 = x;
end Implicit;
"#
);

/// y from x by Newton on y + y^3 = x.
fn y_of(x: f64) -> f64 {
    let mut y = x.cbrt();
    for _ in 0..50 {
        let f = y + y * y * y - x;
        y -= f / (1.0 + 3.0 * y * y);
    }
    y
}

/// x(t) by classic RK4 with a small fixed step.
fn reference(t_end: f64) -> f64 {
    let (mut x, h) = (2.0f64, 1e-4);
    let n = (t_end / h).round() as usize;
    let f = |x: f64| -2.0 * y_of(x);
    for _ in 0..n {
        let k1 = f(x);
        let k2 = f(x + 0.5 * h * k1);
        let k3 = f(x + 0.5 * h * k2);
        let k4 = f(x + h * k3);
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    x
}

#[test]
fn implicit_equation_is_solved_as_an_index_1_dae() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    lib.load_text("implicit.hyd", SOURCE);
    let (interp, _) = InterpretedModel::compile(&lib, "Implicit")
        .map_err(|d| d.len())
        .expect("compiles");
    let native = Implicit::default();
    assert_eq!(interp.n_algebraic(), 1);
    assert_eq!(native.n_algebraic(), 1);
    let opts = SimulationOptions {
        t0: 0.0,
        t_end: 1.0,
        output: OutputTimes::Every(0.25),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-9),
            atol: Tolerance::Scalar(1e-11),
            ..Default::default()
        },
    };
    for traj in [
        hydro::simulate(&interp, &opts)
            .map_err(|e| e.0)
            .expect("interpreted runs"),
        hydro::simulate(&native, &opts)
            .map_err(|e| e.0)
            .expect("native runs"),
    ] {
        let (x, y) = (traj.column("x").expect("x"), traj.column("y").expect("y"));
        for (i, &t) in traj.t.iter().enumerate() {
            // The constraint holds along the trajectory, and y(0) was made
            // consistent from its guess.
            assert!(
                (y[i] + y[i].powi(3) - x[i]).abs() < 1e-8,
                "constraint at t = {t}"
            );
            let want = reference(t);
            assert!((x[i] - want).abs() < 1e-7, "x({t}) = {} vs {want}", x[i]);
        }
    }
}

hydro_model!(
    Collected,
    r#"
model Collected "y appears twice, linearly: solved symbolically, not a DAE"
  parameter Real a = 2;
  Real x(start = 1, fixed = true), y;
equation
  der(x) = -y;
  a * y + (y - x) / 2 = 0;
end Collected;
"#
);

#[test]
fn a_linear_equation_with_its_unknown_twice_is_solved_symbolically() {
    // a y + (y - x)/2 = 0 gives y = x / (2a + 1), so x = e^(-t/(2a+1)).
    let m = Collected::default();
    assert_eq!(
        m.n_algebraic(),
        0,
        "y is assigned, not an algebraic unknown"
    );
    let opts = SimulationOptions {
        t_end: 2.0,
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-8),
            atol: Tolerance::Scalar(1e-10),
            ..Default::default()
        },
        ..Default::default()
    };
    let r = hydro::simulate(&m, &opts).map_err(|e| e.0).expect("runs");
    let x = r.last("x").expect("x");
    let y = r.last("y").expect("y");
    let exact = (-2.0f64 / 5.0).exp();
    assert!((x - exact).abs() < 1e-6, "x(2) = {x}, exact {exact}");
    assert!((y - exact / 5.0).abs() < 1e-6, "y(2) = {y}");
}
