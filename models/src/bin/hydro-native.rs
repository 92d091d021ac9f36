//! `hydro-native`: simulate a model of the `models` crate natively (compiled
//! by `hydro_model!`) and write the same CSV as `hydro simulate`, with the
//! same flags where they apply, so that native and interpreted runs can be
//! compared from the shell.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use hydro::cli::{
    apply_sets, model_output_names, out_file, select_columns, simulate_with_progress,
    simulation_options, stats_text, write_csv, RunArgs,
};
use hydro::dsl::flat::Experiment;
use hydro::Model;

#[derive(Parser)]
#[command(
    name = "hydro-native",
    version,
    about = "Simulate a model of the models crate natively and write the CSV of `hydro simulate`",
    after_help = "Models: LiftingSystem, Fig16, Fig17, Platform4\n\n`hydro-native sweep --model M …` runs a sweep natively, with the options and the table of `hydro sweep` (see `hydro-native sweep --help`).\n\nExample:\n  hydro-native --model Fig16 --out fig16-native.csv --stats\n  hydro simulate models/lifting_system.hyd --model Fig16 --out fig16.csv   # the same, interpreted"
)]
struct Args {
    /// The model: LiftingSystem, Fig16, Fig17 or Platform4.
    #[arg(long)]
    model: String,
    #[command(flatten)]
    run: RunArgs,
    /// Only these variables in the CSV, comma-separated; commas inside brackets (`A[1,2]`) belong to the name.
    #[arg(long)]
    vars: Vec<String>,
    /// Write the CSV here instead of standard output (`-`: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print solver statistics to standard error.
    #[arg(long)]
    stats: bool,
}

fn say(msg: &str) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

fn run<M: Model>(mut model: M, experiment: Experiment, a: &Args) -> ExitCode {
    if let Err(msg) = apply_sets(&mut model, &a.model, &a.run.set, &[]) {
        say(&format!("error: {msg}"));
        return ExitCode::from(1);
    }
    let opts = match simulation_options(&a.run, &experiment) {
        Ok(o) => o,
        Err(msg) => {
            say(&format!("error: {msg}"));
            return ExitCode::from(1);
        }
    };
    let cols = match select_columns(&model_output_names(&model), &a.vars) {
        Ok(c) => c,
        Err(msg) => {
            say(&format!("error: {msg}"));
            return ExitCode::from(1);
        }
    };
    let started = std::time::Instant::now();
    let (traj, failure) = simulate_with_progress(&model, &opts);
    let wall = started.elapsed();
    if let Err(msg) = write_csv(&traj, &cols, out_file(&a.out)) {
        say(&format!("error: {msg}"));
        return ExitCode::from(1);
    }
    if a.stats {
        say(&stats_text(&traj.stats, wall));
    }
    if let Some(e) = failure {
        say(&format!(
            "error: the simulation failed: {e}\n  the results up to t = {} were written",
            traj.t_reached
        ));
        return ExitCode::from(2);
    }
    ExitCode::SUCCESS
}

/// `hydro-native sweep`: the sweep of `hydro sweep`, on a native model.
#[derive(Parser)]
#[command(
    name = "hydro-native sweep",
    version,
    about = "Run a parameter study or a Monte Carlo study of a native model: the options and the table of `hydro sweep`",
    after_help = "Models: LiftingSystem, Fig16, Fig17, Platform4\n\nExample:\n  hydro-native sweep --model Fig16 --sample 'F_A=uniform(40e3,80e3)' --samples 1000 \\\n    --metric 'max(abs(cylA.x - cylB.x))' --shard 0/4 --out part-0.csv\n\nParts of native and of interpreted sweeps do not merge: their last digits differ."
)]
struct SweepCli {
    /// The model: LiftingSystem, Fig16, Fig17 or Platform4.
    #[arg(long)]
    model: String,
    #[command(flatten)]
    sweep: hydro::sweep::SweepOpts,
}

/// The sources a native model was compiled from, for the fingerprint of its
/// sweeps: the built-in library and the system model's file.
fn native_identity(model: &str) -> Vec<(&'static str, Vec<u8>)> {
    let file = if model == "Platform4" {
        include_str!("../../platform4.hyd")
    } else {
        include_str!("../../lifting_system.hyd")
    };
    let mut id = vec![("engine", b"native".to_vec())];
    for (_, text) in hydro::dsl::library::builtin::BUILTIN {
        id.push(("source", text.as_bytes().to_vec()));
    }
    id.push(("source", file.as_bytes().to_vec()));
    id
}

fn sweep<M: Model + Clone + Sync>(mut model: M, experiment: Experiment, a: &SweepCli) -> ExitCode {
    if let Err(msg) = apply_sets(&mut model, &a.model, &a.sweep.run.set, &[]) {
        say(&format!("error: {msg}"));
        return ExitCode::from(1);
    }
    let make = || model.clone();
    let subject = hydro::sweep::Subject {
        model: &model,
        make: &make,
        name: &a.model,
        identity: native_identity(&a.model),
        experiment: &experiment,
        dirs: Vec::new(),
    };
    match hydro::sweep::run_study(&subject, &a.sweep) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            say(&format!("error: {msg}"));
            ExitCode::from(1)
        }
    }
}

/// Call `$run(model, experiment, $args)` with the native model named `$name`.
macro_rules! with_native_model {
    ($name:expr, $run:ident, $args:expr) => {
        match $name {
            "LiftingSystem" => $run(
                models::LiftingSystem::default(),
                models::LiftingSystem::EXPERIMENT,
                $args,
            ),
            "Fig16" => $run(models::Fig16::default(), models::Fig16::EXPERIMENT, $args),
            "Fig17" => $run(models::Fig17::default(), models::Fig17::EXPERIMENT, $args),
            "Platform4" => $run(
                models::Platform4::default(),
                models::Platform4::EXPERIMENT,
                $args,
            ),
            other => {
                say(&format!(
                    "error: no native model `{other}`; the native models are {}",
                    models::NATIVE_MODELS.join(", ")
                ));
                ExitCode::from(1)
            }
        }
    };
}

fn main() -> ExitCode {
    if std::env::args_os().nth(1).is_some_and(|a| a == "sweep") {
        let a = SweepCli::parse_from(std::env::args_os().skip(1));
        return with_native_model!(a.model.as_str(), sweep, &a);
    }
    let a = Args::parse();
    with_native_model!(a.model.as_str(), run, &a)
}
