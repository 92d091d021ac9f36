//! Values known while flattening: the conditions of conditional
//! components, the conditions of if-equations on parameters, loop ranges
//! and, with the arrays, sizes. A parameter evaluated here is
//! *structural*: the flat model is built for its value, which the
//! command line can change only by flattening again.

use crate::ast;
use crate::diagnostic::Diagnostic;
use crate::flat::{Expr, VarId, Variability};
use crate::source::Span;

use super::expr::Ctx;
use super::scope::Scope;
use super::Flattener;

impl<'a> Flattener<'a> {
    /// The condition of a conditional component, written in `scope`.
    pub fn eval_condition(&mut self, e: &'a ast::Expr, scope: Scope) -> Result<bool, Diagnostic> {
        let ctx = Ctx::instance(scope);
        let v = self.value(e, &ctx)?;
        let Some(x) = v.scalar() else {
            return Err(Diagnostic::error(
                format!(
                    "the condition of a conditional component must be a Boolean, not {}",
                    v.a_describe()
                ),
                e.span,
                "here",
            ));
        };
        let x = x.clone();
        Ok(self.eval_expr(&x, e.span, "the condition of a conditional component")? != 0.0)
    }

    /// Evaluate `e` now, from constants and parameters; the parameters it
    /// reads become structural.
    pub fn eval_expr(&mut self, e: &Expr, span: Span, what: &str) -> Result<f64, Diagnostic> {
        let mut failure: Option<Diagnostic> = None;
        let r = crate::ir::eval_expr(e, &mut |v| match self.var_value(v, span, what) {
            Ok(x) => Some(x),
            Err(d) => {
                failure.get_or_insert(d);
                None
            }
        });
        if let Some(d) = failure {
            return Err(d);
        }
        r.ok_or_else(|| {
            Diagnostic::error(
                format!(
                    "{what} must be known when the model is translated, but it depends on time"
                ),
                span,
                "here",
            )
        })
    }

    /// The value of constant or parameter `v`.
    pub fn var_value(&mut self, v: VarId, span: Span, what: &str) -> Result<f64, Diagnostic> {
        if let Some(x) = self.info[v].value {
            return Ok(x);
        }
        let var = &self.vars[v];
        match var.variability {
            Variability::Constant | Variability::Parameter => {}
            _ => {
                return Err(Diagnostic::error(
                    format!(
                        "{what} must be known when the model is translated, but it depends on `{}`, which changes during the simulation",
                        var.name
                    ),
                    span,
                    "here",
                )
                .with_label(var.span, "declared here"))
            }
        }
        if self.info[v].resolving {
            return Err(Diagnostic::error(
                format!("the value of `{}` depends on itself", self.vars[v].name),
                self.vars[v].span,
                "declared here",
            ));
        }
        let name = self.vars[v].name.clone();
        let value = match self.opts.overrides.iter().rev().find(|o| o.0 == name) {
            Some(o) => o.1,
            None => {
                let Some(b) = self.binding_of(v)? else {
                    return Err(Diagnostic::error(
                        format!("the parameter `{name}` has no value"),
                        self.vars[v].span,
                        "declared here",
                    )
                    .with_label(span, format!("needed here: {what}")));
                };
                self.info[v].resolving = true;
                let r = self.eval_expr(&b, span, what);
                self.info[v].resolving = false;
                r?
            }
        };
        if self.vars[v].variability == Variability::Parameter {
            self.structural.insert(v);
        }
        self.info[v].value = Some(value);
        Ok(value)
    }
}
