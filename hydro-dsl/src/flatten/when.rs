//! When-equations (MLS §8.3.5): each becomes ordinary equations of the
//! discrete update, evaluated at events only.
//!
//! - Each scalar condition `c` (an element of `when {a, b}`) gets a hidden
//!   Boolean variable `$whenK = c`; the branch fires where one of them
//!   rises: `$whenK and not pre($whenK)`. During initialization a branch
//!   fires only through `initial()`: where `c` holds and would not hold
//!   with `initial()` false, as OpenModelica does.
//! - An `elsewhen` branch acts where it fires and no earlier branch does.
//! - A variable `v` assigned in the when-equation gets one equation
//!   `v = if <branch 1 acts> then e1 elseif … else pre(v)`: it holds its
//!   value between events, and is discrete.
//! - `reinit(x, e)` and `terminate(message)` are kept with the condition
//!   of their branch ([`crate::flat::Reinit`], [`crate::flat::Terminate`]).

use crate::ast::{self, EquationKind};
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::source::Span;

use super::array;
use super::expr::Ctx;
use super::value::{self as v, Ty, Value};
use super::Flattener;

impl<'a> Flattener<'a> {
    pub(super) fn when_equation(
        &mut self,
        branches: &'a [(ast::Expr, Vec<ast::Equation>)],
        span: Span,
        ctx: &Ctx<'_>,
        origin: &Origin,
        out: &mut Vec<Equation>,
    ) -> Result<(), Diagnostic> {
        // (variable, per branch its value)
        let mut assigned: Vec<(VarId, Vec<Option<Expr>>)> = Vec::new();
        let mut acts: Vec<Expr> = Vec::new();
        let mut earlier = Expr::Bool(false);
        let when_origin = Origin {
            kind: OriginKind::When,
            ..origin.clone()
        };
        for (j, (cond, body)) in branches.iter().enumerate() {
            let fires = self.when_condition(cond, ctx, &when_origin)?;
            let act = v::and(fires.clone(), v::not(earlier.clone()));
            earlier = v::or(earlier, fires);
            for eq in body {
                self.when_body_equation(eq, ctx, &act, j, branches.len(), &mut assigned)?;
            }
            acts.push(act);
        }
        for (var, values) in assigned {
            let mut value = Expr::Builtin(Builtin::Pre, vec![Expr::Var(var)]);
            for (act, e) in acts.iter().zip(&values).rev() {
                if let Some(e) = e {
                    value = Expr::If(vec![(act.clone(), e.clone())], Box::new(value));
                }
            }
            if self.vars[var].variability == Variability::Continuous {
                self.vars[var].variability = Variability::Discrete;
            }
            out.push(Equation {
                lhs: Expr::Var(var),
                rhs: value,
                origin: Origin {
                    span,
                    ..when_origin.clone()
                },
            });
        }
        Ok(())
    }

    /// Where the condition of a branch fires: one hidden variable per
    /// scalar condition, and the rise of any.
    pub(super) fn when_condition(
        &mut self,
        cond: &'a ast::Expr,
        ctx: &Ctx<'_>,
        origin: &Origin,
    ) -> Result<Expr, Diagnostic> {
        let value = self.value(cond, ctx)?;
        let conds = array::scalars(&value).map_err(|m| Diagnostic::error(m, cond.span, "here"))?;
        if conds.is_empty() {
            return Err(Diagnostic::error(
                "a when-condition needs at least one Boolean",
                cond.span,
                "empty",
            ));
        }
        let mut fires = Expr::Bool(false);
        for (c, ty) in conds {
            if ty != Ty::Boolean {
                return Err(Diagnostic::error(
                    format!("a when-condition must be Boolean, this is {}", ty.name()),
                    cond.span,
                    "not Boolean",
                ));
            }
            self.whens += 1;
            let name = format!("$when{}", self.whens);
            let w = self.discrete_auxiliary(&name, c.clone(), cond.span, origin);
            let pre_w = Expr::Builtin(Builtin::Pre, vec![w.clone()]);
            let rises = v::and(w, v::not(pre_w.clone()));
            // at initialization: through initial() only
            let initial = Expr::Builtin(Builtin::Initial, vec![]);
            let mut has_initial = false;
            c.visit(&mut |e| has_initial |= matches!(e, Expr::Builtin(Builtin::Initial, _)));
            let fire = if has_initial {
                let without_initial = c.replace(&|e| {
                    matches!(e, Expr::Builtin(Builtin::Initial, _)).then_some(Expr::Bool(false))
                });
                let initially = v::and(v::and(c, v::not(without_initial)), v::not(pre_w));
                Expr::If(vec![(initial, initially)], Box::new(rises))
            } else {
                v::and(v::not(initial), rises)
            };
            fires = v::or(fires, fire);
        }
        Ok(fires)
    }

    /// A hidden discrete Boolean variable `name = e`.
    fn discrete_auxiliary(&mut self, name: &str, e: Expr, span: Span, origin: &Origin) -> Expr {
        let discrete = Some(ast::Variability::Discrete);
        let Some(var) = self.hidden_scalar(name, Ty::Boolean, discrete, span) else {
            return e;
        };
        self.info[var].binding = Some(None);
        self.equations.push(Equation {
            lhs: Expr::Var(var),
            rhs: e,
            origin: Origin {
                span,
                ..origin.clone()
            },
        });
        Expr::Var(var)
    }

    /// One equation of branch `j` (of `n`), acting where `act` holds.
    fn when_body_equation(
        &mut self,
        eq: &'a ast::Equation,
        ctx: &Ctx<'_>,
        act: &Expr,
        j: usize,
        n: usize,
        assigned: &mut Vec<(VarId, Vec<Option<Expr>>)>,
    ) -> Result<(), Diagnostic> {
        let origin = Origin {
            kind: OriginKind::When,
            component: self.component_path(ctx.scope),
            span: eq.span,
        };
        match &eq.kind {
            EquationKind::When { .. } => Err(Diagnostic::error(
                "when-equations cannot be nested",
                eq.span,
                "inside another when-equation",
            )
            .with_help("use `elsewhen`, or combine the conditions")),
            EquationKind::Connect { .. } => Err(Diagnostic::error(
                "`connect` cannot be used inside a when-equation",
                eq.span,
                "here",
            )),
            EquationKind::Call { func, args } => match func.dotted().as_str() {
                "reinit" => self.reinit(args, eq.span, ctx, act, origin),
                "terminate" => self.terminate(args, eq.span, ctx, act, origin),
                "assert" => Err(Diagnostic::error(
                    "`assert` inside a when-equation is not supported yet",
                    eq.span,
                    "here",
                )
                .with_help("write the assertion outside the when-equation")),
                other => Err(Diagnostic::error(
                    format!("`{other}(…)` cannot be used as an equation"),
                    eq.span,
                    "here",
                )),
            },
            _ => {
                let mut eqs = Vec::new();
                self.equation_inner(eq, ctx, &mut eqs)?;
                for e in eqs {
                    let Expr::Var(var) = e.lhs else {
                        return Err(Diagnostic::error(
                            "an equation inside a when-equation must assign a variable: `v = expression;`",
                            eq.span,
                            "not of the form `v = expression`",
                        ));
                    };
                    if !self.is_assignable(var) {
                        return Err(Diagnostic::error(
                            format!(
                                "`{}` is a parameter or constant: a when-equation cannot assign it",
                                self.vars[var].name
                            ),
                            eq.span,
                            "here",
                        ));
                    }
                    let k = match assigned.iter().position(|a| a.0 == var) {
                        Some(k) => k,
                        None => {
                            assigned.push((var, vec![None; n]));
                            assigned.len() - 1
                        }
                    };
                    if assigned[k].1[j].is_some() {
                        return Err(Diagnostic::error(
                            format!(
                                "`{}` is assigned twice in one branch of this when-equation",
                                self.vars[var].name
                            ),
                            eq.span,
                            "the second assignment",
                        ));
                    }
                    assigned[k].1[j] = Some(e.rhs);
                }
                Ok(())
            }
        }
    }

    fn is_assignable(&self, var: VarId) -> bool {
        matches!(
            self.vars[var].variability,
            Variability::Continuous | Variability::Discrete
        )
    }

    /// `reinit(x, e)`: `x` a Real variable (a state, which the analysis
    /// checks).
    fn reinit(
        &mut self,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
        act: &Expr,
        origin: Origin,
    ) -> Result<(), Diagnostic> {
        let [ast::Arg::Positional(x), ast::Arg::Positional(e)] = args else {
            return Err(Diagnostic::error(
                "`reinit` takes two arguments: the state and its new value",
                span,
                "here",
            ));
        };
        let xs = self.value(x, ctx)?;
        let es = self.value(e, ctx)?;
        let (Ok(xs), Ok(es)) = (array::scalars(&xs), array::scalars(&es)) else {
            return Err(Diagnostic::error(
                "`reinit` needs a Real variable and a value of the same size",
                span,
                "here",
            ));
        };
        if xs.len() != es.len() {
            return Err(Diagnostic::error(
                format!(
                    "`reinit` of {} value(s) with {} new value(s)",
                    xs.len(),
                    es.len()
                ),
                span,
                "here",
            ));
        }
        for ((xv, _), (ev, _)) in xs.into_iter().zip(es) {
            let Expr::Var(state) = xv else {
                return Err(Diagnostic::error(
                    "the first argument of `reinit` must be a variable",
                    x.span,
                    "not a variable",
                ));
            };
            self.reinits.push(Reinit {
                condition: act.clone(),
                state,
                value: ev,
                origin: origin.clone(),
            });
        }
        Ok(())
    }

    /// `terminate(message)`.
    pub(super) fn terminate(
        &mut self,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
        act: &Expr,
        origin: Origin,
    ) -> Result<(), Diagnostic> {
        let [ast::Arg::Positional(msg)] = args else {
            return Err(Diagnostic::error(
                "`terminate` takes one argument: a message",
                span,
                "here",
            ));
        };
        let message = match self.value(msg, ctx)? {
            Value::Text(parts) if parts.iter().all(|p| matches!(p, MessagePart::Text(_))) => parts
                .iter()
                .map(|p| match p {
                    MessagePart::Text(t) => t.as_str(),
                    MessagePart::Value(..) => "",
                })
                .collect(),
            _ => {
                return Err(Diagnostic::error(
                    "the message of `terminate` must be a string of text",
                    msg.span,
                    "here",
                ))
            }
        };
        self.terminates.push(Terminate {
            condition: act.clone(),
            message,
            origin,
        });
        Ok(())
    }
}
