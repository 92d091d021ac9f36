//! What happens at an event: the state events of a step located on the
//! interpolant, and at the event instant the new modes (time events, the
//! relations that changed sign), the algebraic unknowns settled with them
//! (event iteration, bounded), the checks, and the restart of the method.

use super::checks::Checks;
use super::consistent::consistent_z;
use super::driver::Observer;
use super::events::illinois;
use super::stepper::{min_step, Stepper};
use super::{SolverError, SolverOptions, Stats};
use crate::model::{EventFlags, Model};
use std::collections::VecDeque;

/// A failure at an event: the error, and the solution and modes at its
/// instant (kept with the results).
pub(super) struct EventFailure {
    pub(super) error: SolverError,
    pub(super) t: f64,
    pub(super) y: Vec<f64>,
    pub(super) modes: Vec<bool>,
}

/// The event machinery of one run: which relations are searched for sign
/// changes, the buffers of the search, and the count of events at one
/// instant (a model that keeps switching there is stopped).
pub(super) struct EventHandler {
    n: usize,
    /// the relations searched for sign changes (time relations are hit
    /// exactly instead), listed once: the search runs after every step
    state_relations: Vec<usize>,
    has_time_relations: bool,
    zc: Vec<f64>,
    zc_old: Vec<f64>,
    zbuf: Vec<f64>,
    ybuf: Vec<f64>,
    yb: Vec<f64>,
    last_event_t: f64,
    events_here: usize,
    /// the relations that changed mode at the last event
    flipped: Vec<usize>,
    /// the times of the latest events (chattering)
    recent: VecDeque<f64>,
}

impl EventHandler {
    pub(super) fn new<M: Model>(model: &M) -> Self {
        let nzc = model.n_zero_crossings();
        let nn = model.n_states() + model.n_algebraic();
        let state_relations: Vec<usize> =
            (0..nzc).filter(|&i| !model.is_time_relation(i)).collect();
        Self {
            n: model.n_states(),
            // (samples are time events of the discrete update)
            has_time_relations: state_relations.len() < nzc || model.n_discrete() > 0,
            state_relations,
            zc: vec![0.0; nzc],
            zc_old: vec![0.0; nzc],
            zbuf: vec![0.0; nzc],
            ybuf: vec![0.0; nn],
            yb: vec![0.0; nn],
            last_event_t: f64::NAN,
            events_here: 0,
            flipped: Vec::new(),
            recent: VecDeque::with_capacity(CHATTER_EVENTS),
        }
    }

    /// The next time event after `t`, infinite for a model without time
    /// relations.
    pub(super) fn next_time_event<M: Model>(&self, model: &M, t: f64) -> f64 {
        if self.has_time_relations {
            model.next_time_event(t)
        } else {
            f64::INFINITY
        }
    }

    /// The earliest state event of the step just taken, located on the
    /// interpolant (Illinois), or infinity.
    pub(super) fn locate<M: Model, S: Stepper>(&mut self, model: &M, stepper: &S) -> f64 {
        let n = self.n;
        let mut te = f64::INFINITY;
        if self.zc.is_empty() {
            return te;
        }
        let (t_old, t_new) = (stepper.t_old(), stepper.t());
        {
            let (x, z) = stepper.y().split_at(n);
            model.zero_crossings(t_new, x, z, stepper.modes(), &mut self.zc);
        }
        let mut have_old = false;
        for &i in &self.state_relations {
            let sign = if stepper.modes()[i] { 1.0 } else { -1.0 };
            if sign * self.zc[i] >= 0.0 {
                continue;
            }
            if !have_old {
                stepper.interpolate(t_old, &mut self.ybuf);
                let (x, z) = self.ybuf.split_at(n);
                model.zero_crossings(t_old, x, z, stepper.modes(), &mut self.zc_old);
                have_old = true;
            }
            let s_old = sign * self.zc_old[i];
            let tol = 100.0 * f64::EPSILON * (t_new.abs() + stepper.h_used().abs());
            let tr = if s_old < 0.0 {
                t_old
            } else {
                let (yb, zbuf) = (&mut self.yb, &mut self.zbuf);
                let (_, tr, _evals) =
                    illinois(t_old, s_old, t_new, sign * self.zc[i], tol, |tau| {
                        stepper.interpolate(tau, yb);
                        let (x, z) = yb.split_at(n);
                        model.zero_crossings(tau, x, z, stepper.modes(), zbuf);
                        sign * zbuf[i]
                    });
                tr
            };
            te = te.min(tr);
        }
        te
    }

    /// The event at `tev` (a state event when `state_event`, and a time
    /// event when `time_event`): new modes, the discrete update and the
    /// algebraic unknowns settled with them ([`settle`]), the checks, and
    /// the method restarted at `tev`. [`Outcome::Unchanged`] when nothing
    /// changed (a sign change that vanished at the located instant, or a
    /// sample that left every discrete variable as it was).
    // (the failure carries the solution at the event by design)
    #[allow(clippy::too_many_arguments, clippy::result_large_err)]
    pub(super) fn handle<M: Model, S: Stepper, O: Observer>(
        &mut self,
        model: &M,
        stepper: &mut S,
        opts: &SolverOptions,
        stats: &mut Stats,
        checks: &mut Checks,
        observer: &mut O,
        tev: f64,
        state_event: bool,
        time_event: bool,
        t_end: f64,
    ) -> Result<Outcome, EventFailure> {
        if tev == self.last_event_t {
            self.events_here += 1;
        } else {
            self.events_here = 0;
            self.last_event_t = tev;
        }
        let h = stepper.h_used();
        let mut y = vec![0.0; self.ybuf.len()];
        stepper.interpolate(tev, &mut y);
        let fail = |error: SolverError, y: &[f64], modes: &[bool]| EventFailure {
            error,
            t: tev,
            y: y.to_vec(),
            modes: modes.to_vec(),
        };
        if self.events_here > opts.max_event_iterations {
            let e = self.iteration_error(model, tev, h);
            return Err(fail(e, &y, stepper.modes()));
        }
        let mut modes = stepper.modes().to_vec();
        self.flipped.clear();
        let mut any = false;
        if time_event {
            let before = modes.clone();
            model.time_event_modes(tev, &mut modes);
            for i in 0..modes.len() {
                if before[i] != modes[i] {
                    self.flipped.push(i);
                }
            }
            if !self.flipped.is_empty() {
                stats.time_events += 1;
                any = true;
            }
        }
        if state_event {
            flip_inconsistent(model, tev, &y, &mut modes, &mut self.zc, &mut self.flipped);
            any = any || !self.flipped.is_empty();
        }
        let discrete = model.n_discrete() > 0;
        if !any && !discrete {
            return Ok(Outcome::Unchanged);
        }
        let flags = EventFlags {
            instant: true,
            ..EventFlags::default()
        };
        let settled = settle(
            model,
            tev,
            h,
            &mut y,
            &mut modes,
            opts,
            stats,
            flags,
            false,
            &mut self.zc,
            &mut self.flipped,
        );
        let settled = match settled {
            Ok(s) => s,
            Err(e) => return Err(fail(e, &y, &modes)),
        };
        if !any && !settled.changed() {
            return Ok(Outcome::Unchanged);
        }
        if let Err(e) = self.chatter(model, tev, h, &settled) {
            return Err(fail(e, &y, &modes));
        }
        stats.events += 1;
        stats.mode_flips += self.flipped.len();
        if settled.discrete_changed || settled.reinit {
            stats.discrete_events += 1;
        }
        observer.event(tev, &self.flipped, time_event);
        if let Err(e) = checks.run(model, tev, h, &y, &modes, false, observer) {
            return Err(fail(e, &y, &modes));
        }
        stepper.modes_mut().copy_from_slice(&modes);
        let mut h_new = stepper.initial_step(tev, &y, t_end);
        if h > 0.0 {
            h_new = h_new.min(h);
        }
        if let Err(e) = stepper.restart(tev, &y, h_new) {
            return Err(fail(e, &y, &modes));
        }
        Ok(match settled.terminate {
            Some(i) => Outcome::Terminated(i),
            None => Outcome::Restarted,
        })
    }

    /// Whether the time event `t_te` is closer to `t`, where the method
    /// stands, than a step can be (two instants an ulp apart: a sample at
    /// 3 * 0.1 and a threshold at 0.3).
    pub(super) fn is_here(&self, t: f64, t_te: f64, t_end: f64) -> bool {
        t_te <= t_end && t_te - t <= min_step(t, 0.0)
    }

    /// The time event `t_te` where the method stands ([`Self::is_here`]):
    /// handled there, and the method restarted at `t_te` even where nothing
    /// changed, to look past it.
    #[allow(clippy::too_many_arguments, clippy::result_large_err)]
    pub(super) fn handle_here<M: Model, S: Stepper, O: Observer>(
        &mut self,
        model: &M,
        stepper: &mut S,
        opts: &SolverOptions,
        stats: &mut Stats,
        checks: &mut Checks,
        observer: &mut O,
        t_te: f64,
        t_end: f64,
    ) -> Result<Outcome, EventFailure> {
        #[rustfmt::skip]
        let outcome = self.handle(
            model, stepper, opts, stats, checks, observer, t_te, false, true, t_end,
        )?;
        if outcome != Outcome::Unchanged {
            return Ok(outcome);
        }
        let (y, h) = (stepper.y().to_vec(), stepper.h().max(min_step(t_te, 0.0)));
        stepper.restart(t_te, &y, h).map_err(|error| EventFailure {
            error,
            t: t_te,
            y: y.clone(),
            modes: stepper.modes().to_vec(),
        })?;
        Ok(Outcome::Restarted)
    }

    /// The discrete update at the end of the run (`terminal()` true), on
    /// copies: its values are the final discrete state.
    pub(super) fn terminal<M: Model, S: Stepper>(
        &mut self,
        model: &M,
        stepper: &S,
        opts: &SolverOptions,
        stats: &mut Stats,
    ) -> Result<(), SolverError> {
        if model.n_discrete() == 0 {
            return Ok(());
        }
        let (mut y, mut modes) = (stepper.y().to_vec(), stepper.modes().to_vec());
        let flags = EventFlags {
            terminal: true,
            ..EventFlags::default()
        };
        let mut flipped = Vec::new();
        #[rustfmt::skip]
        settle(
            model, stepper.t(), stepper.h_used(), &mut y, &mut modes, opts, stats, flags, false,
            &mut self.zc, &mut flipped,
        )?;
        Ok(())
    }

    /// Chattering: [`CHATTER_EVENTS`] events within a window that is
    /// negligible against the time reached.
    fn chatter<M: Model>(
        &mut self,
        model: &M,
        t: f64,
        h: f64,
        settled: &Settled,
    ) -> Result<(), SolverError> {
        if self.recent.len() == CHATTER_EVENTS {
            self.recent.pop_front();
        }
        self.recent.push_back(t);
        let Some(&first) = self.recent.front() else {
            return Ok(());
        };
        let window = t - first;
        if self.recent.len() == CHATTER_EVENTS && window <= CHATTER_WINDOW * t.abs().max(1.0) {
            let variable = match (&settled.last_discrete, self.flipped.last()) {
                (_, Some(&i)) => model.relation_name(i).to_string(),
                (Some(k), None) => model.discrete_name(*k).to_string(),
                (None, None) => String::new(),
            };
            return Err(SolverError::Chattering {
                t,
                h,
                events: CHATTER_EVENTS,
                window,
                variable,
            });
        }
        Ok(())
    }

    /// The error of a model that keeps switching at `t`, naming the
    /// relation that flipped last.
    fn iteration_error<M: Model>(&self, model: &M, t: f64, h: f64) -> SolverError {
        SolverError::EventIteration {
            t,
            h,
            variable: self
                .flipped
                .last()
                .map(|&i| model.relation_name(i).to_string())
                .unwrap_or_default(),
        }
    }
}

/// How many events in how short a window (relative to the time reached)
/// make chattering: 100 events within 1e-9·max(|t|, 1) s. An event
/// iteration that switches back and forth at one instant is bounded
/// separately ([`SolverOptions::max_event_iterations`]).
pub(super) const CHATTER_EVENTS: usize = 100;
pub(super) const CHATTER_WINDOW: f64 = 1e-9;

/// What an event did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Outcome {
    /// nothing changed: go on from the end of the step
    Unchanged,
    /// modes, discrete variables or states changed: the method restarted
    Restarted,
    /// `terminate` number `i` acted (the method restarted at the instant)
    Terminated(usize),
}

/// What settling at an instant changed.
#[derive(Debug, Clone, Default)]
pub(super) struct Settled {
    pub(super) discrete_changed: bool,
    pub(super) reinit: bool,
    pub(super) terminate: Option<usize>,
    /// the discrete variable that changed last
    pub(super) last_discrete: Option<usize>,
    pub(super) flips: usize,
}

impl Settled {
    fn changed(&self) -> bool {
        self.discrete_changed || self.reinit || self.flips > 0 || self.terminate.is_some()
    }
}

/// Settle the instant `t` (MLS §8.6). Each pass solves the equations of
/// the instant together with the `pre` values held: the algebraic
/// unknowns consistent with the modes and the discrete values, the modes
/// that then disagree with their relations flipped (at initialization:
/// computed from them), the discrete update, again until the discrete
/// values no longer change (the continuous equations read the new values,
/// the `pre` values stay). Then the `reinit`s apply, the new values are
/// held as the `pre` values of the next pass, and passes repeat until one
/// changes nothing. At most [`SolverOptions::max_event_iterations`] of
/// each; `flags.instant` (samples) holds in the first pass only.
#[allow(clippy::too_many_arguments)]
pub(super) fn settle<M: Model>(
    model: &M,
    t: f64,
    h: f64,
    y: &mut [f64],
    modes: &mut [bool],
    opts: &SolverOptions,
    stats: &mut Stats,
    mut flags: EventFlags,
    init: bool,
    zc: &mut [f64],
    flipped: &mut Vec<usize>,
) -> Result<Settled, SolverError> {
    let n = model.n_states();
    let nd = model.n_discrete();
    let mut out = Settled::default();
    let mut held = vec![0.0; nd];
    let mut cur = vec![0.0; nd];
    let mut d_new = vec![0.0; nd];
    let mut x_new = vec![0.0; n];
    let mut init_modes = vec![false; modes.len()];
    let mut last = String::new();
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
    for _ in 0..=opts.max_event_iterations {
        model.discrete(&mut held);
        cur.copy_from_slice(&held);
        let mut reinit = false;
        let mut settled = false;
        for _ in 0..=opts.max_event_iterations {
            consistent_z(
                model,
                t,
                h,
                y,
                modes,
                opts,
                opts.analytic_jacobian,
                init,
                stats,
            )?;
            let mut changed = false;
            if init {
                let (x, z) = y.split_at(n);
                model.initial_modes(t, x, z, &mut init_modes);
                if init_modes != modes {
                    modes.copy_from_slice(&init_modes);
                    changed = true;
                    last = "the initial modes".to_string();
                }
            } else {
                let before = flipped.len();
                flip_inconsistent(model, t, y, modes, zc, flipped);
                if flipped.len() > before {
                    out.flips += flipped.len() - before;
                    changed = true;
                    if let Some(&i) = flipped.last() {
                        last = model.relation_name(i).to_string();
                    }
                }
            }
            if nd > 0 {
                d_new.copy_from_slice(&cur);
                x_new.copy_from_slice(&y[..n]);
                let effects = {
                    let (x, z) = y.split_at(n);
                    model.discrete_update(t, x, z, modes, flags, &mut d_new, &mut x_new)
                };
                reinit = effects.reinit && x_new[..] != y[..n];
                if effects.terminate.is_some() && out.terminate.is_none() {
                    out.terminate = effects.terminate;
                }
                if let Some(k) = (0..nd)
                    .rev()
                    .find(|&k| d_new[k].to_bits() != cur[k].to_bits())
                {
                    cur.copy_from_slice(&d_new);
                    model.set_discrete_current(&cur);
                    out.last_discrete = Some(k);
                    changed = true;
                    last = model.discrete_name(k).to_string();
                }
            }
            if !changed {
                settled = true;
                break;
            }
        }
        if !settled {
            return Err(SolverError::EventIteration {
                t,
                h,
                variable: last,
            });
        }
        flags.instant = false;
        if reinit {
            y[..n].copy_from_slice(&x_new);
            out.reinit = true;
        }
        let discrete_changed = !same(&cur, &held);
        if discrete_changed {
            model.set_discrete(&cur);
            out.discrete_changed = true;
        }
        // another pass where the pass changed what the next one reads
        if !(discrete_changed || reinit) {
            return Ok(out);
        }
    }
    Err(SolverError::EventIteration {
        t,
        h,
        variable: last,
    })
}

/// Flip the modes of every state relation that disagrees with its relation
/// at `(t, y)` (its zero-crossing function of the other sign, or 0 where
/// that decides: `n >= 3` at n = 3); returns how many flipped and appends
/// their indices to `flipped`.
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
        // what the relation gives here: `>=` holds at 0, `>` does not
        let holds = zc[i] > 0.0 || (zc[i] == 0.0 && model.relation_inclusive(i));
        if holds != modes[i] && !zc[i].is_nan() {
            modes[i] = !modes[i];
            flipped.push(i);
            count += 1;
        }
    }
    count
}
