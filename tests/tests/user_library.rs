//! A user library directory on the library path (like MODELICAPATH): the
//! package `MyLib` of `tests/userlib/` is found by name, natively through
//! `HYDRO_PATH` (set for this crate's compilation by `build.rs`) and
//! interpreted through an explicit directory list, and both give the
//! closed-form solution x = e^(-t/tau) of its first-order lag.

use std::path::PathBuf;

use hydro::interpreted::InterpretedModel;
use hydro::{simulate, Model, SimulationOptions};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

hydro::hydro_model!(UsesMyLib from "tests/data/uses_mylib.hyd");

fn userlib() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("userlib")
}

fn check<M: Model>(m: &M, what: &str) {
    let opts = SimulationOptions {
        t_end: 1.0,
        ..Default::default()
    };
    let r = simulate(m, &opts)
        .map_err(|e| e.0)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let x = r.last("lag.x").expect("lag.x");
    let y = r.last("other.x").expect("other.x");
    // tau = 0.5, u = 0 from x = 1; tau = 2, u = 1 from x = 1 stays at 1.
    assert!((x - (-2.0f64).exp()).abs() < 1e-4, "{what}: {x}");
    assert!((y - 1.0).abs() < 1e-9, "{what}: {y}");
}

#[test]
fn a_user_library_is_found_by_the_macro_through_hydro_path() {
    check(&UsesMyLib::default(), "native");
}

#[test]
fn a_user_library_is_found_by_the_interpreter_on_the_given_path() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/uses_mylib.hyd");
    let lib = Library::for_file_on(&file, "uses_mylib.hyd", &[userlib()]);
    assert!(
        lib.diagnostics.is_empty(),
        "{}",
        render_all(&lib.diagnostics, &lib.sources, false)
    );
    let m = match InterpretedModel::compile(&lib, "UsesMyLib") {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    };
    check(&m, "interpreted");
    // The renamed, unqualified and multiple imports find the same class.
    let m = match InterpretedModel::compile(&lib, "ImportForms") {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    };
    let r = simulate(&m, &SimulationOptions::default())
        .map_err(|e| e.0)
        .expect("runs");
    for v in ["renamed.x", "unq.lag.x", "multi.lag.x"] {
        let x = r.last(v).unwrap_or(f64::NAN);
        assert!((x - (-2.0f64).exp()).abs() < 1e-4, "{v}: {x}");
    }
    // Without the directory the package is unknown, and the message says so.
    let lib = Library::for_file_on(&file, "uses_mylib.hyd", &[]);
    let Err(d) = InterpretedModel::compile(&lib, "UsesMyLib") else {
        panic!("MyLib is not on the path");
    };
    let text = render_all(&d, &lib.sources, false);
    assert!(text.contains("MyLib"), "{text}");
    // A directory that does not exist is reported, not skipped.
    let lib = Library::for_file_on(&file, "uses_mylib.hyd", &[userlib().join("no_such_dir")]);
    let text = render_all(&lib.diagnostics, &lib.sources, false);
    assert!(text.contains("does not exist"), "{text}");
}
