//! Nonlinear solvers: the modified Newton iteration of the BDF corrector
//! (CVODE's convergence-rate test) and the damped Newton method for
//! consistent initialization.

use nalgebra::{DMatrix, DVector};

use super::linear::LinearSolver;
use super::wrms;

/// Result of a corrector iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NewtonOutcome {
    /// converged after this many iterations
    Converged(usize),
    /// the iteration diverged or was too slow (iterations spent)
    Diverged(usize),
    /// the residual was not finite (iterations spent, component)
    NonFinite(usize, usize),
}

/// Settings of the corrector iteration.
#[derive(Debug, Clone, Copy)]
pub struct NewtonSettings {
    /// largest number of iterations per attempt
    pub max_iters: usize,
    /// tolerance on the (rate-scaled) WRMS norm of the correction
    pub tol: f64,
    /// divergence: a correction larger than `div_ratio` times the previous
    pub div_ratio: f64,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            max_iters: 4,
            tol: 0.2,
            div_ratio: 2.0,
        }
    }
}

/// Modified Newton iteration with a convergence-rate test.
///
/// Solves for the correction `d` in `y = y_pred + d`. On entry `y` holds the
/// prediction and `d` is zero. Each iteration evaluates
/// `residual(y, d, b)` (the right-hand side of the linear system, `false`
/// if non-finite, with the index of the offending component in `bad`),
/// solves with the factored iteration matrix, scales the first `n_scaled`
/// components of the solution by `scaling` (CVODE's correction for a stale
/// `h·γ` in the factorization), and adds it to `y` and `d`.
///
/// Convergence is declared when `‖δ‖·min(1, rate) ≤ tol`, where `rate` is
/// the estimated contraction rate carried across steps in `rate` (reset to 1
/// by the caller after a new factorization). `worst` gets the component with
/// the largest weighted correction of the last iteration. `winv` holds the
/// reciprocals of the error weights (the norm multiplies instead of dividing).
#[allow(clippy::too_many_arguments)]
pub fn corrector<L: LinearSolver>(
    settings: &NewtonSettings,
    ls: &L,
    y: &mut [f64],
    d: &mut [f64],
    winv: &[f64],
    n_scaled: usize,
    scaling: f64,
    rate: &mut f64,
    b: &mut DVector<f64>,
    worst: &mut usize,
    mut residual: impl FnMut(&[f64], &[f64], &mut [f64], &mut usize) -> bool,
) -> NewtonOutcome {
    let mut old_norm = 0.0;
    for m in 0..settings.max_iters {
        let mut bad = 0;
        if !residual(y, d, b.as_mut_slice(), &mut bad) {
            return NewtonOutcome::NonFinite(m + 1, bad);
        }
        ls.solve_in_place(b);
        let bs = b.as_mut_slice();
        if scaling != 1.0 {
            for v in bs.iter_mut().take(n_scaled) {
                *v *= scaling;
            }
        }
        // one pass: the norm, the worst component, the update
        let mut sum = 0.0;
        let mut wmax = -1.0;
        let mut imax = 0;
        for (i, (((v, wi), yi), di)) in bs
            .iter()
            .zip(winv)
            .zip(y.iter_mut())
            .zip(d.iter_mut())
            .enumerate()
        {
            let q = v * wi;
            sum += q * q;
            let a = q.abs();
            if a > wmax {
                wmax = a;
                imax = i;
            }
            *yi += v;
            *di += v;
        }
        if !sum.is_finite() {
            if let Some(k) = bs.iter().position(|v| !v.is_finite()) {
                return NewtonOutcome::NonFinite(m + 1, k);
            }
        }
        *worst = imax;
        let norm = if bs.is_empty() {
            0.0
        } else {
            (sum / bs.len() as f64).sqrt()
        };
        if m > 0 {
            *rate = (0.3 * *rate).max(norm / old_norm);
        }
        let dcon = norm * rate.min(1.0);
        if dcon <= settings.tol || norm == 0.0 {
            return NewtonOutcome::Converged(m + 1);
        }
        if m > 0 && norm > settings.div_ratio * old_norm {
            return NewtonOutcome::Diverged(m + 1);
        }
        old_norm = norm;
    }
    NewtonOutcome::Diverged(settings.max_iters)
}

/// Result of [`damped_newton`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampedOutcome {
    /// converged after this many iterations
    Converged(usize),
    /// failed; the largest residual left and its component
    Failed {
        /// largest |residual|
        residual: f64,
        /// its component
        index: usize,
    },
}

/// Damped Newton method for `r(u) = 0` (used for the algebraic unknowns
/// at the start and after events).
///
/// `residual(u, r)` evaluates the residual (`false` if non-finite),
/// `jacobian(u, J)` the Jacobian. Steps are halved (down to 1/1024) until the
/// 2-norm of the residual decreases. Converged when the WRMS norm (weights
/// `w`) of the full Newton step is at most `tol`.
#[allow(clippy::too_many_arguments)]
pub fn damped_newton<L: LinearSolver>(
    u: &mut [f64],
    w: &[f64],
    tol: f64,
    max_iters: usize,
    ls: &mut L,
    jac: &mut DMatrix<f64>,
    mut residual: impl FnMut(&[f64], &mut [f64]) -> bool,
    mut jacobian: impl FnMut(&[f64], &mut DMatrix<f64>),
) -> DampedOutcome {
    let n = u.len();
    let mut r = vec![0.0; n];
    let mut trial = vec![0.0; n];
    let mut rt = vec![0.0; n];
    let mut step = DVector::<f64>::zeros(n);
    let worst = |r: &[f64]| {
        let mut best = (0.0, 0);
        for (i, v) in r.iter().enumerate() {
            let a = if v.is_finite() {
                v.abs()
            } else {
                f64::INFINITY
            };
            if a > best.0 || i == 0 {
                best = (a, i);
            }
        }
        best
    };
    if !residual(u, &mut r) {
        let (residual, index) = worst(&r);
        return DampedOutcome::Failed { residual, index };
    }
    for it in 0..max_iters {
        jacobian(u, jac);
        if ls.factor(jac).is_err() {
            let (residual, index) = worst(&r);
            return DampedOutcome::Failed { residual, index };
        }
        for i in 0..n {
            step[i] = -r[i];
        }
        ls.solve_in_place(&mut step);
        let snorm = wrms(step.as_slice(), w);
        if !snorm.is_finite() {
            let (residual, index) = worst(&r);
            return DampedOutcome::Failed { residual, index };
        }
        let r0 = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut lambda = 1.0;
        let mut accepted = false;
        for _ in 0..11 {
            for i in 0..n {
                trial[i] = u[i] + lambda * step[i];
            }
            if residual(&trial, &mut rt) {
                let r1 = rt.iter().map(|v| v * v).sum::<f64>().sqrt();
                if r1 <= (1.0 - 1e-4 * lambda) * r0 || r1 == 0.0 || snorm * lambda <= tol {
                    accepted = true;
                    break;
                }
            }
            lambda *= 0.5;
        }
        if !accepted {
            let (residual, index) = worst(&r);
            return DampedOutcome::Failed { residual, index };
        }
        u.copy_from_slice(&trial);
        r.copy_from_slice(&rt);
        if snorm <= tol {
            return DampedOutcome::Converged(it + 1);
        }
    }
    let (residual, index) = worst(&r);
    DampedOutcome::Failed { residual, index }
}
