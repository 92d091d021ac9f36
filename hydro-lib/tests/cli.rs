//! End-to-end tests of the `hydro` command line: they run the built binary
//! on the repository's models. Simulations are kept short.
#![cfg(feature = "cli")]

mod common;
use common::{Out, MODEL};

use std::path::PathBuf;

use assert_cmd::Command;

fn hydro() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hydro"))
}

fn run(cmd: &mut Command) -> Out {
    cmd.output().expect("the hydro binary runs").into()
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

fn rows(csv: &str) -> Vec<Vec<String>> {
    csv.lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn check_a_clean_file() {
    let o = run(hydro().args(["check", MODEL]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stderr.contains("lifting_system.hyd: ok"), "{}", o.stderr);
}

#[test]
fn check_a_model_prints_its_summary() {
    let o = run(hydro().args(["check", MODEL, "--model", "Fig16"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    for want in [
        "model Fig16",
        "states: 11: ",
        "cylA.x",
        "algebraic unknowns: 0",
        "equations: ",
        "zero-crossing functions: 12",
        "time >= setting.startTime (time event)",
        "parameters: ",
    ] {
        assert!(o.stdout.contains(want), "`{want}` missing in\n{}", o.stdout);
    }
    // parameters with values and units
    let line = o
        .stdout
        .lines()
        .find(|l| l.trim_start().starts_with("p_cr "))
        .expect("p_cr listed");
    assert!(line.ends_with("= 25000000 Pa"), "{line}");
}

#[test]
fn check_prints_the_index_reduction_of_a_rigid_model() {
    let o = run(hydro().args(["check", MODEL, "--model", "Fig16Rigid"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    for want in [
        "index reduction: 10 equation(s) differentiated (Pantelides), states chosen by dummy derivatives",
        // a differentiated constraint of the beam on rod A, at the velocity level
        "d/dt: der(beam.flange_a.s) = der(beam.z) - (beam.a + beam.c) * (cos(beam.theta) * der(beam.theta))",
        "    states: divider.psA, divider.psB, divider.xs, divider.vs, cylA.p, cylB.p, supply.p, beam.z, beam.v, beam.theta, beam.w",
        "    dummy derivatives: der(cylA.x), der(cylA.v), der(cylB.x), der(cylB.v)",
        "fixed start values the constraints determine (checked at initialization): cylA.x, cylA.v, cylB.x, cylB.v",
    ] {
        assert!(o.stdout.contains(want), "`{want}` missing in\n{}", o.stdout);
    }
    // a model of index 1 has no such section
    let o = run(hydro().args(["check", MODEL, "--model", "Fig16"]));
    assert!(!o.stdout.contains("index reduction"), "{}", o.stdout);
}

#[test]
fn check_reports_errors_with_status_1() {
    let d = scratch("check-bad");
    let bad = d.join("bad.hyd");
    std::fs::write(
        &bad,
        "model Bad\n  Real x\nequation\n  der(x) = -x;\nend Bad;\n",
    )
    .unwrap();
    let o = run(hydro().args(["check", "--color", "never"]).arg(&bad));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("missing `;`"), "{}", o.stderr);
    assert!(o.stderr.contains("bad.hyd: 1 error"), "{}", o.stderr);
    let o = run(hydro().args(["check", MODEL, "--model", "Nope", "--color", "never"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no model named `Nope`"), "{}", o.stderr);
    let o = run(hydro().args(["check", "no/such.hyd"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("cannot read"), "{}", o.stderr);
}

#[test]
fn flatten_prints_the_flat_model() {
    let o = run(hydro().args(["flatten", MODEL, "--model", "Fig16"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.contains("cylA.x"));
    assert!(o.stdout.contains("der("), "{}", o.stdout);
}

#[test]
fn simulate_writes_a_csv_of_every_output_instant() {
    let o = run(hydro().args([
        "simulate", MODEL, "--model", "Fig16", "--t-end", "0.3", "--dt", "0.01",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let r = rows(&o.stdout);
    assert_eq!(r[0][0], "time");
    assert!(r[0].iter().any(|n| n == "cylA.x") && r[0].iter().any(|n| n == "cylB.x"));
    assert_eq!(r.len(), 1 + 31, "header and t = 0, 0.01, …, 0.3");
    assert!(r.iter().all(|row| row.len() == r[0].len()));
    assert_eq!(r[1][0].parse::<f64>().unwrap(), 0.0);
    assert!((r[31][0].parse::<f64>().unwrap() - 0.3).abs() < 1e-12);
}

#[test]
fn simulate_vars_out_and_stats() {
    let d = scratch("sim-out");
    let csv = d.join("f.csv");
    let o = run(hydro()
        .args(["simulate", MODEL, "--model", "Fig16", "--t-end", "0.2"])
        .args(["--vars", "cylA.x,cylB.x", "--stats", "--out"])
        .arg(&csv));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.is_empty());
    for want in [
        "steps: ",
        "Jacobian evaluations: ",
        "LU factorizations: ",
        "events: ",
        "wall time: ",
    ] {
        assert!(o.stderr.contains(want), "`{want}` missing in {}", o.stderr);
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let r = rows(&text);
    assert_eq!(r[0], ["time", "cylA.x", "cylB.x"]);
    assert!(r.len() > 10);
}

#[test]
fn set_changes_a_derived_parameter() {
    let first = |extra: &[&str]| {
        let o = run(hydro()
            .args(["simulate", MODEL, "--model", "Fig16"])
            .args(["--t-end", "0.01", "--dt", "0.01", "--vars", "cylA.x"])
            .args(extra));
        assert_eq!(o.code, 0, "{}", o.stderr);
        let r = rows(&o.stdout);
        r[1][1].parse::<f64>().unwrap()
    };
    let x0 = first(&["--set", "F_A=60e3"]);
    assert!((x0 - (-60e3 / 1e8)).abs() < 1e-15, "{x0}");
    assert!((first(&[]) - x0).abs() > 1e-6);
}

#[test]
fn simulate_errors() {
    let base = ["simulate", MODEL, "--model", "Fig16", "--color", "never"];
    let o = run(hydro().args(base).args(["--set", "F_X=1"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("has no parameter `F_X`"), "{}", o.stderr);
    assert!(o.stderr.contains("did you mean `F_A`"), "{}", o.stderr);
    let o = run(hydro().args(base).args(["--set", "F_A=abc"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("`abc` is not a number"), "{}", o.stderr);
    let o = run(hydro().args(base).args(["--set", "F_A"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("expected NAME=VALUE"), "{}", o.stderr);
    let o = run(hydro().args(base).args(["--set", "cylA.Sc=1e-3"]));
    assert_eq!(o.code, 1);
    assert!(
        o.stderr
            .contains("the parameter `cylA.Sc` is final and cannot be set"),
        "{}",
        o.stderr
    );
    let o = run(hydro().args(base).args(["--t-end", "abc"]));
    assert_eq!(o.code, 2, "clap's usage error");
    assert!(o.stderr.contains("invalid value 'abc'"), "{}", o.stderr);
    let o = run(hydro().args(base).args(["--t-end", "-1"]));
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("must be after the start time"),
        "{}",
        o.stderr
    );
    let o = run(hydro().args(base).args(["--vars", "cylA.y"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no variable `cylA.y`"), "{}", o.stderr);
    let o = run(hydro().args([
        "simulate",
        "no/such.hyd",
        "--model",
        "Fig16",
        "--color",
        "never",
    ]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("cannot read"), "{}", o.stderr);
    let o = run(hydro().args(["simulate", MODEL, "--model", "Nope", "--color", "never"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no model named `Nope`"), "{}", o.stderr);
    assert!(!o.stderr.contains("panicked"));
}

#[test]
fn simulate_plots_svg_and_png() {
    let d = scratch("sim-plot");
    let (svg, png, csv) = (d.join("f.svg"), d.join("f.png"), d.join("f.csv"));
    for p in [&svg, &png] {
        let o = run(hydro()
            .args(["simulate", MODEL, "--model", "Fig16", "--t-end", "0.2"])
            .args([
                "--vars",
                "cylA.x,cylB.x,divider.psA,cylA.v,pump.Qp",
                "--out",
            ])
            .arg(&csv)
            .arg("--plot")
            .arg(p));
        assert_eq!(o.code, 0, "{}", o.stderr);
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg"));
    for want in [
        "pressure [MPa]",
        "displacement [mm]",
        "velocity [m/s]",
        "flow [l/min]",
        "time [s]",
        "cylA.x",
    ] {
        assert!(text.contains(want), "`{want}` missing in the SVG");
    }
    // without --vars: the states
    let o = run(hydro()
        .args([
            "simulate", MODEL, "--model", "Fig16", "--t-end", "0.1", "--out",
        ])
        .arg(&csv)
        .arg("--plot")
        .arg(&svg));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("cylB.v") && text.contains("divider.psB"));
    assert!(!text.contains("pump.eta_v"));
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"));
    let o = run(hydro()
        .args(["simulate", MODEL, "--model", "Fig16", "--plot"])
        .arg(d.join("f.pdf")));
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("must end in .svg or .png"),
        "{}",
        o.stderr
    );
}

#[test]
fn plot_a_csv_infers_units_from_names() {
    let d = scratch("plot");
    let (csv, svg) = (d.join("f.csv"), d.join("f.svg"));
    let o = run(hydro()
        .args([
            "simulate", MODEL, "--model", "Fig16", "--t-end", "0.1", "--out",
        ])
        .arg(&csv));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = run(hydro()
        .arg("plot")
        .arg(&csv)
        .args(["--vars", "cylA.x,divider.psA,cylA.F_ext,divider.Q_A", "-o"])
        .arg(&svg));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let text = std::fs::read_to_string(&svg).unwrap();
    for want in [
        "displacement [mm]",
        "pressure [MPa]",
        "force [kN]",
        "flow [l/min]",
    ] {
        assert!(text.contains(want), "`{want}` missing");
    }
    let o = run(hydro()
        .arg("plot")
        .arg(&csv)
        .args(["--vars", "nope", "-o"])
        .arg(&svg));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no variable `nope`"), "{}", o.stderr);
    let o = run(hydro().args(["plot", "no/such.csv", "-o"]).arg(&svg));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("cannot read"), "{}", o.stderr);
}

fn sweep_table(threads: &str) -> String {
    let o = run(hydro()
        .env("RAYON_NUM_THREADS", threads)
        .args(["sweep", MODEL, "--model", "Fig16", "--t-end", "0.1"])
        .args(["--sample", "F_A=uniform(40e3,80e3)"])
        .args(["--sample", "F_B=uniform(40e3,80e3)"])
        .args(["--samples", "4", "--seed", "42"])
        .args(["--metric", "max(abs(cylA.x - cylB.x))"])
        .args(["--metric", "final(cylA.x)"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    o.stdout
}

#[test]
fn sweep_is_deterministic_across_thread_counts() {
    let one = sweep_table("1");
    let two = sweep_table("2");
    assert_eq!(one, two);
    let r = rows(&one);
    assert_eq!(
        r[0],
        [
            "run",
            "F_A",
            "F_B",
            "max(abs(cylA.x - cylB.x))",
            "final(cylA.x)",
            "status",
            "message"
        ]
    );
    assert_eq!(r.len(), 5);
    for row in &r[1..] {
        let fa: f64 = row[1].parse().unwrap();
        assert!((40e3..80e3).contains(&fa));
        assert_eq!(row[5], "ok");
    }
    // the draws differ between runs
    assert_ne!(r[1][1], r[2][1]);
}

#[test]
fn sweep_over_a_grid_with_a_plot() {
    let d = scratch("sweep");
    let (csv, svg) = (d.join("t.csv"), d.join("t.svg"));
    let o = run(hydro()
        .args(["sweep", MODEL, "--model", "Fig16", "--t-end", "0.1"])
        .args([
            "--vary",
            "F_A=40e3:80e3:3",
            "--metric",
            "max(cylA.x)",
            "--out",
        ])
        .arg(&csv)
        .arg("--plot")
        .arg(&svg));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let r = rows(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(r.len(), 4);
    let fa: Vec<&str> = r[1..].iter().map(|row| row[1].as_str()).collect();
    assert_eq!(fa, ["4e4", "6e4", "8e4"]);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
}

#[test]
fn sweep_errors() {
    let base = ["sweep", MODEL, "--model", "Fig16"];
    let metric = ["--metric", "max(cylA.x)"];
    let o = run(hydro()
        .args(base)
        .args(["--vary", "F_X=1:2:2"])
        .args(metric));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("did you mean `F_A`"), "{}", o.stderr);
    let o = run(hydro()
        .args(base)
        .args(["--vary", "F_A=1:x:2"])
        .args(metric));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("`x` is not a number"), "{}", o.stderr);
    let o = run(hydro()
        .args(base)
        .args(["--vary", "F_A=1:2:2", "--metric", "max(cylA.y)"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("no variable `cylA.y`"), "{}", o.stderr);
    let o = run(hydro()
        .args(base)
        .args(["--vary", "F_A=1:2:2", "--metric", "peak(cylA.x)"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("expected max(…)"), "{}", o.stderr);
}

#[test]
fn help_has_examples() {
    let o = run(hydro().arg("--help"));
    assert_eq!(o.code, 0);
    assert!(o
        .stdout
        .contains("hydro simulate models/lifting_system.hyd"));
    for cmd in ["check", "flatten", "simulate", "plot", "sweep", "merge"] {
        let o = run(hydro().args([cmd, "--help"]));
        assert_eq!(o.code, 0, "{cmd}");
        assert!(o.stdout.contains("Example"), "{cmd} --help has no example");
        assert!(o.stdout.contains(&format!("hydro {cmd} ")), "{cmd}");
    }
}

/// `x' = x²` from `x0` blows up at `t = 1/x0`.
const BLOW: &str = "model Blow\n  parameter Real x0 = 1;\n  Real x(start = x0, fixed = true);\nequation\n  der(x) = x * x;\nend Blow;\n";

#[test]
fn a_solver_failure_keeps_the_results_up_to_it() {
    let d = scratch("blow");
    let file = d.join("blow.hyd");
    std::fs::write(&file, BLOW).unwrap();
    let o = run(hydro().arg("simulate").arg(&file).args([
        "--model", "Blow", "--t-end", "0.5", "--dt", "0.05", "--set", "x0=10",
    ]));
    assert_eq!(o.code, 2);
    assert!(o.stderr.contains("the simulation failed"), "{}", o.stderr);
    assert!(o.stderr.contains("were written"), "{}", o.stderr);
    let r = rows(&o.stdout);
    assert_eq!(r[0], ["time", "x"]);
    assert_eq!(r.len(), 3, "t = 0 and 0.05, before the blow-up at 0.1");
    // in a sweep, a failed run is a row marked failed
    let o = run(hydro()
        .arg("sweep")
        .arg(&file)
        .args(["--model", "Blow", "--t-end", "0.5", "--vary", "x0=0.1:10:2"])
        .args(["--metric", "max(x)"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let r = rows(&o.stdout);
    assert_eq!(r.len(), 3);
    assert_eq!(r[1][3], "ok");
    assert_eq!(r[2][2], "");
    assert_eq!(r[2][3], "failed");
    assert!(!r[2][4].is_empty());
    assert!(o.stderr.contains("1 of 2 runs failed"), "{}", o.stderr);
}

#[test]
fn check_compiles_every_model_of_the_file() {
    let d = scratch("check-compile");
    let bad = d.join("typo.hyd");
    std::fs::write(&bad, "model Typo\n  Hydro.Valves.Orifise o;\nend Typo;\n")
        .expect("scratch file");
    let o = run(hydro().args(["check", "--color", "never"]).arg(&bad));
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("unknown class `Hydro.Valves.Orifise`"),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr.contains("did you mean `Hydro.Valves.Orifice`"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("typo.hyd:2:3"), "{}", o.stderr);
    // A component with an input is fine on its own: the input is connected
    // where the component is used.
    let o = run(hydro().args(["check", "../models/Hydro/Pumps/VariablePump.hyd"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stderr.contains("1 model(s) checked"), "{}", o.stderr);
}

#[test]
fn a_model_started_at_rest_from_the_command_line() {
    let d = scratch("at-rest");
    let file = d.join("rest.hyd");
    std::fs::write(
        &file,
        "model Rest\n  parameter Real u = 3;\n  Real x(start = 1);\nequation\n  0.5 * der(x) = u - x ^ 2;\ninitial equation\n  der(x) = 0;\nend Rest;\n",
    )
    .expect("write");
    let file = file.to_string_lossy().into_owned();
    let o = run(hydro().args(["check", &file, "--model", "Rest"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout
            .contains("determined by initial equations (start values are guesses): 1: x"),
        "{}",
        o.stdout
    );
    let out = d.join("rest.csv");
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Rest",
        "--t-end",
        "1",
        "--set",
        "u=2",
        "--out",
        &out.to_string_lossy(),
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let csv = std::fs::read_to_string(&out).expect("csv written");
    let r = rows(&csv);
    assert_eq!(r[0], ["time", "x"]);
    // At rest at x = sqrt(u) for the parameter as set, from the first row on.
    for row in &r[1..] {
        let x: f64 = row[1].parse().expect("number");
        assert!((x - 2f64.sqrt()).abs() < 1e-6, "{row:?}");
    }
}

#[test]
fn max_order_and_method_reach_the_integrator() {
    // at most order 2: the statistics show no step at orders 3 to 5
    let o = run(hydro()
        .args(["simulate", MODEL, "--model", "Fig16", "--t-end", "0.5"])
        .args([
            "--max-order",
            "2",
            "--method",
            "bdf",
            "--stats",
            "--vars",
            "cylA.x",
        ]));
    // the counts of `steps at each order: 1: a, 2: b, …` in --stats
    let order_counts = |stderr: &str| -> Vec<usize> {
        let line = stderr
            .lines()
            .find_map(|l| l.strip_prefix("steps at each order: "))
            .unwrap_or_else(|| panic!("no order line in {stderr}"));
        line.split(", ")
            .map(|kv| kv.split(": ").nth(1).unwrap().parse().unwrap())
            .collect()
    };
    assert_eq!(o.code, 0, "{}", o.stderr);
    let counts = order_counts(&o.stderr);
    assert_eq!(counts.len(), 5, "{counts:?}");
    assert!(counts[0] + counts[1] > 0, "{counts:?}");
    assert_eq!(&counts[2..], &[0, 0, 0], "{counts:?}");
    // by default the higher orders are used on the same run
    let o = run(hydro()
        .args(["simulate", MODEL, "--model", "Fig16", "--t-end", "0.5"])
        .args(["--stats", "--vars", "cylA.x"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let counts = order_counts(&o.stderr);
    assert!(counts[2..].iter().sum::<usize>() > 0, "{counts:?}");
    // Radau IIA: every step at order 5
    let o = run(hydro()
        .args(["simulate", MODEL, "--model", "Fig16", "--t-end", "0.5"])
        .args(["--method", "radau5", "--stats", "--vars", "cylA.x"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let counts = order_counts(&o.stderr);
    assert_eq!(&counts[..4], &[0, 0, 0, 0], "{counts:?}");
    assert!(counts[4] > 0, "{counts:?}");
    // an order outside 1..=5 is refused with the range
    let o = run(hydro().args(["simulate", MODEL, "--model", "Fig16", "--max-order", "6"]));
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("1..=5"), "{}", o.stderr);
}

#[test]
fn user_library_directories_from_the_option_and_from_hydro_path() {
    let d = scratch("userlib");
    let lib = d.join("libs/Tanks");
    std::fs::create_dir_all(&lib).expect("library directory");
    std::fs::write(lib.join("package.hyd"), "package Tanks\nend Tanks;\n").expect("write");
    std::fs::write(
        lib.join("Drain.hyd"),
        "within Tanks;\nmodel Drain\n  parameter Real k = 2;\n  Real h(start = 1, fixed = true);\nequation\n  der(h) = -k * h;\nend Drain;\n",
    )
    .expect("write");
    let file = d.join("plant.hyd");
    std::fs::write(
        &file,
        "model Plant\n  Tanks.Drain tank(k = 3);\nend Plant;\n",
    )
    .expect("write");
    let libs = d.join("libs");
    let args = |extra: &[&str]| {
        let mut v: Vec<String> = vec![
            "simulate".into(),
            file.display().to_string(),
            "--model".into(),
            "Plant".into(),
            "--t-end".into(),
            "0.5".into(),
            "--vars".into(),
            "tank.h".into(),
            "--color".into(),
            "never".into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    // h(0.5) = e^(-1.5), from the last row of the CSV on stdout
    let h_end = |o: &Out| -> f64 {
        let r = rows(&o.stdout);
        r.last()
            .and_then(|row| row.get(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    };
    let without = run(hydro().args(args(&[])).env_remove("HYDRO_PATH"));
    assert_eq!(without.code, 1);
    assert!(without.stderr.contains("Tanks.Drain"), "{}", without.stderr);
    let opt = run(hydro()
        .args(args(&["--library", &libs.display().to_string()]))
        .env_remove("HYDRO_PATH"));
    assert_eq!(opt.code, 0, "{}", opt.stderr);
    assert!(
        (h_end(&opt) - (-1.5f64).exp()).abs() < 1e-4,
        "{}",
        opt.stdout
    );
    let env = run(hydro().args(args(&[])).env("HYDRO_PATH", &libs));
    assert_eq!(env.code, 0, "{}", env.stderr);
    assert_eq!(h_end(&env), h_end(&opt));
    // the option works for `check` too, and a missing directory is an error
    let o = run(hydro()
        .args([
            "check",
            &file.display().to_string(),
            "--model",
            "Plant",
            "-L",
        ])
        .arg(&libs)
        .env_remove("HYDRO_PATH"));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = run(hydro()
        .args(args(&[
            "--library",
            &d.join("nowhere").display().to_string(),
        ]))
        .env_remove("HYDRO_PATH"));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("does not exist"), "{}", o.stderr);
}

const IDIOMS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/idioms");

#[test]
fn a_failed_assertion_exits_1_with_its_message_time_and_place_and_keeps_the_results() {
    let d = scratch("assert");
    let out = d.join("a.csv");
    let file = format!("{IDIOMS}/assertions.hyd");
    let o = run(hydro()
        .args(["simulate", &file, "--model", "RunAssert", "--out"])
        .arg(&out));
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("assertion failed at t = 0.3499999")
            && o.stderr.contains("x = 0.7 reached the limit"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("assertions.hyd:32:3"), "{}", o.stderr);
    let csv = std::fs::read_to_string(&out).expect("written");
    let last = rows(&csv).last().cloned().unwrap_or_default();
    assert_eq!(last.first().map(String::as_str), Some("0.34"), "{csv}");
    // a warning: printed once, the run goes on
    let o = run(hydro().args(["simulate", &file, "--model", "WarningAssert", "--vars", "x"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        o.stderr.matches("warning: at t = 0.2").count(),
        1,
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("x passed 0.25"), "{}", o.stderr);
    // a parameter outside its range: before the run, no results
    let file = format!("{IDIOMS}/ranges.hyd");
    let o = run(hydro().args(["simulate", &file, "--model", "Ranges", "--set", "V=-1"]));
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("`V` = -1 is below its minimum 0"),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr.contains("no results were computed"),
        "{}",
        o.stderr
    );
}

#[test]
fn set_translates_again_for_a_structural_parameter_and_reads_literals() {
    let file = format!("{IDIOMS}/conditional.hyd");
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Conditional",
        "--t-end",
        "0.2",
        "--dt",
        "0.2",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.lines().next().unwrap_or("").contains("leak.q"),
        "{}",
        o.stdout
    );
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Conditional",
        "--t-end",
        "0.2",
        "--dt",
        "0.2",
        "--set",
        "useLeak=false",
        "--vars",
        "volume.p",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let p: f64 = rows(&o.stdout)[2][1].parse().expect("a number");
    // q/G*(1 - exp(-G*B/V*t)) at t = 0.2 without the leak
    let exact = 1e-4 / 1e-11 * (1.0 - (-2.0f64).exp());
    assert!((p - exact).abs() < 1e-4 * exact, "{p} against {exact}");
    // an enumeration literal; a value the type does not have
    let file = format!("{IDIOMS}/enumeration.hyd");
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Modes.Circuit",
        "--set",
        "mode=lower",
        "--vars",
        "chosen.y",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        rows(&o.stdout).last().map(|r| r[1].clone()),
        Some("-0.5".to_string())
    );
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Modes.Circuit",
        "--set",
        "mode=sideways",
    ]));
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("is not one of lift, hold, lower"),
        "{}",
        o.stderr
    );
    // a structural parameter cannot be swept
    let file = format!("{IDIOMS}/conditional.hyd");
    let o = run(hydro().args([
        "sweep",
        &file,
        "--model",
        "Conditional",
        "--vary",
        "useLeak=0:1:2",
        "--metric",
        "final(volume.p)",
    ]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("is structural"), "{}", o.stderr);
}

#[test]
fn check_reports_unsupported_constructs_per_model_and_accepts_required_parameters() {
    let d = scratch("unsupported");
    let file = d.join("two.hyd");
    std::fs::write(
        &file,
        "model Fine\n  parameter Real k \"no default: given where it is used\";\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -k * x;\nend Fine;\n\nmodel Delayed\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -delay(x, 0.1);\nend Delayed;\n\nmodel Uses\n  Fine f(k = 2);\nend Uses;\n",
    )
    .expect("written");
    let o = run(hydro().args(["check"]).arg(&file));
    assert_eq!(o.code, 1, "{}", o.stderr);
    // the one model that uses `delay` is reported, as not supported, not as
    // a syntax error; the component without a default for k is fine
    assert!(
        o.stderr
            .contains("the built-in function `delay` is not supported yet"),
        "{}",
        o.stderr
    );
    assert!(
        !o.stderr.contains("syntax") && !o.stderr.contains("expected"),
        "{}",
        o.stderr
    );
    assert!(!o.stderr.contains("has no value"), "{}", o.stderr);
    assert!(
        o.stderr.contains("two.hyd: 1 error(s)"),
        "one error: {}",
        o.stderr
    );
    // the other models simulate
    let o = run(hydro()
        .args(["simulate"])
        .arg(&file)
        .args(["--model", "Uses", "--t-end", "0.1"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
}

#[test]
fn array_elements_are_named_as_modelica_names_them_everywhere() {
    let file = format!("{IDIOMS}/arrays.hyd");
    let base = [
        "simulate",
        file.as_str(),
        "--model",
        "ArrayFunctions",
        "--t-end",
        "1",
        "--dt",
        "0.5",
    ];
    // a matrix element's name has a comma: quoted in the header (RFC 4180),
    // and --vars splits only outside brackets
    let o = run(hydro()
        .args(base)
        .args(["--vars", "M[1,2],M[2,1],p", "--set", "c[2]=5"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let header = o.stdout.lines().next().unwrap_or("");
    assert_eq!(header, r#"time,"M[1,2]","M[2,1]",p"#);
    // `--out -` is standard output too
    let o2 = run(hydro().args(base).args([
        "--vars",
        "M[1,2],M[2,1],p",
        "--set",
        "c[2]=5",
        "--out",
        "-",
    ]));
    assert_eq!((o2.code, &o2.stdout), (0, &o.stdout), "{}", o2.stderr);
    // an element of a parameter vector set: p = 1 + 5 t + 0.5 t^2 + 3 t^3
    let last = o.stdout.lines().last().unwrap_or("");
    assert_eq!(last, "1,1,2,9.5");
    // an element that is not there
    let o = run(hydro().args(base).args(["--set", "c[7]=5"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("c[7]"), "{}", o.stderr);
    // sweeps vary an element and take metrics of elements
    let o = run(hydro().args([
        "sweep",
        &file,
        "--model",
        "ArrayFunctions",
        "--t-end",
        "1",
        "--dt",
        "0.5",
        "--vary",
        "c[1]=0:2:3",
        "--metric",
        "final(M[1,2])",
        "--metric",
        "max(s[4])",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let table = o.stdout.lines().collect::<Vec<_>>();
    assert_eq!(
        table[0],
        r#"run,c[1],"final(M[1,2])",max(s[4]),status,message"#
    );
    // final(M[1,2]) = c[1]; max(s[4]) = sum(c) at t = 1 = c[1] + 1.5
    for (k, row) in table[1..].iter().enumerate() {
        let cells: Vec<f64> = row
            .split(',')
            .skip(1)
            .take(3)
            .map(|x| x.parse().expect("a number"))
            .collect();
        assert_eq!(cells, vec![k as f64, k as f64, k as f64 + 1.5], "{row}");
    }
    // an array size is structural: --set translates the model anew
    let o = run(hydro().args([
        "simulate", &file, "--model", "HeatRod", "--set", "n=4", "--t-end", "1", "--dt", "1",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        o.stdout.lines().next().unwrap_or(""),
        "time,T[1],T[2],T[3],T[4],E,T_max"
    );
}

// A sum of 20,000 terms is an expression tree 20,000 deep, and a chain of
// 20,000 equations a matching path as long: both once ended in a stack
// overflow (a crash, exit by signal) or took minutes; they give their
// results.
#[test]
fn large_generated_models_give_a_result_not_a_crash() {
    let dir = scratch("large");
    let n = 20_000;
    let terms: Vec<String> = (0..n).map(|i| format!("{}*time", i % 7 + 1)).collect();
    let sum = dir.join("sum.hyd");
    std::fs::write(
        &sum,
        format!(
            "model Sum\n  Real x(start = 0, fixed = true);\nequation\n  der(x) = {};\nend Sum;\n",
            terms.join(" + ")
        ),
    )
    .expect("scratch file");
    let o = run(hydro()
        .args(["simulate"])
        .arg(&sum)
        .args(["--model", "Sum", "--t-end", "1", "--dt", "1"]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    // der(x) = c*time with c = sum of (i mod 7) + 1: x(1) = c/2
    let c: f64 = (0..n).map(|i| (i % 7 + 1) as f64).sum();
    let x: f64 = rows(&o.stdout)[2][1].parse().expect("a number");
    assert!((x - c / 2.0).abs() < 1e-6 * c, "{x} against {}", c / 2.0);
    let chain = dir.join("chain.hyd");
    std::fs::write(
        &chain,
        format!(
            "model Chain\n  Real x[{n}];\nequation\n  x[1] = time;\n  for i in 2:{n} loop\n    x[i] = x[i - 1] + 1;\n  end for;\nend Chain;\n"
        ),
    )
    .expect("scratch file");
    let o = run(hydro().args(["simulate"]).arg(&chain).args([
        "--model",
        "Chain",
        "--t-end",
        "1",
        "--dt",
        "1",
        "--vars",
        &format!("x[{n}]"),
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout.lines().last(), Some(format!("1,{}", n).as_str()));
}

// A user library directory with its own package `Hydro` replaces the
// built-in library (the installed binary carries it embedded; a patched
// copy must still be usable).
#[test]
fn a_user_hydro_package_replaces_the_built_in_one() {
    let dir = scratch("own-hydro");
    let lib = dir.join("mylibs").join("Hydro");
    std::fs::create_dir_all(&lib).expect("scratch directory");
    std::fs::write(
        lib.join("package.hyd"),
        "package Hydro\n  package Blocks\n    block Constant\n      parameter Real k = 0;\n      \
         output Real y;\n    equation\n      y = 10 * k;\n    end Constant;\n  end Blocks;\nend Hydro;\n",
    )
    .expect("a package file");
    let model = dir.join("m.hyd");
    std::fs::write(
        &model,
        "model M\n  Hydro.Blocks.Constant c(k = 2);\nend M;\n",
    )
    .expect("a model");
    let args = |with: bool| {
        let mut v = vec!["simulate".to_string(), model.display().to_string()];
        v.extend(["--model", "M", "--t-end", "1", "--dt", "1", "--vars", "c.y"].map(String::from));
        if with {
            v.extend(["-L".to_string(), dir.join("mylibs").display().to_string()]);
        }
        v
    };
    let o = run(hydro().args(args(false)));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout.lines().last(), Some("1,2"));
    let o = run(hydro().args(args(true)));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout.lines().last(), Some("1,20"));
}

#[test]
fn hybrid_models_run_from_the_command_line_and_terminate_successfully() {
    let file = format!("{IDIOMS}/hybrid.hyd");
    // terminate: exit 0, the message, the rows up to the instant
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Hybrid.Stop",
        "--t-end",
        "2",
        "--dt",
        "0.1",
        "--out",
        "-",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr.contains("terminated at t = 0.75") && o.stderr.contains("x reached 0.75"),
        "{}",
        o.stderr
    );
    let last = o.stdout.lines().last().unwrap_or_default();
    assert!(last.starts_with("0.75"), "{last}");
    // Booleans as 0 and 1, Integers as integers; --stats counts the
    // discrete events
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Hybrid.Thermostat",
        "--vars",
        "cooling,switches",
        "--stats",
        "--out",
        "-",
    ]));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let mut values = std::collections::BTreeSet::new();
    for line in o.stdout.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        values.insert(f[1].to_string());
        assert!(!f[2].contains('.'), "an Integer: {line}");
    }
    assert_eq!(
        values,
        ["0", "1"].iter().map(|s| s.to_string()).collect(),
        "{values:?}"
    );
    assert!(
        o.stderr.contains("changing the discrete state"),
        "{}",
        o.stderr
    );
    // a model that never settles fails with exit 2, naming the variable
    let o = run(hydro().args([
        "simulate",
        &file,
        "--model",
        "Hybrid.Restless",
        "--out",
        "-",
    ]));
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("`a` kept changing"), "{}", o.stderr);
}
