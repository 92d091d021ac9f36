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
use crate::flat::{Builtin, Expr, Format, FormatKind, MessagePart};
use crate::library::edit_distance;
use crate::source::Span;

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
}

impl Ctx<'static> {
    pub fn instance(scope: Scope) -> Ctx<'static> {
        Ctx {
            scope,
            locals: None,
            depth: 0,
        }
    }
}

/// The predefined enumerations of Modelica.
const ASSERTION_LEVEL: [&str; 2] = ["warning", "error"];
const STATE_SELECT: [&str; 5] = ["never", "avoid", "default", "prefer", "always"];

pub(crate) fn arrays_not_supported(span: Span) -> Diagnostic {
    Diagnostic::error("arrays are not supported yet", span, "here")
}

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
                let Value::Scalar(x, ty) = a else {
                    return Err(Diagnostic::error(
                        format!("`{}` cannot be applied to a {}", unop_text(*op), a.kind()),
                        e.span,
                        "here",
                    ));
                };
                match op {
                    UnOp::Neg => Value::Scalar(v::neg(x), ty),
                    UnOp::Plus => Value::Scalar(x, ty),
                    UnOp::Not => Value::Scalar(v::not(x), Ty::Boolean),
                }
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
                for (c, x) in branches {
                    let cv = self.value(c, ctx)?;
                    let Some(cond) = cv.scalar().cloned() else {
                        return Err(Diagnostic::error(
                            format!("a condition must be a Boolean, not a {}", cv.kind()),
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
                        None => open.push((cond, self.value(x, ctx)?)),
                    }
                }
                let mut acc = match chosen {
                    Some(c) => c,
                    None => self.value(else_, ctx)?,
                };
                for (c, x) in open.into_iter().rev() {
                    acc = v::select_value(&c, x, acc)
                        .map_err(|m| Diagnostic::error(m, e.span, "in this if-expression"))?;
                }
                acc
            }
            K::Call { func, args } => self.call(func, args, e.span, ctx)?,
            K::Array(_)
            | K::Range { .. }
            | K::Matrix(_)
            | K::End
            | K::Reduce { .. }
            | K::Comprehension { .. } => return Err(arrays_not_supported(e.span)),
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
                format!("expected a number here, found a {}", other.kind()),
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
        let op = op.scalar();
        match (a, b) {
            (Value::Text(mut x), Value::Text(y)) if op == BinOp::Add => {
                x.extend(y);
                Ok(Value::Text(x))
            }
            (Value::Scalar(x, tx), Value::Scalar(y, ty)) => {
                let t = if op.is_relation() || matches!(op, BinOp::And | BinOp::Or) {
                    Ty::Boolean
                } else if matches!(op, BinOp::Add | BinOp::Sub | BinOp::Mul)
                    && tx == Ty::Integer
                    && ty == Ty::Integer
                {
                    Ty::Integer
                } else {
                    Ty::Real
                };
                Ok(Value::Scalar(v::binary(op, x, y), t))
            }
            (a, b) => Err(Diagnostic::error(
                format!(
                    "`{}` cannot be applied to a {} and a {}",
                    op.symbol(),
                    a.kind(),
                    b.kind()
                ),
                span,
                "here",
            )),
        }
    }

    fn reference(&mut self, r: &'a ast::ComponentRef, ctx: &Ctx<'_>) -> Result<Value, Diagnostic> {
        if r.parts.iter().any(|p| !p.subscripts.is_empty()) {
            return Err(arrays_not_supported(r.span));
        }
        let head = r.parts[0].name.name.as_str();
        if !r.global {
            if let Some(locals) = ctx.locals {
                if let Some(val) = locals.get(head) {
                    return project_fields(val.clone(), &r.parts[1..], r);
                }
            }
            if let Some(node) = ctx.scope.node {
                if let Some(val) = self.find_component(node, r)? {
                    return Ok(val);
                }
            }
            if r.parts.len() == 1 && head == "time" {
                return Ok(Value::real(Expr::Time));
            }
        }
        if let Some(val) = self.class_member(ctx.scope.frame, r)? {
            return Ok(val);
        }
        if !r.global && r.parts.len() == 1 {
            if let Some(val) = self.lexical_constant(ctx.scope.frame, head, r.span)? {
                return Ok(val);
            }
        }
        Err(self.unknown_name(r, ctx))
    }

    /// A component reached from instance `node` by `r`, if `r`'s first
    /// part is an element of `node`.
    fn find_component(
        &mut self,
        node: NodeId,
        r: &'a ast::ComponentRef,
    ) -> Result<Option<Value>, Diagnostic> {
        let mut cur = node;
        for (i, p) in r.parts.iter().enumerate() {
            let name = p.name.name.as_str();
            let Some((state, protected)) = self.elem_state(cur, name) else {
                if i == 0 {
                    return Ok(None);
                }
                let head = r.parts[..i]
                    .iter()
                    .map(|p| p.name.name.as_str())
                    .collect::<Vec<_>>()
                    .join(".");
                return Err(Diagnostic::error(
                    format!("`{}` is not a variable of `{head}`", r.dotted()),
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
            match self.child(cur, name) {
                Some(n) => cur = n,
                // (reported where the element failed)
                None => return Ok(Some(Value::real(Expr::Num(f64::NAN)))),
            }
            if i + 1 < r.parts.len() && matches!(self.nodes[cur].kind, NodeKind::Scalar(_)) {
                return Err(Diagnostic::error(
                    format!(
                        "`{}` is not a variable: `{name}` has no elements",
                        r.dotted()
                    ),
                    r.span,
                    "unknown variable",
                ));
            }
        }
        self.node_value(cur, r.span).map(Some)
    }

    /// The value of an instance node: a scalar variable or a record.
    pub fn node_value(&mut self, node: NodeId, span: Span) -> Result<Value, Diagnostic> {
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

    fn builtin_call(
        &mut self,
        name: &str,
        name_span: Span,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        match name {
            "der" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error("`der` takes one argument", span, "here"));
                };
                let (x, _) = self.scalar_value(a, ctx)?;
                return match x {
                    Expr::Var(var) => Ok(Value::real(Expr::Der(var))),
                    other => {
                        let d = self
                            .time_derivative(&other)
                            .map_err(|m| Diagnostic::error(m, a.span, "in this `der`"))?;
                        d.visit(&mut |s| {
                            if let Expr::Der(v) = s {
                                self.chain_rule.push((*v, span));
                            }
                        });
                        Ok(Value::real(d))
                    }
                };
            }
            "String" => return self.string_call(args, span, ctx),
            // `pure(f(x))` calls an impure function as if it were pure
            "pure" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error("`pure` takes one argument", span, "here"));
                };
                return self.value(a, ctx);
            }
            "Integer" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error(
                        "`Integer` takes one argument",
                        span,
                        "here",
                    ));
                };
                let (x, _) = self.scalar_value(a, ctx)?;
                return Ok(Value::Scalar(x, Ty::Integer));
            }
            "homotopy" => {
                // At least the actual expression, as the specification allows.
                let mut actual = None;
                for (k, a) in args.iter().enumerate() {
                    match a {
                        ast::Arg::Positional(e) if k == 0 => actual = Some(e),
                        ast::Arg::Named(n, e) if n.name == "actual" => actual = Some(e),
                        ast::Arg::Positional(_) => {}
                        ast::Arg::Named(n, _) if n.name == "simplified" => {}
                        ast::Arg::Named(n, _) => {
                            return Err(Diagnostic::error(
                                format!("`homotopy` has no argument `{}`", n.name),
                                n.span,
                                "here",
                            ))
                        }
                    }
                }
                let Some(e) = actual else {
                    return Err(Diagnostic::error(
                        "`homotopy(actual, simplified)` needs the actual expression",
                        span,
                        "here",
                    ));
                };
                return self.value(e, ctx);
            }
            "initial"
            | "terminal"
            | "pre"
            | "edge"
            | "change"
            | "sample"
            | "reinit"
            | "terminate"
            | "delay"
            | "floor"
            | "ceil"
            | "integer"
            | "div"
            | "mod"
            | "rem"
            | "semiLinear"
            | "spatialDistribution"
            | "cardinality"
            | "inStream"
            | "actualStream"
            | "getInstanceName" => {
                return Err(Diagnostic::error(
                    format!("the built-in function `{name}` is not supported yet"),
                    name_span,
                    "not supported yet",
                ))
            }
            "size" | "ndims" | "sum" | "product" | "ones" | "zeros" | "fill" | "identity"
            | "diagonal" | "linspace" | "cat" | "vector" | "scalar" | "matrix" | "cross"
            | "skew" | "transpose" | "outerProduct" | "symmetric" => {
                return Err(Diagnostic::error(
                    format!("`{name}`: arrays are not supported yet"),
                    name_span,
                    "not supported yet",
                ))
            }
            "assert" => {
                return Err(Diagnostic::error(
                    "`assert` is an equation or a statement, not an expression",
                    span,
                    "here",
                ))
            }
            _ => {}
        }
        let Some(b) = Builtin::from_name(name) else {
            return Err(Diagnostic::error(
                format!("unknown function `{name}`"),
                name_span,
                "not a built-in or a function of the library",
            ));
        };
        let mut xs = Vec::new();
        let mut ty = Ty::Real;
        for (k, a) in args.iter().enumerate() {
            match a {
                ast::Arg::Positional(e) => {
                    let (x, t) = self.scalar_value(e, ctx)?;
                    // (min and max of two integers are integers)
                    if k == 0 || t != ty {
                        ty = if k == 0 { t } else { Ty::Real };
                    }
                    xs.push(x);
                }
                ast::Arg::Named(n, _) => {
                    return Err(Diagnostic::error(
                        format!("`{name}` takes no named argument `{}`", n.name),
                        n.span,
                        "here",
                    ))
                }
            }
        }
        if xs.len() != b.arity() {
            return Err(Diagnostic::error(
                format!(
                    "`{name}` takes {} argument(s), {} given",
                    b.arity(),
                    xs.len()
                ),
                span,
                "here",
            ));
        }
        let ty = match b {
            Builtin::Abs | Builtin::Min | Builtin::Max | Builtin::NoEvent => ty,
            Builtin::Smooth => {
                let x = xs.remove(1);
                return Ok(Value::Scalar(
                    Expr::Builtin(b, vec![xs.remove(0), x]),
                    Ty::Real,
                ));
            }
            Builtin::Sign => Ty::Integer,
            _ => Ty::Real,
        };
        if let (Some(c), 1) = (xs.first().and_then(v::constant), xs.len()) {
            if !matches!(b, Builtin::NoEvent | Builtin::Smooth) {
                return Ok(Value::Scalar(Expr::Num(crate::ir::eval_f1(b, c)), ty));
            }
        }
        Ok(Value::Scalar(Expr::Builtin(b, xs), ty))
    }

    /// `String(x, significantDigits = 6, minimumLength = 0, leftJustified =
    /// true)`, `String(x, format = "…")`, `String(b)`, `String(e)`.
    fn string_call(
        &mut self,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let mut value = None;
        let mut digits = 6usize;
        let mut min_length = 0usize;
        let mut left = true;
        let mut printf = None;
        let mut positional = 0;
        for a in args {
            let (key, e) = match a {
                ast::Arg::Positional(e) => {
                    positional += 1;
                    let key = match positional {
                        1 => "x",
                        // `String(r, 6, 0, true)`: the options in order
                        2 => "significantDigits",
                        3 => "minimumLength",
                        4 => "leftJustified",
                        _ => {
                            return Err(Diagnostic::error(
                                "`String` takes at most four arguments",
                                e.span,
                                "extra argument",
                            ))
                        }
                    };
                    (key, e)
                }
                ast::Arg::Named(n, e) => (n.name.as_str(), e),
            };
            match key {
                "x" | "r" | "i" | "b" | "e" => value = Some(self.value(e, ctx)?),
                "significantDigits" | "minimumLength" => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    let n = self.eval_expr(&x, e.span, "the option of `String`")?;
                    if !(n >= 0.0 && n.fract() == 0.0) {
                        return Err(Diagnostic::error(
                            format!("`{key}` must be a non-negative integer, got {n}"),
                            e.span,
                            "here",
                        ));
                    }
                    if key == "minimumLength" {
                        min_length = n as usize;
                    } else {
                        digits = n as usize;
                    }
                }
                "leftJustified" => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    left = self.eval_expr(&x, e.span, "the option of `String`")? != 0.0;
                }
                "format" => match self.value(e, ctx)? {
                    Value::Text(parts) => {
                        let mut text = String::new();
                        for p in parts {
                            match p {
                                MessagePart::Text(t) => text.push_str(&t),
                                MessagePart::Value(..) => {
                                    return Err(Diagnostic::error(
                                        "the format of `String` must be a literal string",
                                        e.span,
                                        "here",
                                    ))
                                }
                            }
                        }
                        printf = Some(text);
                    }
                    other => {
                        return Err(Diagnostic::error(
                            format!(
                                "the format of `String` must be a string, not a {}",
                                other.kind()
                            ),
                            e.span,
                            "here",
                        ))
                    }
                },
                other => {
                    return Err(Diagnostic::error(
                        format!("`String` has no argument `{other}`"),
                        e.span,
                        "here",
                    ))
                }
            }
        }
        let Some(value) = value else {
            return Err(Diagnostic::error("`String` needs a value", span, "here"));
        };
        let (x, ty) = match value {
            Value::Scalar(x, t) => (x, t),
            Value::Text(t) => return Ok(Value::Text(t)),
            other => {
                return Err(Diagnostic::error(
                    format!("`String` of a {} is not supported", other.kind()),
                    span,
                    "here",
                ))
            }
        };
        let kind = match (printf, ty) {
            (Some(p), _) => FormatKind::Printf(p),
            (None, Ty::Integer) => FormatKind::Integer,
            (None, Ty::Boolean) => FormatKind::Boolean,
            (None, Ty::Enum(k)) => FormatKind::Enum(k),
            (None, _) => FormatKind::Real {
                significant_digits: digits,
            },
        };
        Ok(Value::Text(vec![MessagePart::Value(
            x,
            Format {
                kind,
                min_length,
                left_justified: left,
            },
        )]))
    }

    /// `d/dt` of an expression of variables, parameters and time, by the
    /// chain rule: `der(m*v) = m*der(v)` for a parameter `m`.
    pub fn time_derivative(&self, e: &Expr) -> Result<Expr, String> {
        use crate::flat::Variability as Vb;
        let d = |x: &Expr| self.time_derivative(x);
        Ok(match e {
            Expr::Num(_) | Expr::Bool(_) | Expr::Str(_) => Expr::Num(0.0),
            Expr::Time => Expr::Num(1.0),
            Expr::Var(var) => match self.vars[*var].variability {
                Vb::Constant | Vb::Parameter => Expr::Num(0.0),
                _ => Expr::Der(*var),
            },
            Expr::Der(var) => {
                return Err(format!(
                    "`der(der({}))`: derivatives of a higher order are not supported yet",
                    self.vars[*var].name
                ))
            }
            Expr::Unary(UnOp::Neg, a) => v::neg(d(a)?),
            Expr::Unary(UnOp::Plus, a) => d(a)?,
            Expr::Unary(UnOp::Not, _) => Expr::Num(0.0),
            Expr::Binary(op, a, b) => {
                let (da, db) = (d(a)?, d(b)?);
                let (a, b) = ((**a).clone(), (**b).clone());
                match op.scalar() {
                    BinOp::Add => v::binary(BinOp::Add, da, db),
                    BinOp::Sub => v::binary(BinOp::Sub, da, db),
                    BinOp::Mul => v::binary(
                        BinOp::Add,
                        v::binary(BinOp::Mul, da, b.clone()),
                        v::binary(BinOp::Mul, a, db),
                    ),
                    BinOp::Div => {
                        // (da*b - a*db) / b^2
                        let num = v::binary(
                            BinOp::Sub,
                            v::binary(BinOp::Mul, da, b.clone()),
                            v::binary(BinOp::Mul, a, db),
                        );
                        v::binary(BinOp::Div, num, v::binary(BinOp::Mul, b.clone(), b))
                    }
                    BinOp::Pow => {
                        if v::constant(&db) == Some(0.0) {
                            // b * a^(b-1) * da
                            let bm1 = v::binary(BinOp::Sub, b.clone(), Expr::Num(1.0));
                            v::binary(
                                BinOp::Mul,
                                v::binary(BinOp::Mul, b, v::binary(BinOp::Pow, a, bm1)),
                                da,
                            )
                        } else {
                            // a^b * (db*log(a) + b*da/a)
                            let ln = Expr::Builtin(Builtin::Log, vec![a.clone()]);
                            let inner = v::binary(
                                BinOp::Add,
                                v::binary(BinOp::Mul, db, ln),
                                v::binary(
                                    BinOp::Div,
                                    v::binary(BinOp::Mul, b.clone(), da),
                                    a.clone(),
                                ),
                            );
                            v::binary(BinOp::Mul, v::binary(BinOp::Pow, a, b), inner)
                        }
                    }
                    _ => Expr::Num(0.0),
                }
            }
            Expr::If(branches, other) => {
                let mut bs = Vec::new();
                for (c, x) in branches {
                    bs.push((c.clone(), d(x)?));
                }
                Expr::If(bs, Box::new(d(other)?))
            }
            Expr::Builtin(b, args) => {
                let b = *b;
                let x = &args[0];
                let dx = d(x)?;
                let f = |b: Builtin, a: &Expr| Expr::Builtin(b, vec![a.clone()]);
                let mul = |a: Expr, b: Expr| v::binary(BinOp::Mul, a, b);
                let div = |a: Expr, b: Expr| v::binary(BinOp::Div, a, b);
                match b {
                    Builtin::NoEvent => Expr::Builtin(Builtin::NoEvent, vec![dx]),
                    Builtin::Smooth => {
                        let inner = d(&args[1])?;
                        let n = v::binary(BinOp::Sub, args[0].clone(), Expr::Num(1.0));
                        Expr::Builtin(Builtin::Smooth, vec![n, inner])
                    }
                    Builtin::Abs => mul(f(Builtin::Sign, x), dx),
                    Builtin::Sign => Expr::Num(0.0),
                    Builtin::Sqrt => div(dx, mul(Expr::Num(2.0), f(Builtin::Sqrt, x))),
                    Builtin::Exp => mul(f(Builtin::Exp, x), dx),
                    Builtin::Log => div(dx, x.clone()),
                    Builtin::Log10 => div(dx, mul(x.clone(), Expr::Num(std::f64::consts::LN_10))),
                    Builtin::Sin => mul(f(Builtin::Cos, x), dx),
                    Builtin::Cos => v::neg(mul(f(Builtin::Sin, x), dx)),
                    Builtin::Tan => {
                        let c = f(Builtin::Cos, x);
                        div(dx, mul(c.clone(), c))
                    }
                    Builtin::Asin | Builtin::Acos => {
                        let s = f(
                            Builtin::Sqrt,
                            &v::binary(BinOp::Sub, Expr::Num(1.0), mul(x.clone(), x.clone())),
                        );
                        let q = div(dx, s);
                        if b == Builtin::Asin {
                            q
                        } else {
                            v::neg(q)
                        }
                    }
                    Builtin::Atan => div(
                        dx,
                        v::binary(BinOp::Add, Expr::Num(1.0), mul(x.clone(), x.clone())),
                    ),
                    Builtin::Sinh => mul(f(Builtin::Cosh, x), dx),
                    Builtin::Cosh => mul(f(Builtin::Sinh, x), dx),
                    Builtin::Tanh => {
                        let t = f(Builtin::Tanh, x);
                        mul(v::binary(BinOp::Sub, Expr::Num(1.0), mul(t.clone(), t)), dx)
                    }
                    Builtin::Min | Builtin::Max => {
                        let y = &args[1];
                        let dy = d(y)?;
                        let op = if b == Builtin::Min {
                            BinOp::Lt
                        } else {
                            BinOp::Gt
                        };
                        Expr::If(
                            vec![(Expr::bin(op, x.clone(), y.clone()), dx)],
                            Box::new(dy),
                        )
                    }
                    Builtin::Atan2 => {
                        // d atan2(y, x) = (x dy - y dx) / (x^2 + y^2), args (y, x)
                        let (yy, xx) = (&args[0], &args[1]);
                        let (dy, dxx) = (dx, d(xx)?);
                        let num = v::binary(BinOp::Sub, mul(xx.clone(), dy), mul(yy.clone(), dxx));
                        let den = v::binary(
                            BinOp::Add,
                            mul(xx.clone(), xx.clone()),
                            mul(yy.clone(), yy.clone()),
                        );
                        div(num, den)
                    }
                }
            }
        })
    }
}

fn unop_text(op: UnOp) -> &'static str {
    match op {
        UnOp::Neg => "-",
        UnOp::Plus => "+",
        UnOp::Not => "not",
    }
}

/// `r.a.b` of a local value: the fields of records.
fn project_fields(
    mut val: Value,
    rest: &[ast::RefPart],
    r: &ast::ComponentRef,
) -> Result<Value, Diagnostic> {
    for p in rest {
        val = match val.field(&p.name.name) {
            Some(f) => f.clone(),
            None => {
                return Err(Diagnostic::error(
                    format!("`{}` has no field `{}`", r.dotted(), p.name.name),
                    p.name.span,
                    "unknown field",
                ))
            }
        };
    }
    Ok(val)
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
