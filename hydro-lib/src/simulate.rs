//! The simulation layer: run a model with the BDF solver and record every
//! output of the model at the output times.

use std::io::{self, Write};

use crate::model::Model;
use crate::solver::driver::{integrate, Observer, RunSummary};
use crate::solver::{SolverError, SolverOptions, Stats};

/// Where results are recorded.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputTimes {
    /// `n + 1` equally spaced instants from `t0` to `t_end`
    Intervals(usize),
    /// every `dt` from `t0`, and `t_end`
    Every(f64),
    /// these instants (sorted, within `[t0, t_end]`)
    Times(Vec<f64>),
}

/// Options of a simulation.
#[derive(Debug, Clone)]
pub struct SimulationOptions {
    /// start time
    pub t0: f64,
    /// end time
    pub t_end: f64,
    /// output instants
    pub output: OutputTimes,
    /// options of the integrator
    pub solver: SolverOptions,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        Self {
            t0: 0.0,
            t_end: 1.0,
            output: OutputTimes::Intervals(500),
            solver: SolverOptions::default(),
        }
    }
}

impl SimulationOptions {
    /// The output instants.
    pub fn output_times(&self) -> Vec<f64> {
        let (t0, t1) = (self.t0, self.t_end);
        match &self.output {
            OutputTimes::Intervals(n) => {
                let n = (*n).max(1);
                (0..=n)
                    .map(|i| {
                        if i == n {
                            t1
                        } else {
                            t0 + (t1 - t0) * i as f64 / n as f64
                        }
                    })
                    .collect()
            }
            OutputTimes::Every(dt) => {
                let mut v = Vec::new();
                if *dt > 0.0 && dt.is_finite() {
                    let mut i = 0usize;
                    loop {
                        let t = t0 + *dt * i as f64;
                        if t >= t1 - 1e-12 * (t1 - t0).abs() {
                            break;
                        }
                        v.push(t);
                        i += 1;
                    }
                }
                v.push(t1);
                v
            }
            OutputTimes::Times(v) => v.clone(),
        }
    }
}

/// One event of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRecord {
    /// the instant
    pub t: f64,
    /// the relations that changed mode
    pub relations: Vec<usize>,
    /// a time event
    pub time_event: bool,
}

/// A warning of a run: a warning-level check failed (once per check).
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// the instant
    pub t: f64,
    /// the check's message
    pub message: String,
    /// `file:line:column` of the check
    pub location: String,
}

/// The recorded results of a simulation.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// output names (as the model names them)
    pub names: Vec<String>,
    /// output instants
    pub t: Vec<f64>,
    /// the outputs, one row of `names.len()` values per instant
    pub values: Vec<f64>,
    /// the events
    pub events: Vec<EventRecord>,
    /// the warnings
    pub warnings: Vec<Warning>,
    /// solver counters
    pub stats: Stats,
    /// time reached (`t_end`, or where the run failed)
    pub t_reached: f64,
    /// the unknowns `[x; z]` at `t_reached`
    pub final_state: Vec<f64>,
    /// where a `terminate` of the model ended the run (successfully): the
    /// time and its message
    pub terminated: Option<(f64, String)>,
}

impl Trajectory {
    /// Number of recorded instants.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The outputs at instant `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let m = self.names.len();
        &self.values[i * m..(i + 1) * m]
    }

    /// Index of the output called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The time series of the output called `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.index_of(name)?;
        Some((0..self.len()).map(|i| self.row(i)[j]).collect())
    }

    /// The last recorded value of the output called `name`.
    pub fn last(&self, name: &str) -> Option<f64> {
        let j = self.index_of(name)?;
        if self.is_empty() {
            return None;
        }
        Some(self.row(self.len() - 1)[j])
    }

    /// Write as CSV: a header `time,<names…>` (RFC 4180 quoting), one line
    /// per instant, each value the shortest decimal that reads back to the
    /// same `f64`.
    pub fn write_csv<W: Write>(&self, w: W) -> io::Result<()> {
        let all: Vec<usize> = (0..self.names.len()).collect();
        self.write_csv_columns(w, &all)
    }

    /// [`Self::write_csv`] of the columns `cols` only (indices of
    /// [`Self::names`]): the one CSV writer of hydro, for the command line
    /// and `hydro-native` too.
    pub fn write_csv_columns<W: Write>(&self, mut w: W, cols: &[usize]) -> io::Result<()> {
        use std::fmt::Write as _;
        let mut line = String::from("time");
        for &c in cols {
            line.push(',');
            line.push_str(&csv_field(&self.names[c]));
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
        for k in 0..self.len() {
            line.clear();
            let row = self.row(k);
            // (writing into a String cannot fail)
            let _ = write!(line, "{}", self.t[k]);
            for &c in cols {
                let _ = write!(line, ",{}", row[c]);
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    }
}

/// A name as a CSV field (RFC 4180): quoted where it holds a comma, a
/// quote or a line break (`A[1,2]`), quotes doubled inside.
pub fn csv_field(name: &str) -> std::borrow::Cow<'_, str> {
    if name.contains([',', '"', '\n', '\r']) {
        std::borrow::Cow::Owned(format!("\"{}\"", name.replace('"', "\"\"")))
    } else {
        std::borrow::Cow::Borrowed(name)
    }
}

/// The fields of one CSV line (RFC 4180 quoting).
pub fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Records the outputs of a run into a [`Trajectory`]: the one recorder of
/// hydro ([`simulate`], and the command line's, which adds a progress
/// display around it).
pub(crate) struct Recorder<'a, M: Model> {
    model: &'a M,
    traj: Trajectory,
    buf: Vec<f64>,
}

impl<'a, M: Model> Recorder<'a, M> {
    pub(crate) fn new(model: &'a M) -> Self {
        let names = (0..model.n_outputs())
            .map(|i| model.output_name(i).to_string())
            .collect();
        Self {
            model,
            traj: Trajectory {
                names,
                ..Default::default()
            },
            buf: vec![0.0; model.n_outputs()],
        }
    }

    /// The trajectory, with the counters and the end of the run.
    pub(crate) fn finish(self, s: RunSummary) -> Trajectory {
        let mut traj = self.traj;
        traj.stats = s.stats;
        traj.t_reached = s.t;
        traj.final_state = s.y;
        traj.terminated = s.terminated;
        traj
    }
}

impl<M: Model> Observer for Recorder<'_, M> {
    fn output(&mut self, t: f64, y: &[f64], modes: &[bool]) {
        let n = self.model.n_states();
        let (x, z) = y.split_at(n.min(y.len()));
        self.model.outputs(t, x, z, modes, &mut self.buf);
        self.traj.t.push(t);
        self.traj.values.extend_from_slice(&self.buf);
    }

    fn event(&mut self, t: f64, flipped: &[usize], time_event: bool) {
        self.traj.events.push(EventRecord {
            t,
            relations: flipped.to_vec(),
            time_event,
        });
    }

    fn warning(&mut self, t: f64, message: &str, location: &str) {
        self.traj.warnings.push(Warning {
            t,
            message: message.to_string(),
            location: location.to_string(),
        });
    }
}

// the error carries the partial trajectory by design
#[allow(clippy::result_large_err)]
/// Simulate `model` and record all its outputs at the output times. On
/// failure the error is returned with the trajectory up to the failure.
pub fn simulate<M: Model>(
    model: &M,
    options: &SimulationOptions,
) -> Result<Trajectory, (SolverError, Trajectory)> {
    let mut rec = Recorder::new(model);
    let times = options.output_times();
    let result = integrate(
        model,
        &options.solver,
        options.t0,
        options.t_end,
        &times,
        &mut rec,
    );
    match result {
        Ok(s) => Ok(rec.finish(s)),
        Err((e, s)) => Err((e, rec.finish(s))),
    }
}
