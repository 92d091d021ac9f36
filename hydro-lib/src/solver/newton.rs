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
/// `residual(y, d, b)` (the right-hand side of the linear system), solves
/// with the factored iteration matrix, scales the first `n_scaled`
/// components of the solution by `scaling` (CVODE's correction for a stale
/// `h·γ` in the factorization), and adds it to `y` and `d`.
///
/// Convergence is declared when `‖δ‖·min(1, rate) ≤ tol`, where `rate` is
/// the estimated contraction rate carried across steps in `rate` (reset to 1
/// by the caller after a new factorization). `winv` holds the reciprocals of
/// the error weights (the norm multiplies instead of dividing).
///
/// A non-finite residual is not tested for on its own: it makes the
/// solution, and so the norm, non-finite, which ends the attempt with
/// [`NewtonOutcome::NonFinite`] naming the first non-finite component of
/// the correction (the caller, which has the residual, may name a better
/// one); `y` and `d` are then garbage. When the iteration fails, `worst`
/// gets the component with the largest weighted correction of the last
/// iteration; on success it is left alone (the error test that follows
/// finds its own). The per-component bookkeeping is kept off the hot path:
/// at the sizes of lumped models it cost as much as the arithmetic.
#[allow(clippy::too_many_arguments)]
pub fn corrector(
    settings: &NewtonSettings,
    solve: impl Fn(&mut DVector<f64>),
    y: &mut [f64],
    d: &mut [f64],
    winv: &[f64],
    n_scaled: usize,
    scaling: f64,
    rate: &mut f64,
    b: &mut DVector<f64>,
    worst: &mut usize,
    mut residual: impl FnMut(&[f64], &[f64], &mut [f64]),
) -> NewtonOutcome {
    let len = b.len();
    let (y, d, winv) = (&mut y[..len], &mut d[..len], &winv[..len]);
    let n_scaled = n_scaled.min(len);
    let mut old_norm = 0.0;
    for m in 0..settings.max_iters {
        residual(y, d, b.as_mut_slice());
        solve(b);
        let bs = b.as_mut_slice();
        // y += δ, d += δ and Σ (δ·w)², with δ scaled in its first part
        // (multiplying by 1 is exact, so an unscaled iteration is unchanged)
        let mut sum = 0.0;
        for i in 0..n_scaled {
            let v = bs[i] * scaling;
            let q = v * winv[i];
            sum += q * q;
            y[i] += v;
            d[i] += v;
        }
        for i in n_scaled..len {
            let v = bs[i];
            let q = v * winv[i];
            sum += q * q;
            y[i] += v;
            d[i] += v;
        }
        if !sum.is_finite() {
            if let Some(k) = bs.iter().position(|v| !v.is_finite()) {
                *worst = k;
                return NewtonOutcome::NonFinite(m + 1, k);
            }
        }
        let norm = if len == 0 {
            0.0
        } else {
            (sum / len as f64).sqrt()
        };
        if m > 0 {
            *rate = (0.3 * *rate).max(norm / old_norm);
        }
        let dcon = norm * rate.min(1.0);
        if dcon <= settings.tol || norm == 0.0 {
            return NewtonOutcome::Converged(m + 1);
        }
        if m > 0 && norm > settings.div_ratio * old_norm {
            *worst = largest_weighted(bs, winv, n_scaled, scaling).unwrap_or(0);
            return NewtonOutcome::Diverged(m + 1);
        }
        old_norm = norm;
    }
    *worst = largest_weighted(b.as_slice(), winv, n_scaled, scaling).unwrap_or(0);
    NewtonOutcome::Diverged(settings.max_iters)
}

/// Index of the first largest `|δ_i·w_i|` (δ scaled by `scaling` in its
/// first `n_scaled`), `None` when no product is a number.
pub(super) fn largest_weighted(
    delta: &[f64],
    winv: &[f64],
    n_scaled: usize,
    scaling: f64,
) -> Option<usize> {
    let mut best = (-1.0, None);
    for (i, (v, w)) in delta.iter().zip(winv).enumerate() {
        let s = if i < n_scaled { scaling } else { 1.0 };
        let a = (v * s * w).abs();
        if a > best.0 {
            best = (a, Some(i));
        }
    }
    best.1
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
