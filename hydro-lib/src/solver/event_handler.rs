//! What happens at an event: the state events of a step located on the
//! interpolant, and at the event instant the new modes (time events, the
//! relations that changed sign), the algebraic unknowns settled with them
//! (event iteration, bounded), the checks, and the restart of the method.

use super::checks::Checks;
use super::consistent::consistent_z;
use super::driver::Observer;
use super::events::illinois;
use super::stepper::Stepper;
use super::{SolverError, SolverOptions, Stats};
use crate::model::Model;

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
}

impl EventHandler {
    pub(super) fn new<M: Model>(model: &M) -> Self {
        let nzc = model.n_zero_crossings();
        let nn = model.n_states() + model.n_algebraic();
        let state_relations: Vec<usize> =
            (0..nzc).filter(|&i| !model.is_time_relation(i)).collect();
        Self {
            n: model.n_states(),
            has_time_relations: state_relations.len() < nzc,
            state_relations,
            zc: vec![0.0; nzc],
            zc_old: vec![0.0; nzc],
            zbuf: vec![0.0; nzc],
            ybuf: vec![0.0; nn],
            yb: vec![0.0; nn],
            last_event_t: f64::NAN,
            events_here: 0,
            flipped: Vec::new(),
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
    /// event when `time_event`): new modes, the algebraic unknowns settled
    /// with them, the checks, and the method restarted at `tev`. `Ok(true)`
    /// when modes changed (and the method restarted), `Ok(false)` when none
    /// did (a sign change that vanished at the located instant).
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
    ) -> Result<bool, EventFailure> {
        if tev == self.last_event_t {
            self.events_here += 1;
        } else {
            self.events_here = 0;
            self.last_event_t = tev;
        }
        if self.events_here > opts.max_event_iterations {
            let mut y = vec![0.0; self.ybuf.len()];
            stepper.interpolate(tev, &mut y);
            return Err(EventFailure {
                error: self.iteration_error(model, tev, stepper.h_used()),
                t: tev,
                y,
                modes: stepper.modes().to_vec(),
            });
        }
        let mut y = vec![0.0; self.ybuf.len()];
        stepper.interpolate(tev, &mut y);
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
        if !any {
            return Ok(false);
        }
        let h = stepper.h_used();
        let fail = |error: SolverError, y: &[f64], modes: &[bool]| EventFailure {
            error,
            t: tev,
            y: y.to_vec(),
            modes: modes.to_vec(),
        };
        // settle: re-solve z with the new modes, flip what else changed
        for it in 0..=opts.max_event_iterations {
            if let Err(e) = consistent_z(
                model,
                tev,
                h,
                &mut y,
                &modes,
                opts,
                opts.analytic_jacobian,
                false,
                stats,
            ) {
                return Err(fail(e, &y, &modes));
            }
            let before = self.flipped.len();
            flip_inconsistent(model, tev, &y, &mut modes, &mut self.zc, &mut self.flipped);
            if self.flipped.len() == before {
                break;
            }
            if it == opts.max_event_iterations {
                return Err(fail(self.iteration_error(model, tev, h), &y, &modes));
            }
        }
        stats.events += 1;
        stats.mode_flips += self.flipped.len();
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
        Ok(true)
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
