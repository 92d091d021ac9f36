//! The library's models written with arrays: the discretised `Pipe` against
//! the physics of a closed line (the wave's round trip 2L/c and the
//! quarter-wave frequency c/(4L)), and `Platform4`, rewritten with arrays of
//! cylinders and dividers, against the trajectories its hand-written form
//! gave before (`data/platform4_before_arrays.csv`).

use hydro::interpreted::InterpretedModel;
use hydro::{Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance, Trajectory};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

fn compile(model: &str) -> InterpretedModel {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

fn run(m: &InterpretedModel, t_end: f64, dt: f64, rtol: f64) -> Trajectory {
    let opts = SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(dt),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Scalar(rtol * 1e-2),
            atol_from_nominal: true,
            ..Default::default()
        },
    };
    hydro::simulate(m, &opts)
        .map_err(|e| e.0)
        .expect("the model runs")
}

fn col(t: &Trajectory, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

/// The instants where `v` crosses `level` upwards (`up`) or downwards,
/// interpolated linearly between output points.
fn crossings(t: &[f64], v: &[f64], level: f64, up: bool) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..t.len() {
        let (a, b) = (v[k - 1] - level, v[k] - level);
        let crossed = if up {
            a < 0.0 && b >= 0.0
        } else {
            a > 0.0 && b <= 0.0
        };
        if crossed {
            out.push(t[k - 1] + (t[k] - t[k - 1]) * a / (a - b));
        }
    }
    out
}

#[test]
fn a_pressure_step_into_a_closed_pipe_returns_after_2l_over_c_and_rings_at_c_over_4l() {
    let m = compile("Hydro.Examples.PipeWave");
    let p = |name: &str| m.parameter(m.parameter_index(name).expect("a parameter"));
    let (l, b, rho, n) = (p("pipe.L"), p("pipe.B_eff"), p("pipe.rho"), p("pipe.n"));
    assert_eq!((l, b, n), (10.0, 1e9, 50.0));
    let c = (b / rho).sqrt();
    let t_step = 1e-3;
    let traj = run(&m, 0.2, 1e-5, 1e-6);
    let t = &traj.t;
    // the far end: the wave arrives after L/c and doubles there (dp = 1 MPa);
    // it reaches half the doubled pressure as the front passes
    let far = col(&traj, "pipe.p[50]");
    let arrival = crossings(t, &far, 1e6, true)[0] - t_step;
    let ratio = arrival / (l / c);
    assert!(
        (ratio - 1.0).abs() < 0.05,
        "the front arrives at {ratio} L/c"
    );
    // the inlet: the flow changes sign when the reflection returns, 2L/c
    // after the step
    let q = col(&traj, "pipe.q[1]");
    let down = crossings(t, &q, 0.0, false);
    let back = down[0] - t_step;
    let ratio = back / (2.0 * l / c);
    assert!(
        (ratio - 1.0).abs() < 0.05,
        "the reflection returns at {ratio} 2L/c"
    );
    // and it keeps reversing: one period of the quarter-wave mode per
    // downward crossing, over as many periods as the run holds
    assert!(down.len() >= 4, "{} periods", down.len());
    let periods = (down.len() - 1) as f64;
    let f = periods / (down[down.len() - 1] - down[0]);
    let ratio = f / (c / (4.0 * l));
    assert!((ratio - 1.0).abs() < 0.03, "rings at {ratio} c/(4L)");
    // the friction damps it: the flow's swing over the last period is
    // smaller than over the first
    let swing = |from: f64, to: f64| {
        t.iter()
            .zip(&q)
            .filter(|(&s, _)| s >= from && s < to)
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max)
    };
    let (first, last) = (
        swing(down[0], down[1]),
        swing(down[down.len() - 2], down[down.len() - 1]),
    );
    assert!(last < 0.9 * first, "swings {first} then {last}");
}

#[test]
fn platform4_with_arrays_gives_the_trajectories_of_its_hand_written_form() {
    let text = include_str!("data/platform4_before_arrays.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
        .collect();
    // the names of the hand-written model, and those of the arrays
    let renamed = |old: &str| -> String {
        old.replace("line2", "line[1]")
            .replace("line3", "line[2]")
            .replace("divider2", "divider[1]")
            .replace("divider3", "divider[2]")
            .replace("cyl1", "cyl[1]")
            .replace("cyl2", "cyl[2]")
            .replace("cyl3", "cyl[3]")
            .replace("cyl4", "cyl[4]")
    };
    let m = compile("Platform4");
    let traj = run(&m, 5.0, 0.05, 1e-8);
    assert_eq!(traj.len(), rows.len());
    for (j, old) in header.iter().enumerate().skip(1) {
        let new = col(&traj, &renamed(old));
        let scale = rows.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
        for (k, r) in rows.iter().enumerate() {
            assert!(
                (new[k] - r[j]).abs() <= 1e-6 * scale,
                "{old} at t = {}: {} before, {} now",
                r[0],
                r[j],
                new[k]
            );
        }
    }
}
