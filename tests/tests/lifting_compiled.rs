//! The lifting system compiled from `models/lifting_system.hyd` (interpreted
//! backend) against the hand-written implementation of the shared spec
//! (`tests/src/lifting_spec.rs`): the same right-hand side at the same
//! states, the same Jacobian, and the same trajectories.

use hydro::interpreted::InterpretedModel;
use hydro::Model;
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;
use hydro_tests::lifting_spec::LiftingSystem;

fn compiled(model: &str) -> InterpretedModel {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    assert!(lib.diagnostics.is_empty());
    match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

/// States of `spec` in the order of `m`'s states (by name).
fn permutation(m: &InterpretedModel, spec: &LiftingSystem) -> Vec<usize> {
    (0..m.n_states())
        .map(|i| {
            (0..spec.n_states())
                .find(|&j| spec.state_name(j) == m.state_name(i))
                .unwrap_or_else(|| panic!("spec has no state {}", m.state_name(i)))
        })
        .collect()
}

#[test]
fn right_hand_sides_agree_at_many_states() {
    for (name, spec) in [
        ("Fig16", LiftingSystem::fig16()),
        ("Fig17", LiftingSystem::fig17()),
    ] {
        let m = compiled(name);
        assert_eq!(m.n_states(), 11, "{name}");
        assert_eq!(
            m.n_algebraic(),
            0,
            "{name}: the lifting system is an explicit ODE"
        );
        let perm = permutation(&m, &spec);
        // States spread over the operating range, including both stops.
        let base = [7e6, 6e6, 5e6, 3e-4, 1e-3, 4e6, 0.1, 0.04, 3e6, 0.09, 0.05];
        for k in 0..40 {
            let s = (k as f64 * 0.37).sin();
            let mut xs = [0.0; 11];
            for (j, b) in base.iter().enumerate() {
                xs[j] = b * (1.0 + 0.8 * ((j + 1) as f64 * s).sin());
            }
            // Visit the stops: below 0, above the stroke.
            xs[6] = if k % 5 == 0 {
                -2e-4
            } else if k % 7 == 0 {
                0.5003
            } else {
                xs[6]
            };
            xs[3] = if k % 3 == 0 { -6e-4 } else { xs[3] }; // gap A closed
            let t = 0.01 + 0.12 * k as f64;
            let x: Vec<f64> = perm.iter().map(|&j| xs[j]).collect();
            let mut modes_m = vec![false; m.n_zero_crossings()];
            m.initial_modes(t, &x, &[], &mut modes_m);
            let mut modes_s = vec![false; spec.n_zero_crossings()];
            spec.initial_modes(t, &xs, &[], &mut modes_s);
            let mut dm = vec![0.0; 11];
            m.eval(t, &x, &[], &modes_m, &mut dm, &mut []);
            let mut ds = vec![0.0; 11];
            spec.eval(t, &xs, &[], &modes_s, &mut ds, &mut []);
            for i in 0..11 {
                let (a, b) = (dm[i], ds[perm[i]]);
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(1e-3),
                    "{name} k={k}: d/dt {} compiled {a} spec {b}",
                    m.state_name(i)
                );
            }
        }
    }
}

#[test]
fn compiled_jacobian_matches_finite_differences() {
    let m = compiled("Fig16");
    let n = m.n_states();
    // a state away from the switching points, given by name (the order of
    // the states is the compiler's)
    let at = [
        ("supply.p", 7e6),
        ("divider.psA", 6.1e6),
        ("divider.psB", 5.2e6),
        ("divider.xs", 3e-4),
        ("divider.vs", 1e-3),
        ("cylA.p", 4e6),
        ("cylA.x", 0.1),
        ("cylA.v", 0.04),
        ("cylB.p", 3e6),
        ("cylB.x", 0.09),
        ("cylB.v", 0.05),
    ];
    assert_eq!(n, at.len());
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let name = m.state_name(i);
            at.iter()
                .find(|(s, _)| *s == name)
                .unwrap_or_else(|| panic!("a state {name}"))
                .1
        })
        .collect();
    let mut modes = vec![false; m.n_zero_crossings()];
    m.initial_modes(1.0, &x, &[], &mut modes);
    let mut jac = vec![0.0; n * n];
    assert!(m.jacobian_dense(1.0, &x, &[], &modes, &mut jac));
    let mut f0 = vec![0.0; n];
    m.eval(1.0, &x, &[], &modes, &mut f0, &mut []);
    for j in 0..n {
        let h = 1e-7 * x[j].abs().max(1e-6);
        let mut xp = x.clone();
        xp[j] += h;
        let mut xm = x.clone();
        xm[j] -= h;
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        m.eval(1.0, &xp, &[], &modes, &mut fp, &mut []);
        m.eval(1.0, &xm, &[], &modes, &mut fm, &mut []);
        for i in 0..n {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let an = jac[i + j * n];
            let scale = an.abs().max(fd.abs()).max(1e-6);
            assert!(
                (fd - an).abs() <= 1e-5 * scale,
                "d f[{}] / d {}: analytic {an}, finite differences {fd}",
                m.state_name(i),
                m.state_name(j)
            );
        }
    }
}

/// Simulate both implementations and compare every state at every output
/// instant, relative to the variable's range, and the event instants.
fn compare(name: &str, m: &InterpretedModel, spec: &LiftingSystem) {
    let opts = hydro::SimulationOptions {
        t0: 0.0,
        t_end: 5.0,
        output: hydro::OutputTimes::Every(0.01),
        solver: hydro::SolverOptions {
            rtol: hydro::Tolerance::Scalar(1e-8),
            atol: hydro::Tolerance::Scalar(1e-10),
            ..Default::default()
        },
    };
    let a = hydro::simulate(m, &opts)
        .map_err(|e| e.0)
        .expect("compiled model runs");
    let b = hydro::simulate(spec, &opts)
        .map_err(|e| e.0)
        .expect("spec model runs");
    assert_eq!(a.t.len(), b.t.len());
    assert_eq!(a.events.len(), b.events.len(), "{name}: event counts");
    for (ea, eb) in a.events.iter().zip(&b.events) {
        assert!(
            (ea.t - eb.t).abs() < 1e-7,
            "{name}: event at {} vs {}",
            ea.t,
            eb.t
        );
    }
    for j in 0..spec.n_states() {
        let var = spec.state_name(j);
        let worst = hydro_tests::harness::range_deviation(&a, &b, var);
        assert!(
            worst < 1e-4,
            "{name}: {var} differs by {worst:e} of its range"
        );
    }
}

#[test]
fn trajectories_agree_with_the_spec_implementation() {
    compare("Fig16", &compiled("Fig16"), &LiftingSystem::fig16());
    compare("Fig17", &compiled("Fig17"), &LiftingSystem::fig17());
    // Other parameter values, set by name on both: derived parameters
    // (m_A = F_A/g, the start on the stop) follow in the compiled model.
    let mut m = compiled("LiftingSystem");
    let mut spec = LiftingSystem::fig16();
    for (p, v) in [
        ("F_A", 60e3),
        ("V_B0", 2e-3),
        ("c_s", 6000.0),
        ("x0", 0.4e-3),
    ] {
        let i = m.parameter_index(p).expect("parameter exists");
        m.set_parameter(i, v);
        spec.set(p, v);
    }
    compare("LiftingSystem modified", &m, &spec);
}
