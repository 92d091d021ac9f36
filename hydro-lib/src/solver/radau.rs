//! The three-stage Radau IIA method (order 5), for the stiff, lightly
//! damped modes that limit BDF.
//!
//! # Why a second method
//!
//! BDF of order 3 to 5 is not stable near the imaginary axis. A lightly
//! damped mode, such as the flow divider's spool on the hydraulic spring of
//! its chambers (λ ≈ −1.2e3 ± 7.4e3i, 81° from the negative real axis),
//! then caps the BDF step by stability rather than accuracy at tight
//! tolerances (see [`super::bdf`]). Radau IIA is A- and L-stable at order
//! 5: its step is set by accuracy alone.
//!
//! # Formulation
//!
//! The collocation method with nodes `c = ((4−√6)/10, (4+√6)/10, 1)` on
//! the semi-explicit DAE `M y' = F(t, y)`, `M = diag(I, 0)`, `y = [x; z]`,
//! in the form of Hairer & Wanner, *Solving Ordinary Differential Equations
//! II* (2nd ed., 1996), §IV.8:
//!
//! * **Stages.** With stage increments `Zᵢ = Yᵢ − y₀`,
//!   `(A⁻¹ ⊗ M) Z / h = F(t₀ + cᵢh, y₀ + Zᵢ)`. A simplified Newton
//!   iteration with the Jacobian `J = ∂F/∂y` at the start of the step is
//!   decoupled by the eigenvectors `T` of `A⁻¹` (one real eigenvalue `γ`,
//!   one pair `α ± iβ`): with `W = (T⁻¹ ⊗ I) Z` it solves one real system
//!   `(γ/h·M − J)` and one complex system `((α + iβ)/h·M − J)` per
//!   iteration, the real one by a [`LinearSolver`], the complex one by a
//!   [`ComplexLinearSolver`] (a dense complex LU by default: half the work
//!   of its real form of twice the size).
//! * **Newton control.** The convergence rate `θ` of successive corrections
//!   predicts the error after the remaining iterations; the iteration stops
//!   when `θ/(1−θ)·‖ΔW‖ ≤ κ`, and the step is cut at once when the
//!   prediction says it cannot converge in the iterations left. Starting
//!   values extrapolate the last step's collocation polynomial.
//! * **Jacobian and LU reuse.** The Jacobian is re-evaluated at the start of
//!   a step unless the last iteration converged fast (`θ ≤ 0.03`), and
//!   after 50 steps at the latest; the two
//!   factorizations are kept while `h` is (a new step size within a factor
//!   1–1.2 of the old one is not taken when the Jacobian is reused, to keep
//!   them).
//! * **Error estimate.** The embedded third-order formula through `y₀`,
//!   `f(t₀, y₀)` and the stages, filtered by the real iteration matrix
//!   (`err = (γ/h·M − J)⁻¹ (f₀ + M·Σ dᵢZᵢ/h)`), which keeps it bounded on
//!   stiff components; on a first step or after a rejection an estimate
//!   above 1 is refined once with `f(t₀, y₀ + err)`. An algebraic unknown
//!   is seen by that estimate only through the states it feeds, so it is
//!   also checked by the distance of its new value from the last step's
//!   extrapolation (where that is the larger).
//! * **Step size.** `h·0.9·err^(−1/4)` (the safety factor shrinking with
//!   the Newton iterations used) and Gustafsson's predictive controller,
//!   growth bounded by `max_step_growth`, reduction by at most 0.2 (0.1
//!   after a failed first step).
//! * **Tolerances.** The weights are the user's `rtol·|y| + atol`, as for
//!   BDF. (Hairer's code maps `rtol' = 0.1·rtol^(2/3)` and scales `atol`
//!   with it, because the order-3 estimate overstates the error of the
//!   order-5 solution; with an `atol` chosen apart from `rtol` that mapping
//!   loosens `atol` as `rtol` tightens, so hydro does not use it. The
//!   achieved error is then somewhat below the tolerance.)
//! * **Dense output.** The collocation polynomial of degree 3 through `y₀`
//!   and the stage values (continuous, order 3 inside the step, exact at the
//!   step's end).
//!
//! # Cost and statistics
//!
//! A Newton iteration costs three evaluations of `F` and two solves; a
//! step costs one more evaluation (`F` at its end, for the next error
//! estimate). [`Stats::lu_factorizations`] counts both factorizations of a
//! step (the real one and the complex one in real form);
//! [`Stats::order_steps`] counts every step at order 5.

#![allow(clippy::needless_range_loop)] // index loops over stages and unknowns

use nalgebra::{DMatrix, DVector};

use super::linear::{ComplexDenseLu, ComplexLinearSolver, DenseLu, LinearSolver};
use super::newton::largest_weighted;
use super::stepper::{
    checked_tolerances, clip_step, eval_checked, initial_step, min_step, Failure, JacobianWork,
    Stepper,
};
use super::{SolverError, SolverOptions, Stats};
use crate::model::{unknown_name, Model};

/// Largest number of Newton iterations per step attempt.
const MAX_NEWTON: usize = 7;
/// Safety factor of the step size selection.
const SAFETY: f64 = 0.9;
/// Largest step size reduction after a failed error test.
const MAX_REDUCTION: f64 = 5.0;
/// Re-use the Jacobian (and, at an unchanged step, both factorizations)
/// for the next step if the last iteration converged at least this fast.
/// Hairer's default is 0.001 and his advice is to raise it where the
/// Jacobian is costly; here the factorizations are what costs. On Fig16
/// at rtol 1e-6: 0.03 takes 5 % more steps than 0.001 and 6 % fewer
/// instructions (callgrind, 133M against 141M); 0.1 takes 12 % more steps
/// and 6 % more instructions.
const THETA_REUSE: f64 = 0.03;
/// Re-evaluate a reused Jacobian after this many steps at the latest (as
/// BDF does), so that no Jacobian lives on from a far-away point.
const MAX_JAC_AGE: usize = 50;
/// Keep the step size (and the factorizations) when the new one is within
/// this factor above it and the Jacobian is reused.
const KEEP_STEP: f64 = 1.2;

/// The coefficients of the three-stage Radau IIA method, derived from its
/// nodes.
#[derive(Debug, Clone)]
pub struct Tableau {
    /// nodes
    pub c: [f64; 3],
    /// the Runge–Kutta matrix (collocation: `aᵢⱼ = ∫₀^{cᵢ} ℓⱼ`)
    pub a: [[f64; 3]; 3],
    /// real eigenvalue of `A⁻¹`
    pub gamma: f64,
    /// real part of the complex pair of eigenvalues of `A⁻¹`
    pub alpha: f64,
    /// imaginary part of the pair
    pub beta: f64,
    /// `T` with `T⁻¹ A⁻¹ T = [[γ, 0, 0], [0, α, −β], [0, β, α]]`
    pub t: [[f64; 3]; 3],
    /// `T⁻¹`
    pub tinv: [[f64; 3]; 3],
    /// coefficients of the error estimate: `err ≈ γ⁻¹ (h f₀ + Σ dᵢ Zᵢ)`
    pub d: [f64; 3],
    /// denominators of the Lagrange basis through `0, c₁, c₂, c₃` that
    /// vanishes at 0: `ℓᵢ(s) = s·Πⱼ≠ᵢ(s − cⱼ) / lagᵢ`
    lag: [f64; 3],
}

type M3 = [[f64; 3]; 3];

fn inv3(m: &M3) -> M3 {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    let det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
    [
        [
            (e * i - f * h) / det,
            (c * h - b * i) / det,
            (b * f - c * e) / det,
        ],
        [
            (f * g - d * i) / det,
            (a * i - c * g) / det,
            (c * d - a * f) / det,
        ],
        [
            (d * h - e * g) / det,
            (b * g - a * h) / det,
            (a * e - b * d) / det,
        ],
    ]
}

/// A null vector of the 3×3 (complex) matrix with rows `r0`, `r1` (their
/// bilinear cross product), scaled to last component 1.
fn null_vector(r0: [(f64, f64); 3], r1: [(f64, f64); 3]) -> [(f64, f64); 3] {
    let mul = |p: (f64, f64), q: (f64, f64)| (p.0 * q.0 - p.1 * q.1, p.0 * q.1 + p.1 * q.0);
    let sub = |p: (f64, f64), q: (f64, f64)| (p.0 - q.0, p.1 - q.1);
    let v = [
        sub(mul(r0[1], r1[2]), mul(r0[2], r1[1])),
        sub(mul(r0[2], r1[0]), mul(r0[0], r1[2])),
        sub(mul(r0[0], r1[1]), mul(r0[1], r1[0])),
    ];
    let n = v[2];
    let d = n.0 * n.0 + n.1 * n.1;
    let div = |p: (f64, f64)| ((p.0 * n.0 + p.1 * n.1) / d, (p.1 * n.0 - p.0 * n.1) / d);
    [div(v[0]), div(v[1]), div(v[2])]
}

impl Tableau {
    /// The tableau of Radau IIA with three stages.
    pub fn radau_iia3() -> Self {
        let s6 = 6f64.sqrt();
        let c = [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0];
        // A from collocation: integrate the Lagrange basis on the nodes
        let mut a = [[0.0; 3]; 3];
        for j in 0..3 {
            // ℓⱼ as polynomial coefficients (ascending)
            let mut p = vec![1.0];
            for (m, &cm) in c.iter().enumerate() {
                if m == j {
                    continue;
                }
                let den = c[j] - cm;
                let mut q = vec![0.0; p.len() + 1];
                for (k, pk) in p.iter().enumerate() {
                    q[k] -= pk * cm / den;
                    q[k + 1] += pk / den;
                }
                p = q;
            }
            for i in 0..3 {
                a[i][j] = p
                    .iter()
                    .enumerate()
                    .map(|(k, pk)| pk * c[i].powi(k as i32 + 1) / (k as f64 + 1.0))
                    .sum();
            }
        }
        let ai = inv3(&a);
        // characteristic polynomial λ³ − tr λ² + m₂ λ − det of A⁻¹
        let tr = ai[0][0] + ai[1][1] + ai[2][2];
        let m2 = ai[0][0] * ai[1][1] - ai[0][1] * ai[1][0] + ai[0][0] * ai[2][2]
            - ai[0][2] * ai[2][0]
            + ai[1][1] * ai[2][2]
            - ai[1][2] * ai[2][1];
        let det = 1.0 / {
            let [[p, q, r], [s, t, u], [v, w, x]] = a;
            p * (t * x - u * w) - q * (s * x - u * v) + r * (s * w - t * v)
        };
        let mut gamma = 3.0;
        for _ in 0..60 {
            let f = ((gamma - tr) * gamma + m2) * gamma - det;
            let df = (3.0 * gamma - 2.0 * tr) * gamma + m2;
            gamma -= f / df;
        }
        // the quadratic factor λ² + (γ − tr) λ + det/γ
        let alpha = (tr - gamma) / 2.0;
        let beta = (det / gamma - alpha * alpha).sqrt();
        let row = |r: usize, lam: (f64, f64)| -> [(f64, f64); 3] {
            std::array::from_fn(|k| {
                if k == r {
                    (ai[r][k] - lam.0, -lam.1)
                } else {
                    (ai[r][k], 0.0)
                }
            })
        };
        let v1 = null_vector(row(0, (gamma, 0.0)), row(1, (gamma, 0.0)));
        // u + iw is an eigenvector for α − iβ: A⁻¹u = αu + βw, A⁻¹w = −βu + αw
        let v2 = null_vector(row(0, (alpha, -beta)), row(1, (alpha, -beta)));
        let t: M3 = std::array::from_fn(|r| [v1[r].0, v2[r].0, v2[r].1]);
        let tinv = inv3(&t);
        // error estimate: Σ vⱼ cⱼᵏ = −δ_{k0} (k = 0, 1, 2), d = A⁻ᵀ v
        let vt: M3 = std::array::from_fn(|k| std::array::from_fn(|j| c[j].powi(k as i32)));
        let vti = inv3(&vt);
        let v: [f64; 3] = std::array::from_fn(|r| -vti[r][0]);
        let d: [f64; 3] = std::array::from_fn(|r| (0..3).map(|k| ai[k][r] * v[k]).sum());
        let lag: [f64; 3] = std::array::from_fn(|i| {
            c[i] * (0..3)
                .filter(|&j| j != i)
                .map(|j| c[i] - c[j])
                .product::<f64>()
        });
        Self {
            c,
            a,
            gamma,
            alpha,
            beta,
            t,
            tinv,
            d,
            lag,
        }
    }

    /// The Lagrange basis `ℓᵢ(s)` through `0, c₁, c₂, c₃` (0 at `s = 0`).
    fn basis(&self, s: f64) -> [f64; 3] {
        let c = &self.c;
        [
            s * (s - c[1]) * (s - c[2]) / self.lag[0],
            s * (s - c[0]) * (s - c[2]) / self.lag[1],
            s * (s - c[0]) * (s - c[1]) / self.lag[2],
        ]
    }
}

/// The three blocks of `nn` of a stage vector.
#[inline]
fn thirds(v: &[f64], nn: usize) -> (&[f64], &[f64], &[f64]) {
    (&v[..nn], &v[nn..2 * nn], &v[2 * nn..3 * nn])
}

/// `out = (m ⊗ I) v` for stage vectors of three blocks of `nn`.
#[inline]
fn mix3(m: &M3, v: &[f64], out: &mut [f64], nn: usize) {
    let (v0, v1, v2) = thirds(v, nn);
    let (o0, rest) = out.split_at_mut(nn);
    let (o1, o2) = rest.split_at_mut(nn);
    let o2 = &mut o2[..nn];
    for i in 0..nn {
        let x = [v0[i], v1[i], v2[i]];
        o0[i] = m[0][0] * x[0] + m[0][1] * x[1] + m[0][2] * x[2];
        o1[i] = m[1][0] * x[0] + m[1][1] * x[1] + m[1][2] * x[2];
        o2[i] = m[2][0] * x[0] + m[2][1] * x[1] + m[2][2] * x[2];
    }
}

/// `v`, with NaN as infinity (a NaN error estimate must fail the test).
fn not_nan(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// The most unknowns Radau IIA takes: its four dense `N × N` matrices need
/// 32·N² bytes, 800 MB at 5,000 (the sparse LU serves the BDF/NDF methods
/// only).
pub const RADAU_DENSE_MAX: usize = 5000;

/// The Radau IIA integrator state.
pub struct Radau5<'m, M: Model, L: LinearSolver = DenseLu, C: ComplexLinearSolver = ComplexDenseLu>
{
    model: &'m M,
    n: usize,
    nn: usize,
    rtol: Vec<f64>,
    atol: Vec<f64>,
    max_step: f64,
    max_failures: usize,
    analytic: bool,
    /// smallest factor `h/h_new` (1 / largest growth)
    min_quot: f64,
    /// Newton stopping tolerance (in units of the error tolerance)
    newton_tol: f64,
    tab: Tableau,
    /// current time (end of the last accepted step)
    pub t: f64,
    /// step size for the next step
    pub h: f64,
    /// the mode vector (owned by the solver, read by the model)
    pub modes: Vec<bool>,
    /// statistics
    pub stats: Stats,
    /// start of the last accepted step
    pub t_old: f64,
    /// step size of the last accepted step (0 after a restart)
    pub h_used: f64,
    /// the unknown named by failures (see [`Stepper::worst`])
    pub worst: usize,
    /// constant steps: skip the error test and keep `h` (convergence-order
    /// studies)
    pub fixed_step: bool,
    /// solution at `t`, and at `t_old`
    y: Vec<f64>,
    y0: Vec<f64>,
    /// `F(t, y)`
    f0: Vec<f64>,
    /// stage increments of the last accepted step (dense output), `3·nn`
    zacc: Vec<f64>,
    /// stage increments, transformed ones and stage values of `F` of the
    /// attempt, `3·nn` each
    z: Vec<f64>,
    w: Vec<f64>,
    fz: Vec<f64>,
    ytmp: Vec<f64>,
    ftmp: Vec<f64>,
    /// the error estimate (or last Newton correction) of the last attempt
    err: Vec<f64>,
    winv: Vec<f64>,
    jac: DMatrix<f64>,
    jac_work: JacobianWork,
    /// the Jacobian was evaluated at `(t, y)` (not carried from a step before)
    jac_fresh: bool,
    /// evaluate the Jacobian before the next attempt
    jac_needed: bool,
    /// steps since the Jacobian was evaluated
    jac_age: usize,
    e1: DMatrix<f64>,
    e2_re: DMatrix<f64>,
    e2_im: DMatrix<f64>,
    lu1: L,
    lu2: C,
    /// the step size the factorizations were made for (NaN: none)
    lu_h: f64,
    r1: DVector<f64>,
    r2_re: Vec<f64>,
    r2_im: Vec<f64>,
    theta: f64,
    faccon: f64,
    /// the next step is the first after a (re)start
    first: bool,
    /// the starting values extrapolate the last step (else they are 0)
    have_prediction: bool,
    /// the extrapolated end-of-step increment `Z₃` of the attempt
    z_pred: Vec<f64>,
    /// the last attempt was rejected
    reject: bool,
    /// step size and error of the last accepted step (Gustafsson)
    h_acc: f64,
    err_acc: f64,
}

impl<'m, M: Model> Radau5<'m, M, DenseLu, ComplexDenseLu> {
    /// An integrator with the dense LUs.
    pub fn new(model: &'m M, opts: &SolverOptions) -> Result<Self, SolverError> {
        Self::with_linear_solvers(model, opts, DenseLu::new(), ComplexDenseLu::new())
    }
}

impl<'m, M: Model, L: LinearSolver, C: ComplexLinearSolver> Radau5<'m, M, L, C> {
    /// An integrator with the given linear solvers: `real` for the real
    /// `N × N` system, `complex` for the complex one.
    pub fn with_linear_solvers(
        model: &'m M,
        opts: &SolverOptions,
        real: L,
        complex: C,
    ) -> Result<Self, SolverError> {
        let n = model.n_states();
        let nn = n + model.n_algebraic();
        if nn > RADAU_DENSE_MAX {
            return Err(SolverError::Invalid(format!(
                "Radau IIA factors dense matrices: {nn} unknowns would need {:.1} GB for them; \
                 the BDF/NDF methods (`--method ndf`, the default) factor a sparse matrix",
                4.0 * (nn as f64).powi(2) * 8.0 / 1e9
            )));
        }
        let (rtol, atol) = checked_tolerances(model, opts)?;
        let r_min = rtol
            .iter()
            .copied()
            .filter(|&r| r > 0.0)
            .fold(f64::INFINITY, f64::min);
        let newton_tol = if r_min.is_finite() {
            (10.0 * f64::EPSILON / r_min).max(0.03f64.min(r_min.sqrt()))
        } else {
            0.03
        };
        Ok(Self {
            model,
            n,
            nn,
            rtol,
            atol,
            max_step: opts.max_step,
            max_failures: opts.max_failures.max(1),
            analytic: opts.analytic_jacobian,
            min_quot: 1.0 / opts.max_step_growth.clamp(1.0, 1e4),
            newton_tol,
            tab: Tableau::radau_iia3(),
            t: 0.0,
            h: 0.0,
            modes: vec![false; model.n_zero_crossings()],
            stats: Stats::default(),
            t_old: 0.0,
            h_used: 0.0,
            worst: 0,
            fixed_step: false,
            y: vec![0.0; nn],
            y0: vec![0.0; nn],
            f0: vec![0.0; nn],
            zacc: vec![0.0; 3 * nn],
            z: vec![0.0; 3 * nn],
            w: vec![0.0; 3 * nn],
            fz: vec![0.0; 3 * nn],
            ytmp: vec![0.0; nn],
            ftmp: vec![0.0; nn],
            err: vec![0.0; nn],
            winv: vec![1.0; nn],
            jac: DMatrix::zeros(nn, nn),
            jac_work: JacobianWork::new(model),
            jac_fresh: false,
            jac_needed: true,
            jac_age: 0,
            e1: DMatrix::zeros(nn, nn),
            e2_re: DMatrix::zeros(nn, nn),
            e2_im: DMatrix::zeros(nn, nn),
            lu1: real,
            lu2: complex,
            lu_h: f64::NAN,
            r1: DVector::zeros(nn),
            r2_re: vec![0.0; nn],
            r2_im: vec![0.0; nn],
            theta: 1.0,
            faccon: 1.0,
            first: true,
            have_prediction: false,
            z_pred: vec![0.0; nn],
            reject: false,
            h_acc: 0.0,
            err_acc: 1e-2,
        })
    }

    /// The tableau in use.
    pub fn tableau(&self) -> &Tableau {
        &self.tab
    }

    fn fail_error(&self, what: Failure, t: f64, failures: usize) -> SolverError {
        what.error(self.model, t, self.h, self.worst, failures)
    }

    /// Form and factor both iteration matrices for step `h`.
    fn factor(&mut self, h: f64) -> Result<(), usize> {
        let (n, nn) = (self.n, self.nn);
        let fac1 = self.tab.gamma / h;
        let (a, b) = (self.tab.alpha / h, self.tab.beta / h);
        for j in 0..nn {
            for i in 0..nn {
                let jv = self.jac[(i, j)];
                let m = if i == j && i < n { 1.0 } else { 0.0 };
                self.e1[(i, j)] = fac1 * m - jv;
                self.e2_re[(i, j)] = a * m - jv;
                self.e2_im[(i, j)] = b * m;
            }
        }
        self.stats.lu_factorizations += 2;
        self.lu_h = f64::NAN;
        self.lu1.factor(&self.e1)?;
        self.lu2.factor(&self.e2_re, &self.e2_im)?;
        self.lu_h = h;
        Ok(())
    }

    /// Solve the stage equations at `(t, h)` by the simplified Newton
    /// iteration from the starting values in `self.z`. `Ok(iterations)`, or
    /// the failure with the factor to cut `h` by.
    fn newton(&mut self, h: f64) -> Result<usize, (Failure, f64)> {
        let (n, nn) = (self.n, self.nn);
        let tab = &self.tab;
        let (fac1, a, b) = (tab.gamma / h, tab.alpha / h, tab.beta / h);
        // W = (T⁻¹ ⊗ I) Z
        mix3(&tab.tinv, &self.z, &mut self.w, nn);
        self.faccon = self.faccon.max(f64::EPSILON).powf(0.8);
        // (a solve that converges in one iteration measures no rate: the
        // last measured one then decides on the Jacobian's reuse, as in
        // Hairer's code)
        let mut dyno_old = 0.0;
        let mut thq_old = 0.0;
        let scale = 1.0 / (3 * nn.max(1)) as f64;
        for newt in 1..=MAX_NEWTON {
            // F at the stages
            for s in 0..3 {
                for i in 0..nn {
                    self.ytmp[i] = self.y[i] + self.z[s * nn + i];
                }
                let mut bad = 0;
                let ts = self.t + tab.c[s] * h;
                self.stats.f_evals += 1;
                let out = &mut self.fz[s * nn..(s + 1) * nn];
                if !eval_checked(self.model, &self.modes, ts, &self.ytmp, out, &mut bad) {
                    self.worst = bad;
                    return Err((Failure::NonFinite, 0.5));
                }
            }
            // residual in W coordinates, (T⁻¹ ⊗ I) F − (Λ ⊗ M) W / h, then
            // the two solves
            {
                let (r1, r2, r3) = (
                    &mut self.r1.as_mut_slice()[..nn],
                    &mut self.r2_re[..nn],
                    &mut self.r2_im[..nn],
                );
                let (f0, f1, f2) = thirds(&self.fz, nn);
                let (w0, w1, w2) = thirds(&self.w, nn);
                let ti = &tab.tinv;
                for i in 0..nn {
                    let f = [f0[i], f1[i], f2[i]];
                    r1[i] = ti[0][0] * f[0] + ti[0][1] * f[1] + ti[0][2] * f[2];
                    r2[i] = ti[1][0] * f[0] + ti[1][1] * f[1] + ti[1][2] * f[2];
                    r3[i] = ti[2][0] * f[0] + ti[2][1] * f[1] + ti[2][2] * f[2];
                }
                // (M: the differential rows only)
                for i in 0..n {
                    r1[i] -= fac1 * w0[i];
                    r2[i] -= a * w1[i] - b * w2[i];
                    r3[i] -= b * w1[i] + a * w2[i];
                }
            }
            self.lu1.solve_in_place(&mut self.r1);
            self.lu2.solve_in_place(&mut self.r2_re, &mut self.r2_im);
            self.stats.newton_iterations += 1;
            let mut sum = 0.0;
            for i in 0..nn {
                let wi = self.winv[i];
                let (d0, d1, d2) = (self.r1[i] * wi, self.r2_re[i] * wi, self.r2_im[i] * wi);
                sum += d0 * d0 + d1 * d1 + d2 * d2;
            }
            let dyno = (sum * scale).sqrt();
            if !dyno.is_finite() {
                self.err.copy_from_slice(self.r1.as_slice());
                let r2 = self.r2_re.iter().zip(&self.r2_im);
                self.worst = (self.r1.iter().position(|v| !v.is_finite()))
                    .or_else(|| r2.clone().position(|(a, b)| !(a + b).is_finite()))
                    .unwrap_or(0);
                return Err((Failure::NonFinite, 0.5));
            }
            if newt > 1 && newt < MAX_NEWTON {
                let thq = dyno / dyno_old;
                self.theta = if newt == 2 {
                    thq
                } else {
                    (thq * thq_old).sqrt()
                };
                thq_old = thq;
                if self.theta < 0.99 {
                    self.faccon = self.theta / (1.0 - self.theta);
                    let left = (MAX_NEWTON - 1 - newt) as f64;
                    let dyth = self.faccon * dyno * self.theta.powf(left) / self.newton_tol;
                    if dyth >= 1.0 {
                        let q = dyth.clamp(1e-4, 20.0);
                        self.err.copy_from_slice(self.r1.as_slice());
                        return Err((Failure::Convergence, 0.8 * q.powf(-1.0 / (4.0 + left))));
                    }
                } else {
                    self.err.copy_from_slice(self.r1.as_slice());
                    return Err((Failure::Convergence, 0.5));
                }
            }
            dyno_old = dyno.max(f64::EPSILON);
            {
                let (w0, rest) = self.w.split_at_mut(nn);
                let (w1, w2) = rest.split_at_mut(nn);
                let deltas = [self.r1.as_slice(), &self.r2_re[..], &self.r2_im[..]];
                for (w, d) in [w0, w1, &mut w2[..nn]].into_iter().zip(deltas) {
                    for (wi, di) in w.iter_mut().zip(d) {
                        *wi += di;
                    }
                }
            }
            // Z = (T ⊗ I) W
            mix3(&tab.t, &self.w, &mut self.z, nn);
            if self.faccon * dyno <= self.newton_tol {
                return Ok(newt);
            }
        }
        self.err.copy_from_slice(self.r1.as_slice());
        Err((Failure::Convergence, 0.5))
    }

    /// The weighted norm of the error estimate of the converged stages
    /// (into `self.err`); refined once with `F(t, y + err)` if asked.
    fn error_estimate(&mut self, h: f64, refine: bool) -> f64 {
        let (n, nn) = (self.n, self.nn);
        let d = self.tab.d;
        // M·Σ dᵢZᵢ/h, kept in ftmp for the refinement
        for i in 0..nn {
            self.ftmp[i] = if i < n {
                (d[0] * self.z[i] + d[1] * self.z[nn + i] + d[2] * self.z[2 * nn + i]) / h
            } else {
                0.0
            };
            self.r1[i] = self.f0[i] + self.ftmp[i];
        }
        self.lu1.solve_in_place(&mut self.r1);
        self.algebraic_error();
        let mut errn = not_nan(self.norm(self.r1.as_slice())).max(1e-10);
        self.err.copy_from_slice(self.r1.as_slice());
        if refine && errn >= 1.0 {
            for i in 0..nn {
                self.ytmp[i] = self.y[i] + self.err[i];
            }
            let mut bad = 0;
            let mut fe = std::mem::take(&mut self.fz);
            self.stats.f_evals += 1;
            let ok = eval_checked(
                self.model,
                &self.modes,
                self.t,
                &self.ytmp,
                &mut fe[..nn],
                &mut bad,
            );
            if ok {
                for i in 0..nn {
                    self.r1[i] = fe[i] + self.ftmp[i];
                }
                self.lu1.solve_in_place(&mut self.r1);
                self.algebraic_error();
                errn = not_nan(self.norm(self.r1.as_slice())).max(1e-10);
                self.err.copy_from_slice(self.r1.as_slice());
            }
            self.fz = fe;
        }
        errn
    }

    /// The weighted RMS norm of `v` (the weights' reciprocals in `winv`).
    fn norm(&self, v: &[f64]) -> f64 {
        if v.is_empty() {
            return 0.0;
        }
        let sum: f64 = v
            .iter()
            .zip(&self.winv)
            .map(|(a, w)| (a * w) * (a * w))
            .sum();
        (sum / v.len() as f64).sqrt()
    }

    /// Starting values of the stages for a step of `h` from `t`: the last
    /// step's collocation polynomial extrapolated (zero after a restart).
    fn starting_values(&mut self, h: f64) {
        let nn = self.nn;
        self.have_prediction = !(self.first || self.h_used == 0.0);
        if !self.have_prediction {
            self.z.fill(0.0);
            return;
        }
        for s in 0..3 {
            let l = self.tab.basis(1.0 + self.tab.c[s] * h / self.h_used);
            for i in 0..nn {
                let zi =
                    l[0] * self.zacc[i] + l[1] * self.zacc[nn + i] + l[2] * self.zacc[2 * nn + i];
                self.z[s * nn + i] = zi - self.zacc[2 * nn + i];
            }
        }
        self.z_pred.copy_from_slice(&self.z[2 * nn..]);
    }

    /// The error term of the algebraic unknowns, into `r1` (the error
    /// estimate): the embedded formula sees an algebraic unknown only
    /// through the states it feeds, so one the states do not depend on
    /// (or hardly) would go unchecked, and with it the dense output between
    /// the steps, on which events are located. The distance of the step's
    /// end value from its extrapolation out of the last step, `O(h⁴)` like
    /// the embedded estimate, bounds it where it is the larger.
    fn algebraic_error(&mut self) {
        if !self.have_prediction {
            return;
        }
        let nn = self.nn;
        for i in self.n..nn {
            let d = self.z[2 * nn + i] - self.z_pred[i];
            if d.abs() > self.r1[i].abs() {
                self.r1[i] = d;
            }
        }
    }
}

impl<M: Model, L: LinearSolver, C: ComplexLinearSolver> Stepper for Radau5<'_, M, L, C> {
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
        &self.y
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
        if let Some(i) = largest_weighted(&self.err, &self.winv, 0, 1.0) {
            self.worst = i;
        }
        self.worst
    }

    fn initial_step(&mut self, t: f64, y: &[f64], t_end: f64) -> f64 {
        let w: Vec<f64> = (0..self.nn)
            .map(|i| self.rtol[i] * y[i].abs() + self.atol[i])
            .collect();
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

    fn restart(&mut self, t: f64, y: &[f64], h: f64) -> Result<(), SolverError> {
        self.t = t;
        self.t_old = t;
        self.h = h;
        self.h_used = 0.0;
        self.y.copy_from_slice(y);
        self.y0.copy_from_slice(y);
        self.zacc.fill(0.0);
        let mut bad = 0;
        self.stats.f_evals += 1;
        if !eval_checked(self.model, &self.modes, t, y, &mut self.f0, &mut bad) {
            return Err(SolverError::NonFinite {
                t,
                h,
                variable: unknown_name(self.model, bad).to_string(),
            });
        }
        self.first = true;
        self.reject = false;
        self.jac_needed = true;
        self.jac_fresh = false;
        self.lu_h = f64::NAN;
        self.theta = 1.0;
        self.faccon = 1.0;
        self.h_acc = 0.0;
        self.err_acc = 1e-2;
        Ok(())
    }

    fn step(&mut self, t_stop: f64) -> Result<(), SolverError> {
        let nn = self.nn;
        let mut failures = 0usize;
        let mut last_failure = Failure::Convergence;
        for i in 0..nn {
            self.winv[i] = 1.0 / (self.rtol[i] * self.y[i].abs() + self.atol[i]);
        }
        loop {
            let (h, hit_stop) = clip_step(self.h, self.max_step, self.t, t_stop, failures == 0);
            self.h = h;
            if h.is_nan() || !h.is_finite() || h <= min_step(self.t, self.h_used) {
                if last_failure != Failure::NonFinite {
                    self.worst();
                }
                if last_failure == Failure::NonFinite {
                    return Err(self.fail_error(Failure::NonFinite, self.t, failures));
                }
                return Err(SolverError::StepSizeUnderflow {
                    t: self.t,
                    h,
                    variable: unknown_name(self.model, self.worst.min(nn.saturating_sub(1)))
                        .to_string(),
                });
            }
            let t_new = if hit_stop { t_stop } else { self.t + h };
            if self.jac_needed {
                self.jac_work.evaluate(
                    self.model,
                    &self.modes,
                    self.analytic,
                    self.t,
                    &self.y,
                    &self.winv,
                    &mut self.jac,
                    &mut self.stats,
                );
                self.jac_needed = false;
                self.jac_fresh = true;
                self.jac_age = 0;
                self.lu_h = f64::NAN;
            }
            // a failed attempt: count it, cut the step, renew a stale
            // Jacobian; give up after too many (reported at the start of
            // the step, where the solution is known, with the step tried)
            macro_rules! fail {
                ($what:expr, $factor:expr) => {{
                    failures += 1;
                    last_failure = $what;
                    if last_failure == Failure::ErrorTest {
                        self.stats.rejected_error_test += 1;
                    } else {
                        self.stats.rejected_convergence += 1;
                    }
                    if failures >= self.max_failures {
                        if matches!(last_failure, Failure::ErrorTest | Failure::Convergence) {
                            // the unknown of the largest weighted error
                            // estimate or Newton correction
                            self.worst();
                        }
                        return Err(self.fail_error(last_failure, self.t, failures));
                    }
                    self.reject = true;
                    self.h *= $factor;
                    if !self.jac_fresh {
                        self.jac_needed = true;
                    }
                    continue;
                }};
            }
            if self.lu_h != h {
                if let Err(k) = self.factor(h) {
                    fail!(Failure::Singular(k), 0.5);
                }
            }
            self.starting_values(h);
            let iters = match self.newton(h) {
                Ok(m) => m,
                Err((what, factor)) => fail!(what, factor),
            };
            let errn = self.error_estimate(h, self.first || self.reject);
            // the new step size
            let fac = SAFETY.min(
                SAFETY * (1.0 + 2.0 * MAX_NEWTON as f64) / (iters as f64 + 2.0 * MAX_NEWTON as f64),
            );
            let mut quot = (errn.powf(0.25) / fac).clamp(self.min_quot, MAX_REDUCTION);
            if errn >= 1.0 && !self.fixed_step {
                let factor = if self.first { 0.1 } else { 1.0 / quot };
                fail!(Failure::ErrorTest, factor);
            }
            // --- accept: F at the new point first (the next error
            // estimate needs it; a non-finite value rejects the step)
            for i in 0..nn {
                self.ytmp[i] = self.y[i] + self.z[2 * nn + i];
            }
            let mut bad = 0;
            self.stats.f_evals += 1;
            if !eval_checked(
                self.model,
                &self.modes,
                t_new,
                &self.ytmp,
                &mut self.ftmp,
                &mut bad,
            ) {
                self.worst = bad;
                fail!(Failure::NonFinite, 0.5);
            }
            if self.h_acc > 0.0 {
                // Gustafsson's predictive controller
                let gus = (self.h_acc / h * (errn * errn / self.err_acc).powf(0.25) / SAFETY)
                    .clamp(self.min_quot, MAX_REDUCTION);
                quot = quot.max(gus);
            }
            self.h_acc = h;
            self.err_acc = errn.max(1e-2);
            std::mem::swap(&mut self.y0, &mut self.y);
            std::mem::swap(&mut self.y, &mut self.ytmp);
            std::mem::swap(&mut self.f0, &mut self.ftmp);
            std::mem::swap(&mut self.zacc, &mut self.z);
            self.t_old = self.t;
            self.t = t_new;
            self.h_used = h;
            self.stats.steps += 1;
            self.stats.order_steps[4] += 1;
            self.first = false;
            self.jac_fresh = false;
            self.jac_age += 1;
            self.jac_needed = self.theta > THETA_REUSE || self.jac_age >= MAX_JAC_AGE;
            let mut h_new = (h / quot).min(self.max_step);
            if self.reject {
                h_new = h_new.min(h);
            }
            self.reject = false;
            let ratio = h_new / h;
            self.h = if self.fixed_step || (!self.jac_needed && (1.0..=KEEP_STEP).contains(&ratio))
            {
                h
            } else {
                h_new
            };
            return Ok(());
        }
    }

    fn interpolate(&self, tq: f64, out: &mut [f64]) {
        let nn = self.nn;
        if self.h_used == 0.0 {
            out.copy_from_slice(&self.y);
            return;
        }
        let l = self.tab.basis((tq - self.t_old) / self.h_used);
        for i in 0..nn {
            out[i] = self.y0[i]
                + l[0] * self.zacc[i]
                + l[1] * self.zacc[nn + i]
                + l[2] * self.zacc[2 * nn + i];
        }
    }

    fn prepare_next(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-13 * (1.0 + b.abs())
    }

    #[test]
    fn tableau_matches_the_closed_forms() {
        let t = Tableau::radau_iia3();
        let s6 = 6f64.sqrt();
        // Hairer & Wanner, Table IV.5.6
        let a = [
            [
                (88.0 - 7.0 * s6) / 360.0,
                (296.0 - 169.0 * s6) / 1800.0,
                (-2.0 + 3.0 * s6) / 225.0,
            ],
            [
                (296.0 + 169.0 * s6) / 1800.0,
                (88.0 + 7.0 * s6) / 360.0,
                (-2.0 - 3.0 * s6) / 225.0,
            ],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ];
        for i in 0..3 {
            for j in 0..3 {
                assert!(close(t.a[i][j], a[i][j]), "a[{i}][{j}] = {}", t.a[i][j]);
            }
        }
        // eigenvalues of A⁻¹ (the cube roots of 81 and 9 of the closed form)
        let (c81, c9) = (81f64.cbrt(), 9f64.cbrt());
        let gamma = 30.0 / (6.0 + c81 - c9);
        let (al, be) = ((12.0 - c81 + c9) / 60.0, (c81 + c9) * 3f64.sqrt() / 60.0);
        let r = al * al + be * be;
        assert!(close(t.gamma, gamma));
        assert!(close(t.alpha, al / r));
        assert!(close(t.beta, be / r));
        // T⁻¹ A⁻¹ T is the block diagonal of the eigenvalues
        let ai = inv3(&t.a);
        let lam = [
            [t.gamma, 0.0, 0.0],
            [0.0, t.alpha, -t.beta],
            [0.0, t.beta, t.alpha],
        ];
        for i in 0..3 {
            for j in 0..3 {
                let v: f64 = (0..3)
                    .map(|k| {
                        (0..3)
                            .map(|l| t.tinv[i][k] * ai[k][l] * t.t[l][j])
                            .sum::<f64>()
                    })
                    .sum();
                assert!((v - lam[i][j]).abs() < 1e-12, "({i},{j}): {v}");
            }
        }
        // the error estimate's coefficients (Hairer's radau5: dd1..dd3)
        let d = [
            -(13.0 + 7.0 * s6) / 3.0,
            (-13.0 + 7.0 * s6) / 3.0,
            -1.0 / 3.0,
        ];
        for i in 0..3 {
            assert!(close(t.d[i], d[i]), "d[{i}] = {}", t.d[i]);
        }
        // the basis interpolates: ℓᵢ(cⱼ) = δᵢⱼ, ℓᵢ(0) = 0
        for j in 0..3 {
            let l = t.basis(t.c[j]);
            for i in 0..3 {
                assert!(close(l[i], if i == j { 1.0 } else { 0.0 }));
            }
        }
        assert_eq!(t.basis(0.0), [0.0; 3]);
    }
}
