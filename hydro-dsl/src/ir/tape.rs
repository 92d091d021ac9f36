//! The tape's data: instructions, relations, parameters, checks, and the
//! programs of each entry point. Pure data (its interpreter is in
//! `interp`).

use crate::ast::BinOp;
use crate::flat::{AssertLevel, BaseType, Builtin, CheckKind, EnumType, Expr, Format};

pub type Reg = u32;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    Const(f64),
    Time,
    State(u32),
    Alg(u32),
    Param(u32),
    /// The mode of relation `i`: 1.0 when the relation holds, else 0.0.
    Mode(u32),
    Neg(Reg),
    Add(Reg, Reg),
    Sub(Reg, Reg),
    Mul(Reg, Reg),
    Div(Reg, Reg),
    Pow(Reg, Reg),
    /// A one-argument function (no event: inside `noEvent`, or smooth).
    F1(Builtin, Reg),
    /// `atan2`, or `min`/`max` inside `noEvent`.
    F2(Builtin, Reg, Reg),
    /// A comparison evaluated on the spot (inside `noEvent`): 1.0 or 0.0.
    Cmp(BinOp, Reg, Reg),
    And(Reg, Reg),
    Or(Reg, Reg),
    Not(Reg),
    /// `if c != 0 then a else b`.
    Select(Reg, Reg, Reg),
    /// Entry `i` of the discrete state ([`Tape::discrete_entries`]): the
    /// value of a discrete variable, a flag of the update
    /// ([`Tape::FLAG_INITIAL`], …), or a `pre` value ([`Tape::pre_entry`]).
    Disc(u32),
    /// `sample(start, interval)` where `active` (the first pass of an
    /// event) is nonzero: 1.0 at `t = start + k·interval`, else 0.0
    /// ([`sample_instant`]).
    Sample(Reg, Reg, Reg),
}

/// Whether `t` is an instant `start + k·interval` (k = 0, 1, …) of a
/// sample: the solver steps onto `start + k·interval` computed from `k`
/// ([`next_sample`]), so the test is exact, and no drift accumulates.
#[inline]
pub fn sample_instant(t: f64, start: f64, interval: f64) -> bool {
    if t.is_nan() || t < start || interval.is_nan() || interval <= 0.0 {
        return false;
    }
    let k = ((t - start) / interval).round();
    start + k * interval == t
}

/// The first instant `start + k·interval` after `t`.
#[inline]
pub fn next_sample(t: f64, start: f64, interval: f64) -> f64 {
    if interval.is_nan() || interval <= 0.0 || !start.is_finite() {
        return f64::INFINITY;
    }
    if t < start {
        return start;
    }
    let mut k = ((t - start) / interval).floor();
    while start + k * interval <= t {
        k += 1.0;
    }
    while k > 0.0 && start + (k - 1.0) * interval > t {
        k -= 1.0;
    }
    start + k * interval
}

impl Op {
    pub(super) fn key(&self) -> (u8, u64, u64, u64) {
        use Op::*;
        let b = |x: &Builtin| *x as u64;
        let c = |x: &BinOp| *x as u64;
        match self {
            Const(v) => (0, v.to_bits(), 0, 0),
            Time => (1, 0, 0, 0),
            State(i) => (2, *i as u64, 0, 0),
            Alg(i) => (3, *i as u64, 0, 0),
            Param(i) => (4, *i as u64, 0, 0),
            Mode(i) => (5, *i as u64, 0, 0),
            Neg(a) => (6, *a as u64, 0, 0),
            Add(a, b2) => (7, *a as u64, *b2 as u64, 0),
            Sub(a, b2) => (8, *a as u64, *b2 as u64, 0),
            Mul(a, b2) => (9, *a as u64, *b2 as u64, 0),
            Div(a, b2) => (10, *a as u64, *b2 as u64, 0),
            Pow(a, b2) => (11, *a as u64, *b2 as u64, 0),
            F1(f, a) => (12, b(f), *a as u64, 0),
            F2(f, a, b2) => (13, b(f), *a as u64, *b2 as u64),
            Cmp(o, a, b2) => (14, c(o), *a as u64, *b2 as u64),
            And(a, b2) => (15, *a as u64, *b2 as u64, 0),
            Or(a, b2) => (16, *a as u64, *b2 as u64, 0),
            Not(a) => (17, *a as u64, 0, 0),
            Select(x, a, b2) => (18, *x as u64, *a as u64, *b2 as u64),
            Disc(i) => (19, *i as u64, 0, 0),
            Sample(s, i, a) => (20, *s as u64, *i as u64, *a as u64),
        }
    }

    /// The registers this instruction reads.
    pub fn args(&self) -> Vec<Reg> {
        use Op::*;
        match *self {
            Const(_) | Time | State(_) | Alg(_) | Param(_) | Mode(_) | Disc(_) => vec![],
            Neg(a) | F1(_, a) | Not(a) => vec![a],
            Add(a, b)
            | Sub(a, b)
            | Mul(a, b)
            | Div(a, b)
            | Pow(a, b)
            | F2(_, a, b)
            | Cmp(_, a, b)
            | And(a, b)
            | Or(a, b) => vec![a, b],
            Select(c, a, b) | Sample(c, a, b) => vec![c, a, b],
        }
    }
}

/// A relation (zero-crossing function) of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Relation {
    /// The register of the zero-crossing function: positive where the
    /// relation holds.
    pub zc: Reg,
    /// `<=`/`>=` hold at equality; `<`/`>` do not.
    pub inclusive: bool,
    /// Text for messages (`cylA.x < 0`).
    pub text: String,
    /// For `time >= c` and the like: the threshold `c` (parameters only),
    /// and whether the relation holds after it (`time >= c`) or before it
    /// (`time < c`).
    pub time_event: Option<(Expr, bool)>,
}

/// A parameter of the compiled model.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub name: String,
    /// Its value expression, over earlier parameters (`Expr::Var` of
    /// parameter variables, renumbered to parameter indices).
    pub binding: Expr,
    pub final_: bool,
    /// The structure of the model depends on it (see
    /// [`crate::flat::Var::structural`]): it cannot be set without
    /// flattening again.
    pub structural: bool,
    pub unit: Option<String>,
    /// Its type: `Real`, `Integer`, `Boolean`, or an enumeration.
    pub ty: BaseType,
}

/// A part of the message of a check.
#[derive(Debug, Clone, PartialEq)]
pub enum MessageOp {
    Text(String),
    Value(Reg, Format),
}

/// A run-time check: an assertion, or the `min`/`max` range of a variable
/// or parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The register of the condition: nonzero where the check holds.
    pub cond: Reg,
    pub level: AssertLevel,
    pub kind: CheckKind,
    pub message: Vec<MessageOp>,
    /// `file:line:column` of the check.
    pub location: String,
    /// The condition reads parameters and constants only: it is checked
    /// before the run.
    pub parameters_only: bool,
    /// The variable of a range check.
    pub variable: Option<String>,
}

/// The compiled model: one tape and the programs over it.
#[derive(Debug, Clone)]
pub struct Tape {
    pub name: String,
    /// The model's `experiment` annotation.
    pub experiment: crate::flat::Experiment,
    pub ops: Vec<Op>,
    pub n_states: usize,
    pub n_alg: usize,
    pub state_names: Vec<String>,
    pub alg_names: Vec<String>,
    /// Parameters in dependency order: a binding reads earlier parameters only.
    pub params: Vec<Parameter>,
    /// Start values of the states and guesses of the algebraic unknowns,
    /// over parameters (`Expr::Var(i)` is parameter `i`).
    pub start_x: Vec<Expr>,
    pub start_z: Vec<Expr>,
    pub relations: Vec<Relation>,
    /// The run-time checks, and the program that computes their
    /// conditions and message values.
    pub checks: Vec<Check>,
    pub prog_checks: Vec<u32>,
    /// The nominal values of `[x; z]` over parameters, where declared.
    pub nominal: Vec<Option<Expr>>,
    /// The enumeration types the model uses.
    pub enums: Vec<EnumType>,
    /// The types of the outputs (Integer, Boolean and enumeration
    /// variables are written as integers).
    pub output_types: Vec<BaseType>,
    /// Registers of `f` (length n_states) and of the residuals `g` (n_alg).
    pub f: Vec<Reg>,
    pub g: Vec<Reg>,
    /// Non-zeros of `∂[f;g]/∂[x;z]`: (row, column, register).
    pub jac: Vec<(usize, usize, Reg)>,
    pub outputs: Vec<(String, Reg)>,
    /// Instruction indices needed by each entry point, in order.
    pub prog_eval: Vec<u32>,
    pub prog_jac: Vec<u32>,
    pub prog_zc: Vec<u32>,
    pub prog_out: Vec<u32>,
    /// The initialization problem beyond start values: the states whose
    /// start values are only guesses (sorted), the residuals of the initial
    /// equations that determine them (as many), and the non-zeros of
    /// `∂res/∂[x;z]` (row, column, register). At t0 the solver solves these
    /// residuals and `g = 0` together for those states and `z`.
    pub init_states: Vec<usize>,
    pub init_res: Vec<Reg>,
    pub init_jac: Vec<(usize, usize, Reg)>,
    pub prog_init: Vec<u32>,
    pub prog_init_jac: Vec<u32>,
    /// The discrete state: the discrete variables (see
    /// [`crate::analysis::Sorted::discrete`]), their types and start values
    /// (over parameters). `Op::Disc(i)` reads entry `i`; entries past them
    /// are the flags of the update.
    pub discrete_names: Vec<String>,
    pub discrete_types: Vec<BaseType>,
    pub discrete_start: Vec<Expr>,
    /// The discrete update: the registers of the new values (one per
    /// discrete variable), the reinitializations (condition, state, new
    /// value), the terminations (condition, message), and its program.
    pub update: Vec<Reg>,
    pub reinits: Vec<(Reg, u32, Reg)>,
    pub terminates: Vec<(Reg, String)>,
    pub prog_update: Vec<u32>,
    /// The samples' (start, interval), over parameters: their instants are
    /// time events.
    pub samples: Vec<(Expr, Expr)>,
}

impl Tape {
    /// The flags of the discrete update, entries `n_discrete + FLAG_…` of
    /// the discrete state: 1.0 in the update at initialization, in the
    /// first pass of an event (where samples are true), and at the end.
    pub const FLAG_INITIAL: usize = 0;
    pub const FLAG_INSTANT: usize = 1;
    pub const FLAG_TERMINAL: usize = 2;
    pub const N_FLAGS: usize = 3;

    pub fn n_discrete(&self) -> usize {
        self.discrete_names.len()
    }

    /// The entries of the discrete state of a model with `nd` discrete
    /// variables: their values (read by every equation), the flags of the
    /// update, then their `pre` values (the values held before the event;
    /// equal to the values between events).
    pub const fn discrete_entries(nd: usize) -> usize {
        2 * nd + Self::N_FLAGS
    }

    /// The entry of the `pre` value of discrete variable `i`.
    pub const fn pre_entry(nd: usize, i: usize) -> usize {
        nd + Self::N_FLAGS + i
    }

    /// The instructions needed to compute the registers `roots`, in tape
    /// order (a program of one's own over the tape).
    pub fn program_for(&self, roots: &[Reg]) -> Vec<u32> {
        program(&self.ops, &mut roots.iter().copied())
    }
}

/// The instructions needed for `roots`, in tape order.
pub(super) fn program(ops: &[Op], roots: &mut dyn Iterator<Item = Reg>) -> Vec<u32> {
    let mut need = vec![false; ops.len()];
    let mut stack: Vec<Reg> = roots.collect();
    while let Some(r) = stack.pop() {
        if need[r as usize] {
            continue;
        }
        need[r as usize] = true;
        stack.extend(ops[r as usize].args());
    }
    (0..ops.len() as u32)
        .filter(|&i| need[i as usize])
        .collect()
}
