//! Phase 4: structural analysis of a flat model.
//!
//! States are the variables under `der`. The remaining unknowns and the
//! derivatives are matched to equations (augmenting paths), the matched
//! system is put in block-lower-triangular order (Tarjan's strongly connected
//! components), and each block is solved symbolically for its variable where
//! the variable occurs once and can be isolated; every other block (a
//! nonlinear equation, an algebraic loop) becomes residuals of a
//! semi-explicit index-1 DAE whose variables are algebraic unknowns.
//! A structurally singular or higher-index system is rejected with the
//! equations and variables involved named.

mod index;

use std::collections::HashMap;

pub use index::IndexReduction;

use crate::ast::{BinOp, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{Expr, FlatModel, VarId, Variability};

/// An unknown of the structural problem: a variable, or the derivative of a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unknown {
    Var(VarId),
    Der(VarId),
}

impl Unknown {
    /// The unknown an expression names (`x` or `der(x)`), if it names one.
    pub fn of(e: &Expr) -> Option<Unknown> {
        match e {
            Expr::Var(v) => Some(Unknown::Var(*v)),
            Expr::Der(v) => Some(Unknown::Der(*v)),
            _ => None,
        }
    }
}

/// One step of the sorted system.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// `target := value` (solved symbolically).
    Assign {
        target: Unknown,
        value: Expr,
        equation: usize,
    },
    /// Residual equations `0 = lhs - rhs` for the algebraic unknowns of a
    /// block that could not be solved symbolically (`equations` are indices
    /// into the flat model, `residuals` the equations after alias
    /// substitution).
    Residual {
        unknowns: Vec<Unknown>,
        equations: Vec<usize>,
        residuals: Vec<(Expr, Expr)>,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Sorted {
    /// Variables whose derivative appears: the states `x`, in order.
    pub states: Vec<VarId>,
    /// The algebraic unknowns `z` of the DAE (empty for an explicit ODE).
    pub algebraic: Vec<Unknown>,
    /// The steps in evaluation order.
    pub steps: Vec<Step>,
    /// Number of alias equations (`a = b`, `a = -b`) eliminated before
    /// matching.
    pub aliases: usize,
    /// The discrete variables (held between events, in the order of the
    /// discrete state), and the discrete update: one assignment per
    /// discrete variable, in an order where each reads only the discrete
    /// variables assigned before it (and any through `pre`).
    pub discrete: Vec<VarId>,
    pub discrete_steps: Vec<DiscreteStep>,
}

/// `var := value` of the discrete update, from flat equation `equation`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteStep {
    pub var: VarId,
    pub value: Expr,
    pub equation: usize,
}

/// An alias: `variable = ±root`, from flat equation `equation`.
#[derive(Debug, Clone, Copy)]
struct Alias {
    var: VarId,
    root: VarId,
    negated: bool,
    equation: usize,
}

/// Alias elimination: `a = b` and `a = -b` between unknowns (as written, or
/// as `0 = a + b` / `0 = a - b` from connection sets) are removed before
/// matching; each alias becomes a final assignment from its root (a state
/// where there is one). Returns the remaining equations (original index,
/// substituted sides) and the aliases.
fn eliminate_aliases(
    m: &FlatModel,
    is_state: &dyn Fn(VarId) -> bool,
    discrete_eq: &[bool],
) -> (Vec<(usize, Expr, Expr)>, Vec<Alias>) {
    let continuous = |v: VarId| m.vars[v].variability == Variability::Continuous;
    let pair = |l: &Expr, r: &Expr| -> Option<(VarId, VarId, bool)> {
        use Expr::*;
        match (l, r) {
            (Var(a), Var(b)) => Some((*a, *b, false)),
            (Var(a), Unary(UnOp::Neg, b)) | (Unary(UnOp::Neg, b), Var(a)) => match **b {
                Var(b) => Some((*a, b, true)),
                _ => None,
            },
            (Num(z), Binary(op, a, b)) | (Binary(op, a, b), Num(z)) if *z == 0.0 => {
                match (&**a, &**b, op) {
                    (Var(a), Var(b), BinOp::Add) => Some((*a, *b, true)),
                    (Var(a), Var(b), BinOp::Sub) => Some((*a, *b, false)),
                    _ => None,
                }
            }
            _ => None,
        }
    };
    fn find(p: &HashMap<VarId, (VarId, bool)>, v: VarId) -> (VarId, bool) {
        let (mut cur, mut neg) = (v, false);
        while let Some(&(q, n)) = p.get(&cur) {
            neg ^= n;
            cur = q;
        }
        (cur, neg)
    }
    let mut parent: HashMap<VarId, (VarId, bool)> = HashMap::new();
    let mut removed: Vec<Option<VarId>> = vec![None; m.equations.len()];
    for (i, e) in m.equations.iter().enumerate() {
        if discrete_eq[i] {
            continue;
        }
        let Some((a, b, neg)) = pair(&e.lhs, &e.rhs) else {
            continue;
        };
        if a == b || !continuous(a) || !continuous(b) {
            continue;
        }
        let ((ra, na), (rb, nb)) = (find(&parent, a), find(&parent, b));
        // Redundant, or a constraint between two states: not an alias (the
        // matching reports what is wrong with it).
        if ra == rb || (is_state(ra) && is_state(rb)) {
            continue;
        }
        // a = ±ra, b = ±rb, a = ±b  =>  ra = ±rb
        let rel = na ^ neg ^ nb;
        let (child, root) = if is_state(rb) || (!is_state(ra) && rb < ra) {
            (ra, rb)
        } else {
            (rb, ra)
        };
        parent.insert(child, (root, rel));
        removed[i] = Some(child);
    }
    let lookup = |v: VarId| parent.contains_key(&v).then(|| find(&parent, v));
    let kept = m
        .equations
        .iter()
        .enumerate()
        .filter(|(i, _)| removed[*i].is_none() && !discrete_eq[*i])
        .map(|(i, e)| (i, substitute(&e.lhs, &lookup), substitute(&e.rhs, &lookup)))
        .collect();
    let aliases = removed
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            c.map(|var| {
                let (root, negated) = find(&parent, var);
                Alias {
                    var,
                    root,
                    negated,
                    equation: i,
                }
            })
        })
        .collect();
    (kept, aliases)
}

fn substitute(e: &Expr, f: &dyn Fn(VarId) -> Option<(VarId, bool)>) -> Expr {
    match e {
        Expr::Var(v) => match f(*v) {
            Some((r, false)) => Expr::Var(r),
            Some((r, true)) => Expr::Unary(UnOp::Neg, Box::new(Expr::Var(r))),
            None => e.clone(),
        },
        Expr::Unary(o, a) => Expr::Unary(*o, Box::new(substitute(a, f))),
        Expr::Binary(o, a, b) => Expr::bin(*o, substitute(a, f), substitute(b, f)),
        Expr::If(bs, o) => Expr::If(
            bs.iter()
                .map(|(c, v)| (substitute(c, f), substitute(v, f)))
                .collect(),
            Box::new(substitute(o, f)),
        ),
        Expr::Builtin(b, args) => {
            Expr::Builtin(*b, args.iter().map(|a| substitute(a, f)).collect())
        }
        _ => e.clone(),
    }
}

/// Sort and solve the equations of `m`.
pub fn analyse(m: &mut FlatModel) -> Result<Sorted, Vec<Diagnostic>> {
    // A model of index 1 sorts as written; only where that fails is the
    // index reduced (Pantelides finds nothing to differentiate where the
    // matching succeeds, so the second matching would be wasted work on
    // every large model), and the reduced model sorted again.
    let failure = match sort(m) {
        Ok(sorted) => return Ok(sorted),
        Err(d) => d,
    };
    let (_, _, discrete_eq) = discrete_update(m)?;
    let continuous: Vec<bool> = discrete_eq.iter().map(|d| !d).collect();
    match index::reduce(m, &continuous)? {
        Some(r) => {
            m.index_reduction = Some(r);
            sort(m)
        }
        None => Err(failure),
    }
}

/// The analysis of a model of index 1 (see [`analyse`]).
fn sort(m: &FlatModel) -> Result<Sorted, Vec<Diagnostic>> {
    let mut states: Vec<VarId> = Vec::new();
    for e in &m.equations {
        for x in [&e.lhs, &e.rhs] {
            x.visit(&mut |s| {
                if let Expr::Der(v) = s {
                    if !states.contains(v) {
                        states.push(*v);
                    }
                }
            });
        }
    }
    states.sort();
    let is_state = |v: VarId| states.binary_search(&v).is_ok();
    let (discrete, discrete_steps, discrete_eq) = discrete_update(m)?;
    check_reinits(m, &is_state)?;
    let (eqs, aliases) = eliminate_aliases(m, &is_state, &discrete_eq);
    let aliased: std::collections::HashSet<VarId> = aliases.iter().map(|a| a.var).collect();
    // The unknowns: derivatives of states, and non-state variables.
    let mut unknowns: Vec<Unknown> = states.iter().map(|&v| Unknown::Der(v)).collect();
    for v in m.unknowns() {
        if m.vars[v].variability == Variability::Continuous && !is_state(v) && !aliased.contains(&v)
        {
            unknowns.push(Unknown::Var(v));
        }
    }
    let col: HashMap<Unknown, usize> = unknowns.iter().enumerate().map(|(i, u)| (*u, i)).collect();
    let n = unknowns.len();
    let neq = eqs.len();
    // Incidence.
    let inc: Vec<Vec<usize>> = eqs
        .iter()
        .map(|(_, l, r)| {
            let mut cols = Vec::new();
            for x in [l, r] {
                x.visit(&mut |s| {
                    if let Some(c) = Unknown::of(s).and_then(|u| col.get(&u)) {
                        cols.push(*c);
                    }
                });
            }
            cols.sort();
            cols.dedup();
            cols
        })
        .collect();
    // Matching: equation -> unknown.
    let mut eq_of: Vec<Option<usize>> = vec![None; n];
    let mut var_of: Vec<Option<usize>> = vec![None; neq];
    // Cheap start: an equation with exactly one unknown takes it.
    for (e, cols) in inc.iter().enumerate() {
        if let [c] = cols.as_slice() {
            if eq_of[*c].is_none() {
                eq_of[*c] = Some(e);
                var_of[e] = Some(*c);
            }
        }
    }
    let mut visited = Visited::new(n);
    for e in 0..neq {
        if var_of[e].is_some() {
            continue;
        }
        augment(e, &inc, &mut eq_of, &mut var_of, &mut visited);
    }
    let unmatched_eqs: Vec<usize> = (0..neq).filter(|&e| var_of[e].is_none()).collect();
    let unmatched_vars: Vec<usize> = (0..n).filter(|&c| eq_of[c].is_none()).collect();
    if !unmatched_eqs.is_empty() || !unmatched_vars.is_empty() {
        // a state that the over-determined part fixes, read from the
        // equations after alias elimination (`x = y; y = sin(time)` is
        // `x = sin(time)` there)
        let block = overdetermined(&unmatched_eqs, &inc, &eq_of);
        let mut fixed_state = None;
        for &e in &block {
            for x in [&eqs[e].1, &eqs[e].2] {
                x.visit(&mut |s| {
                    if let Expr::Var(v) = s {
                        if fixed_state.is_none() && is_state(*v) {
                            fixed_state = Some(*v);
                        }
                    }
                });
            }
        }
        let block: Vec<usize> = block.into_iter().map(|e| eqs[e].0).collect();
        let unmatched_eqs: Vec<usize> = unmatched_eqs.iter().map(|&e| eqs[e].0).collect();
        return Err(vec![singular(
            m,
            &unknowns,
            &unmatched_eqs,
            &unmatched_vars,
            &block,
            fixed_state,
        )]);
    }
    // Dependency graph between equations: e depends on the equation that
    // computes each other unknown it uses.
    let deps: Vec<Vec<usize>> = (0..neq)
        .map(|e| {
            inc[e]
                .iter()
                .filter(|&&c| Some(c) != var_of[e])
                .filter_map(|&c| eq_of[c])
                .collect()
        })
        .collect();
    let blocks = tarjan(&deps);
    let mut steps = Vec::new();
    let mut algebraic = Vec::new();
    for block in blocks {
        if let [e] = block.as_slice() {
            let Some(c) = var_of[*e] else { continue };
            let u = unknowns[c];
            let (orig, l, r) = &eqs[*e];
            if let Some(value) = solve_for(l, r, u) {
                steps.push(Step::Assign {
                    target: u,
                    value,
                    equation: *orig,
                });
                continue;
            }
        }
        let torn = tear_derivatives(&block, &eqs, &|e| var_of[e].map(|c| unknowns[c]));
        let rest: Vec<usize> = block
            .iter()
            .copied()
            .filter(|e| !torn.iter().any(|t| t.0 == *e))
            .collect();
        let us: Vec<Unknown> = rest
            .iter()
            .filter_map(|&e| var_of[e].map(|c| unknowns[c]))
            .collect();
        algebraic.extend(us.iter().copied());
        for (e, target, value) in torn {
            steps.push(Step::Assign {
                target,
                value,
                equation: eqs[e].0,
            });
        }
        steps.push(Step::Residual {
            unknowns: us,
            equations: rest.iter().map(|&e| eqs[e].0).collect(),
            residuals: rest
                .iter()
                .map(|&e| (eqs[e].1.clone(), eqs[e].2.clone()))
                .collect(),
        });
    }
    // The aliases, from their roots (computed by now).
    for a in &aliases {
        let value = if a.negated {
            Expr::Unary(UnOp::Neg, Box::new(Expr::Var(a.root)))
        } else {
            Expr::Var(a.root)
        };
        steps.push(Step::Assign {
            target: Unknown::Var(a.var),
            value,
            equation: a.equation,
        });
    }
    Ok(Sorted {
        states,
        algebraic,
        steps,
        aliases: aliases.len(),
        discrete,
        discrete_steps,
    })
}

/// Tearing of the derivatives out of an algebraic loop: a derivative
/// `der(x)` of the block whose matched equation is linear in it with a
/// coefficient free of the block's unknowns (`C·der(u) = i(y)`) is computed
/// from the loop's other unknowns by an assignment before the residuals,
/// instead of being an unknown of the loop itself. A derivative as an
/// algebraic unknown would take part in the integrator's error test,
/// where it behaves as a variable of higher index (the derivative of a
/// fast transient): the transistor amplifier of the Bari test set fails
/// the error test at `h ≈ 1e-11` so. The torn assignments are ordered so
/// that each reads only the loop's unknowns and the ones before it; a
/// derivative in a cycle of them stays in the loop. Returns (block
/// equation, derivative, value) in evaluation order.
fn tear_derivatives(
    block: &[usize],
    eqs: &[(usize, Expr, Expr)],
    matched: &dyn Fn(usize) -> Option<Unknown>,
) -> Vec<(usize, Unknown, Expr)> {
    let block_unknowns: std::collections::HashSet<Unknown> =
        block.iter().filter_map(|&e| matched(e)).collect();
    let reads_block = |x: &Expr| {
        count_where(x, &|s| {
            Unknown::of(s).is_some_and(|u| block_unknowns.contains(&u))
        }) > 0
    };
    let mut candidates: Vec<(usize, Unknown, Expr)> = Vec::new();
    for &e in block {
        let Some(u @ Unknown::Der(_)) = matched(e) else {
            continue;
        };
        let (_, l, r) = &eqs[e];
        let (Some((al, _)), Some((ar, _))) = (affine(l, u), affine(r, u)) else {
            continue;
        };
        match sub(al, ar) {
            Some(a) if !reads_block(&a) && constant_value(&a) != Some(0.0) => {}
            _ => continue,
        }
        if let Some(value) = solve_for(l, r, u) {
            candidates.push((e, u, value));
        }
    }
    // order (Kahn): a candidate after the candidates its value reads; one
    // in a cycle of them is left out (it stays an unknown of the loop)
    let index: HashMap<Unknown, usize> = candidates
        .iter()
        .enumerate()
        .map(|(k, c)| (c.1, k))
        .collect();
    let mut readers: Vec<Vec<usize>> = vec![Vec::new(); candidates.len()];
    let mut pending = vec![0usize; candidates.len()];
    for (k, (_, _, value)) in candidates.iter().enumerate() {
        let mut reads: Vec<usize> = Vec::new();
        value.visit(&mut |s| {
            if let Some(&j) = Unknown::of(s).and_then(|w| index.get(&w)) {
                if j != k && !reads.contains(&j) {
                    reads.push(j);
                }
            }
        });
        pending[k] = reads.len();
        for j in reads {
            readers[j].push(k);
        }
    }
    let mut ready: Vec<usize> = (0..candidates.len()).filter(|&k| pending[k] == 0).collect();
    ready.reverse();
    let mut order = Vec::new();
    while let Some(k) = ready.pop() {
        order.push(k);
        for &r in &readers[k] {
            pending[r] -= 1;
            if pending[r] == 0 {
                ready.push(r);
            }
        }
    }
    let mut slots: Vec<Option<(usize, Unknown, Expr)>> = candidates.into_iter().map(Some).collect();
    order.into_iter().filter_map(|k| slots[k].take()).collect()
}

/// The discrete variables, their update in order, and which flat
/// equations it takes. Each discrete variable is given by an equation
/// with the variable alone on one side (`v = …` or `… = v`; a when-equation
/// gives `v = if … else pre(v)`); a matching picks one per variable, the
/// other equations stay continuous and read the discrete variables as
/// known. The assignments are ordered so that each reads the discrete
/// variables it needs after they are assigned (reads through `pre` are of
/// the values before the event and impose no order); a cycle is an error.
#[allow(clippy::type_complexity)]
fn discrete_update(
    m: &FlatModel,
) -> Result<(Vec<VarId>, Vec<DiscreteStep>, Vec<bool>), Vec<Diagnostic>> {
    let discrete: Vec<VarId> = m
        .unknowns()
        .filter(|&v| m.vars[v].variability == Variability::Discrete)
        .collect();
    let mut discrete_eq = vec![false; m.equations.len()];
    if discrete.is_empty() {
        return Ok((discrete, Vec::new(), discrete_eq));
    }
    let col: HashMap<VarId, usize> = discrete.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    // candidates: the discrete variables alone on a side of each equation
    let side = |e: &Expr| match e {
        Expr::Var(v) => col.get(v).copied(),
        _ => None,
    };
    let inc: Vec<Vec<usize>> = m
        .equations
        .iter()
        .map(|e| {
            let mut c: Vec<usize> = [side(&e.lhs), side(&e.rhs)].into_iter().flatten().collect();
            c.dedup();
            c
        })
        .collect();
    let n = discrete.len();
    let mut eq_of: Vec<Option<usize>> = vec![None; n];
    let mut var_of: Vec<Option<usize>> = vec![None; m.equations.len()];
    // when-equations first: they give their variable
    for (e, eq) in m.equations.iter().enumerate() {
        if eq.origin.kind == crate::flat::OriginKind::When {
            if let Some(c) = side(&eq.lhs) {
                if eq_of[c].is_none() {
                    eq_of[c] = Some(e);
                    var_of[e] = Some(c);
                }
            }
        }
    }
    // An equation `y = n` with y continuous gives y, not n, wherever n has
    // another equation: such candidates come last.
    let continuous_side = |e: &Expr| matches!(e, Expr::Var(v) if m.vars[*v].variability == Variability::Continuous && m.is_unknown(*v));
    let preferred: Vec<Vec<usize>> = m
        .equations
        .iter()
        .zip(&inc)
        .map(|(e, c)| {
            if continuous_side(&e.lhs) || continuous_side(&e.rhs) {
                Vec::new()
            } else {
                c.clone()
            }
        })
        .collect();
    let mut visited = Visited::new(n);
    for candidates in [&preferred, &inc] {
        for e in 0..m.equations.len() {
            if var_of[e].is_none() && !candidates[e].is_empty() {
                augment(e, candidates, &mut eq_of, &mut var_of, &mut visited);
            }
        }
    }
    let mut diags = Vec::new();
    for (c, &v) in discrete.iter().enumerate() {
        if eq_of[c].is_none() {
            diags.push(
                Diagnostic::error(
                    format!(
                        "no equation gives the discrete variable `{}`",
                        m.vars[v].name
                    ),
                    m.vars[v].span,
                    "declared here",
                )
                .with_help(
                    "a discrete (Integer, Boolean or `discrete`) variable needs an equation                      `v = expression`, or an assignment in a when-equation",
                ),
            );
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let mut value_of: Vec<Expr> = Vec::with_capacity(n);
    for (c, &v) in discrete.iter().enumerate() {
        let e = eq_of[c].unwrap_or_default();
        discrete_eq[e] = true;
        let eq = &m.equations[e];
        let value = if eq.lhs == Expr::Var(v) {
            eq.rhs.clone()
        } else {
            eq.lhs.clone()
        };
        // (a when-equation samples its values: they may be continuous)
        if eq.origin.kind != crate::flat::OriginKind::When {
            if let Some(culprit) = continuous_part(m, &value, false) {
                diags.push(
                    Diagnostic::error(
                        format!(
                            "the discrete variable `{}` is given a continuous-time expression: `{}`",
                            m.vars[v].name,
                            m.expr_text(&culprit)
                        ),
                        eq.origin.span,
                        "this equation",
                    )
                    .with_help(
                        "a discrete variable changes only at events: assign it in a when-equation \
                         (`when sample(0, T) then u = x; end when;`), or compare with a relation \
                         that generates events (not inside `noEvent`)",
                    ),
                );
            }
        }
        value_of.push(value);
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    // order: a variable after the discrete variables it reads (not
    // through pre)
    let deps: Vec<Vec<usize>> = value_of
        .iter()
        .map(|e| {
            let mut d = Vec::new();
            reads_now(e, &mut |v| {
                if let Some(&c) = col.get(&v) {
                    d.push(c);
                }
            });
            d.sort();
            d.dedup();
            d
        })
        .collect();
    let mut steps = Vec::with_capacity(n);
    for block in tarjan(&deps) {
        let cyclic = block.len() > 1 || deps[block[0]].contains(&block[0]);
        if cyclic {
            let names: Vec<String> = block
                .iter()
                .map(|&c| format!("`{}`", m.vars[discrete[c]].name))
                .collect();
            let first = discrete[block[0]];
            return Err(vec![Diagnostic::error(
                format!(
                    "the discrete variables {} depend on each other at the same instant",
                    names.join(", ")
                ),
                m.equations[eq_of[block[0]].unwrap_or_default()].origin.span,
                "in this equation",
            )
            .with_label(m.vars[first].span, "declared here")
            .with_help("break the loop with `pre(…)` on one of them")]);
        }
        let c = block[0];
        steps.push(DiscreteStep {
            var: discrete[c],
            value: value_of[c].clone(),
            equation: eq_of[c].unwrap_or_default(),
        });
    }
    Ok((discrete, steps, discrete_eq))
}

/// The part of `e` that varies between events (a continuous variable,
/// `time`, a derivative, or a relation inside `noEvent`), if any: a
/// relation outside `noEvent` changes only at its events, so whatever it
/// compares is fine (MLS §3.8.3).
fn continuous_part(m: &FlatModel, e: &Expr, no_event: bool) -> Option<Expr> {
    use crate::flat::Builtin;
    match e {
        Expr::Num(_) | Expr::Bool(_) | Expr::Str(_) => None,
        Expr::Var(v) => (m.vars[*v].variability == Variability::Continuous && m.is_unknown(*v))
            .then(|| e.clone()),
        Expr::Time | Expr::Der(_) => Some(e.clone()),
        Expr::Binary(op, _, _)
            if op.is_relation() && !no_event && !matches!(op, BinOp::Eq | BinOp::Ne) =>
        {
            None
        }
        Expr::Binary(_, a, b) => {
            continuous_part(m, a, no_event).or_else(|| continuous_part(m, b, no_event))
        }
        Expr::Unary(_, a) => continuous_part(m, a, no_event),
        Expr::If(bs, o) => bs
            .iter()
            .find_map(|(c, v)| {
                continuous_part(m, c, no_event).or_else(|| continuous_part(m, v, no_event))
            })
            .or_else(|| continuous_part(m, o, no_event)),
        x if x.is_event_operator() => None,
        Expr::Builtin(Builtin::NoEvent, args) => {
            args.iter().find_map(|a| continuous_part(m, a, true))
        }
        Expr::Builtin(_, args) => args.iter().find_map(|a| continuous_part(m, a, no_event)),
    }
}

/// The variables `e` reads at the instant, not through `pre`.
fn reads_now(e: &Expr, f: &mut dyn FnMut(VarId)) {
    match e {
        Expr::Var(v) => f(*v),
        Expr::Builtin(crate::flat::Builtin::Pre, _) => {}
        Expr::Unary(_, a) => reads_now(a, f),
        Expr::Binary(_, a, b) => {
            reads_now(a, f);
            reads_now(b, f);
        }
        Expr::If(bs, o) => {
            for (c, v) in bs {
                reads_now(c, f);
                reads_now(v, f);
            }
            reads_now(o, f);
        }
        Expr::Builtin(_, args) => {
            for a in args {
                reads_now(a, f);
            }
        }
        _ => {}
    }
}

/// `reinit` acts on states only (MLS §8.3.6).
fn check_reinits(m: &FlatModel, is_state: &dyn Fn(VarId) -> bool) -> Result<(), Vec<Diagnostic>> {
    let diags: Vec<Diagnostic> = m
        .reinits
        .iter()
        .filter(|r| !is_state(r.state))
        .map(|r| {
            Diagnostic::error(
                format!(
                    "`reinit({}, …)`: `{}` is not a state (it appears under no `der`)",
                    m.vars[r.state].name, m.vars[r.state].name
                ),
                r.origin.span,
                "here",
            )
        })
        .collect();
    if diags.is_empty() {
        Ok(())
    } else {
        Err(diags)
    }
}

/// The columns visited by one search for an augmenting path: a stamp per
/// column, so that a new search starts in O(1) rather than by clearing n
/// flags (which made a matching of n equations O(n²)).
pub(crate) struct Visited {
    stamp: Vec<u32>,
    now: u32,
    /// the columns of the current search, in the order visited
    list: Vec<usize>,
}

impl Visited {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            stamp: vec![0; n],
            now: 0,
            list: Vec::new(),
        }
    }

    /// Room for `n` columns (new ones unvisited).
    pub(crate) fn grow(&mut self, n: usize) {
        if n > self.stamp.len() {
            self.stamp.resize(n, 0);
        }
    }

    fn next_search(&mut self) {
        self.list.clear();
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.now = 1;
        }
    }

    fn seen(&self, c: usize) -> bool {
        self.stamp[c] == self.now
    }

    fn visit(&mut self, c: usize) {
        self.stamp[c] = self.now;
        self.list.push(c);
    }

    /// The columns the last search visited.
    pub(crate) fn visited(&self) -> &[usize] {
        &self.list
    }
}

/// An augmenting path from row `e` of incidence `inc` (Kuhn, with the
/// look-ahead for a free column at each row): on success `e` is matched and
/// every column matched before stays matched. Iterative: the path may be as
/// long as the model (a chain `x[i] = x[i - 1] + 1`), the stack is the
/// heap's.
pub(crate) fn augment(
    e: usize,
    inc: &[Vec<usize>],
    eq_of: &mut [Option<usize>],
    var_of: &mut [Option<usize>],
    visited: &mut Visited,
) -> bool {
    visited.next_search();
    // frames (row, next position in its columns); `via[k]` is the column
    // taken from frame k to frame k + 1
    let mut stack: Vec<(usize, usize)> = vec![(e, 0)];
    let mut via: Vec<usize> = Vec::new();
    loop {
        let Some(&(r, pos)) = stack.last() else {
            return false;
        };
        let free = if pos == 0 {
            inc[r]
                .iter()
                .copied()
                .find(|&c| eq_of[c].is_none() && !visited.seen(c))
        } else {
            None
        };
        let free = match free {
            Some(c) => Some(c),
            None => {
                let cols = &inc[r];
                let mut p = pos;
                while p < cols.len() && visited.seen(cols[p]) {
                    p += 1;
                }
                if p == cols.len() {
                    stack.pop();
                    via.pop();
                    continue;
                }
                let c = cols[p];
                visited.visit(c);
                if let Some(top) = stack.last_mut() {
                    top.1 = p + 1;
                }
                match eq_of[c] {
                    None => Some(c),
                    Some(other) => {
                        via.push(c);
                        stack.push((other, 0));
                        None
                    }
                }
            }
        };
        if let Some(c) = free {
            // the path: each frame's row takes the column it went through,
            // the last row the free column
            for (k, &(row, _)) in stack.iter().enumerate() {
                let col = if k + 1 == stack.len() { c } else { via[k] };
                eq_of[col] = Some(row);
                var_of[row] = Some(col);
            }
            return true;
        }
    }
}

/// Strongly connected components in dependency order (a component comes
/// after the components it depends on). Iterative, so deep chains are safe.
fn tarjan(deps: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = deps.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut next = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut i)) = call.last_mut() {
            if *i < deps[v].len() {
                let w = deps[v][*i];
                *i += 1;
                if index[w] == usize::MAX {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(p, _)) = call.last() {
                    low[p] = low[p].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut comp = Vec::new();
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    comp.sort();
                    out.push(comp);
                }
            }
        }
    }
    out
}

/// The over-determined part of a failed matching: the equations reached
/// from the unmatched ones by alternating paths (an unknown of an equation
/// in the part leads to the equation matched to it). Those equations
/// together have fewer unknowns than equations; the others are not
/// involved. In the order found, the unmatched equations first.
fn overdetermined(unmatched: &[usize], inc: &[Vec<usize>], eq_of: &[Option<usize>]) -> Vec<usize> {
    let mut seen = vec![false; inc.len()];
    let mut order: Vec<usize> = Vec::new();
    for &e in unmatched {
        if !seen[e] {
            seen[e] = true;
            order.push(e);
        }
    }
    let mut next = 0;
    while next < order.len() {
        let e = order[next];
        next += 1;
        for &c in &inc[e] {
            if let Some(e2) = eq_of[c] {
                if !seen[e2] {
                    seen[e2] = true;
                    order.push(e2);
                }
            }
        }
    }
    order
}

/// The diagnostic of a failed matching. `block` is the over-determined
/// part ([`overdetermined`], as indices of `m.equations`) and
/// `fixed_state` a state that one of its equations involves: then
/// differentiating that equation would bring in the state's derivative,
/// so the system is of higher index rather than singular (the constraint
/// may be reached through aliases and algebraic unknowns,
/// `x = y; y = sin(time)`); with no state involved no differentiation
/// helps, and the system is singular.
fn singular(
    m: &FlatModel,
    unknowns: &[Unknown],
    eqs: &[usize],
    vars: &[usize],
    block: &[usize],
    fixed_state: Option<VarId>,
) -> Diagnostic {
    let name = |u: &Unknown| match u {
        Unknown::Var(v) => m.vars[*v].name.clone(),
        Unknown::Der(v) => format!("der({})", m.vars[*v].name),
    };
    let vnames: Vec<String> = vars
        .iter()
        .map(|&c| format!("`{}`", name(&unknowns[c])))
        .collect();
    let (span, first) = match eqs.first() {
        Some(&e) => (m.equations[e].origin.span, Some(e)),
        None => (m.vars.first().map(|v| v.span).unwrap_or_default(), None),
    };
    // the first five of a list of equations, as written
    let eq_texts = |list: &[usize]| -> Vec<String> {
        list.iter()
            .take(5)
            .map(|&e| {
                let q = &m.equations[e];
                format!("`{} = {}`", m.expr_text(&q.lhs), m.expr_text(&q.rhs))
            })
            .collect()
    };
    let mut text = eq_texts(eqs);
    if eqs.len() > 5 {
        text.push(format!("and {} more", eqs.len() - 5));
    }
    let only_states = first.is_some_and(|e| {
        let q = &m.equations[e];
        let mut vs = Vec::new();
        q.lhs.vars(&mut vs);
        q.rhs.vars(&mut vs);
        !vs.is_empty() && vs.iter().all(|v| !m.is_unknown(*v) || matches_state(m, *v))
    });
    // the state fixed through aliases or algebraic unknowns, when the
    // first unmatched equation does not constrain states on its face
    let via = fixed_state.filter(|_| !only_states);
    let message = if only_states {
        format!(
            "the model `{}` is singular: an equation constrains states only, and index reduction, which differentiates such constraints, finds no regular system",
            m.name
        )
    } else if let Some(v) = via {
        format!(
            "the model `{}` is singular: the state `{}` is fixed by an equation, through aliases or algebraic unknowns, and index reduction finds no regular system",
            m.name, m.vars[v].name
        )
    } else {
        format!(
            "the model `{}` is structurally singular: {} equation(s) determine no unknown, {} unknown(s) are determined by no equation",
            m.name,
            eqs.len(),
            vars.len()
        )
    };
    let mut d = Diagnostic::error(
        message,
        span,
        "this equation has no unknown left to determine",
    );
    let mut help = Vec::new();
    if !text.is_empty() {
        help.push(format!("equations: {}", text.join(", ")));
    }
    if !vnames.is_empty() {
        help.push(format!("unknowns: {}", vnames.join(", ")));
    }
    if only_states {
        help.push(
            "an equation between states only is a constraint of higher index; differentiating it (Pantelides) \
             still leaves equations without unknowns here, so the equations over-determine some unknowns whatever \
             is differentiated: remove an equation or a state (drop a `der`), or relax the constraint"
                .to_string(),
        );
    }
    // a state that only a `der(expression)` made one: the expression holds
    // a variable another equation determines
    let mut involved: Vec<VarId> = Vec::new();
    for &e in eqs.iter().chain(block) {
        let q = &m.equations[e];
        q.lhs.vars(&mut involved);
        q.rhs.vars(&mut involved);
    }
    let chain = m
        .chain_rule
        .iter()
        .find(|(v, _)| involved.contains(v))
        .copied();
    if let Some((v, _)) = chain {
        help.push(format!(
            "`{}` is a state only because a `der` of an expression holding it was expanded by the chain rule; \
             another equation determines `{}`, so the system is of higher index, and index reduction finds no \
             regular system: write that `der` in terms of the states",
            m.vars[v].name, m.vars[v].name
        ));
    }
    if let Some(v) = via {
        let block_text = eq_texts(block);
        help.push(format!(
            "what fixes `{}`: {}; a constraint of higher index, which index reduction cannot make regular here \
             (the equations over-determine some unknowns whatever is differentiated): remove an equation or a \
             state (drop a `der`), or relax the constraint",
            m.vars[v].name,
            block_text.join(", ")
        ));
    }
    d = d.with_help(help.join("\n"));
    if let Some((v, at)) = chain {
        d = d.with_label(at, format!("this `der` makes `{}` a state", m.vars[v].name));
    }
    d
}

fn matches_state(m: &FlatModel, v: VarId) -> bool {
    m.equations.iter().any(|e| {
        let mut found = false;
        for x in [&e.lhs, &e.rhs] {
            x.visit(&mut |s| {
                if *s == Expr::Der(v) {
                    found = true;
                }
            });
        }
        found
    })
}

fn is(u: Unknown, e: &Expr) -> bool {
    matches!((u, e), (Unknown::Var(a), Expr::Var(b)) | (Unknown::Der(a), Expr::Der(b)) if a == *b)
}

fn count(u: Unknown, e: &Expr) -> usize {
    count_where(e, &|s| is(u, s))
}

/// How many sub-expressions of `e` `target` picks.
fn count_where(e: &Expr, target: &dyn Fn(&Expr) -> bool) -> usize {
    let mut n = 0;
    e.visit(&mut |s| {
        if target(s) {
            n += 1;
        }
    });
    n
}

/// Solve `lhs = rhs` for `u` where it appears linearly: by inverting the
/// operations on its path where `u` occurs once (`+ - * /` and negation),
/// or else, where it occurs several times, by collecting the equation as
/// `A·u + B = 0` (`A` and `B` free of `u`, found symbolically) and taking
/// `u = -B / A`.
pub fn solve_for(lhs: &Expr, rhs: &Expr, u: Unknown) -> Option<Expr> {
    let direct = match (count(u, lhs), count(u, rhs)) {
        (1, 0) => isolate(lhs, rhs.clone(), u),
        (0, 1) => isolate(rhs, lhs.clone(), u),
        _ => None,
    };
    direct.or_else(|| collect_linear(lhs, rhs, u))
}

/// `u = -B / A` from `lhs - rhs = A·u + B`, when that form exists and `A`
/// is not identically zero.
fn collect_linear(lhs: &Expr, rhs: &Expr, u: Unknown) -> Option<Expr> {
    let (al, bl) = affine(lhs, u)?;
    let (ar, br) = affine(rhs, u)?;
    let a = sub(al, ar)?;
    if constant_value(&a) == Some(0.0) {
        // (`x - x = b`: x cancels)
        return None;
    }
    let minus_b = sub(br, bl);
    Some(match minus_b {
        Some(mb) => Expr::bin(BinOp::Div, mb, a),
        None => Expr::Num(0.0),
    })
}

/// `e = A·u + B` with `A` and `B` free of `u` (`None` standing for zero),
/// if `e` is affine in `u` through `+ - * /` and negation.
pub(crate) type Affine = (Option<Expr>, Option<Expr>);

fn affine(e: &Expr, u: Unknown) -> Option<Affine> {
    affine_in(e, &|s| is(u, s))
}

/// [`affine`] in whatever sub-expression `target` picks (an unknown, or
/// `time` for the time events).
pub(crate) fn affine_in(e: &Expr, target: &dyn Fn(&Expr) -> bool) -> Option<Affine> {
    if target(e) {
        return Some((Some(Expr::Num(1.0)), None));
    }
    let free = |x: &Expr| count_where(x, target) == 0;
    if free(e) {
        return Some((None, Some(e.clone())));
    }
    match e {
        Expr::Unary(UnOp::Plus, a) => affine_in(a, target),
        Expr::Unary(UnOp::Neg, a) => {
            let (ca, ba) = affine_in(a, target)?;
            Some((ca.map(neg), ba.map(neg)))
        }
        Expr::Binary(op, a, b) => {
            let (fa, fb) = (free(a), free(b));
            match op {
                BinOp::Add | BinOp::Sub => {
                    let (ca, ba) = affine_in(a, target)?;
                    let (cb, bb) = affine_in(b, target)?;
                    Some(if *op == BinOp::Add {
                        (add(ca, cb), add(ba, bb))
                    } else {
                        (sub(ca, cb), sub(ba, bb))
                    })
                }
                // a constant factor on one side only: u·u is not linear
                BinOp::Mul if fa || fb => {
                    let (k, other) = if fa { (&**a, &**b) } else { (&**b, &**a) };
                    let (c, r) = affine_in(other, target)?;
                    let scale = |x: Expr| Expr::bin(BinOp::Mul, k.clone(), x);
                    Some((c.map(scale), r.map(scale)))
                }
                BinOp::Div if fb => {
                    let (c, r) = affine_in(a, target)?;
                    let div = |x: Expr| Expr::bin(BinOp::Div, x, (**b).clone());
                    Some((c.map(div), r.map(div)))
                }
                _ => None,
            }
        }
        _ => None,
    }
}

/// The value of an expression of numbers only.
pub(crate) fn constant_value(e: &Expr) -> Option<f64> {
    match e {
        Expr::Num(v) => Some(*v),
        Expr::Unary(UnOp::Neg, a) => constant_value(a).map(|v| -v),
        Expr::Unary(UnOp::Plus, a) => constant_value(a),
        Expr::Binary(op, a, b) => {
            let (a, b) = (constant_value(a)?, constant_value(b)?);
            match op {
                BinOp::Add => Some(a + b),
                BinOp::Sub => Some(a - b),
                BinOp::Mul => Some(a * b),
                BinOp::Div => Some(a / b),
                _ => None,
            }
        }
        _ => None,
    }
}

fn add(a: Option<Expr>, b: Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Expr::bin(BinOp::Add, a, b)),
        (a, None) => a,
        (None, b) => b,
    }
}

pub(crate) fn sub(a: Option<Expr>, b: Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Expr::bin(BinOp::Sub, a, b)),
        (a, None) => a,
        (None, b) => b.map(neg),
    }
}

fn isolate(e: &Expr, other: Expr, u: Unknown) -> Option<Expr> {
    if is(u, e) {
        return Some(other);
    }
    match e {
        Expr::Unary(UnOp::Neg, a) => isolate(a, neg(other), u),
        Expr::Unary(UnOp::Plus, a) => isolate(a, other, u),
        Expr::Binary(op, a, b) => {
            let in_a = count(u, a) == 1;
            let (a, b) = (&**a, &**b);
            match (op, in_a) {
                (BinOp::Add, true) => isolate(a, Expr::bin(BinOp::Sub, other, b.clone()), u),
                (BinOp::Add, false) => isolate(b, Expr::bin(BinOp::Sub, other, a.clone()), u),
                (BinOp::Sub, true) => isolate(a, Expr::bin(BinOp::Add, other, b.clone()), u),
                (BinOp::Sub, false) => isolate(b, Expr::bin(BinOp::Sub, a.clone(), other), u),
                (BinOp::Mul, true) => isolate(a, Expr::bin(BinOp::Div, other, b.clone()), u),
                (BinOp::Mul, false) => isolate(b, Expr::bin(BinOp::Div, other, a.clone()), u),
                (BinOp::Div, true) => isolate(a, Expr::bin(BinOp::Mul, other, b.clone()), u),
                (BinOp::Div, false) => isolate(b, Expr::bin(BinOp::Div, a.clone(), other), u),
                _ => None,
            }
        }
        _ => None,
    }
}

pub(crate) fn neg(e: Expr) -> Expr {
    match e {
        Expr::Num(n) => Expr::Num(-n),
        Expr::Unary(UnOp::Neg, a) => *a,
        e => Expr::Unary(UnOp::Neg, Box::new(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tarjan_orders_dependencies_first_and_finds_loops() {
        // 0 depends on 1, 1 on 2, 2 on 1 (a loop), 3 on nothing.
        let deps = vec![vec![1], vec![2], vec![1], vec![]];
        let blocks = tarjan(&deps);
        assert_eq!(blocks, vec![vec![1, 2], vec![0], vec![3]]);
    }

    #[test]
    fn isolates_through_inverse_operations() {
        let v = Unknown::Var(0);
        let x = Expr::Var(0);
        let a = Expr::Var(1);
        // a * (3 - x) = 6  =>  x = 3 - 6 / a
        let lhs = Expr::bin(
            BinOp::Mul,
            a.clone(),
            Expr::bin(BinOp::Sub, Expr::Num(3.0), x.clone()),
        );
        let got = solve_for(&lhs, &Expr::Num(6.0), v).expect("solvable");
        let want = Expr::bin(
            BinOp::Sub,
            Expr::Num(3.0),
            Expr::bin(BinOp::Div, Expr::Num(6.0), a.clone()),
        );
        assert_eq!(got, want);
        // x times x: not linear.
        let twice = Expr::bin(BinOp::Mul, x.clone(), x.clone());
        assert_eq!(solve_for(&twice, &a, v), None);
        // x under sqrt: not isolated.
        let sq = Expr::Builtin(crate::flat::Builtin::Sqrt, vec![x]);
        assert_eq!(solve_for(&sq, &a, v), None);
    }

    /// The value of `e` with variable 1 (`a`) set to `a`.
    fn eval(e: &Expr, a: f64) -> f64 {
        match e {
            Expr::Num(v) => *v,
            Expr::Var(1) => a,
            Expr::Unary(UnOp::Neg, x) => -eval(x, a),
            Expr::Unary(UnOp::Plus, x) => eval(x, a),
            Expr::Binary(op, x, y) => {
                let (x, y) = (eval(x, a), eval(y, a));
                match op {
                    BinOp::Add => x + y,
                    BinOp::Sub => x - y,
                    BinOp::Mul => x * y,
                    BinOp::Div => x / y,
                    _ => f64::NAN,
                }
            }
            _ => f64::NAN,
        }
    }

    #[test]
    fn collects_an_unknown_that_appears_linearly_several_times() {
        let v = Unknown::Var(0);
        let x = || Expr::Var(0);
        let a = || Expr::Var(1);
        let num = Expr::Num;
        let mul = |p, q| Expr::bin(BinOp::Mul, p, q);
        let (add, sub, div) = (
            |p, q| Expr::bin(BinOp::Add, p, q),
            |p, q| Expr::bin(BinOp::Sub, p, q),
            |p, q| Expr::bin(BinOp::Div, p, q),
        );
        // 2x + a·x = 6: x = 6 / (2 + a), so 2 at a = 1
        let lhs = add(mul(num(2.0), x()), mul(a(), x()));
        let got = solve_for(&lhs, &num(6.0), v).expect("linear");
        assert_eq!(eval(&got, 1.0), 2.0);
        assert_eq!(eval(&got, 4.0), 1.0);
        // x/4 - (3 - x) = a: 1.25 x = a + 3, so 4 at a = 2
        let lhs = sub(div(x(), num(4.0)), sub(num(3.0), x()));
        let got = solve_for(&lhs, &a(), v).expect("linear");
        assert!((eval(&got, 2.0) - 4.0).abs() < 1e-15);
        // -(x + 1)·a = x: x = -a / (a + 1), so -0.5 at a = 1
        let lhs = Expr::Unary(UnOp::Neg, Box::new(mul(add(x(), num(1.0)), a())));
        let got = solve_for(&lhs, &x(), v).expect("linear");
        assert!((eval(&got, 1.0) + 0.5).abs() < 1e-15);
        assert!((eval(&got, 3.0) + 0.75).abs() < 1e-15);
        // not linear, or cancelling: left to the solver
        assert_eq!(solve_for(&mul(x(), add(x(), a())), &a(), v), None);
        assert_eq!(solve_for(&sub(x(), x()), &a(), v), None);
        assert_eq!(solve_for(&div(a(), add(x(), x())), &a(), v), None);
        let sq = Expr::Builtin(crate::flat::Builtin::Sqrt, vec![x()]);
        assert_eq!(solve_for(&add(sq, x()), &a(), v), None);
    }
}
