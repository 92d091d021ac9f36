//! `Hydro.Examples.ClosedLoopSync`, the electrohydraulic answer to the
//! paper's question, against the flow divider of Fig16: the same cylinders
//! and loads, each on its own proportional valve under a digital
//! controller at 1 kHz.

use std::path::PathBuf;

use hydro::interpreted::InterpretedModel;
use hydro::{OutputTimes, SimulationOptions, SolverOptions, Tolerance, Trajectory};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

fn run(file: &str, model: &str) -> Trajectory {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(file);
    let lib = Library::for_file_on(&path, file, &[]);
    let m = match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    };
    let opts = SimulationOptions {
        t0: 0.0,
        t_end: 5.0,
        output: OutputTimes::Every(1e-3),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-6),
            atol: Tolerance::Scalar(1e-9),
            ..Default::default()
        },
    };
    match hydro::simulate(&m, &opts) {
        Ok(t) => t,
        Err((e, _)) => panic!("{model}: {e}"),
    }
}

fn at(t: &Trajectory, name: &str, time: f64) -> f64 {
    let k =
        t.t.iter()
            .position(|&s| s >= time - 1e-9)
            .unwrap_or(t.len() - 1);
    t.row(k)[t.index_of(name).expect("a column")]
}

fn max_abs(t: &Trajectory, name: &str) -> f64 {
    t.column(name)
        .expect("a column")
        .iter()
        .fold(0.0, |m: f64, v| m.max(v.abs()))
}

#[test]
fn closed_loop_synchronisation_follows_its_ramp_and_beats_the_divider() {
    let cl = run(
        "../models/Hydro/Examples/ClosedLoopSync.hyd",
        "Hydro.Examples.ClosedLoopSync",
    );
    // a PI loop with velocity feedforward follows a ramp at its speed:
    // 0.16 m over 4.7 s
    let speed = 0.16 / 4.7;
    for cyl in ["cylA.x", "cylB.x"] {
        let v = (at(&cl, cyl, 4.5) - at(&cl, cyl, 1.5)) / 3.0;
        assert!(
            (v / speed - 1.0).abs() < 0.02,
            "{cyl}: {v} m/s against {speed}"
        );
        // and ends at the ramp's height
        assert!((at(&cl, cyl, 5.0) - 0.16).abs() < 2e-3, "{cyl} at the end");
    }
    // the controller acts at every sample: 5001 instants in [0, 5]
    assert!(
        cl.stats.discrete_events >= 5000,
        "{}",
        cl.stats.discrete_events
    );
    // the positioning error, the paper's measure, against the divider's
    let fig16 = run("../models/lifting_system.hyd", "Fig16");
    let (e_cl, e_fd) = (
        max_abs(&cl, "positioningError"),
        max_abs(&fig16, "positioningError"),
    );
    assert!(e_fd > 2.5e-3, "the divider's error: {e_fd}");
    assert!(e_cl < 1e-3, "the closed loop's error: {e_cl}");
    assert!(e_cl < e_fd / 2.5, "{e_cl} against {e_fd}");
}
