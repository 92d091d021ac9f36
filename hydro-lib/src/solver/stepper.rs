//! What the driver needs of an integration method, and the pieces every
//! method shares.
//!
//! The driver ([`super::driver`]) owns output times, events and the
//! consistent initialization of the algebraic unknowns; a method only
//! advances the solution by one step at a time and interpolates inside the
//! last step. [`Stepper`] is that contract; [`super::bdf::Bdf`] and
//! [`super::radau::Radau5`] implement it. The free functions here are the
//! parts both methods use alike: the Jacobian (analytic dense, analytic
//! sparse or finite differences), the initial step size and the rule that
//! lands a step on a stop time.

use nalgebra::DMatrix;

use super::{wrms, SolverError, SolverOptions, Stats};
use crate::model::{unknown_name, Model};

/// One integration method as the driver sees it.
pub trait Stepper {
    /// End of the last accepted step (the current time).
    fn t(&self) -> f64;
    /// Start of the last accepted step.
    fn t_old(&self) -> f64;
    /// Step size of the last accepted step (0 right after a restart).
    fn h_used(&self) -> f64;
    /// Step size the next step will try.
    fn h(&self) -> f64;
    /// The solution `y = [x; z]` at [`Stepper::t`].
    fn y(&self) -> &[f64];
    /// The mode vector the model reads.
    fn modes(&self) -> &[bool];
    /// The mode vector, to flip relations at an event.
    fn modes_mut(&mut self) -> &mut [bool];
    /// Counters of the method (the driver adds its own).
    fn stats(&self) -> &Stats;
    /// The unknown with the largest weighted error or correction of the
    /// last attempt (for error messages; kept off the hot path).
    fn worst(&mut self) -> usize;
    /// An initial step size for a start at `(t, y)` towards `t_end`.
    fn initial_step(&mut self, t: f64, y: &[f64], t_end: f64) -> f64;
    /// Start (or restart after an event) at `(t, y)` with step size `h`.
    fn restart(&mut self, t: f64, y: &[f64], h: f64) -> Result<(), SolverError>;
    /// Take one step, ending at or before `t_stop` (exactly at `t_stop` if
    /// it is reached). The interpolant is then valid on `[t_old, t]` until
    /// [`Stepper::prepare_next`].
    fn step(&mut self, t_stop: f64) -> Result<(), SolverError>;
    /// The solution at `tq` in `[t_old, t]` of the last step, into `out`.
    fn interpolate(&self, tq: f64, out: &mut [f64]);
    /// Choose step size (and order) for the next step, after the driver
    /// has used the interpolant of the last one.
    fn prepare_next(&mut self);
}

/// The per-unknown `rtol` and `atol` of `opts`, checked (finite,
/// non-negative, not both zero, one entry per unknown), with `max_step`
/// (positive) and `max_step_growth` (at least 1) checked too.
pub fn checked_tolerances<M: Model>(
    model: &M,
    opts: &SolverOptions,
) -> Result<(Vec<f64>, Vec<f64>), SolverError> {
    let nn = model.n_states() + model.n_algebraic();
    let mut rtol = vec![0.0; nn];
    let mut atol = vec![0.0; nn];
    for i in 0..nn {
        rtol[i] = opts.rtol.get(i);
        atol[i] = opts.atol.get(i);
        let valid = rtol[i] >= 0.0
            && atol[i] >= 0.0
            && rtol[i] + atol[i] > 0.0
            && rtol[i].is_finite()
            && atol[i].is_finite();
        if !valid {
            return Err(SolverError::Invalid(format!(
                "tolerances of `{}` must be finite, non-negative and not both zero \
                 (rtol {}, atol {}); vector tolerances need {} entries",
                unknown_name(model, i),
                rtol[i],
                atol[i],
                nn
            )));
        }
    }
    if opts.max_step.is_nan() || opts.max_step <= 0.0 {
        return Err(SolverError::Invalid("max_step must be positive".into()));
    }
    if opts.max_step_growth.is_nan() || opts.max_step_growth < 1.0 {
        return Err(SolverError::Invalid(format!(
            "max_step_growth must be at least 1, got {}",
            opts.max_step_growth
        )));
    }
    Ok((rtol, atol))
}

/// The step size to try from `t` towards `t_stop` when the method asks for
/// `h`: at most `max_step`; stretched by at most 25 % (never beyond
/// `max_step`; only if `stretch`) or cut to land exactly on `t_stop`;
/// halved remainder instead of a sliver of a last step. Returns the step
/// and whether it ends on `t_stop`.
///
/// A method whose cut after a failed attempt can be milder than 0.8
/// passes `stretch = false` on retries: stretched back onto `t_stop`, the
/// retry would be the failed step again.
pub fn clip_step(h: f64, max_step: f64, t: f64, t_stop: f64, stretch: bool) -> (f64, bool) {
    let h = h.min(max_step);
    let remaining = t_stop - t;
    let reach = if stretch { 1.25 * h } else { h };
    if (reach >= remaining && remaining <= max_step) || t + h >= t_stop {
        (remaining, true)
    } else if 2.0 * h > remaining {
        (0.5 * remaining, false)
    } else {
        (h, false)
    }
}

/// Why a step attempt was abandoned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Failure {
    /// the local error test
    ErrorTest,
    /// the Newton iteration did not converge
    Convergence,
    /// the model returned a non-finite value
    NonFinite,
    /// the iteration matrix is singular in this column
    Singular(usize),
}

impl Failure {
    /// The error a method reports when it gives up after `failures`
    /// attempts at `(t, h)`; `worst` is the unknown at fault.
    pub(crate) fn error<M: Model>(
        self,
        model: &M,
        t: f64,
        h: f64,
        worst: usize,
        failures: usize,
    ) -> SolverError {
        let nn = model.n_states() + model.n_algebraic();
        let name = |k: usize| unknown_name(model, k.min(nn.saturating_sub(1))).to_string();
        match self {
            Failure::NonFinite => SolverError::NonFinite {
                t,
                h,
                variable: name(worst),
            },
            Failure::Singular(k) => SolverError::SingularMatrix {
                t,
                h,
                variable: name(k),
            },
            Failure::ErrorTest | Failure::Convergence => SolverError::TooManyFailures {
                t,
                h,
                failures,
                kind: if self == Failure::ErrorTest {
                    "error test"
                } else {
                    "convergence"
                },
                variable: name(worst),
            },
        }
    }
}

/// The smallest step size at `t` (after a step of `h_used`): below it the
/// step no longer changes `t` reliably.
pub fn min_step(t: f64, h_used: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(h_used.abs()).max(f64::MIN_POSITIVE)
}

/// Evaluate `[f; g]` at `(t, y)` into `out`; `false` (with the offending
/// component in `bad`) if a value is not finite.
pub fn eval_checked<M: Model>(
    model: &M,
    modes: &[bool],
    t: f64,
    y: &[f64],
    out: &mut [f64],
    bad: &mut usize,
) -> bool {
    let n = model.n_states();
    let (x, z) = y.split_at(n);
    let (f, g) = out.split_at_mut(n);
    model.eval(t, x, z, modes, f, g);
    match out.iter().position(|v| !v.is_finite()) {
        Some(k) => {
            *bad = k;
            false
        }
        None => true,
    }
}

/// Scratch space of [`JacobianWork::evaluate`], sized once so that no
/// evaluation allocates.
#[derive(Debug, Clone)]
pub struct JacobianWork {
    /// the values of the sparse Jacobian (pattern order)
    sparse_vals: Vec<f64>,
    /// the finite-difference Jacobian's perturbed point
    yfd: Vec<f64>,
    fbase: Vec<f64>,
    fpert: Vec<f64>,
}

impl JacobianWork {
    /// Scratch space for `model`.
    pub fn new<M: Model>(model: &M) -> Self {
        let nn = model.n_states() + model.n_algebraic();
        Self {
            sparse_vals: vec![0.0; model.jacobian_pattern().len()],
            yfd: vec![0.0; nn],
            fbase: vec![0.0; nn],
            fpert: vec![0.0; nn],
        }
    }

    /// The Jacobian `∂[f; g]/∂y` at `(t, y)` into `jac`: the model's dense
    /// one if it has one (and `analytic`), else its sparse one scattered,
    /// else forward differences with increments scaled by the error weights
    /// (`winv` holds their reciprocals). Counts into `stats`.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate<M: Model>(
        &mut self,
        model: &M,
        modes: &[bool],
        analytic: bool,
        t: f64,
        y: &[f64],
        winv: &[f64],
        jac: &mut DMatrix<f64>,
        stats: &mut Stats,
    ) {
        stats.jac_evals += 1;
        let nn = y.len();
        let n = model.n_states();
        jac.fill(0.0);
        let (x, z) = y.split_at(n);
        if analytic && model.jacobian_dense(t, x, z, modes, jac.as_mut_slice()) {
            return;
        }
        jac.fill(0.0);
        if analytic && self.model_sparse(model, modes, t, x, z) {
            for (&(i, j), v) in model.jacobian_pattern().iter().zip(&self.sparse_vals) {
                if i < nn && j < nn {
                    jac[(i, j)] += v;
                }
            }
            return;
        }
        self.forward_differences(model, modes, t, y, winv, stats, |j, fpert, fbase, inc| {
            for i in 0..nn {
                jac[(i, j)] = (fpert[i] - fbase[i]) / inc;
            }
        });
    }

    /// The model's sparse Jacobian into `sparse_vals` (pattern order), if it
    /// has one.
    fn model_sparse<M: Model>(
        &mut self,
        model: &M,
        modes: &[bool],
        t: f64,
        x: &[f64],
        z: &[f64],
    ) -> bool {
        let entries = model.jacobian_pattern();
        if entries.is_empty() {
            return false;
        }
        // (sized in `new`; resizing allocates only if the model's pattern,
        // fixed by contract, changed length)
        self.sparse_vals.resize(entries.len(), 0.0);
        model.jacobian_sparse(t, x, z, modes, &mut self.sparse_vals)
    }

    /// Forward differences of `[f; g]` at `(t, y)`, one column at a time
    /// (a colouring would do several at once), increments scaled by the
    /// error weights (`winv` holds their reciprocals): `store(j, f(y + δ e_j),
    /// f(y), δ)` for each column `j`; nothing where `f(y)` is not finite.
    #[allow(clippy::too_many_arguments)]
    fn forward_differences<M: Model>(
        &mut self,
        model: &M,
        modes: &[bool],
        t: f64,
        y: &[f64],
        winv: &[f64],
        stats: &mut Stats,
        mut store: impl FnMut(usize, &[f64], &[f64], f64),
    ) {
        let mut bad = 0;
        let ybuf = &mut self.yfd;
        ybuf.copy_from_slice(y);
        stats.f_evals_jacobian += 1;
        if !eval_checked(model, modes, t, ybuf, &mut self.fbase, &mut bad) {
            return;
        }
        for j in 0..y.len() {
            let yj = ybuf[j];
            let inc = perturb(&mut ybuf[j], winv[j]);
            eval_checked(model, modes, t, ybuf, &mut self.fpert, &mut bad);
            stats.f_evals_jacobian += 1;
            store(j, &self.fpert, &self.fbase, inc);
            ybuf[j] = yj;
        }
    }

    /// The Jacobian `∂[f; g]/∂y` at `(t, y)` into `vals`, the slots of the
    /// sparse `pattern` (`slots`: the slot of each entry of the model's
    /// pattern): the model's sparse one if `analytic`, else forward
    /// differences column by column, read at the pattern's rows. Counts into
    /// `stats`.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_sparse<M: Model>(
        &mut self,
        model: &M,
        modes: &[bool],
        analytic: bool,
        t: f64,
        y: &[f64],
        winv: &[f64],
        (pattern, slots): (&crate::solver::sparse::Pattern, &[usize]),
        vals: &mut [f64],
        stats: &mut Stats,
    ) {
        stats.jac_evals += 1;
        vals.fill(0.0);
        let n = model.n_states();
        let (x, z) = y.split_at(n);
        if analytic && self.model_sparse(model, modes, t, x, z) {
            for (&slot, &value) in slots.iter().zip(&self.sparse_vals) {
                if let Some(dst) = vals.get_mut(slot) {
                    *dst += value;
                }
            }
            return;
        }
        let rows = pattern.rows();
        self.forward_differences(model, modes, t, y, winv, stats, |j, fpert, fbase, inc| {
            for k in pattern.column(j) {
                vals[k] = (fpert[rows[k]] - fbase[rows[k]]) / inc;
            }
        });
    }
}

/// Perturb `y` for a forward difference (the increment scaled by the
/// error weight, whose reciprocal is `winv`); the increment as represented.
fn perturb(y: &mut f64, winv: f64) -> f64 {
    let srur = f64::EPSILON.sqrt();
    let y0 = *y;
    *y = y0 + srur * y0.abs().max(1e-3 / winv).max(1e-10 * srur);
    *y - y0
}

/// A Jacobian `∂[f; g]/∂[x; z]`, dense or on a sparse pattern.
#[derive(Clone, Copy)]
pub enum JacobianRef<'a> {
    Dense(&'a DMatrix<f64>),
    /// the values in the slots of the pattern
    Sparse(&'a crate::solver::sparse::Pattern, &'a [f64]),
}

/// Initial step size for a start at `(t, y)` towards `t_end` (Hairer,
/// Nørsett & Wanner's algorithm on the differential unknowns, for order 1),
/// bounded by `max_step` and the distance to `t_end`. `weights` are
/// `rtol·|y| + atol`. Counts its two evaluations into `stats`.
#[allow(clippy::too_many_arguments)]
pub fn initial_step<M: Model>(
    model: &M,
    modes: &[bool],
    weights: &[f64],
    max_step: f64,
    t: f64,
    y: &[f64],
    t_end: f64,
    stats: &mut Stats,
) -> f64 {
    let nn = y.len();
    let n = model.n_states();
    let w = weights;
    let span = (t_end - t).abs();
    let mut f0 = vec![0.0; nn];
    let mut bad = 0;
    stats.f_evals += 1;
    if !eval_checked(model, modes, t, y, &mut f0, &mut bad) || n == 0 {
        return (1e-6 * span).min(max_step);
    }
    let d0 = wrms(&y[..n], &w[..n]);
    let d1 = wrms(&f0[..n], &w[..n]);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let h0 = h0.min(span).min(max_step);
    let mut y1 = y.to_vec();
    for i in 0..n {
        y1[i] += h0 * f0[i];
    }
    let mut f1 = vec![0.0; nn];
    stats.f_evals += 1;
    let d2 = if eval_checked(model, modes, t + h0, &y1, &mut f1, &mut bad) {
        let diff: Vec<f64> = (0..n).map(|i| f1[i] - f0[i]).collect();
        wrms(&diff, &w[..n]) / h0
    } else {
        f64::INFINITY
    };
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).sqrt()
    };
    let h = (100.0 * h0).min(h1).min(span).min(max_step);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        (1e-6 * span).min(max_step)
    }
}

/// The derivative of the algebraic unknowns, `z' = −g_z⁻¹ (g_x·x' + g_t)`,
/// from the total derivative of `0 = g(t, x, z)` along the solution, with
/// `[f; g]` at `(t, y)` in `fg` (`x' = f`), the Jacobian `jac` of `[f; g]` by `[x; z]` at
/// `(t, y)` and `g_t` by a forward difference in `t`. A multistep method
/// needs it in its starting history: with `z' = 0` the predictor is only
/// of order 0 in `z`, and an algebraic unknown that moves from `t0` on (a
/// flow through a chain of orifices from rest) fails the first error
/// tests however small the step (IDA computes `z'` at `t0` for the same
/// reason, `IDACalcIC`). `None` where `g_z` is singular or a value is not
/// finite.
pub fn algebraic_rate<M: Model>(
    model: &M,
    modes: &[bool],
    t: f64,
    y: &[f64],
    fg: &[f64],
    jac: JacobianRef,
    h: f64,
) -> Option<Vec<f64>> {
    let n = model.n_states();
    let nz = model.n_algebraic();
    if nz == 0 {
        return Some(Vec::new());
    }
    let (x, z) = y.split_at(n);
    let (dx, g0) = fg.split_at(n);
    let (mut f1, mut g1) = (vec![0.0; n], vec![0.0; nz]);
    let dt = 1e-7 * t.abs().max(h.abs()).max(f64::MIN_POSITIVE.sqrt());
    model.eval(t + dt, x, z, modes, &mut f1, &mut g1);
    // rhs = −(g_t + g_x·x')
    let mut rhs: Vec<f64> = (0..nz).map(|i| -(g1[i] - g0[i]) / dt).collect();
    let zp: Vec<f64> = match jac {
        JacobianRef::Dense(jac) => {
            for (i, r) in rhs.iter_mut().enumerate() {
                for (j, dxj) in dx.iter().enumerate().take(n) {
                    *r -= jac[(n + i, j)] * dxj;
                }
            }
            let gz = jac.view((n, n), (nz, nz)).into_owned();
            let zp = gz.lu().solve(&nalgebra::DVector::from_vec(rhs))?;
            zp.iter().copied().collect()
        }
        JacobianRef::Sparse(pattern, vals) => {
            // g_x·x' from the columns of x, and g_z as a sparse matrix of its own
            let rows = pattern.rows();
            let mut gz = Vec::new();
            #[allow(clippy::needless_range_loop)] // (j indexes dx for j < n only)
            for j in 0..n + nz {
                for k in pattern.column(j) {
                    let i = rows[k];
                    if i < n {
                        continue;
                    }
                    if j < n {
                        rhs[i - n] -= vals[k] * dx[j];
                    } else {
                        gz.push((i - n, j - n, vals[k]));
                    }
                }
            }
            let entries: Vec<(usize, usize)> = gz.iter().map(|&(i, j, _)| (i, j)).collect();
            let (p, slots) = crate::solver::sparse::Pattern::with_diagonal(nz, &entries);
            let mut values = vec![0.0; p.nnz()];
            for (&slot, &(_, _, v)) in slots.iter().zip(&gz) {
                values[slot] += v;
            }
            let mut lu = crate::solver::sparse::SparseLu::new(&p);
            lu.factor(&values).ok()?;
            lu.solve_in_place(&mut rhs);
            rhs
        }
    };
    zp.iter().all(|v| v.is_finite()).then_some(zp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_step_lands_on_the_stop_time() {
        // far from the stop: unchanged, or capped by max_step
        assert_eq!(clip_step(0.1, 1.0, 0.0, 10.0, true), (0.1, false));
        assert_eq!(clip_step(2.0, 0.5, 0.0, 10.0, true), (0.5, false));
        // within 25 %: stretched onto the stop
        assert_eq!(clip_step(0.9, 10.0, 0.0, 1.0, true), (1.0, true));
        // but never beyond max_step
        assert_eq!(clip_step(0.3, 0.3, 0.0, 0.372, true), (0.186, false));
        // past the stop: cut
        assert_eq!(clip_step(5.0, 10.0, 0.0, 1.0, true), (1.0, true));
        // no sliver: half the remainder
        assert_eq!(clip_step(0.6, 10.0, 0.0, 1.0, true), (0.5, false));
        // no stretch: a step of 0.9 towards 1 is halved remainder instead
        assert_eq!(clip_step(0.9, 10.0, 0.0, 1.0, false), (0.5, false));
    }
}
