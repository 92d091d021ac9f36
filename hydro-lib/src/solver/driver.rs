//! The integration loop: the start (initial values, modes, consistent
//! algebraic unknowns), then steps, outputs, the checks over each step and
//! the events (handled by [`super::event_handler`]).

use std::time::Instant;

use super::bdf::Bdf;
use super::checks::Checks;
use super::consistent::consistent_z;
use super::event_handler::{settle, EventHandler, Outcome};
use super::radau::Radau5;
use super::stepper::{min_step, Stepper};
use super::{Method, SolverError, SolverOptions, Stats, Tolerance};
use crate::model::{unknown_name, EventFlags, Model};

/// Receives the solution at output times and the events.
pub trait Observer {
    /// The solution `y = [x; z]` at output time `t`, with the modes in force.
    fn output(&mut self, t: f64, y: &[f64], modes: &[bool]);
    /// An event at `t`: the relations in `flipped` changed mode; `time_event`
    /// tells whether it was a time event.
    fn event(&mut self, _t: f64, _flipped: &[usize], _time_event: bool) {}
    /// A warning-level check failed at `t` (reported once per check):
    /// its message and `file:line:column`.
    fn warning(&mut self, _t: f64, _message: &str, _location: &str) {}
}

/// `opts` with the absolute tolerance of each unknown that has a nominal
/// value set to `rtol · |nominal|` ([`SolverOptions::atol_from_nominal`]).
pub fn with_nominal_atol<M: Model>(model: &M, opts: &SolverOptions) -> SolverOptions {
    let nn = model.n_states() + model.n_algebraic();
    let mut o = opts.clone();
    if !opts.atol_from_nominal || (0..nn).all(|i| !model.nominal(i).is_finite()) {
        return o;
    }
    o.atol = Tolerance::Vector(
        (0..nn)
            .map(|i| {
                let nom = model.nominal(i).abs();
                if nom.is_finite() && nom > 0.0 {
                    opts.rtol.get(i) * nom
                } else {
                    opts.atol.get(i)
                }
            })
            .collect(),
    );
    o
}

/// Summary of a finished (or failed) run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// counters
    pub stats: Stats,
    /// the time reached
    pub t: f64,
    /// the solution `[x; z]` at `t`
    pub y: Vec<f64>,
    /// the modes at `t`
    pub modes: Vec<bool>,
    /// the discrete state at `t` ([`Model::discrete`])
    pub discrete: Vec<f64>,
    /// where a `terminate` of the model ended the run (successfully): the
    /// time and its message
    pub terminated: Option<(f64, String)>,
}

impl RunSummary {
    /// The summary of a run at `t` before its first step (zeros).
    fn empty<M: Model>(model: &M, t: f64) -> Self {
        Self {
            stats: Stats::default(),
            t,
            y: vec![0.0; model.n_states() + model.n_algebraic()],
            modes: vec![false; model.n_zero_crossings()],
            discrete: vec![0.0; model.n_discrete()],
            terminated: None,
        }
    }
}

// the error carries the partial results by design
#[allow(clippy::result_large_err)]
/// Integrate `model` from `t0` to `t_end` with the method of `opts`
/// ([`SolverOptions::method`]), reporting the solution at each of
/// `output_times` (sorted, within `[t0, t_end]`) to `observer`.
///
/// On failure the error comes with the summary up to the failure (the
/// observer has seen every output time before it).
pub fn integrate<M: Model, O: Observer>(
    model: &M,
    opts: &SolverOptions,
    t0: f64,
    t_end: f64,
    output_times: &[f64],
    observer: &mut O,
) -> Result<RunSummary, (SolverError, RunSummary)> {
    let opts = &with_nominal_atol(model, opts);
    let made = match opts.method {
        Method::Bdf | Method::Ndf => Bdf::new(model, opts)
            .map(|b| integrate_with(b, model, opts, t0, t_end, output_times, observer)),
        Method::Radau5 => Radau5::new(model, opts)
            .map(|r| integrate_with(r, model, opts, t0, t_end, output_times, observer)),
    };
    made.unwrap_or_else(|e| Err((e, RunSummary::empty(model, t0))))
}

// the error carries the partial results by design
#[allow(clippy::result_large_err)]
/// [`integrate`] with a given method: a [`Bdf`] or [`Radau5`] built with a
/// linear solver of one's own ([`Bdf::with_linear_solver`],
/// [`Radau5::with_linear_solvers`]), say. `stepper` must have been made for
/// `model` and `opts`.
pub fn integrate_with<M: Model, S: Stepper, O: Observer>(
    mut stepper: S,
    model: &M,
    opts: &SolverOptions,
    t0: f64,
    t_end: f64,
    output_times: &[f64],
    observer: &mut O,
) -> Result<RunSummary, (SolverError, RunSummary)> {
    let start_clock = Instant::now();
    let opts = &with_nominal_atol(model, opts);
    let nn = model.n_states() + model.n_algebraic();
    if let Err(e) = check_times(t0, t_end, output_times) {
        return Err((e, RunSummary::empty(model, t0)));
    }
    let mut checks = Checks::new(model);
    let mut stats = Stats::default();
    // the end of a run, failed or not
    let finish = |stats: &Stats, stepper: &S, t: f64, y: &[f64], modes: &[bool]| {
        summary(model, stats, stepper, start_clock, t, y, modes)
    };
    let (y, modes, stop) = match start(model, opts, &mut checks, &mut stats, t0, observer) {
        Ok(v) => v,
        Err(Start::Parameters(e)) => return Err((e, RunSummary::empty(model, t0))),
        Err(Start::Failed(e, y, modes)) => {
            let s = finish(&stats, &stepper, t0, &y, &modes);
            return Err((e, s));
        }
    };
    stepper.modes_mut().copy_from_slice(&modes);
    let h0 = match opts.h0 {
        Some(h) if h > 0.0 => h.min(t_end - t0),
        _ => stepper.initial_step(t0, &y, t_end),
    };
    if let Err(e) = stepper.restart(t0, &y, h0) {
        return Err((e, finish(&stats, &stepper, t0, &y, &modes)));
    }
    let mut next_out = 0;
    while next_out < output_times.len() && output_times[next_out] <= t0 {
        observer.output(t0, &y, stepper.modes());
        next_out += 1;
    }
    if let Some(i) = stop {
        // a `terminate` at the start
        let mut s = finish(&stats, &stepper, t0, &y, &modes);
        s.terminated = Some((t0, model.terminate_message(i).to_string()));
        return Ok(s);
    }
    let mut events = EventHandler::new(model);
    let mut ybuf = vec![0.0; nn];
    // a failure on the interpolant at t, or where the method stands
    macro_rules! fail_at {
        ($e:expr, $t:expr) => {{
            stepper.interpolate($t, &mut ybuf);
            let md = stepper.modes().to_vec();
            return Err(($e, finish(&stats, &stepper, $t, &ybuf, &md)));
        }};
    }
    macro_rules! fail_here {
        ($e:expr) => {{
            let (t, y, md) = (stepper.t(), stepper.y().to_vec(), stepper.modes().to_vec());
            return Err(($e, finish(&stats, &stepper, t, &y, &md)));
        }};
    }
    let mut iterations = 0usize;
    let mut terminated = None;
    loop {
        iterations += 1;
        // (every iteration takes a step, but bound the loop regardless)
        if stepper.stats().steps >= opts.max_steps || iterations > 2 * opts.max_steps + 1000 {
            let e = max_steps_error(model, &mut stepper, opts);
            fail_here!(e);
        }
        let t_te = events.next_time_event(model, stepper.t());
        let (tev, handled) = if events.is_here(stepper.t(), t_te, t_end) {
            #[rustfmt::skip]
            let handled = events.handle_here(
                model, &mut stepper, opts, &mut stats, &mut checks, observer, t_te, t_end,
            );
            (t_te, handled)
        } else {
            let t_stop = step_target(model, stepper.t(), t_te, &output_times[next_out..]);
            if let Err(e) = stepper.step(t_stop.min(t_end)) {
                fail_here!(e);
            }
            let (t_old, t_new) = (stepper.t_old(), stepper.t());
            let te = events.locate(model, &stepper);
            let state_event = te.is_finite();
            // the checks over the step (after an event, at the event): a
            // failure stops the run at its first instant
            let failure = if state_event {
                None
            } else {
                let md = stepper.modes().to_vec();
                checks.step(model, &stepper, t_old, t_new, &md, observer)
            };
            let t_out_limit = match &failure {
                Some(f) => f.t,
                None if state_event => te,
                None => t_new,
            };
            // outputs in (t_old, t_out_limit]
            while next_out < output_times.len() && output_times[next_out] <= t_out_limit {
                let tq = output_times[next_out];
                stepper.interpolate(tq, &mut ybuf);
                observer.output(tq, &ybuf, stepper.modes());
                next_out += 1;
            }
            if let Some(f) = failure {
                fail_at!(f.error, f.t);
            }
            let time_event = !state_event && t_new == t_te && t_te <= t_end;
            if !(state_event || time_event) {
                if t_new >= t_end {
                    break;
                }
                stepper.prepare_next();
                continue;
            }
            let tev = if state_event { te } else { t_new };
            let at_time_event = time_event || te == t_te;
            #[rustfmt::skip]
            let handled = events.handle(
                model, &mut stepper, opts, &mut stats, &mut checks, observer,
                tev, state_event, at_time_event, t_end,
            );
            (tev, handled)
        };
        match handled {
            Err(f) => return Err((f.error, finish(&stats, &stepper, f.t, &f.y, &f.modes))),
            Ok(Outcome::Terminated(i)) => {
                // the results up to the instant, and the state after it
                observer.output(tev, stepper.y(), stepper.modes());
                terminated = Some((tev, model.terminate_message(i).to_string()));
                break;
            }
            Ok(Outcome::Restarted) if tev >= t_end => break,
            Ok(Outcome::Restarted) => continue,
            // a sign change that vanished at the located instant (or a
            // sample that changed nothing): go on from the end of the step
            Ok(Outcome::Unchanged) => {}
        }
        if stepper.t() >= t_end {
            break;
        }
        stepper.prepare_next();
    }
    if let Some(terminated) = terminated {
        let (t, y, modes) = (stepper.t(), stepper.y().to_vec(), stepper.modes().to_vec());
        let mut s = finish(&stats, &stepper, t, &y, &modes);
        s.terminated = Some(terminated);
        return Ok(s);
    }
    // the discrete update at the end (`terminal()`), then the outputs
    // exactly at t_end not yet reported
    if let Err(e) = events.terminal(model, &stepper, opts, &mut stats) {
        fail_here!(e);
    }
    while next_out < output_times.len() {
        let tq = output_times[next_out];
        stepper.interpolate(tq.min(stepper.t()), &mut ybuf);
        observer.output(tq, &ybuf, stepper.modes());
        next_out += 1;
    }
    let (t, y, modes) = (stepper.t(), stepper.y().to_vec(), stepper.modes().to_vec());
    Ok(finish(&stats, &stepper, t, &y, &modes))
}

/// The run took `opts.max_steps` steps.
fn max_steps_error<M: Model, S: Stepper>(
    model: &M,
    stepper: &mut S,
    opts: &SolverOptions,
) -> SolverError {
    let nn = model.n_states() + model.n_algebraic();
    SolverError::MaxSteps {
        t: stepper.t(),
        h: stepper.h(),
        max_steps: opts.max_steps,
        variable: unknown_name(model, stepper.worst().min(nn.saturating_sub(1))).to_string(),
    }
}

/// The times of a run are usable: finite, `t0 < t_end`, output times sorted
/// within them.
fn check_times(t0: f64, t_end: f64, output_times: &[f64]) -> Result<(), SolverError> {
    if !(t0.is_finite() && t_end.is_finite() && t_end > t0) {
        return Err(SolverError::Invalid(format!(
            "need finite t0 < t_end, got {t0} and {t_end}"
        )));
    }
    if output_times.windows(2).any(|w| w[1] < w[0])
        || output_times.iter().any(|&t| !(t >= t0 && t <= t_end))
    {
        return Err(SolverError::Invalid(
            "output times must be sorted and within [t0, t_end]".into(),
        ));
    }
    Ok(())
}

/// The summary of a run at `t`: the counters of the driver (`stats`) and
/// of the method, the solution, modes and discrete state reached.
fn summary<M: Model, S: Stepper>(
    model: &M,
    stats: &Stats,
    stepper: &S,
    start_clock: Instant,
    t: f64,
    y: &[f64],
    modes: &[bool],
) -> RunSummary {
    let mut s = stepper.stats().clone();
    s.f_evals += stats.f_evals;
    s.f_evals_jacobian += stats.f_evals_jacobian;
    s.jac_evals += stats.jac_evals;
    s.lu_factorizations += stats.lu_factorizations;
    s.newton_iterations += stats.newton_iterations;
    s.events = stats.events;
    s.time_events = stats.time_events;
    s.mode_flips = stats.mode_flips;
    s.discrete_events = stats.discrete_events;
    s.wall_time = start_clock.elapsed();
    let mut discrete = vec![0.0; model.n_discrete()];
    model.discrete(&mut discrete);
    RunSummary {
        stats: s,
        t,
        y: y.to_vec(),
        modes: modes.to_vec(),
        discrete,
        terminated: None,
    }
}

/// Where the next step must stop: at the next time event; for a model
/// without states, which has no error to bound its steps, also at the next
/// output time (so that its relations are looked at at least there, as
/// OpenModelica does), unless a time event is as close.
fn step_target<M: Model>(model: &M, t: f64, t_te: f64, outputs: &[f64]) -> f64 {
    let tiny = min_step(t, 0.0);
    if model.n_states() > 0 {
        return t_te;
    }
    // (an output time within round-off of t or of the time event is
    // reached by the step to the next one)
    match outputs.iter().find(|&&t_out| t_out - t > tiny) {
        Some(&t_out) if t_te - t_out > tiny => t_te.min(t_out),
        _ => t_te,
    }
}

/// The start reached: the solution, the modes, and the `terminate` that
/// acted at t0 (if any).
type Started = (Vec<f64>, Vec<bool>, Option<usize>);

/// A start that failed: on the parameters (nothing computed), or later
/// with the values reached.
enum Start {
    Parameters(SolverError),
    Failed(SolverError, Vec<f64>, Vec<bool>),
}

/// The start at `t0`: the checks of the parameters, the start values, the
/// initial modes and the consistent algebraic unknowns (iterated until the
/// modes hold), the discrete update at initialization and the event at
/// t0, and the checks there. Also the `terminate` that acted, if one did.
// the error carries the values reached by design
#[allow(clippy::result_large_err)]
fn start<M: Model, O: Observer>(
    model: &M,
    opts: &SolverOptions,
    checks: &mut Checks,
    stats: &mut Stats,
    t0: f64,
    observer: &mut O,
) -> Result<Started, Start> {
    let n = model.n_states();
    let mut y = vec![0.0; n + model.n_algebraic()];
    {
        let (x, z) = y.split_at_mut(n);
        model.start(x, z);
    }
    let mut modes = vec![false; model.n_zero_crossings()];
    // the checks of parameters, before anything is computed from them
    if let Err(e) = checks.run(model, t0, 0.0, &y, &modes, true, observer) {
        return Err(Start::Parameters(e));
    }
    {
        let (x, z) = y.split_at(n);
        model.initial_modes(t0, x, z, &mut modes);
    }
    for _ in 0..opts.max_event_iterations.max(1) {
        let settled = consistent_z(
            model,
            t0,
            0.0,
            &mut y,
            &modes,
            opts,
            opts.analytic_jacobian,
            true,
            stats,
        );
        if let Err(e) = settled {
            return Err(Start::Failed(e, y, modes));
        }
        let before = modes.clone();
        let (x, z) = y.split_at(n);
        model.initial_modes(t0, x, z, &mut modes);
        if before == modes {
            break;
        }
    }
    let mut stop = None;
    if model.n_discrete() > 0 {
        // the discrete update at initialization (`initial()`), then the
        // event at t0 (samples starting there)
        let mut d = vec![0.0; model.n_discrete()];
        model.discrete_start(&mut d);
        model.set_discrete(&d);
        let (mut zc, mut flipped) = (vec![0.0; modes.len()], Vec::new());
        for (flags, init) in [
            (
                EventFlags {
                    initial: true,
                    ..EventFlags::default()
                },
                true,
            ),
            (
                EventFlags {
                    instant: true,
                    ..EventFlags::default()
                },
                false,
            ),
        ] {
            #[rustfmt::skip]
            let settled = settle(
                model, t0, 0.0, &mut y, &mut modes, opts, stats, flags, init, &mut zc, &mut flipped,
            );
            match settled {
                Ok(s) => {
                    if s.discrete_changed || s.reinit {
                        stats.discrete_events += 1;
                    }
                    stop = stop.or(s.terminate);
                }
                Err(e) => return Err(Start::Failed(e, y, modes)),
            }
        }
    }
    if let Some(k) = y.iter().position(|v| !v.is_finite()) {
        let e = SolverError::NonFinite {
            t: t0,
            h: 0.0,
            variable: unknown_name(model, k).to_string(),
        };
        return Err(Start::Failed(e, y, modes));
    }
    if let Err(e) = checks.run(model, t0, 0.0, &y, &modes, false, observer) {
        return Err(Start::Failed(e, y, modes));
    }
    checks.start();
    Ok((y, modes, stop))
}
