//! Relations of time and parameters only are time events, hit exactly
//! without a root search: in the plain form `time >= c` and in any affine
//! form (`time - t0 >= d`, `T - 4*time > 0`), with the threshold and its
//! direction worked out symbolically. Checked against the closed form of a
//! piecewise-constant right-hand side, both backends.

use hydro::interpreted::InterpretedModel;
use hydro::{simulate, Model, SimulationOptions};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

hydro::hydro_model!(Pulses from "tests/data/pulses.hyd");

fn check<M: Model>(m: &M, what: &str) {
    assert_eq!(m.n_zero_crossings(), 3, "{what}");
    for i in 0..3 {
        assert!(
            m.is_time_relation(i),
            "{what}: relation {i} is a time event"
        );
    }
    let opts = SimulationOptions {
        t_end: 1.0,
        ..Default::default()
    };
    let r = simulate(m, &opts)
        .map_err(|e| e.0)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    // x grows on [0.3, 0.5): 0.2; y on (2/3, 1]: 1/3
    let (x, y) = (r.last("x").expect("x"), r.last("y").expect("y"));
    assert!((x - 0.2).abs() < 1e-12, "{what}: x(1) = {x}");
    assert!((y - 1.0 / 3.0).abs() < 1e-12, "{what}: y(1) = {y}");
    let times: Vec<f64> = r.events.iter().map(|e| e.t).collect();
    assert_eq!(times.len(), 3, "{what}: {times:?}");
    for (t, want) in times.iter().zip([0.3, 0.5, 2.0 / 3.0]) {
        assert!(
            (t - want).abs() < 1e-14,
            "{what}: event at {t}, want {want}"
        );
    }
    assert!(r.events.iter().all(|e| e.time_event), "{what}");
    assert_eq!(r.stats.time_events, 3, "{what}");
}

#[test]
fn affine_time_relations_are_time_events_native() {
    check(&Pulses::default(), "native");
}

#[test]
fn affine_time_relations_are_time_events_interpreted() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pulses.hyd");
    let lib = Library::for_file(&file, "pulses.hyd");
    match InterpretedModel::compile(&lib, "Pulses") {
        Ok((m, _)) => check(&m, "interpreted"),
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    }
}
