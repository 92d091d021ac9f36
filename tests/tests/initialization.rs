//! Initial equations beyond start values: steady-state initialization
//! (`der(x) = 0`), an initial equation on an eliminated variable, one that
//! needs the algebraic unknowns of a DAE, and a hydraulic node at rest. Both
//! backends (the native type from `hydro_model!` and the
//! interpreted tape) are checked against closed forms or an independent
//! scalar root.

use hydro::interpreted::InterpretedModel;
use hydro::{hydro_model, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_dsl::library::Library;

/// The models, for both backends: `hydro_model!` reads the file at compile
/// time, the interpreter the same text.
const MODELS: &str = include_str!("data/initialization.hyd");

fn interpreted(name: &str) -> InterpretedModel {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    lib.load_text("initialization.hyd", MODELS);
    match InterpretedModel::compile(&lib, name) {
        Ok((m, _)) => m,
        Err(d) => panic!("{name} does not compile: {d:?}"),
    }
}

fn options(t_end: f64) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(t_end / 4.0),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-10),
            atol: Tolerance::Scalar(1e-12),
            ..Default::default()
        },
    }
}

fn run(m: &dyn Fn(&SimulationOptions) -> hydro::Trajectory, t_end: f64) -> hydro::Trajectory {
    m(&options(t_end))
}

fn column(traj: &hydro::Trajectory, name: &str) -> Vec<f64> {
    traj.column(name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

hydro_model!(Lag from "tests/data/initialization.hyd");

#[test]
fn steady_state_initialization_starts_at_rest() {
    let interp = interpreted("Lag");
    let native = Lag::default();
    assert_eq!(interp.initial_unknowns(), &[0]);
    assert_eq!(native.initial_unknowns(), &[0]);
    let sims: [&dyn Fn(&SimulationOptions) -> hydro::Trajectory; 2] = [
        &|o| hydro::simulate(&interp, o).map_err(|e| e.0).expect("runs"),
        &|o| hydro::simulate(&native, o).map_err(|e| e.0).expect("runs"),
    ];
    for sim in sims {
        let traj = run(sim, 2.0);
        // At rest from the start, and it stays there.
        for &x in &column(&traj, "x") {
            assert!((x - 3f64.sqrt()).abs() < 1e-9, "x = {x}");
        }
    }
}

hydro_model!(OnOutput from "tests/data/initialization.hyd");

#[test]
fn an_initial_equation_on_an_eliminated_variable_sets_the_state() {
    let interp = interpreted("OnOutput");
    let native = OnOutput::default();
    let sims: [&dyn Fn(&SimulationOptions) -> hydro::Trajectory; 2] = [
        &|o| hydro::simulate(&interp, o).map_err(|e| e.0).expect("runs"),
        &|o| hydro::simulate(&native, o).map_err(|e| e.0).expect("runs"),
    ];
    for sim in sims {
        let traj = run(sim, 1.0);
        let x = column(&traj, "x");
        // x(0) = (5 - 1)/2 = 2, then x = 2 exp(-t/tau).
        for (i, &t) in traj.t.iter().enumerate() {
            let want = 2.0 * (-t / 0.25f64).exp();
            assert!((x[i] - want).abs() < 1e-7, "x({t}) = {} vs {want}", x[i]);
        }
        assert_eq!(traj.t[0], 0.0);
        assert!((column(&traj, "y")[0] - 5.0).abs() < 1e-12);
    }
}

hydro_model!(DaeAtRest from "tests/data/initialization.hyd");

#[test]
fn initial_equations_are_solved_with_the_algebraic_unknowns() {
    let interp = interpreted("DaeAtRest");
    let native = DaeAtRest::default();
    assert_eq!(interp.n_algebraic(), 1, "z stays an algebraic unknown");
    let sims: [&dyn Fn(&SimulationOptions) -> hydro::Trajectory; 2] = [
        &|o| hydro::simulate(&interp, o).map_err(|e| e.0).expect("runs"),
        &|o| hydro::simulate(&native, o).map_err(|e| e.0).expect("runs"),
    ];
    for sim in sims {
        let traj = run(sim, 1.0);
        for (&x, &z) in column(&traj, "x").iter().zip(&column(&traj, "z")) {
            assert!(
                (x - 2.0).abs() < 1e-9 && (z - 1.0).abs() < 1e-9,
                "x = {x}, z = {z}"
            );
        }
    }
}

hydro_model!(SteadyNode from "tests/data/initialization.hyd");

/// A flow source feeding a volume drained through an orifice to the tank,
/// started in hydraulic equilibrium: the orifice passes the source's flow.
#[test]
fn a_hydraulic_node_starts_in_equilibrium() {
    let interp = interpreted("SteadyNode");
    let native = SteadyNode::default();
    for traj in [
        hydro::simulate(&interp, &options(0.1))
            .map_err(|e| e.0)
            .expect("runs"),
        hydro::simulate(&native, &options(0.1))
            .map_err(|e| e.0)
            .expect("runs"),
    ] {
        check_equilibrium(&traj);
    }
}

fn check_equilibrium(traj: &hydro::Trajectory) {
    // Independent: Q = Cd A sqrt(2/rho) p / (p^2 + dp_tr^2)^(1/4) by
    // bisection (the left side is increasing in p).
    let (q, cd, a, rho, dp_tr): (f64, f64, f64, f64, f64) = (2e-4, 0.7, 1e-5, 870.0, 1e4);
    let flow = |p: f64| cd * a * (2.0 / rho).sqrt() * p / (p * p + dp_tr * dp_tr).powf(0.25);
    let (mut lo, mut hi) = (0.0f64, 1e9f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if flow(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p_eq = 0.5 * (lo + hi);
    for &p in &column(traj, "vol.p") {
        assert!((p - p_eq).abs() < 1e-6 * p_eq, "p = {p} vs {p_eq}");
    }
    assert!((column(traj, "drain.q")[0] - q).abs() < 1e-12);
}

/// The symbolic Jacobian of the initial residuals against central finite
/// differences, at the start values, for every model of this file.
#[test]
fn initial_jacobians_match_finite_differences() {
    let models: Vec<Box<dyn Model>> = vec![
        Box::new(interpreted("Lag")),
        Box::new(Lag::default()),
        Box::new(interpreted("OnOutput")),
        Box::new(OnOutput::default()),
        Box::new(interpreted("DaeAtRest")),
        Box::new(DaeAtRest::default()),
        Box::new(interpreted("SteadyNode")),
        Box::new(SteadyNode::default()),
    ];
    for m in &models {
        let (n, nz, k) = (m.n_states(), m.n_algebraic(), m.initial_unknowns().len());
        assert!(k > 0);
        let nn = n + nz;
        let mut y = vec![0.0; nn];
        {
            let (x, z) = y.split_at_mut(n);
            m.start(x, z);
        }
        let mut modes = vec![false; m.n_zero_crossings()];
        m.initial_modes(0.0, &y[..n], &y[n..], &mut modes);
        let mut jac = vec![0.0; k * nn];
        assert!(m.initial_jacobian(0.0, &y[..n], &y[n..], &modes, &mut jac));
        let (mut rp, mut rm) = (vec![0.0; k], vec![0.0; k]);
        for c in 0..nn {
            let h = 1e-6 * y[c].abs().max(1.0);
            let mut yp = y.clone();
            yp[c] += h;
            m.initial_residual(0.0, &yp[..n], &yp[n..], &modes, &mut rp);
            yp[c] -= 2.0 * h;
            m.initial_residual(0.0, &yp[..n], &yp[n..], &modes, &mut rm);
            for r in 0..k {
                let fd = (rp[r] - rm[r]) / (2.0 * h);
                let exact = jac[r + c * k];
                assert!(
                    (fd - exact).abs() <= 1e-6 * exact.abs().max(1e-3),
                    "d r{r} / d y{c}: {exact} vs {fd}"
                );
            }
        }
    }
}
