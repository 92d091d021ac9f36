//! One sweep from its command-line options to its table (or its part, for a
//! shard), for any model: the `hydro` command line runs interpreted models
//! through it, `hydro-native sweep` compiled ones.

use std::io::IsTerminal as _;
use std::path::PathBuf;

use super::metric::{self, Metric};
use super::part;
use super::shard::{self, Fingerprint};
use super::{columns, design, parse_sample, parse_vary, row, run_all, table, RunResult, RunSpec};
use crate::cli::{
    model_output_names, out_file, settable_parameter, simulation_options, write_text, RunArgs,
};
use crate::dsl::flat::Experiment;
use crate::Model;

// Messages never panic when standard error is closed or full.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

type SpecParser = fn(&str) -> Result<(String, super::Spec), String>;

/// The options of a sweep, shared by `hydro sweep` and `hydro-native sweep`.
#[derive(clap::Args)]
pub struct SweepOpts {
    #[command(flatten)]
    pub run: RunArgs,
    /// Vary a parameter over N equally spaced values: NAME=START:STOP:N (repeatable; a full grid).
    #[arg(long, value_name = "NAME=START:STOP:N")]
    pub vary: Vec<String>,
    /// Draw a parameter at random: NAME=uniform(A,B) or NAME=normal(MEAN,SD) (repeatable).
    #[arg(long, value_name = "NAME=uniform(A,B)")]
    pub sample: Vec<String>,
    /// Number of random runs (with --sample).
    #[arg(long, default_value_t = 100)]
    pub samples: usize,
    /// Seed of the random draws (with --sample).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A metric of each run: max|min|final|mean|rms(EXPR), e.g. 'max(abs(cylA.x - cylB.x))' (repeatable).
    #[arg(long, value_name = "AGG(EXPR)", required = true)]
    pub metric: Vec<String>,
    /// Write the table here instead of standard output (`-`: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Plot each metric against the first varied parameter into FILE.svg or FILE.png.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
    /// Run only shard K of N (0 <= K < N): the runs k with k mod N = K,
    /// written to the part file `--out` as each finishes; rerun, it does only
    /// the runs missing. `auto` takes K and N from a Slurm job array or a
    /// Kubernetes Indexed Job. Join the parts with `hydro merge`.
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    /// The number of shards, for `--shard auto` in a Kubernetes Indexed Job
    /// (its `completions`; JOB_COMPLETION_INDEX gives K).
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
}

/// The model a sweep runs.
pub struct Subject<'a, M> {
    /// The model with the `--set` values applied: its parameters and outputs.
    pub model: &'a M,
    /// A fresh model for each run, with the `--set` values applied.
    pub make: &'a (dyn Fn() -> M + Sync),
    /// The model's full name, for messages.
    pub name: &'a str,
    /// What makes the model what it is, for the fingerprint of a sharded
    /// sweep: the text of every source it was compiled from, or the build of
    /// a native model.
    pub identity: Vec<(&'static str, Vec<u8>)>,
    pub experiment: &'a Experiment,
    /// Directory prefixes (`models/`, `/opt/hydro/models/`) cut from the
    /// locations in the messages of failed runs, so that a table does not
    /// depend on where the model file was given from.
    pub dirs: Vec<String>,
}

/// Run the sweep `o` of `s`: the whole table, or one shard's part.
pub fn run_study<M: Model>(s: &Subject<M>, o: &SweepOpts) -> Result<(), String> {
    let opts = simulation_options(&o.run, s.experiment)?;
    if o.vary.is_empty() == o.sample.is_empty() {
        return Err("give either --vary NAME=START:STOP:N or --sample NAME=uniform(A,B), not both and not neither".into());
    }
    let mut specs = Vec::new();
    let mut names = Vec::new();
    for (text, flag, parse) in o
        .vary
        .iter()
        .map(|t| (t, "vary", parse_vary as SpecParser))
        .chain(
            o.sample
                .iter()
                .map(|t| (t, "sample", parse_sample as SpecParser)),
        )
    {
        let (n, spec) = parse(text)?;
        let i = settable_parameter(s.model, s.name, &n, &format!("`--{flag} {text}`"))?;
        names.push(n);
        specs.push((i, spec));
    }
    if !o.sample.is_empty() && o.samples == 0 {
        return Err("`--samples` must be at least 1".into());
    }
    let outputs = model_output_names(s.model);
    let metrics: Vec<Metric> = o
        .metric
        .iter()
        .map(|m| metric::parse(m, &outputs))
        .collect::<Result<_, _>>()?;
    if let Some(p) = &o.plot {
        crate::plot::check_path(p)?;
    }
    let design = design(&specs, o.samples, o.seed);
    if design.len() > 1_000_000 {
        return Err(format!(
            "{} runs are too many (at most 1000000)",
            design.len()
        ));
    }
    let total = design.len();
    let header = columns(&names, &metrics);
    let params: Vec<usize> = specs.iter().map(|s| s.0).collect();
    let spec = RunSpec {
        opts: &opts,
        metrics: &metrics,
        dirs: &s.dirs,
    };

    let shard = match &o.shard {
        Some(spec) => Some(shard::resolve(spec, o.shards, &|k| std::env::var(k).ok())?),
        None if o.shards.is_some() => {
            return Err("`--shards N` goes with `--shard auto` (a Kubernetes Indexed Job)".into())
        }
        None => None,
    };
    let Some(shard) = shard else {
        let progress = progress(total);
        let results = run_all(
            s.make,
            &params,
            design.into_iter().enumerate().collect(),
            &spec,
            &|| false,
            &|_, _| progress.inc(1),
        );
        progress.finish_and_clear();
        write_text(&table(&names, &metrics, &results), out_file(&o.out))?;
        if let Some(p) = &o.plot {
            plot(p, &names, &metrics, &results)?;
        }
        report_failures(&results, total);
        return Ok(());
    };

    let Some(out) = out_file(&o.out) else {
        return Err("a sharded sweep writes its rows as they finish into a part file: give `--out FILE` (one per shard), then join the parts with `hydro merge`".into());
    };
    if o.plot.is_some() {
        return Err("`--plot` draws a whole study: plot the merged table, not a shard".into());
    }
    let header_line = part::Header {
        shard,
        total,
        fingerprint: fingerprint(s, &opts, &header, &design),
    };
    let writer = part::Writer::open(out, &header_line, &header)?;
    let todo: Vec<(usize, Vec<f64>)> = design
        .into_iter()
        .enumerate()
        .filter(|(k, _)| shard.has(*k) && !writer.done.contains_key(k))
        .collect();
    if writer.resumed {
        say!(
            "resuming shard {shard} in `{}`: {} of its {} runs are done, {} to run",
            out.display(),
            writer.done.len(),
            shard.len(total),
            todo.len()
        );
    }
    let progress = progress(todo.len());
    let failure = std::sync::Mutex::new(None::<String>);
    let n_metrics = metrics.len();
    let results = run_all(
        s.make,
        &params,
        todo,
        &spec,
        &|| writer.failed(),
        &|k, r: &RunResult| {
            if let Err(e) = writer.append(&row(k, r, n_metrics)) {
                let mut f = failure
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                f.get_or_insert_with(|| format!("run {k}: {e}"));
            }
            progress.inc(1);
        },
    );
    progress.finish_and_clear();
    if let Some(e) = failure
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
    {
        return Err(format!(
            "{e}\n  rerun the shard: it does only the runs missing"
        ));
    }
    report_failures(&results, results.len());
    Ok(())
}

/// What a sharded sweep's parts must share: the model (its sources and the
/// executable that runs it), its name and the values of its parameters, the
/// simulation options, the columns (parameters and metrics) and every run's
/// parameter values.
/// `msg` with the directories `dirs` cut from its locations.
pub(super) fn relative_locations(msg: &str, dirs: &[String]) -> String {
    let mut m = msg.to_string();
    for d in dirs.iter().filter(|d| !d.is_empty()) {
        m = m.replace(d.as_str(), "");
    }
    m
}

fn fingerprint<M: Model>(
    s: &Subject<M>,
    opts: &crate::SimulationOptions,
    columns: &str,
    design: &[Vec<f64>],
) -> String {
    let mut f = Fingerprint::new();
    for (label, bytes) in &s.identity {
        f.add(label, bytes);
    }
    // the build: the running executable itself (a rebuilt hydro, another
    // code generation of a native model, may give other last digits)
    match std::env::current_exe().and_then(std::fs::read) {
        Ok(bytes) => f.add("executable", &bytes),
        Err(_) => f.add("executable", b"unknown"),
    }
    f.add("model", s.name.as_bytes());
    // every parameter as set (however `--set` spelled the values)
    let mut values = Vec::new();
    for i in 0..s.model.n_parameters() {
        values.extend_from_slice(s.model.parameter_name(i).as_bytes());
        values.push(0);
        values.extend_from_slice(&s.model.parameter(i).to_bits().to_le_bytes());
    }
    f.add("parameters", &values);
    f.add("options", format!("{opts:?}").as_bytes());
    f.add("columns", columns.as_bytes());
    let mut values = Vec::with_capacity(design.len() * design.first().map_or(0, Vec::len) * 8);
    for v in design.iter().flatten() {
        values.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    f.add("design", &values);
    f.hex()
}

fn progress(n: usize) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(n as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} runs, {elapsed} elapsed, about {eta} left",
    ) {
        pb.set_style(style);
    }
    pb
}

fn report_failures(results: &[(usize, RunResult)], of: usize) {
    let failed = results.iter().filter(|(_, r)| r.metrics.is_err()).count();
    if failed > 0 {
        say!("{failed} of {of} runs failed (marked `failed` in the table)");
    }
}

fn plot(
    p: &std::path::Path,
    names: &[String],
    metrics: &[Metric],
    results: &[(usize, RunResult)],
) -> Result<(), String> {
    use crate::plot::{draw, Panel, Series};
    let panels: Vec<Panel> = metrics
        .iter()
        .enumerate()
        .map(|(j, m)| Panel {
            y_label: m.text.clone(),
            series: vec![Series {
                name: m.text.clone(),
                points: results
                    .iter()
                    .filter_map(|(_, r)| match &r.metrics {
                        Ok(ms) => Some((r.values.first().copied()?, ms[j])),
                        Err(_) => None,
                    })
                    .collect(),
            }],
        })
        .collect();
    let x_label = names.first().cloned().unwrap_or_default();
    draw(p, &x_label, &panels, false)
}
