//! `Fig16Rigid` (`models/lifting_system.hyd`: the two cylinders of Fig16
//! under one `Hydro.Mechanics.RigidBeam`) and `Platform4Rigid`
//! (`models/platform4.hyd`: four cylinders under one
//! `Hydro.Mechanics.Platform`), which only index reduction makes
//! simulable, against hand-reduced formulations of the same physics in the
//! beam's and the platform's coordinates (`RigidLiftingSystem` of
//! `tests/src/lifting_spec.rs`, `RigidPlatform4` of
//! `tests/src/platform_spec.rs`), through both backends.

use hydro::{Model, SimulationOptions, Trajectory};
use hydro_tests::harness::{both, col, range_deviation, run, system};
use hydro_tests::lifting_spec::{LiftingSystem, RigidLiftingSystem};
use hydro_tests::platform_spec::RigidPlatform4;

hydro::hydro_model!(NativeFig16Rigid = Fig16Rigid from "../models/lifting_system.hyd");
hydro::hydro_model!(NativePlatform4Rigid = Platform4Rigid from "../models/platform4.hyd");

fn options(rtol: f64) -> SimulationOptions {
    hydro_tests::harness::options(5.0, 0.01, rtol, rtol * 1e-2)
}

/// Each of `names` in `a` agrees with the hand-reduced run `s` at rtol
/// `rtol`, relative to its range.
fn agrees(a: &Trajectory, s: &Trajectory, rtol: f64, names: &[&str]) {
    assert_eq!(a.len(), s.len());
    let bound = if rtol >= 1e-4 { 0.02 } else { 2e3 * rtol };
    for &name in names {
        let w = range_deviation(a, s, name);
        eprintln!("rtol {rtol:e}: {name} {w:.2e}");
        assert!(
            w < bound,
            "rtol {rtol}: {name} differs by {w:.2e} of its range"
        );
    }
}

#[test]
fn index_reduction_keeps_the_beam_and_checks_the_rods_starts() {
    let (m, flat) = system("Fig16Rigid");
    let r = flat
        .index_reduction
        .expect("the rigid beam is of higher index");
    for s in ["beam.z", "beam.v", "beam.theta", "beam.w"] {
        assert!(
            r.states.iter().any(|x| x == s),
            "{s} is a state: {:?}",
            r.states
        );
    }
    assert_eq!(r.dropped_starts, ["cylA.x", "cylA.v", "cylB.x", "cylB.v"]);
    assert_eq!(m.n_states(), 11);
}

#[test]
fn fig16_rigid_agrees_with_the_hand_reduced_formulation() {
    let (interp, _) = system("Fig16Rigid");
    let native = NativeFig16Rigid::default();
    let spec = RigidLiftingSystem::default();
    for rtol in [1e-4, 1e-6, 1e-8] {
        let opts = options(rtol);
        let a = both(&native, &interp, &opts);
        let s = run(&spec, &opts);
        let names = [
            "supply.p",
            "divider.xs",
            "cylA.p",
            "cylB.p",
            "cylA.x",
            "cylB.x",
            "beam.theta",
        ];
        agrees(&a, &s, rtol, &names);
        // the rods carry the beam, and the tilt is the positioning error
        let (xa, xb) = (col(&a, "cylA.x"), col(&a, "cylB.x"));
        let (err, tilt) = (col(&a, "positioningError"), col(&a, "beam.tilt"));
        for i in 0..a.len() {
            assert!((err[i] - (xa[i] - xb[i])).abs() < 1e-12);
            assert!((err[i] + tilt[i]).abs() < 1e-12);
        }
    }
}

#[test]
fn the_static_forces_on_the_rods_are_fig16s_loads() {
    // before the pump starts (t_on = 0.05) the beam rests on the stops:
    // the cylinders' stop forces are F_A and F_B, as in Fig16
    let (m, _) = system("Fig16Rigid");
    let mut opts = options(1e-8);
    opts.t_end = 0.04;
    let t = run(&m, &opts);
    let f16 = LiftingSystem::fig16();
    let (fa, fb) = (f16.get("F_A"), f16.get("F_B"));
    let (sa, sb) = (col(&t, "cylA.F_stop"), col(&t, "cylB.F_stop"));
    for i in 0..t.len() {
        assert!(
            (sa[i] - fa).abs() < 1e-6 * fa,
            "t = {}: {} vs {fa}",
            t.t[i],
            sa[i]
        );
        assert!(
            (sb[i] - fb).abs() < 1e-6 * fb,
            "t = {}: {} vs {fb}",
            t.t[i],
            sb[i]
        );
    }
}

#[test]
fn platform4_rigid_agrees_with_the_hand_reduced_formulation() {
    let (interp, flat) = system("Platform4Rigid");
    let r = flat
        .index_reduction
        .expect("the platform is of higher index");
    assert_eq!(
        r.dropped_starts.len(),
        8,
        "the rods' positions and velocities"
    );
    let native = NativePlatform4Rigid::default();
    let spec = RigidPlatform4::default();
    for rtol in [1e-4, 1e-6, 1e-8] {
        let opts = options(rtol);
        let a = both(&native, &interp, &opts);
        let s = run(&spec, &opts);
        agrees(
            &a,
            &s,
            rtol,
            &[
                "supply.p",
                "line[1].p",
                "divider[2].xs",
                "cyl[1].p",
                "cyl[4].p",
                "cyl[1].x",
                "cyl[4].x",
                "platform.theta",
                "platform.phi",
            ],
        );
    }
}
