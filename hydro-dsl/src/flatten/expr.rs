//! Expressions to values, and name lookup.
//!
//! A name is looked up, in order: among the local names (function
//! variables, iterators), among the components of the instance the
//! expression is written in, as `time`, as an enumeration literal
//! (`Mode.lift`, `AssertionLevel.warning`), and as a constant of an
//! enclosing class or a package (`g_n`, `Hydro.Constants.pi`, or one
//! brought in by an import). A protected element cannot be read from
//! outside its instance; a disabled conditional component cannot be read at
//! all.

use std::rc::Rc;

use crate::ast::{self, BinOp, ClassBody, ClassKind, Element, ImportKind, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{Expr, Format, FormatKind, MessagePart};
use crate::library::edit_distance;
use crate::source::Span;

use super::array::{self, Sub};
use super::instance::{ElemState, NodeKind};
use super::scope::{Found, FrameId, Scope};
use super::value::{self as v, Record, Ty, Value};
use super::{quote_list, Flattener, NodeId};

/// Local names: the variables of a function being executed, the iterators
/// of a loop. Later entries shadow earlier ones.
#[derive(Debug, Clone, Default)]
pub struct Locals {
    pub vars: Vec<(String, Value)>,
}

impl Locals {
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.vars
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    pub fn set(&mut self, name: &str, value: Value) {
        match self.vars.iter_mut().rev().find(|(n, _)| n == name) {
            Some(slot) => slot.1 = value,
            None => self.vars.push((name.to_string(), value)),
        }
    }
}

/// Where an expression is translated.
#[derive(Clone, Copy)]
pub struct Ctx<'c> {
    pub scope: Scope,
    pub locals: Option<&'c Locals>,
    /// Nesting of function calls (recursion otherwise).
    pub depth: usize,
    /// The size of the dimension being subscripted: the value of `end`.
    pub end: Option<usize>,
}

impl<'c> Ctx<'c> {
    /// The same context with other local names.
    pub fn with_locals<'d>(&self, locals: &'d Locals) -> Ctx<'d> {
        Ctx {
            scope: self.scope,
            locals: Some(locals),
            depth: self.depth,
            end: self.end,
        }
    }
}

impl Ctx<'static> {
    pub fn instance(scope: Scope) -> Ctx<'static> {
        Ctx {
            scope,
            locals: None,
            depth: 0,
            end: None,
        }
    }
}

/// The predefined enumerations of Modelica.
const ASSERTION_LEVEL: [&str; 2] = ["warning", "error"];
const STATE_SELECT: [&str; 5] = ["never", "avoid", "default", "prefer", "always"];

impl<'a> Flattener<'a> {
    pub fn value(&mut self, e: &'a ast::Expr, ctx: &Ctx<'_>) -> Result<Value, Diagnostic> {
        use ast::ExprKind as K;
        Ok(match &e.kind {
            K::Integer(i) => Value::num(*i as f64, Ty::Integer),
            K::Real { value, .. } => Value::num(*value, Ty::Real),
            K::Bool(b) => Value::boolean(*b),
            K::String(s) => Value::Text(vec![MessagePart::Text(s.unescaped())]),
            K::Ref(r) => self.reference(r, ctx)?,
            K::Unary { op, operand } => {
                let a = self.value(operand, ctx)?;
                array::unary(*op, &a).map_err(|_| {
                    Diagnostic::error(
                        format!("`{}` cannot be applied to {}", unop_text(*op), a.a_describe()),
                        e.span,
                        "here",
                    )
                })?
            }
            K::Binary { op, lhs, rhs } => {
                let (a, b) = (self.value(lhs, ctx)?, self.value(rhs, ctx)?);
                self.binary(*op, a, b, e.span)?
            }
            K::If { branches, else_ } => {
                // Conditions known now choose their branch: the others need
                // not even be valid for this instance.
                let mut open: Vec<(Expr, Value)> = Vec::new();
                let mut chosen = None;
                let mut taken = Expr::Bool(false);
                for (c, x) in branches {
                    let cv = self.value(c, ctx)?;
                    let Some(cond) = cv.scalar().cloned() else {
                        return Err(Diagnostic::error(
                            format!("a condition must be a Boolean, not {}", cv.a_describe()),
                            c.span,
                            "here",
                        ));
                    };
                    match v::truth(&cond) {
                        Some(false) => continue,
                        Some(true) => {
                            chosen = Some(self.value(x, ctx)?);
                            break;
                        }
                        None => {
                            let here = v::and(v::not(taken.clone()), cond.clone());
                            let x = self.reached_under(here, |f| f.value(x, ctx))?;
                            taken = v::or(taken, cond.clone());
                            open.push((cond, x));
                        }
                    }
                }
                let mut acc = match chosen {
                    Some(c) => c,
                    None => self.reached_under(v::not(taken), |f| f.value(else_, ctx))?,
                };
                for (c, x) in open.into_iter().rev() {
                    acc = v::select_value(&c, x, acc)
                        .map_err(|m| Diagnostic::error(m, e.span, "in this if-expression"))?;
                }
                acc
            }
            K::Call { func, args } => self.call(func, args, e.span, ctx)?,
            K::Array(items) => {
                let mut vals = Vec::with_capacity(items.len());
                for x in items {
                    vals.push(self.value(x, ctx)?);
                }
                array::stack(vals).map_err(|m| Diagnostic::error(m, e.span, "here"))?
            }
            K::Matrix(rows) => {
                let mut rs = Vec::with_capacity(rows.len());
                for row in rows {
                    let mut r = Vec::with_capacity(row.len());
                    for x in row {
                        r.push(self.value(x, ctx)?);
                    }
                    rs.push(r);
                }
                array::matrix_literal(rs).map_err(|m| Diagnostic::error(m, e.span, "here"))?
            }
            K::Range { start, step, stop } => {
                self.range(start, step.as_deref(), stop, e.span, ctx)?
            }
            K::End => match ctx.end {
                Some(n) => Value::num(n as f64, Ty::Integer),
                None => {
                    return Err(Diagnostic::error(
                        "`end` is allowed only in a subscript",
                        e.span,
                        "here",
                    ))
                }
            },
            K::Reduce {
                func,
                body,
                indices,
            } => self.reduction(func, body, indices, e.span, ctx)?,
            K::Comprehension { body, indices } => self.comprehension(body, indices, ctx)?,
            K::Tuple(_) => {
                return Err(Diagnostic::error(
                    "a list of outputs `(a, b)` is allowed only on the left of an equation or an assignment",
                    e.span,
                    "here",
                ))
            }
            K::PartialApplication { .. } => {
                return Err(Diagnostic::error(
                    "functions passed as arguments are not supported yet",
                    e.span,
                    "here",
                ))
            }
        })
    }

    /// A scalar value, or an error naming what `e` is instead.
    pub fn scalar_value(
        &mut self,
        e: &'a ast::Expr,
        ctx: &Ctx<'_>,
    ) -> Result<(Expr, Ty), Diagnostic> {
        match self.value(e, ctx)? {
            Value::Scalar(x, t) => Ok((x, t)),
            other => Err(Diagnostic::error(
                format!("expected a number here, found {}", other.a_describe()),
                e.span,
                "here",
            )),
        }
    }

    pub fn binary(
        &mut self,
        op: BinOp,
        a: Value,
        b: Value,
        span: Span,
    ) -> Result<Value, Diagnostic> {
        array::binary_owned(op, a, b).map_err(|m| Diagnostic::error(m, span, "here"))
    }

    fn reference(&mut self, r: &'a ast::ComponentRef, ctx: &Ctx<'_>) -> Result<Value, Diagnostic> {
        let head = r.parts[0].name.name.as_str();
        if !r.global {
            if let Some(locals) = ctx.locals {
                if let Some(val) = locals.get(head) {
                    let val = val.clone();
                    return self.project(val, r, 0, ctx);
                }
            }
            if let Some(node) = ctx.scope.node {
                if let Some(val) = self.find_component(node, r, ctx)? {
                    return Ok(val);
                }
            }
            if r.parts.len() == 1 && head == "time" && r.parts[0].subscripts.is_empty() {
                return Ok(Value::real(Expr::Time));
            }
        }
        let last = r.parts.len() - 1;
        if let Some(val) = self.class_member(ctx.scope.frame, r)? {
            return self.subscripted(val, r, last, ctx);
        }
        if !r.global && r.parts.len() == 1 {
            if let Some(val) = self.lexical_constant(ctx.scope.frame, head, r.span)? {
                return self.subscripted(val, r, 0, ctx);
            }
        }
        Err(self.unknown_name(r, ctx))
    }

    /// The subscripts of part `i` of `r` applied to `val`.
    fn subscripted(
        &mut self,
        val: Value,
        r: &'a ast::ComponentRef,
        i: usize,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let p = &r.parts[i];
        if p.subscripts.is_empty() {
            return Ok(val);
        }
        let Value::Array(arr) = &val else {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is {}, not an array: it cannot be subscripted",
                    part_text(r, i),
                    val.a_describe()
                ),
                p.name.span,
                "subscripted here",
            ));
        };
        let arr = arr.clone();
        let subs = self.subscripts(&p.subscripts, &arr.dims, ctx, r, i)?;
        self.pick(&arr.dims, &subs, r.span, &mut |_, flat| {
            Ok(arr.elems[flat].clone())
        })
    }

    /// Part `i` of `r` (its subscripts, then the fields after it) of a
    /// local value.
    fn project(
        &mut self,
        val: Value,
        r: &'a ast::ComponentRef,
        i: usize,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let mut val = self.subscripted(val, r, i, ctx)?;
        if let Some(next) = r.parts.get(i + 1) {
            val = field_of(&val, &next.name.name).ok_or_else(|| {
                Diagnostic::error(
                    format!("`{}` has no field `{}`", part_text(r, i), next.name.name),
                    next.name.span,
                    "unknown field",
                )
            })?;
            return self.project(val, r, i + 1, ctx);
        }
        Ok(val)
    }

    /// The subscripts of part `i` of `r`, into an array of size `dims`.
    pub fn subscripts(
        &mut self,
        subs: &'a [ast::Subscript],
        dims: &[usize],
        ctx: &Ctx<'_>,
        r: &ast::ComponentRef,
        i: usize,
    ) -> Result<Vec<SubValue>, Diagnostic> {
        if subs.len() > dims.len() {
            return Err(Diagnostic::error(
                format!(
                    "`{}` has {} dimension(s) {}, {} subscript(s) given",
                    part_text(r, i),
                    dims.len(),
                    array::shape(dims),
                    subs.len()
                ),
                r.parts[i].name.span,
                "here",
            ));
        }
        let mut out = Vec::with_capacity(subs.len());
        for (k, s) in subs.iter().enumerate() {
            let e = match s {
                ast::Subscript::All(_) => {
                    out.push(SubValue::Known(Sub::All));
                    continue;
                }
                ast::Subscript::Expr(e) => e,
            };
            let n = dims[k];
            let inner = Ctx {
                end: Some(n),
                ..*ctx
            };
            let val = self.value(e, &inner)?;
            let what = part_text(r, i);
            let range_error = |x: f64| {
                Diagnostic::error(
                    format!(
                        "the index {x} of `{what}` is out of range: dimension {} has size {n}",
                        k + 1
                    ),
                    e.span,
                    "index out of range",
                )
            };
            match val {
                Value::Scalar(x, _) => {
                    let known = match v::constant(&x) {
                        Some(c) => Some(c),
                        None if self.is_parameter_expr(&x) => {
                            Some(self.eval_expr(&x, e.span, "a subscript")?)
                        }
                        None => None,
                    };
                    match known {
                        Some(c) => {
                            if c.fract() != 0.0 || c < 1.0 || c > n as f64 {
                                return Err(range_error(c));
                            }
                            out.push(SubValue::Known(Sub::One(c as usize - 1)));
                        }
                        None => out.push(SubValue::Dynamic(x, e.span)),
                    }
                }
                Value::Array(a) if a.dims.len() == 1 => {
                    let mut idx = Vec::with_capacity(a.elems.len());
                    for el in &a.elems {
                        let c = match el.scalar() {
                            Some(x) => match v::constant(x) {
                                Some(c) => c,
                                None if self.is_parameter_expr(x) => {
                                    let x = x.clone();
                                    self.eval_expr(&x, e.span, "a subscript")?
                                }
                                None => {
                                    return Err(Diagnostic::error(
                                        "the indices of a vector subscript must be known when the model is translated",
                                        e.span,
                                        "here",
                                    ))
                                }
                            },
                            None => {
                                return Err(Diagnostic::error(
                                    "a subscript must be an Integer or a vector of Integers",
                                    e.span,
                                    "here",
                                ))
                            }
                        };
                        if c.fract() != 0.0 || c < 1.0 || c > n as f64 {
                            return Err(range_error(c));
                        }
                        idx.push(c as usize - 1);
                    }
                    out.push(SubValue::Known(Sub::Many(idx)));
                }
                other => {
                    return Err(Diagnostic::error(
                        format!(
                            "a subscript must be an Integer or a vector of Integers, not {}",
                            other.a_describe()
                        ),
                        e.span,
                        "here",
                    ))
                }
            }
        }
        Ok(out)
    }

    /// The elements `subs` selects from an array of size `dims`, each got
    /// by `get` from its flat position, shaped as the selection. An index
    /// known only at run time chooses among the candidates with
    /// if-expressions, and is checked to be in range.
    pub fn pick(
        &mut self,
        dims: &[usize],
        subs: &[SubValue],
        span: Span,
        get: &mut dyn FnMut(&mut Self, usize) -> Result<Value, Diagnostic>,
    ) -> Result<Value, Diagnostic> {
        if let Some(k) = subs.iter().position(|s| matches!(s, SubValue::Dynamic(..))) {
            let SubValue::Dynamic(x, xspan) = &subs[k] else {
                unreachable!("position found a dynamic subscript")
            };
            let (x, xspan) = (x.clone(), *xspan);
            let n = dims[k];
            if n == 0 {
                return Err(Diagnostic::error(
                    "an index into an empty dimension",
                    xspan,
                    "here",
                ));
            }
            let mut cands = Vec::with_capacity(n);
            for i in 0..n {
                let mut s = subs.to_vec();
                s[k] = SubValue::Known(Sub::One(i));
                cands.push(self.pick(dims, &s, span, get)?);
            }
            let mut acc = cands.pop().unwrap_or(Value::Unassigned);
            for (i, c) in cands.into_iter().enumerate().rev() {
                let cond = v::binary(BinOp::Eq, x.clone(), Expr::Num((i + 1) as f64));
                acc = v::select_value(&cond, c, acc)
                    .map_err(|m| Diagnostic::error(m, span, "here"))?;
            }
            self.index_check(&x, n, xspan);
            return Ok(acc);
        }
        let known: Vec<Sub> = subs
            .iter()
            .map(|s| match s {
                SubValue::Known(k) => k.clone(),
                SubValue::Dynamic(..) => Sub::All,
            })
            .collect();
        let (out_dims, flats) =
            array::select(dims, &known).map_err(|m| Diagnostic::error(m, span, "here"))?;
        let mut vals = Vec::with_capacity(flats.len());
        for f in flats {
            vals.push(get(self, f)?);
        }
        array::assemble(out_dims, vals).map_err(|m| Diagnostic::error(m, span, "here"))
    }

    /// `f` evaluated where `cond` holds (besides the conditions already
    /// in [`Flattener::reach`]).
    pub fn reached_under<T>(
        &mut self,
        cond: Expr,
        f: impl FnOnce(&mut Self) -> Result<T, Diagnostic>,
    ) -> Result<T, Diagnostic> {
        self.reach.push(cond);
        let r = f(self);
        self.reach.pop();
        r
    }

    /// A run-time check that index `x` lies in `1:n`, where the expression
    /// indexed is reached.
    fn index_check(&mut self, x: &Expr, n: usize, span: Span) {
        let mut cond = v::and(
            v::binary(BinOp::Ge, x.clone(), Expr::Num(1.0)),
            v::binary(BinOp::Le, x.clone(), Expr::Num(n as f64)),
        );
        let reached = self
            .reach
            .iter()
            .fold(Expr::Bool(true), |acc, c| v::and(acc, c.clone()));
        if v::truth(&reached) != Some(true) {
            cond = v::or(v::not(reached), cond);
        }
        let condition = Expr::Builtin(crate::flat::Builtin::NoEvent, vec![cond]);
        let location = self.lib.sources.location(span);
        self.asserts.push(crate::flat::Assert {
            condition,
            message: vec![
                MessagePart::Text("the index ".into()),
                MessagePart::Value(
                    x.clone(),
                    Format {
                        kind: FormatKind::Integer,
                        min_length: 0,
                        left_justified: true,
                    },
                ),
                MessagePart::Text(format!(" is out of range 1:{n}")),
            ],
            level: crate::flat::AssertLevel::Error,
            kind: crate::flat::CheckKind::Assert,
            origin: crate::flat::Origin {
                kind: crate::flat::OriginKind::Equation,
                component: String::new(),
                span,
            },
            location,
        });
    }

    /// A component reached from instance `node` by `r`, if `r`'s first
    /// part is an element of `node`.
    fn find_component(
        &mut self,
        node: NodeId,
        r: &'a ast::ComponentRef,
        ctx: &Ctx<'_>,
    ) -> Result<Option<Value>, Diagnostic> {
        if self.elem_state(node, &r.parts[0].name.name).is_none() {
            return Ok(None);
        }
        self.walk(node, r, 0, ctx).map(Some)
    }

    /// Part `i` of `r`, an element of instance `cur`, and the parts after.
    fn walk(
        &mut self,
        cur: NodeId,
        r: &'a ast::ComponentRef,
        i: usize,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let p = &r.parts[i];
        let name = p.name.name.as_str();
        if matches!(self.nodes[cur].kind, NodeKind::Scalar(_)) {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is not a variable: `{}` has no elements",
                    r.dotted(),
                    part_text(r, i - 1)
                ),
                r.span,
                "unknown variable",
            ));
        }
        let Some((state, protected)) = self.elem_state(cur, name) else {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is not a variable of `{}`",
                    r.dotted(),
                    part_text(r, i.saturating_sub(1))
                ),
                r.span,
                "unknown variable",
            ));
        };
        if protected && i > 0 {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is protected: it cannot be read from outside its component",
                    r.dotted()
                ),
                p.name.span,
                "protected element",
            )
            .with_help("only public elements of a component can be used from outside it"));
        }
        if state == ElemState::Disabled {
            return Err(Diagnostic::error(
                format!(
                    "`{name}` is a conditional component whose condition is false: it exists only in connect equations"
                ),
                p.name.span,
                "disabled component",
            ));
        }
        let Some(c) = self.child(cur, name) else {
            // (reported where the element failed)
            return Ok(Value::real(Expr::Num(f64::NAN)));
        };
        self.walk_node(c, r, i, ctx)
    }

    /// Node `c`, named by part `i` of `r`: its subscripts, then the parts
    /// after it.
    fn walk_node(
        &mut self,
        c: NodeId,
        r: &'a ast::ComponentRef,
        i: usize,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let p = &r.parts[i];
        if let NodeKind::Array { dims, elems } = &self.nodes[c].kind {
            let (dims, elems) = (dims.clone(), elems.clone());
            let subs = self.subscripts(&p.subscripts, &dims, ctx, r, i)?;
            return self.pick(&dims, &subs, r.span, &mut |f, flat| {
                f.after(elems[flat], r, i, ctx)
            });
        }
        if !p.subscripts.is_empty() {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is not an array: it cannot be subscripted",
                    part_text(r, i)
                ),
                p.name.span,
                "subscripted here",
            ));
        }
        self.after(c, r, i, ctx)
    }

    /// The parts of `r` after part `i`, from node `n`.
    fn after(
        &mut self,
        n: NodeId,
        r: &'a ast::ComponentRef,
        i: usize,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        if i + 1 < r.parts.len() {
            self.walk(n, r, i + 1, ctx)
        } else {
            self.node_value(n, r.span)
        }
    }

    /// The value of an instance node: a scalar variable, a record, or an
    /// array of them.
    pub fn node_value(&mut self, node: NodeId, span: Span) -> Result<Value, Diagnostic> {
        if let NodeKind::Array { dims, elems } = &self.nodes[node].kind {
            let (dims, elems) = (dims.clone(), elems.clone());
            let mut vals = Vec::with_capacity(elems.len());
            for &e in elems.iter() {
                vals.push(self.node_value(e, span)?);
            }
            return array::assemble(dims, vals).map_err(|m| Diagnostic::error(m, span, "here"));
        }
        match &self.nodes[node].kind {
            NodeKind::Scalar(var) => {
                let var = *var;
                Ok(Value::Scalar(Expr::Var(var), self.info[var].ty))
            }
            NodeKind::Instance(i) => {
                if i.kind != ClassKind::Record {
                    return Err(Diagnostic::error(
                        format!(
                            "`{}` is an instance of the {} `{}`, not a value",
                            self.nodes[node].path,
                            i.kind.keyword(),
                            self.lib.class(i.class).full_name
                        ),
                        span,
                        "here",
                    ));
                }
                let class = i.class;
                let names: Vec<String> = i.elems.iter().map(|e| e.name.clone()).collect();
                let mut fields = Vec::new();
                for n in names {
                    if let Some(c) = self.child(node, &n) {
                        fields.push((n, self.node_value(c, span)?));
                    }
                }
                Ok(Value::Record(Rc::new(Record { class, fields })))
            }
            NodeKind::Array { .. } => unreachable!("arrays are handled above"),
        }
    }

    /// `P.x` with `P` a class: an enumeration literal (`Mode.lift`), or a
    /// constant of a package (`Hydro.Constants.pi`).
    fn class_member(
        &mut self,
        frame: FrameId,
        r: &'a ast::ComponentRef,
    ) -> Result<Option<Value>, Diagnostic> {
        let n = r.parts.len();
        if n < 2 {
            return Ok(None);
        }
        let last = &r.parts[n - 1].name;
        let cname = ast::Name {
            global: r.global,
            parts: r.parts[..n - 1].iter().map(|p| p.name.clone()).collect(),
            span: r.span,
        };
        let Some(found) = self.lookup_class(frame, &cname) else {
            // the predefined enumerations
            let head = cname.dotted();
            let lits: &[&str] = match head.as_str() {
                "AssertionLevel" => &ASSERTION_LEVEL,
                "StateSelect" => &STATE_SELECT,
                _ => return Ok(None),
            };
            return match lits.iter().position(|l| *l == last.name) {
                Some(k) => {
                    let t = self.builtin_enum(&head, lits);
                    Ok(Some(Value::num((k + 1) as f64, Ty::Enum(t))))
                }
                None => Err(Diagnostic::error(
                    format!("`{head}` has no literal `{}`", last.name),
                    last.span,
                    "unknown literal",
                )
                .with_help(format!("the literals are {}", lits.join(", ")))),
            };
        };
        if let Some((k, literals)) = self.enumeration_of(found) {
            return match literals.iter().position(|l| *l == last.name) {
                Some(i) => Ok(Some(Value::num((i + 1) as f64, Ty::Enum(k)))),
                None => Err(Diagnostic::error(
                    format!(
                        "the enumeration `{}` has no literal `{}`",
                        self.enums[k].name, last.name
                    ),
                    last.span,
                    "unknown literal",
                )
                .with_help(format!("the literals are {}", literals.join(", ")))),
            };
        }
        let Some((id, _)) = self.long_class_of(found) else {
            return Ok(None);
        };
        self.package_constant(id, &last.name, last.span)
    }

    /// The enumeration a found class is, with its literals.
    fn enumeration_of(&mut self, found: Found<'a>) -> Option<(usize, Vec<String>)> {
        let mut cur = found;
        for _ in 0..16 {
            let Found::Class { id, parent } = cur else {
                return None;
            };
            let lib = self.lib;
            match &lib.class(id).def.body {
                ClassBody::Enumeration { literals, .. } => {
                    let k = self.enum_index(id, literals);
                    let names = literals.iter().map(|l| l.name.name.clone()).collect();
                    return Some((k, names));
                }
                ClassBody::Short { base, .. } => {
                    let frame = match parent {
                        Some(p) => p,
                        None => {
                            let p = lib.class(id).parent.unwrap_or(id);
                            self.static_frame(p)
                        }
                    };
                    cur = self.lookup_class(frame, base)?;
                }
                _ => return None,
            }
        }
        None
    }

    /// The index of a predefined enumeration in the model's list.
    pub fn builtin_enum(&mut self, name: &str, literals: &[&str]) -> usize {
        if let Some(k) = self.enums.iter().position(|e| e.name == name) {
            return k;
        }
        self.enums.push(crate::flat::EnumType {
            name: name.to_string(),
            literals: literals.iter().map(|l| l.to_string()).collect(),
        });
        self.enums.len() - 1
    }

    /// Constant `name` of class `id` (a package, or a class used as one).
    fn package_constant(
        &mut self,
        id: crate::library::ClassId,
        name: &str,
        span: Span,
    ) -> Result<Option<Value>, Diagnostic> {
        let node = self.package_node(id);
        if self.elem_state(node, name).is_none() {
            return Ok(None);
        }
        match self.child(node, name) {
            Some(c) => self.node_value(c, span).map(Some),
            None => Ok(Some(Value::real(Expr::Num(f64::NAN)))),
        }
    }

    /// `name` as a constant of an enclosing class (innermost first), or
    /// one brought in by an import (`import Modelica.Constants.pi;`).
    fn lexical_constant(
        &mut self,
        frame: FrameId,
        name: &str,
        span: Span,
    ) -> Result<Option<Value>, Diagnostic> {
        let lib = self.lib;
        let mut f = Some(frame);
        while let Some(fid) = f {
            let class = self.frames[fid].class;
            if declares_constant(lib, class, name) {
                return self.package_constant(class, name, span);
            }
            for e in lib.class(class).elements() {
                let Element::Import(i) = e else { continue };
                let (pkg, member): (Vec<ast::Ident>, &str) = match &i.kind {
                    ImportKind::Qualified(t) if t.parts.last().is_some_and(|p| p.name == name) => {
                        (t.parts[..t.parts.len() - 1].to_vec(), name)
                    }
                    ImportKind::Renamed(alias, t) if alias.name == name => {
                        let Some(last) = t.parts.last() else { continue };
                        (t.parts[..t.parts.len() - 1].to_vec(), last.name.as_str())
                    }
                    ImportKind::Unqualified(t) => (t.parts.clone(), name),
                    ImportKind::Multiple(t, names) if names.iter().any(|n| n.name == name) => {
                        (t.parts.clone(), name)
                    }
                    _ => continue,
                };
                let full = pkg
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(".");
                let Some(p) = lib.by_full_name(&full) else {
                    continue;
                };
                if let Some(val) = self.package_constant(p, member, span)? {
                    return Ok(Some(val));
                }
            }
            f = self.enclosing(fid);
        }
        Ok(None)
    }

    fn unknown_name(&self, r: &ast::ComponentRef, ctx: &Ctx<'_>) -> Diagnostic {
        let dotted = r.dotted();
        let mut d = Diagnostic::error(format!("unknown name `{dotted}`"), r.span, "not declared");
        if dotted == "pi" {
            return d.with_help(
                "`pi` is not predefined in Modelica: use `Hydro.Constants.pi` (or `Modelica.Constants.pi` with the MSL)",
            );
        }
        let mut near: Vec<(usize, String)> = Vec::new();
        if let Some(locals) = ctx.locals {
            for (n, _) in &locals.vars {
                near.push((edit_distance(n, &dotted), n.clone()));
            }
        }
        if let Some(node) = ctx.scope.node {
            if let Some(i) = self.inst(node) {
                for n in i.by_name.keys() {
                    near.push((edit_distance(n, &dotted), n.clone()));
                }
            }
        }
        near.retain(|(dist, _)| *dist <= 2);
        near.sort();
        near.dedup();
        let near: Vec<String> = near.into_iter().take(3).map(|x| x.1).collect();
        if !near.is_empty() {
            d = d.with_help(format!("did you mean {}?", quote_list(&near)));
        }
        d
    }

    // ------------------------------------------------------------------ calls

    pub fn call(
        &mut self,
        func: &'a ast::Name,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let name = func.dotted();
        // A user function (or a record) of that name shadows a built-in.
        if let Some(found) = self.lookup_class(ctx.scope.frame, func) {
            match self.kind_of(&found) {
                ClassKind::Function => {
                    let mut outs = self.call_function(found, args, span, ctx)?;
                    if outs.is_empty() {
                        return Err(Diagnostic::error(
                            format!("`{name}` has no output"),
                            span,
                            "function without output used in an expression",
                        ));
                    }
                    return Ok(outs.swap_remove(0));
                }
                ClassKind::Record => return self.record_constructor(found, args, span, ctx),
                k => {
                    return Err(Diagnostic::error(
                        format!("`{name}` is a {}, not a function", k.keyword()),
                        func.span,
                        "called here",
                    ))
                }
            }
        }
        self.builtin_call(&name, func.span, args, span, ctx)
    }
}

/// A subscript evaluated: known now, or an Integer expression known only
/// at run time.
#[derive(Debug, Clone)]
pub enum SubValue {
    Known(Sub),
    Dynamic(Expr, Span),
}

/// `a.b[…].c`, the parts of `r` up to part `i`, for messages.
fn part_text(r: &ast::ComponentRef, i: usize) -> String {
    r.parts[..=i.min(r.parts.len() - 1)]
        .iter()
        .map(|p| p.name.name.as_str())
        .collect::<Vec<_>>()
        .join(".")
}

/// Field `name` of a record, or of every record of an array.
fn field_of(val: &Value, name: &str) -> Option<Value> {
    match val {
        Value::Record(_) => val.field(name).cloned(),
        Value::Array(a) => {
            let mut vals = Vec::with_capacity(a.elems.len());
            for e in &a.elems {
                vals.push(field_of(e, name)?);
            }
            array::assemble(a.dims.clone(), vals).ok()
        }
        _ => None,
    }
}

fn unop_text(op: UnOp) -> &'static str {
    match op {
        UnOp::Neg => "-",
        UnOp::Plus => "+",
        UnOp::Not => "not",
    }
}

/// Whether class `class` declares a constant or parameter `name` itself.
fn declares_constant(
    lib: &crate::library::Library,
    class: crate::library::ClassId,
    name: &str,
) -> bool {
    lib.class(class).elements().any(|e| match e {
        Element::Component(c) => {
            matches!(
                c.variability,
                Some(ast::Variability::Constant) | Some(ast::Variability::Parameter)
            ) && c.components.iter().any(|d| d.name.name == name)
        }
        _ => false,
    })
}
