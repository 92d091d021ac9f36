//! Algorithm sections of models (MLS §11.1): executed symbolically, as a
//! function's algorithm is ([`super::function`]), on the variables of the
//! class that has the section. Each variable the algorithm assigns starts
//! from its `pre` value if it is discrete (or assigned in a
//! when-statement, which makes it discrete), else from its start value
//! (MLS §11.1.2), and gets one equation `v = <its value at the end>`.
//! `when` in an algorithm acts as in a when-equation ([`super::when`]).

use crate::ast::{self, StatementKind};
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::source::Span;

use super::array;
use super::expr::Locals;
use super::function::Exec;
use super::scope::Scope;
use super::value::Value;
use super::Flattener;

/// An algorithm section of an instance, kept until the equations are done.
pub(crate) struct PendingAlgorithm<'a> {
    pub statements: &'a [ast::Statement],
    pub scope: Scope,
    pub span: Span,
}

impl<'a> Flattener<'a> {
    pub(super) fn model_algorithm(&mut self, alg: &PendingAlgorithm<'a>) -> Result<(), Diagnostic> {
        let Some(node) = alg.scope.node else {
            return Ok(());
        };
        let mut heads: Vec<(String, Span, bool)> = Vec::new();
        targets(alg.statements, false, &mut heads);
        let mut env = Locals::default();
        let mut assigned: Vec<(String, Value, Span, bool)> = Vec::new();
        for (name, span, in_when) in heads {
            let Some(child) = self.child(node, &name) else {
                return Err(Diagnostic::error(
                    format!("`{name}` is not a variable of this class"),
                    span,
                    "assigned here",
                )
                .with_help("an algorithm section assigns the variables of the class that has it"));
            };
            let value = self.node_value(child, span)?;
            let mut bad = None;
            let vars = &mut self.vars;
            let initial = array::map(&value, &mut |x, ty| {
                let Expr::Var(var) = x else {
                    return Ok((x, ty));
                };
                let v = &mut vars[var];
                if matches!(
                    v.variability,
                    Variability::Parameter | Variability::Constant
                ) {
                    bad = Some(v.name.clone());
                    return Ok((x, ty));
                }
                if in_when && v.variability == Variability::Continuous {
                    v.variability = Variability::Discrete;
                }
                Ok(if v.variability == Variability::Discrete {
                    (Expr::Builtin(Builtin::Pre, vec![Expr::Var(var)]), ty)
                } else {
                    (v.start.clone().unwrap_or(Expr::Num(0.0)), ty)
                })
            })
            .map_err(|m| Diagnostic::error(m, span, "assigned here"))?;
            if let Some(p) = bad {
                return Err(Diagnostic::error(
                    format!("`{p}` is a parameter or constant: an algorithm cannot assign it"),
                    span,
                    "assigned here",
                ));
            }
            env.set(&name, initial);
            assigned.push((name, value, span, in_when));
        }
        let path = self.nodes[node].path.clone();
        let mut ex = Exec::of_model(env, node, format!("the algorithm of `{path}`"));
        for st in alg.statements {
            self.statement(st, alg.scope.frame, &Expr::Bool(true), &mut ex)?;
        }
        let mut out = Vec::new();
        for (name, value, span, in_when) in assigned {
            // (a variable a when-statement assigns samples its values)
            let origin = Origin {
                kind: if in_when {
                    OriginKind::When
                } else {
                    OriginKind::Equation
                },
                component: path.clone(),
                span: alg.span,
            };
            let end = ex.env.get(&name).cloned().unwrap_or(Value::Unassigned);
            self.equate(value, end, &origin, span, &mut out)?;
        }
        self.equations.extend(out);
        Ok(())
    }
}

/// The names the statements assign (the first part of each target), and
/// whether inside a when-statement.
fn targets(statements: &[ast::Statement], in_when: bool, out: &mut Vec<(String, Span, bool)>) {
    let add = |r: &ast::ComponentRef, out: &mut Vec<(String, Span, bool)>| {
        let name = r.parts[0].name.name.clone();
        match out.iter_mut().find(|t| t.0 == name) {
            Some(t) => t.2 |= in_when,
            None => out.push((name, r.span, in_when)),
        }
    };
    for st in statements {
        match &st.kind {
            StatementKind::Assign { target, .. } => add(target, out),
            StatementKind::AssignTuple { targets: ts, .. } => {
                for t in ts.iter().flatten() {
                    add(t, out);
                }
            }
            StatementKind::If { branches, else_ } => {
                for (_, b) in branches {
                    targets(b, in_when, out);
                }
                if let Some(b) = else_ {
                    targets(b, in_when, out);
                }
            }
            StatementKind::For { body, .. } | StatementKind::While { body, .. } => {
                targets(body, in_when, out)
            }
            StatementKind::When { branches } => {
                for (_, b) in branches {
                    targets(b, true, out);
                }
            }
            _ => {}
        }
    }
}
