//! Lowering a sorted model to the tape: hash-consed instructions with
//! peephole simplification, relations to zero crossings and modes, the
//! entry points' programs, and the checks.

use std::collections::HashMap;

use crate::analysis::{Sorted, Step, Unknown};
use crate::ast::{BinOp, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{Builtin, CheckKind, Expr, FlatModel, MessagePart, VarId, Variability};

use super::events::time_threshold;
use super::init::initial_unknowns;
use super::interp::eval_f1;
use super::jacobian::differentiate;
use super::params::{eval_const, order_parameters, renumber, start_expr};
use super::tape::*;

pub(super) struct Lower<'a> {
    pub(super) m: &'a FlatModel,
    pub(super) ops: Vec<Op>,
    pub(super) cse: HashMap<(u8, u64, u64, u64), Reg>,
    /// Register of each variable / derivative already known.
    pub(super) reg: HashMap<Unknown, Reg>,
    pub(super) param_index: HashMap<VarId, u32>,
    pub(super) relations: Vec<Relation>,
    pub(super) rel_index: HashMap<(u8, Reg, Reg), u32>,
    /// The entry of each discrete variable in the discrete state, and their
    /// number (the flags follow).
    pub(super) disc_index: HashMap<VarId, u32>,
    pub(super) n_disc: u32,
    /// While lowering the discrete update: the registers of the new values
    /// of the discrete variables assigned so far.
    pub(super) disc_new: Option<HashMap<VarId, Reg>>,
    /// The samples met, (start, interval) over parameters.
    pub(super) samples: Vec<(Expr, Expr)>,
}

impl<'a> Lower<'a> {
    pub(super) fn push(&mut self, op: Op) -> Reg {
        let key = op.key();
        if let Some(&r) = self.cse.get(&key) {
            return r;
        }
        let r = self.ops.len() as Reg;
        self.ops.push(op);
        self.cse.insert(key, r);
        r
    }

    pub(super) fn konst(&mut self, v: f64) -> Reg {
        self.push(Op::Const(v))
    }

    pub(super) fn is_const(&self, r: Reg, v: f64) -> bool {
        matches!(self.ops[r as usize], Op::Const(c) if c == v)
    }

    // Peephole-simplifying constructors (used heavily by differentiation).
    pub(super) fn add(&mut self, a: Reg, b: Reg) -> Reg {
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
    pub(super) fn sub(&mut self, a: Reg, b: Reg) -> Reg {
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
    pub(super) fn mul(&mut self, a: Reg, b: Reg) -> Reg {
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
    pub(super) fn div(&mut self, a: Reg, b: Reg) -> Reg {
        if self.is_const(a, 0.0) {
            return self.konst(0.0);
        }
        if self.is_const(b, 1.0) {
            return a;
        }
        self.push(Op::Div(a, b))
    }
    pub(super) fn neg(&mut self, a: Reg) -> Reg {
        match self.ops[a as usize] {
            Op::Const(x) => self.konst(-x),
            Op::Neg(b) => b,
            _ => self.push(Op::Neg(a)),
        }
    }

    pub(super) fn unknown_name(&self, u: Unknown) -> String {
        match u {
            Unknown::Var(v) => self.m.vars[v].name.clone(),
            Unknown::Der(v) => format!("der({})", self.m.vars[v].name),
        }
    }

    pub(super) fn lower(&mut self, e: &Expr, no_event: bool) -> Result<Reg, Diagnostic> {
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
            Expr::Var(v) if self.disc_index.contains_key(v) => {
                match self.disc_new.as_ref().and_then(|n| n.get(v)) {
                    Some(&r) => r,
                    None => self.push(Op::Disc(self.disc_index[v])),
                }
            }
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

    pub(super) fn builtin(
        &mut self,
        b: Builtin,
        args: &[Expr],
        no_event: bool,
    ) -> Result<Reg, Diagnostic> {
        use Builtin::*;
        match b {
            Pre => match &args[0] {
                Expr::Var(v) if self.disc_index.contains_key(v) => {
                    let i = Tape::pre_entry(self.n_disc as usize, self.disc_index[v] as usize);
                    Ok(self.push(Op::Disc(i as u32)))
                }
                // of a continuous variable: its value at the event
                other => self.lower(other, no_event),
            },
            Initial => Ok(self.push(Op::Disc(self.n_disc + Tape::FLAG_INITIAL as u32))),
            Terminal => Ok(self.push(Op::Disc(self.n_disc + Tape::FLAG_TERMINAL as u32))),
            Sample => {
                let (s, i) = (self.lower(&args[0], true)?, self.lower(&args[1], true)?);
                let active = self.push(Op::Disc(self.n_disc + Tape::FLAG_INSTANT as u32));
                let key = (
                    renumber(self.m, &args[0], &self.param_index),
                    renumber(self.m, &args[1], &self.param_index),
                );
                if !self.samples.contains(&key) {
                    self.samples.push(key);
                }
                Ok(self.push(Op::Sample(s, i, active)))
            }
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

    pub(super) fn relation(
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
        disc_index: sorted
            .discrete
            .iter()
            .enumerate()
            .map(|(i, &v)| (v, i as u32))
            .collect(),
        n_disc: sorted.discrete.len() as u32,
        disc_new: None,
        samples: Vec::new(),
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
    let mut output_types = Vec::new();
    for v in m.unknowns() {
        if m.vars[v].hidden {
            continue;
        }
        let r = match l.disc_index.get(&v) {
            Some(&i) => Some(l.push(Op::Disc(i))),
            None => l.reg.get(&Unknown::Var(v)).copied(),
        };
        if let Some(r) = r {
            outputs.push((m.vars[v].name.clone(), r));
            output_types.push(m.vars[v].ty);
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
    // `pre(v) = <parameters>` (or `v = …`) for a discrete v: its start
    let mut discrete_start: HashMap<VarId, Expr> = HashMap::new();
    let discrete_of = |e: &Expr| match e {
        Expr::Var(v) if l.disc_index.contains_key(v) => Some(*v),
        Expr::Builtin(Builtin::Pre, args) => match args.as_slice() {
            [Expr::Var(v)] if l.disc_index.contains_key(v) => Some(*v),
            _ => None,
        },
        _ => None,
    };
    let mut init_eqs_rest = Vec::new();
    for (e_idx, eq) in m.initial_equations.iter().enumerate() {
        let param_only = |e: &Expr| m.reads_parameters_only(e);
        match (discrete_of(&eq.lhs), discrete_of(&eq.rhs)) {
            (Some(v), _) if param_only(&eq.rhs) => {
                discrete_start.insert(v, renumber(m, &eq.rhs, &l.param_index));
            }
            (_, Some(v)) if param_only(&eq.lhs) => {
                discrete_start.insert(v, renumber(m, &eq.lhs, &l.param_index));
            }
            _ => init_eqs_rest.push((e_idx, eq)),
        }
    }
    for (e_idx, eq) in init_eqs_rest {
        let param_only = |e: &Expr| m.reads_parameters_only(e);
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
    let discrete = lower_update(&mut l, m, sorted)?;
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
    let samples = std::mem::take(&mut l.samples);
    let roots = |regs: &mut dyn Iterator<Item = Reg>| program(&ops, regs);
    let prog_eval = roots(&mut f.iter().chain(g.iter()).copied());
    let prog_jac = roots(&mut jac.iter().map(|x| x.2));
    let prog_zc = roots(&mut relations.iter().map(|r| r.zc));
    let prog_out = roots(&mut outputs.iter().map(|o| o.1));
    let prog_init = roots(&mut init_res.iter().copied());
    let prog_init_jac = roots(&mut init_jac.iter().map(|x| x.2));
    let prog_update = roots(
        &mut discrete.update.iter().copied().chain(
            discrete
                .reinits
                .iter()
                .flat_map(|r| [r.0, r.2])
                .chain(discrete.terminates.iter().map(|t| t.0)),
        ),
    );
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
        discrete_names: sorted
            .discrete
            .iter()
            .map(|&v| m.vars[v].name.clone())
            .collect(),
        discrete_types: sorted.discrete.iter().map(|&v| m.vars[v].ty).collect(),
        discrete_start: sorted
            .discrete
            .iter()
            .map(|&v| match discrete_start.remove(&v) {
                Some(e) => e,
                None => start_expr(m, v, &l.param_index),
            })
            .collect(),
        update: discrete.update,
        reinits: discrete.reinits,
        terminates: discrete.terminates,
        prog_update,
        samples,
        ops,
    })
}

/// The registers of the discrete update.
struct Update {
    update: Vec<Reg>,
    reinits: Vec<(Reg, u32, Reg)>,
    terminates: Vec<(Reg, String)>,
}

/// The discrete update over the tape: the new value of each discrete
/// variable in the sorted order (reads of discrete variables assigned
/// before are of their new values, `pre` of the held ones), the
/// reinitializations and the terminations.
fn lower_update(
    l: &mut Lower<'_>,
    m: &FlatModel,
    sorted: &Sorted,
) -> Result<Update, Vec<Diagnostic>> {
    let mut diags = Vec::new();
    l.disc_new = Some(HashMap::new());
    for step in &sorted.discrete_steps {
        match l.lower(&step.value, false) {
            Ok(r) => {
                if let Some(n) = l.disc_new.as_mut() {
                    n.insert(step.var, r);
                }
            }
            Err(d) => diags.push(d),
        }
    }
    let mut reinits = Vec::new();
    for r in &m.reinits {
        let k = sorted.states.iter().position(|&s| s == r.state);
        let lowered = l
            .lower(&r.condition, false)
            .and_then(|c| Ok((c, l.lower(&r.value, false)?)));
        match (k, lowered) {
            (Some(k), Ok((c, v))) => reinits.push((c, k as u32, v)),
            (_, Err(d)) => diags.push(d),
            (None, _) => {}
        }
    }
    let mut terminates = Vec::new();
    for t in &m.terminates {
        match l.lower(&t.condition, false) {
            Ok(c) => terminates.push((c, t.message.clone())),
            Err(d) => diags.push(d),
        }
    }
    let update = sorted
        .discrete
        .iter()
        .map(|v| {
            l.disc_new
                .as_ref()
                .and_then(|n| n.get(v).copied())
                .unwrap_or_default()
        })
        .collect();
    l.disc_new = None;
    if diags.is_empty() {
        Ok(Update {
            update,
            reinits,
            terminates,
        })
    } else {
        Err(diags)
    }
}

/// The run-time checks of the model: its assertions and the `min`/`max`
/// ranges of its variables and parameters, their conditions evaluated as
/// they stand (no events).
fn lower_checks(l: &mut Lower<'_>, m: &FlatModel) -> Result<Vec<Check>, Vec<Diagnostic>> {
    let mut out = Vec::new();
    let mut diags = Vec::new();
    for a in &m.asserts {
        let parameters_only = m.reads_parameters_only(&a.condition);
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
            CheckKind::Min(v) | CheckKind::Max(v) | CheckKind::Initial(v) => {
                Some(m.vars[v].name.clone())
            }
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
