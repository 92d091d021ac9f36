//! The hand-written lifting system of the shared spec: Jacobian against
//! finite differences, and the spec's coarse figures for Fig16.

use hydro::model::jacobian_fd_deviation;
use hydro::{simulate, Method, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};
use hydro_tests::lifting_spec::LiftingSystem;

fn run(model: &LiftingSystem, rtol: f64) -> hydro::Trajectory {
    let atol = Tolerance::Vector(vec![
        1.0, 1.0, 1.0, 1e-9, 1e-6, 1.0, 1e-7, 1e-6, 1.0, 1e-7, 1e-6,
    ]);
    run_with(model, rtol, atol, SolverOptions::default().method)
}

fn run_with(
    model: &LiftingSystem,
    rtol: f64,
    atol: Tolerance,
    method: Method,
) -> hydro::Trajectory {
    let opts = SimulationOptions {
        t0: 0.0,
        t_end: 5.0,
        output: OutputTimes::Intervals(500),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol,
            method,
            ..Default::default()
        },
    };
    match simulate(model, &opts) {
        Ok(t) => t,
        Err((e, t)) => panic!("failed at t = {}: {e}", t.t_reached),
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = LiftingSystem::fig17();
    // a state away from the kinks, with all modes of a running system
    let x = [
        7.4e6, 6.9e6, 6.1e6, 2e-4, 1e-3, 4.9e6, 0.1, 0.04, 2.6e6, 0.12, 0.05,
    ];
    for modes in [
        [
            true, false, true, true, false, false, false, false, false, false, false, false,
        ],
        [
            true, true, true, false, true, true, true, true, true, true, true, true,
        ],
        [
            false, false, false, true, true, true, false, false, true, true, false, false,
        ],
    ] {
        for t in [0.3, 1.7] {
            let dev = jacobian_fd_deviation(&m, t, &x, &[], &modes);
            let dev = dev.expect("the model has a dense Jacobian");
            assert!(
                dev < 1e-5,
                "Jacobian deviates by {dev:e} with modes {modes:?}"
            );
        }
    }
}

#[test]
fn parameters_are_settable_by_name() {
    let mut m = LiftingSystem::fig16();
    hydro::model::set_parameter_by_name(&mut m, "F_A", 60e3).expect("F_A exists");
    let mut x = [0.0; 11];
    m.start(&mut x, &mut []);
    assert!(
        (x[6] + 60e3 / 1e8).abs() < 1e-15,
        "start follows F_A: {}",
        x[6]
    );
    assert!(hydro::model::set_parameter_by_name(&mut m, "nope", 1.0).is_err());
}

#[test]
fn fig16_matches_the_spec_figures() {
    let m = LiftingSystem::fig16();
    let tr = run(&m, 1e-6);
    let get = |n: &str| tr.last(n).expect("output exists");
    let (xa, xb, pz, xs) = (
        get("cylA.x"),
        get("cylB.x"),
        get("supply.p"),
        get("divider.xs"),
    );
    println!("Fig16 at 5 s: cylA.x {xa:.5} cylB.x {xb:.5} supply.p {pz:.4e} divider.xs {xs:.4e}");
    println!("stats: {:?}", tr.stats);
    println!("events: {:?}", tr.events);
    assert!((xa - 0.2074).abs() < 0.002, "cylA.x = {xa}");
    assert!((xb - 0.2047).abs() < 0.002, "cylB.x = {xb}");
    assert!((pz - 7.50e6).abs() < 0.05e6, "supply.p = {pz}");
    assert!((xs - 0.37e-3).abs() < 0.02e-3, "divider.xs = {xs}");
    // the pump step is a time event hit exactly, then each piston leaves
    // its contact (force relation) and its stop (position relation)
    assert_eq!(tr.stats.events, 5, "events {:?}", tr.events);
    assert!(tr.events[0].time_event && tr.events[0].t == 0.05);
    // both pistons stay on their stops while the pressures build up, and
    // leave them at about 0.1 s
    let ta =
        tr.t.iter()
            .position(|&t| t >= 0.09)
            .expect("output at 0.09 s");
    assert!(tr.row(ta)[6] <= 0.0 && tr.row(ta)[9] <= 0.0);
    let lift: Vec<f64> = tr.events[1..].iter().map(|e| e.t).collect();
    assert!(lift.iter().all(|&t| (0.08..0.12).contains(&t)), "{lift:?}");
    // line B oscillates at about 10 Hz between roughly 1.5 and 5 MPa
    let pb = tr.column("cylB.p").expect("cylB.p");
    let late: Vec<f64> =
        tr.t.iter()
            .zip(&pb)
            .filter(|(t, _)| **t > 1.0)
            .map(|(_, p)| *p)
            .collect();
    let (lo, hi) = late
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &p| (a.min(p), b.max(p)));
    println!("cylB.p after 1 s: {lo:.3e} .. {hi:.3e}");
    assert!((1.0e6..2.0e6).contains(&lo) && (4.0e6..6.0e6).contains(&hi));
    // about 10 Hz: count upward crossings of the mid level over 1..5 s
    let mid = 0.5 * (lo + hi);
    let ups = late
        .windows(2)
        .filter(|w| w[0] < mid && w[1] >= mid)
        .count();
    println!("upward crossings of {mid:.3e} in 4 s: {ups}");
    assert!((25..=55).contains(&ups), "{ups} oscillations in 4 s");
}

/// The ranges of the 11 states over a trajectory.
fn ranges(tr: &hydro::Trajectory) -> Vec<f64> {
    (0..11)
        .map(|j| {
            let (lo, hi) = (0..tr.len())
                .map(|i| tr.row(i)[j])
                .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
            (hi - lo).max(1e-12)
        })
        .collect()
}

/// Two different methods, each at a tight tolerance (atol a fraction
/// rtol of each state's range), agree on the whole Fig16 trajectory: every
/// state within 1e-5 of its range at all 501 output times (dense output
/// included), with the same events.
#[test]
fn fig16_radau_and_bdf_agree() {
    let m = LiftingSystem::fig16();
    let range = ranges(&run(&m, 1e-6));
    let rtol = 1e-9;
    let atol = || Tolerance::Vector(range.iter().map(|r| rtol * r).collect());
    let ndf = run_with(&m, rtol, atol(), Method::Ndf);
    let radau = run_with(&m, rtol, atol(), Method::Radau5);
    assert_eq!(ndf.len(), radau.len());
    assert_eq!(radau.stats.events, 5, "{:?}", radau.events);
    for (a, b) in ndf.events.iter().zip(&radau.events) {
        assert_eq!(a.relations, b.relations);
        assert!((a.t - b.t).abs() < 1e-7, "event at {} against {}", a.t, b.t);
    }
    let mut worst = (0.0f64, 0, 0);
    for (j, r) in range.iter().enumerate() {
        for i in 0..ndf.len() {
            let d = (radau.row(i)[j] - ndf.row(i)[j]).abs() / r;
            if d > worst.0 {
                worst = (d, i, j);
            }
        }
    }
    println!(
        "largest difference {:.2e} of the range (state {}, t = {}); steps NDF {} Radau {}",
        worst.0, worst.2, ndf.t[worst.1], ndf.stats.steps, radau.stats.steps
    );
    assert!(worst.0 < 1e-5, "difference {:.2e}", worst.0);
}

#[test]
fn fig17_runs_through_with_its_events() {
    // Fig17: equal loads, a smaller line B, a 3 Hz force on A. The paper's
    // explicit RK4 is unstable here before the pump starts; BDF and Radau
    // IIA are not, and they agree on the end state.
    let m = LiftingSystem::fig17();
    let atol = Tolerance::Vector(vec![
        1.0, 1.0, 1.0, 1e-9, 1e-6, 1.0, 1e-7, 1e-6, 1.0, 1e-7, 1e-6,
    ]);
    let mut ends = Vec::new();
    for method in [Method::Ndf, Method::Radau5] {
        let tr = run_with(&m, 1e-6, atol.clone(), method);
        let (xa, xb) = (
            tr.last("cylA.x").unwrap_or(f64::NAN),
            tr.last("cylB.x").unwrap_or(f64::NAN),
        );
        println!(
            "Fig17 ({method:?}) at 5 s: cylA.x {xa:.6} cylB.x {xb:.6}; {:?}",
            tr.stats
        );
        assert!(tr.events[0].time_event && tr.events[0].t == 0.05);
        // both pistons have lifted off and extended by a similar stroke
        assert!(xa > 0.05 && xb > 0.05 && xa < 0.5 && xb < 0.5, "{xa} {xb}");
        assert!(
            (xa - xb).abs() < 0.1 * xa.max(xb),
            "synchronism: {xa} vs {xb}"
        );
        ends.push((xa, xb));
    }
    let ((a0, b0), (a1, b1)) = (ends[0], ends[1]);
    assert!((a0 - a1).abs() < 1e-4 && (b0 - b1).abs() < 1e-4, "{ends:?}");
}
