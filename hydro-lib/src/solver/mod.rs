//! The integrators for stiff ODEs and semi-explicit index-1 DAEs with
//! events.
//!
//! * [`bdf`]: the variable-order (1–5), variable-step BDF/NDF method in the
//!   quasi-constant step size, backward-difference form of Shampine and
//!   Reichelt (MATLAB's `ode15s`), with a CVODE-style modified Newton
//!   iteration (convergence rate carried across steps, Jacobian and LU
//!   reuse), dense output from the difference table. The default.
//! * [`radau`]: the three-stage Radau IIA method (order 5, L-stable) after
//!   Hairer & Wanner, for tight tolerances on lightly damped stiff modes
//!   where BDF of high order is not stable (`Method::Radau5`).
//! * [`stepper`]: the [`stepper::Stepper`] trait the driver runs a method
//!   through, and what the methods share (Jacobian evaluation, initial
//!   step, stop-time rule, failure errors).
//! * [`newton`]: the Newton iteration (convergence-rate test) and the damped
//!   Newton used for consistent initialization of the algebraic unknowns.
//! * [`linear`]: the linear solver seams ([`linear::LinearSolver`],
//!   [`linear::ComplexLinearSolver`]), dense LUs.
//! * [`events`]: root finding (Illinois) on the interpolant.
//! * [`driver`]: the loop over steps that handles output times, state and
//!   time events, and restarts, for any method.

pub mod bdf;
mod checks;
mod consistent;
pub mod driver;
mod event_handler;
pub mod events;
pub mod linear;
pub mod newton;
pub mod radau;
pub mod sparse;
pub mod stepper;

use std::time::Duration;

pub use driver::{integrate, integrate_with, Observer};

/// A tolerance: one value for every unknown or one per unknown of `[x; z]`.
#[derive(Debug, Clone, PartialEq)]
pub enum Tolerance {
    /// the same for every unknown
    Scalar(f64),
    /// one per unknown of `y = [x; z]`
    Vector(Vec<f64>),
}

impl Tolerance {
    /// The value for unknown `i`.
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Tolerance::Scalar(v) => *v,
            Tolerance::Vector(v) => v.get(i).copied().unwrap_or(f64::NAN),
        }
    }
}

impl From<f64> for Tolerance {
    fn from(v: f64) -> Self {
        Tolerance::Scalar(v)
    }
}

/// The member of the BDF family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// backward differentiation formulas
    Bdf,
    /// numerical differentiation formulas (Klopfenstein–Shampine), as
    /// `ode15s` uses by default
    Ndf,
    /// the three-stage Radau IIA method of order 5 (A- and L-stable; see
    /// [`radau`]): for tight tolerances on lightly damped stiff modes,
    /// where BDF of high order is not stable
    Radau5,
}

/// The linear solver of the Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinearSolverKind {
    /// the sparse LU from [`sparse::SPARSE_MIN`] unknowns on, where the
    /// model has a sparse Jacobian; the dense LU below
    #[default]
    Auto,
    /// the dense LU, whatever the size
    Dense,
    /// the sparse LU (faer's), whatever the size; needs the model's
    /// Jacobian pattern
    Sparse,
}

/// Options of the integrator.
#[derive(Debug, Clone)]
pub struct SolverOptions {
    /// relative tolerance
    pub rtol: Tolerance,
    /// absolute tolerance
    pub atol: Tolerance,
    /// largest order of BDF/NDF, 1..=5
    pub max_order: usize,
    /// the method: BDF, NDF or Radau IIA
    pub method: Method,
    /// largest step size
    pub max_step: f64,
    /// initial step size (`None`: chosen automatically)
    pub h0: Option<f64>,
    /// bound on the number of accepted steps
    pub max_steps: usize,
    /// bound on consecutive failures (error test or convergence) on one step
    pub max_failures: usize,
    /// use the model's analytic Jacobian if it has one (else finite
    /// differences)
    pub analytic_jacobian: bool,
    /// stability limit detection in the spirit of CVODE's STALD (off by
    /// default): lower the order when the scaled differences of orders
    /// k-1..k+1 (k >= 3) grow by one consistent factor near or above 1 per
    /// step, the signature of a lightly damped mode at the boundary of the
    /// order's stability region (see [`bdf`])
    pub stability_limit_detection: bool,
    /// the largest number of mode iterations at one event instant
    pub max_event_iterations: usize,
    /// largest factor by which the step size may grow at one change
    pub max_step_growth: f64,
    /// tolerance of the corrector iteration on the rate-scaled WRMS norm of
    /// the Newton correction (in units of the error tolerance)
    pub newton_tol: f64,
    /// where the model declares a nominal value for an unknown
    /// ([`crate::Model::nominal`]), its absolute tolerance is `rtol ·
    /// |nominal|` instead of `atol` (on by default: the nominal is the
    /// modeller's statement of the unknown's scale)
    pub atol_from_nominal: bool,
    /// the linear solver of the BDF/NDF Newton iteration (Radau IIA's is
    /// dense)
    pub linear_solver: LinearSolverKind,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            rtol: Tolerance::Scalar(1e-6),
            atol: Tolerance::Scalar(1e-8),
            max_order: 5,
            method: Method::Ndf,
            max_step: f64::INFINITY,
            h0: None,
            max_steps: 1_000_000,
            max_failures: 12,
            analytic_jacobian: true,
            stability_limit_detection: false,
            max_event_iterations: 20,
            max_step_growth: 10.0,
            newton_tol: 0.02,
            atol_from_nominal: true,
            linear_solver: LinearSolverKind::Auto,
        }
    }
}

/// Counters of one run. The work of the consistent initialization of the
/// algebraic unknowns (at the start and after events: f evaluations,
/// Jacobians, LU factorizations, Newton iterations) counts in with the
/// integrator's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// accepted steps
    pub steps: usize,
    /// steps rejected by the local error test
    pub rejected_error_test: usize,
    /// steps rejected because the Newton iteration did not converge (or
    /// met a non-finite value)
    pub rejected_convergence: usize,
    /// evaluations of the model's `eval` (excluding those of finite
    /// difference Jacobians)
    pub f_evals: usize,
    /// evaluations of `eval` spent on finite-difference Jacobians
    pub f_evals_jacobian: usize,
    /// Jacobian evaluations (analytic or finite differences)
    pub jac_evals: usize,
    /// LU factorizations of the iteration matrix
    pub lu_factorizations: usize,
    /// Newton iterations
    pub newton_iterations: usize,
    /// event instants (state and time events)
    pub events: usize,
    /// of which time events
    pub time_events: usize,
    /// relations whose mode was flipped (≥ events; simultaneous events
    /// count once per relation)
    pub mode_flips: usize,
    /// event instants at which the discrete update changed a discrete
    /// variable or reinitialised a state (the initialization included)
    pub discrete_events: usize,
    /// orders used: `order_steps[k-1]` = accepted steps at order k
    pub order_steps: [usize; 5],
    /// the entries of the sparse iteration matrix, 0 where the LU is dense
    pub sparse_nnz: usize,
    /// wall time of the run
    pub wall_time: Duration,
}

/// Why a run stopped early. Every variant carries the time `t`, the step
/// size `h` and the name of the worst-offending variable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// The step size fell below the round-off limit of `t`.
    #[error("step size underflow at t = {t:e}: h = {h:e} (worst variable `{variable}`)")]
    StepSizeUnderflow {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// worst variable
        variable: String,
    },
    /// Too many consecutive failed attempts on one step.
    #[error(
        "too many failures ({failures}) on one step at t = {t:e}, h = {h:e} \
         ({kind}; worst variable `{variable}`)"
    )]
    TooManyFailures {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// number of consecutive failures
        failures: usize,
        /// "error test" or "convergence"
        kind: &'static str,
        /// worst variable
        variable: String,
    },
    /// The iteration matrix stayed singular.
    #[error("singular iteration matrix at t = {t:e}, h = {h:e} (at variable `{variable}`)")]
    SingularMatrix {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// variable of the zero pivot
        variable: String,
    },
    /// The model kept producing non-finite values.
    #[error("non-finite value at t = {t:e}, h = {h:e} (in the equation of `{variable}`)")]
    NonFinite {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// variable
        variable: String,
    },
    /// The bound on the number of steps was reached.
    #[error("reached the maximum of {max_steps} steps at t = {t:e} (h = {h:e}, worst variable `{variable}`)")]
    MaxSteps {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// the bound
        max_steps: usize,
        /// variable with the largest weighted local error in the last step
        variable: String,
    },
    /// The algebraic equations could not be solved for consistent values.
    #[error(
        "no consistent values of the algebraic unknowns at t = {t:e}: \
         residual {residual:e} (worst variable `{variable}`)"
    )]
    InconsistentInitialization {
        /// time
        t: f64,
        /// step size (0 at the start)
        h: f64,
        /// the largest residual left
        residual: f64,
        /// worst variable
        variable: String,
    },
    /// Events kept firing at one instant.
    #[error("event iteration did not settle at t = {t:e} (`{variable}` kept changing)")]
    EventIteration {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// the relation or discrete variable still changing
        variable: String,
    },
    /// Events came at an ever faster rate (chattering, or a Zeno model):
    /// `events` of them within `window` seconds.
    #[error(
        "chattering at t = {t:e}: {events} events within {window:e} s (`{variable}` switched last)"
    )]
    Chattering {
        /// time
        t: f64,
        /// step size
        h: f64,
        /// the events counted
        events: usize,
        /// the time they took
        window: f64,
        /// the relation or discrete variable that switched last
        variable: String,
    },
    /// An assertion of the model (or the range of a parameter) failed.
    #[error("assertion failed at t = {t}: {message}{}", in_parentheses(location))]
    Assertion {
        /// time
        t: f64,
        /// step size (0 before the first step)
        h: f64,
        /// the assertion's message, with its values
        message: String,
        /// `file:line:column` of the assertion
        location: String,
        /// the variable of a range check (empty for an assertion)
        variable: String,
    },
    /// Invalid options or inputs.
    #[error("invalid input: {0}")]
    Invalid(String),
}

impl SolverError {
    /// `(t, h, variable)` of every variant but [`SolverError::Invalid`],
    /// which has none.
    fn place(&self) -> Option<(f64, f64, &str)> {
        match self {
            SolverError::StepSizeUnderflow { t, h, variable }
            | SolverError::TooManyFailures { t, h, variable, .. }
            | SolverError::SingularMatrix { t, h, variable }
            | SolverError::NonFinite { t, h, variable }
            | SolverError::MaxSteps { t, h, variable, .. }
            | SolverError::InconsistentInitialization { t, h, variable, .. }
            | SolverError::EventIteration { t, h, variable, .. }
            | SolverError::Chattering { t, h, variable, .. }
            | SolverError::Assertion { t, h, variable, .. } => Some((*t, *h, variable)),
            SolverError::Invalid(_) => None,
        }
    }

    /// Time at which the error happened (NaN for invalid input).
    pub fn t(&self) -> f64 {
        self.place().map_or(f64::NAN, |p| p.0)
    }

    /// Step size at which the error happened (NaN for invalid input).
    pub fn h(&self) -> f64 {
        self.place().map_or(f64::NAN, |p| p.1)
    }

    /// Name of the worst-offending variable (empty for invalid input).
    pub fn variable(&self) -> &str {
        self.place().map_or("", |p| p.2)
    }
}

/// Weighted root-mean-square norm `sqrt(mean((v_i / w_i)^2))`.
#[inline]
pub fn wrms(v: &[f64], w: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = 0.0;
    for (a, b) in v.iter().zip(w) {
        let q = a / b;
        s += q * q;
    }
    (s / v.len() as f64).sqrt()
}

/// ` (text)`, or nothing for an empty text.
fn in_parentheses(text: &str) -> String {
    if text.is_empty() {
        String::new()
    } else {
        format!(" ({text})")
    }
}
