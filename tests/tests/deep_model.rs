//! A model with an expression 10,000 deep goes through `hydro_model!`:
//! the compiler's phases recurse over expression trees, and the macro once
//! overflowed rustc's stack with it (a crash of the compiler). It runs its
//! pipeline on a thread with a large stack now.

use hydro::{Model, SimulationOptions};

hydro::hydro_model!(DeepSum from "tests/data/deep_sum.hyd");

#[test]
fn a_sum_of_ten_thousand_terms_compiles_natively_and_runs() {
    let m = DeepSum::default();
    assert_eq!(m.n_states(), 1);
    let opts = SimulationOptions {
        t_end: 1.0,
        ..Default::default()
    };
    let traj = hydro::simulate(&m, &opts)
        .map_err(|e| e.0)
        .expect("it runs");
    // der(x) = 10,000 t: x(1) = 5,000
    let x = traj.last("x").expect("x");
    assert!((x - 5000.0).abs() < 1e-3, "x(1) = {x}");
}
