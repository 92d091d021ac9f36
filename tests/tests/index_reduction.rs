//! Index reduction (Pantelides, dummy derivatives) on the models of
//! `tests/idioms/dae.hyd`, with the default method at rtol 1e-4, 1e-6 and
//! 1e-8, through both backends, each against an independent formulation:
//! the closed form of two rigidly joined masses, the pendulum's angle ODE
//! (RK4 in the reduced coordinate), and a cylinder with its load lumped
//! into its mass (the hand-reduced model). Contradicting start values
//! are an error that names them.

use hydro::Model;
use hydro_tests::harness::{both, col, compile, idiom, idiom_library, options, rk4, run};

hydro::hydro_model!(NativeRigidMasses = Dae.RigidMasses from "idioms/dae.hyd");
hydro::hydro_model!(NativePendulum = Dae.Pendulum from "idioms/dae.hyd");
hydro::hydro_model!(NativeLoadOnRod = Dae.LoadOnRod from "idioms/dae.hyd");

const TOLERANCES: [f64; 3] = [1e-4, 1e-6, 1e-8];

#[test]
fn rigidly_joined_masses_fall_as_one_body() {
    let native = NativeRigidMasses::default();
    assert_eq!(native.n_states(), 2, "one body: position and velocity");
    let (g, acc) = (9.81, (4.0 - 4.0 * 9.81) / 4.0);
    for rtol in TOLERANCES {
        let t = both(
            &native,
            &idiom("dae.hyd", "Dae.RigidMasses"),
            &options(1.0, 0.1, rtol, rtol),
        );
        let (sa, sb, va) = (col(&t, "a.s"), col(&t, "b.s"), col(&t, "a.v"));
        let f = col(&t, "a.flange_b.f");
        for (i, &ti) in t.t.iter().enumerate() {
            let s = 1.0 + 0.5 * acc * ti * ti;
            assert!(
                (sa[i] - s).abs() < 1e-9 + 10.0 * rtol,
                "t = {ti}: a.s = {}",
                sa[i]
            );
            assert!((sb[i] - sa[i]).abs() < 1e-12, "the joint holds");
            assert!((va[i] - acc * ti).abs() < 1e-9 + 10.0 * rtol);
            // the joint force accelerates the lighter mass against gravity
            assert!(
                (f[i] - 1.0 * (acc + g)).abs() < 1e-6,
                "t = {ti}: f = {}",
                f[i]
            );
        }
    }
}

/// The pendulum in its reduced coordinate: theta'' = -(g/L) sin(theta)
/// from theta(0) = asin(0.5), theta'(0) = 0, by RK4.
fn pendulum_angle(times: &[f64]) -> Vec<f64> {
    let (g, l) = (9.81f64, 1.0f64);
    rk4(
        |_, y| [y[1], -(g / l) * y[0].sin()],
        [0.5f64.asin(), 0.0],
        times,
        1e-5,
    )
    .iter()
    .map(|y| y[0])
    .collect()
}

#[test]
fn the_cartesian_pendulum_follows_its_angle_equation() {
    let native = NativePendulum::default();
    // stateSelect = prefer on x and vx: the chosen states
    let states: Vec<&str> = (0..native.n_states())
        .map(|i| native.state_name(i))
        .collect();
    assert_eq!(states, ["x", "vx"]);
    for rtol in TOLERANCES {
        let t = both(
            &native,
            &idiom("dae.hyd", "Dae.Pendulum"),
            &options(2.0, 0.05, rtol, rtol),
        );
        let theta = pendulum_angle(&t.t);
        let (x, y) = (col(&t, "x"), col(&t, "y"));
        let (vx, vy) = (col(&t, "vx"), col(&t, "vy"));
        let e0 = 9.81 * y[0];
        for i in 0..t.len() {
            let err = (x[i] - theta[i].sin())
                .abs()
                .max((y[i] + theta[i].cos()).abs());
            assert!(
                err < 200.0 * rtol,
                "rtol {rtol}, t = {}: error {err:.2e}",
                t.t[i]
            );
            // on the circle, at the velocity level too (to the corrector's
            // tolerance on the algebraic unknowns), and energy kept
            assert!((x[i] * x[i] + y[i] * y[i] - 1.0).abs() < rtol);
            assert!((x[i] * vx[i] + y[i] * vy[i]).abs() < 10.0 * rtol);
            let e = 0.5 * (vx[i] * vx[i] + vy[i] * vy[i]) + 9.81 * y[i];
            assert!(
                (e - e0).abs() < 1e3 * rtol,
                "t = {}: energy drift {}",
                t.t[i],
                e - e0
            );
        }
    }
}

#[test]
fn a_load_on_the_rod_moves_as_the_lumped_mass() {
    let native = NativeLoadOnRod::default();
    let lumped = idiom("dae.hyd", "Dae.LumpedLoad");
    for rtol in TOLERANCES {
        let opts = options(1.0, 0.01, rtol, 1e-3 * rtol);
        let t = both(&native, &idiom("dae.hyd", "Dae.LoadOnRod"), &opts);
        let r = run(&lumped, &opts);
        let (x, p) = (col(&t, "cyl.x"), col(&t, "cyl.p"));
        let (s, v) = (col(&t, "load.s"), col(&t, "load.v"));
        let (xr, pr, vr) = (col(&r, "cyl.x"), col(&r, "cyl.p"), col(&r, "cyl.v"));
        let x_range = xr.iter().cloned().fold(0.0f64, f64::max);
        assert!(x_range > 0.05, "the load is lifted ({x_range} m)");
        for i in 0..t.len() {
            assert!((x[i] - s[i]).abs() < 1e-12, "the rod carries the load");
            let ex = (x[i] - xr[i]).abs() / x_range;
            let ep = (p[i] - pr[i]).abs() / 20e6;
            assert!(
                ex < 50.0 * rtol && ep < 50.0 * rtol,
                "rtol {rtol}, t = {}: x error {ex:.2e}, p error {ep:.2e} of the range",
                t.t[i]
            );
            assert!((v[i] - vr[i]).abs() / x_range < 500.0 * rtol);
        }
    }
}

#[test]
fn der_of_an_expression_with_an_algebraic_unknown() {
    // der(p * V) = 0 with V = V0 + A x, x = t: p = V0 / (V0 + A t)
    let m = idiom("dae.hyd", "Dae.ChangingVolume");
    for rtol in TOLERANCES {
        let t = run(&m, &options(2.0, 0.1, rtol, 1e-3 * rtol));
        let p = col(&t, "p");
        for (i, &ti) in t.t.iter().enumerate() {
            let exact = 1.0 / (1.0 + 2.0 * ti);
            assert!(
                (p[i] - exact).abs() < 10.0 * rtol,
                "rtol {rtol}, t = {ti}: p = {} against {exact}",
                p[i]
            );
        }
    }
}

#[test]
fn events_and_checks_read_the_dummy_derivatives() {
    // the joined masses fall as one body: der(x2) = -g t, x1 = 1 - g t²/2
    let m = idiom("dae.hyd", "Dae.JoinedEvents");
    let t = run(&m, &options(0.8, 0.01, 1e-8, 1e-10));
    let t_half = (1.0f64 / 9.81).sqrt();
    let a = t.last("a").expect("a");
    assert!(
        (a + 9.81 * t_half).abs() < 1e-5,
        "a = {a} against {}",
        -9.81 * t_half
    );
    // the reinit at x1 = -1 (t = sqrt(4/g) = 0.639) reverses v1 to half of
    // -der(x2), which, the bodies joined, is v2 too
    let (t_bounce, v_before) = ((4.0f64 / 9.81).sqrt(), -(4.0f64 * 9.81).sqrt());
    let v1 = col(&t, "v1");
    let (i, _) =
        t.t.iter()
            .enumerate()
            .find(|(_, &ti)| ti > t_bounce + 0.01)
            .expect("after the bounce");
    let expected = -0.5 * v_before - 9.81 * (t.t[i] - t_bounce);
    assert!(
        (v1[i] - expected).abs() < 1e-5,
        "v1 = {} against {expected}",
        v1[i]
    );
}

#[test]
fn fixed_starts_of_dummies_initialise_free_states() {
    let (m, flat) = compile(&idiom_library("dae.hyd"), "Dae.FreeState");
    let r = flat.index_reduction.expect("reduced");
    assert_eq!(r.start_equations, ["x1", "v1"]);
    assert!(r.dropped_starts.is_empty());
    let t = run(&m, &options(1.0, 0.5, 1e-8, 1e-10));
    let (x2, xs) = (
        col(&t, "x2"),
        t.t.iter().map(|ti| 0.5 - 0.5 * 9.81 * ti * ti),
    );
    for (a, b) in x2.iter().zip(xs) {
        assert!((a - b).abs() < 1e-6, "x2 = {a} against {b}");
    }
    // the pendulum: der(x), a state the reduction made, starts at vx's 0.3
    let (m, flat) = compile(&idiom_library("dae.hyd"), "Dae.SwingingVelocity");
    let r = flat.index_reduction.expect("reduced");
    assert_eq!(r.states, ["x", "der(x)"]);
    assert_eq!(r.start_equations, ["vx"]);
    let t = run(&m, &options(0.5, 0.1, 1e-8, 1e-10));
    let (vx, vy, x, y) = (col(&t, "vx"), col(&t, "vy"), col(&t, "x"), col(&t, "y"));
    assert!((vx[0] - 0.3).abs() < 1e-9, "vx(0) = {}", vx[0]);
    for i in 0..t.len() {
        assert!((x[i] * vx[i] + y[i] * vy[i]).abs() < 1e-6);
    }
}

#[test]
fn contradicting_start_values_are_an_error_naming_both() {
    let mut lib = idiom_library("dae.hyd");
    let text = "model Contradiction\n  Dae.RigidMasses m(b(s_start = 2));\nend Contradiction;\n";
    lib.load_text("contradiction.hyd", text);
    let (m, flat) = compile(&lib, "Contradiction");
    let dropped = flat
        .index_reduction
        .as_ref()
        .map(|r| r.dropped_starts.clone());
    assert_eq!(
        dropped,
        Some(vec!["m.a.s".to_string(), "m.a.v".to_string()])
    );
    assert!(
        flat.warnings.iter().any(|w| w.message.contains("`m.a.s`")),
        "the dropped start is a warning"
    );
    match hydro::simulate(&m, &options(1.0, 0.1, 1e-6, 1e-6)) {
        Ok(_) => panic!("contradicting starts must not run"),
        Err((e, _)) => {
            let msg = e.to_string();
            assert!(msg.contains("`m.a.s`, 1,"), "{msg}");
            assert!(msg.contains("the value 2"), "{msg}");
            assert!(msg.contains("m.b.s"), "{msg}");
        }
    }
}
