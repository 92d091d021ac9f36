//! The checks of a run (assertions, ranges of variables): evaluated before
//! the run on the parameters, at initialization, over each accepted step
//! (a failure located on the interpolant) and at events.

use super::driver::Observer;
use super::stepper::Stepper;
use super::SolverError;
use crate::model::{CheckKind, CheckLevel, Model};

/// The checks of a model (assertions, ranges) as the run evaluates them.
pub(super) struct Checks {
    holds: Vec<bool>,
    warned: Vec<bool>,
    /// the checks of initialization only ([`CheckKind::Initial`])
    initial: Vec<bool>,
    /// initialization is over: those checks are no longer evaluated
    started: bool,
}

impl Checks {
    pub(super) fn new<M: Model>(model: &M) -> Self {
        let n = model.n_checks();
        Self {
            holds: vec![true; n],
            warned: vec![false; n],
            initial: (0..n)
                .map(|i| model.check_info(i).kind == CheckKind::Initial)
                .collect(),
            started: false,
        }
    }

    /// Initialization is over: the checks of initialization only are
    /// not evaluated from now on.
    pub(super) fn start(&mut self) {
        self.started = true;
    }

    /// Evaluate the checks at `(t, y)` (only those of parameters when
    /// `parameters_only`): the first failed error-level check is the
    /// error; a failed warning-level one is reported once.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run<M: Model, O: Observer>(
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
            if self.holds[i] || (self.started && self.initial[i]) {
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
pub(super) struct StepFailure {
    pub(super) t: f64,
    pub(super) error: SolverError,
}

impl Checks {
    /// The checks after a step from `t_old` to `t_new` (the solution there
    /// `y_new`): a check that fails at `t_new` is located by bisection on the
    /// interpolant, at the first instant it fails; warnings are reported
    /// there, and the earliest failed error-level check is returned.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step<M: Model, S: Stepper, O: Observer>(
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
            .filter(|&i| !self.holds[i] && !self.initial[i])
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
