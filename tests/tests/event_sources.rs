//! Sources of events besides `if`, `max` and plain time relations: the
//! relations the compiler makes for `abs` (`x >= 0`), `sign` (`x > 0` and
//! `x < 0`) and `min` (`a < b`), none inside `noEvent(...)`, and `time`
//! relations reached through `min(time, c)`. For small inline models, both
//! backends (the native type of `hydro_model!` and the interpreted tape)
//! get the expected number of zero-crossing functions, locate the events at
//! the instants of closed forms, and integrate to the closed-form values.

use hydro::interpreted::InterpretedModel;
use hydro::{
    hydro_model, Model, OutputTimes, SimulationOptions, SolverOptions, Tolerance, Trajectory,
};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;
use std::f64::consts::PI;

/// The `.hyd` text of a model, for the interpreter: the same literal the
/// native type was generated from.
trait Source {
    const NAME: &'static str;
    const TEXT: &'static str;
}

/// The native type from `hydro_model!` and its text for the interpreter.
macro_rules! model {
    ($name:ident, $text:literal) => {
        hydro_model!($name, $text);
        impl Source for $name {
            const NAME: &'static str = stringify!($name);
            const TEXT: &'static str = $text;
        }
    };
}

fn interpreted<M: Source>() -> InterpretedModel {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    lib.load_text("event_sources.hyd", M::TEXT);
    match InterpretedModel::compile(&lib, M::NAME) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}

/// Both backends of one model, native first.
fn both<M: Source + Model + Default>() -> (M, InterpretedModel) {
    (M::default(), interpreted::<M>())
}

fn options(t_end: f64, times: &[f64]) -> SimulationOptions {
    SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Times(times.to_vec()),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-8),
            atol: Tolerance::Scalar(1e-10),
            ..Default::default()
        },
    }
}

fn run<M: Model>(m: &M, opts: &SimulationOptions) -> Trajectory {
    hydro::simulate(m, opts)
        .map_err(|e| e.0)
        .expect("the model runs")
}

/// Runs both backends, checks they agree (same steps, same events, outputs
/// to 1e-12 relative), and returns the two trajectories.
fn run_both<N: Model, I: Model>(
    native: &N,
    interp: &I,
    opts: &SimulationOptions,
) -> [Trajectory; 2] {
    let (a, b) = (run(native, opts), run(interp, opts));
    assert_eq!(a.names, b.names);
    assert_eq!(a.stats.steps, b.stats.steps, "same steps");
    assert_eq!(a.events.len(), b.events.len(), "same events");
    for (ea, eb) in a.events.iter().zip(&b.events) {
        assert_eq!(ea.relations, eb.relations);
        assert!((ea.t - eb.t).abs() <= 1e-12 * ea.t.abs().max(1.0));
    }
    for (x, y) in a.values.iter().zip(&b.values) {
        let scale = x.abs().max(y.abs()).max(1e-300);
        assert!((x - y).abs() <= 1e-12 * scale, "native {x} interpreted {y}");
    }
    [a, b]
}

fn at(tr: &Trajectory, name: &str, t: f64) -> f64 {
    let i =
        tr.t.iter()
            .position(|&s| s == t)
            .unwrap_or_else(|| panic!("no output at {t}"));
    tr.row(i)[tr.index_of(name).unwrap_or_else(|| panic!("no {name}"))]
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what} = {got}, expected {want} (error {:e} > {tol:e})",
        (got - want).abs()
    );
}

/// The relations of a model: how many, and which are time relations.
fn relations(m: &dyn Model) -> Vec<(String, bool)> {
    (0..m.n_zero_crossings())
        .map(|i| (m.relation_name(i).to_string(), m.is_time_relation(i)))
        .collect()
}

// ----- how many relations ---------------------------------------------------

model!(
    CountAbs,
    r#"model CountAbs
  Real x(start = 0, fixed = true);
equation
  der(x) = -abs(x - 0.5);
end CountAbs;"#
);

model!(
    CountSign,
    r#"model CountSign
  Real x(start = 0, fixed = true);
equation
  der(x) = -sign(x - 0.5);
end CountSign;"#
);

model!(
    CountMin,
    r#"model CountMin
  Real x(start = 0, fixed = true);
equation
  der(x) = -min(x, 0.5);
end CountMin;"#
);

model!(
    CountNoEvent,
    r#"model CountNoEvent
  Real x(start = 0, fixed = true);
equation
  der(x) = -noEvent(abs(x - 0.5)) - noEvent(sign(x - 0.5)) - noEvent(min(x, 0.5))
    - noEvent(max(x, 0.5)) - noEvent(if x > 0.5 then 1 else 0);
end CountNoEvent;"#
);

model!(
    CountTime,
    r#"model CountTime
  parameter Real t_on = 0.3;
  Real x(start = 0, fixed = true);
equation
  der(x) = (if time >= t_on then 1 else 0) + min(time, 0.5);
end CountTime;"#
);

fn count_check(name: &str, native: &dyn Model, interp: &dyn Model, want: &[bool]) {
    for (backend, m) in [("native", native), ("interpreted", interp)] {
        let rels = relations(m);
        assert_eq!(
            rels.iter().map(|r| r.1).collect::<Vec<_>>(),
            want,
            "{name} ({backend}): relations (text, time relation) {rels:?}"
        );
    }
}

#[test]
fn abs_makes_one_relation() {
    let (n, i) = both::<CountAbs>();
    count_check("abs", &n, &i, &[false]);
}

#[test]
fn sign_makes_two_relations() {
    // sign(x) = if x > 0 then 1 else if x < 0 then -1 else 0
    let (n, i) = both::<CountSign>();
    count_check("sign", &n, &i, &[false, false]);
}

#[test]
fn min_makes_one_relation() {
    let (n, i) = both::<CountMin>();
    count_check("min", &n, &i, &[false]);
}

#[test]
fn no_relation_inside_no_event() {
    let (n, i) = both::<CountNoEvent>();
    count_check("noEvent", &n, &i, &[]);
}

#[test]
fn time_relations_are_time_events() {
    // `time >= t_on` and `time < 0.5` (from min(time, 0.5))
    let (n, i) = both::<CountTime>();
    count_check("time", &n, &i, &[true, true]);
    for m in [&n as &dyn Model, &i] {
        assert_eq!(m.next_time_event(0.0), 0.3);
        assert_eq!(m.next_time_event(0.3), 0.5);
        assert_eq!(m.next_time_event(0.5), f64::INFINITY);
    }
}

// ----- events that matter ---------------------------------------------------

model!(
    SignSwitch,
    r#"model SignSwitch "y = t - 0.3; x' = sign(y)"
  Real y(start = -0.3, fixed = true), x(start = 0, fixed = true);
equation
  der(y) = 1;
  der(x) = sign(y);
end SignSwitch;"#
);

#[test]
fn sign_switches_at_the_crossing() {
    // x = -t until t = 0.3, then x = t - 0.6: x(0.3) = -0.3, x(1) = 0.4;
    // one event instant at which both relations (y > 0, y < 0) flip.
    let (n, i) = both::<SignSwitch>();
    let opts = options(1.0, &[0.0, 0.3, 0.65, 1.0]);
    for tr in run_both(&n, &i, &opts) {
        println!("events {:?}; stats {:?}", tr.events, tr.stats);
        assert_eq!(tr.stats.events, 1, "{:?}", tr.events);
        assert_eq!(tr.stats.time_events, 0);
        assert_eq!(tr.stats.mode_flips, 2);
        assert_eq!(tr.events[0].relations, vec![0, 1]);
        close("event time", tr.events[0].t, 0.3, 1e-8);
        close("x(0.3)", at(&tr, "x", 0.3), -0.3, 1e-7);
        close("x(0.65)", at(&tr, "x", 0.65), 0.05, 1e-7);
        close("x(1)", at(&tr, "x", 1.0), 0.4, 1e-7);
        close("x(1) from final state", tr.final_state[1], 0.4, 1e-7);
    }
}

model!(
    AbsCosine,
    r#"model AbsCosine "p = cos t; x' = |p|"
  Real p(start = 1, fixed = true), q(start = 0, fixed = true), x(start = 0, fixed = true);
equation
  der(p) = q;
  der(q) = -p;
  der(x) = abs(p);
end AbsCosine;"#
);

#[test]
fn abs_has_an_event_at_each_zero_of_its_argument() {
    // x = ∫|cos|: sin t up to π/2 (x = 1), 2 - sin t up to 3π/2 (x = 3),
    // 4 + sin t after; events at π/2 and 3π/2.
    let (n, i) = both::<AbsCosine>();
    let opts = options(5.0, &[0.0, PI / 2.0, 2.0, 3.0 * PI / 2.0, 5.0]);
    for tr in run_both(&n, &i, &opts) {
        println!("events {:?}; stats {:?}", tr.events, tr.stats);
        assert_eq!(tr.stats.events, 2, "{:?}", tr.events);
        assert_eq!(tr.stats.mode_flips, 2);
        close("first event", tr.events[0].t, PI / 2.0, 1e-7);
        close("second event", tr.events[1].t, 1.5 * PI, 1e-7);
        assert!(tr.events.iter().all(|e| e.relations == vec![0]));
        close("x(π/2)", at(&tr, "x", PI / 2.0), 1.0, 1e-6);
        close("x(2)", at(&tr, "x", 2.0), 2.0 - 2f64.sin(), 1e-6);
        close("x(3π/2)", at(&tr, "x", 1.5 * PI), 3.0, 1e-6);
        close("x(5)", at(&tr, "x", 5.0), 4.0 + 5f64.sin(), 1e-6);
        close("p(5)", at(&tr, "p", 5.0), 5f64.cos(), 1e-6);
    }
}

model!(
    MinCosine,
    r#"model MinCosine "p = cos t; x' = min(p, 0.5)"
  Real p(start = 1, fixed = true), q(start = 0, fixed = true), x(start = 0, fixed = true);
equation
  der(p) = q;
  der(q) = -p;
  der(x) = min(p, 0.5);
end MinCosine;"#
);

#[test]
fn min_switches_branch_at_the_crossing() {
    // min(cos t, 0.5) = 0.5 up to π/3, cos t up to 5π/3: x = t/2, then
    // x = π/6 + sin t - √3/2; one event at π/3 in [0, 2].
    let (n, i) = both::<MinCosine>();
    let opts = options(2.0, &[0.0, PI / 3.0, 2.0]);
    for tr in run_both(&n, &i, &opts) {
        println!("events {:?}; stats {:?}", tr.events, tr.stats);
        assert_eq!(tr.stats.events, 1, "{:?}", tr.events);
        close("event", tr.events[0].t, PI / 3.0, 1e-7);
        close("x(π/3)", at(&tr, "x", PI / 3.0), PI / 6.0, 1e-6);
        let want = PI / 6.0 + 2f64.sin() - 3f64.sqrt() / 2.0;
        close("x(2)", at(&tr, "x", 2.0), want, 1e-6);
    }
}

#[test]
fn time_relations_through_min_are_hit_exactly() {
    // x' = [time >= 0.3] + min(time, 0.5): x(1) = 0.7 + 0.125 + 0.25.
    let (n, i) = both::<CountTime>();
    let opts = options(1.0, &[0.0, 0.3, 0.5, 1.0]);
    for tr in run_both(&n, &i, &opts) {
        println!("events {:?}; stats {:?}", tr.events, tr.stats);
        assert_eq!(tr.stats.events, 2, "{:?}", tr.events);
        assert_eq!(tr.stats.time_events, 2);
        let times: Vec<f64> = tr.events.iter().map(|e| e.t).collect();
        assert_eq!(times, vec![0.3, 0.5], "time events are hit exactly");
        assert!(tr.events.iter().all(|e| e.time_event));
        close("x(0.3)", at(&tr, "x", 0.3), 0.045, 1e-7);
        close("x(0.5)", at(&tr, "x", 0.5), 0.125 + 0.2, 1e-7);
        close("x(1)", at(&tr, "x", 1.0), 1.075, 1e-7);
    }
}

// ----- noEvent --------------------------------------------------------------

model!(
    NoEventCosine,
    r#"model NoEventCosine "p = cos t; the kinks are integrated over, not located"
  Real p(start = 1, fixed = true), q(start = 0, fixed = true);
  Real xa(start = 0, fixed = true), xm(start = 0, fixed = true);
equation
  der(p) = q;
  der(q) = -p;
  der(xa) = noEvent(abs(p));
  der(xm) = noEvent(min(p, 0.5));
end NoEventCosine;"#
);

#[test]
fn no_event_integrates_across_the_kink_without_events() {
    // the closed forms of `abs_has_an_event_…` and `min_switches_…`
    let (n, i) = both::<NoEventCosine>();
    assert_eq!(n.n_zero_crossings(), 0);
    assert_eq!(i.n_zero_crossings(), 0);
    let opts = options(5.0, &[0.0, 2.0, 5.0]);
    for tr in run_both(&n, &i, &opts) {
        println!("events {:?}; stats {:?}", tr.events, tr.stats);
        assert_eq!(tr.stats.events, 0);
        assert!(tr.events.is_empty());
        // (no event: the kinks cost accuracy, so a looser tolerance)
        close("xa(2)", at(&tr, "xa", 2.0), 2.0 - 2f64.sin(), 1e-5);
        close("xa(5)", at(&tr, "xa", 5.0), 4.0 + 5f64.sin(), 1e-5);
        let xm2 = PI / 6.0 + 2f64.sin() - 3f64.sqrt() / 2.0;
        close("xm(2)", at(&tr, "xm", 2.0), xm2, 1e-5);
        // after 5π/3 (≈ 5.236 > 5) still on the cos branch
        let xm5 = PI / 6.0 + 5f64.sin() - 3f64.sqrt() / 2.0;
        close("xm(5)", at(&tr, "xm", 5.0), xm5, 1e-5);
    }
}
