//! Equations of the instance tree, and the bindings and attributes of its
//! variables.
//!
//! An if-equation whose conditions are parameter expressions is decided
//! now, as OpenModelica does: its parameters become structural, and the
//! branches may then differ in their equations. Otherwise it becomes
//! if-expressions, one per equation, and every branch must give as many
//! equations.

use crate::ast::{self, EquationKind};
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::source::Span;

use super::expr::Ctx;
use super::modifier::Source;
use super::scope::Scope;
use super::value::{self as v, Value};
use super::Flattener;

impl<'a> Flattener<'a> {
    pub fn equation(&mut self, eq: &'a ast::Equation, ctx: &Ctx<'_>, out: &mut Vec<Equation>) {
        if let Err(d) = self.equation_inner(eq, ctx, out) {
            self.err(d);
        }
    }

    pub(super) fn component_path(&self, scope: Scope) -> String {
        scope
            .node
            .map(|n| self.nodes[n].path.clone())
            .unwrap_or_default()
    }

    pub(super) fn equation_inner(
        &mut self,
        eq: &'a ast::Equation,
        ctx: &Ctx<'_>,
        out: &mut Vec<Equation>,
    ) -> Result<(), Diagnostic> {
        let scope = ctx.scope;
        let origin = Origin {
            kind: OriginKind::Equation,
            component: self.component_path(scope),
            span: eq.span,
        };
        match &eq.kind {
            EquationKind::Simple { lhs, rhs } => {
                if let ast::ExprKind::Tuple(targets) = &lhs.kind {
                    return self.tuple_equation(targets, rhs, ctx, &origin, out);
                }
                let l = self.value(lhs, ctx)?;
                let r = self.value(rhs, ctx)?;
                self.equate(l, r, &origin, eq.span, out)
            }
            EquationKind::Connect { a, b } => self.connect(a, b, ctx, eq.span),
            EquationKind::If { branches, else_ } => {
                self.if_equation(branches, else_.as_deref(), eq.span, ctx, &origin, out)
            }
            EquationKind::For { indices, body } => {
                // unrolled: each iteration's equations with the iterators
                // known (Modelica §8.3.2)
                self.iterate(indices, ctx, eq.span, &mut |f, c| {
                    for e in body {
                        f.equation_inner(e, c, out)?;
                    }
                    Ok(())
                })
            }
            EquationKind::When { branches } => {
                self.when_equation(branches, eq.span, ctx, &origin, out)
            }
            EquationKind::Call { func, args } => match func.dotted().as_str() {
                "assert" => {
                    let component = origin.component.clone();
                    self.assertion(args, eq.span, ctx, &Expr::Bool(true), &component)
                }
                "terminate" | "reinit" => Err(Diagnostic::error(
                    format!(
                        "`{}` can only be used inside a when-equation",
                        func.dotted()
                    ),
                    eq.span,
                    "outside a when-equation",
                )),
                other => Err(Diagnostic::error(
                    format!("`{other}(…)` cannot be used as an equation"),
                    eq.span,
                    "here",
                )),
            },
        }
    }

    /// `(a, b) = f(x)`
    fn tuple_equation(
        &mut self,
        targets: &'a [Option<ast::Expr>],
        rhs: &'a ast::Expr,
        ctx: &Ctx<'_>,
        origin: &Origin,
        out: &mut Vec<Equation>,
    ) -> Result<(), Diagnostic> {
        let ast::ExprKind::Call { func, args } = &rhs.kind else {
            return Err(Diagnostic::error(
                "`(a, b) = …` needs a function call on the right",
                rhs.span,
                "not a call",
            ));
        };
        let Some(found) = self.lookup_class(ctx.scope.frame, func) else {
            return Err(Diagnostic::error(
                format!("unknown function `{}`", func.dotted()),
                func.span,
                "not found",
            ));
        };
        let outs = self.call_function(found, args, rhs.span, ctx)?;
        if targets.len() > outs.len() {
            return Err(Diagnostic::error(
                format!(
                    "`{}` has {} output(s), {} given",
                    func.dotted(),
                    outs.len(),
                    targets.len()
                ),
                rhs.span,
                "here",
            ));
        }
        for (t, val) in targets.iter().zip(outs) {
            if let Some(t) = t {
                let l = self.value(t, ctx)?;
                self.equate(l, val, origin, t.span, out)?;
            }
        }
        Ok(())
    }

    /// `l = r` of two values: one equation per scalar.
    #[allow(clippy::only_used_in_recursion)]
    pub(super) fn equate(
        &mut self,
        l: Value,
        r: Value,
        origin: &Origin,
        span: Span,
        out: &mut Vec<Equation>,
    ) -> Result<(), Diagnostic> {
        match (l, r) {
            (Value::Scalar(a, _), Value::Scalar(b, _)) => {
                out.push(Equation {
                    lhs: a,
                    rhs: b,
                    origin: origin.clone(),
                });
                Ok(())
            }
            (Value::Record(a), Value::Record(b)) if a.class == b.class => {
                for ((_, x), (_, y)) in a.fields.iter().zip(&b.fields) {
                    self.equate(x.clone(), y.clone(), origin, span, out)?;
                }
                Ok(())
            }
            (Value::Array(a), Value::Array(b)) if a.dims == b.dims => {
                for (x, y) in a.elems.iter().zip(&b.elems) {
                    self.equate(x.clone(), y.clone(), origin, span, out)?;
                }
                Ok(())
            }
            (a, b) => Err(Diagnostic::error(
                format!(
                    "an equation between {} and {}",
                    a.a_describe(),
                    b.a_describe()
                ),
                span,
                "in this equation",
            )),
        }
    }

    /// Whether `e` reads only constants and parameters.
    pub fn is_parameter_expr(&self, e: &Expr) -> bool {
        let mut ok = true;
        e.visit(&mut |s| match s {
            Expr::Var(var)
                if !matches!(
                    self.vars[*var].variability,
                    Variability::Constant | Variability::Parameter
                ) =>
            {
                ok = false
            }
            Expr::Time | Expr::Der(_) => ok = false,
            e if e.is_event_operator() => ok = false,
            _ => {}
        });
        ok
    }

    #[allow(clippy::type_complexity)]
    fn if_equation(
        &mut self,
        branches: &'a [(ast::Expr, Vec<ast::Equation>)],
        else_: Option<&'a [ast::Equation]>,
        span: Span,
        ctx: &Ctx<'_>,
        origin: &Origin,
        out: &mut Vec<Equation>,
    ) -> Result<(), Diagnostic> {
        let mut conds = Vec::new();
        for (c, _) in branches {
            let (x, _) = self.scalar_value(c, ctx)?;
            conds.push((x, c.span));
        }
        // Conditions of parameters only: decided now.
        if conds.iter().all(|(c, _)| self.is_parameter_expr(c)) {
            for ((c, cspan), (_, body)) in conds.iter().zip(branches) {
                if self.eval_expr(c, *cspan, "the condition of an if-equation")? != 0.0 {
                    for e in body {
                        self.equation(e, ctx, out);
                    }
                    return Ok(());
                }
            }
            for e in else_.unwrap_or(&[]) {
                self.equation(e, ctx, out);
            }
            return Ok(());
        }
        // MLS §8.3.5: a when-equation inside an if-equation needs
        // parameter conditions (decided above)
        let bodies = branches.iter().map(|b| b.1.as_slice()).chain(else_);
        for body in bodies {
            if let Some(w) = body.iter().find_map(when_inside) {
                return Err(Diagnostic::error(
                    "a when-equation inside an if-equation whose condition changes during the simulation",
                    w,
                    "this when-equation",
                )
                .with_label(span, "in this if-equation")
                .with_help("put the condition into the when-condition (`when c and x > 1 then`), or make it a parameter"));
            }
        }
        let mut blocks = Vec::new();
        for (_, body) in branches {
            let mut b = Vec::new();
            for e in body {
                self.equation_inner(e, ctx, &mut b)?;
            }
            blocks.push(b);
        }
        let Some(else_) = else_ else {
            return Err(Diagnostic::error(
                "an if-equation whose conditions change during the simulation needs an `else` branch",
                span,
                "this if-equation",
            )
            .with_help(
                "every branch must give the same number of equations, \
                 so that the model has as many equations whichever branch is taken",
            ));
        };
        let mut else_block = Vec::new();
        for e in else_ {
            self.equation_inner(e, ctx, &mut else_block)?;
        }
        let n = else_block.len();
        if blocks.iter().any(|b| b.len() != n) {
            return Err(Diagnostic::error(
                "the branches of this if-equation have different numbers of equations",
                span,
                "this if-equation",
            ));
        }
        let conds: Vec<Expr> = conds.into_iter().map(|c| c.0).collect();
        for k in 0..n {
            let same_lhs = blocks.iter().all(|b| b[k].lhs == else_block[k].lhs);
            let lhs = if same_lhs {
                else_block[k].lhs.clone()
            } else {
                Expr::If(
                    conds
                        .iter()
                        .cloned()
                        .zip(blocks.iter().map(|b| b[k].lhs.clone()))
                        .collect(),
                    Box::new(else_block[k].lhs.clone()),
                )
            };
            let rhs = Expr::If(
                conds
                    .iter()
                    .cloned()
                    .zip(blocks.iter().map(|b| b[k].rhs.clone()))
                    .collect(),
                Box::new(else_block[k].rhs.clone()),
            );
            out.push(Equation {
                lhs,
                rhs,
                origin: origin.clone(),
            });
        }
        Ok(())
    }

    // ------------------------------------------------------------ variables

    /// A hidden variable holding `e`, named `name` (a name no model can
    /// write): a parameter where `e` reads parameters only, else a variable
    /// with the equation `name = e`.
    pub fn auxiliary(&mut self, name: &str, e: Expr, ty: super::value::Ty, span: Span) -> Expr {
        let parameter = self.is_parameter_expr(&e);
        let variability = parameter.then_some(ast::Variability::Parameter);
        let Some(v) = self.hidden_scalar(name, ty, variability, span) else {
            return e;
        };
        if parameter {
            self.vars[v].binding = Some(e.clone());
            self.info[v].binding = Some(Some(e));
        } else {
            // a value the compiler keeps (an iteration of an inlined loop),
            // computed wherever it is read, whatever its type
            self.vars[v].variability = Variability::Continuous;
            self.info[v].binding = Some(None);
            self.equations.push(Equation {
                lhs: Expr::Var(v),
                rhs: e,
                origin: Origin {
                    kind: OriginKind::Binding,
                    component: String::new(),
                    span,
                },
            });
        }
        Expr::Var(v)
    }

    /// A hidden, final scalar of the root class named `name` (a name no
    /// model can write), for a value the compiler keeps; `None` if none
    /// could be made.
    pub(super) fn hidden_scalar(
        &mut self,
        name: &str,
        ty: super::value::Ty,
        variability: Option<ast::Variability>,
        span: Span,
    ) -> Option<VarId> {
        let pre = super::instance::Prefixes {
            variability,
            ..super::instance::Prefixes::default()
        };
        let root = self.root;
        let node = self.new_scalar(
            root,
            name.to_string(),
            ty,
            super::modifier::Mod::default(),
            pre,
            span,
            String::new(),
        );
        let super::instance::NodeKind::Scalar(v) = self.nodes[node].kind else {
            return None;
        };
        self.vars[v].hidden = true;
        self.vars[v].final_ = true;
        Some(v)
    }

    /// The binding of variable `v` as a flat expression (resolved once).
    pub fn binding_of(&mut self, v: VarId) -> Result<Option<Expr>, Diagnostic> {
        if let Some(b) = &self.info[v].binding {
            return Ok(b.clone());
        }
        let name = self.vars[v].name.clone();
        if let Some(o) = self.opts.overrides.iter().rev().find(|o| o.0 == name) {
            let e = Expr::Num(o.1);
            self.info[v].binding = Some(Some(e.clone()));
            return Ok(Some(e));
        }
        let Some(b) = self.info[v].modification.binding.clone() else {
            self.info[v].binding = Some(None);
            return Ok(None);
        };
        if self.info[v].resolving {
            return Err(Diagnostic::error(
                format!("the binding of `{name}` depends on itself"),
                b.span,
                "in a cycle of bindings",
            ));
        }
        self.info[v].resolving = true;
        let r = self.binding_value(&b);
        self.info[v].resolving = false;
        let val = r?;
        let e = match val {
            Value::Scalar(e, _) => e,
            Value::Text(parts) => {
                let mut text = String::new();
                for p in parts {
                    match p {
                        MessagePart::Text(t) => text.push_str(&t),
                        MessagePart::Value(..) => {
                            return Err(Diagnostic::error(
                                format!("the string `{name}` must be given by literal text"),
                                b.span,
                                "here",
                            ))
                        }
                    }
                }
                Expr::Str(text)
            }
            other => {
                return Err(Diagnostic::error(
                    format!(
                        "`{name}` is a scalar, but it is given {}",
                        other.a_describe()
                    ),
                    b.span,
                    "here",
                ))
            }
        };
        self.info[v].binding = Some(Some(e.clone()));
        Ok(Some(e))
    }

    /// The value of a binding: its expression (or number), then the
    /// record fields and array elements it is projected into. The value
    /// of an expression shared by the elements of an array is computed
    /// once.
    pub fn binding_value(&mut self, b: &super::modifier::Binding<'a>) -> Result<Value, Diagnostic> {
        use super::modifier::Proj;
        let Source::Ast(e) = b.source;
        let key = (e as *const ast::Expr as usize, b.scope.node, b.scope.frame);
        let mut val = match self.binding_cache.get(&key) {
            Some(v) => v.clone(),
            None => {
                let v = self.value(e, &Ctx::instance(b.scope))?;
                if b.proj.iter().any(|p| matches!(p, Proj::Index { .. })) {
                    self.binding_cache.insert(key, v.clone());
                }
                v
            }
        };
        for p in &b.proj {
            val = match p {
                Proj::Field(f) => match val.field(f) {
                    Some(x) => x.clone(),
                    None => {
                        return Err(Diagnostic::error(
                            format!(
                                "the value given here is {}, which has no field `{f}`",
                                val.a_describe()
                            ),
                            b.span,
                            "here",
                        ))
                    }
                },
                Proj::Index {
                    index,
                    dims,
                    array,
                    own,
                } => {
                    if !val.dims().starts_with(dims) {
                        let what = if val.dims().is_empty() {
                            val.a_describe()
                        } else {
                            format!("an array of size {}", super::array::shape(val.dims()))
                        };
                        if *own {
                            return Err(Diagnostic::error(
                                format!(
                                    "`{array}` is an array of size {}, but it is given {what}",
                                    super::array::shape(dims)
                                ),
                                b.span,
                                "value given here",
                            ));
                        }
                        return Err(Diagnostic::error(
                            format!(
                                "`{array}` is an array of size {}, but this modification gives {what}",
                                super::array::shape(dims)
                            ),
                            b.span,
                            "modification of every element",
                        )
                        .with_help(format!(
                            "give an array of size {} (one value per element), or write `each` before the name to give every element this value",
                            super::array::shape(dims)
                        )));
                    }
                    let subs: Vec<super::array::Sub> =
                        index.iter().map(|&i| super::array::Sub::One(i)).collect();
                    super::array::subscript(&val, &subs)
                        .map_err(|m| Diagnostic::error(m, b.span, "here"))?
                }
            };
        }
        Ok(val)
    }

    /// The attributes of variable `v` and its binding: a parameter's
    /// binding is its value, another variable's an equation.
    pub fn attributes(&mut self, v: VarId, binding_eqs: &mut Vec<Equation>) {
        let m = self.info[v].modification.clone();
        let name = self.vars[v].name.clone();
        for (attr, am) in m.names() {
            let Some(b) = am.binding.clone() else {
                if !am.args.is_empty() {
                    self.err(Diagnostic::error(
                        format!("`{name}` is a scalar: `{attr}` cannot have a modification"),
                        am.span,
                        "here",
                    ));
                } else if am.redeclare.is_none() && super::modifier::is_attribute(attr) {
                    self.err(Diagnostic::error(
                        format!("the attribute `{attr}` of `{name}` has no value"),
                        am.span,
                        "here",
                    ));
                }
                continue;
            };
            let span = b.span;
            let val = match self.binding_value(&b) {
                Ok(x) => x,
                Err(d) => {
                    self.err(d);
                    continue;
                }
            };
            let text = |val: &Value| -> Option<String> {
                match val {
                    Value::Text(parts) => {
                        let mut s = String::new();
                        for p in parts {
                            match p {
                                MessagePart::Text(t) => s.push_str(t),
                                MessagePart::Value(..) => return None,
                            }
                        }
                        Some(s)
                    }
                    _ => None,
                }
            };
            match attr {
                "start" | "min" | "max" | "nominal" => {
                    let Some(x) = val.scalar().cloned() else {
                        self.err(Diagnostic::error(
                            format!("`{attr}` of `{name}` must be a number, not {}", val.a_describe()),
                            span,
                            "here",
                        ));
                        continue;
                    };
                    let var = &mut self.vars[v];
                    match attr {
                        "start" => var.start = Some(x),
                        "min" => var.min = Some(x),
                        "max" => var.max = Some(x),
                        _ => var.nominal = Some(x),
                    }
                }
                "fixed" => match val.scalar().cloned().and_then(|x| match v::truth(&x) {
                    Some(t) => Some(Ok(t)),
                    // (a parameter expression: evaluated now, structural)
                    None if self.is_parameter_expr(&x) => Some(
                        self.eval_expr(&x, span, "`fixed`").map(|f| f != 0.0),
                    ),
                    None => None,
                }) {
                    Some(Ok(f)) => self.vars[v].fixed = Some(f),
                    Some(Err(d)) => self.err(d),
                    None => self.err(Diagnostic::error(
                        "`fixed` must be `true` or `false`",
                        span,
                        "here",
                    )),
                },
                "unit" | "displayUnit" | "quantity" => match text(&val) {
                    Some(s) => match attr {
                        "unit" => self.vars[v].unit = Some(s),
                        "displayUnit" => self.vars[v].display_unit = Some(s),
                        _ => {}
                    },
                    None => self.err(Diagnostic::error(
                        format!("`{attr}` must be a string"),
                        span,
                        "here",
                    )),
                },
                "stateSelect" => match val.scalar().and_then(v::constant) {
                    Some(k) if (1.0..=5.0).contains(&k) => self.vars[v].state_select = Some(k as u8),
                    _ => self.err(Diagnostic::error(
                        "`stateSelect` must be a literal of `StateSelect` (never, avoid, default, prefer, always)",
                        span,
                        "here",
                    )),
                },
                "unbounded" => {}
                other => self.err(
                    Diagnostic::error(
                        format!("`{name}` is a scalar and has no attribute `{other}`"),
                        am.span,
                        "here",
                    )
                    .with_help(
                        "the attributes are start, fixed, unit, min, max, nominal, displayUnit, quantity, stateSelect",
                    ),
                ),
            }
        }
        // The binding.
        let binding = match self.binding_of(v) {
            Ok(b) => b,
            Err(d) => {
                self.err(d);
                return;
            }
        };
        let Some(value) = binding else { return };
        match self.vars[v].variability {
            Variability::Parameter | Variability::Constant => self.vars[v].binding = Some(value),
            _ => {
                let node = self.info[v].node;
                let component = self.nodes[node]
                    .parent
                    .map(|p| self.nodes[p].path.clone())
                    .unwrap_or_default();
                let span = m.binding.as_ref().map_or(self.vars[v].span, |b| b.span);
                binding_eqs.push(Equation {
                    lhs: Expr::Var(v),
                    rhs: value,
                    origin: Origin {
                        kind: OriginKind::Binding,
                        component,
                        span,
                    },
                });
            }
        }
    }

    /// Parameters without a value take their start value, as in
    /// Modelica; one with neither is an error (except a parameter of a
    /// component checked on its own).
    pub fn missing_values(&mut self) {
        for v in 0..self.vars.len() {
            let var = &mut self.vars[v];
            if !matches!(
                var.variability,
                Variability::Parameter | Variability::Constant
            ) || var.binding.is_some()
            {
                continue;
            }
            var.binding = var.start.clone();
            if var.binding.is_some() || var.ty == BaseType::String || var.fixed == Some(false) {
                continue;
            }
            // (a binding that failed was reported)
            if self.info[v].modification.binding.is_some() {
                continue;
            }
            if self.opts.as_component && self.info[v].root_owned {
                continue;
            }
            let d = Diagnostic::error(
                format!("the parameter `{}` has no value", var.name),
                var.span,
                "declared here",
            )
            .with_help("give it a default (`= value`) or set it through a modification");
            self.err(d);
        }
    }

    /// The `min` and `max` attributes as checks: for a parameter an error
    /// before the run, for a variable a warning (once) when it leaves its
    /// range, as OpenModelica does.
    pub fn bound_checks(&mut self) {
        for v in 0..self.vars.len() {
            let var = &self.vars[v];
            if var.ty == BaseType::String {
                continue;
            }
            let level = match var.variability {
                Variability::Parameter | Variability::Constant => AssertLevel::Error,
                _ => AssertLevel::Warning,
            };
            let location = self.lib.sources.location(var.span);
            let origin = Origin {
                kind: OriginKind::Binding,
                component: var.name.clone(),
                span: var.span,
            };
            // (enough digits to tell a value just out of range from the bound)
            let value_part = MessagePart::Value(
                Expr::Var(v),
                Format {
                    kind: FormatKind::Real {
                        significant_digits: 10,
                    },
                    min_length: 0,
                    left_justified: true,
                },
            );
            for (bound, kind, op, words) in [
                (
                    &var.min,
                    CheckKind::Min(v),
                    ast::BinOp::Ge,
                    "below its minimum",
                ),
                (
                    &var.max,
                    CheckKind::Max(v),
                    ast::BinOp::Le,
                    "above its maximum",
                ),
            ] {
                let Some(b) = bound else { continue };
                let condition = v::binary(op, Expr::Var(v), b.clone());
                if v::truth(&condition) == Some(true) {
                    continue;
                }
                let message = vec![
                    MessagePart::Text(format!("`{}` = ", var.name)),
                    value_part.clone(),
                    MessagePart::Text(format!(" is {words} ")),
                    MessagePart::Value(
                        b.clone(),
                        Format {
                            kind: FormatKind::Real {
                                significant_digits: 6,
                            },
                            min_length: 0,
                            left_justified: true,
                        },
                    ),
                ];
                self.asserts.push(Assert {
                    condition,
                    message,
                    level,
                    kind,
                    origin: origin.clone(),
                    location: location.clone(),
                });
            }
        }
    }

    /// `parameter Real L(fixed = false)`: a parameter the initial equations
    /// determine. It becomes a variable that keeps its initial value
    /// (`der(L) = 0`, its start value the guess), and so do the
    /// parameters derived from it.
    pub fn fixed_false_parameters(&mut self) {
        let mut free: Vec<VarId> = (0..self.vars.len())
            .filter(|&v| {
                self.vars[v].variability == Variability::Parameter
                    && self.vars[v].fixed == Some(false)
            })
            .collect();
        if free.is_empty() {
            return;
        }
        let mut derived = Vec::new();
        loop {
            let mut changed = false;
            for v in 0..self.vars.len() {
                if self.vars[v].variability != Variability::Parameter
                    || free.contains(&v)
                    || derived.contains(&v)
                {
                    continue;
                }
                let mut reads = Vec::new();
                if let Some(b) = &self.vars[v].binding {
                    b.vars(&mut reads);
                }
                if reads
                    .iter()
                    .any(|r| free.contains(r) || derived.contains(r))
                {
                    derived.push(v);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for &v in &free {
            let var = &mut self.vars[v];
            var.variability = Variability::Continuous;
            let span = var.span;
            if var.binding.take().is_some() && var.start.is_none() {
                // (a binding would fix it: as a guess it is the start value)
            }
            let component = var.name.clone();
            self.equations.push(Equation {
                lhs: Expr::Der(v),
                rhs: Expr::Num(0.0),
                origin: Origin {
                    kind: OriginKind::Binding,
                    component,
                    span,
                },
            });
        }
        for &v in &derived {
            let var = &mut self.vars[v];
            var.variability = Variability::Continuous;
            let span = var.span;
            let component = var.name.clone();
            if let Some(b) = var.binding.take() {
                self.equations.push(Equation {
                    lhs: Expr::Var(v),
                    rhs: b,
                    origin: Origin {
                        kind: OriginKind::Binding,
                        component,
                        span,
                    },
                });
            }
        }
        free.clear();
    }
}

/// The place of a when-equation in `eq` (itself, or inside its if- and
/// for-equations).
fn when_inside(eq: &ast::Equation) -> Option<Span> {
    match &eq.kind {
        EquationKind::When { .. } => Some(eq.span),
        EquationKind::If { branches, else_ } => branches
            .iter()
            .flat_map(|b| b.1.iter())
            .chain(else_.iter().flatten())
            .find_map(when_inside),
        EquationKind::For { body, .. } => body.iter().find_map(when_inside),
        _ => None,
    }
}
