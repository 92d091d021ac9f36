//! The integration loop: steps, output times, state and time events,
//! consistent (re)initialization of the algebraic unknowns.

use std::time::Instant;

use nalgebra::DMatrix;

use super::bdf::Bdf;
use super::events::illinois;
use super::linear::DenseLu;
use super::newton::{damped_newton, DampedOutcome};
use super::radau::Radau5;
use super::stepper::Stepper;
use super::{Method, SolverError, SolverOptions, Stats, Tolerance};
use crate::model::{unknown_name, CheckLevel, Model};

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

/// The checks of a model (assertions, ranges) as the run evaluates them.
struct Checks {
    holds: Vec<bool>,
    warned: Vec<bool>,
}

impl Checks {
    fn new<M: Model>(model: &M) -> Self {
        let n = model.n_checks();
        Self {
            holds: vec![true; n],
            warned: vec![false; n],
        }
    }

    /// Evaluate the checks at `(t, y)` (only those of parameters when
    /// `parameters_only`): the first failed error-level check is the
    /// error; a failed warning-level one is reported once.
    #[allow(clippy::too_many_arguments)]
    fn run<M: Model, O: Observer>(
        &mut self,
        model: &M,
        t: f64,
        h: f64,
        y: &[f64],
        modes: &[bool],
        parameters_only: bool,
        observer: &mut O,
    ) -> Result<(), SolverError> {
        if self.holds.is_empty() {
            return Ok(());
        }
        let (x, z) = y.split_at(model.n_states());
        model.checks(t, x, z, modes, &mut self.holds);
        for i in 0..self.holds.len() {
            if self.holds[i] {
                continue;
            }
            let info = model.check_info(i);
            if parameters_only && !info.parameters_only {
                continue;
            }
            match info.level {
                CheckLevel::Error => {
                    return Err(SolverError::Assertion {
                        t,
                        h,
                        message: model.check_message(i, t, x, z, modes),
                        location: info.location.to_string(),
                        variable: info.variable.to_string(),
                    })
                }
                CheckLevel::Warning => {
                    if !self.warned[i] {
                        self.warned[i] = true;
                        let message = model.check_message(i, t, x, z, modes);
                        observer.warning(t, &message, info.location);
                    }
                }
            }
        }
        Ok(())
    }
}

/// A check that failed during a step, located on the interpolant: the
/// first instant it fails (within the round-off of time), and the error of
/// the earliest error-level one.
struct StepFailure {
    t: f64,
    error: SolverError,
}

impl Checks {
    /// The checks after a step from `t_old` to `t_new` (the solution there
    /// `y_new`): a check that fails at `t_new` is located by bisection on the
    /// interpolant, at the first instant it fails; warnings are reported
    /// there, and the earliest failed error-level check is returned.
    #[allow(clippy::too_many_arguments)]
    fn step<M: Model, S: Stepper, O: Observer>(
        &mut self,
        model: &M,
        stepper: &S,
        t_old: f64,
        t_new: f64,
        modes: &[bool],
        observer: &mut O,
    ) -> Option<StepFailure> {
        if self.holds.is_empty() {
            return None;
        }
        let n = model.n_states();
        let h = stepper.h_used();
        {
            let (x, z) = stepper.y().split_at(n);
            model.checks(t_new, x, z, modes, &mut self.holds);
        }
        let failed: Vec<usize> = (0..self.holds.len())
            .filter(|&i| !self.holds[i])
            .filter(|&i| model.check_info(i).level == CheckLevel::Error || !self.warned[i])
            .collect();
        if failed.is_empty() {
            return None;
        }
        let mut y = vec![0.0; stepper.y().len()];
        let mut holds = vec![true; self.holds.len()];
        let mut first: Option<StepFailure> = None;
        for i in failed {
            // the first instant check i fails: it held at t_old
            let (mut lo, mut hi) = (t_old, t_new);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                stepper.interpolate(mid, &mut y);
                let (x, z) = y.split_at(n);
                model.checks(mid, x, z, modes, &mut holds);
                if holds[i] {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            stepper.interpolate(hi, &mut y);
            let (x, z) = y.split_at(n);
            let info = model.check_info(i);
            let message = model.check_message(i, hi, x, z, modes);
            match info.level {
                CheckLevel::Warning => {
                    self.warned[i] = true;
                    observer.warning(hi, &message, info.location);
                }
                CheckLevel::Error => {
                    if first.as_ref().is_none_or(|f| hi < f.t) {
                        first = Some(StepFailure {
                            t: hi,
                            error: SolverError::Assertion {
                                t: hi,
                                h,
                                message,
                                location: info.location.to_string(),
                                variable: info.variable.to_string(),
                            },
                        });
                    }
                }
            }
        }
        first
    }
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
}

impl RunSummary {
    /// The summary of a run at `t` before its first step (zeros).
    fn empty<M: Model>(model: &M, t: f64) -> Self {
        Self {
            stats: Stats::default(),
            t,
            y: vec![0.0; model.n_states() + model.n_algebraic()],
            modes: vec![false; model.n_zero_crossings()],
        }
    }
}

/// Solve `g(t, x, z) = 0` for `z` (damped Newton), `x` fixed, `y = [x; z]`;
/// with `initial` (at t0), solve the model's initial equations together with
/// it, for `z` and the states [`Model::initial_unknowns`] as well.
#[allow(clippy::too_many_arguments)]
fn consistent_z<M: Model>(
    model: &M,
    t: f64,
    h: f64,
    y: &mut [f64],
    modes: &[bool],
    opts: &SolverOptions,
    analytic: bool,
    initial: bool,
    stats: &mut Stats,
) -> Result<(), SolverError> {
    let n = model.n_states();
    let nz = model.n_algebraic();
    let free: &[usize] = if initial {
        model.initial_unknowns()
    } else {
        &[]
    };
    let nk = free.len();
    if nz + nk == 0 {
        return Ok(());
    }
    let nn = n + nz;
    // Unknowns `u = [z; x_free]` (columns `cols` of `y`); residuals `[g; r]`.
    let cols: Vec<usize> = (n..nn).chain(free.iter().copied()).collect();
    let mut u: Vec<f64> = cols.iter().map(|&c| y[c]).collect();
    let w: Vec<f64> = cols
        .iter()
        .zip(&u)
        .map(|(&c, v)| opts.rtol.get(c) * v.abs().max(1e-300) + opts.atol.get(c))
        .collect();
    let (mut yy, mut yr) = (y.to_vec(), y.to_vec());
    let (mut dx, mut dxr) = (vec![0.0; n], vec![0.0; n]);
    let mut full = vec![0.0; nn * nn];
    let mut full_init = vec![0.0; nk * nn];
    let mut ls = DenseLu::new();
    let mut jm = DMatrix::<f64>::zeros(nz + nk, nz + nk);
    let mut f_evals = 0usize;
    let mut jac_evals = 0usize;
    let mut fd_evals = 0usize;
    let residual = |uu: &[f64], r: &mut [f64], yy: &mut [f64], dx: &mut [f64]| {
        for (&c, &v) in cols.iter().zip(uu) {
            yy[c] = v;
        }
        let (x, z) = yy.split_at(n);
        model.eval(t, x, z, modes, dx, &mut r[..nz]);
        if nk > 0 {
            model.initial_residual(t, x, z, modes, &mut r[nz..]);
        }
        r.iter().all(|v| v.is_finite())
    };
    let outcome = damped_newton(
        &mut u,
        &w,
        1e-3,
        50,
        &mut ls,
        &mut jm,
        |uu, r| {
            f_evals += 1;
            residual(uu, r, &mut yr, &mut dxr)
        },
        |uu, jm| {
            jac_evals += 1;
            for (&c, &v) in cols.iter().zip(uu) {
                yy[c] = v;
            }
            let (x, z) = yy.split_at(n);
            full.fill(0.0);
            full_init.fill(0.0);
            let exact = analytic
                && model.jacobian_dense(t, x, z, modes, &mut full)
                && (nk == 0 || model.initial_jacobian(t, x, z, modes, &mut full_init));
            if exact {
                for (j, &c) in cols.iter().enumerate() {
                    for i in 0..nz {
                        jm[(i, j)] = full[(n + i) + c * nn];
                    }
                    for i in 0..nk {
                        jm[(nz + i, j)] = full_init[i + c * nk];
                    }
                }
            } else {
                let m = nz + nk;
                fd_evals += m + 1;
                let mut r0 = vec![0.0; m];
                let mut r1 = vec![0.0; m];
                let mut ys = yy.clone();
                residual(uu, &mut r0, &mut ys, &mut dx);
                let mut up = uu.to_vec();
                for j in 0..m {
                    let inc = f64::EPSILON.sqrt() * uu[j].abs().max(1e-8);
                    up[j] = uu[j] + inc;
                    residual(&up, &mut r1, &mut ys, &mut dx);
                    for i in 0..m {
                        jm[(i, j)] = (r1[i] - r0[i]) / inc;
                    }
                    up[j] = uu[j];
                }
            }
        },
    );
    // (every iteration of the damped Newton method evaluates the Jacobian
    // once and factors it once)
    stats.f_evals += f_evals;
    stats.f_evals_jacobian += fd_evals;
    stats.jac_evals += jac_evals;
    stats.lu_factorizations += jac_evals;
    stats.newton_iterations += jac_evals;
    match outcome {
        DampedOutcome::Converged(_) => {
            for (&c, &v) in cols.iter().zip(&u) {
                y[c] = v;
            }
            Ok(())
        }
        DampedOutcome::Failed { residual, index } => Err(SolverError::InconsistentInitialization {
            t,
            h,
            residual,
            // the residual row's variable: algebraic unknown `index` for a
            // row of `g`, else a state the initial equations determine
            variable: unknown_name(model, cols[index]).to_string(),
        }),
    }
}

/// Flip the modes of every state relation whose zero-crossing function has
/// the sign opposite to its mode at `(t, y)`; returns how many flipped and
/// appends their indices to `flipped`.
fn flip_inconsistent<M: Model>(
    model: &M,
    t: f64,
    y: &[f64],
    modes: &mut [bool],
    zc: &mut [f64],
    flipped: &mut Vec<usize>,
) -> usize {
    let n = model.n_states();
    let (x, z) = y.split_at(n);
    model.zero_crossings(t, x, z, modes, zc);
    let mut count = 0;
    for i in 0..zc.len() {
        if model.is_time_relation(i) {
            continue;
        }
        let s = if modes[i] { zc[i] } else { -zc[i] };
        if s < 0.0 {
            modes[i] = !modes[i];
            flipped.push(i);
            count += 1;
        }
    }
    count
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
    let n = model.n_states();
    let nz = model.n_algebraic();
    let nn = n + nz;
    let nzc = model.n_zero_crossings();
    let mut summary = RunSummary::empty(model, t0);
    let mut checks = Checks::new(model);
    macro_rules! bail {
        ($err:expr, $stats:expr, $t:expr, $y:expr, $modes:expr) => {{
            let mut s = $stats.clone();
            s.wall_time = start_clock.elapsed();
            summary.stats = s;
            summary.t = $t;
            summary.y.copy_from_slice($y);
            summary.modes.copy_from_slice($modes);
            return Err(($err, summary));
        }};
    }
    if !(t0.is_finite() && t_end.is_finite() && t_end > t0) {
        let e = SolverError::Invalid(format!("need finite t0 < t_end, got {t0} and {t_end}"));
        return Err((e, summary));
    }
    if output_times.windows(2).any(|w| w[1] < w[0])
        || output_times.iter().any(|&t| !(t >= t0 && t <= t_end))
    {
        let e = SolverError::Invalid("output times must be sorted and within [t0, t_end]".into());
        return Err((e, summary));
    }
    // --- start values, modes and consistent algebraic unknowns
    let mut y = vec![0.0; nn];
    {
        let (x, z) = y.split_at_mut(n);
        model.start(x, z);
    }
    let mut modes = vec![false; nzc];
    let mut zc = vec![0.0; nzc];
    let mut stats = Stats::default();
    let mut flipped: Vec<usize> = Vec::new();
    // the checks of parameters, before anything is computed from them
    if let Err(e) = checks.run(model, t0, 0.0, &y, &modes, true, observer) {
        return Err((e, summary));
    }
    {
        let (x, z) = y.split_at(n);
        model.initial_modes(t0, x, z, &mut modes);
    }
    for _ in 0..opts.max_event_iterations.max(1) {
        if let Err(e) = consistent_z(
            model,
            t0,
            0.0,
            &mut y,
            &modes,
            opts,
            opts.analytic_jacobian,
            true,
            &mut stats,
        ) {
            bail!(e, stats, t0, &y, &modes);
        }
        let before = modes.clone();
        let (x, z) = y.split_at(n);
        model.initial_modes(t0, x, z, &mut modes);
        if before == modes {
            break;
        }
    }
    if y.iter().any(|v| !v.is_finite()) {
        let k = y.iter().position(|v| !v.is_finite()).unwrap_or(0);
        let e = SolverError::NonFinite {
            t: t0,
            h: 0.0,
            variable: unknown_name(model, k).to_string(),
        };
        bail!(e, stats, t0, &y, &modes);
    }
    if let Err(e) = checks.run(model, t0, 0.0, &y, &modes, false, observer) {
        bail!(e, stats, t0, &y, &modes);
    }
    stepper.modes_mut().copy_from_slice(&modes);
    let h0 = match opts.h0 {
        Some(h) if h > 0.0 => h.min(t_end - t0),
        _ => stepper.initial_step(t0, &y, t_end),
    };
    if let Err(e) = stepper.restart(t0, &y, h0) {
        bail!(e, stats, t0, &y, &modes);
    }
    let mut next_out = 0;
    while next_out < output_times.len() && output_times[next_out] <= t0 {
        observer.output(t0, &y, stepper.modes());
        next_out += 1;
    }
    // the relations searched for sign changes (time relations are hit
    // exactly instead), listed once: the check runs after every step
    let state_relations: Vec<usize> = (0..nzc).filter(|&i| !model.is_time_relation(i)).collect();
    let has_time_relations = state_relations.len() < nzc;
    let mut ybuf = vec![0.0; nn];
    let mut zc_old = vec![0.0; nzc];
    let mut zbuf = vec![0.0; nzc];
    let mut yb = vec![0.0; nn];
    let mut last_event_t = f64::NAN;
    let mut events_here = 0usize;
    // add the counters of the integrator to those of the driver
    let merged = |stats: &Stats, b: &Stats| -> Stats {
        let mut s = b.clone();
        s.f_evals += stats.f_evals;
        s.f_evals_jacobian += stats.f_evals_jacobian;
        s.jac_evals += stats.jac_evals;
        s.lu_factorizations += stats.lu_factorizations;
        s.newton_iterations += stats.newton_iterations;
        s.events = stats.events;
        s.time_events = stats.time_events;
        s.mode_flips = stats.mode_flips;
        s
    };

    let mut iterations = 0usize;
    loop {
        iterations += 1;
        // (every iteration takes a step, but bound the loop regardless)
        if stepper.stats().steps >= opts.max_steps || iterations > 2 * opts.max_steps + 1000 {
            let worst = stepper.worst();
            let e = SolverError::MaxSteps {
                t: stepper.t(),
                h: stepper.h(),
                max_steps: opts.max_steps,
                variable: unknown_name(model, worst.min(nn.saturating_sub(1))).to_string(),
            };
            let s = merged(&stats, stepper.stats());
            let (t, yy, md) = (stepper.t(), stepper.y().to_vec(), stepper.modes().to_vec());
            bail!(e, s, t, &yy, &md);
        }
        let t_te = if has_time_relations {
            model.next_time_event(stepper.t())
        } else {
            f64::INFINITY
        };
        let t_stop = t_te.min(t_end);
        if let Err(e) = stepper.step(t_stop) {
            let s = merged(&stats, stepper.stats());
            let (t, yy, md) = (stepper.t(), stepper.y().to_vec(), stepper.modes().to_vec());
            bail!(e, s, t, &yy, &md);
        }
        let (t_old, t_new) = (stepper.t_old(), stepper.t());

        // --- state events on the interpolant
        let mut te = f64::INFINITY;
        if nzc > 0 {
            {
                let (x, z) = stepper.y().split_at(n);
                model.zero_crossings(t_new, x, z, stepper.modes(), &mut zc);
            }
            let mut have_old = false;
            for &i in &state_relations {
                let sign = if stepper.modes()[i] { 1.0 } else { -1.0 };
                if sign * zc[i] >= 0.0 {
                    continue;
                }
                if !have_old {
                    stepper.interpolate(t_old, &mut ybuf);
                    let (x, z) = ybuf.split_at(n);
                    model.zero_crossings(t_old, x, z, stepper.modes(), &mut zc_old);
                    have_old = true;
                }
                let s_old = sign * zc_old[i];
                let tol = 100.0 * f64::EPSILON * (t_new.abs() + stepper.h_used().abs());
                let tr = if s_old < 0.0 {
                    t_old
                } else {
                    let (_, tr, evals) = illinois(t_old, s_old, t_new, sign * zc[i], tol, |tau| {
                        stepper.interpolate(tau, &mut yb);
                        let (x, z) = yb.split_at(n);
                        model.zero_crossings(tau, x, z, stepper.modes(), &mut zbuf);
                        sign * zbuf[i]
                    });
                    let _ = evals;
                    tr
                };
                te = te.min(tr);
            }
        }
        let state_event = te.is_finite();
        // --- checks over the step (after an event, at the event): a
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
        // --- outputs in (t_old, t_out_limit]
        while next_out < output_times.len() && output_times[next_out] <= t_out_limit {
            let tq = output_times[next_out];
            stepper.interpolate(tq, &mut ybuf);
            observer.output(tq, &ybuf, stepper.modes());
            next_out += 1;
        }
        if let Some(f) = failure {
            let s = merged(&stats, stepper.stats());
            stepper.interpolate(f.t, &mut ybuf);
            let md = stepper.modes().to_vec();
            bail!(f.error, s, f.t, &ybuf, &md);
        }
        let time_event = !state_event && t_new == t_te && t_te <= t_end;
        let time_event_at_te = state_event && te == t_te;
        if state_event || time_event {
            let tev = if state_event { te } else { t_new };
            if tev == last_event_t {
                events_here += 1;
            } else {
                events_here = 0;
                last_event_t = tev;
            }
            if events_here > opts.max_event_iterations {
                let name = flipped
                    .last()
                    .map(|&i| model.relation_name(i).to_string())
                    .unwrap_or_default();
                let e = SolverError::EventIteration {
                    t: tev,
                    h: stepper.h_used(),
                    variable: name,
                };
                let s = merged(&stats, stepper.stats());
                stepper.interpolate(tev, &mut ybuf);
                let md = stepper.modes().to_vec();
                bail!(e, s, tev, &ybuf, &md);
            }
            stepper.interpolate(tev, &mut y);
            let mut modes = stepper.modes().to_vec();
            flipped.clear();
            let mut any = false;
            if time_event || time_event_at_te {
                let before = modes.clone();
                model.time_event_modes(tev, &mut modes);
                for i in 0..nzc {
                    if before[i] != modes[i] {
                        flipped.push(i);
                    }
                }
                if !flipped.is_empty() {
                    stats.time_events += 1;
                    any = true;
                }
            }
            if state_event {
                flip_inconsistent(model, tev, &y, &mut modes, &mut zc, &mut flipped);
                any = any || !flipped.is_empty();
            }
            if any {
                // settle: re-solve z with the new modes, flip what else changed
                for it in 0..=opts.max_event_iterations {
                    if let Err(e) = consistent_z(
                        model,
                        tev,
                        stepper.h_used(),
                        &mut y,
                        &modes,
                        opts,
                        opts.analytic_jacobian,
                        false,
                        &mut stats,
                    ) {
                        let s = merged(&stats, stepper.stats());
                        bail!(e, s, tev, &y, &modes);
                    }
                    let before = flipped.len();
                    flip_inconsistent(model, tev, &y, &mut modes, &mut zc, &mut flipped);
                    if flipped.len() == before {
                        break;
                    }
                    if it == opts.max_event_iterations {
                        let name = flipped
                            .last()
                            .map(|&i| model.relation_name(i).to_string())
                            .unwrap_or_default();
                        let e = SolverError::EventIteration {
                            t: tev,
                            h: stepper.h_used(),
                            variable: name,
                        };
                        let s = merged(&stats, stepper.stats());
                        bail!(e, s, tev, &y, &modes);
                    }
                }
                stats.events += 1;
                stats.mode_flips += flipped.len();
                observer.event(tev, &flipped, time_event || time_event_at_te);
                if let Err(e) =
                    checks.run(model, tev, stepper.h_used(), &y, &modes, false, observer)
                {
                    let s = merged(&stats, stepper.stats());
                    bail!(e, s, tev, &y, &modes);
                }
                stepper.modes_mut().copy_from_slice(&modes);
                let h_prev = stepper.h_used();
                let mut h = stepper.initial_step(tev, &y, t_end);
                if h_prev > 0.0 {
                    h = h.min(h_prev);
                }
                if let Err(e) = stepper.restart(tev, &y, h) {
                    let s = merged(&stats, stepper.stats());
                    bail!(e, s, tev, &y, &modes);
                }
                if tev >= t_end {
                    break;
                }
                continue;
            } else if state_event {
                // a sign change that vanished at the located instant: go on
                // from the end of the step
            }
        }
        if stepper.t() >= t_end {
            break;
        }
        stepper.prepare_next();
    }
    // outputs exactly at t_end not yet reported
    while next_out < output_times.len() {
        let tq = output_times[next_out];
        stepper.interpolate(tq.min(stepper.t()), &mut ybuf);
        observer.output(tq, &ybuf, stepper.modes());
        next_out += 1;
    }
    let mut s = merged(&stats, stepper.stats());
    s.wall_time = start_clock.elapsed();
    summary.stats = s;
    summary.t = stepper.t();
    summary.y.copy_from_slice(stepper.y());
    summary.modes.copy_from_slice(stepper.modes());
    Ok(summary)
}
