//! The discrete layer (`tests/idioms/hybrid.hyd`), each model against an
//! independent reference (closed forms, an exact discrete-time solution,
//! switching instants), through both backends: the generated Rust and the
//! interpreted tape agree to 1e-12.

use std::path::PathBuf;

use hydro::interpreted::InterpretedModel;
use hydro::{
    Model, OutputTimes, SimulationOptions, SolverError, SolverOptions, Tolerance, Trajectory,
};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

hydro::hydro_model!(NativeBall = Hybrid.Ball from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeSampled = Hybrid.SampledLag from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeThermostat = Hybrid.Thermostat from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeStop = Hybrid.Stop from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeEdges = Hybrid.Edges from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeAlgorithmic = Hybrid.Algorithmic from "idioms/hybrid.hyd");
hydro::hydro_model!(NativeSameInstant = Hybrid.SameInstant from "idioms/hybrid.hyd");

fn interpreted(model: &str) -> InterpretedModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("idioms/hybrid.hyd");
    let lib = Library::for_file_on(&path, "hybrid.hyd", &[]);
    match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

fn options(t_end: f64, dt: f64) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(dt),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-10),
            atol: Tolerance::Scalar(1e-12),
            ..SolverOptions::default()
        },
    }
}

fn run<M: Model>(m: &M, t_end: f64, dt: f64) -> Trajectory {
    match hydro::simulate(m, &options(t_end, dt)) {
        Ok(t) => t,
        Err((e, _)) => panic!("the run fails: {e}"),
    }
}

/// Both backends, which must agree on every output to 1e-12.
fn both<N: Model>(native: &N, model: &str, t_end: f64, dt: f64) -> Trajectory {
    let a = run(native, t_end, dt);
    let b = run(&interpreted(model), t_end, dt);
    assert_eq!(a.names, b.names, "{model}");
    assert_eq!(a.len(), b.len(), "{model}");
    assert_eq!(a.stats.events, b.stats.events, "{model}");
    assert_eq!(a.stats.discrete_events, b.stats.discrete_events, "{model}");
    assert_eq!(a.terminated, b.terminated, "{model}");
    for (x, y) in a.values.iter().zip(&b.values) {
        let scale = x.abs().max(y.abs()).max(1e-300);
        assert!((x - y).abs() <= 1e-12 * scale, "{model}: {x} against {y}");
    }
    a
}

/// The distinct values a column takes, in order.
fn distinct(traj: &Trajectory, name: &str) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in traj.column(name).unwrap_or_else(|| panic!("no {name}")) {
        if out.last() != Some(&v) {
            out.push(v);
        }
    }
    out
}

#[test]
fn a_bouncing_ball_bounces_when_the_closed_form_says_over_20_bounces() {
    let traj = both(&NativeBall::default(), "Hybrid.Ball", 4.02, 1e-3);
    let (e, g, h0) = (0.8f64, 9.81f64, 1.0f64);
    let t1 = (2.0 * h0 / g).sqrt();
    let v1 = g * t1;
    // bounce k at t1 + (2 v1 / g)(e + … + e^(k-1))
    let expected: Vec<f64> = (1..=20)
        .map(|k| t1 + 2.0 * v1 / g * (1..k).map(|j| e.powi(j)).sum::<f64>())
        .collect();
    let times: Vec<f64> = distinct(&traj, "tLast")[1..].to_vec();
    assert_eq!(times.len(), 20, "{times:?}");
    for (k, (t, x)) in times.iter().zip(&expected).enumerate() {
        assert!((t - x).abs() < 1e-7, "bounce {}: {t} against {x}", k + 1);
    }
    assert_eq!(traj.last("bounces"), Some(20.0));
    // two discrete events per bounce: the when-condition `h <= 0` becomes
    // true (the body acts), and false as the ball leaves the ground
    assert_eq!(traj.stats.discrete_events, 40);
}

#[test]
fn a_sampled_controller_follows_its_exact_discrete_time_solution() {
    let traj = both(&NativeSampled::default(), "Hybrid.SampledLag", 2.0, 0.1);
    let (t, k, r, ts) = (0.5f64, 2.0f64, 1.0f64, 0.1f64);
    let a = (-ts / t).exp();
    let y = traj.column("y").expect("y");
    // the row at each sample instant is the state there, before the sample
    let mut yk = 0.0;
    for (i, &got) in y.iter().enumerate() {
        assert!((got - yk).abs() < 1e-9, "y({i} Ts) = {got} against {yk}");
        let u = k * (r - yk);
        yk = a * yk + (1.0 - a) * u;
    }
    // the steady state of the loop: K r / (1 + K)
    assert!((yk - 2.0 / 3.0).abs() < 0.05);
}

#[test]
fn sample_instants_are_exact_over_a_long_run() {
    // 10001 samples: each instant is k·Ts computed from k, not a sum of Ts
    let m = interpreted("Hybrid.SampledLag");
    let traj = run(&m, 1000.05, 100.0);
    assert_eq!(traj.last("n"), Some(10001.0));
    assert_eq!(traj.last("tSample"), Some(10000.0 * 0.1));
    let sum: f64 = (0..10000).map(|_| 0.1).sum();
    assert_ne!(sum, 10000.0 * 0.1, "a sum would have drifted");
}

#[test]
fn a_sample_interval_that_is_not_positive_is_refused_before_the_run() {
    let mut m = interpreted("Hybrid.SampledLag");
    hydro::model::set_parameter_by_name(&mut m, "Ts", 0.0).expect("Ts is a parameter");
    let Err((e, traj)) = hydro::simulate(&m, &options(1.0, 0.1)) else {
        panic!("a sample of interval 0 never samples");
    };
    assert!(
        matches!(&e, SolverError::Assertion { message, .. } if message.contains("interval of `sample` must be positive")),
        "{e}"
    );
    assert!(traj.is_empty());
}

#[test]
fn a_hysteresis_switch_switches_at_the_closed_form_instants() {
    let traj = both(&NativeThermostat::default(), "Hybrid.Thermostat", 6.0, 0.01);
    // on at 2, off at 2.5, then every 1.5 s on and 0.5 s later off
    let expected = [2.0, 2.5, 3.5, 4.0, 5.0, 5.5];
    let at = distinct(&traj, "tSwitch")[1..].to_vec();
    assert_eq!(at.len(), expected.len(), "{at:?}");
    for (t, x) in at.iter().zip(expected) {
        assert!((t - x).abs() < 1e-8, "switch at {t}, expected {x}");
    }
    assert_eq!(traj.last("switches"), Some(6.0));
}

#[test]
fn terminate_ends_the_run_successfully_at_its_instant() {
    let traj = both(&NativeStop::default(), "Hybrid.Stop", 2.0, 0.1);
    let (t, message) = traj.terminated.clone().expect("terminated");
    assert!((t - 0.75).abs() < 1e-10, "{t}");
    assert_eq!(message, "x reached 0.75");
    // the results up to it, and none after
    assert!((traj.t_reached - 0.75).abs() < 1e-10);
    let last = *traj.t.last().expect("rows");
    assert!((last - 0.75).abs() < 1e-10, "{last}");
    assert_eq!(traj.len(), 9, "0, 0.1, …, 0.7 and the instant");
}

#[test]
fn edge_change_and_pre_on_a_known_signal() {
    let traj = both(&NativeEdges::default(), "Hybrid.Edges", 3.0, 0.01);
    // cos(2 pi t) < 0 in (0.25, 0.75) + k: it rises at 0.25, 1.25, 2.25
    assert_eq!(traj.last("rises"), Some(3.0));
    assert_eq!(traj.last("changes"), Some(6.0));
    let rises = distinct(&traj, "tRise");
    assert_eq!(rises.len(), 4);
    for (t, x) in rises[1..].iter().zip([0.25, 1.25, 2.25]) {
        assert!((t - x).abs() < 1e-9, "{t} against {x}");
    }
    // pre(high) at the last change (high to low at 2.75) was true
    assert_eq!(traj.last("wasHigh"), Some(1.0));
    // `when initial()` once; `when {a, b}` once per element that rises
    assert_eq!(traj.last("inits"), Some(1.0));
    assert_eq!(traj.last("both"), Some(2.0));
    // Booleans and Integers are written as 0/1 and integers
    let k = (0..NativeEdges::default().n_outputs())
        .find(|&i| NativeEdges::default().output_name(i) == "high")
        .expect("high");
    assert_eq!(
        NativeEdges::default().output_type(k),
        hydro::model::ValueType::Boolean
    );
}

#[test]
fn an_algorithm_section_assigns_with_for_while_if_and_when() {
    let traj = both(
        &NativeAlgorithmic::default(),
        "Hybrid.Algorithmic",
        1.1,
        0.01,
    );
    // x = t; y = (1 + 2 + 3 + 4) x, negated beyond x = 0.5
    let dev = traj
        .t
        .iter()
        .zip(traj.column("y").expect("y"))
        .map(|(&t, y)| (y - if t > 0.5 { -10.0 * t } else { 10.0 * t }).abs())
        .fold(0.0, f64::max);
    assert!(dev < 1e-9, "{dev}");
    assert_eq!(traj.last("count"), Some(4.0));
    // samples at 0, 0.25, 0.5, 0.75, 1, each holding x there
    assert_eq!(traj.last("ticks"), Some(5.0));
    let held = distinct(&traj, "held");
    assert_eq!(held.len(), 5, "{held:?}");
    for (h, x) in held.iter().zip([0.0, 0.25, 0.5, 0.75, 1.0]) {
        assert!((h - x).abs() < 1e-9, "{h} against {x}");
    }
}

#[test]
fn the_equations_of_an_instant_are_solved_together() {
    let traj = both(
        &NativeSameInstant::default(),
        "Hybrid.SameInstant",
        3.5,
        0.05,
    );
    let (y, m) = (traj.column("y").expect("y"), traj.column("m").expect("m"));
    let (s1, s2) = (
        traj.column("s1").expect("s1"),
        traj.column("s2").expect("s2"),
    );
    for i in 0..traj.len() {
        // m samples y = 10 n after n's update at the same instant
        assert_eq!(m[i], y[i], "m at {}", traj.t[i]);
        // two samplers in series at the same instants hold the same value
        assert_eq!(s1[i], s2[i], "s2 at {}", traj.t[i]);
    }
    // n = 3 at the sample at t = 2: `n >= 3` holds there
    assert_eq!(distinct(&traj, "tThird"), vec![-1.0, 2.0]);
    assert_eq!(traj.last("w"), Some(3.0));
}

#[test]
fn terminate_at_initialization_ends_the_run_at_once() {
    let traj = run(&interpreted("Hybrid.StopAtOnce"), 1.0, 0.1);
    assert_eq!(traj.terminated, Some((0.0, "stop at once".to_string())));
    assert_eq!(traj.len(), 1);
}

#[test]
fn a_model_without_states_steps_past_instants_an_ulp_apart() {
    // the sample at 0.3 (from 0 + 1·0.3) and the output time 3·0.1, one
    // ulp later
    let traj = run(&interpreted("Hybrid.NoStates"), 1.0, 0.1);
    assert_eq!(traj.last("k"), Some(4.0));
    assert_eq!(traj.last("y"), Some(1.0));
}

#[test]
fn chattering_stops_with_the_relation_and_the_time() {
    let m = interpreted("Hybrid.Chatter");
    let Err((e, traj)) = hydro::simulate(&m, &options(2.0, 0.01)) else {
        panic!("a relay without hysteresis chatters");
    };
    let SolverError::Chattering { t, variable, .. } = &e else {
        panic!("{e}");
    };
    assert!((t - 1.0).abs() < 1e-6, "{t}");
    assert_eq!(variable, "x > 0");
    // the results up to it are kept
    assert!(traj.len() >= 100);
}

#[test]
fn an_event_iteration_that_never_settles_names_the_variable() {
    let m = interpreted("Hybrid.Restless");
    let Err((e, _)) = hydro::simulate(&m, &options(1.0, 0.1)) else {
        panic!("it never settles");
    };
    assert!(
        matches!(&e, SolverError::EventIteration { variable, t, .. } if variable == "a" && *t == 0.0),
        "{e}"
    );
}
