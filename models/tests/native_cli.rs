//! `hydro-native` writes the same CSV as `hydro simulate`: the native run of
//! Fig16 (generated Rust) against the interpreted run of the same `.hyd`
//! model, through the same options and the same CSV writer, byte for byte.

use std::process::Command;

use hydro::cli::{
    model_output_names, select_columns, simulate_with_progress, simulation_options, write_csv,
    RunArgs,
};
use hydro::dsl::library::Library;
use hydro::interpreted::InterpretedModel;

fn native(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_hydro-native"))
        .args(args)
        .output()
        .expect("hydro-native runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn native_csv_is_the_interpreted_csv() {
    let (code, csv, err) = native(&[
        "--model", "Fig16", "--t-end", "0.4", "--dt", "0.01", "--set", "F_A=60e3",
    ]);
    assert_eq!(code, 0, "{err}");
    // The interpreted run with the same options, written by the same code.
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let (mut m, flat) = InterpretedModel::compile(&lib, "Fig16")
        .map_err(|d| d.len())
        .expect("compiles");
    hydro::cli::apply_sets(&mut m, "Fig16", &["F_A=60e3".to_string()], &[]).expect("settable");
    let run = RunArgs {
        t_start: None,
        t_end: Some(0.4),
        dt: Some(0.01),
        rtol: None,
        atol: None,
        set: Vec::new(),
        max_order: None,
        method: None,
    };
    let opts = simulation_options(&run, &flat.experiment).expect("options");
    let (traj, failure) = simulate_with_progress(&m, &opts);
    assert!(failure.is_none());
    let cols = select_columns(&model_output_names(&m), &[]).expect("all columns");
    let path = std::env::temp_dir().join(format!("hydro-native-{}.csv", std::process::id()));
    write_csv(&traj, &cols, Some(&path)).expect("written");
    let interpreted = std::fs::read_to_string(&path).expect("readable");
    let _ = std::fs::remove_file(&path);
    assert_eq!(csv.lines().count(), 42, "header and 41 rows");
    assert!(csv.starts_with("time,"));
    assert_eq!(csv, interpreted, "native and interpreted CSV differ");
}

#[test]
fn native_errors() {
    let (code, _, err) = native(&["--model", "Fig61"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("no native model `Fig61`") && err.contains("Fig16"),
        "{err}"
    );
    let (code, _, err) = native(&["--model", "Fig16", "--set", "F_AA=1"]);
    assert_eq!(code, 1);
    assert!(err.contains("did you mean `F_A`"), "{err}");
}
