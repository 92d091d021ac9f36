//! Events: a body falling onto a stiff stop, a piecewise-linear force,
//! simultaneous events and time events, against closed forms.

use hydro::{simulate, Method, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance};

/// Every test runs with both families of methods.
const METHODS: [Method; 2] = [Method::Ndf, Method::Radau5];

fn opts(t_end: f64, rtol: f64, method: Method) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Intervals(200),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Scalar(rtol * 1e-2),
            method,
            ..Default::default()
        },
    }
}

/// A mass falling from `h0` onto a linear spring stop at x = 0 (no
/// damping): `x'' = -g + (if x < 0 then -k x else 0) / m`.
struct Bouncer {
    h0: f64,
    k: f64,
    m: f64,
}

const G: f64 = 9.81;

impl Model for Bouncer {
    fn n_states(&self) -> usize {
        2
    }
    fn n_zero_crossings(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        2
    }
    fn state_name(&self, i: usize) -> &str {
        ["x", "v"][i]
    }
    fn output_name(&self, i: usize) -> &str {
        ["x", "v"][i]
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x[0] = self.h0;
        x[1] = 0.0;
    }
    fn eval(&self, _t: f64, y: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        let stop = if m[0] { -self.k * y[0] } else { 0.0 };
        f[0] = y[1];
        f[1] = -G + stop / self.m;
    }
    fn jacobian_dense(&self, _t: f64, _y: &[f64], _z: &[f64], m: &[bool], j: &mut [f64]) -> bool {
        j[1] = if m[0] { -self.k / self.m } else { 0.0 };
        j[2] = 1.0;
        true
    }
    fn zero_crossings(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        zc[0] = -y[0]; // relation x < 0
    }
    fn initial_modes(&self, _t: f64, y: &[f64], _z: &[f64], m: &mut [bool]) {
        m[0] = y[0] < 0.0;
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

#[test]
fn falling_body_on_a_stiff_stop() {
    for method in METHODS {
        falling_body_on_a_stiff_stop_with(method);
    }
}

fn falling_body_on_a_stiff_stop_with(method: Method) {
    println!("{method:?}");
    let b = Bouncer {
        h0: 1.0,
        k: 1e7,
        m: 1.0,
    };
    let tr = match simulate(&b, &opts(1.5, 1e-10, method)) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    // closed forms: free fall, then half a period of the spring around the
    // static deflection, leaving with the entry speed, then free flight
    let t1 = (2.0 * b.h0 / G).sqrt();
    let vc = -G * t1;
    let omega = (b.k / b.m).sqrt();
    let x_eq = -b.m * G / b.k;
    let theta = std::f64::consts::PI - (vc.abs() / (omega * x_eq.abs())).atan();
    let t2 = t1 + 2.0 * theta / omega;
    let t3 = t2 + 2.0 * vc.abs() / G;
    let times: Vec<f64> = tr.events.iter().map(|e| e.t).collect();
    println!(
        "events {times:?}, expected {t1} {t2} {t3}; stats {:?}",
        tr.stats
    );
    assert!(times.len() >= 2, "{times:?}");
    // (the event times inherit the global error of the solution, which
    // is of the order of the tolerance)
    assert!(times.len() >= 3, "{times:?}");
    assert!((times[0] - t1).abs() < 1e-8, "contact {} vs {t1}", times[0]);
    assert!((times[1] - t2).abs() < 1e-8, "release {} vs {t2}", times[1]);
    assert!(
        (times[2] - t3).abs() < 1e-7,
        "second contact {} vs {t3}",
        times[2]
    );
    assert_eq!(tr.stats.events, times.len());
    assert!(tr
        .events
        .iter()
        .all(|e| e.relations == vec![0] && !e.time_event));
}

/// `x'' = if x > 1 then -1 else 1`, x(0) = v(0) = 0: crossings of x = 1 at
/// √2·(1, 3, 5, …).
struct PiecewiseLinear;

impl Model for PiecewiseLinear {
    fn n_states(&self) -> usize {
        2
    }
    fn n_zero_crossings(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        2
    }
    fn state_name(&self, i: usize) -> &str {
        ["x", "v"][i]
    }
    fn output_name(&self, i: usize) -> &str {
        ["x", "v"][i]
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x.fill(0.0);
    }
    fn eval(&self, _t: f64, y: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = y[1];
        f[1] = if m[0] { -1.0 } else { 1.0 };
    }
    fn zero_crossings(&self, _t: f64, y: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        zc[0] = y[0] - 1.0;
    }
    fn initial_modes(&self, _t: f64, y: &[f64], _z: &[f64], m: &mut [bool]) {
        m[0] = y[0] > 1.0;
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

#[test]
fn piecewise_linear_force_event_times() {
    for method in METHODS {
        piecewise_linear_force_event_times_with(method);
    }
}

fn piecewise_linear_force_event_times_with(method: Method) {
    println!("{method:?}");
    let tr = match simulate(&PiecewiseLinear, &opts(10.0, 1e-8, method)) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    let times: Vec<f64> = tr.events.iter().map(|e| e.t).collect();
    let expected: Vec<f64> = [1.0, 3.0, 5.0, 7.0]
        .iter()
        .map(|k| k * 2f64.sqrt())
        .collect();
    println!("events {times:?}; stats {:?}", tr.stats);
    assert_eq!(times.len(), expected.len(), "{times:?}");
    for (a, b) in times.iter().zip(&expected) {
        assert!((a - b).abs() < 1e-7, "event at {a}, expected {b}");
    }
    // the solution itself is piecewise quadratic: check x at the end
    // (t = 10 lies in the phase after the crossing at 7√2, where x'' = +1)
    let t4 = 7.0 * 2f64.sqrt();
    let x_end = 1.0 - 2f64.sqrt() * (10.0 - t4) + 0.5 * (10.0 - t4).powi(2);
    let x_end_sim = tr.last("x").unwrap_or(f64::NAN);
    assert!((x_end_sim - x_end).abs() < 1e-5, "{x_end_sim} vs {x_end}");
    // BDF starts at order 1 and restarts at order 1 after each event,
    // where it stays for at least two steps (k + 1 steps before an order
    // change): at least two order-1 steps per start, 10 here, where one
    // start alone would give about 4 (on a quadratic nothing else lowers
    // the order). (Radau IIA is a one-step method: it has no order to
    // restart.)
    assert!(
        method == Method::Radau5 || tr.stats.order_steps[0] >= 2 * (tr.stats.events + 1),
        "order-1 steps {:?} for {} events",
        tr.stats.order_steps,
        tr.stats.events
    );
}

/// Two relations that cross at the same instant (`x > 1` and `2x > 2`,
/// x = t), and a time relation `time >= 0.25` and `time >= 2.5`.
struct Simultaneous;

impl Model for Simultaneous {
    fn n_states(&self) -> usize {
        2
    }
    fn n_zero_crossings(&self) -> usize {
        4
    }
    fn n_outputs(&self) -> usize {
        2
    }
    fn state_name(&self, i: usize) -> &str {
        ["x", "y"][i]
    }
    fn output_name(&self, i: usize) -> &str {
        ["x", "y"][i]
    }
    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        x.fill(0.0);
    }
    fn eval(&self, _t: f64, _y: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        f[0] = 1.0;
        // y' = 1 + [x > 1] + [2x > 2] + [time >= 0.25] + [time >= 2.5]
        f[1] = 1.0 + m.iter().filter(|b| **b).count() as f64;
    }
    fn zero_crossings(&self, t: f64, y: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        zc[0] = y[0] - 1.0;
        zc[1] = 2.0 * y[0] - 2.0;
        zc[2] = t - 0.25;
        zc[3] = t - 2.5;
    }
    fn initial_modes(&self, t: f64, y: &[f64], _z: &[f64], m: &mut [bool]) {
        m[0] = y[0] > 1.0;
        m[1] = 2.0 * y[0] > 2.0;
        m[2] = t >= 0.25;
        m[3] = t >= 2.5;
    }
    fn is_time_relation(&self, i: usize) -> bool {
        i >= 2
    }
    fn next_time_event(&self, t: f64) -> f64 {
        [0.25, 2.5]
            .into_iter()
            .find(|&c| c > t)
            .unwrap_or(f64::INFINITY)
    }
    fn time_event_modes(&self, t: f64, m: &mut [bool]) {
        m[2] = t >= 0.25;
        m[3] = t >= 2.5;
    }
    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y.copy_from_slice(x);
    }
}

#[test]
fn simultaneous_and_time_events() {
    for method in METHODS {
        simultaneous_and_time_events_with(method);
    }
}

fn simultaneous_and_time_events_with(method: Method) {
    println!("{method:?}");
    let tr = match simulate(&Simultaneous, &opts(3.0, 1e-8, method)) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    println!("events {:?}; stats {:?}", tr.events, tr.stats);
    assert_eq!(tr.stats.events, 3, "{:?}", tr.events);
    assert_eq!(tr.stats.time_events, 2);
    assert_eq!(tr.stats.mode_flips, 4);
    // time events are hit exactly
    assert!(tr.events[0].time_event && tr.events[0].t == 0.25);
    assert!(tr.events[2].time_event && tr.events[2].t == 2.5);
    // both state relations flip together at t = 1
    assert!(!tr.events[1].time_event);
    assert!((tr.events[1].t - 1.0).abs() < 1e-10, "{}", tr.events[1].t);
    let mut rel = tr.events[1].relations.clone();
    rel.sort_unstable();
    assert_eq!(rel, vec![0, 1]);
    // y(3) = 3 + 2.75 + 2·2 + 0.5 from the piecewise constant slopes
    let y_end = tr.last("y").unwrap_or(f64::NAN);
    assert!((y_end - 10.25).abs() < 1e-8, "y(3) = {y_end}");
}

/// A DAE whose algebraic unknown jumps at an event: `y' = 1`, `x' = z`,
/// `0 = z - (if y > 1 then 2 else 0)`. Closed form: the event at t = 1,
/// `x = 2 (t - 1)` after it, `z` re-initialized from 0 to 2.
struct DaeJump;

impl Model for DaeJump {
    fn n_states(&self) -> usize {
        2
    }
    fn n_algebraic(&self) -> usize {
        1
    }
    fn n_zero_crossings(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        3
    }
    fn state_name(&self, i: usize) -> &str {
        ["y", "x"][i]
    }
    fn algebraic_name(&self, _i: usize) -> &str {
        "z"
    }
    fn output_name(&self, i: usize) -> &str {
        ["y", "x", "z"][i]
    }
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        x.fill(0.0);
        z[0] = 5.0; // inconsistent guess
    }
    fn eval(&self, _t: f64, _x: &[f64], z: &[f64], m: &[bool], f: &mut [f64], g: &mut [f64]) {
        f[0] = 1.0;
        f[1] = z[0];
        g[0] = z[0] - if m[0] { 2.0 } else { 0.0 };
    }
    fn zero_crossings(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        zc[0] = x[0] - 1.0;
    }
    fn initial_modes(&self, _t: f64, x: &[f64], _z: &[f64], m: &mut [bool]) {
        m[0] = x[0] > 1.0;
    }
    fn outputs(&self, _t: f64, x: &[f64], z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[0] = x[0];
        y[1] = x[1];
        y[2] = z[0];
    }
}

#[test]
fn dae_algebraic_unknown_is_reinitialized_at_events() {
    for method in METHODS {
        dae_algebraic_unknown_is_reinitialized_at_events_with(method);
    }
}

fn dae_algebraic_unknown_is_reinitialized_at_events_with(method: Method) {
    println!("{method:?}");
    let tr = match simulate(&DaeJump, &opts(2.0, 1e-8, method)) {
        Ok(t) => t,
        Err((e, _)) => panic!("{e}"),
    };
    assert_eq!(tr.stats.events, 1, "{:?}", tr.events);
    assert!((tr.events[0].t - 1.0).abs() < 1e-9, "{}", tr.events[0].t);
    let z = tr.column("z").unwrap_or_default();
    let x = tr.column("x").unwrap_or_default();
    // consistent z from the start (the guess 5 is replaced by 0)
    assert!(z[0].abs() < 1e-12, "z(0) = {}", z[0]);
    assert!((z[z.len() - 1] - 2.0).abs() < 1e-9);
    for (i, &t) in tr.t.iter().enumerate() {
        let expected = if t <= 1.0 { 0.0 } else { 2.0 * (t - 1.0) };
        assert!(
            (x[i] - expected).abs() < 1e-6,
            "x({t}) = {} vs {expected}",
            x[i]
        );
    }
}
