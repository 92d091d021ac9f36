//! Phase 5: the one IR both backends share.
//!
//! A sorted model is lowered to a *tape*: straight-line instructions in SSA
//! form over `f64` registers, with common subexpressions shared (hash
//! consing). Relations outside `noEvent` become zero-crossing functions and
//! read their branch from the mode vector. The Jacobian is obtained by
//! symbolic forward differentiation of the tape, which adds instructions to
//! the same tape (so f, the Jacobian and the outputs share their
//! subexpressions) and yields the sparsity pattern. Programs are the
//! instruction lists needed for each entry point (`eval`, the Jacobian, the
//! zero crossings, the outputs). The interpreter evaluates them here; the
//! native backend prints them as Rust.

use std::collections::HashMap;

use crate::analysis::{augment, Sorted, Step, Unknown};
use crate::ast::{BinOp, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{
    AssertLevel, BaseType, Builtin, CheckKind, EnumType, Expr, FlatModel, Format, MessagePart,
    VarId, Variability,
};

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
}

impl Op {
    fn key(&self) -> (u8, u64, u64, u64) {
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
        }
    }

    /// The registers this instruction reads.
    pub fn args(&self) -> Vec<Reg> {
        use Op::*;
        match *self {
            Const(_) | Time | State(_) | Alg(_) | Param(_) | Mode(_) => vec![],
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
            Select(c, a, b) => vec![c, a, b],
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
}

struct Lower<'a> {
    m: &'a FlatModel,
    ops: Vec<Op>,
    cse: HashMap<(u8, u64, u64, u64), Reg>,
    /// Register of each variable / derivative already known.
    reg: HashMap<Unknown, Reg>,
    param_index: HashMap<VarId, u32>,
    relations: Vec<Relation>,
    rel_index: HashMap<(u8, Reg, Reg), u32>,
}

impl<'a> Lower<'a> {
    fn push(&mut self, op: Op) -> Reg {
        let key = op.key();
        if let Some(&r) = self.cse.get(&key) {
            return r;
        }
        let r = self.ops.len() as Reg;
        self.ops.push(op);
        self.cse.insert(key, r);
        r
    }

    fn konst(&mut self, v: f64) -> Reg {
        self.push(Op::Const(v))
    }

    fn is_const(&self, r: Reg, v: f64) -> bool {
        matches!(self.ops[r as usize], Op::Const(c) if c == v)
    }

    // Peephole-simplifying constructors (used heavily by differentiation).
    fn add(&mut self, a: Reg, b: Reg) -> Reg {
        if self.is_const(a, 0.0) {
            return b;
        }
        if self.is_const(b, 0.0) {
            return a;
        }
        if let (Op::Const(x), Op::Const(y)) = (self.ops[a as usize], self.ops[b as usize]) {
            return self.konst(x + y);
        }
        self.push(Op::Add(a, b))
    }
    fn sub(&mut self, a: Reg, b: Reg) -> Reg {
        if self.is_const(b, 0.0) {
            return a;
        }
        if self.is_const(a, 0.0) {
            return self.neg(b);
        }
        if let (Op::Const(x), Op::Const(y)) = (self.ops[a as usize], self.ops[b as usize]) {
            return self.konst(x - y);
        }
        self.push(Op::Sub(a, b))
    }
    fn mul(&mut self, a: Reg, b: Reg) -> Reg {
        if self.is_const(a, 0.0) || self.is_const(b, 0.0) {
            return self.konst(0.0);
        }
        if self.is_const(a, 1.0) {
            return b;
        }
        if self.is_const(b, 1.0) {
            return a;
        }
        if let (Op::Const(x), Op::Const(y)) = (self.ops[a as usize], self.ops[b as usize]) {
            return self.konst(x * y);
        }
        self.push(Op::Mul(a, b))
    }
    fn div(&mut self, a: Reg, b: Reg) -> Reg {
        if self.is_const(a, 0.0) {
            return self.konst(0.0);
        }
        if self.is_const(b, 1.0) {
            return a;
        }
        self.push(Op::Div(a, b))
    }
    fn neg(&mut self, a: Reg) -> Reg {
        match self.ops[a as usize] {
            Op::Const(x) => self.konst(-x),
            Op::Neg(b) => b,
            _ => self.push(Op::Neg(a)),
        }
    }

    fn unknown_name(&self, u: Unknown) -> String {
        match u {
            Unknown::Var(v) => self.m.vars[v].name.clone(),
            Unknown::Der(v) => format!("der({})", self.m.vars[v].name),
        }
    }

    fn lower(&mut self, e: &Expr, no_event: bool) -> Result<Reg, Diagnostic> {
        Ok(match e {
            Expr::Num(v) => self.konst(*v),
            Expr::Bool(b) => self.konst(if *b { 1.0 } else { 0.0 }),
            Expr::Str(_) => {
                return Err(Diagnostic::error(
                    "strings cannot be used in equations",
                    crate::source::Span::default(),
                    "",
                ))
            }
            Expr::Time => self.push(Op::Time),
            Expr::Var(v) => {
                let var = &self.m.vars[*v];
                match var.variability {
                    Variability::Constant => {
                        let value = eval_const(self.m, var.binding.as_ref(), 0)?;
                        self.konst(value)
                    }
                    Variability::Parameter => {
                        let i = self.param_index[v];
                        self.push(Op::Param(i))
                    }
                    _ => match self.reg.get(&Unknown::Var(*v)) {
                        Some(&r) => r,
                        None => {
                            return Err(Diagnostic::error(
                                format!(
                                    "internal error: `{}` is used before it is computed",
                                    var.name
                                ),
                                var.span,
                                "",
                            ))
                        }
                    },
                }
            }
            Expr::Der(v) => match self.reg.get(&Unknown::Der(*v)) {
                Some(&r) => r,
                None => {
                    return Err(Diagnostic::error(
                        format!(
                            "internal error: `der({})` is used before it is computed",
                            self.m.vars[*v].name
                        ),
                        self.m.vars[*v].span,
                        "",
                    ))
                }
            },
            Expr::Unary(UnOp::Neg, a) => {
                let a = self.lower(a, no_event)?;
                self.neg(a)
            }
            Expr::Unary(UnOp::Plus, a) => self.lower(a, no_event)?,
            Expr::Unary(UnOp::Not, a) => {
                let a = self.lower(a, no_event)?;
                self.push(Op::Not(a))
            }
            Expr::Binary(op, a, b) => {
                if op.is_relation() {
                    return self.relation(*op, a, b, no_event);
                }
                let (ra, rb) = (self.lower(a, no_event)?, self.lower(b, no_event)?);
                match op.scalar() {
                    BinOp::Add => self.add(ra, rb),
                    BinOp::Sub => self.sub(ra, rb),
                    BinOp::Mul => self.mul(ra, rb),
                    BinOp::Div => self.div(ra, rb),
                    BinOp::Pow => self.push(Op::Pow(ra, rb)),
                    BinOp::And => self.push(Op::And(ra, rb)),
                    BinOp::Or => self.push(Op::Or(ra, rb)),
                    _ => unreachable_rel(),
                }
            }
            Expr::If(branches, other) => {
                let mut acc = self.lower(other, no_event)?;
                for (c, v) in branches.iter().rev() {
                    let rc = self.lower(c, no_event)?;
                    let rv = self.lower(v, no_event)?;
                    acc = if rv == acc {
                        acc
                    } else {
                        self.push(Op::Select(rc, rv, acc))
                    };
                }
                acc
            }
            Expr::Builtin(b, args) => self.builtin(*b, args, no_event)?,
        })
    }

    fn builtin(&mut self, b: Builtin, args: &[Expr], no_event: bool) -> Result<Reg, Diagnostic> {
        use Builtin::*;
        match b {
            NoEvent => self.lower(&args[0], true),
            Smooth => self.lower(&args[1], no_event),
            Abs if !no_event => {
                // abs(x) = if x >= 0 then x else -x, with an event at x = 0.
                let x = &args[0];
                let m = self.relation(BinOp::Ge, x, &Expr::Num(0.0), false)?;
                let r = self.lower(x, false)?;
                let n = self.neg(r);
                Ok(self.push(Op::Select(m, r, n)))
            }
            Sign if !no_event => {
                let x = &args[0];
                let pos = self.relation(BinOp::Gt, x, &Expr::Num(0.0), false)?;
                let negr = self.relation(BinOp::Lt, x, &Expr::Num(0.0), false)?;
                let (one, mone, zero) = (self.konst(1.0), self.konst(-1.0), self.konst(0.0));
                let inner = self.push(Op::Select(negr, mone, zero));
                Ok(self.push(Op::Select(pos, one, inner)))
            }
            Min | Max if !no_event => {
                let op = if b == Min { BinOp::Lt } else { BinOp::Gt };
                let m = self.relation(op, &args[0], &args[1], false)?;
                let (a, c) = (self.lower(&args[0], false)?, self.lower(&args[1], false)?);
                Ok(self.push(Op::Select(m, a, c)))
            }
            Min | Max | Atan2 => {
                let (a, c) = (
                    self.lower(&args[0], no_event)?,
                    self.lower(&args[1], no_event)?,
                );
                Ok(self.push(Op::F2(b, a, c)))
            }
            _ => {
                let a = self.lower(&args[0], no_event)?;
                if let Op::Const(v) = self.ops[a as usize] {
                    return Ok(self.konst(eval_f1(b, v)));
                }
                Ok(self.push(Op::F1(b, a)))
            }
        }
    }

    fn relation(
        &mut self,
        op: BinOp,
        a: &Expr,
        b: &Expr,
        no_event: bool,
    ) -> Result<Reg, Diagnostic> {
        let (ra, rb) = (self.lower(a, no_event)?, self.lower(b, no_event)?);
        if no_event || matches!(op, BinOp::Eq | BinOp::Ne) {
            return Ok(self.push(Op::Cmp(op, ra, rb)));
        }
        // zc > 0 where the relation holds.
        let (zc, inclusive) = match op {
            BinOp::Gt => (self.sub(ra, rb), false),
            BinOp::Ge => (self.sub(ra, rb), true),
            BinOp::Lt => (self.sub(rb, ra), false),
            _ => (self.sub(rb, ra), true),
        };
        if let Op::Const(c) = self.ops[zc as usize] {
            let holds = c > 0.0 || (c == 0.0 && inclusive);
            return Ok(self.konst(if holds { 1.0 } else { 0.0 }));
        }
        let key = (op as u8, ra, rb);
        let i = match self.rel_index.get(&key) {
            Some(&i) => i,
            None => {
                let i = self.relations.len() as u32;
                let text = format!(
                    "{} {} {}",
                    self.m.expr_text(a),
                    op.symbol(),
                    self.m.expr_text(b)
                );
                let time_event = time_threshold(self.m, op, a, b)
                    .map(|(c, after)| (renumber(self.m, &c, &self.param_index), after));
                self.relations.push(Relation {
                    zc,
                    inclusive,
                    text,
                    time_event,
                });
                self.rel_index.insert(key, i);
                i
            }
        };
        Ok(self.push(Op::Mode(i)))
    }
}

fn unreachable_rel() -> Reg {
    // Relations are handled before; keep the match total without panicking.
    0
}

/// The threshold `c` of a relation of time and parameters only, and whether
/// it holds after `c` (else before): `time OP c`, `c OP time`, or any
/// `a OP b` with `a - b = A·time + B`, `A` a nonzero number and `B` of
/// parameters (`time - t0 > 1`, `2*time >= T`), at `c = -B/A`.
fn time_threshold(m: &FlatModel, op: BinOp, a: &Expr, b: &Expr) -> Option<(Expr, bool)> {
    let param_only = |e: &Expr| {
        let mut ok = true;
        e.visit(&mut |s| match s {
            Expr::Var(v) if m.is_unknown(*v) => ok = false,
            Expr::Der(_) | Expr::Time => ok = false,
            _ => {}
        });
        ok
    };
    match (a, b) {
        // time > c, time >= c hold after c; time < c, time <= c before.
        (Expr::Time, c) if param_only(c) => Some((c.clone(), matches!(op, BinOp::Gt | BinOp::Ge))),
        (c, Expr::Time) if param_only(c) => Some((c.clone(), matches!(op, BinOp::Lt | BinOp::Le))),
        _ => {
            use crate::analysis::{affine_in, constant_value, neg, sub};
            let is_time = |s: &Expr| matches!(s, Expr::Time);
            let (ca, ba) = affine_in(a, &is_time)?;
            let (cb, bb) = affine_in(b, &is_time)?;
            let slope = constant_value(&sub(ca, cb)?)?;
            let rest = sub(ba, bb);
            if slope == 0.0 || !slope.is_finite() || !rest.as_ref().is_none_or(param_only) {
                return None;
            }
            // A·time + B OP 0: time OP c for A > 0, the reverse for A < 0
            let c = match rest {
                Some(r) => Expr::bin(BinOp::Div, neg(r), Expr::Num(slope)),
                None => Expr::Num(0.0),
            };
            let greater = matches!(op, BinOp::Gt | BinOp::Ge);
            Some((c, greater == (slope > 0.0)))
        }
    }
}

#[inline]
pub fn eval_f1(b: Builtin, x: f64) -> f64 {
    use Builtin::*;
    match b {
        Abs => x.abs(),
        Sign => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        Sqrt => x.sqrt(),
        Exp => x.exp(),
        Log => x.ln(),
        Log10 => x.log10(),
        Sin => x.sin(),
        Cos => x.cos(),
        Tan => x.tan(),
        Asin => x.asin(),
        Acos => x.acos(),
        Atan => x.atan(),
        Sinh => x.sinh(),
        Cosh => x.cosh(),
        Tanh => x.tanh(),
        NoEvent | Smooth | Min | Max | Atan2 => x,
    }
}

pub fn eval_f2(b: Builtin, x: f64, y: f64) -> f64 {
    match b {
        Builtin::Min => x.min(y),
        Builtin::Max => x.max(y),
        _ => x.atan2(y),
    }
}

/// Evaluate a constant's value (constants are folded into the tape).
fn eval_const(m: &FlatModel, e: Option<&Expr>, depth: usize) -> Result<f64, Diagnostic> {
    let Some(e) = e else {
        return Err(Diagnostic::error(
            "a constant has no value",
            crate::source::Span::default(),
            "",
        ));
    };
    eval_expr(e, &mut |v| {
        let var = &m.vars[v];
        if var.variability == Variability::Constant && depth < 64 {
            eval_const(m, var.binding.as_ref(), depth + 1).ok()
        } else {
            None
        }
    })
    .ok_or_else(|| {
        Diagnostic::error(
            "a constant must be given by constants only",
            crate::source::Span::default(),
            "",
        )
    })
}

/// Evaluate an expression of parameters and constants (`var` gives the
/// value of a variable, `None` if it has none).
pub fn eval_expr(e: &Expr, var: &mut dyn FnMut(VarId) -> Option<f64>) -> Option<f64> {
    Some(match e {
        Expr::Num(v) => *v,
        Expr::Bool(b) => f64::from(u8::from(*b)),
        Expr::Var(v) => var(*v)?,
        Expr::Str(_) | Expr::Time | Expr::Der(_) => return None,
        Expr::Unary(UnOp::Neg, a) => -eval_expr(a, var)?,
        Expr::Unary(UnOp::Plus, a) => eval_expr(a, var)?,
        Expr::Unary(UnOp::Not, a) => f64::from(u8::from(eval_expr(a, var)? == 0.0)),
        Expr::Binary(op, a, b) => {
            let (x, y) = (eval_expr(a, var)?, eval_expr(b, var)?);
            let t = |c: bool| f64::from(u8::from(c));
            match op.scalar() {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
                BinOp::Lt => t(x < y),
                BinOp::Le => t(x <= y),
                BinOp::Gt => t(x > y),
                BinOp::Ge => t(x >= y),
                BinOp::Eq => t(x == y),
                BinOp::Ne => t(x != y),
                BinOp::And => t(x != 0.0 && y != 0.0),
                BinOp::Or => t(x != 0.0 || y != 0.0),
                BinOp::EAdd | BinOp::ESub | BinOp::EMul | BinOp::EDiv | BinOp::EPow => f64::NAN,
            }
        }
        Expr::If(branches, other) => {
            for (c, v) in branches {
                if eval_expr(c, var)? != 0.0 {
                    return eval_expr(v, var);
                }
            }
            eval_expr(other, var)?
        }
        Expr::Builtin(b, args) => match b {
            Builtin::NoEvent => eval_expr(&args[0], var)?,
            Builtin::Smooth => eval_expr(&args[1], var)?,
            Builtin::Min | Builtin::Max | Builtin::Atan2 => {
                eval_f2(*b, eval_expr(&args[0], var)?, eval_expr(&args[1], var)?)
            }
            _ => eval_f1(*b, eval_expr(&args[0], var)?),
        },
    })
}

/// Lower a sorted model to a tape.
pub fn lower(m: &FlatModel, sorted: &Sorted) -> Result<Tape, Vec<Diagnostic>> {
    let mut l = Lower {
        m,
        ops: Vec::new(),
        cse: HashMap::new(),
        reg: HashMap::new(),
        param_index: HashMap::new(),
        relations: Vec::new(),
        rel_index: HashMap::new(),
    };
    let params = order_parameters(m, &mut l.param_index).map_err(|d| vec![d])?;
    let nx = sorted.states.len();
    for (i, &v) in sorted.states.iter().enumerate() {
        let r = l.push(Op::State(i as u32));
        l.reg.insert(Unknown::Var(v), r);
    }
    for (k, &u) in sorted.algebraic.iter().enumerate() {
        let r = l.push(Op::Alg(k as u32));
        l.reg.insert(u, r);
    }
    let mut g = Vec::new();
    let mut diags = Vec::new();
    for step in &sorted.steps {
        match step {
            Step::Assign { target, value, .. } => match l.lower(value, false) {
                Ok(r) => {
                    l.reg.insert(*target, r);
                }
                Err(d) => diags.push(d),
            },
            Step::Residual { residuals, .. } => {
                for (lhs, rhs) in residuals {
                    let r = l
                        .lower(lhs, false)
                        .and_then(|a| Ok((a, l.lower(rhs, false)?)));
                    match r {
                        Ok((a, b)) => {
                            let res = l.sub(a, b);
                            g.push(res);
                        }
                        Err(d) => diags.push(d),
                    }
                }
            }
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let mut f = Vec::new();
    for &v in &sorted.states {
        match l.reg.get(&Unknown::Der(v)) {
            Some(&r) => f.push(r),
            None => {
                return Err(vec![Diagnostic::error(
                    format!("internal error: no equation gives der({})", m.vars[v].name),
                    m.vars[v].span,
                    "",
                )])
            }
        }
    }
    // Outputs: every unknown variable, in declaration order.
    let mut outputs = Vec::new();
    for v in m.unknowns() {
        if m.vars[v].hidden {
            continue;
        }
        if let Some(&r) = l.reg.get(&Unknown::Var(v)) {
            outputs.push((m.vars[v].name.clone(), r));
        }
    }
    // Initial equations. `x = <parameters>` for a state x sets its start;
    // any other initial equation becomes a residual of the initialization
    // problem, solved at t0 together with `g = 0` for states chosen below.
    let mut start_x: Vec<Expr> = sorted
        .states
        .iter()
        .map(|&v| start_expr(m, v, &l.param_index))
        .collect();
    let mut set_by_equation = vec![false; nx];
    let mut init_eqs: Vec<(usize, Reg)> = Vec::new();
    let mut init_diags = Vec::new();
    for (e_idx, eq) in m.initial_equations.iter().enumerate() {
        let param_only = |e: &Expr| {
            let mut ok = true;
            e.visit(&mut |s| match s {
                Expr::Var(v) if m.is_unknown(*v) => ok = false,
                Expr::Der(_) | Expr::Time => ok = false,
                _ => {}
            });
            ok
        };
        let target = match (&eq.lhs, &eq.rhs) {
            (Expr::Var(v), e) | (e, Expr::Var(v)) if param_only(e) => sorted
                .states
                .iter()
                .position(|s| s == v)
                .map(|k| (k, *v, e)),
            _ => None,
        };
        match target {
            Some((_, v, _)) if m.vars[v].fixed == Some(true) => init_diags.push(
                Diagnostic::error(
                    format!(
                        "`{}` is initialised twice: by `fixed = true` and by this initial equation",
                        m.vars[v].name
                    ),
                    eq.origin.span,
                    "initial equation",
                )
                .with_label(m.vars[v].span, "declared with fixed = true")
                .with_help("drop one of them"),
            ),
            Some((k, _, _)) if set_by_equation[k] => init_diags.push(
                Diagnostic::error(
                    format!(
                        "`{}` is initialised twice by initial equations",
                        m.vars[sorted.states[k]].name
                    ),
                    eq.origin.span,
                    "initial equation",
                )
                .with_help("drop one of them"),
            ),
            Some((k, _, e)) => {
                start_x[k] = renumber(m, e, &l.param_index);
                set_by_equation[k] = true;
            }
            // Relations in initial equations are evaluated as they stand
            // (there is no event at t0 to locate).
            None => match l
                .lower(&eq.lhs, true)
                .and_then(|a| Ok((a, l.lower(&eq.rhs, true)?)))
            {
                Ok((a, b)) => {
                    let res = l.sub(a, b);
                    init_eqs.push((e_idx, res));
                }
                Err(d) => init_diags.push(d),
            },
        }
    }
    if !init_diags.is_empty() {
        return Err(init_diags);
    }
    // Jacobian by forward symbolic differentiation over the tape.
    let n_ops_before = l.ops.len();
    let grads = differentiate(&mut l, n_ops_before, nx);
    let mut jac = Vec::new();
    for (row, &r) in f.iter().chain(g.iter()).enumerate() {
        for &(col, dr) in &grads[r as usize] {
            jac.push((row, col as usize, dr));
        }
    }
    let n_alg = sorted.algebraic.len();
    let mut init_jac = Vec::new();
    for (row, &(_, r)) in init_eqs.iter().enumerate() {
        for &(col, dr) in &grads[r as usize] {
            init_jac.push((row, col as usize, dr));
        }
    }
    let init_states = initial_unknowns(m, sorted, &set_by_equation, &jac, &init_eqs, &init_jac)?;
    let init_res: Vec<Reg> = init_eqs.iter().map(|&(_, r)| r).collect();
    let start_z = sorted
        .algebraic
        .iter()
        .map(|u| match u {
            Unknown::Var(v) => start_expr(m, *v, &l.param_index),
            Unknown::Der(_) => Expr::Num(0.0),
        })
        .collect();
    let alg_names = sorted
        .algebraic
        .iter()
        .map(|&u| l.unknown_name(u))
        .collect();
    let state_names = sorted
        .states
        .iter()
        .map(|&v| m.vars[v].name.clone())
        .collect();
    let ops = std::mem::take(&mut l.ops);
    let relations = std::mem::take(&mut l.relations);
    let roots = |regs: &mut dyn Iterator<Item = Reg>| program(&ops, regs);
    let prog_eval = roots(&mut f.iter().chain(g.iter()).copied());
    let prog_jac = roots(&mut jac.iter().map(|x| x.2));
    let prog_zc = roots(&mut relations.iter().map(|r| r.zc));
    let prog_out = roots(&mut outputs.iter().map(|o| o.1));
    let prog_init = roots(&mut init_res.iter().copied());
    let prog_init_jac = roots(&mut init_jac.iter().map(|x| x.2));
    // The checks, after the Jacobian: their instructions need no gradient.
    let mut l = Lower { ops, ..l };
    let checks = lower_checks(&mut l, m)?;
    let ops = l.ops;
    let prog_checks = program(
        &ops,
        &mut checks.iter().flat_map(|c| {
            std::iter::once(c.cond).chain(c.message.iter().filter_map(|p| match p {
                MessageOp::Value(r, _) => Some(*r),
                MessageOp::Text(_) => None,
            }))
        }),
    );
    let nominal = sorted
        .states
        .iter()
        .map(|&v| Unknown::Var(v))
        .chain(sorted.algebraic.iter().copied())
        .map(|u| match u {
            Unknown::Var(v) => m.vars[v]
                .nominal
                .as_ref()
                .map(|e| renumber(m, e, &l.param_index)),
            Unknown::Der(_) => None,
        })
        .collect();
    let output_types = outputs
        .iter()
        .map(|(name, _)| m.var_index(name).map_or(BaseType::Real, |v| m.vars[v].ty))
        .collect();
    Ok(Tape {
        checks,
        prog_checks,
        nominal,
        enums: m.enums.clone(),
        output_types,
        name: m.name.clone(),
        experiment: m.experiment,
        n_states: nx,
        n_alg,
        state_names,
        alg_names,
        params,
        start_x,
        start_z,
        relations,
        f,
        g,
        jac,
        outputs,
        prog_eval,
        prog_jac,
        prog_zc,
        prog_out,
        init_states,
        init_res,
        init_jac,
        prog_init,
        prog_init_jac,
        ops,
    })
}

/// The run-time checks of the model: its assertions and the `min`/`max`
/// ranges of its variables and parameters, their conditions evaluated as
/// they stand (no events).
fn lower_checks(l: &mut Lower<'_>, m: &FlatModel) -> Result<Vec<Check>, Vec<Diagnostic>> {
    let mut out = Vec::new();
    let mut diags = Vec::new();
    for a in &m.asserts {
        let mut parameters_only = true;
        a.condition.visit(&mut |s| match s {
            Expr::Var(v) if m.is_unknown(*v) => parameters_only = false,
            Expr::Der(_) | Expr::Time => parameters_only = false,
            _ => {}
        });
        let cond = match l.lower(&a.condition, true) {
            Ok(r) => r,
            Err(d) => {
                diags.push(d);
                continue;
            }
        };
        let mut message = Vec::new();
        for p in &a.message {
            match p {
                MessagePart::Text(t) => message.push(MessageOp::Text(t.clone())),
                MessagePart::Value(e, f) => match l.lower(e, true) {
                    Ok(r) => message.push(MessageOp::Value(r, f.clone())),
                    Err(d) => diags.push(d),
                },
            }
        }
        let variable = match a.kind {
            CheckKind::Min(v) | CheckKind::Max(v) => Some(m.vars[v].name.clone()),
            CheckKind::Assert => None,
        };
        out.push(Check {
            cond,
            level: a.level,
            kind: a.kind,
            message,
            location: a.location.clone(),
            parameters_only,
            variable,
        });
    }
    if diags.is_empty() {
        Ok(out)
    } else {
        Err(diags)
    }
}

impl Tape {
    /// The instructions needed to compute the registers `roots`, in tape
    /// order (a program of one's own over the tape).
    pub fn program_for(&self, roots: &[Reg]) -> Vec<u32> {
        program(&self.ops, &mut roots.iter().copied())
    }
}

/// The instructions needed for `roots`, in tape order.
fn program(ops: &[Op], roots: &mut dyn Iterator<Item = Reg>) -> Vec<u32> {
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

/// Choose the states the general initial equations determine: a matching
/// of the rows `[g; initial equations]` to the columns `[z; states]` in which
/// every algebraic unknown stays matched (the rows of `g` are matched to `z`
/// first; augmenting paths never unmatch a column). States with
/// `fixed = true` or set by an initial equation `x = <parameters>` are not
/// candidates; states declared `fixed = false` are tried first. An initial
/// equation left unmatched over-determines the initialization: it is
/// reported with the states it involves.
fn initial_unknowns(
    m: &FlatModel,
    sorted: &Sorted,
    set_by_equation: &[bool],
    jac: &[(usize, usize, Reg)],
    init_eqs: &[(usize, Reg)],
    init_jac: &[(usize, usize, Reg)],
) -> Result<Vec<usize>, Vec<Diagnostic>> {
    if init_eqs.is_empty() {
        return Ok(Vec::new());
    }
    let nx = sorted.states.len();
    let nz = sorted.algebraic.len();
    let candidate = |k: usize| !set_by_equation[k] && m.vars[sorted.states[k]].fixed != Some(true);
    // Rows 0..nz are g, rows nz.. the initial equations; columns 0..nx are
    // the states, nx.. the algebraic unknowns (the Jacobian's numbering).
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nz + init_eqs.len()];
    for &(row, col, _) in jac {
        if row >= nx && (col >= nx || candidate(col)) {
            adj[row - nx].push(col);
        }
    }
    for &(row, col, _) in init_jac {
        if col >= nx || candidate(col) {
            adj[nz + row].push(col);
        }
    }
    let preference = |c: usize| match c {
        c if c >= nx => 0,
        c if m.vars[sorted.states[c]].fixed == Some(false) => 1,
        _ => 2,
    };
    for a in &mut adj {
        a.sort_by_key(|&c| (preference(c), c));
        a.dedup();
    }
    // Rows of g to z first (augmenting paths restricted to z), then the
    // initial equations over every column: a matched column stays matched.
    let adj_z: Vec<Vec<usize>> = adj
        .iter()
        .map(|a| a.iter().copied().filter(|&c| c >= nx).collect())
        .collect();
    let mut owner: Vec<Option<usize>> = vec![None; nx + nz];
    let mut col_of: Vec<Option<usize>> = vec![None; adj.len()];
    for row in 0..nz {
        let mut seen = vec![false; nx + nz];
        augment(row, &adj_z, &mut owner, &mut col_of, &mut seen);
    }
    let mut diags = Vec::new();
    for (k, &(e_idx, _)) in init_eqs.iter().enumerate() {
        let mut seen = vec![false; nx + nz];
        if !augment(nz + k, &adj, &mut owner, &mut col_of, &mut seen) {
            let eq = &m.initial_equations[e_idx];
            let mut involved: Vec<&str> = init_jac
                .iter()
                .filter(|&&(row, col, _)| row == k && col < nx)
                .map(|&(_, col, _)| m.vars[sorted.states[col]].name.as_str())
                .collect();
            involved.dedup();
            let help = if involved.is_empty() {
                "it involves no state; an initial equation must determine a state's start value"
                    .to_string()
            } else {
                format!(
                    "it involves {}, each fixed already (by `fixed = true` or `x = …`) or \
                     determined by another initial equation; drop `fixed = true` from one of \
                     them or drop this equation",
                    involved.join(", ")
                )
            };
            diags.push(
                Diagnostic::error(
                    "the initialization is over-determined: this initial equation has no \
                     state left to determine",
                    eq.origin.span,
                    "initial equation",
                )
                .with_help(help),
            );
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    Ok((0..nx).filter(|&c| owner[c].is_some()).collect())
}

fn start_expr(m: &FlatModel, v: VarId, pidx: &HashMap<VarId, u32>) -> Expr {
    m.vars[v]
        .start
        .as_ref()
        .map(|e| renumber(m, e, pidx))
        .unwrap_or(Expr::Num(0.0))
}

/// An expression over parameters, with `Var(v)` renumbered to parameter
/// indices and constants folded.
fn renumber(m: &FlatModel, e: &Expr, pidx: &HashMap<VarId, u32>) -> Expr {
    match e {
        Expr::Var(v) => match pidx.get(v) {
            Some(&i) => Expr::Var(i as usize),
            None => eval_const(m, m.vars[*v].binding.as_ref(), 0)
                .map(Expr::Num)
                .unwrap_or(Expr::Num(f64::NAN)),
        },
        Expr::Unary(o, a) => Expr::Unary(*o, Box::new(renumber(m, a, pidx))),
        Expr::Binary(o, a, b) => Expr::bin(*o, renumber(m, a, pidx), renumber(m, b, pidx)),
        Expr::If(bs, o) => Expr::If(
            bs.iter()
                .map(|(c, v)| (renumber(m, c, pidx), renumber(m, v, pidx)))
                .collect(),
            Box::new(renumber(m, o, pidx)),
        ),
        Expr::Builtin(b, args) => {
            Expr::Builtin(*b, args.iter().map(|a| renumber(m, a, pidx)).collect())
        }
        other => other.clone(),
    }
}

/// Parameters in dependency order; `index` gets each parameter's position.
fn order_parameters(
    m: &FlatModel,
    index: &mut HashMap<VarId, u32>,
) -> Result<Vec<Parameter>, Diagnostic> {
    let pvars: Vec<VarId> = (0..m.vars.len())
        .filter(|&v| m.vars[v].variability == Variability::Parameter)
        .collect();
    let mut state: HashMap<VarId, u8> = HashMap::new(); // 1 visiting, 2 done
    let mut order = Vec::new();
    fn visit(
        m: &FlatModel,
        v: VarId,
        state: &mut HashMap<VarId, u8>,
        order: &mut Vec<VarId>,
    ) -> Result<(), Diagnostic> {
        match state.get(&v) {
            Some(2) => return Ok(()),
            Some(_) => {
                return Err(Diagnostic::error(
                    format!("the parameter `{}` depends on itself", m.vars[v].name),
                    m.vars[v].span,
                    "in a cycle of parameter bindings",
                ))
            }
            None => {}
        }
        state.insert(v, 1);
        let mut deps = Vec::new();
        if let Some(b) = &m.vars[v].binding {
            b.vars(&mut deps);
        }
        for d in deps {
            match m.vars[d].variability {
                Variability::Parameter => visit(m, d, state, order)?,
                Variability::Constant => {}
                _ => {
                    return Err(Diagnostic::error(
                        format!(
                            "the parameter `{}` depends on the variable `{}`",
                            m.vars[v].name, m.vars[d].name
                        ),
                        m.vars[v].span,
                        "a parameter must be given by parameters and constants",
                    ))
                }
            }
        }
        state.insert(v, 2);
        order.push(v);
        Ok(())
    }
    for &v in &pvars {
        visit(m, v, &mut state, &mut order)?;
    }
    for (i, &v) in order.iter().enumerate() {
        index.insert(v, i as u32);
    }
    Ok(order
        .iter()
        .map(|&v| {
            let var = &m.vars[v];
            Parameter {
                structural: var.structural,
                ty: var.ty,
                name: var.name.clone(),
                binding: var
                    .binding
                    .as_ref()
                    .map(|b| renumber(m, b, index))
                    .unwrap_or(Expr::Num(0.0)),
                final_: var.final_,
                unit: var.unit.clone(),
            }
        })
        .collect())
}

/// Forward symbolic differentiation: the sparse gradient (column, register)
/// of every register with respect to `[x; z]`.
fn differentiate(l: &mut Lower<'_>, n: usize, nx: usize) -> Vec<Vec<(u32, Reg)>> {
    let mut grads: Vec<Vec<(u32, Reg)>> = Vec::with_capacity(n);
    for i in 0..n {
        let op = l.ops[i];
        let g: Vec<(u32, Reg)> = match op {
            Op::State(k) => vec![(k, l.konst(1.0))],
            Op::Alg(k) => vec![(nx as u32 + k, l.konst(1.0))],
            Op::Const(_)
            | Op::Time
            | Op::Param(_)
            | Op::Mode(_)
            | Op::Cmp(..)
            | Op::And(..)
            | Op::Or(..)
            | Op::Not(_) => vec![],
            Op::Neg(a) => map(l, &grads[a as usize], |l, d| l.neg(d)),
            Op::Add(a, b) => combine(l, &grads[a as usize], &grads[b as usize], |l, x, y| {
                l.add(x, y)
            }),
            Op::Sub(a, b) => combine(l, &grads[a as usize], &grads[b as usize], |l, x, y| {
                l.sub(x, y)
            }),
            Op::Mul(a, b) => {
                let ga: Vec<_> = map(l, &grads[a as usize].clone(), |l, d| l.mul(d, b));
                let gb: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(a, d));
                combine(l, &ga, &gb, |l, x, y| l.add(x, y))
            }
            Op::Div(a, b) => {
                // d(a/b) = (da - (a/b) db) / b
                let q = i as Reg;
                let gb: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(q, d));
                let num = combine(l, &grads[a as usize].clone(), &gb, |l, x, y| l.sub(x, y));
                map(l, &num, |l, d| l.div(d, b))
            }
            Op::Pow(a, b) => {
                let this = i as Reg;
                if grads[b as usize].is_empty() {
                    // d(a^b) = b a^(b-1) da
                    let one = l.konst(1.0);
                    let bm1 = l.sub(b, one);
                    let p = l.push(Op::Pow(a, bm1));
                    let coef = l.mul(b, p);
                    map(l, &grads[a as usize].clone(), |l, d| l.mul(coef, d))
                } else {
                    // d(a^b) = a^b (db ln a + b da / a)
                    let ln = l.push(Op::F1(Builtin::Log, a));
                    let t1: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(d, ln));
                    let ba = l.div(b, a);
                    let t2: Vec<_> = map(l, &grads[a as usize].clone(), |l, d| l.mul(ba, d));
                    let s = combine(l, &t1, &t2, |l, x, y| l.add(x, y));
                    map(l, &s, |l, d| l.mul(this, d))
                }
            }
            Op::F1(f, a) => {
                let ga = grads[a as usize].clone();
                if ga.is_empty() {
                    vec![]
                } else {
                    let this = i as Reg;
                    let coef = f1_derivative(l, f, a, this);
                    match coef {
                        Some(c) => map(l, &ga, |l, d| l.mul(c, d)),
                        None => vec![],
                    }
                }
            }
            Op::F2(f, a, b) => {
                let (ga, gb) = (grads[a as usize].clone(), grads[b as usize].clone());
                match f {
                    Builtin::Atan2 => {
                        // d atan2(a, b) = (b da - a db) / (a^2 + b^2)
                        let aa = l.mul(a, a);
                        let bb = l.mul(b, b);
                        let den = l.add(aa, bb);
                        let t1: Vec<_> = map(l, &ga, |l, d| l.mul(b, d));
                        let t2: Vec<_> = map(l, &gb, |l, d| l.mul(a, d));
                        let s = combine(l, &t1, &t2, |l, x, y| l.sub(x, y));
                        map(l, &s, |l, d| l.div(d, den))
                    }
                    _ => {
                        let op = if f == Builtin::Min {
                            BinOp::Lt
                        } else {
                            BinOp::Gt
                        };
                        let c = l.push(Op::Cmp(op, a, b));
                        combine(l, &ga, &gb, |l, x, y| l.push(Op::Select(c, x, y)))
                    }
                }
            }
            Op::Select(c, a, b) => {
                let (ga, gb) = (grads[a as usize].clone(), grads[b as usize].clone());
                combine(l, &ga, &gb, |l, x, y| {
                    if x == y {
                        x
                    } else {
                        l.push(Op::Select(c, x, y))
                    }
                })
            }
        };
        grads.push(g);
    }
    grads
}

fn f1_derivative(l: &mut Lower<'_>, f: Builtin, a: Reg, this: Reg) -> Option<Reg> {
    use Builtin::*;
    let one = l.konst(1.0);
    Some(match f {
        Sqrt => {
            let two = l.konst(2.0);
            let d = l.mul(two, this);
            l.div(one, d)
        }
        Exp => this,
        Log => l.div(one, a),
        Log10 => {
            let ln10 = l.konst(std::f64::consts::LN_10);
            let d = l.mul(a, ln10);
            l.div(one, d)
        }
        Sin => l.push(Op::F1(Cos, a)),
        Cos => {
            let s = l.push(Op::F1(Sin, a));
            l.neg(s)
        }
        Tan => {
            let c = l.push(Op::F1(Cos, a));
            let cc = l.mul(c, c);
            l.div(one, cc)
        }
        Asin | Acos => {
            let aa = l.mul(a, a);
            let s = l.sub(one, aa);
            let r = l.push(Op::F1(Sqrt, s));
            let d = l.div(one, r);
            if f == Asin {
                d
            } else {
                l.neg(d)
            }
        }
        Atan => {
            let aa = l.mul(a, a);
            let s = l.add(one, aa);
            l.div(one, s)
        }
        Sinh => l.push(Op::F1(Cosh, a)),
        Cosh => l.push(Op::F1(Sinh, a)),
        Tanh => {
            let tt = l.mul(this, this);
            l.sub(one, tt)
        }
        Abs => l.push(Op::F1(Sign, a)),
        Sign => return None,
        NoEvent | Smooth | Min | Max | Atan2 => one,
    })
}

fn map(
    l: &mut Lower<'_>,
    g: &[(u32, Reg)],
    mut f: impl FnMut(&mut Lower<'_>, Reg) -> Reg,
) -> Vec<(u32, Reg)> {
    let mut out = Vec::with_capacity(g.len());
    for &(c, d) in g {
        let r = f(l, d);
        if !l.is_const(r, 0.0) {
            out.push((c, r));
        }
    }
    out
}

/// Merge two sparse gradients; a missing entry is zero.
fn combine(
    l: &mut Lower<'_>,
    a: &[(u32, Reg)],
    b: &[(u32, Reg)],
    mut f: impl FnMut(&mut Lower<'_>, Reg, Reg) -> Reg,
) -> Vec<(u32, Reg)> {
    let zero = l.konst(0.0);
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len() + b.len());
    while i < a.len() || j < b.len() {
        let (c, x, y) = match (a.get(i), b.get(j)) {
            (Some(&(ca, xa)), Some(&(cb, _))) if ca < cb => {
                i += 1;
                (ca, xa, zero)
            }
            (Some(&(ca, _)), Some(&(cb, yb))) if cb < ca => {
                j += 1;
                (cb, zero, yb)
            }
            (Some(&(ca, xa)), Some(&(_, yb))) => {
                i += 1;
                j += 1;
                (ca, xa, yb)
            }
            (Some(&(ca, xa)), None) => {
                i += 1;
                (ca, xa, zero)
            }
            (None, Some(&(cb, yb))) => {
                j += 1;
                (cb, zero, yb)
            }
            (None, None) => break,
        };
        let r = f(l, x, y);
        if !l.is_const(r, 0.0) {
            out.push((c, r));
        }
    }
    out
}

// ---------------------------------------------------------------- interpreter

impl Tape {
    /// Evaluate the instructions `prog` into `regs` (length `ops.len()`).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        prog: &[u32],
        t: f64,
        x: &[f64],
        z: &[f64],
        p: &[f64],
        modes: &[bool],
        regs: &mut [f64],
    ) {
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        for &i in prog {
            let i = i as usize;
            let r = |k: Reg| regs[k as usize];
            let v = match self.ops[i] {
                Op::Const(c) => c,
                Op::Time => t,
                Op::State(k) => x[k as usize],
                Op::Alg(k) => z[k as usize],
                Op::Param(k) => p[k as usize],
                Op::Mode(k) => b(modes[k as usize]),
                Op::Neg(a) => -r(a),
                Op::Add(a, c) => r(a) + r(c),
                Op::Sub(a, c) => r(a) - r(c),
                Op::Mul(a, c) => r(a) * r(c),
                Op::Div(a, c) => r(a) / r(c),
                Op::Pow(a, c) => pow(r(a), r(c)),
                Op::F1(f, a) => eval_f1(f, r(a)),
                Op::F2(f, a, c) => eval_f2(f, r(a), r(c)),
                Op::Cmp(o, a, c) => {
                    let (x, y) = (r(a), r(c));
                    b(match o {
                        BinOp::Lt => x < y,
                        BinOp::Le => x <= y,
                        BinOp::Gt => x > y,
                        BinOp::Ge => x >= y,
                        BinOp::Eq => x == y,
                        _ => x != y,
                    })
                }
                Op::And(a, c) => b(r(a) != 0.0 && r(c) != 0.0),
                Op::Or(a, c) => b(r(a) != 0.0 || r(c) != 0.0),
                Op::Not(a) => b(r(a) == 0.0),
                Op::Select(c, a, e) => {
                    if r(c) != 0.0 {
                        r(a)
                    } else {
                        r(e)
                    }
                }
            };
            regs[i] = v;
        }
    }

    /// Parameter values from their bindings, with `overrides` (index, value)
    /// pinned.
    pub fn parameter_values(&self, overrides: &[(usize, f64)]) -> Vec<f64> {
        let mut p: Vec<f64> = Vec::with_capacity(self.params.len());
        for (i, par) in self.params.iter().enumerate() {
            let v = match overrides.iter().rev().find(|o| o.0 == i) {
                Some(o) => o.1,
                None => eval_expr(&par.binding, &mut |k| p.get(k).copied()).unwrap_or(f64::NAN),
            };
            p.push(v);
        }
        p
    }

    /// Evaluate a start-value expression with parameter values `p`.
    pub fn eval_start(e: &Expr, p: &[f64]) -> f64 {
        eval_expr(e, &mut |k| p.get(k).copied()).unwrap_or(f64::NAN)
    }
}

/// `x^y` with the integer exponents of models computed exactly, and the
/// quarter powers of orifice laws (`(dp² + δ²)^0.25` and its derivative's
/// `^-0.75`) by square roots, within an ulp or two of `powf` and several
/// times cheaper. With a constant exponent the branch folds away in
/// generated code.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    if y == 2.0 {
        x * x
    } else if y == 1.0 {
        x
    } else if y == 0.5 {
        x.sqrt()
    } else if y == -0.5 {
        1.0 / x.sqrt()
    } else if y == 0.25 {
        x.sqrt().sqrt()
    } else if y == -0.25 {
        1.0 / x.sqrt().sqrt()
    } else if y == 0.75 {
        let s = x.sqrt();
        s * s.sqrt()
    } else if y == -0.75 {
        let s = x.sqrt();
        1.0 / (s * s.sqrt())
    } else if y == 1.5 {
        x * x.sqrt()
    } else if y.fract() == 0.0 && y.abs() < 64.0 {
        x.powi(y as i32)
    } else {
        x.powf(y)
    }
}

#[cfg(test)]
mod pow_tests {
    use super::pow;

    /// Relative difference in units of the last place.
    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs() / f64::EPSILON
    }

    #[test]
    fn special_exponents_agree_with_powf() {
        let ys = [
            2.0, 1.0, 0.5, -0.5, 0.25, -0.25, 0.75, -0.75, 1.5, 3.0, -2.0, 0.3,
        ];
        // (no underflow or overflow of x^3 or x^-2 in this range)
        let mut x = 1e-100;
        while x < 1e100 {
            for &y in &ys {
                let (ours, reference) = (pow(x, y), x.powf(y));
                assert!(
                    ulps(ours, reference) <= 3.0,
                    "{x}^{y}: {ours} against powf {reference}"
                );
            }
            x *= 1.7;
        }
        // the edges: zero, infinity, negative bases
        for &y in &ys {
            assert_eq!(pow(f64::INFINITY, y), f64::INFINITY.powf(y), "inf^{y}");
            assert_eq!(pow(0.0, y), 0.0f64.powf(y), "0^{y}");
        }
        for y in [0.5, -0.5, 0.25, -0.25, 0.75, -0.75, 1.5, 0.3] {
            assert!(pow(-2.0, y).is_nan(), "(-2)^{y}");
        }
        assert_eq!(pow(-2.0, 3.0), -8.0);
    }
}
