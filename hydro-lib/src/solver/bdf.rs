//! The variable-order, variable-step BDF/NDF integrator.
//!
//! Formulation: the quasi-constant step size implementation in backward
//! differences of Shampine & Reichelt, "The MATLAB ODE Suite" (SIAM J. Sci.
//! Comput. 18, 1997), as used by `ode15s` (NDF) and SciPy's `BDF`. The
//! history is the table of backward differences `D[0..=k+2]` of the solution
//! at equally spaced points; a step size change rescales the table by the
//! matrices `R(ρ)·U` of that paper. The corrector is solved by a modified
//! Newton iteration with CVODE's convergence-rate test (rate carried across
//! steps), Jacobian reuse (re-evaluated after convergence trouble or every
//! 50 steps) and LU reuse (refactored when `h/α` moved by more than 30 % or
//! every 20 steps, with CVODE's `2/(1+γ_ratio)` correction in between).
//!
//! Semi-explicit DAEs `x' = f, 0 = g` go through the same machinery with the
//! mass matrix `diag(I, 0)`: the algebraic rows of the Newton system are
//! `∂g/∂y · δ = −g`, and the algebraic unknowns take part in prediction,
//! error test and interpolation like the states (as in `ode15s`/DASSL).
//! A start or restart loads `z' = −g_z⁻¹(g_x·f + g_t)` into the history
//! (as `IDACalcIC` gives IDA), so that the first predictor is of order 1 in
//! `z` as in `x`; after three error-test failures of one step, or four
//! convergence failures, a DAE's `z` is projected back onto `g = 0` by the
//! damped Newton method of consistent initialization (with its line search)
//! before the restart at order 1: the accepted `z` may be off the
//! constraint by more than the corrector's tolerance, which a convergence
//! rate carried over from earlier steps let through, and no step size
//! passes then (the transistor amplifier at rtol 1e-8 failed the error
//! test so at h = 2.6e-11; a rectifier with a diode of Vt = 5 mV failed to
//! converge at h = 6e-10). Measured and not kept: halving a correction in
//! the corrector when the next one grows (never helped on the rectifier,
//! the amplifier or Fig16, and cost Fig16 10 % more steps where it acted on
//! every growth), and a new Jacobian after every slowly converging step
//! (more steps and Jacobians on the rectifier, the amplifier and
//! Fig16Rigid).
//!
//! Safeguards: bounded step growth (at most `max_step_growth`, 10 by
//! default; no change below a 20 % gain), no order change before `k + 1`
//! steps at constant step, the new step size and a lower order judged by
//! the largest error estimates of the last `k + 1` steps at that step (not
//! the last one alone), an order increase only for a clearly longer step (the higher
//! order's estimate counts double) and taken back if the first step at the
//! new order fails the error test, step reduction by at least 0.2 after an
//! error test failure, at most 0.5 after two, and after three a restart at
//! order 1 with the derivative reloaded from `f` (as CVODE); a convergence
//! failure first re-evaluates a stale Jacobian, then quarters the step;
//! non-finite values count as convergence failures.
//!
//! Findings on the lifting system (the paper's Fig16, with a lightly
//! damped spool mode near 1 kHz, λ ≈ −1.2e3 ± 7.4e3i s⁻¹, see the solver
//! benchmark):
//! * the Newton tolerance matters more than anything else: with CVODE's
//!   loose 0.1–0.2 (in units of the error tolerance) the corrector's
//!   residual keeps exciting the spool mode, the high orders (not A-stable
//!   near the imaginary axis) then fail the error test over and over; at
//!   0.02 (the default) the same run needs about 35 % fewer steps and
//!   reaches a smaller error, for a few more f evaluations;
//! * NDF (the default) needs fewer steps than BDF at equal error there;
//! * at tight tolerances the step settles where `hλ ≈ −0.2 ± 1.3i`, outside
//!   the stability regions of orders 4–5 and at the edge of NDF3's: the
//!   mode is not in the exact solution but lives on, barely damped, in the
//!   numerical one, and the error estimates scatter by a factor of ten or
//!   more from one step to the next, hence the step size and the order
//!   decrease from the largest of the last `k + 1` estimates.
//!
//! Stability limit detection (`stability_limit_detection`, off by default)
//! follows Hindmarsh's STALD (CVODE's `cvSLdet`, first case only): at
//! orders 3 and above, when the weighted norms of the differences of orders k-1..k+1 all
//! grow by one consistent factor |ρ| > 0.98 per step over five steps, with
//! successive orders of one size (a single mode, not the smooth solution),
//! the step is at the stability boundary of the order; the order is lowered
//! and capped for 300 steps. On Fig16 it cuts steps and rejections (rtol
//! 1e-6: 8.2k steps and 1.0k rejections instead of 9.5k and 1.6k) but the
//! achieved error grows (1.6e-3 instead of 5.3e-4 of range; at 1e-4 0.20
//! instead of 0.027), so it is not on by default; at 1e-8 it never fires.
//!
//! Why Fig16 near rtol 1e-8 is stability-bound (measured, none kept): the
//! spool mode lies 81° from the negative real axis. Per step at the settled
//! `h ≈ 1.8e-4`, NDF3 (stable to 80°) leaves it amplified by 0.994 and BDF3
//! (86°) by 0.94; the exact factor is 0.81, and orders 4 and 5 exceed 1.
//! BDF at order 3 only (κ₃ = 0, NDF elsewhere) cuts the achieved error at
//! rtol 1e-8 seventeen-fold (7.6e-7 against 1.3e-5). The order selection then moves to
//! NDF4 and sits on its stability limit, so runs take about 31k steps at every rtol
//! from 1e-6 to 1e-8. κ₃ = −0.04, κ₃ = κ₄ = 0, a stronger or weaker order-up bias,
//! safety factors 0.6–1.0, growth thresholds 1.1–1.5 and Newton tolerances
//! 0.005–0.03 all need 27.6k–30k steps at an achieved error of 1e-5. The step count
//! there is a property of the BDF family on this mode, not of the controller's tuning.
//! Radau IIA ([`super::radau`], L-stable at order 5) has no such limit: at an
//! achieved error of 1e-5 it takes 2.9k steps.

#![allow(clippy::needless_range_loop)] // index loops over small numeric arrays

use nalgebra::{DMatrix, DVector};

use super::consistent::consistent_z_with;

/// Convergence failures of one step after which a DAE's algebraic unknowns
/// are projected back onto `g = 0` (the error test's counterpart is three
/// failures, CVODE's restart at order 1).
const REPROJECT_AFTER: usize = 4;
use super::linear::{DenseLu, LinearSolver};
use super::newton::{corrector, largest_weighted, NewtonOutcome, NewtonSettings};
use super::sparse::{Pattern, SparseLu, SPARSE_MIN};
use super::stepper::{
    algebraic_rate, checked_tolerances, clip_step, eval_checked, initial_step, min_step, Failure,
    JacobianRef, JacobianWork, Stepper,
};
use super::LinearSolverKind;
use super::{Method, SolverError, SolverOptions, Stats};
use crate::model::{unknown_name, Model};

/// Highest order.
pub const MAX_ORDER: usize = 5;
const ROWS: usize = MAX_ORDER + 3;
const NDF_KAPPA: [f64; 6] = [0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0];
const MAX_FACTOR: f64 = 10.0;
const MIN_FACTOR: f64 = 0.2;
/// The error estimate of order `k+1` is inflated by this factor before the
/// orders are compared, so that the order goes up only when the higher one
/// promises a clearly longer step (12 % at order 4). CVODE and `ode15s` bias
/// the choice the same way (their 1.4 against 1.2 for the current order);
/// this one is stronger for hydraulic circuits, where the higher order is
/// the one that meets the stability limit of a lightly damped mode: on the
/// paper's Fig16 it takes 18 % fewer instructions at equal achieved error
/// near rtol 1e-4 (−2 % near 1e-6, +2 % near 1e-8, within the spread of the
/// step sequences), the test set keeping its accuracy within ±10 % of the
/// f evaluations.
const ORDER_UP_BIAS: f64 = 2.0;
/// CVODE's DGMAX: refactor when `c` moved by more than this fraction
const DGMAX: f64 = 0.3;
/// CVODE's MSBP: refactor at least every this many steps
const MSBP: usize = 20;
/// accepted steps after which a lowered order cap is raised again
const STALD_RELAX: usize = 300;
/// steps of history the stability limit detection looks at
const SLD_WINDOW: usize = 5;
/// a characteristic root of modulus above this is at the stability limit
const SLD_RRCUT: f64 = 0.98;
/// a step increase smaller than this is not worth a change
const GROW_THRESHOLD: f64 = 1.2;
/// after a successful step, shrink only below this factor
const SHRINK_THRESHOLD: f64 = 1.0;
/// CVODE's MSBJ: re-evaluate the Jacobian at least every this many steps
const MSBJ: usize = 50;

/// A matrix of the difference table's rescaling.
type Mat = [[f64; MAX_ORDER + 1]; MAX_ORDER + 1];

/// `R(order, factor)` of Shampine & Reichelt, `(order+1) × (order+1)`.
#[inline(always)]
fn compute_r(order: usize, factor: f64) -> Mat {
    let mut m = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for v in m[0].iter_mut().take(order + 1) {
        *v = 1.0;
    }
    for (i, row) in m.iter_mut().enumerate().take(order + 1).skip(1) {
        let inv_i = 1.0 / i as f64;
        for (j, v) in row.iter_mut().enumerate().take(order + 1).skip(1) {
            *v = (i as f64 - 1.0 - factor * j as f64) * inv_i;
        }
    }
    // cumulative product down the columns
    for i in 1..=order {
        for j in 0..=order {
            m[i][j] *= m[i - 1][j];
        }
    }
    m
}

/// Rescale the difference table `d` (rows of `nn`) of order `K` for a step
/// size changed by `factor`: `D_new[i] = Σ_j (R·U)[j][i] D[j]` with
/// `R = R(K, factor)` and `U = R(K, 1)`, in place. The loop bounds over the
/// orders are constants, so those loops unroll (the generic iterator loops
/// were most of the cost of a step size change).
#[inline(always)]
fn rescale<const K: usize>(d: &mut [f64], nn: usize, factor: f64, u: &Mat) {
    // R(K, factor): R[0][j] = 1, R[i][j] = Π_{m≤i} (m - 1 - factor·j) / m
    let mut r = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for j in 0..=K {
        r[0][j] = 1.0;
    }
    for i in 1..=K {
        let inv_i = 1.0 / i as f64;
        for j in 1..=K {
            r[i][j] = r[i - 1][j] * ((i as f64 - 1.0 - factor * j as f64) * inv_i);
        }
    }
    let mut ru = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for i in 0..=K {
        for j in 0..=K {
            let mut s = 0.0;
            for l in 0..=K {
                s += r[i][l] * u[l][j];
            }
            ru[i][j] = s;
        }
    }
    // element by element: the K+1 differences of one unknown are loaded
    // once and their combinations written back in place (no temporary
    // table; the sums run over j in the same order as row by row, so the
    // result is the same to the bit)
    let d = &mut d[..(K + 1) * nn];
    for e in 0..nn {
        let mut col = [0.0; MAX_ORDER + 1];
        for j in 0..=K {
            col[j] = d[j * nn + e];
        }
        for i in 0..=K {
            let mut s = ru[0][i] * col[0];
            for j in 1..=K {
                s += ru[j][i] * col[j];
            }
            d[i * nn + e] = s;
        }
    }
}

/// The predictor `y_pred = Σ_{j≤K} D[j]`, `ψ = Σ_{1≤j≤K} g[j]·D[j]` and the
/// reciprocal weights `1/(rtol·|D[0]| + atol)`, element by element (the K
/// differences of one unknown in registers; the sums run over j in order).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn predict<const K: usize>(
    d: &[f64],
    nn: usize,
    g: &[f64; MAX_ORDER + 1],
    rtol: &[f64],
    atol: &[f64],
    y_pred: &mut [f64],
    psi: &mut [f64],
    winv: &mut [f64],
) {
    let d = &d[..(K + 1) * nn];
    let (rtol, atol) = (&rtol[..nn], &atol[..nn]);
    let (y_pred, psi, winv) = (&mut y_pred[..nn], &mut psi[..nn], &mut winv[..nn]);
    for e in 0..nn {
        let d0 = d[e];
        let mut y = d0;
        let mut s = 0.0;
        for j in 1..=K {
            let v = d[j * nn + e];
            y += v;
            s += g[j] * v;
        }
        y_pred[e] = y;
        psi[e] = s;
        winv[e] = 1.0 / (rtol[e] * d0.abs() + atol[e]);
    }
}

/// The Jacobian and the iteration matrix of a large model, on the Jacobian's
/// pattern plus the diagonal (see [`super::sparse`]).
#[derive(Debug)]
struct SparseIter {
    pattern: Pattern,
    /// the slot of each entry of the model's Jacobian pattern
    slots: Vec<usize>,
    jac: Vec<f64>,
    iter: Vec<f64>,
    lu: SparseLu,
}

impl SparseIter {
    /// The sparse matrices of `model`, if the options and its size ask for
    /// them.
    fn choose<M: Model>(
        model: &M,
        opts: &SolverOptions,
    ) -> Result<Option<SparseIter>, SolverError> {
        let nn = model.n_states() + model.n_algebraic();
        let entries = model.jacobian_pattern();
        let wanted = match opts.linear_solver {
            LinearSolverKind::Dense => false,
            LinearSolverKind::Sparse => true,
            // (without an analytic Jacobian, finite differences fill the
            // pattern as they would fill the dense matrix)
            LinearSolverKind::Auto => nn >= SPARSE_MIN && !entries.is_empty(),
        };
        if !wanted {
            return Ok(None);
        }
        if entries.is_empty() && nn > 0 {
            return Err(SolverError::Invalid(
                "the sparse linear solver needs the model's Jacobian pattern, and this model has none".into(),
            ));
        }
        let (pattern, slots) = Pattern::with_diagonal(nn, entries);
        let nnz = pattern.nnz();
        let lu = SparseLu::new(&pattern);
        Ok(Some(SparseIter {
            pattern,
            slots,
            jac: vec![0.0; nnz],
            iter: vec![0.0; nnz],
            lu,
        }))
    }
}

/// The integrator state.
pub struct Bdf<'m, M: Model, L: LinearSolver = DenseLu> {
    model: &'m M,
    /// number of states
    pub n: usize,
    /// number of algebraic unknowns
    pub nz: usize,
    nn: usize,
    rtol: Vec<f64>,
    atol: Vec<f64>,
    max_order: usize,
    max_step: f64,
    max_failures: usize,
    analytic: bool,
    stald: bool,
    max_growth: f64,
    gamma: [f64; MAX_ORDER + 2],
    /// `U = R(k, 1)` of each order (constant)
    u_tables: [Mat; MAX_ORDER + 1],
    alpha: [f64; MAX_ORDER + 2],
    err_const: [f64; MAX_ORDER + 2],
    /// current time (end of the last accepted step)
    pub t: f64,
    /// step size for the next step
    pub h: f64,
    /// order for the next step
    pub order: usize,
    d: Vec<f64>,
    n_equal: usize,
    /// the mode vector (owned by the solver, read by the model)
    pub modes: Vec<bool>,
    /// the Jacobian and the iteration matrix, dense (empty where
    /// `sparse` holds them)
    jac: DMatrix<f64>,
    jac_fresh: bool,
    have_jac: bool,
    jac_age: usize,
    iter: DMatrix<f64>,
    lu: L,
    /// the sparse Jacobian, iteration matrix and LU of a large model
    sparse: Option<SparseIter>,
    lu_c: f64,
    lu_age: usize,
    rate: f64,
    /// reciprocals of the error weights `rtol·|y| + atol` at the start of
    /// the step (norms multiply by them instead of dividing)
    winv: Vec<f64>,
    y_pred: Vec<f64>,
    psi: Vec<f64>,
    dcor: Vec<f64>,
    ynew: Vec<f64>,
    fbuf: Vec<f64>,
    ytmp: Vec<f64>,
    jac_work: JacobianWork,
    rhs: DVector<f64>,
    newton: NewtonSettings,
    /// statistics
    pub stats: Stats,
    /// start of the last accepted step
    pub t_old: f64,
    /// step size of the last accepted step
    pub h_used: f64,
    /// order of the last accepted step
    pub k_used: usize,
    /// error estimates of the last accepted steps, newest first
    err_hist: [f64; MAX_ORDER + 1],
    /// the same for one order less
    err_hist_m: [f64; MAX_ORDER + 1],
    last_iters: usize,
    /// the unknown with the largest weighted error or correction of the
    /// last failed attempt (see [`Bdf::locate_worst`])
    pub worst: usize,
    /// skip the local error test (fixed-step use, e.g. convergence-order
    /// studies); the caller then chooses `h` and the order
    pub accept_all: bool,
    // stability limit detection (order capping heuristic)
    order_cap: usize,
    cap_steps: usize,
    /// stability limit detection: `ln ‖∇^j y‖` for `j = k-1, k, k+1` over
    /// the last accepted steps at order `sld_order`, newest first
    sld_hist: [[f64; 3]; SLD_WINDOW],
    sld_len: usize,
    sld_order: usize,
    /// steps the order was lowered by the stability limit detection
    pub stald_reductions: usize,
}

impl<'m, M: Model> Bdf<'m, M, DenseLu> {
    /// An integrator with the dense LU.
    pub fn new(model: &'m M, opts: &SolverOptions) -> Result<Self, SolverError> {
        Self::with_linear_solver(model, opts, DenseLu::new())
    }
}

impl<'m, M: Model, L: LinearSolver> Bdf<'m, M, L> {
    /// An integrator with the given linear solver for the dense iteration
    /// matrix. From [`SPARSE_MIN`] unknowns on, `LinearSolverKind::Auto`
    /// (the default of [`SolverOptions::linear_solver`]) takes the sparse LU
    /// instead, and `lu` is not used: choose `LinearSolverKind::Dense` to
    /// have it used at any size.
    pub fn with_linear_solver(
        model: &'m M,
        opts: &SolverOptions,
        lu: L,
    ) -> Result<Self, SolverError> {
        let n = model.n_states();
        let nz = model.n_algebraic();
        let nn = n + nz;
        let (rtol, atol) = checked_tolerances(model, opts)?;
        if !(1..=MAX_ORDER).contains(&opts.max_order) {
            return Err(SolverError::Invalid(format!(
                "max_order must be in 1..=5, got {}",
                opts.max_order
            )));
        }
        let mut gamma = [0.0; MAX_ORDER + 2];
        let mut alpha = [0.0; MAX_ORDER + 2];
        let mut err_const = [0.0; MAX_ORDER + 2];
        for k in 1..=MAX_ORDER + 1 {
            gamma[k] = gamma[k - 1] + 1.0 / k as f64;
        }
        for k in 0..=MAX_ORDER + 1 {
            let kappa = match opts.method {
                Method::Ndf if k <= MAX_ORDER => NDF_KAPPA[k],
                _ => 0.0,
            };
            alpha[k] = (1.0 - kappa) * gamma[k];
            err_const[k] = kappa * gamma[k] + 1.0 / (k as f64 + 1.0);
        }
        let sparse = SparseIter::choose(model, opts)?;
        let dense_n = if sparse.is_some() { 0 } else { nn };
        let stats = Stats {
            sparse_nnz: sparse.as_ref().map_or(0, |s| s.pattern.nnz()),
            ..Stats::default()
        };
        Ok(Self {
            model,
            n,
            nz,
            nn,
            rtol,
            atol,
            max_order: opts.max_order,
            max_step: opts.max_step,
            max_failures: opts.max_failures.max(1),
            analytic: opts.analytic_jacobian,
            stald: opts.stability_limit_detection,
            max_growth: opts.max_step_growth.clamp(1.0, MAX_FACTOR),
            gamma,
            u_tables: std::array::from_fn(|k| compute_r(k, 1.0)),
            alpha,
            err_const,
            t: 0.0,
            h: 0.0,
            order: 1,
            d: vec![0.0; ROWS * nn],
            n_equal: 0,
            modes: vec![false; model.n_zero_crossings()],
            jac: DMatrix::zeros(dense_n, dense_n),
            jac_fresh: false,
            have_jac: false,
            jac_age: 0,
            iter: DMatrix::zeros(dense_n, dense_n),
            lu,
            sparse,
            lu_c: f64::NAN,
            lu_age: 0,
            rate: 1.0,
            winv: vec![1.0; nn],
            y_pred: vec![0.0; nn],
            psi: vec![0.0; nn],
            dcor: vec![0.0; nn],
            ynew: vec![0.0; nn],
            fbuf: vec![0.0; nn],
            ytmp: vec![0.0; nn],
            jac_work: JacobianWork::new(model),
            rhs: DVector::zeros(nn),
            newton: NewtonSettings {
                tol: if opts.newton_tol > 0.0 {
                    opts.newton_tol
                } else {
                    0.2
                },
                ..NewtonSettings::default()
            },
            stats,
            t_old: 0.0,
            h_used: 0.0,
            k_used: 1,
            err_hist: [0.0; MAX_ORDER + 1],
            err_hist_m: [0.0; MAX_ORDER + 1],
            last_iters: 1,
            worst: 0,
            accept_all: false,
            order_cap: opts.max_order,
            cap_steps: 0,
            sld_hist: [[0.0; 3]; SLD_WINDOW],
            sld_len: 0,
            sld_order: 0,
            stald_reductions: 0,
        })
    }

    /// The model.
    pub fn model(&self) -> &'m M {
        self.model
    }

    /// Total number of unknowns `n + nz`.
    pub fn size(&self) -> usize {
        self.nn
    }

    /// The current solution `y = [x; z]` at [`Bdf::t`].
    pub fn y(&self) -> &[f64] {
        &self.d[..self.nn]
    }

    /// Error weights `rtol·|y| + atol` for `y`.
    pub fn weights(&self, y: &[f64], w: &mut [f64]) {
        for i in 0..self.nn {
            w[i] = self.rtol[i] * y[i].abs() + self.atol[i];
        }
    }

    /// Evaluate `[f; g]` at `(t, y)` into `out`; `false` (with the offending
    /// component in `bad`) if not finite.
    pub fn eval_into(&self, t: f64, y: &[f64], out: &mut [f64], bad: &mut usize) -> bool {
        eval_checked(self.model, &self.modes, t, y, out, bad)
    }

    /// Evaluate the Jacobian at `(t, D[0])` into `self.jac`.
    fn compute_jacobian(&mut self, t: f64) {
        let y = &self.d[..self.nn];
        match &mut self.sparse {
            Some(sp) => self.jac_work.evaluate_sparse(
                self.model,
                &self.modes,
                self.analytic,
                t,
                y,
                &self.winv,
                (&sp.pattern, &sp.slots),
                &mut sp.jac,
                &mut self.stats,
            ),
            None => self.jac_work.evaluate(
                self.model,
                &self.modes,
                self.analytic,
                t,
                y,
                &self.winv,
                &mut self.jac,
                &mut self.stats,
            ),
        }
    }

    /// Start (or restart after an event) at `(t, y)` with step `h` at order 1.
    pub fn restart(&mut self, t: f64, y: &[f64], h: f64) -> Result<(), SolverError> {
        let nn = self.nn;
        self.t = t;
        self.t_old = t;
        self.h = h;
        self.order = 1;
        self.n_equal = 0;
        self.d.fill(0.0);
        self.d[..nn].copy_from_slice(y);
        let mut bad = 0;
        let mut f = std::mem::take(&mut self.fbuf);
        let ok = self.eval_into(t, y, &mut f, &mut bad);
        self.stats.f_evals += 1;
        if !ok {
            self.fbuf = f;
            return Err(SolverError::NonFinite {
                t,
                h,
                variable: unknown_name(self.model, bad).to_string(),
            });
        }
        self.fbuf = f;
        self.jac_fresh = false;
        self.have_jac = false;
        self.lu_c = f64::NAN;
        self.load_first_difference(h);
        self.rate = 1.0;
        self.order_cap = self.max_order;
        self.cap_steps = 0;
        self.sld_len = 0;
        Ok(())
    }

    /// Start at `t` with the history of a run at constant step `h` and
    /// order `k`: `past[j]` is the solution at `t - j·h`, `j = 0..=k`
    /// (e.g. exact values, for convergence-order studies).
    pub fn set_history(&mut self, t: f64, h: f64, past: &[Vec<f64>]) {
        let nn = self.nn;
        let k = past.len().saturating_sub(1).clamp(1, MAX_ORDER);
        self.t = t;
        self.t_old = t;
        self.h = h;
        self.order = k;
        self.n_equal = 0;
        self.d.fill(0.0);
        // backward differences ∇^j y_n
        let mut cur: Vec<Vec<f64>> = past.iter().take(k + 1).cloned().collect();
        for j in 0..=k.min(cur.len() - 1) {
            self.d[j * nn..(j + 1) * nn].copy_from_slice(&cur[0]);
            let next: Vec<Vec<f64>> = cur
                .windows(2)
                .map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| a - b).collect())
                .collect();
            cur = next;
            if cur.is_empty() {
                break;
            }
        }
        self.jac_fresh = false;
        self.have_jac = false;
        self.lu_c = f64::NAN;
        self.rate = 1.0;
    }

    /// Initial step size for a start at `(t, y)` towards `t_end` (see
    /// [`initial_step`]).
    pub fn initial_step(&mut self, t: f64, y: &[f64], t_end: f64) -> f64 {
        let mut w = vec![0.0; self.nn];
        self.weights(y, &mut w);
        initial_step(
            self.model,
            &self.modes,
            &w,
            self.max_step,
            t,
            y,
            t_end,
            &mut self.stats,
        )
    }

    /// Rescale the difference table for the step size `h·factor`.
    fn change_d(&mut self, factor: f64) {
        if factor == 1.0 {
            return;
        }
        let k = self.order.min(MAX_ORDER);
        let nn = self.nn;
        let (u, d) = (&self.u_tables[k], &mut self.d[..]);
        match k {
            0 => {}
            1 => rescale::<1>(d, nn, factor, u),
            2 => rescale::<2>(d, nn, factor, u),
            3 => rescale::<3>(d, nn, factor, u),
            4 => rescale::<4>(d, nn, factor, u),
            _ => rescale::<5>(d, nn, factor, u),
        }
    }

    /// Set the step size for the next step (rescaling the history).
    pub fn set_step(&mut self, h: f64) {
        if h != self.h && self.h != 0.0 {
            let f = h / self.h;
            self.change_d(f);
            self.n_equal = 0;
        }
        self.h = h;
    }

    fn fail_error(&self, what: Failure, t: f64, failures: usize) -> SolverError {
        what.error(self.model, t, self.h, self.worst, failures)
    }

    /// Take one step, ending at or before `t_stop` (exactly at `t_stop` if it
    /// is reached). On success `t_old`, `h_used`, `k_used` describe the step
    /// and the interpolant is valid on `[t_old, t]` until
    /// [`Bdf::select_next`] is called.
    pub fn step(&mut self, t_stop: f64) -> Result<(), SolverError> {
        let nn = self.nn;
        let n = self.n;
        let mut failures = 0usize;
        let mut err_failures = 0usize;
        let mut last_failure = Failure::Convergence;
        loop {
            // --- step size bounds and the stop time
            let (h, hit_stop) = clip_step(self.h, self.max_step, self.t, t_stop, true);
            if h != self.h {
                self.set_step(h);
            }
            if self.h.is_nan() || self.h <= min_step(self.t, self.h_used) || !self.h.is_finite() {
                if failures == 0 {
                    // (no attempt of this step failed: name the unknown
                    // that limited the last accepted one)
                    self.locate_worst();
                }
                if last_failure == Failure::NonFinite {
                    return Err(self.fail_error(Failure::NonFinite, self.t, failures));
                }
                let variable =
                    unknown_name(self.model, self.worst.min(nn.saturating_sub(1))).to_string();
                return Err(SolverError::StepSizeUnderflow {
                    t: self.t,
                    h: self.h,
                    variable,
                });
            }
            let k = self.order;
            let h = self.h;
            let t_new = if hit_stop { t_stop } else { self.t + h };

            // --- predictor y_pred = Σ_{j≤k} D[j], ψ = Σ_{1≤j≤k} γ_j D[j] / α_k,
            // and the weights from the solution at the start of the step, in
            // one pass over the unknowns
            let inv_alpha = 1.0 / self.alpha[k];
            let mut g = [0.0; MAX_ORDER + 1];
            for j in 1..=k {
                g[j] = self.gamma[j] * inv_alpha;
            }
            {
                let d = &self.d[..];
                let (yp, ps, wi) = (&mut self.y_pred[..], &mut self.psi[..], &mut self.winv[..]);
                let (rt, at) = (&self.rtol[..], &self.atol[..]);
                match k {
                    1 => predict::<1>(d, nn, &g, rt, at, yp, ps, wi),
                    2 => predict::<2>(d, nn, &g, rt, at, yp, ps, wi),
                    3 => predict::<3>(d, nn, &g, rt, at, yp, ps, wi),
                    4 => predict::<4>(d, nn, &g, rt, at, yp, ps, wi),
                    _ => predict::<5>(d, nn, &g, rt, at, yp, ps, wi),
                }
            }
            let c = h / self.alpha[k];

            // --- iteration matrix
            let need_lu = !self.lu_c.is_finite()
                || (c / self.lu_c - 1.0).abs() > DGMAX
                || self.lu_age >= MSBP;
            if need_lu {
                if !self.have_jac || self.jac_age >= MSBJ {
                    self.compute_jacobian(self.t);
                    self.have_jac = true;
                    self.jac_fresh = true;
                    self.jac_age = 0;
                }
                if let Err(kbad) = self.factor(c) {
                    failures += 1;
                    last_failure = Failure::Singular(kbad);
                    self.stats.rejected_convergence += 1;
                    if failures >= self.max_failures {
                        return Err(self.fail_error(last_failure, self.t, failures));
                    }
                    if !self.jac_fresh {
                        self.force_new_jacobian();
                    } else {
                        self.set_step(0.25 * self.h);
                    }
                    continue;
                }
            }
            let scaling = if self.lu_c == c {
                1.0
            } else {
                2.0 / (1.0 + c / self.lu_c)
            };

            // --- corrector
            self.dcor.fill(0.0);
            self.ynew.copy_from_slice(&self.y_pred);
            let model = self.model;
            let modes = &self.modes;
            let psi = &self.psi;
            let mut f_evals = 0usize;
            let n_scaled = if self.nz == 0 { nn } else { n };
            let fbuf = &mut self.fbuf;
            let (lu, sparse) = (&self.lu, &self.sparse);
            let outcome = corrector(
                &self.newton,
                |b: &mut DVector<f64>| match sparse {
                    Some(sp) => sp.lu.solve_in_place(b.as_mut_slice()),
                    None => lu.solve_in_place(b),
                },
                &mut self.ynew,
                &mut self.dcor,
                &self.winv,
                n_scaled,
                scaling,
                &mut self.rate,
                &mut self.rhs,
                &mut self.worst,
                |y, d, b| {
                    f_evals += 1;
                    let (x, z) = y.split_at(n);
                    {
                        let (f, g) = fbuf.split_at_mut(n);
                        model.eval(t_new, x, z, modes, f, g);
                    }
                    // (a non-finite value shows in the corrector's norm)
                    let (bx, bz) = b.split_at_mut(n);
                    let (fx, fz) = fbuf.split_at(n);
                    let (fx, px, dx) = (&fx[..bx.len()], &psi[..bx.len()], &d[..bx.len()]);
                    for i in 0..bx.len() {
                        bx[i] = c * fx[i] - px[i] - dx[i];
                    }
                    for (bi, gi) in bz.iter_mut().zip(fz) {
                        *bi = -gi;
                    }
                },
            );
            self.stats.f_evals += f_evals;
            let iters = match outcome {
                NewtonOutcome::Converged(m) => {
                    self.stats.newton_iterations += m;
                    m
                }
                NewtonOutcome::Diverged(m) | NewtonOutcome::NonFinite(m, _) => {
                    self.stats.newton_iterations += m;
                    self.stats.rejected_convergence += 1;
                    failures += 1;
                    last_failure = if let NewtonOutcome::NonFinite(_, b) = outcome {
                        // the culprit is the first non-finite value of the
                        // model's f or g, if any (the corrector only sees
                        // the solution, into which the LU spreads it)
                        self.worst = self.fbuf.iter().position(|v| !v.is_finite()).unwrap_or(b);
                        Failure::NonFinite
                    } else {
                        Failure::Convergence
                    };
                    if failures >= self.max_failures {
                        return Err(self.fail_error(last_failure, t_new, failures));
                    }
                    if self.nz > 0 && failures == REPROJECT_AFTER {
                        // the corrector keeps failing, with a fresh Jacobian
                        // and smaller steps: z may sit off g = 0 (see
                        // reproject_algebraic); re-solve it by the damped
                        // Newton method with its line search and restart
                        // (reload_order1 evaluates a fresh Jacobian there)
                        self.reproject_algebraic();
                        self.reload_order1(0.25 * self.h)?;
                    } else if !self.jac_fresh && last_failure != Failure::NonFinite {
                        // a new Jacobian (and LU) at the same step size
                        self.force_new_jacobian();
                    } else {
                        self.set_step(0.25 * self.h);
                        if last_failure == Failure::NonFinite {
                            self.force_new_jacobian();
                        }
                    }
                    continue;
                }
            };

            // --- error test
            let ec = self.err_const[k];
            let mut sum = 0.0;
            for (dc, wi) in self.dcor.iter().zip(&self.winv) {
                let q = ec * dc * wi;
                sum += q * q;
            }
            let err_norm = if nn == 0 {
                0.0
            } else {
                (sum / nn as f64).sqrt()
            };
            if (err_norm.is_nan() || err_norm > 1.0) && !self.accept_all {
                self.locate_worst();
                self.stats.rejected_error_test += 1;
                failures += 1;
                err_failures += 1;
                last_failure = Failure::ErrorTest;
                if failures >= self.max_failures {
                    return Err(self.fail_error(last_failure, t_new, failures));
                }
                if k > self.k_used {
                    // the first step at a raised order failed: back to the
                    // order that was working (its differences are all there)
                    self.order = self.k_used;
                }
                let mut factor = if err_norm.is_finite() {
                    (0.9 * err_norm.powf(-1.0 / (k as f64 + 1.0))).max(MIN_FACTOR)
                } else {
                    0.25
                };
                if err_failures >= 2 {
                    factor = factor.min(0.5);
                }
                if err_failures >= 3 {
                    // as CVODE: restart at order 1 with the derivative
                    // reloaded from f (the rescaled history no longer
                    // predicts well at a much smaller step)
                    let h_new = (0.1f64).max(factor.min(0.25)) * self.h;
                    if self.nz > 0 {
                        self.reproject_algebraic();
                    }
                    self.reload_order1(h_new)?;
                    continue;
                }
                self.set_step(factor * self.h);
                continue;
            }

            // --- accept: update the differences
            {
                let (lo, hi) = self.d.split_at_mut((k + 2) * nn);
                let d1 = &mut lo[(k + 1) * nn..];
                for ((d2, d1), dc) in hi[..nn].iter_mut().zip(d1.iter_mut()).zip(&self.dcor) {
                    *d2 = dc - *d1;
                    *d1 = *dc;
                }
            }
            for j in (0..=k).rev() {
                let (lo, hi) = self.d.split_at_mut((j + 1) * nn);
                let dj = &mut lo[j * nn..];
                for (a, b) in dj.iter_mut().zip(&hi[..nn]) {
                    *a += b;
                }
            }
            if self.stald {
                self.detect_stability_limit(k);
            }
            self.t_old = self.t;
            self.t = t_new;
            self.h_used = h;
            self.k_used = k;
            self.err_hist.copy_within(0..MAX_ORDER, 1);
            self.err_hist[0] = err_norm;
            self.last_iters = iters;
            self.stats.steps += 1;
            self.stats.order_steps[k - 1] += 1;
            self.jac_fresh = false;
            self.jac_age += 1;
            self.lu_age += 1;
            return Ok(());
        }
    }

    /// Restart the history at order 1 with `D[1] = h·f(t, y)`.
    fn reload_order1(&mut self, h: f64) -> Result<(), SolverError> {
        let nn = self.nn;
        let mut f = std::mem::take(&mut self.fbuf);
        let mut bad = 0;
        self.ytmp.copy_from_slice(&self.d[..nn]);
        let ok = self.eval_into(self.t, &self.ytmp, &mut f, &mut bad);
        self.stats.f_evals += 1;
        self.fbuf = f;
        if !ok {
            return Err(SolverError::NonFinite {
                t: self.t,
                h,
                variable: unknown_name(self.model, bad).to_string(),
            });
        }
        self.d[nn..].fill(0.0);
        self.load_first_difference(h);
        self.order = 1;
        self.h = h;
        self.n_equal = 0;
        Ok(())
    }

    /// `D[1] = h·y'` from `[f; g]` in `fbuf` (evaluated at `(t, D[0])`) for the
    /// states and, for a DAE, from [`algebraic_rate`] for the algebraic
    /// unknowns (with a fresh Jacobian, which the first step then uses).
    fn load_first_difference(&mut self, h: f64) {
        let (n, nn) = (self.n, self.nn);
        for i in 0..n {
            self.d[nn + i] = h * self.fbuf[i];
        }
        if self.nz == 0 {
            return;
        }
        self.compute_jacobian(self.t);
        self.have_jac = true;
        self.jac_fresh = true;
        self.jac_age = 0;
        // (a factorization of the iteration matrix is of the old Jacobian)
        self.lu_c = f64::NAN;
        let jac = match &self.sparse {
            Some(sp) => JacobianRef::Sparse(&sp.pattern, &sp.jac),
            None => JacobianRef::Dense(&self.jac),
        };
        let rate = algebraic_rate(
            self.model,
            &self.modes,
            self.t,
            &self.d[..nn],
            &self.fbuf,
            jac,
            h,
        );
        self.stats.f_evals += 1;
        if let Some(zp) = rate {
            for (i, v) in zp.iter().enumerate() {
                self.d[nn + n + i] = h * v;
            }
        }
    }

    /// Re-solve `g(t, x, z) = 0` for the algebraic unknowns of `D[0]` (the
    /// states fixed): after repeated error-test failures of a DAE, the
    /// accepted `z` may be off the constraint by more than the corrector's
    /// tolerance (its convergence test trusts a rate carried over from
    /// earlier steps), and no step size can then pass the error test,
    /// which sees that offset as error. Keeps `D[0]` where the solve fails.
    fn reproject_algebraic(&mut self) {
        let nn = self.nn;
        let mut y = self.d[..nn].to_vec();
        let (rtol, atol) = (&self.rtol, &self.atol);
        let tol = |c: usize| (rtol[c], atol[c]);
        let ok = consistent_z_with(
            self.model,
            self.t,
            self.h,
            &mut y,
            &self.modes,
            &tol,
            self.analytic,
            false,
            &mut self.stats,
        );
        if ok.is_ok() {
            self.d[..nn].copy_from_slice(&y);
        }
    }

    /// Set [`Bdf::worst`] to the unknown with the largest weighted error
    /// estimate of the last attempt (kept off the hot path: only failures
    /// name it).
    pub fn locate_worst(&mut self) {
        if let Some(i) = largest_weighted(&self.dcor, &self.winv, 0, 1.0) {
            self.worst = i;
        }
    }

    fn force_new_jacobian(&mut self) {
        self.have_jac = false;
        self.lu_c = f64::NAN;
    }

    fn factor(&mut self, c: f64) -> Result<(), usize> {
        let nn = self.nn;
        let n = self.n;
        if let Some(sp) = &mut self.sparse {
            // rows of x: I - c·J; rows of z: ∂g/∂y
            for ((m, &v), &row) in sp.iter.iter_mut().zip(&sp.jac).zip(sp.pattern.rows()) {
                *m = if row < n { -c * v } else { v };
            }
            for &d in &sp.pattern.diag[..n] {
                sp.iter[d] += 1.0;
            }
            self.stats.lu_factorizations += 1;
            self.lu_age = 0;
            self.rate = 1.0;
            let r = sp.lu.factor(&sp.iter);
            self.lu_c = if r.is_ok() { c } else { f64::NAN };
            return r;
        }
        // rows of x: I - c·J; rows of z: ∂g/∂y
        for (j, (mc, jc)) in self
            .iter
            .as_mut_slice()
            .chunks_exact_mut(nn.max(1))
            .zip(self.jac.as_slice().chunks_exact(nn.max(1)))
            .enumerate()
        {
            for (m, v) in mc[..n].iter_mut().zip(&jc[..n]) {
                *m = -c * v;
            }
            mc[n..].copy_from_slice(&jc[n..]);
            if j < n {
                mc[j] += 1.0;
            }
        }
        self.stats.lu_factorizations += 1;
        self.lu_age = 0;
        self.rate = 1.0;
        match self.lu.factor(&self.iter) {
            Ok(()) => {
                self.lu_c = c;
                Ok(())
            }
            Err(k) => {
                self.lu_c = f64::NAN;
                Err(k)
            }
        }
    }

    /// Stability limit detection in the spirit of Hindmarsh's STALD
    /// (CVODE's `cvSLdet`): after an accepted step at order `k >= 3`,
    /// record the weighted norms of `∇^{k-1} y`, `∇^k y`, `∇^{k+1} y` (the
    /// scaled derivatives behind the order selection of orders `k-2..k`).
    /// When a single mode `ρ^n` dominates them, each norm grows by the same
    /// factor `|ρ|` per step, and the norms of successive orders are of one
    /// size (`|1 - 1/ρ|` apart, O(1) for a mode with `hλ` far from 0; for a
    /// smooth, well-resolved solution they fall off like `h/τ` instead).
    /// A physical mode that decays but is not damped by the method
    /// (`|ρ| > 0.98`) means `hλ` sits at or beyond the boundary of the
    /// stability region of order `k`, which for orders 3..5 does not contain
    /// the imaginary axis: the order is lowered (and capped for a while),
    /// as CVODE does, instead of letting the error test cut the step again
    /// and again.
    ///
    /// The estimate of `|ρ|` is the mean of the per-step ratios over the
    /// window; it is used only when the ratios of each order are consistent
    /// over the window and the three orders agree, as in CVODE's first
    /// (and most common) case; the quadratic fits of its other cases are not
    /// implemented.
    fn detect_stability_limit(&mut self, k: usize) {
        if k < 3 {
            self.sld_len = 0;
            return;
        }
        if self.sld_order != k {
            self.sld_order = k;
            self.sld_len = 0;
        }
        let nn = self.nn;
        let mut entry = [0.0; 3];
        for (jj, e) in entry.iter_mut().enumerate() {
            let row = k - 1 + jj;
            let r = &self.d[row * nn..(row + 1) * nn];
            let mut s = 0.0;
            for i in 0..nn {
                let q = r[i] * self.winv[i];
                s += q * q;
            }
            *e = (s / nn.max(1) as f64).sqrt().ln();
        }
        if entry.iter().any(|v| !v.is_finite()) {
            self.sld_len = 0;
            return;
        }
        self.sld_hist.copy_within(0..SLD_WINDOW - 1, 1);
        self.sld_hist[0] = entry;
        self.sld_len = (self.sld_len + 1).min(SLD_WINDOW);
        if self.sld_len < SLD_WINDOW {
            return;
        }
        // per-step log ratios of each order, their mean and spread
        let mut means = [0.0; 3];
        for jj in 0..3 {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            let mut sum = 0.0;
            for i in 0..SLD_WINDOW - 1 {
                let r = self.sld_hist[i][jj] - self.sld_hist[i + 1][jj];
                lo = lo.min(r);
                hi = hi.max(r);
                sum += r;
            }
            // inconsistent ratios: no single dominant mode
            if hi - lo > 0.4 {
                return;
            }
            means[jj] = sum / (SLD_WINDOW - 1) as f64;
        }
        let mean = (means[0] + means[1] + means[2]) / 3.0;
        if means.iter().any(|m| (m - mean).abs() > 0.1) {
            return;
        }
        // a mode, not the smooth part: successive orders of one size
        let newest = self.sld_hist[0];
        if newest[1] - newest[0] < -2.3 || newest[2] - newest[1] < -2.3 {
            return;
        }
        let rr = mean.exp();
        if rr > SLD_RRCUT {
            self.order_cap = k - 1;
            self.cap_steps = 0;
            self.sld_len = 0;
            self.stald_reductions += 1;
        }
    }

    /// Order and step size for the next step (call after a step that is
    /// kept, once the interpolant is no longer needed).
    pub fn select_next(&mut self) {
        let nn = self.nn;
        let k = self.order;
        self.n_equal += 1;
        if self.order_cap < self.max_order {
            self.cap_steps += 1;
            if self.cap_steps > STALD_RELAX {
                // try the higher orders again now and then
                self.order_cap += 1;
                self.cap_steps = 0;
            }
        }
        let safety = 0.9 * (2.0 * self.newton.max_iters as f64 + 1.0)
            / (2.0 * self.newton.max_iters as f64 + self.last_iters as f64);
        // the norms use the weights of the step's start (those of its
        // error test)
        let norm_of = |this: &Self, row: usize, ec: f64| -> f64 {
            let r = &this.d[row * nn..(row + 1) * nn];
            let mut s = 0.0;
            for i in 0..nn {
                let q = ec * r[i] * this.winv[i];
                s += q * q;
            }
            if nn == 0 {
                0.0
            } else {
                (s / nn as f64).sqrt()
            }
        };
        // the estimate of order k-1 after every step, so that the decision
        // takes the largest of the steps at this step size, as for the
        // current order: a lower order is chosen only if it would have
        // passed all of them (one low value among scattered ones made the
        // order drop and climb again)
        let e_m = if k > 1 {
            norm_of(self, k, self.err_const[k - 1])
        } else {
            f64::INFINITY
        };
        self.err_hist_m.copy_within(0..MAX_ORDER, 1);
        self.err_hist_m[0] = e_m;
        if self.n_equal < k + 1 && k <= self.order_cap {
            return;
        }
        let recent = self.n_equal.clamp(1, k + 1);
        let largest = |h: &[f64]| h[..recent].iter().fold(0.0, |a: f64, &b| a.max(b));
        let err_m = largest(&self.err_hist_m);
        let cap = self.order_cap.min(self.max_order);
        let err_p = if k < cap {
            norm_of(self, k + 2, self.err_const[k + 1])
        } else {
            f64::INFINITY
        };
        let fac = |e: f64, q: usize| -> f64 {
            if e == 0.0 {
                MAX_FACTOR
            } else if e.is_finite() {
                e.powf(-1.0 / (q as f64 + 1.0))
            } else {
                0.0
            }
        };
        let f_m = if k > 1 { fac(err_m, k - 1) } else { 0.0 };
        // the current order's estimate: the largest of the last k+1 steps
        // at this step size, not the last one alone (near a lightly damped
        // mode the estimates scatter from step to step, and one low value
        // would grow the step into a run of rejections)
        let f_0 = fac(largest(&self.err_hist), k);
        let f_p = if k < cap {
            fac(ORDER_UP_BIAS * err_p, k + 1)
        } else {
            0.0
        };
        let (mut best, mut delta) = (f_0, 0i32);
        if f_m > best {
            best = f_m;
            delta = -1;
        }
        if f_p > best {
            best = f_p;
            delta = 1;
        }
        if k > cap {
            delta = -1;
            best = f_m.max(1e-3);
        }
        let factor = (safety * best).min(self.max_growth);
        if delta == 0 && (SHRINK_THRESHOLD..GROW_THRESHOLD).contains(&factor) {
            // not worth a change (it would cost a new factorization)
            return;
        }
        self.order = (k as i32 + delta) as usize;
        let new_h = (self.h * factor).min(self.max_step);
        let factor = new_h / self.h;
        self.change_d(factor);
        self.h = new_h;
        self.n_equal = 0;
    }

    /// Interpolate the solution at `tq` in `[t_old, t]` of the last step
    /// into `out`.
    pub fn interpolate(&self, tq: f64, out: &mut [f64]) {
        let nn = self.nn;
        let k = self.k_used;
        let h = self.h_used;
        out.copy_from_slice(&self.d[..nn]);
        if h == 0.0 {
            return;
        }
        let mut p = 1.0;
        for j in 1..=k {
            let shift = self.t - h * (j as f64 - 1.0);
            p *= (tq - shift) / (h * j as f64);
            let dj = &self.d[j * nn..(j + 1) * nn];
            for (a, b) in out.iter_mut().zip(dj) {
                *a += p * b;
            }
        }
    }
}

impl<M: Model, L: LinearSolver> Stepper for Bdf<'_, M, L> {
    fn t(&self) -> f64 {
        self.t
    }
    fn t_old(&self) -> f64 {
        self.t_old
    }
    fn h_used(&self) -> f64 {
        self.h_used
    }
    fn h(&self) -> f64 {
        self.h
    }
    fn y(&self) -> &[f64] {
        Bdf::y(self)
    }
    fn modes(&self) -> &[bool] {
        &self.modes
    }
    fn modes_mut(&mut self) -> &mut [bool] {
        &mut self.modes
    }
    fn stats(&self) -> &Stats {
        &self.stats
    }
    fn worst(&mut self) -> usize {
        self.locate_worst();
        self.worst
    }
    fn initial_step(&mut self, t: f64, y: &[f64], t_end: f64) -> f64 {
        Bdf::initial_step(self, t, y, t_end)
    }
    fn restart(&mut self, t: f64, y: &[f64], h: f64) -> Result<(), SolverError> {
        Bdf::restart(self, t, y, h)
    }
    fn step(&mut self, t_stop: f64) -> Result<(), SolverError> {
        Bdf::step(self, t_stop)
    }
    fn interpolate(&self, tq: f64, out: &mut [f64]) {
        Bdf::interpolate(self, tq, out)
    }
    fn prepare_next(&mut self) {
        self.select_next()
    }
}
