//! The model trait: the contract between the compiler (generated code and the
//! interpreter) and the solver.
//!
//! # The mathematical form
//!
//! A model is a semi-explicit index-1 differential-algebraic system
//!
//! ```text
//!     x' = f(t, x, z, p, m)        n_states()     differential states x
//!     0  = g(t, x, z, p, m)        n_algebraic()  algebraic unknowns z
//! ```
//!
//! with parameters `p` (owned by the model, settable between runs) and a
//! *mode vector* `m` of booleans (owned by the solver). An explicit ODE is the
//! case `n_algebraic() == 0`. Index 1 means that `∂g/∂z` is non-singular along
//! the solution.
//!
//! # Unknown vector and Jacobian layout
//!
//! Wherever the solver needs one vector of all unknowns it uses
//! `y = [x; z]` (length `N = n_states() + n_algebraic()`), and the residual
//! vector `F = [f; g]`. The Jacobian is `J = ∂F/∂y`, an `N × N` matrix:
//! rows `0..n_states()` are `∂f/∂(x, z)`, rows `n_states()..N` are
//! `∂g/∂(x, z)`. Dense Jacobians are stored **column-major** (`J[(i, j)]` at
//! `jac[i + j * N]`), as nalgebra and LAPACK do.
//!
//! # Relations, zero crossings and modes
//!
//! Every relation of the model that is not inside `noEvent(…)` (`<`, `<=`,
//! `>`, `>=`, and those implied by `abs`, `sign`, `min`, `max` and `if`) is
//! relation number `i` in `0..n_zero_crossings()` and owns the mode `m[i]`:
//!
//! * `m[i] == true` means *the relation holds* (the `then` branch of
//!   `if a > b then … else …`, the first argument of `max(a, b)` when `a > b`
//!   is the relation, …). Between events **every evaluation function reads the
//!   branch from `m[i]`, never from the current values**: the model is smooth
//!   between events, as the BDF method needs.
//! * the zero-crossing function `zc[i]` (from [`Model::zero_crossings`]) is a
//!   continuous function with `zc[i] > 0` where the relation would be true and
//!   `zc[i] < 0` where it would be false; for `a > b` or `a >= b` it is
//!   `a - b`, for `a < b` or `a <= b` it is `b - a`.
//! * at `t0` the *model* computes the initial modes from the relations
//!   themselves ([`Model::initial_modes`]), honouring `<` versus `<=` at
//!   equality.
//! * after each step the solver looks for a relation whose `zc[i]` has the
//!   sign opposite to its mode (`m[i]` true and `zc[i] < 0`, or false and
//!   `zc[i] > 0`), locates the crossing instant on the interpolating
//!   polynomial, stops there, and **flips** `m[i]` (several at once for
//!   simultaneous crossings). Then it re-initialises the algebraic unknowns
//!   and restarts. The model never changes the modes itself.
//!
//! # Time events
//!
//! A relation that depends on `time` and parameters only (`time >= t_on`) is
//! a *time relation* ([`Model::is_time_relation`]). The solver does not search
//! for its root: it asks [`Model::next_time_event`] for the next instant,
//! stops exactly there (the step is cut to hit it, bit for bit), and calls
//! [`Model::time_event_modes`], which sets the modes of the time relations to
//! the values they take just *after* that instant. For `time >= c` and
//! `time > c` this is `t >= c`; for `time < c` and `time <= c` it is `t < c`.
//! A time relation still has a zero-crossing value (e.g. `time - c`); the
//! solver ignores it for root finding.
//!
//! # The discrete state
//!
//! The discrete variables (Boolean, Integer and `discrete` ones, and those
//! a when-equation assigns) hold their values between events: they are
//! the *discrete state* `d` ([`Model::n_discrete`]). Unlike the modes, the
//! model keeps it, as an FMU does: every evaluation function reads the
//! values [`Model::set_discrete`] set last (the model keeps them in `Cell`s,
//! as evaluation takes `&self`). At initialization and at every event the
//! solver calls [`Model::discrete_update`], which computes the new values
//! from the held ones (the `pre` values), the `reinit` of states and
//! `terminate`, and iterates (MLS §8.6): it sets the new values as the held
//! ones, re-solves the algebraic unknowns, flips the modes that changed,
//! and updates again, until neither the discrete state nor a mode changes.
//! Samples (`sample(start, interval)`) are time events at
//! `start + k·interval`, true in the first pass of their event only
//! ([`EventFlags::instant`]).
//!
//! # Hot calls
//!
//! [`Model::eval`], [`Model::jacobian_dense`], [`Model::jacobian_sparse`],
//! [`Model::zero_crossings`] and [`Model::outputs`] are called thousands of
//! times per run. They write into caller-owned out-buffers of exactly the
//! documented lengths, must not allocate, and take `&self`: any scratch space
//! the model needs lives in the model (use interior mutability if needed) or
//! on the stack. The solver is generic over `M: Model`, so no dynamic dispatch
//! happens. The model need not check for non-finite results: the solver
//! checks every value it receives and treats NaN or infinity as a failed
//! trial step (it shrinks the step), so `sqrt` of a negative in a rejected
//! trial is harmless.
//!
//! # Example
//!
//! A mass on a stiff stop (`x < 0`) under a force switched on at
//! `time >= t_on`, written by hand as generated code would be:
//!
//! ```
//! use hydro::{simulate, Model, SimulationOptions};
//!
//! struct Drop { k: f64, t_on: f64 }
//!
//! impl Model for Drop {
//!     fn n_states(&self) -> usize { 2 }
//!     fn n_zero_crossings(&self) -> usize { 2 }
//!     fn n_outputs(&self) -> usize { 2 }
//!     fn state_name(&self, i: usize) -> &str { ["x", "v"][i] }
//!     fn output_name(&self, i: usize) -> &str { ["x", "v"][i] }
//!     fn start(&self, x: &mut [f64], _z: &mut [f64]) { x[0] = 1.0; x[1] = 0.0; }
//!     fn eval(&self, t: f64, y: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
//!         // relation 0: `x < 0` (branch read from the mode, not from x)
//!         let stop = if m[0] { -self.k * y[0] } else { 0.0 };
//!         // relation 1: `time >= t_on`, a time relation
//!         let push = if m[1] { -5.0 } else { 0.0 };
//!         f[0] = y[1];
//!         f[1] = -9.81 + push + stop;
//!     }
//!     fn zero_crossings(&self, t: f64, y: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
//!         zc[0] = -y[0];        // > 0 where `x < 0` holds
//!         zc[1] = t - self.t_on; // > 0 where `time >= t_on` holds
//!     }
//!     fn initial_modes(&self, t: f64, y: &[f64], _z: &[f64], m: &mut [bool]) {
//!         m[0] = y[0] < 0.0;
//!         m[1] = t >= self.t_on;
//!     }
//!     fn is_time_relation(&self, i: usize) -> bool { i == 1 }
//!     fn next_time_event(&self, t: f64) -> f64 {
//!         if t < self.t_on { self.t_on } else { f64::INFINITY }
//!     }
//!     fn time_event_modes(&self, t: f64, m: &mut [bool]) { m[1] = t >= self.t_on; }
//!     fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
//!         y.copy_from_slice(x);
//!     }
//! }
//!
//! let opts = SimulationOptions { t_end: 1.0, ..Default::default() };
//! let traj = simulate(&Drop { k: 1e6, t_on: 0.2 }, &opts).map_err(|(e, _)| e)?;
//! assert!(traj.events[0].time_event && traj.events[0].t == 0.2);
//! assert!(traj.stats.events >= 2); // the time event, then the contact
//! # Ok::<(), hydro::SolverError>(())
//! ```
//!
//! # Checks
//!
//! Assertions (`assert(condition, message, level)`) and the `min`/`max`
//! ranges of variables and parameters are *checks*: [`Model::checks`]
//! evaluates their conditions (true where they hold), as they stand, with no
//! events. The solver evaluates the checks whose condition reads parameters
//! only before the run, and all of them after the initialization, after
//! each accepted step and after each event. An error-level check that fails
//! stops the run; a warning-level one is reported once.
//!
//! # Parameters
//!
//! The model owns its parameter values. [`Model::set_parameter`] changes one
//! of the *free* parameters by index; a model with derived parameters
//! (`m_A = F_A / g`) recomputes them there (or on every evaluation), so that
//! every quantity derived from an overridden parameter changes with it. Start
//! values may depend on parameters and are computed from the current values.

/// How a failed check is treated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CheckLevel {
    /// The run stops (`AssertionLevel.error`, a parameter out of range).
    #[default]
    Error,
    /// Reported once, and the run goes on (`AssertionLevel.warning`, a
    /// variable out of its range).
    Warning,
}

/// What a check is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CheckKind {
    /// `assert(…)`
    #[default]
    Assertion,
    /// the `min` attribute of a variable or parameter
    Min,
    /// the `max` attribute of a variable or parameter
    Max,
    /// a `fixed` start value that index reduction made redundant: checked
    /// at initialization only, against the value the constraint gives
    Initial,
}

/// The static facts of a check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CheckInfo<'a> {
    pub level: CheckLevel,
    pub kind: CheckKind,
    /// `file:line:column` of the assertion or the declaration.
    pub location: &'a str,
    /// The condition reads parameters and constants only.
    pub parameters_only: bool,
    /// The variable of a range check (empty for an assertion).
    pub variable: &'a str,
}

/// The type of a parameter or an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ValueType {
    #[default]
    Real,
    Integer,
    Boolean,
    /// An enumeration, by its index among the model's enumerations
    /// ([`Model::enumeration_name`]); its values are 1, 2, … .
    Enumeration(usize),
}

/// How a value is written into a message: Modelica's `String(x,
/// significantDigits, minimumLength, leftJustified)` or `String(x, format)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format<'a> {
    Real {
        significant_digits: usize,
    },
    Integer,
    Boolean,
    /// The literal names, in order (value 1 is the first).
    Enum(&'a [&'a str]),
    /// A C format specifier without the `%` (`"8.3f"`, `"e"`, `"d"`).
    Printf(&'a str),
}

/// `x` as Modelica's `String` writes it, padded to `min_length`
/// (on the right when `left_justified`).
pub fn format_value(x: f64, format: Format<'_>, min_length: usize, left_justified: bool) -> String {
    let s = match format {
        Format::Real { significant_digits } => format_g(x, significant_digits.max(1), false),
        Format::Integer => format!("{}", x.round() as i64),
        Format::Boolean => (if x != 0.0 { "true" } else { "false" }).to_string(),
        Format::Enum(lits) => {
            let k = x.round() as i64;
            usize::try_from(k - 1)
                .ok()
                .and_then(|i| lits.get(i))
                .map_or_else(|| format!("{k}"), |l| l.to_string())
        }
        Format::Printf(spec) => printf(x, spec),
    };
    let n = s.chars().count();
    if n >= min_length {
        return s;
    }
    let pad = " ".repeat(min_length - n);
    if left_justified {
        s + &pad
    } else {
        pad + &s
    }
}

/// C's `%.{p}g` (or `%#.{p}g` with `keep_zeros`).
fn format_g(x: f64, p: usize, keep_zeros: bool) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    if x == 0.0 {
        return if keep_zeros {
            format!("{:.*}", p.saturating_sub(1), 0.0)
        } else {
            "0".into()
        };
    }
    // the exponent after rounding to p significant digits
    let e = format!("{:.*e}", p - 1, x);
    let exp: i32 = e
        .rsplit('e')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let strip = |s: String| -> String {
        if keep_zeros || !s.contains('.') {
            return s;
        }
        let t = s.trim_end_matches('0');
        t.trim_end_matches('.').to_string()
    };
    if exp < -4 || exp >= p as i32 {
        let (mant, _) = e.split_once('e').unwrap_or((&e, ""));
        let mant = strip(mant.to_string());
        let sign = if exp < 0 { '-' } else { '+' };
        format!("{mant}e{sign}{:02}", exp.abs())
    } else {
        let decimals = (p as i32 - 1 - exp).max(0) as usize;
        strip(format!("{x:.decimals$}"))
    }
}

/// A value by a C format specifier: `[flags][width][.precision]conversion`
/// with the flags `-`, `+`, ` `, `0`, `#` and the conversions `f F e E g G
/// d i`. Anything else writes the value as `%g` does.
fn printf(x: f64, spec: &str) -> String {
    let spec = spec.trim_start_matches('%');
    let mut chars = spec.chars().peekable();
    let (mut left, mut plus, mut space, mut zero, mut alt) = (false, false, false, false, false);
    while let Some(&c) = chars.peek() {
        match c {
            '-' => left = true,
            '+' => plus = true,
            ' ' => space = true,
            '0' => zero = true,
            '#' => alt = true,
            _ => break,
        }
        chars.next();
    }
    let mut width = String::new();
    while let Some(&c) = chars.peek().filter(|c| c.is_ascii_digit()) {
        width.push(c);
        chars.next();
    }
    let mut precision: Option<usize> = None;
    if chars.peek() == Some(&'.') {
        chars.next();
        let mut p = String::new();
        while let Some(&c) = chars.peek().filter(|c| c.is_ascii_digit()) {
            p.push(c);
            chars.next();
        }
        precision = Some(p.parse().unwrap_or(0));
    }
    let conv = chars.next().unwrap_or('g');
    let body = match conv {
        'f' | 'F' => format!("{:.*}", precision.unwrap_or(6), x),
        'e' | 'E' => {
            let p = precision.unwrap_or(6);
            let s = format!("{x:.p$e}");
            let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
            let e: i32 = e.parse().unwrap_or(0);
            let sign = if e < 0 { '-' } else { '+' };
            let t = format!("{m}e{sign}{:02}", e.abs());
            if conv == 'E' {
                t.to_uppercase()
            } else {
                t
            }
        }
        'd' | 'i' => format!("{}", x.round() as i64),
        'G' => format_g(x, precision.unwrap_or(6).max(1), alt).to_uppercase(),
        _ => format_g(x, precision.unwrap_or(6).max(1), alt),
    };
    let body = if x >= 0.0 && plus {
        format!("+{body}")
    } else if x >= 0.0 && space {
        format!(" {body}")
    } else {
        body
    };
    let width: usize = width.parse().unwrap_or(0);
    let n = body.chars().count();
    if n >= width {
        return body;
    }
    let pad = width - n;
    if left {
        body + &" ".repeat(pad)
    } else if zero {
        let (sign, digits) = match body.strip_prefix(['-', '+', ' ']) {
            Some(rest) => (&body[..1], rest),
            None => ("", body.as_str()),
        };
        format!("{sign}{}{digits}", "0".repeat(pad))
    } else {
        " ".repeat(pad) + &body
    }
}

/// What a pass of the discrete update is for: Modelica's `initial()` and
/// `terminal()`, and whether samples are active (the first pass of an
/// event; `sample(start, interval)` is true there at its instants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventFlags {
    pub initial: bool,
    pub instant: bool,
    pub terminal: bool,
}

/// What a pass of the discrete update did beside the discrete state: a
/// `reinit` set a state, a `terminate` (its index) acted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UpdateEffects {
    pub reinit: bool,
    pub terminate: Option<usize>,
}

/// A semi-explicit index-1 DAE (or an ODE), as the solver sees it.
///
/// See the [module documentation](self) for the mathematical form, the layout
/// of vectors and Jacobians, and the semantics of modes and events.
pub trait Model {
    // ----- sizes ---------------------------------------------------------

    /// Number of differential states `x`.
    fn n_states(&self) -> usize;

    /// Number of algebraic unknowns `z` (0 for an explicit ODE).
    fn n_algebraic(&self) -> usize {
        0
    }

    /// Number of relations (zero-crossing functions, and entries of the mode
    /// vector).
    fn n_zero_crossings(&self) -> usize {
        0
    }

    /// Number of outputs (every named variable of the model, see
    /// [`Model::outputs`]).
    fn n_outputs(&self) -> usize;

    // ----- names ---------------------------------------------------------

    /// Full name of state `i` (`"cylA.x"`), `i < n_states()`.
    fn state_name(&self, i: usize) -> &str;

    /// Full name of algebraic unknown `i`, `i < n_algebraic()`.
    fn algebraic_name(&self, _i: usize) -> &str {
        ""
    }

    /// Full name of output `i`, `i < n_outputs()`.
    fn output_name(&self, i: usize) -> &str;

    /// A human-readable form of relation `i` (`"cylA.x < 0"`), for messages.
    fn relation_name(&self, _i: usize) -> &str {
        ""
    }

    // ----- parameters ----------------------------------------------------

    /// Number of settable parameters.
    fn n_parameters(&self) -> usize {
        0
    }

    /// Full name of parameter `i` (`"F_A"`, `"divider.m_s"`).
    fn parameter_name(&self, _i: usize) -> &str {
        ""
    }

    /// Current value of parameter `i`.
    fn parameter(&self, _i: usize) -> f64 {
        f64::NAN
    }

    /// Set parameter `i` to `value`; derived parameters follow. Not a hot
    /// call (it may do work), but it must not be called during a run.
    fn set_parameter(&mut self, _i: usize, _value: f64) {}

    /// Whether parameter `i` is `final` (derived, not to be set by a user).
    fn parameter_is_final(&self, _i: usize) -> bool {
        false
    }

    /// Whether the structure of the model depends on parameter `i` (an
    /// array size, the condition of a conditional component): it was fixed
    /// when the model was translated, and only translating it again can
    /// change it.
    fn parameter_is_structural(&self, _i: usize) -> bool {
        false
    }

    /// The type of parameter `i`.
    fn parameter_type(&self, _i: usize) -> ValueType {
        ValueType::Real
    }

    /// The type of output `i`.
    fn output_type(&self, _i: usize) -> ValueType {
        ValueType::Real
    }

    /// The full name of enumeration `e` (see [`ValueType::Enumeration`]).
    fn enumeration_name(&self, _e: usize) -> &str {
        ""
    }

    /// The name of literal `k` (from 0) of enumeration `e`, if it has one.
    fn enumeration_literal(&self, _e: usize, _k: usize) -> Option<&str> {
        None
    }

    /// Index of the parameter called `name`, if any. Not a hot call.
    fn parameter_index(&self, name: &str) -> Option<usize> {
        (0..self.n_parameters()).find(|&i| self.parameter_name(i) == name)
    }

    // ----- start values --------------------------------------------------

    /// Start values: `x` (length `n_states()`) gets the initial states, `z`
    /// (length `n_algebraic()`) a guess for the algebraic unknowns, which the
    /// solver makes consistent (solves `g = 0` for `z` with `x` fixed).
    fn start(&self, x: &mut [f64], z: &mut [f64]);

    /// The states whose start values are only guesses: the model's initial
    /// equations (other than `x = <parameters>`, which [`Model::start`]
    /// applies) determine them, one equation per state. At `t0` the solver
    /// solves [`Model::initial_residual`] and `g = 0` together for these
    /// states and `z`, starting from the start values. Sorted; empty for a
    /// model without such equations.
    fn initial_unknowns(&self) -> &[usize] {
        &[]
    }

    /// The residuals of the initial equations (length
    /// `initial_unknowns().len()`) at `t, x, z`; they may read `der(x)`,
    /// which the model computes from `f`.
    fn initial_residual(&self, _t: f64, _x: &[f64], _z: &[f64], _modes: &[bool], _res: &mut [f64]) {
    }

    /// The dense Jacobian `∂(initial residual)/∂[x; z]`, column-major,
    /// `K × N` with `K = initial_unknowns().len()`, written into `jac`
    /// (zeroed by the caller). Returns `false` if not available (the solver
    /// then uses finite differences).
    fn initial_jacobian(
        &self,
        _t: f64,
        _x: &[f64],
        _z: &[f64],
        _modes: &[bool],
        _jac: &mut [f64],
    ) -> bool {
        false
    }

    // ----- the equations (hot) -------------------------------------------

    /// Evaluate `f` into `dx` (length `n_states()`) and the algebraic residual
    /// `g` into `res` (length `n_algebraic()`, empty for an ODE) at time `t`,
    /// states `x`, algebraic unknowns `z`, with the branches of all relations
    /// read from `modes`.
    fn eval(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], dx: &mut [f64], res: &mut [f64]);

    /// The dense Jacobian `∂[f; g]/∂[x; z]`, column-major, `N × N` with
    /// `N = n_states() + n_algebraic()`, written into `jac` (length `N*N`;
    /// the solver zeroes it before the call, so only non-zeros need be
    /// written). Returns `false` if the model has no analytic Jacobian, in
    /// which case the solver uses finite differences of [`Model::eval`].
    fn jacobian_dense(
        &self,
        _t: f64,
        _x: &[f64],
        _z: &[f64],
        _modes: &[bool],
        _jac: &mut [f64],
    ) -> bool {
        false
    }

    /// The fixed sparsity pattern of the Jacobian as `(row, column)` pairs
    /// (each pair at most once), valid for every mode vector. Empty if the
    /// model offers no sparse Jacobian.
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &[]
    }

    /// The values of the Jacobian at the entries of
    /// [`Model::jacobian_pattern`], in the same order, written into `values`
    /// (length = pattern length). Returns `false` if not available.
    fn jacobian_sparse(
        &self,
        _t: f64,
        _x: &[f64],
        _z: &[f64],
        _modes: &[bool],
        _values: &mut [f64],
    ) -> bool {
        false
    }

    // ----- relations and events (hot) ------------------------------------

    /// The zero-crossing functions of all relations into `zc` (length
    /// `n_zero_crossings()`), with the sign convention of the
    /// [module documentation](self). Must be continuous in `t, x, z` for
    /// fixed `modes`.
    fn zero_crossings(&self, _t: f64, _x: &[f64], _z: &[f64], _modes: &[bool], _zc: &mut [f64]) {}

    /// Compute the modes from the relations themselves at `t` (used at the
    /// start, with consistent `x`, `z`). `modes` has length
    /// `n_zero_crossings()`; on entry it holds a guess (all `false` at the
    /// first call), which a model whose relations depend on each other may
    /// use to evaluate nested branches.
    fn initial_modes(&self, _t: f64, _x: &[f64], _z: &[f64], _modes: &mut [bool]) {}

    /// Whether relation `i` holds where its zero-crossing function is 0
    /// (`<=`, `>=`), or not (`<`, `>`): at an event the solver sets each
    /// mode to what its relation gives there.
    fn relation_inclusive(&self, _i: usize) -> bool {
        false
    }

    /// Whether relation `i` depends on time and parameters only (a time
    /// event, hit exactly rather than searched for).
    fn is_time_relation(&self, _i: usize) -> bool {
        false
    }

    /// The first instant strictly after `t` at which some time relation
    /// changes value, or `f64::INFINITY` if there is none.
    fn next_time_event(&self, _t: f64) -> f64 {
        f64::INFINITY
    }

    /// The solver stands exactly at a time-event instant `t` announced by
    /// [`Model::next_time_event`]: set the mode of every time relation to its
    /// value just after `t`. Other modes must be left untouched.
    fn time_event_modes(&self, _t: f64, _modes: &mut [bool]) {}

    // ----- the discrete state (see the module documentation) ---------------

    /// Number of discrete variables held between events.
    fn n_discrete(&self) -> usize {
        0
    }

    /// The name of discrete variable `i` (`$when3` for the hidden condition
    /// of a when-equation).
    fn discrete_name(&self, _i: usize) -> &str {
        ""
    }

    /// The start values of the discrete variables into `d` (length
    /// [`Model::n_discrete`]): their `pre` values at initialization.
    fn discrete_start(&self, _d: &mut [f64]) {}

    /// The discrete state in force into `d`.
    fn discrete(&self, _d: &mut [f64]) {}

    /// Hold `d` as the discrete state until it is set again: every
    /// evaluation reads it, and `pre` is `d` too.
    fn set_discrete(&self, _d: &[f64]) {}

    /// Within an event iteration pass: the discrete values every
    /// evaluation reads become `d`, the `pre` values stay those held
    /// before (the last [`Model::set_discrete`]).
    fn set_discrete_current(&self, _d: &[f64]) {}

    /// The discrete update at `(t, x, z)` with the modes in force: the new
    /// values of the discrete variables into `d`, from the `pre` values
    /// held and the current values (which the continuous equations read,
    /// [`Model::set_discrete_current`]), and into `x_new` (a copy of `x`
    /// on entry) the states a `reinit` sets. Returns what else happened.
    #[allow(clippy::too_many_arguments)]
    fn discrete_update(
        &self,
        _t: f64,
        _x: &[f64],
        _z: &[f64],
        _modes: &[bool],
        _flags: EventFlags,
        _d: &mut [f64],
        _x_new: &mut [f64],
    ) -> UpdateEffects {
        UpdateEffects::default()
    }

    /// The message of `terminate` number `i` (see [`UpdateEffects`]).
    fn terminate_message(&self, _i: usize) -> &str {
        ""
    }

    // ----- checks and scaling ---------------------------------------------

    /// The nominal value of unknown `i` of `[x; z]`, NaN where none is
    /// declared: the default absolute tolerance of the unknown is `rtol`
    /// times its magnitude.
    fn nominal(&self, _i: usize) -> f64 {
        f64::NAN
    }

    /// Number of run-time checks (see the [module documentation](self)).
    fn n_checks(&self) -> usize {
        0
    }

    /// The static facts of check `i`.
    fn check_info(&self, _i: usize) -> CheckInfo<'_> {
        CheckInfo::default()
    }

    /// Evaluate the conditions of all checks at `(t, x, z)` into `holds`
    /// (length [`Model::n_checks`]): true where the check holds. Not
    /// allocating, as the hot calls.
    fn checks(&self, _t: f64, _x: &[f64], _z: &[f64], _modes: &[bool], _holds: &mut [bool]) {}

    /// The message of check `i` at `(t, x, z)`, with the values it shows.
    /// Not a hot call (it allocates).
    fn check_message(&self, _i: usize, _t: f64, _x: &[f64], _z: &[f64], _modes: &[bool]) -> String {
        String::new()
    }

    // ----- outputs (hot) -------------------------------------------------

    /// Every named variable of the model (states, algebraic unknowns, and
    /// the other variables the compiler eliminated) into `y` (length
    /// `n_outputs()`), named by [`Model::output_name`].
    fn outputs(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], y: &mut [f64]);
}

/// Error of a by-name parameter change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParameterError {
    /// No parameter of that name.
    #[error("the model has no parameter `{0}`")]
    Unknown(String),
    /// The value is not a finite number.
    #[error("parameter `{name}` must be finite, got {value}")]
    NotFinite {
        /// the parameter
        name: String,
        /// the rejected value
        value: f64,
    },
    /// The parameter is `final` in the model: its value is part of the
    /// model's definition, not a setting.
    #[error("parameter `{0}` is final and cannot be set")]
    Final(String),
    /// The structure of the model depends on the parameter: a compiled
    /// model cannot change it.
    #[error(
        "parameter `{0}` is structural (the model's structure depends on it): \
         it was fixed when the model was compiled; change it in the model (or \
         with `hydro simulate --set`, which translates the model again)"
    )]
    Structural(String),
    /// The value is not one the parameter's type has (a fraction for an
    /// Integer, 2 for a Boolean, 0 for an enumeration).
    #[error("parameter `{name}` is {ty}: {value} is not one of its values")]
    Type {
        /// the parameter
        name: String,
        /// its type, in words
        ty: String,
        /// the rejected value
        value: f64,
    },
}

/// Set the parameter called `name` to `value` (not a `final` one, nor a
/// non-finite value).
pub fn set_parameter_by_name<M: Model + ?Sized>(
    model: &mut M,
    name: &str,
    value: f64,
) -> Result<(), ParameterError> {
    let i = model
        .parameter_index(name)
        .ok_or_else(|| ParameterError::Unknown(name.to_string()))?;
    if model.parameter_is_final(i) {
        return Err(ParameterError::Final(name.to_string()));
    }
    if model.parameter_is_structural(i) {
        return Err(ParameterError::Structural(name.to_string()));
    }
    if !value.is_finite() {
        return Err(ParameterError::NotFinite {
            name: name.to_string(),
            value,
        });
    }
    check_parameter_value(model, i, value)?;
    model.set_parameter(i, value);
    Ok(())
}

/// Whether `value` is one of the values of parameter `i`'s type.
pub fn check_parameter_value<M: Model + ?Sized>(
    model: &M,
    i: usize,
    value: f64,
) -> Result<(), ParameterError> {
    let (ok, ty) = match model.parameter_type(i) {
        ValueType::Real => (true, String::new()),
        ValueType::Integer => (value.fract() == 0.0, "an Integer".to_string()),
        ValueType::Boolean => (value == 0.0 || value == 1.0, "a Boolean".to_string()),
        ValueType::Enumeration(e) => {
            let n = (0..)
                .take_while(|&k| model.enumeration_literal(e, k).is_some())
                .count();
            (
                value.fract() == 0.0 && value >= 1.0 && value <= n as f64,
                format!("of the enumeration `{}`", model.enumeration_name(e)),
            )
        }
    };
    if ok {
        Ok(())
    } else {
        Err(ParameterError::Type {
            name: model.parameter_name(i).to_string(),
            ty,
            value,
        })
    }
}

/// The value of a setting written for parameter `i` on a command line: a
/// number, `true`/`false` for a Boolean, or an enumeration literal
/// (`hold`, `Mode.hold`, or its full name).
pub fn parse_parameter_value<M: Model + ?Sized>(model: &M, i: usize, text: &str) -> Option<f64> {
    let text = text.trim();
    match model.parameter_type(i) {
        ValueType::Boolean => match text {
            "true" => return Some(1.0),
            "false" => return Some(0.0),
            _ => {}
        },
        ValueType::Enumeration(e) => {
            let lit = text.rsplit('.').next().unwrap_or(text);
            let prefix_ok = match text.rsplit_once('.') {
                None => true,
                Some((p, _)) => {
                    let full = model.enumeration_name(e);
                    full == p || full.ends_with(&format!(".{p}"))
                }
            };
            if prefix_ok {
                let mut k = 0;
                while let Some(l) = model.enumeration_literal(e, k) {
                    if l == lit {
                        return Some((k + 1) as f64);
                    }
                    k += 1;
                }
            }
        }
        _ => {}
    }
    text.parse::<f64>().ok()
}

/// [`Model::initial_modes`] from the zero-crossing functions: relation `i`
/// holds where its function is positive, or zero and `inclusive(i)` (`<=`,
/// `>=`). Nested branches may make one relation's function depend on
/// another's mode, so the modes are iterated to a fixed point (at most four
/// rounds, from the guess in `modes`). What the compiled and the interpreted
/// models both do; not a hot call (allocates).
pub fn modes_from_relations<M: Model + ?Sized>(
    model: &M,
    t: f64,
    x: &[f64],
    z: &[f64],
    modes: &mut [bool],
    inclusive: impl Fn(usize) -> bool,
) {
    let mut zc = vec![0.0; modes.len()];
    for _ in 0..4 {
        model.zero_crossings(t, x, z, modes, &mut zc);
        let mut changed = false;
        for (i, (m, &g)) in modes.iter_mut().zip(&zc).enumerate() {
            let holds = g > 0.0 || (g == 0.0 && inclusive(i));
            if *m != holds {
                *m = holds;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Name of unknown `k` of `y = [x; z]` (empty for a model without
/// unknowns).
pub fn unknown_name<M: Model + ?Sized>(model: &M, k: usize) -> &str {
    let n = model.n_states();
    if k < n {
        model.state_name(k)
    } else if k - n < model.n_algebraic() {
        model.algebraic_name(k - n)
    } else {
        ""
    }
}

/// Check an analytic Jacobian against central finite differences of
/// [`Model::eval`]; returns the largest relative deviation
/// `|J - J_fd| / (|J_fd| + scale + noise)` over all entries, where `scale`
/// is the largest `|J_fd|` in the row times `1e-6` and `noise` the roundoff
/// of the difference quotient. Not a hot call (allocates).
/// Returns `None` if the model has no dense Jacobian.
pub fn jacobian_fd_deviation<M: Model + ?Sized>(
    model: &M,
    t: f64,
    x: &[f64],
    z: &[f64],
    modes: &[bool],
) -> Option<f64> {
    let n = model.n_states();
    let m = model.n_algebraic();
    let nn = n + m;
    let mut jac = vec![0.0; nn * nn];
    if !model.jacobian_dense(t, x, z, modes, &mut jac) {
        return None;
    }
    let mut y: Vec<f64> = x.iter().chain(z.iter()).copied().collect();
    let mut fp = vec![0.0; nn];
    let mut fm = vec![0.0; nn];
    let mut fd = vec![0.0; nn * nn];
    // the roundoff of each difference quotient, 1e3·eps·|terms of f_i|/h
    // (the terms estimated as |f_i| + Σ_k |J_ik·y_k|: a residual near 0 is
    // a difference of large terms): an entry smaller than it is beyond
    // what the differences can resolve (a force balance of 5e4 N against
    // an angle of 2e-4 rad, stepped by 2e-10)
    let mut noise = vec![0.0; nn * nn];
    let terms: Vec<f64> = (0..nn)
        .map(|i| (0..nn).map(|k| (jac[i + k * nn] * y[k]).abs()).sum::<f64>())
        .collect();
    for j in 0..nn {
        let yj = y[j];
        let h = 1e-6 * yj.abs().max(1e-6);
        y[j] = yj + h;
        {
            let (xa, za) = y.split_at(n);
            let (a, b) = fp.split_at_mut(n);
            model.eval(t, xa, za, modes, a, b);
        }
        y[j] = yj - h;
        {
            let (xa, za) = y.split_at(n);
            let (a, b) = fm.split_at_mut(n);
            model.eval(t, xa, za, modes, a, b);
        }
        y[j] = yj;
        for i in 0..nn {
            fd[i + j * nn] = (fp[i] - fm[i]) / (2.0 * h);
            let size = fp[i].abs().max(fm[i].abs()) + terms[i];
            noise[i + j * nn] = 1e3 * f64::EPSILON * size / h;
        }
    }
    let mut worst: f64 = 0.0;
    for i in 0..nn {
        let row_scale = (0..nn).map(|j| fd[i + j * nn].abs()).fold(0.0, f64::max) * 1e-6;
        for j in 0..nn {
            let a = jac[i + j * nn];
            let b = fd[i + j * nn];
            let dev = (a - b).abs() / (b.abs() + row_scale + noise[i + j * nn] + 1e-300);
            worst = worst.max(dev);
        }
    }
    Some(worst)
}
