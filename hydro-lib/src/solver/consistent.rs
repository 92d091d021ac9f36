//! Consistent algebraic unknowns: `g(t, x, z) = 0` solved for `z` (with the
//! initial equations at the start), by damped Newton.

use nalgebra::DMatrix;

use super::linear::DenseLu;
use super::newton::{damped_newton, DampedOutcome};
use super::{SolverError, SolverOptions, Stats};
use crate::model::{unknown_name, Model};

/// Solve `g(t, x, z) = 0` for `z` (damped Newton), `x` fixed, `y = [x; z]`;
/// with `initial` (at t0), solve the model's initial equations together with
/// it, for `z` and the states [`Model::initial_unknowns`] as well.
#[allow(clippy::too_many_arguments)]
pub(super) fn consistent_z<M: Model>(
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
    let tol = |c: usize| (opts.rtol.get(c), opts.atol.get(c));
    consistent_z_with(model, t, h, y, modes, &tol, analytic, initial, stats)
}

/// [`consistent_z`] with the tolerances `(rtol, atol)` of unknown `c` from
/// `tol` (a method's own, scaled by the nominal values).
#[allow(clippy::too_many_arguments)]
pub(super) fn consistent_z_with<M: Model>(
    model: &M,
    t: f64,
    h: f64,
    y: &mut [f64],
    modes: &[bool],
    tol: &dyn Fn(usize) -> (f64, f64),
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
        .map(|(&c, v)| {
            let (rt, at) = tol(c);
            rt * v.abs().max(1e-300) + at
        })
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
