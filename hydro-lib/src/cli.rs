//! The pieces of the `hydro` command line that other binaries reuse (the
//! `models` crate's native runner): run options, `--set`, the simulation
//! options from an experiment annotation, progress on a terminal, column
//! selection and the CSV writer. Behind the `cli` feature.

use std::io::IsTerminal;

use crate::model::Model;

// Messages never panic when standard error is closed or full.
macro_rules! eprint_lossy {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stderr(), $($t)*);
    }};
}

/// Options of a run, shared by simulate and sweep.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Start time in s.
    #[arg(long, allow_negative_numbers = true)]
    pub t_start: Option<f64>,
    /// End time in s.
    #[arg(long, allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Output interval in s.
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Relative tolerance.
    #[arg(long, allow_negative_numbers = true)]
    pub rtol: Option<f64>,
    /// Absolute tolerance, the same for every variable (default rtol/100).
    #[arg(long, allow_negative_numbers = true)]
    pub atol: Option<f64>,
    /// Set a parameter by its full flat name: --set cylA.alpha=2500 (repeatable); what derives from it is recomputed.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Highest order of the integrator (1-5). Lower orders are stable closer
    /// to the imaginary axis: a lightly damped mode (a valve spool on its oil
    /// springs) that limits the step at orders 4-5 may run faster at 3 or 4;
    /// `--stats` shows the steps taken at each order.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=5))]
    pub max_order: Option<u8>,
    /// Integration method: `ndf` (numerical differentiation formulas, the
    /// default), `bdf` (backward differentiation formulas) or `radau5`
    /// (Radau IIA of order 5: for tight tolerances on stiff, lightly damped
    /// circuits such as the flow divider's spool). `--max-order` applies to
    /// the first two.
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Linear solver of the BDF/NDF Newton iteration: `auto` (the sparse LU
    /// from 100 unknowns on, where the model has a sparse Jacobian, which
    /// every compiled model has; the default), `dense` or `sparse`.
    /// Radau IIA's is dense.
    #[arg(long, value_enum)]
    pub linear_solver: Option<LinearSolverArg>,
}

/// The linear solvers of `--linear-solver`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum LinearSolverArg {
    /// sparse from 100 unknowns on, dense below
    Auto,
    /// dense LU with partial pivoting
    Dense,
    /// sparse LU (faer: COLAMD ordering, analysed once, refactored at each
    /// new Jacobian)
    Sparse,
}

/// The methods of `--method`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum MethodArg {
    /// numerical differentiation formulas (Klopfenstein-Shampine)
    Ndf,
    /// backward differentiation formulas
    Bdf,
    /// Radau IIA of order 5 (L-stable; for tight tolerances on lightly
    /// damped modes)
    Radau5,
}

/// The index of the settable parameter `name`, or an error listing close matches.
pub fn settable_parameter<M: Model + ?Sized>(
    model: &M,
    model_name: &str,
    name: &str,
    ctx: &str,
) -> Result<usize, String> {
    match model.parameter_index(name) {
        Some(i) if model.parameter_is_final(i) => Err(format!(
            "{ctx}: the parameter `{name}` is final and cannot be set"
        )),
        Some(i) if model.parameter_is_structural(i) => Err(format!(
            "{ctx}: the parameter `{name}` is structural (the model's structure depends on it): \
             it cannot be varied here; set it with `--set`, which translates the model again"
        )),
        Some(i) => Ok(i),
        None => {
            let mut near: Vec<(usize, String)> = (0..model.n_parameters())
                .map(|i| model.parameter_name(i).to_string())
                .map(|n| (crate::dsl::library::edit_distance(&n, name), n))
                .filter(|(d, _)| *d <= 3)
                .collect();
            near.sort();
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!(
                    "; did you mean {}?",
                    near.iter()
                        .take(3)
                        .map(|n| format!("`{}`", n.1))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            };
            Err(format!(
                "{ctx}: the model `{model_name}` has no parameter `{name}`{hint}"
            ))
        }
    }
}

/// One `--set NAME=VALUE`: the parameter's full name and its value, read
/// for its type (a number, `true`/`false`, an enumeration literal).
fn parse_set<M: Model + ?Sized>(
    model: &M,
    model_name: &str,
    s: &str,
    allow_structural: bool,
) -> Result<(usize, String, f64), String> {
    let Some((name, value)) = s.split_once('=') else {
        return Err(format!(
            "`--set {s}`: expected NAME=VALUE, for example --set F_A=60e3"
        ));
    };
    let (name, value) = (name.trim(), value.trim());
    let ctx = format!("`--set {s}`");
    let i = match model.parameter_index(name) {
        Some(i) if allow_structural && model.parameter_is_structural(i) => {
            if model.parameter_is_final(i) {
                return Err(format!(
                    "{ctx}: the parameter `{name}` is final and cannot be set"
                ));
            }
            i
        }
        _ => settable_parameter(model, model_name, name, &ctx)?,
    };
    let Some(v) = crate::model::parse_parameter_value(model, i, value) else {
        let what = match model.parameter_type(i) {
            crate::model::ValueType::Boolean => "`true` or `false`".to_string(),
            crate::model::ValueType::Enumeration(e) => {
                let lits: Vec<&str> = (0..)
                    .map_while(|k| model.enumeration_literal(e, k))
                    .collect();
                format!("one of {}", lits.join(", "))
            }
            _ => "a number".to_string(),
        };
        return Err(format!("{ctx}: `{value}` is not {what}"));
    };
    if let Err(e) = crate::model::check_parameter_value(model, i, v) {
        return Err(format!("{ctx}: {e}"));
    }
    Ok((i, name.to_string(), v))
}

/// The `--set`s of structural parameters (their full names and values):
/// the model must be translated again with them
/// (`hydro_dsl::flatten::Options::overrides`).
pub fn structural_sets<M: Model + ?Sized>(
    model: &M,
    model_name: &str,
    sets: &[String],
) -> Result<Vec<(String, f64)>, String> {
    let mut out = Vec::new();
    for s in sets {
        let (i, name, v) = parse_set(model, model_name, s, true)?;
        if model.parameter_is_structural(i) {
            out.push((name, v));
        }
    }
    Ok(out)
}

/// Apply every `--set` of a parameter that is not structural; returns the
/// overrides applied. A structural one is an error, unless `structural`
/// gives it (it was applied by translating the model again).
pub fn apply_sets<M: Model + ?Sized>(
    model: &mut M,
    model_name: &str,
    sets: &[String],
    structural: &[(String, f64)],
) -> Result<Vec<(usize, f64)>, String> {
    let mut applied = Vec::new();
    for s in sets {
        let (i, name, v) = parse_set(model, model_name, s, true)?;
        if model.parameter_is_structural(i) {
            if structural.iter().any(|(n, _)| *n == name) {
                continue;
            }
            // (a compiled model cannot be translated again)
            return Err(format!(
                "`--set {s}`: {}",
                crate::model::ParameterError::Structural(name)
            ));
        }
        model.set_parameter(i, v);
        applied.push((i, v));
    }
    Ok(applied)
}

/// The simulation options from the command line and the experiment annotation.
pub fn simulation_options(
    a: &RunArgs,
    ex: &crate::dsl::flat::Experiment,
) -> Result<crate::SimulationOptions, String> {
    use crate::{OutputTimes, SimulationOptions, SolverOptions, Tolerance};
    let t0 = a.t_start.or(ex.start_time).unwrap_or(0.0);
    let t1 = a.t_end.or(ex.stop_time).unwrap_or(1.0);
    if !t0.is_finite() || !t1.is_finite() {
        return Err("the start and end times must be finite".into());
    }
    if t1.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater) {
        return Err(format!(
            "the end time {t1} must be after the start time {t0}"
        ));
    }
    let dt = a.dt.or(ex.interval).unwrap_or((t1 - t0) / 500.0);
    if dt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !dt.is_finite() {
        return Err(format!("the output interval must be positive, got {dt}"));
    }
    if (t1 - t0) / dt > 1e7 {
        return Err(format!(
            "the output interval {dt} s gives more than 10 million output rows"
        ));
    }
    let rtol = a.rtol.or(ex.tolerance).unwrap_or(1e-6);
    if rtol.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(format!(
            "the relative tolerance must be positive, got {rtol}"
        ));
    }
    // without --atol, the default applies where the model gives no nominal
    let atol = a.atol.unwrap_or(rtol * 1e-2);
    if atol.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(format!(
            "the absolute tolerance must be positive, got {atol}"
        ));
    }
    Ok(SimulationOptions {
        t0,
        t_end: t1,
        output: OutputTimes::Every(dt),
        solver: {
            let default = SolverOptions::default();
            SolverOptions {
                rtol: Tolerance::Scalar(rtol),
                atol: Tolerance::Scalar(atol),
                atol_from_nominal: a.atol.is_none(),
                max_order: a.max_order.map_or(default.max_order, usize::from),
                method: match a.method {
                    Some(MethodArg::Ndf) => crate::Method::Ndf,
                    Some(MethodArg::Bdf) => crate::Method::Bdf,
                    Some(MethodArg::Radau5) => crate::Method::Radau5,
                    None => default.method,
                },
                linear_solver: match a.linear_solver {
                    Some(LinearSolverArg::Auto) | None => crate::solver::LinearSolverKind::Auto,
                    Some(LinearSolverArg::Dense) => crate::solver::LinearSolverKind::Dense,
                    Some(LinearSolverArg::Sparse) => crate::solver::LinearSolverKind::Sparse,
                },
                ..default
            }
        },
    })
}

/// The recorder of `crate::simulate`, showing the simulated time reached
/// on a terminal and echoing warnings.
struct Recorder<'a, M: crate::Model> {
    inner: crate::simulate::Recorder<'a, M>,
    progress: Option<Progress>,
}

struct Progress {
    started: std::time::Instant,
    last: std::time::Instant,
    t0: f64,
    pub t_end: f64,
    shown: bool,
}

impl Progress {
    fn update(&mut self, t: f64) {
        let now = std::time::Instant::now();
        if now.duration_since(self.started).as_millis() < 500
            || now.duration_since(self.last).as_millis() < 100
        {
            return;
        }
        self.last = now;
        self.shown = true;
        eprint_lossy!(
            "\r  simulated t = {t:.4} s of {} s ({:.0} %)   ",
            self.t_end,
            100.0 * (t - self.t0) / (self.t_end - self.t0)
        );
    }
    fn clear(&self) {
        if self.shown {
            eprint_lossy!("\r\x1b[2K");
        }
    }
}

impl<M: crate::Model> crate::solver::Observer for Recorder<'_, M> {
    fn output(&mut self, t: f64, y: &[f64], modes: &[bool]) {
        self.inner.output(t, y, modes);
        if let Some(p) = &mut self.progress {
            p.update(t);
        }
    }
    fn event(&mut self, t: f64, flipped: &[usize], time_event: bool) {
        self.inner.event(t, flipped, time_event);
    }
    fn warning(&mut self, t: f64, message: &str, location: &str) {
        if let Some(p) = &self.progress {
            p.clear();
        }
        eprint_lossy!("warning: at t = {t}: {message} ({location})\n");
        self.inner.warning(t, message, location);
    }
}

/// `crate::simulate`, with progress on a terminal.
#[allow(clippy::result_large_err)]
pub fn simulate_with_progress<M: crate::Model>(
    model: &M,
    opts: &crate::SimulationOptions,
) -> (crate::Trajectory, Option<crate::SolverError>) {
    let now = std::time::Instant::now();
    let mut rec = Recorder {
        inner: crate::simulate::Recorder::new(model),
        progress: std::io::stderr().is_terminal().then_some(Progress {
            started: now,
            last: now,
            t0: opts.t0,
            t_end: opts.t_end,
            shown: false,
        }),
    };
    let times = opts.output_times();
    let result =
        crate::solver::integrate(model, &opts.solver, opts.t0, opts.t_end, &times, &mut rec);
    if let Some(p) = &rec.progress {
        p.clear();
    }
    let (summary, err) = match result {
        Ok(s) => (s, None),
        Err((e, s)) => (s, Some(e)),
    };
    (rec.inner.finish(summary), err)
}

pub fn model_output_names<M: crate::Model>(model: &M) -> Vec<String> {
    (0..model.n_outputs())
        .map(|i| model.output_name(i).to_string())
        .collect()
}

/// The columns named by `--vars` (all when empty).
/// Names given as comma-separated lists (`--vars 'v[1].p,A[1,2]'`): split
/// at the commas outside brackets.
pub fn split_names(items: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for item in items {
        let mut depth = 0i32;
        let mut cur = String::new();
        for c in item.chars() {
            match c {
                '[' | '(' => depth += 1,
                ']' | ')' => depth -= 1,
                _ => {}
            }
            if c == ',' && depth <= 0 {
                out.push(std::mem::take(&mut cur).trim().to_string());
            } else {
                cur.push(c);
            }
        }
        out.push(cur.trim().to_string());
    }
    out.retain(|s| !s.is_empty());
    out
}

pub fn select_columns(names: &[String], vars: &[String]) -> Result<Vec<usize>, String> {
    let vars = split_names(vars);
    if vars.is_empty() {
        return Ok((0..names.len()).collect());
    }
    let mut cols = Vec::new();
    for v in vars.iter().map(|v| v.trim()).filter(|v| !v.is_empty()) {
        match names.iter().position(|n| n == v) {
            Some(i) => cols.push(i),
            None => {
                let mut near: Vec<(usize, &String)> = names
                    .iter()
                    .map(|n| (crate::dsl::library::edit_distance(n, v), n))
                    .filter(|(d, _)| *d <= 3)
                    .collect();
                near.sort();
                let hint = match near.first() {
                    Some((_, n)) => format!("; did you mean `{n}`?"),
                    None => String::new(),
                };
                return Err(format!("`--vars`: there is no variable `{v}`{hint}"));
            }
        }
    }
    Ok(cols)
}

pub fn write_csv(
    traj: &crate::Trajectory,
    cols: &[usize],
    out: Option<&std::path::Path>,
) -> Result<(), String> {
    let mut bytes = Vec::new();
    traj.write_csv_columns(&mut bytes, cols)
        .map_err(|e| format!("cannot write the CSV: {e}"))?;
    write_bytes(&bytes, out)
}

/// The file of an `--out` option: none for standard output (no option, or
/// `-`).
pub fn out_file(out: &Option<std::path::PathBuf>) -> Option<&std::path::Path> {
    out.as_deref().filter(|p| p.as_os_str() != "-")
}

pub fn write_text(text: &str, out: Option<&std::path::Path>) -> Result<(), String> {
    write_bytes(text.as_bytes(), out)
}

fn write_bytes(bytes: &[u8], out: Option<&std::path::Path>) -> Result<(), String> {
    use std::io::Write;
    match out {
        Some(p) => {
            std::fs::write(p, bytes).map_err(|e| format!("cannot write {}: {e}", p.display()))
        }
        None => {
            let r = std::io::stdout().write_all(bytes);
            match r {
                // a closed pipe (`| head`) is not an error
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                r => r.map_err(|e| format!("cannot write to standard output: {e}")),
            }
        }
    }
}

/// The `--stats` report: steps (and how many at each order), rejections,
/// evaluations, factorizations, Newton iterations, events and wall time.
pub fn stats_text(s: &crate::Stats, wall: std::time::Duration) -> String {
    let orders: Vec<String> = s
        .order_steps
        .iter()
        .enumerate()
        .map(|(k, n)| format!("{}: {n}", k + 1))
        .collect();
    format!(
        "steps: {} (rejected: {} by the error test, {} by Newton convergence)\n\
         steps at each order: {}\n\
         right-hand side evaluations: {}, Jacobian evaluations: {}, LU factorizations: {}{}\n\
         Newton iterations: {}, events: {} ({} time events, {} changing the discrete state)\n\
         wall time: {:.3} s",
        s.steps,
        s.rejected_error_test,
        s.rejected_convergence,
        orders.join(", "),
        s.f_evals,
        s.jac_evals,
        s.lu_factorizations,
        if s.sparse_nnz > 0 {
            format!(" (sparse, {} entries)", s.sparse_nnz)
        } else {
            String::new()
        },
        s.newton_iterations,
        s.events,
        s.time_events,
        s.discrete_events,
        wall.as_secs_f64()
    )
}
