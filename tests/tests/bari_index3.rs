//! Two index-3 problems of the Test Set for IVP Solvers (University of
//! Bari; F. Mazzia, C. Magherini, release 2.4,
//! https://archimede.uniba.it/~testset/), written in `.hyd` as the test
//! set states them (positions, velocities, Lagrange multipliers and the
//! constraints at position level, `tests/idioms/bari_index3.hyd`), so that
//! index reduction (Pantelides, dummy derivatives) makes them of index 1:
//! Andrews' squeezing mechanism ("andrews", t in [0, 0.03]) and the car
//! axis ("caraxis", t in [0, 3]). Each runs with the default method at
//! rtol 1e-4, 1e-6 and 1e-8 through both backends (which must agree to
//! 1e-12), against the test set's published reference solution at the
//! final time: the test set's mixed measure `mescd` over every unknown and
//! `scd` per component. (The test set's own report, `getscd` in its
//! report.f, takes andrews' `scd` over the seven positions only and
//! `mescd` over all 27 unknowns; here `scd` is checked per component of
//! every group, each group with its own minimum.)

// reference values are quoted digit for digit from their sources
#![allow(clippy::excessive_precision)]

use hydro::{Model, Trajectory};
use hydro_tests::harness::{both, idiom, options};

hydro::hydro_model!(NativeAndrews = Bari.Andrews from "idioms/bari_index3.hyd");
hydro::hydro_model!(NativeCarAxis = Bari.CarAxis from "idioms/bari_index3.hyd");

fn states<M: Model>(m: &M) -> Vec<String> {
    (0..m.n_states())
        .map(|i| m.state_name(i).to_string())
        .collect()
}

/// The values of `names` at the end of the run, which must reach `t_end`.
fn final_values(t: &Trajectory, t_end: f64, names: &[&str]) -> Vec<f64> {
    let last = *t.t.last().expect("an output");
    assert!((last - t_end).abs() < 1e-12, "the last output is at {last}");
    names
        .iter()
        .map(|n| t.last(n).unwrap_or_else(|| panic!("no column {n}")))
        .collect()
}

/// The test set's mixed measure (its `getscd`, `mescd`):
/// `-log10(max_i |y_i - ref_i| / (atol/rtol + |ref_i|))`, with `atol/rtol
/// = 1` as the test set runs it, over every component.
fn mescd(y: &[f64], reference: &[f64]) -> f64 {
    let worst = y
        .iter()
        .zip(reference)
        .map(|(v, r)| (v - r).abs() / (1.0 + r.abs()))
        .fold(0.0f64, f64::max);
    -worst.max(1e-300).log10()
}

/// Correct significant digits of one component, `-log10(|y - ref| /
/// |ref|)` (capped at 16 where the two agree to the last bit).
fn scd(y: f64, r: f64) -> f64 {
    -((y - r).abs() / r.abs()).max(1e-16).log10()
}

/// One group of components of the same kind (positions, velocities, …):
/// the names, their reference values, and the correct digits each
/// tolerance must reach on every component of the group that is not tiny.
struct Group {
    kind: &'static str,
    names: &'static [&'static str],
    reference: &'static [f64],
}

/// A component is "tiny" where its reference is below 1e-4 of the largest
/// of its group: the constraints couple the unknowns of a group, so each
/// one's absolute error is of the order of the group's largest, and the
/// relative error of a component ten thousand times smaller would measure
/// the ratio of the magnitudes rather than the solver (`mescd` still
/// covers it, absolutely). The scale is taken within a group because the
/// groups are of different units (rad, rad/s, rad/s², N): 1e-3 of the
/// largest of all 27 unknowns of andrews (an acceleration of 5.7e5 rad/s²)
/// would leave no angle checked. No reference of these two problems is
/// tiny in this sense; the smallest is andrews' `epp` (0.32 rad/s, 2.3e-4
/// of `thp`), and with 1e-3 `dep` and `epp` would be skipped although
/// they come out as accurate as the other velocities (measured).
fn not_tiny(g: &Group) -> Vec<bool> {
    let big = g.reference.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    g.reference.iter().map(|r| r.abs() > 1e-4 * big).collect()
}

/// Runs `model` at each tolerance, prints the digits per component and
/// checks `mescd` over all groups and `scd` of every non-tiny component
/// against its group's minimum for that tolerance.
fn check_against_reference<N: Model>(
    native: &N,
    model: &str,
    t_end: f64,
    dt: f64,
    groups: &[Group],
    // (rtol, atol, mescd minimum, scd minimum of each group, in order)
    runs: &[(f64, f64, f64, &[f64])],
) {
    for &(rtol, atol, mescd_min, scd_min) in runs {
        let t = both(
            native,
            &idiom("bari_index3.hyd", model),
            &options(t_end, dt, rtol, atol),
        );
        let s = &t.stats;
        println!(
            "{model} rtol {rtol:.0e} atol {atol:.0e}: steps {} (rejected {}+{}), f {}, jac {}, lu {}",
            s.steps,
            s.rejected_error_test,
            s.rejected_convergence,
            s.f_evals,
            s.jac_evals,
            s.lu_factorizations
        );
        let (mut y, mut r) = (Vec::new(), Vec::new());
        for (g, &min) in groups.iter().zip(scd_min) {
            let yg = final_values(&t, t_end, g.names);
            let mut line = format!("  {:13} scd", g.kind);
            for (((name, v), rf), big) in g.names.iter().zip(&yg).zip(g.reference).zip(not_tiny(g))
            {
                let d = scd(*v, *rf);
                line += &format!(" {name} {d:.2}{}", if big { "" } else { " (tiny)" });
                if big {
                    assert!(
                        d >= min,
                        "{model}, rtol {rtol}: `{name}` = {v} against {rf}: {d:.2} digits < {min}"
                    );
                }
            }
            let least = g
                .names
                .iter()
                .zip(&yg)
                .zip(g.reference)
                .map(|((_, v), rf)| scd(*v, *rf))
                .fold(f64::INFINITY, f64::min);
            println!("{line}; least {least:.2}");
            y.extend(yg);
            r.extend_from_slice(g.reference);
        }
        let m = mescd(&y, &r);
        println!("  mescd {m:.2}");
        assert!(
            m >= mescd_min,
            "{model}, rtol {rtol}: mescd {m:.2} < {mescd_min}"
        );
    }
}

/// The reference solution of andrews at t = 0.03 (the test set's
/// andrews.f, subroutine `solut`; PSIDE at rtol = atol = 1e-14 on a Cray
/// C90; quoted from its copy in the R package deTestSet,
/// src/Ex_andrews.f, subroutine `andsoln`), in the test set's order.
const ANDREWS_POSITIONS: [f64; 7] = [
    0.1581077119629904e+2,
    -0.1575637105984298e+2,
    0.4082224013073101e-1,
    -0.5347301163226948e+0,
    0.5244099658805304e+0,
    0.5347301163226948e+0,
    0.1048080741042263e+1,
];
const ANDREWS_VELOCITIES: [f64; 7] = [
    0.1139920302151208e+4,
    -0.1424379294994111e+4,
    0.1103291221937134e+2,
    0.1929337464421385e+2,
    0.5735699284790808e+0,
    -0.1929337464421385e+2,
    0.3231791658026955e+0,
];
const ANDREWS_ACCELERATIONS: [f64; 7] = [
    -0.2463176316945196e+5,
    0.5185037701610329e+5,
    0.3241025686413781e+6,
    0.5667493645176213e+6,
    0.1674362929479361e+5,
    -0.5667493645176222e+6,
    0.9826520791458422e+4,
];
const ANDREWS_MULTIPLIERS: [f64; 6] = [
    0.1991753333731910e+3,
    -0.2975531228015052e+2,
    0.2306654119098399e+2,
    0.3145271365475927e+2,
    0.2264249232082739e+2,
    0.1161740700019673e+2,
];

fn andrews_groups() -> [Group; 4] {
    [
        Group {
            kind: "positions",
            names: &["beta", "theta", "gamma", "phi", "delta", "omega", "epsilon"],
            reference: &ANDREWS_POSITIONS,
        },
        Group {
            kind: "velocities",
            names: &["bep", "thp", "gap", "php", "dep", "omp", "epp"],
            reference: &ANDREWS_VELOCITIES,
        },
        Group {
            kind: "accelerations",
            names: &["bepp", "thpp", "gapp", "phpp", "depp", "ompp", "eppp"],
            reference: &ANDREWS_ACCELERATIONS,
        },
        Group {
            kind: "multipliers",
            names: &["lam1", "lam2", "lam3", "lam4", "lam5", "lam6"],
            reference: &ANDREWS_MULTIPLIERS,
        },
    ]
}

#[test]
fn andrews_squeezing_mechanism_matches_the_bari_reference() {
    let native = NativeAndrews::default();
    // one degree of freedom: the crank angle and its velocity
    // (stateSelect = prefer), every other angle a dummy
    assert_eq!(states(&native), ["beta", "bep"]);
    check_against_reference(
        &native,
        "Bari.Andrews",
        0.03,
        0.001,
        &andrews_groups(),
        // The dummy velocities (gap, php, ... all but thp) come out with
        // fewer digits than the states: beta is 15.8 rad at the end, so
        // rtol leaves it an absolute error of the order of rtol * 16 rad,
        // which enters G v = 0 through sin(beta) times bep = 1140 rad/s
        // (at rtol 1e-6 beta is off by 1.1e-5 rad, and rr * 1140 * 1.1e-5
        // / ss = 2.5e-3 rad/s; gap is off by 3.0e-3 rad/s); bepp and thpp,
        // which the acceleration-level constraint computes from all the
        // velocities, have about as few.
        // Measured (mescd; the least scd of positions, velocities,
        // accelerations, multipliers): 2.23; 4.46, 2.41, 2.23, 3.37 at
        // 1e-4; 3.37; 5.60, 3.54, 3.37, 4.54 at 1e-6; 5.81; 8.43, 6.35,
        // 5.81, 5.89 at 1e-8; the thresholds half a digit or more below
        &[
            (1e-4, 1e-4, 1.5, &[3.5, 1.5, 1.5, 2.5]),
            (1e-6, 1e-6, 2.5, &[5.0, 3.0, 2.5, 4.0]),
            (1e-8, 1e-8, 5.0, &[7.5, 5.5, 5.0, 5.0]),
        ],
    );
}

/// The reference solution of caraxis at t = 3 (the test set's caraxis.f,
/// subroutine `solut`; quoted from its copy in the R package deTestSet,
/// src/Ex_car.f, subroutine `carsoln`), in the test set's order.
const CARAXIS_POSITIONS: [f64; 4] = [
    0.4934557842755629e-001,
    0.4969894602303324e+000,
    0.1041742524885400e+001,
    0.3739110272652214e+000,
];
const CARAXIS_VELOCITIES: [f64; 4] = [
    -0.7705836840321485e-001,
    0.7446866596327776e-002,
    0.1755681574942899e-001,
    0.7703410437794031e+000,
];
const CARAXIS_MULTIPLIERS: [f64; 2] = [-0.4736886750784630e-002, -0.1104680411345730e-002];

fn caraxis_groups() -> [Group; 3] {
    [
        Group {
            kind: "positions",
            names: &["xl", "yl", "xr", "yr"],
            reference: &CARAXIS_POSITIONS,
        },
        Group {
            kind: "velocities",
            names: &["ul", "vl", "ur", "vr"],
            reference: &CARAXIS_VELOCITIES,
        },
        Group {
            kind: "multipliers",
            names: &["lam1", "lam2"],
            reference: &CARAXIS_MULTIPLIERS,
        },
    ]
}

#[test]
fn the_car_axis_matches_the_bari_reference() {
    let native = NativeCarAxis::default();
    // the heights and their velocities (stateSelect = prefer): xl and xr
    // follow regularly from the constraints
    assert_eq!(states(&native), ["yl", "yr", "vl", "vr"]);
    check_against_reference(
        &native,
        "Bari.CarAxis",
        3.0,
        0.01,
        &caraxis_groups(),
        // atol = rtol/100: the multipliers (1e-3) and vl (7e-3) are small
        // beside the unit positions. Measured (mescd; the least scd of
        // positions, velocities, multipliers): 3.25; 4.18, 2.23, 3.04 at
        // 1e-4; 5.53; 5.74, 4.18, 4.85 at 1e-6; 6.71; 7.38, 5.50, 6.75 at
        // 1e-8; the thresholds half a digit or more below
        &[
            (1e-4, 1e-6, 2.5, &[3.5, 1.5, 2.5]),
            (1e-6, 1e-8, 5.0, &[5.0, 3.5, 4.0]),
            (1e-8, 1e-10, 6.0, &[6.5, 5.0, 6.0]),
        ],
    );
}
