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
    after_help = "Models: LiftingSystem, Fig16, Fig17, Platform4\n\nExample:\n  hydro-native --model Fig16 --out fig16-native.csv --stats\n  hydro simulate models/lifting_system.hyd --model Fig16 --out fig16.csv   # the same, interpreted"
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

fn main() -> ExitCode {
    let a = Args::parse();
    match a.model.as_str() {
        "LiftingSystem" => run(
            models::LiftingSystem::default(),
            models::LiftingSystem::EXPERIMENT,
            &a,
        ),
        "Fig16" => run(models::Fig16::default(), models::Fig16::EXPERIMENT, &a),
        "Fig17" => run(models::Fig17::default(), models::Fig17::EXPERIMENT, &a),
        "Platform4" => run(
            models::Platform4::default(),
            models::Platform4::EXPERIMENT,
            &a,
        ),
        other => {
            say(&format!(
                "error: no native model `{other}`; the native models are {}",
                models::NATIVE_MODELS.join(", ")
            ));
            ExitCode::from(1)
        }
    }
}
