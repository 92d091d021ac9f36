//! Parameters in dependency order, expressions over them renumbered to
//! parameter indices, constants folded, start values.

use std::collections::HashMap;

use crate::diagnostic::Diagnostic;
use crate::flat::{Expr, FlatModel, VarId, Variability};

use super::interp::eval_expr;
use super::tape::Parameter;

/// Evaluate a constant's value (constants are folded into the tape).
pub(super) fn eval_const(m: &FlatModel, e: Option<&Expr>, depth: usize) -> Result<f64, Diagnostic> {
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

pub(super) fn start_expr(m: &FlatModel, v: VarId, pidx: &HashMap<VarId, u32>) -> Expr {
    m.vars[v]
        .start
        .as_ref()
        .map(|e| renumber(m, e, pidx))
        .unwrap_or(Expr::Num(0.0))
}

/// An expression over parameters, with `Var(v)` renumbered to parameter
/// indices and constants folded.
pub(super) fn renumber(m: &FlatModel, e: &Expr, pidx: &HashMap<VarId, u32>) -> Expr {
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
pub(super) fn order_parameters(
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
