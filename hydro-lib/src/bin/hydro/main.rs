//! The `hydro` command line.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

// Messages never panic when standard error or output is closed or full
// (`hydro check f.hyd 2>/dev/full`, `hydro flatten … | head`).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}
macro_rules! say_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stderr(), $($t)*);
    }};
}
macro_rules! out_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}
use hydro::plot;

use hydro::cli::{
    apply_sets, model_output_names, out_file, select_columns, simulate_with_progress,
    simulation_options, structural_sets, write_csv, write_text, RunArgs,
};

use hydro::dsl::{check, diagnostic, flatten, syntax, SourceMap};

#[derive(Parser)]
#[command(
    name = "hydro",
    version,
    about = "Simulate hydraulic drive systems written in the .hyd modelling language",
    after_help = "Examples (a typical session):\n  \
        hydro check models/lifting_system.hyd --model Fig16\n  \
        hydro simulate models/lifting_system.hyd --model Fig16 --out fig16.csv --plot fig16.svg --stats\n  \
        hydro plot fig16.csv --vars cylA.x,cylB.x,divider.psA -o fig16.png\n  \
        hydro sweep models/lifting_system.hyd --model Fig16 --vary F_A=40e3:80e3:5 \\\n      \
        --metric 'max(abs(cylA.x - cylB.x))' --out sweep.csv\n\n\
        Run `hydro help COMMAND` for the options of each command."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// A directory of user libraries (.hyd packages), searched after the
    /// built-in library and before the directories of HYDRO_PATH (a list
    /// separated as PATH is, like MODELICAPATH); may be repeated.
    #[arg(long = "library", short = 'L', global = true, value_name = "DIR")]
    library: Vec<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check a .hyd file; print its diagnostics.
    ///
    /// With --model, also compile that model and print a summary: states,
    /// algebraic unknowns, equations, zero-crossing functions, and the
    /// parameters with their values and units. Exits with status 0 when the
    /// file (and the model) is clean and 1 when it has errors.
    #[command(
        after_help = "Examples:\n  hydro check models/lifting_system.hyd\n  hydro check models/lifting_system.hyd --model Fig16"
    )]
    Check {
        /// The .hyd file to check.
        file: PathBuf,
        /// Also compile this model (its full name) and summarise it.
        #[arg(long)]
        model: Option<String>,
        /// Colour the diagnostics: auto (on a terminal), always or never.
        #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
        color: String,
    },
    /// Simulate a model and write its variables as CSV.
    ///
    /// Defaults come from the model's experiment annotation (StartTime,
    /// StopTime, Interval, Tolerance), else 0, 1, (stop-start)/500 and 1e-6.
    #[command(
        after_help = "The CSV has the header `time,<full variable names>` and one row per output\n\
        instant. A long run shows the simulated time reached on a terminal. A\n\
        solver failure still writes the results up to it (exit status 2).\n\n\
        Examples:\n  hydro simulate models/lifting_system.hyd --model Fig16 --out fig16.csv --plot fig16.svg --stats\n  hydro simulate models/lifting_system.hyd --model Fig16 --set F_A=60e3 --vars cylA.x,cylB.x"
    )]
    Simulate(SimulateArgs),
    /// Plot columns of a CSV written by `hydro simulate`.
    ///
    /// Panels are grouped by quantity. A CSV carries no units, so the quantity
    /// is inferred from the last segment of each variable's name, in SI units:
    /// `p`, `ps*`, `p_*` pressure (plotted in MPa); `x`, `xs`, `s`
    /// displacement (mm); `v`, `vs` velocity (m/s); `q`, `Q*` flow (l/min);
    /// `F*`, `f` force (kN); anything else as is.
    #[command(
        after_help = "Example:\n  hydro plot fig16.csv --vars cylA.x,cylB.x,divider.psA,divider.psB -o fig16.png"
    )]
    Plot {
        /// The CSV file (header `time,<names>`).
        file: PathBuf,
        /// The variables to plot, comma-separated (default: all); commas inside brackets (`A[1,2]`) belong to the name.
        #[arg(long)]
        vars: Vec<String>,
        /// The plot file: FILE.svg or FILE.png.
        #[arg(short = 'o', long = "out", value_name = "FILE.svg|FILE.png")]
        out: PathBuf,
    },
    /// Run a parameter study or a Monte Carlo study of a model.
    ///
    /// Either a full grid over every --vary, or --samples random draws of every
    /// --sample (the two do not mix; each run's draws depend on --seed and the
    /// run number only). One row per run in the table: the run number, the varied
    /// values, each metric, and `ok` or `failed` with the solver's message. A
    /// metric is max, min, final, mean or rms of an expression of the
    /// variables (names with dots are component references; `time`, + - * / ^,
    /// comparisons, if-then-else, abs, sqrt, exp, log, log10, sin, cos, tan,
    /// sign, min, max, atan2). Runs use all cores (RAYON_NUM_THREADS to
    /// change that); the table is the same for a given seed whatever the
    /// thread count. On a cluster, `--shard K/N` (or `--shard auto` in a Slurm
    /// job array or a Kubernetes Indexed Job) runs one shard of the runs into
    /// a part file that resumes when rerun; `hydro merge` joins the parts into
    /// this same table (docs/cluster.md).
    #[command(
        after_help = "Examples:\n  hydro sweep models/lifting_system.hyd --model Fig16 --vary F_A=40e3:80e3:5 \\\n    --metric 'max(abs(cylA.x - cylB.x))' --metric 'final(cylA.x)' --out sweep.csv --plot sweep.svg\n  hydro sweep models/lifting_system.hyd --model Fig16 --sample 'F_A=uniform(40e3,80e3)' \\\n    --sample 'F_B=uniform(40e3,80e3)' --samples 50 --seed 7 --metric 'max(abs(cylA.x - cylB.x))'\n  hydro sweep models/lifting_system.hyd --model Fig16 --sample 'F_A=uniform(40e3,80e3)' --samples 1000 \\\n    --metric 'max(abs(cylA.x - cylB.x))' --shard auto --out parts/part-$SLURM_ARRAY_TASK_ID.csv"
    )]
    Sweep(SweepArgs),
    /// Join the parts of a sharded sweep into the table of the whole sweep.
    ///
    /// The parts are the `--out` files of `hydro sweep … --shard K/N`, one per
    /// shard, in any order. The table is the one a one-machine sweep writes,
    /// byte for byte. Parts of different sweeps (another model, options,
    /// design or metrics), a missing or repeated shard, and an unfinished
    /// shard are refused, with the shard named.
    #[command(
        after_help = "Example:\n  for k in 0 1 2 3; do hydro sweep models/lifting_system.hyd --model Fig16 \\\n    --sample 'F_A=uniform(40e3,80e3)' --samples 100 --metric 'max(abs(cylA.x - cylB.x))' \\\n    --shard $k/4 --out part-$k.csv; done\n  hydro merge part-*.csv --out sweep.csv"
    )]
    Merge {
        /// The part files, one per shard.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Write the table here instead of standard output (`-`: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print the flat model: every variable with its full name, every equation
    /// with its origin.
    #[command(after_help = "Example:\n  hydro flatten models/lifting_system.hyd --model Fig16")]
    Flatten {
        /// The .hyd file that holds the model (the built-in library is always loaded).
        file: PathBuf,
        /// The model to flatten (its full name).
        #[arg(long)]
        model: String,
        /// Colour the diagnostics: auto (on a terminal), always or never.
        #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
        color: String,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// The .hyd file that holds the model (the built-in library is always loaded).
    file: PathBuf,
    /// The model to simulate (its full name).
    #[arg(long)]
    model: String,
    #[command(flatten)]
    run: RunArgs,
    /// Only these variables in the CSV (and the plot), comma-separated; commas inside brackets (`A[1,2]`) belong to the name.
    #[arg(long)]
    vars: Vec<String>,
    /// Write the CSV here instead of standard output (`-`: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also plot into FILE.svg or FILE.png, panels by unit: the --vars, or all states without --vars.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    plot: Option<PathBuf>,
    /// Print solver statistics to standard error.
    #[arg(long)]
    stats: bool,
    /// Colour the diagnostics: auto (on a terminal), always or never.
    #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
    color: String,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// The .hyd file that holds the model (the built-in library is always loaded).
    file: PathBuf,
    /// The model to run (its full name).
    #[arg(long)]
    model: String,
    #[command(flatten)]
    sweep: hydro::sweep::SweepOpts,
    /// Colour the diagnostics: auto (on a terminal), always or never.
    #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
    color: String,
}

/// The stack of the thread that compiles and runs: the compiler's phases
/// recurse over expression trees (a sum of 10,000 terms is 10,000 deep),
/// so the default 8 MiB ends in a crash on large generated models. Only
/// the pages used are committed.
const STACK_SIZE: usize = 1 << 30;

fn main() -> ExitCode {
    let run = || run_cli(Cli::parse());
    let worker = std::thread::Builder::new()
        .name("hydro".into())
        .stack_size(STACK_SIZE)
        .spawn(run);
    match worker {
        Ok(handle) => handle.join().unwrap_or(ExitCode::from(101)),
        // (no room for a large stack: run on this one)
        Err(_) => run(),
    }
}

fn run_cli(cli: Cli) -> ExitCode {
    let dirs = &cli.library;
    match cli.command {
        Command::Check { file, model, color } => {
            run_check(&file, model.as_deref(), dirs, use_color(&color))
        }
        Command::Flatten { file, model, color } => {
            run_flatten(&file, &model, dirs, use_color(&color))
        }
        Command::Simulate(args) => run_simulate(&args, dirs),
        Command::Plot { file, vars, out } => run_plot(&file, &vars, &out),
        Command::Sweep(args) => run_sweep(&args, dirs),
        Command::Merge { parts, out } => run_merge(&parts, &out),
    }
}

fn use_color(choice: &str) -> bool {
    match choice {
        "always" => true,
        "never" => false,
        _ => std::io::stderr().is_terminal(),
    }
}

fn run_flatten(file: &std::path::Path, model: &str, dirs: &[PathBuf], color: bool) -> ExitCode {
    let lib = hydro::interpreted::library_on(file, dirs);
    if !lib.diagnostics.is_empty() {
        say_raw!(
            "{}",
            diagnostic::render_all(&lib.diagnostics, &lib.sources, color)
        );
        return ExitCode::from(1);
    }
    match flatten::flatten(&lib, model) {
        Ok(flat) => {
            out_raw!("{}", flat.to_text(Some(&lib.sources)));
            ExitCode::SUCCESS
        }
        Err(d) => {
            say_raw!("{}", diagnostic::render_all(&d, &lib.sources, color));
            ExitCode::from(1)
        }
    }
}

fn run_check(path: &PathBuf, model: Option<&str>, dirs: &[PathBuf], color: bool) -> ExitCode {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            say!("error: cannot read {}: {e}", path.display());
            return ExitCode::from(1);
        }
    };
    let mut sources = SourceMap::new();
    let id = sources.add(path.display().to_string(), text);
    let diags = match syntax::parse(&sources, id) {
        Ok(ast) => check::check_file(&ast),
        Err(d) => d,
    };
    if !diags.is_empty() {
        say_raw!("{}", diagnostic::render_all(&diags, &sources, color));
    }
    let errors = diags.iter().filter(|d| d.is_error()).count();
    let warnings = diags.len() - errors;
    if errors > 0 {
        say!(
            "{}: {errors} error{}{}",
            path.display(),
            if errors == 1 { "" } else { "s" },
            if warnings > 0 {
                format!(
                    ", {warnings} warning{}",
                    if warnings == 1 { "" } else { "s" }
                )
            } else {
                String::new()
            }
        );
        return ExitCode::from(1);
    }
    match model {
        Some(m) => {
            say!("{}: ok", path.display());
            check_model(path, m, dirs, color)
        }
        None => check_classes(path, dirs, color),
    }
}

/// Flatten every model and block of the file as a component (inputs may
/// stay open) and report what the compiler finds.
fn check_classes(path: &std::path::Path, dirs: &[PathBuf], color: bool) -> ExitCode {
    let lib = hydro::interpreted::library_on(path, dirs);
    if !lib.diagnostics.is_empty() {
        say_raw!(
            "{}",
            diagnostic::render_all(&lib.diagnostics, &lib.sources, color)
        );
        return ExitCode::from(1);
    }
    let shown = path.display().to_string();
    let mut diags = Vec::new();
    let mut checked = 0;
    for (id, c) in lib.classes() {
        let in_file = lib.sources.get(c.def.span.file).is_some_and(|f| {
            f.name == shown
                || std::path::Path::new(&f.name).ends_with(path)
                || path.ends_with(&f.name)
        });
        let top = c
            .parent
            .is_none_or(|p| lib.class(p).def.span.file != c.def.span.file);
        let runnable = matches!(
            c.kind(),
            hydro::dsl::ast::ClassKind::Model | hydro::dsl::ast::ClassKind::Block
        ) && !c.def.partial;
        let _ = id;
        if in_file && top && runnable {
            checked += 1;
            diags.extend(hydro::dsl::flatten::check_component(&lib, &c.full_name));
        }
    }
    // a problem of a class several models use is reported once
    let mut seen = std::collections::HashSet::new();
    diags.retain(|d| seen.insert((d.message.clone(), d.primary.span)));
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if !diags.is_empty() {
        say_raw!("{}", diagnostic::render_all(&diags, &lib.sources, color));
    }
    if errors > 0 {
        say!("{}: {errors} error(s)", path.display());
        return ExitCode::from(1);
    }
    let warned = diags.len();
    if warned > 0 {
        say!(
            "{}: ok ({checked} model(s) checked, {warned} warning(s))",
            path.display()
        );
        return ExitCode::SUCCESS;
    }
    say!("{}: ok ({checked} model(s) checked)", path.display());
    ExitCode::SUCCESS
}

/// Compile `name` and print its summary to standard output.
fn check_model(path: &std::path::Path, name: &str, dirs: &[PathBuf], color: bool) -> ExitCode {
    use hydro::interpreted::InterpretedModel;
    use hydro::Model;
    let (model, flat, _lib) = match InterpretedModel::from_file_on(path, name, dirs) {
        Ok(x) => x,
        Err(e) => {
            say_raw!(
                "{}",
                diagnostic::render_all(&e.diagnostics, &e.library.sources, color)
            );
            say!("error: the model `{name}` does not compile");
            return ExitCode::from(1);
        }
    };
    let mut t = String::new();
    let list = |names: Vec<&str>| {
        if names.is_empty() {
            String::new()
        } else {
            format!(": {}", names.join(", "))
        }
    };
    t.push_str(&format!("model {name}\n"));
    t.push_str(&format!(
        "  states: {}{}\n",
        model.n_states(),
        list((0..model.n_states()).map(|i| model.state_name(i)).collect())
    ));
    t.push_str(&format!(
        "  algebraic unknowns: {}{}\n",
        model.n_algebraic(),
        list(
            (0..model.n_algebraic())
                .map(|i| model.algebraic_name(i))
                .collect()
        )
    ));
    if let Some(r) = &flat.index_reduction {
        t.push_str(&format!(
            "  index reduction: {} equation(s) differentiated (Pantelides), states chosen by dummy derivatives\n",
            r.differentiated.len()
        ));
        for line in &r.equations {
            t.push_str(&format!("    {line}\n"));
        }
        t.push_str(&format!("    states: {}\n", r.states.join(", ")));
        t.push_str(&format!(
            "    dummy derivatives: {}\n",
            r.dummies.join(", ")
        ));
        if !r.start_equations.is_empty() {
            t.push_str(&format!(
                "    fixed start values kept as initial equations (for states without one): {}\n",
                r.start_equations.join(", ")
            ));
        }
        if !r.dropped_starts.is_empty() {
            t.push_str(&format!(
                "    fixed start values the constraints determine (checked at initialization): {}\n",
                r.dropped_starts.join(", ")
            ));
        }
    }
    let init = model.initial_unknowns();
    if !init.is_empty() {
        t.push_str(&format!(
            "  determined by initial equations (start values are guesses): {}{}\n",
            init.len(),
            list(init.iter().map(|&i| model.state_name(i)).collect())
        ));
    }
    t.push_str(&format!(
        "  equations: {} in the flat model, {} in the solved system\n",
        flat.equations.len(),
        model.n_states() + model.n_algebraic()
    ));
    t.push_str(&format!(
        "  zero-crossing functions: {}\n",
        model.n_zero_crossings()
    ));
    for i in 0..model.n_zero_crossings() {
        let kind = if model.is_time_relation(i) {
            " (time event)"
        } else {
            ""
        };
        t.push_str(&format!("    {}{kind}\n", model.relation_name(i)));
    }
    t.push_str(&format!("  parameters: {}\n", model.n_parameters()));
    let width = (0..model.n_parameters())
        .map(|i| model.parameter_name(i).len())
        .max()
        .unwrap_or(0);
    for i in 0..model.n_parameters() {
        let unit = model
            .parameter_unit(i)
            .filter(|u| !u.is_empty() && *u != "1")
            .map(|u| format!(" {u}"))
            .unwrap_or_default();
        let fin = if model.parameter_is_final(i) {
            "  (final)"
        } else {
            ""
        };
        t.push_str(&format!(
            "    {:width$} = {}{unit}{fin}\n",
            model.parameter_name(i),
            model.parameter(i)
        ));
    }
    out_raw!("{t}");
    ExitCode::SUCCESS
}

/// Compile `model` of `file`, translating it again with the `--set`s of
/// its structural parameters, and apply the other `--set`s. Returns the
/// model, its flat form and the overrides applied; an error is reported.
#[allow(clippy::type_complexity)]
fn compile_with_sets(
    file: &std::path::Path,
    model_name: &str,
    dirs: &[PathBuf],
    sets: &[String],
    color: bool,
) -> Result<
    (
        hydro::interpreted::InterpretedModel,
        hydro::dsl::flat::FlatModel,
        Vec<(usize, f64)>,
        SourceMap,
    ),
    ExitCode,
> {
    use hydro::interpreted::InterpretedModel;
    let compile = |options: &flatten::Options| {
        InterpretedModel::from_file_with(file, model_name, dirs, options).map_err(|e| {
            say_raw!(
                "{}",
                diagnostic::render_all(&e.diagnostics, &e.library.sources, color)
            );
            ExitCode::from(1)
        })
    };
    let (mut model, mut flat, lib) = compile(&flatten::Options::default())?;
    if !flat.warnings.is_empty() {
        say_raw!(
            "{}",
            diagnostic::render_all(&flat.warnings, &lib.sources, color)
        );
    }
    let structural = structural_sets(&model, model_name, sets).map_err(|msg| {
        say!("error: {msg}");
        ExitCode::from(1)
    })?;
    if !structural.is_empty() {
        let options = flatten::Options {
            overrides: structural.clone(),
            ..flatten::Options::default()
        };
        (model, flat, _) = compile(&options)?;
    }
    let applied = apply_sets(&mut model, model_name, sets, &structural).map_err(|msg| {
        say!("error: {msg}");
        ExitCode::from(1)
    })?;
    Ok((model, flat, applied, lib.sources))
}

fn run_simulate(a: &SimulateArgs, dirs: &[PathBuf]) -> ExitCode {
    let color = use_color(&a.color);
    let (model, flat, _, _) = match compile_with_sets(&a.file, &a.model, dirs, &a.run.set, color) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let opts = match simulation_options(&a.run, &flat.experiment) {
        Ok(o) => o,
        Err(msg) => {
            say!("error: {msg}");
            return ExitCode::from(1);
        }
    };
    let cols = match select_columns(&model_output_names(&model), &a.vars) {
        Ok(c) => c,
        Err(msg) => {
            say!("error: {msg}");
            return ExitCode::from(1);
        }
    };
    if let Some(p) = &a.plot {
        if let Err(msg) = plot::check_path(p) {
            say!("error: {msg}");
            return ExitCode::from(1);
        }
    }
    let started = std::time::Instant::now();
    let (traj, failure) = simulate_with_progress(&model, &opts);
    let wall = started.elapsed();
    if let Err(msg) = write_csv(&traj, &cols, out_file(&a.out)) {
        say!("error: {msg}");
        return ExitCode::from(1);
    }
    if let Some(p) = &a.plot {
        let units: std::collections::HashMap<&str, &str> = flat
            .vars
            .iter()
            .filter_map(|v| v.unit.as_deref().map(|u| (v.name.as_str(), u)))
            .collect();
        // without --vars, the states (all outputs would crowd the plot)
        let plotted: Vec<usize> = if a.vars.is_empty() {
            use hydro::Model;
            (0..model.n_states())
                .filter_map(|i| traj.index_of(model.state_name(i)))
                .collect()
        } else {
            cols.clone()
        };
        let columns: Vec<(String, Option<String>, Vec<f64>)> = plotted
            .iter()
            .map(|&c| {
                let name = traj.names[c].clone();
                let unit = units.get(name.as_str()).map(|u| u.to_string());
                let values = (0..traj.len()).map(|k| traj.row(k)[c]).collect();
                (name, unit, values)
            })
            .collect();
        let panels = plot::panels_by_unit(&traj.t, &columns);
        if let Err(msg) = plot::draw(p, "time [s]", &panels, true) {
            say!("error: {msg}");
            return ExitCode::from(1);
        }
    }
    if a.stats {
        say!("{}", hydro::cli::stats_text(&traj.stats, wall));
    }
    if let Some((t, message)) = &traj.terminated {
        say!("terminated at t = {t}: {message}");
    }
    if let Some(e) = failure {
        let written = match out_file(&a.out) {
            Some(p) => format!("written to {}", p.display()),
            None => "written".to_string(),
        };
        if traj.is_empty() {
            say!("error: the simulation failed: {e}\n  no results were computed");
        } else {
            say!(
                "error: the simulation failed: {e}\n  the results up to t = {} were {written}",
                traj.t_reached
            );
        }
        // a failed assertion is the model's verdict (1); other failures the
        // solver's (2)
        let code = if matches!(e, hydro::SolverError::Assertion { .. }) {
            1
        } else {
            2
        };
        return ExitCode::from(code);
    }
    ExitCode::SUCCESS
}

fn run_plot(file: &std::path::Path, vars: &[String], out: &std::path::Path) -> ExitCode {
    let fail = |msg: String| {
        say!("error: {msg}");
        ExitCode::from(1)
    };
    if let Err(msg) = plot::check_path(out) {
        return fail(msg);
    }
    let csv = match plot::read_csv(file) {
        Ok(c) => c,
        Err(msg) => return fail(msg),
    };
    if csv.names.first().map(String::as_str) != Some("time") {
        return fail(format!(
            "{}: the first column must be `time`",
            file.display()
        ));
    }
    let data_names: Vec<String> = csv.names[1..].to_vec();
    let cols = match select_columns(&data_names, vars) {
        Ok(c) => c,
        Err(msg) => return fail(msg),
    };
    let columns: Vec<(String, Option<String>, Vec<f64>)> = cols
        .iter()
        .map(|&c| {
            let name = data_names[c].clone();
            let unit = plot::unit_from_name(&name).map(str::to_string);
            (name, unit, csv.columns[c + 1].clone())
        })
        .collect();
    let panels = plot::panels_by_unit(&csv.columns[0], &columns);
    match plot::draw(out, "time [s]", &panels, true) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => fail(msg),
    }
}

fn run_sweep(a: &SweepArgs, dirs: &[PathBuf]) -> ExitCode {
    let color = use_color(&a.color);
    let (model, flat, base, sources) =
        match compile_with_sets(&a.file, &a.model, dirs, &a.sweep.run.set, color) {
            Ok(x) => x,
            Err(code) => return code,
        };
    let tape = model.tape();
    let make = || {
        use hydro::Model as _;
        let mut m = hydro::interpreted::InterpretedModel::new(tape.clone());
        for &(i, v) in &base {
            m.set_parameter(i, v);
        }
        m
    };
    let subject = hydro::sweep::Subject {
        model: &model,
        make: &make,
        name: &a.model,
        identity: sources
            .files()
            .map(|(_, f)| ("source", f.text.clone().into_bytes()))
            .collect(),
        experiment: &flat.experiment,
        dirs: location_dirs(&a.file, dirs),
    };
    match hydro::sweep::run_study(&subject, &a.sweep) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            say!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

/// The directories that prefix the locations of the model file and its
/// libraries in messages, longest first.
fn location_dirs(file: &std::path::Path, dirs: &[PathBuf]) -> Vec<String> {
    let hydro_path = std::env::var_os("HYDRO_PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default();
    let mut out: Vec<String> = file
        .parent()
        .into_iter()
        .chain(dirs.iter().map(PathBuf::as_path))
        .chain(hydro_path.iter().map(PathBuf::as_path))
        .map(|d| d.display().to_string())
        .filter(|d| !d.is_empty())
        .map(|d| if d.ends_with('/') { d } else { format!("{d}/") })
        .collect();
    out.sort_by_key(|d| std::cmp::Reverse(d.len()));
    out
}

fn run_merge(parts: &[PathBuf], out: &Option<PathBuf>) -> ExitCode {
    match hydro::sweep::part::merge(parts).and_then(|t| write_text(&t, out_file(out))) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            say!("error: {msg}");
            ExitCode::from(1)
        }
    }
}
