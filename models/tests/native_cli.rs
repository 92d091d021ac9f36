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
        linear_solver: None,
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

/// The study of the sweep tests: a Monte Carlo of Fig16 over 0.2 s.
const STUDY: &[&str] = &[
    "--t-end",
    "0.2",
    "--sample",
    "F_A=uniform(40e3,80e3)",
    "--sample",
    "F_B=uniform(40e3,80e3)",
    "--samples",
    "6",
    "--seed",
    "3",
    "--metric",
    "max(abs(cylA.x - cylB.x))",
];

#[derive(clap::Parser)]
struct Sweep {
    #[command(flatten)]
    opts: hydro::sweep::SweepOpts,
}

/// The same study run interpreted, in this process, through the code of
/// `hydro sweep`.
fn interpreted_sweep(extra: &[&str], out: &std::path::Path) {
    use clap::Parser as _;
    let args = std::iter::once("sweep")
        .chain(STUDY.iter().copied())
        .chain(extra.iter().copied())
        .chain(["--out", out.to_str().unwrap()]);
    let sweep = Sweep::parse_from(args);
    let file = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/lifting_system.hyd"));
    let (model, flat, lib) = InterpretedModel::from_file_with(
        file,
        "Fig16",
        &[],
        &hydro::dsl::flatten::Options::default(),
    )
    .expect("Fig16 compiles");
    let tape = model.tape();
    let make = || InterpretedModel::new(tape.clone());
    let subject = hydro::sweep::Subject {
        model: &model,
        make: &make,
        name: "Fig16",
        identity: lib
            .sources
            .files()
            .map(|(_, f)| ("source", f.text.clone().into_bytes()))
            .collect(),
        experiment: &flat.experiment,
        dirs: Vec::new(),
    };
    hydro::sweep::run_study(&subject, &sweep.opts).expect("the interpreted sweep runs");
}

#[test]
fn native_sweeps_shard_and_agree_with_interpreted_sweeps() {
    let dir = std::env::temp_dir().join(format!("hydro-native-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut args = vec!["sweep", "--model", "Fig16"];
    args.extend_from_slice(STUDY);
    let (code, one, err) = native(&args);
    assert_eq!(code, 0, "{err}");
    let parts: Vec<std::path::PathBuf> = (0..2)
        .map(|k| {
            let p = dir.join(format!("native-{k}.csv"));
            let shard = format!("{k}/2");
            let mut a = args.clone();
            a.extend(["--shard", &shard, "--out", p.to_str().unwrap()]);
            let (code, _, err) = native(&a);
            assert_eq!(code, 0, "{err}");
            p
        })
        .collect();
    assert_eq!(
        hydro::sweep::part::merge(&parts).expect("the native parts merge"),
        one
    );

    // the interpreted table: the same draws, the same metric to within the
    // solver's tolerance (the two differ in the last digits of the arithmetic)
    let table = dir.join("interpreted.csv");
    interpreted_sweep(&[], &table);
    let interpreted = std::fs::read_to_string(&table).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (one.lines().collect(), interpreted.lines().collect());
    assert_eq!(a.len(), 7);
    assert_eq!(a[0], b[0]);
    for (n, i) in a[1..].iter().zip(&b[1..]) {
        let (n, i): (Vec<&str>, Vec<&str>) = (n.split(',').collect(), i.split(',').collect());
        assert_eq!(n[..3], i[..3], "the same runs");
        let (x, y): (f64, f64) = (n[3].parse().unwrap(), i[3].parse().unwrap());
        assert!(
            (x - y).abs() <= 1e-3 * y.abs(),
            "native {x}, interpreted {y}"
        );
    }

    // a native part and an interpreted part are parts of different sweeps
    let foreign = dir.join("interpreted-1.csv");
    interpreted_sweep(&["--shard", "1/2"], &foreign);
    let err = hydro::sweep::part::merge(&[parts[0].clone(), foreign]).unwrap_err();
    assert!(err.contains("is a part of another sweep"), "{err}");
}
