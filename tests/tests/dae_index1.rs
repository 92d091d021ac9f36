//! Index-1 DAEs with the default method at rtol 1e-4, 1e-6 and 1e-8
//! (`tests/idioms/dae.hyd`): an orifice chain whose algebraic unknowns move
//! from rest at t0 (against an RK4 integration of the equivalent scalar
//! ODE), a rectifier whose diode is exponential in an algebraic node
//! voltage (against RK4 with Newton on the node), and the transistor
//! amplifier of the Test Set for IVP Solvers (against its published
//! reference solution, with the test set's mixed-digits measure `mescd` and
//! a per-component `scd`), through both backends.

use hydro::model::set_parameter_by_name;
use hydro::{Model, Trajectory};
use hydro_tests::harness::{both, col, idiom, options, rk4, run};

hydro::hydro_model!(NativeAmplifier = Dae.TransistorAmplifier from "idioms/dae.hyd");
hydro::hydro_model!(NativeRectifier = Dae.Rectifier from "idioms/dae.hyd");

/// The chain reduced by hand: two equal orifices in series share the drop.
fn chain_reference(times: &[f64]) -> Vec<f64> {
    let (cd, a, rho, dp_tr, b, v) = (0.7f64, 1e-5, 870.0, 1e4, 1.2e9, 1e-3);
    let k = cd * a * (2.0f64 / rho).sqrt();
    let reg = |x: f64| x / (x * x + dp_tr * dp_tr).powf(0.25);
    let ps = |t: f64| 10e6 * (t / 0.1).min(1.0);
    let f = |t: f64, p: f64| b / v * (k * reg((ps(t) - p) / 2.0) - k * reg(p));
    // the ramp's kink at 0.1 is a step boundary: h divides 0.1
    rk4(|t, p| [f(t, p[0])], [0.0], times, 1e-6)
        .iter()
        .map(|p| p[0])
        .collect()
}

#[test]
fn an_orifice_chain_from_rest_runs_with_the_default_method() {
    let m = idiom("dae.hyd", "Dae.OrificeChain");
    assert!(m.n_algebraic() > 0, "the chain is a DAE");
    for rtol in [1e-4, 1e-6, 1e-8] {
        let traj = run(&m, &options(0.2, 0.01, rtol, 1e-6 * rtol * 1e7));
        let times = traj.t.clone();
        let p_ref = chain_reference(&times);
        let p = col(&traj, "vol.p");
        let (dp1, dp2) = (col(&traj, "o1.dp"), col(&traj, "o2.dp"));
        let ps = col(&traj, "src.port.p");
        for i in 0..times.len() {
            let err = (p[i] - p_ref[i]).abs() / 1e7;
            assert!(
                err < 30.0 * rtol,
                "rtol {rtol}, t = {}: p = {} against {} (error {err:.2e} of the range)",
                times[i],
                p[i],
                p_ref[i]
            );
            // the drop shared between the two equal orifices, and summed
            assert!((dp1[i] - dp2[i]).abs() <= 1e-6 * 1e7, "t = {}", times[i]);
            assert!((dp1[i] + dp2[i] - (ps[i] - p[i])).abs() <= 1e-6 * 1e7);
        }
    }
}

/// The rectifier reduced by hand: the node voltage `va` from the current
/// balance `(vs(t) - va)/R = Is (exp((va - vc)/Vt) - 1)` by Newton (it is
/// monotone in `va`), the capacitor by RK4, `C vc' = i_d - vc/RL`.
fn rectifier_reference(times: &[f64], vs: f64, vt: f64) -> Vec<f64> {
    let (f, r, is, c, rl) = (50.0f64, 10.0, 1e-12, 1e-3, 100.0);
    let node = |t: f64, vc: f64, guess: f64| -> f64 {
        let src = vs * (2.0 * std::f64::consts::PI * f * t).sin();
        let mut va = guess;
        for _ in 0..100 {
            let e = ((va - vc) / vt).min(700.0).exp();
            let g = (src - va) / r - is * (e - 1.0);
            let dg = -1.0 / r - is * e / vt;
            let step = g / dg;
            // (a full step up the exponential may overshoot: at most 0.1 V)
            va -= step.clamp(-0.1, 0.1);
            if step.abs() < 1e-14 {
                break;
            }
        }
        va
    };
    let mut guess = 0.0;
    let mut rhs = |t: f64, vc: f64| {
        let va = node(t, vc, guess);
        guess = va;
        (is * (((va - vc) / vt).exp() - 1.0) - vc / rl) / c
    };
    rk4(|t, vc| [rhs(t, vc[0])], [0.0], times, 2e-6)
        .iter()
        .map(|v| v[0])
        .collect()
}

#[test]
fn a_rectifier_with_an_exponential_diode_runs_with_the_default_method() {
    // the diode as given, and a steeper one (Vt = 5 mV, 50 V) on which the
    // corrector failed at rtol 1e-4 until the node voltage was projected
    // back onto its constraint after repeated failures
    for (vs, vt, peak) in [(10.0, 0.02585, 6.3), (50.0, 0.005, 31.0)] {
        let mut native = NativeRectifier::default();
        let mut interp = idiom("dae.hyd", "Dae.Rectifier");
        for (name, v) in [("Vs", vs), ("Vt", vt)] {
            set_parameter_by_name(&mut native, name, v).expect("a parameter");
            set_parameter_by_name(&mut interp, name, v).expect("a parameter");
        }
        assert!(native.n_algebraic() > 0, "the node voltage is algebraic");
        let mut reference = None;
        for rtol in [1e-4, 1e-6, 1e-8] {
            let t = both(&native, &interp, &options(0.1, 0.002, rtol, 1e-2 * rtol));
            let vc_ref = reference.get_or_insert_with(|| rectifier_reference(&t.t, vs, vt));
            let vc = col(&t, "vc");
            let top = vc.iter().copied().fold(0.0f64, f64::max);
            assert!(
                (top - peak).abs() < 0.1 * peak,
                "the capacitor charges to {top} V"
            );
            let worst = vc
                .iter()
                .zip(vc_ref.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f64, f64::max);
            eprintln!(
                "Vt {vt}, rtol {rtol:e}: vc within {worst:.2e} V, {} steps",
                t.stats.steps
            );
            // errors relative to the peak (measured at rtol 1e-4, 1e-6,
            // 1e-8: 3.6e-5, 8.8e-7, 4.3e-9 with the given diode; 1.2e-3,
            // 2.6e-6, 1.3e-8 with the steep one)
            assert!(
                worst / peak < 30.0 * rtol,
                "Vt {vt}, rtol {rtol}: vc differs from the reference by {worst:.2e} V"
            );
        }
    }
}

/// The reference solution of transamp at t = 0.2 (Test Set for IVP
/// Solvers, release 2.4, `transamp.f`, subroutine `solut`: PSIDE at
/// rtol = atol = 1e-14 on a Cray C90).
const TRANSAMP_REFERENCE: [f64; 8] = [
    -0.5562145012262709e-2,
    0.3006522471903042e1,
    0.2849958788608128e1,
    0.2926422536206241e1,
    0.2704617865010554e1,
    0.2761837778393145e1,
    0.4770927631616772e1,
    0.1236995868091548e1,
];

/// The test set's measures: `scd` per component, the minimum number of
/// correct significant digits `-log10(|y - ref| / |ref|)`, and `mescd`, the
/// mixed measure `-log10(max |y - ref| / (atol/rtol + |ref|))` with
/// `atol/rtol = 1` as the test set runs it (`mescd` alone lets a component
/// near zero pass with no correct digit; the small `y1` is why `scd` is
/// checked too).
fn digits(y: &[f64]) -> (Vec<f64>, f64) {
    let scd = y
        .iter()
        .zip(TRANSAMP_REFERENCE)
        .map(|(v, r)| -((v - r).abs() / r.abs()).log10())
        .collect();
    let worst = y
        .iter()
        .zip(TRANSAMP_REFERENCE)
        .map(|(v, r)| (v - r).abs() / (1.0 + r.abs()))
        .fold(0.0f64, f64::max);
    (scd, -worst.log10())
}

fn final_values(t: &Trajectory) -> Vec<f64> {
    (1..=8)
        .map(|i| t.last(&format!("y{i}")).unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn the_transistor_amplifier_matches_the_bari_reference_with_the_default_method() {
    let interp = idiom("dae.hyd", "Dae.TransistorAmplifier");
    let native = NativeAmplifier::default();
    assert!(native.n_algebraic() > 0);
    // digits each tolerance must reach (mescd, and scd of every component),
    // about 0.7 below those measured (rtol 1e-4: mescd 4.7, lowest scd 3.05
    // of y1; 1e-6: 7.3, 6.7; 1e-8: 9.0, 7.6)
    for (rtol, mescd_min, scd_min) in [(1e-4, 4.0, 2.5), (1e-6, 6.5, 6.0), (1e-8, 8.0, 7.0)] {
        let a = both(&native, &interp, &options(0.2, 0.01, rtol, rtol));
        let ya = final_values(&a);
        let (scd, mescd) = digits(&ya);
        eprintln!(
            "rtol {rtol:e}: mescd {mescd:.2}, scd {scd:.2?}, {} steps",
            a.stats.steps
        );
        assert!(
            mescd >= mescd_min,
            "rtol {rtol}: mescd {mescd:.2}, y = {ya:?}"
        );
        for (i, s) in scd.iter().enumerate() {
            assert!(*s >= scd_min, "rtol {rtol}: y{} has {s:.2} digits", i + 1);
        }
    }
}
