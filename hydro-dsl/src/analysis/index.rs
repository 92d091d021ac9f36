//! Index reduction: Pantelides' algorithm finds the equations to
//! differentiate, the dummy derivatives of Mattsson and Söderlind choose
//! the states, and the flat model is rewritten into an index-1 model that
//! the rest of the analysis sorts as any other.
//!
//! The structural problem has one column per variable and derivative:
//! `(v, 0)` is the continuous unknown `v`, `(v, k)` its k-th derivative
//! (`der(v)` written in the model is `(v, 1)`; higher ones appear when an
//! equation with a derivative is differentiated). Inside this module a
//! derivative `(v, k)`, `k ≥ 1`, is the placeholder `Expr::Var(n + s)`,
//! `n` the number of flat variables and `s` its column.
//!
//! * Pantelides (1988): each equation is matched to a highest derivative;
//!   where no augmenting path exists, the equations and variables the
//!   search visited are differentiated (their derivatives take their
//!   place), until the highest derivatives are matched. Bounded: an
//!   equation differentiated more than [`MAX_DIFFERENTIATIONS`] times
//!   means a singular system, which the analysis then reports.
//! * Dummy derivatives (Mattsson & Söderlind, SIAM J. Sci. Comput. 14,
//!   1993): level by level from the highest, as many highest derivatives
//!   as there are differentiated equations become algebraic "dummy"
//!   derivatives, chosen so that those equations can be solved for them
//!   (a matching; by `stateSelect`, `never` first, `always` last, and
//!   derivatives of derivatives before the derivatives of the model's own
//!   variables). The others remain derivatives of states.
//! * The rewrite: every equation and every differentiated one is kept
//!   (the constraint at each level of differentiation); a dummy
//!   derivative becomes a variable `der(v)` (or `der(der(v))`, …), a true
//!   derivative `der` of the variable below it; a derivative that is
//!   itself differentiated truly becomes a variable with `d = der(…)`.
//!   A `fixed` start of a variable that is no longer a state is dropped,
//!   and the run checks at initialization that it agrees with the
//!   constraint (an error naming both where it does not).
//!
//! The choice is static (made once, from the structure): a choice that is
//! numerically singular somewhere (a pendulum whose chosen coordinate
//! passes through the pivot's level) shows as a failure of the corrector
//! there; `stateSelect = StateSelect.prefer` on the coordinate to keep
//! decides it.

use std::collections::HashMap;

use crate::ast::{BinOp, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{
    Assert, AssertLevel, Builtin, CheckKind, Equation, Expr, FlatModel, Format, FormatKind,
    MessagePart, VarId, Variability,
};

use super::{augment, Visited};

use crate::flat::Builtin as Bi;

/// An equation differentiated more often than this is a sign of a
/// singular system (Pantelides does not end there).
const MAX_DIFFERENTIATIONS: usize = 5;

/// What index reduction did, for `hydro check --model`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IndexReduction {
    /// Each differentiated equation: its flat equation index (before the
    /// rewrite) and how many times it was differentiated.
    pub differentiated: Vec<(usize, usize)>,
    /// The equation texts, as `0 = …` after the rewrite, one per
    /// differentiation (for the report).
    pub equations: Vec<String>,
    /// The states chosen (names), in the order of the flat variables.
    pub states: Vec<String>,
    /// The dummy derivatives (names of the new algebraic variables).
    pub dummies: Vec<String>,
    /// The variables whose `fixed` start value was dropped (checked
    /// against the constraints at initialization).
    pub dropped_starts: Vec<String>,
    /// The variables whose `fixed` start value became an initial equation
    /// (for states the constraints involve that have no fixed start).
    pub start_equations: Vec<String>,
}

/// One column of the structural problem.
#[derive(Debug, Clone, Copy)]
struct Col {
    base: VarId,
    order: usize,
    /// its derivative's column, once made
    deriv: Option<usize>,
}

/// One equation of the structural problem: `lhs = rhs` over placeholders.
#[derive(Debug, Clone)]
struct Eq {
    lhs: Expr,
    rhs: Expr,
    /// the flat equation it comes from
    origin: usize,
    times: usize,
    deriv: Option<usize>,
    parent: Option<usize>,
}

struct Problem<'m> {
    m: &'m FlatModel,
    n: usize,
    cols: Vec<Col>,
    col_of: HashMap<(VarId, usize), usize>,
    eqs: Vec<Eq>,
    /// the variables whose `der` the model writes
    written_states: std::collections::HashSet<VarId>,
    /// the variables a `reinit` sets
    reinit: std::collections::HashSet<VarId>,
}

impl Problem<'_> {
    fn continuous(&self, v: VarId) -> bool {
        self.m.vars[v].variability == Variability::Continuous
    }

    /// The column of `(v, k)`, made if new.
    fn col(&mut self, v: VarId, k: usize) -> usize {
        if let Some(&c) = self.col_of.get(&(v, k)) {
            return c;
        }
        let c = self.cols.len();
        self.cols.push(Col {
            base: v,
            order: k,
            deriv: None,
        });
        self.col_of.insert((v, k), c);
        if k > 0 {
            if let Some(&below) = self.col_of.get(&(v, k - 1)) {
                self.cols[below].deriv = Some(c);
            }
        }
        c
    }

    /// The expression of column `c`: the variable, or its placeholder.
    fn expr_of(&self, c: usize) -> Expr {
        let col = self.cols[c];
        if col.order == 0 {
            Expr::Var(col.base)
        } else {
            Expr::Var(self.n + c)
        }
    }

    /// The column an expression names (a continuous unknown or a
    /// placeholder).
    fn col_named(&self, e: &Expr) -> Option<usize> {
        match e {
            Expr::Var(v) if *v >= self.n => Some(*v - self.n),
            Expr::Var(v) if self.continuous(*v) => self.col_of.get(&(*v, 0)).copied(),
            _ => None,
        }
    }

    fn incidence(&self, e: usize) -> Vec<usize> {
        let mut cols = Vec::new();
        for x in [&self.eqs[e].lhs, &self.eqs[e].rhs] {
            x.visit(&mut |s| {
                if let Some(c) = self.col_named(s) {
                    cols.push(c);
                }
            });
        }
        cols.sort_unstable();
        cols.dedup();
        cols
    }

    /// `d/dt e`, making the derivative columns it needs.
    fn derivative(&mut self, e: &Expr) -> Result<Expr, String> {
        use Expr::*;
        let num = |v: f64| Num(v);
        let zero = |a: &Expr| super::constant_value(a) == Some(0.0);
        let one = |a: &Expr| super::constant_value(a) == Some(1.0);
        // (the products and sums of the chain rule, without the zeros of
        // the constants it differentiates)
        let mul = |a: Expr, b: Expr| {
            if zero(&a) || zero(&b) {
                Num(0.0)
            } else if one(&a) {
                b
            } else if one(&b) {
                a
            } else {
                Expr::bin(BinOp::Mul, a, b)
            }
        };
        let div = |a: Expr, b: Expr| {
            if zero(&a) {
                Num(0.0)
            } else {
                Expr::bin(BinOp::Div, a, b)
            }
        };
        let add = |a: Expr, b: Expr| {
            if zero(&a) {
                b
            } else if zero(&b) {
                a
            } else {
                Expr::bin(BinOp::Add, a, b)
            }
        };
        let sub = |a: Expr, b: Expr| {
            if zero(&b) {
                a
            } else if zero(&a) {
                Unary(UnOp::Neg, Box::new(b))
            } else {
                Expr::bin(BinOp::Sub, a, b)
            }
        };
        let call = |b: Bi, a: Expr| Builtin(b, vec![a]);
        let sq = |a: Expr| Expr::bin(BinOp::Mul, a.clone(), a);
        Ok(match e {
            Num(_) | Bool(_) | Str(_) => num(0.0),
            Time => num(1.0),
            Der(v) => {
                // (only before the placeholders replace `der`)
                let c = self.col(*v, 1);
                let d = self.cols[c];
                let dc = self.col(d.base, d.order + 1);
                self.expr_of(dc)
            }
            Var(_) => match self.col_named(e) {
                Some(c) => {
                    let col = self.cols[c];
                    let dc = self.col(col.base, col.order + 1);
                    self.expr_of(dc)
                }
                // parameters, constants, discrete variables: constant
                // between events
                None => num(0.0),
            },
            Unary(UnOp::Neg, a) => Unary(UnOp::Neg, Box::new(self.derivative(a)?)),
            Unary(UnOp::Plus, a) => self.derivative(a)?,
            Unary(UnOp::Not, _) => num(0.0),
            Binary(op, a, b) => match op {
                BinOp::Add => add(self.derivative(a)?, self.derivative(b)?),
                BinOp::Sub => sub(self.derivative(a)?, self.derivative(b)?),
                BinOp::Mul => add(
                    mul(self.derivative(a)?, (**b).clone()),
                    mul((**a).clone(), self.derivative(b)?),
                ),
                BinOp::Div => sub(
                    div(self.derivative(a)?, (**b).clone()),
                    div(mul((**a).clone(), self.derivative(b)?), sq((**b).clone())),
                ),
                BinOp::Pow => {
                    // b·a^(b-1)·a' + a^b·log(a)·b' (no division by a, which
                    // is 0 where a^b is 0; the second term drops out with
                    // a constant exponent, b' = 0)
                    let (da, db) = (self.derivative(a)?, self.derivative(b)?);
                    let b1 = sub((**b).clone(), num(1.0));
                    add(
                        mul(
                            mul((**b).clone(), Expr::bin(BinOp::Pow, (**a).clone(), b1)),
                            da,
                        ),
                        mul(mul(e.clone(), call(Bi::Log, (**a).clone())), db),
                    )
                }
                BinOp::Or
                | BinOp::And
                | BinOp::Lt
                | BinOp::Le
                | BinOp::Gt
                | BinOp::Ge
                | BinOp::Eq
                | BinOp::Ne => num(0.0),
                BinOp::EAdd | BinOp::ESub | BinOp::EMul | BinOp::EDiv | BinOp::EPow => {
                    return Err("an element-wise operator".into())
                }
            },
            If(branches, otherwise) => {
                let mut bs = Vec::new();
                for (c, v) in branches {
                    bs.push((c.clone(), self.derivative(v)?));
                }
                If(bs, Box::new(self.derivative(otherwise)?))
            }
            Builtin(b, args) => {
                use Bi as B;
                let a = args.first().cloned().unwrap_or(Num(0.0));
                match b {
                    B::Pre | B::Initial | B::Terminal | B::Sample | B::Sign => num(0.0),
                    B::Abs => mul(call(B::Sign, a.clone()), self.derivative(&a)?),
                    B::Sqrt => div(self.derivative(&a)?, mul(num(2.0), e.clone())),
                    B::Exp => mul(e.clone(), self.derivative(&a)?),
                    B::Log => div(self.derivative(&a)?, a),
                    B::Log10 => div(self.derivative(&a)?, mul(a, num(std::f64::consts::LN_10))),
                    B::Sin => mul(call(B::Cos, a.clone()), self.derivative(&a)?),
                    B::Cos => Unary(
                        UnOp::Neg,
                        Box::new(mul(call(B::Sin, a.clone()), self.derivative(&a)?)),
                    ),
                    B::Tan => div(self.derivative(&a)?, sq(call(B::Cos, a))),
                    B::Asin | B::Acos => {
                        let d = div(self.derivative(&a)?, call(B::Sqrt, sub(num(1.0), sq(a))));
                        if *b == B::Asin {
                            d
                        } else {
                            Unary(UnOp::Neg, Box::new(d))
                        }
                    }
                    B::Atan => div(self.derivative(&a)?, add(num(1.0), sq(a))),
                    B::Atan2 => {
                        let (y, x) = (a, args.get(1).cloned().unwrap_or(Num(1.0)));
                        let (dy, dx) = (self.derivative(&y)?, self.derivative(&x)?);
                        div(
                            sub(mul(x.clone(), dy), mul(y.clone(), dx)),
                            add(sq(x), sq(y)),
                        )
                    }
                    B::Sinh => mul(call(B::Cosh, a.clone()), self.derivative(&a)?),
                    B::Cosh => mul(call(B::Sinh, a.clone()), self.derivative(&a)?),
                    B::Tanh => div(self.derivative(&a)?, sq(call(B::Cosh, a))),
                    B::Min | B::Max => {
                        let c = args.get(1).cloned().unwrap_or(Num(0.0));
                        let op = if *b == B::Min { BinOp::Lt } else { BinOp::Gt };
                        let (d1, d2) = (self.derivative(&a)?, self.derivative(&c)?);
                        If(vec![(Expr::bin(op, a, c), d1)], Box::new(d2))
                    }
                    B::NoEvent => call(B::NoEvent, self.derivative(&a)?),
                    B::Smooth => {
                        let x = args.get(1).cloned().unwrap_or(Num(0.0));
                        self.derivative(&x)?
                    }
                }
            }
        })
    }

    /// Differentiate equation `e` into a new equation (with its columns).
    fn differentiate(&mut self, e: usize) -> Result<usize, Diagnostic> {
        let (l, r) = (self.eqs[e].lhs.clone(), self.eqs[e].rhs.clone());
        let dl = self.derivative(&l);
        let dr = self.derivative(&r);
        let origin = self.eqs[e].origin;
        let (dl, dr) = match (dl, dr) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(what), _) | (_, Err(what)) => {
                let eq = &self.m.equations[origin];
                return Err(Diagnostic::error(
                    format!("index reduction must differentiate this equation, which has {what}"),
                    eq.origin.span,
                    "differentiated by index reduction",
                ));
            }
        };
        let k = self.eqs.len();
        self.eqs.push(Eq {
            lhs: dl,
            rhs: dr,
            origin,
            times: self.eqs[e].times + 1,
            deriv: None,
            parent: Some(e),
        });
        self.eqs[e].deriv = Some(k);
        Ok(k)
    }
}

/// Reduce the index of `m` in place where it is higher than 1. `continuous`
/// marks the flat equations of the continuous part (the others are the
/// discrete update's). `Ok(None)`: nothing to do (the model is unchanged),
/// or Pantelides found a singular system, which the analysis reports.
pub(crate) fn reduce(
    m: &mut FlatModel,
    continuous: &[bool],
) -> Result<Option<IndexReduction>, Vec<Diagnostic>> {
    let n = m.vars.len();
    let mut p = Problem {
        m,
        n,
        cols: Vec::new(),
        col_of: HashMap::new(),
        eqs: Vec::new(),
        written_states: Default::default(),
        reinit: m.reinits.iter().map(|r| r.state).collect(),
    };
    for v in 0..n {
        if p.continuous(v) {
            p.col(v, 0);
        }
    }
    // the equations, with `der(v)` as the placeholder of (v, 1)
    for (i, eq) in p.m.equations.iter().enumerate() {
        if !continuous.get(i).copied().unwrap_or(true) {
            continue;
        }
        p.eqs.push(Eq {
            lhs: eq.lhs.clone(),
            rhs: eq.rhs.clone(),
            origin: i,
            times: 0,
            deriv: None,
            parent: None,
        });
    }
    let mut ders = Vec::new();
    for e in &p.eqs {
        for x in [&e.lhs, &e.rhs] {
            x.visit(&mut |s| {
                if let Expr::Der(v) = s {
                    ders.push(*v);
                }
            });
        }
    }
    for v in ders {
        p.col(v, 1);
        p.written_states.insert(v);
    }
    let place = |p: &Problem, x: &Expr| {
        x.replace(&|s| match s {
            Expr::Der(v) => p.col_of.get(&(*v, 1)).map(|&c| Expr::Var(p.n + c)),
            _ => None,
        })
    };
    for i in 0..p.eqs.len() {
        let (l, r) = (place(&p, &p.eqs[i].lhs), place(&p, &p.eqs[i].rhs));
        p.eqs[i].lhs = l;
        p.eqs[i].rhs = r;
    }
    if !pantelides(&mut p)? || p.eqs.iter().all(|e| e.times == 0) {
        return Ok(None);
    }
    let dummy = dummy_derivatives(&p).map_err(|d| vec![d])?;
    let Problem {
        cols, col_of, eqs, ..
    } = p;
    Ok(Some(rewrite(m, n, &cols, &col_of, eqs, &dummy)))
}

/// Pantelides' algorithm on `p`: every equation matched to a highest
/// derivative, differentiating where no augmenting path exists. `false`
/// where an equation would be differentiated more than
/// [`MAX_DIFFERENTIATIONS`] times (a singular system).
fn pantelides(p: &mut Problem) -> Result<bool, Vec<Diagnostic>> {
    // the incidence restricted to the highest derivatives, kept up to date
    // as columns get derivatives (each removed once, from the rows that
    // hold it) and equations are added: linear in the model, not a new
    // incidence after every differentiation
    let mut inc: Vec<Vec<usize>> = Vec::with_capacity(p.eqs.len());
    let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); p.cols.len()];
    let add_row =
        |p: &Problem, inc: &mut Vec<Vec<usize>>, rows_of: &mut Vec<Vec<usize>>, e: usize| {
            let cols = p.incidence(e);
            rows_of.resize(p.cols.len(), Vec::new());
            for &c in &cols {
                rows_of[c].push(e);
            }
            inc.push(
                cols.into_iter()
                    .filter(|&c| p.cols[c].deriv.is_none())
                    .collect(),
            );
        };
    for e in 0..p.eqs.len() {
        add_row(p, &mut inc, &mut rows_of, e);
    }
    let mut eq_of: Vec<Option<usize>> = vec![None; p.cols.len()];
    let mut var_of: Vec<Option<usize>> = vec![None; p.eqs.len()];
    let mut visited = Visited::new(p.cols.len());
    let originals = p.eqs.len();
    for k in 0..originals {
        let mut i = k;
        loop {
            if augment(i, &inc, &mut eq_of, &mut var_of, &mut visited) {
                break;
            }
            let mut colored: Vec<usize> = visited.visited().to_vec();
            colored.sort_unstable();
            let mut rows = vec![i];
            rows.extend(colored.iter().filter_map(|&c| eq_of[c]));
            rows.sort_unstable();
            rows.dedup();
            if rows.iter().any(|&e| p.eqs[e].times >= MAX_DIFFERENTIATIONS) {
                return Ok(false);
            }
            for &c in &colored {
                let col = p.cols[c];
                p.col(col.base, col.order + 1);
                for &r in &rows_of[c] {
                    inc[r].retain(|&x| x != c);
                }
            }
            let mut derived = HashMap::new();
            for &l in &rows {
                let d = p.differentiate(l).map_err(|d| vec![d])?;
                add_row(p, &mut inc, &mut rows_of, d);
                derived.insert(l, d);
            }
            eq_of.resize(p.cols.len(), None);
            var_of.resize(p.eqs.len(), None);
            for &c in &colored {
                if let (Some(e), Some(dc)) = (eq_of[c], p.cols[c].deriv) {
                    if let Some(&de) = derived.get(&e) {
                        eq_of[dc] = Some(de);
                        var_of[de] = Some(dc);
                    }
                }
            }
            i = derived[&i];
            visited.grow(p.cols.len());
        }
    }
    Ok(true)
}

/// How much a column should stay a true derivative (its variable below it
/// a state): the lower, the sooner it is made a dummy. `never` first, then
/// a derivative of a derivative (its variable below is one the compiler
/// made; among them by their variable's priority), `avoid`, the default,
/// `prefer`, `always` (and a variable a `reinit` sets) last.
fn keep_priority(p: &Problem, c: usize) -> (u8, u8) {
    let col = p.cols[c];
    let var = &p.m.vars[col.base];
    // a variable that a `reinit` sets must stay a state, as `always`
    let select = if p.reinit.contains(&col.base) {
        Some(5)
    } else {
        var.state_select
    };
    let own = match select {
        Some(1) => 0,
        Some(2) => 2,
        Some(s) if s >= 4 => 2 * s,
        // default: a variable of the model that is a state as written
        // (its `der` appears) before one that index reduction
        // differentiated, and one with a fixed start before one without
        _ => {
            let written = p.written_states.contains(&col.base);
            4 + 2 * u8::from(written) + u8::from(var.fixed == Some(true))
        }
    };
    if col.order >= 2 && select != Some(1) {
        // a derivative of a derivative: its variable below is one the
        // reduction made; among them, by their base variable's priority
        (1, own)
    } else {
        (own, 0)
    }
}

/// The dummy derivatives (Mattsson & Söderlind): at each level, from the
/// highest, as many of the candidate derivatives as there are
/// differentiated equations at that level, such that those equations
/// determine them (a matching of the equations to the chosen columns,
/// found greedily in the order of [`keep_priority`], which gives the
/// choice of least priority among the structurally regular ones); the
/// next level has the equations one differentiation lower and the
/// antiderivatives of the chosen columns as candidates.
fn dummy_derivatives(p: &Problem) -> Result<Vec<bool>, Diagnostic> {
    let mut dummy = vec![false; p.cols.len()];
    let mut rows: Vec<usize> = (0..p.eqs.len())
        .filter(|&e| p.eqs[e].deriv.is_none() && p.eqs[e].times >= 1)
        .collect();
    let mut cands: Vec<usize> = (0..p.cols.len())
        .filter(|&c| p.cols[c].deriv.is_none() && p.cols[c].order >= 1)
        .collect();
    while !rows.is_empty() {
        cands.sort_by_key(|&c| (keep_priority(p, c), c));
        // the transposed incidence: candidate -> rows containing it
        let mut inc_t: Vec<Vec<usize>> = vec![Vec::new(); cands.len()];
        let cand_index: HashMap<usize, usize> =
            cands.iter().enumerate().map(|(k, &c)| (c, k)).collect();
        for (j, &e) in rows.iter().enumerate() {
            for c in p.incidence(e) {
                if let Some(&k) = cand_index.get(&c) {
                    inc_t[k].push(j);
                }
            }
        }
        let mut row_of: Vec<Option<usize>> = vec![None; rows.len()];
        let mut cand_of: Vec<Option<usize>> = vec![None; cands.len()];
        let mut visited = Visited::new(rows.len());
        let mut chosen = Vec::new();
        for (k, &c) in cands.iter().enumerate() {
            if chosen.len() == rows.len() {
                break;
            }
            if augment(k, &inc_t, &mut row_of, &mut cand_of, &mut visited) {
                chosen.push(c);
            }
        }
        if chosen.len() < rows.len() {
            let e = rows[row_of.iter().position(|r| r.is_none()).unwrap_or(0)];
            let eq = &p.m.equations[p.eqs[e].origin];
            return Err(Diagnostic::error(
                format!(
                    "index reduction finds no derivative that this equation, differentiated {} time(s), can determine",
                    p.eqs[e].times
                ),
                eq.origin.span,
                "differentiated by index reduction",
            ));
        }
        for &c in &chosen {
            dummy[c] = true;
        }
        rows = rows
            .iter()
            .filter(|&&e| p.eqs[e].times >= 2)
            .filter_map(|&e| p.eqs[e].parent)
            .collect();
        cands = chosen
            .iter()
            .filter(|&&c| p.cols[c].order >= 2)
            .filter_map(|&c| {
                p.col_of
                    .get(&(p.cols[c].base, p.cols[c].order - 1))
                    .copied()
            })
            .collect();
    }
    Ok(dummy)
}

/// The name of derivative `k` of `name`: `der(x)`, `der(der(x))`, …
fn der_name(name: &str, k: usize) -> String {
    let mut s = name.to_string();
    for _ in 0..k {
        s = format!("der({s})");
    }
    s
}

/// Rewrite `m` with the reduced system: the placeholders replaced, the
/// differentiated equations appended, the new variables made.
fn rewrite(
    m: &mut FlatModel,
    n: usize,
    cols: &[Col],
    col_of: &HashMap<(VarId, usize), usize>,
    eqs: Vec<Eq>,
    dummy: &[bool],
) -> IndexReduction {
    let mut report = IndexReduction::default();
    // a variable for each dummy, and for each true derivative that is a
    // state itself (its own derivative a true one)
    let mut var_of_col: HashMap<usize, VarId> = HashMap::new();
    let mut defining: Vec<(VarId, usize)> = Vec::new();
    for (c, col) in cols.iter().enumerate() {
        if col.order == 0 {
            continue;
        }
        let truly_derived = col.deriv.is_some_and(|d| !dummy[d]);
        if !dummy[c] && !truly_derived {
            continue;
        }
        let base = &m.vars[col.base];
        let mut v = base.clone();
        v.name = der_name(&base.name, col.order);
        v.binding = None;
        v.start = None;
        v.fixed = None;
        v.unit = None;
        v.display_unit = None;
        v.min = None;
        v.max = None;
        v.nominal = None;
        v.state_select = None;
        v.input = false;
        v.output = false;
        v.flow = false;
        v.final_ = false;
        v.structural = false;
        v.description = if dummy[c] {
            format!("dummy derivative of {}", base.name)
        } else {
            format!("derivative of {}, a state", base.name)
        };
        let id = m.vars.len();
        m.vars.push(v);
        var_of_col.insert(c, id);
        if dummy[c] {
            report.dummies.push(m.vars[id].name.clone());
        } else {
            defining.push((id, c));
        }
    }
    // the variable below a true derivative: the base, or its own variable
    let below = |c: usize| -> Option<VarId> {
        let col = cols[c];
        if col.order == 1 {
            return Some(col.base);
        }
        let b = *col_of.get(&(col.base, col.order - 1))?;
        var_of_col.get(&b).copied()
    };
    let rep = |c: usize| -> Expr {
        if let Some(&v) = var_of_col.get(&c) {
            return Expr::Var(v);
        }
        match below(c) {
            Some(v) => Expr::Der(v),
            None => Expr::Var(cols[c].base),
        }
    };
    let subst = |e: &Expr| {
        e.replace(&|s| match s {
            Expr::Var(v) if *v >= n => Some(rep(*v - n)),
            _ => None,
        })
    };
    let n_before = m.equations.len();
    let continuous_origins: std::collections::HashSet<usize> = eqs
        .iter()
        .filter(|e| e.times == 0)
        .map(|e| e.origin)
        .collect();
    let mut times: HashMap<usize, usize> = HashMap::new();
    for eq in &eqs {
        let (l, r) = (subst(&eq.lhs), subst(&eq.rhs));
        if eq.times == 0 {
            m.equations[eq.origin].lhs = l;
            m.equations[eq.origin].rhs = r;
        } else {
            let t = times.entry(eq.origin).or_insert(0);
            *t = (*t).max(eq.times);
            let origin = m.equations[eq.origin].origin.clone();
            let power = if eq.times > 1 {
                format!("^{}", eq.times)
            } else {
                String::new()
            };
            report.equations.push(format!(
                "d{power}/dt{power}: {} = {}",
                m.expr_text(&l),
                m.expr_text(&r)
            ));
            m.equations.push(Equation {
                lhs: l,
                rhs: r,
                origin,
            });
        }
    }
    for (v, c) in defining {
        let Some(b) = below(c) else { continue };
        // (the equation of the derivative's definition, at the declaration
        // of the variable it derives from)
        let origin = at(m.vars[cols[c].base].span);
        m.equations.push(Equation {
            lhs: Expr::Var(v),
            rhs: Expr::Der(b),
            origin,
        });
    }
    let mut diff: Vec<(usize, usize)> = times.into_iter().collect();
    diff.sort_unstable();
    report.differentiated = diff;
    // what reads `der(v)` outside the continuous equations reads the dummy
    // where `v` is no longer a state: the initial equations, the discrete
    // update's equations, the checks, the reinits and terminations
    let rd = |e: &Expr| replace_der(e, col_of, dummy, &var_of_col);
    for (i, eq) in m.equations.iter_mut().enumerate().take(n_before) {
        if !continuous_origins.contains(&i) {
            let (l, r) = (rd(&eq.lhs), rd(&eq.rhs));
            eq.lhs = l;
            eq.rhs = r;
        }
    }
    for eq in &mut m.initial_equations {
        let (l, r) = (rd(&eq.lhs), rd(&eq.rhs));
        eq.lhs = l;
        eq.rhs = r;
    }
    for a in &mut m.asserts {
        a.condition = rd(&a.condition);
        for part in &mut a.message {
            if let MessagePart::Value(e, _) = part {
                *e = rd(e);
            }
        }
    }
    for r in &mut m.reinits {
        r.condition = rd(&r.condition);
        r.value = rd(&r.value);
    }
    for t in &mut m.terminates {
        t.condition = rd(&t.condition);
    }
    // which variables are states now
    let mut is_state = vec![false; m.vars.len()];
    for e in &m.equations {
        for x in [&e.lhs, &e.rhs] {
            x.visit(&mut |s| {
                if let Expr::Der(v) = s {
                    is_state[*v] = true;
                }
            });
        }
    }
    for (v, var) in m.vars.iter().enumerate() {
        if is_state[v] {
            report.states.push(var.name.clone());
        }
    }
    // the states the differentiated equations involve (for the messages)
    let mut involved = vec![false; m.vars.len()];
    for e in &m.equations[n_before..] {
        for x in [&e.lhs, &e.rhs] {
            x.visit(&mut |s| {
                if let Expr::Var(v) | Expr::Der(v) = s {
                    involved[*v] = true;
                }
            });
        }
    }
    let constrained: Vec<String> = (0..m.vars.len())
        .filter(|&v| is_state[v] && involved[v])
        .map(|v| m.vars[v].name.clone())
        .collect();
    // `stateSelect = always` that the constraints overrule
    for (c, col) in cols.iter().enumerate() {
        let var = &m.vars[col.base];
        if col.order == 1 && dummy[c] && var.state_select == Some(5) && !is_state[col.base] {
            m.warnings.push(Diagnostic::warning(
                format!(
                    "`{}` has stateSelect = always, but the constraints leave fewer states than the variables that ask for it: index reduction made `{}` a dummy derivative",
                    var.name,
                    der_name(&var.name, 1)
                ),
                var.span,
                "not a state",
            ));
        }
    }
    // a fixed start of a variable that is no longer a state
    let mut dropped = Vec::new();
    for (c, col) in cols.iter().enumerate() {
        if col.order != 1 || !dummy[c] {
            continue;
        }
        let v = col.base;
        if m.vars[v].fixed == Some(true) && !is_state[v] {
            m.vars[v].fixed = None;
            dropped.push(v);
        }
    }
    // As many of them as the states the constraints involve have no fixed
    // start of their own (a state the reduction made from a derivative has
    // none) become initial equations `v = start`, as Modelica reads a fixed
    // start: the initialization then determines those states from them.
    // The rest are redundant: checked against the constraints.
    let free = (0..m.vars.len())
        .filter(|&v| is_state[v] && involved[v] && m.vars[v].fixed != Some(true))
        .count();
    let kept: Vec<VarId> = dropped.iter().copied().take(free).collect();
    let dropped: Vec<VarId> = dropped.iter().copied().skip(free).collect();
    for &v in &kept {
        let var = &m.vars[v];
        report.start_equations.push(var.name.clone());
        m.initial_equations.push(Equation {
            lhs: Expr::Var(v),
            rhs: var.start.clone().unwrap_or(Expr::Num(0.0)),
            origin: at(var.span),
        });
    }
    // one warning for them all, at each distinct declaration
    if let Some(&first) = dropped.first() {
        let names: Vec<String> = dropped
            .iter()
            .map(|&v| format!("`{}`", m.vars[v].name))
            .collect();
        let (what, verb, them) = if names.len() == 1 {
            ("the fixed start value of", "is", "it")
        } else {
            ("the fixed start values of", "are", "them")
        };
        let from = if constrained.is_empty() {
            format!("the constraints determine {them} (from time and the parameters)")
        } else {
            format!(
                "index reduction chose the states {}, and the constraints determine these variables from them",
                constrained.join(", ")
            )
        };
        let mut w = Diagnostic::warning(
            format!(
                "{what} {} {verb} not used: {from}; the start values are checked against the constraints at initialization",
                names.join(", ")
            ),
            m.vars[first].span,
            "fixed start dropped",
        );
        let mut seen = vec![m.vars[first].span];
        for &v in &dropped[1..] {
            let span = m.vars[v].span;
            if !seen.contains(&span) {
                seen.push(span);
                w = w.with_label(span, "fixed start dropped");
            }
        }
        m.warnings.push(w);
    }
    for v in dropped {
        let var = &m.vars[v];
        report.dropped_starts.push(var.name.clone());
        let start = var.start.clone().unwrap_or(Expr::Num(0.0));
        // agreement with the constraint, checked at initialization
        let tol = Expr::bin(
            BinOp::Mul,
            Expr::Num(1e-6),
            Expr::Builtin(
                Builtin::Max,
                vec![
                    Expr::Num(1.0),
                    Expr::Builtin(Builtin::Abs, vec![start.clone()]),
                ],
            ),
        );
        let cond = Expr::bin(
            BinOp::Le,
            Expr::Builtin(
                Builtin::Abs,
                vec![Expr::bin(BinOp::Sub, Expr::Var(v), start.clone())],
            ),
            tol,
        );
        m.asserts.push(Assert {
            condition: cond,
            message: vec![
                MessagePart::Text(format!("the fixed start value of `{}`, ", var.name)),
                MessagePart::Value(start.clone(), value_format()),
                MessagePart::Text(", contradicts the value ".into()),
                MessagePart::Value(Expr::Var(v), value_format()),
                MessagePart::Text(if constrained.is_empty() {
                    " that the constraints give it (from time and the parameters)".to_string()
                } else {
                    format!(
                        " that the constraints give it from the states index reduction chose ({}) and their start values",
                        constrained.join(", ")
                    )
                }),
            ],
            level: AssertLevel::Error,
            kind: CheckKind::Initial(v),
            origin: at(var.span),
            location: String::new(),
        });
    }
    report
}

/// The origin of what the reduction adds for a variable: its declaration.
fn at(span: crate::source::Span) -> crate::flat::Origin {
    crate::flat::Origin {
        kind: crate::flat::OriginKind::Equation,
        component: String::new(),
        span,
    }
}

/// Six significant digits, as `String(x)`.
fn value_format() -> Format {
    Format {
        kind: FormatKind::Real {
            significant_digits: 6,
        },
        min_length: 0,
        left_justified: false,
    }
}

/// `der(v)` outside the continuous equations, where `(v, 1)` became a
/// dummy: the dummy's variable.
fn replace_der(
    e: &Expr,
    col_of: &HashMap<(VarId, usize), usize>,
    dummy: &[bool],
    var_of_col: &HashMap<usize, VarId>,
) -> Expr {
    e.replace(&|s| match s {
        Expr::Der(v) => {
            let c = *col_of.get(&(*v, 1))?;
            if dummy[c] {
                var_of_col.get(&c).map(|&d| Expr::Var(d))
            } else {
                None
            }
        }
        _ => None,
    })
}
