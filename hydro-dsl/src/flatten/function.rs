//! Calls of user functions and record constructors.
//!
//! A call is inlined: its algorithm is executed symbolically, each
//! variable's value being an expression of the call's arguments. A
//! statement runs under a *guard*, the condition under which control
//! reaches it: an assignment under a guard that is not known to hold
//! becomes `if guard then new else old`, `return` and `break` add to the
//! conditions that end the function or the loop. So an `if` without
//! `else`, a branch that returns early, and a loop whose bounds are known
//! when the model is translated all inline exactly. A `while` loop whose
//! condition depends on the inputs cannot be unrolled and is reported.

use std::rc::Rc;

use crate::ast::{self, Causality, ClassBody, Element, Section, StatementKind};
use crate::diagnostic::Diagnostic;
use crate::flat::{AssertLevel, CheckKind, Expr, MessagePart, Origin, OriginKind};
use crate::library::ClassId;
use crate::source::Span;

use super::expr::{Ctx, Locals};
use super::scope::{Found, FrameId, Scope};
use super::value::{self as v, Record, Ty, Value};
use super::Flattener;

/// Most iterations of one loop while inlining.
const MAX_ITERATIONS: usize = 100_000;
/// Most iterations of a while loop whose condition depends on the inputs:
/// unrolled this far, with a run-time check that it was enough.
const MAX_OPEN_ITERATIONS: usize = 200;
/// Deepest nesting of inlined calls.
const MAX_CALL_DEPTH: usize = 32;

/// A component of a function or a record, with the frame of the class
/// that declares it.
struct Decl<'a> {
    clause: &'a ast::ComponentClause,
    decl: &'a ast::ComponentDecl,
    frame: FrameId,
}

/// The components and algorithms of a function (its own and its bases').
struct Body<'a> {
    inputs: Vec<Decl<'a>>,
    outputs: Vec<Decl<'a>>,
    locals: Vec<Decl<'a>>,
    algorithm: Vec<(&'a ast::Statement, FrameId)>,
    external: Option<&'a ast::External>,
}

/// The state of a symbolic execution.
#[derive(Clone)]
struct Exec {
    env: Locals,
    /// True once a `return` has been reached.
    ret: Expr,
    /// True once a `break` of each enclosing loop has been reached.
    brk: Vec<Expr>,
    depth: usize,
    /// The function, for messages and the names of auxiliary variables.
    fname: String,
}

impl Exec {
    /// Where control reaches the next statement of this execution (the
    /// branches of an if-statement run as executions of their own).
    fn live(&self) -> Expr {
        let mut g = v::not(self.ret.clone());
        for b in &self.brk {
            g = v::and(g, v::not(b.clone()));
        }
        g
    }

    /// Where control reaches the next statement, given the conditions of
    /// the if-statements around it (`path`): for assertions.
    fn guard(&self, path: &Expr) -> Expr {
        v::and(path.clone(), self.live())
    }

    /// Merge the executions of the branches of an if-statement: each
    /// variable (and the return and break conditions) becomes `if c1 then
    /// its value in branch 1 elseif c2 then … else its value in the else
    /// branch`.
    fn merge(&mut self, branches: Vec<(Expr, Exec)>, other: Exec) -> Result<(), String> {
        let mut names: Vec<String> = other.env.vars.iter().map(|(n, _)| n.clone()).collect();
        for (_, b) in &branches {
            for (n, _) in &b.env.vars {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
        let get = |x: &Exec, n: &str| x.env.get(n).cloned().unwrap_or(Value::Unassigned);
        for n in names {
            let mut acc = get(&other, &n);
            for (c, b) in branches.iter().rev() {
                acc = v::select_value(c, get(b, &n), acc)?;
            }
            self.env.set(&n, acc);
        }
        let mut ret = other.ret.clone();
        for (c, b) in branches.iter().rev() {
            ret = v::select(c.clone(), b.ret.clone(), ret);
        }
        self.ret = ret;
        for k in 0..self.brk.len() {
            let mut acc = other.brk[k].clone();
            for (c, b) in branches.iter().rev() {
                acc = v::select(c.clone(), b.brk[k].clone(), acc);
            }
            self.brk[k] = acc;
        }
        Ok(())
    }
}

impl<'a> Flattener<'a> {
    /// The components of class `id` and its bases, in order.
    fn body_of(
        &mut self,
        id: ClassId,
        parent: Option<FrameId>,
        out: &mut Body<'a>,
        seen: &mut Vec<ClassId>,
    ) {
        if seen.contains(&id) {
            return;
        }
        seen.push(id);
        let lib = self.lib;
        let frame = self.frame(id, None, parent);
        let ClassBody::Long {
            sections, external, ..
        } = &lib.class(id).def.body
        else {
            return;
        };
        if let Some(x) = external {
            out.external = Some(x);
        }
        for s in sections {
            match s {
                Section::Elements { elements, .. } => {
                    for e in elements {
                        match e {
                            Element::Extends(x) => {
                                if let Some(b) = self.lookup_base(frame, &x.base) {
                                    if let Some((bid, bparent)) = self.long_class_of(b) {
                                        self.body_of(bid, bparent, out, seen);
                                    }
                                }
                            }
                            Element::Component(c) => {
                                for d in &c.components {
                                    let decl = Decl {
                                        clause: c,
                                        decl: d,
                                        frame,
                                    };
                                    match c.causality {
                                        Some(Causality::Input) => out.inputs.push(decl),
                                        Some(Causality::Output) => out.outputs.push(decl),
                                        None => out.locals.push(decl),
                                    }
                                }
                            }
                            _ => {}
                        }
                    }
                }
                Section::Algorithm {
                    statements,
                    initial: false,
                    ..
                } => {
                    out.algorithm.extend(statements.iter().map(|s| (s, frame)));
                }
                _ => {}
            }
        }
    }

    /// Inline a call of function `found`; returns the values of its outputs.
    pub fn call_function(
        &mut self,
        found: Found<'a>,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Vec<Value>, Diagnostic> {
        let fname = self.name_of(&found);
        if ctx.depth > MAX_CALL_DEPTH {
            return Err(Diagnostic::error(
                format!("calls of `{fname}` are nested too deeply (recursion?)"),
                span,
                "here",
            ));
        }
        let Some((id, parent)) = self.long_class_of(found) else {
            return Err(Diagnostic::error(
                format!("the function `{fname}` has no body"),
                span,
                "called here",
            ));
        };
        let fname = self.lib.class(id).full_name.clone();
        let mut body = Body {
            inputs: Vec::new(),
            outputs: Vec::new(),
            locals: Vec::new(),
            algorithm: Vec::new(),
            external: None,
        };
        self.body_of(id, parent, &mut body, &mut Vec::new());
        let fframe = self.frame(id, None, parent);
        // The arguments, in the caller's context.
        let mut env = Locals::default();
        let mut positional = 0;
        for a in args {
            match a {
                ast::Arg::Positional(e) => {
                    let Some(inp) = body.inputs.get(positional) else {
                        return Err(Diagnostic::error(
                            format!("too many arguments for `{fname}`"),
                            e.span,
                            "extra argument",
                        ));
                    };
                    let name = inp.decl.name.name.clone();
                    let val = self.value(e, ctx)?;
                    env.set(&name, val);
                    positional += 1;
                }
                ast::Arg::Named(n, e) => {
                    if !body.inputs.iter().any(|i| i.decl.name.name == n.name) {
                        return Err(Diagnostic::error(
                            format!("`{fname}` has no input `{}`", n.name),
                            n.span,
                            "unknown argument",
                        ));
                    }
                    let val = self.value(e, ctx)?;
                    env.set(&n.name, val);
                }
            }
        }
        let fctx_depth = ctx.depth + 1;
        // Defaults of the inputs not given, then the initial values of the
        // outputs and locals, in the function's own context.
        for inp in &body.inputs {
            let name = &inp.decl.name.name;
            if env.get(name).is_some() {
                continue;
            }
            let default = inp
                .decl
                .modification
                .as_ref()
                .and_then(|m| m.binding.as_ref());
            match default {
                Some(d) => {
                    let fctx = Ctx {
                        scope: Scope {
                            node: None,
                            frame: inp.frame,
                        },
                        locals: Some(&env),
                        depth: fctx_depth,
                    };
                    let val = self.value(d, &fctx)?;
                    env.set(name, val);
                }
                None => {
                    return Err(Diagnostic::error(
                        format!("the call of `{fname}` gives no value for the input `{name}`"),
                        span,
                        "in this call",
                    ))
                }
            }
        }
        if let Some(x) = body.external {
            return self.external_call(&fname, x, &body, &env, span, fframe);
        }
        for d in body.outputs.iter().chain(&body.locals) {
            let val = self.initial_local(d, &env, fctx_depth)?;
            env.set(&d.decl.name.name, val);
        }
        let mut ex = Exec {
            env,
            ret: Expr::Bool(false),
            brk: Vec::new(),
            depth: fctx_depth,
            fname: fname.clone(),
        };
        let stmts: Vec<(&'a ast::Statement, FrameId)> = body.algorithm;
        for (st, frame) in stmts {
            self.statement(st, frame, &Expr::Bool(true), &mut ex)?;
        }
        // Relations in a function generate no events (Modelica §12.7.4),
        // unless its annotation says GenerateEvents = true.
        let events = generates_events(self.lib.class(id));
        let mut outs = Vec::new();
        for o in &body.outputs {
            let name = &o.decl.name.name;
            match ex.env.get(name) {
                Some(Value::Unassigned) | None => {
                    return Err(Diagnostic::error(
                        format!("`{fname}` does not assign its output `{name}`"),
                        o.decl.name.span,
                        "never assigned",
                    ))
                }
                Some(val) if events => outs.push(val.clone()),
                Some(val) => outs.push(without_events(val.clone())),
            }
        }
        Ok(outs)
    }

    /// The value a function variable starts with: its binding, a record
    /// of its fields' defaults, or unassigned.
    fn initial_local(
        &mut self,
        d: &Decl<'a>,
        env: &Locals,
        depth: usize,
    ) -> Result<Value, Diagnostic> {
        if !d.clause.dims.is_empty() || !d.decl.dims.is_empty() {
            return Err(super::expr::arrays_not_supported(d.decl.name.span));
        }
        let fctx = Ctx {
            scope: Scope {
                node: None,
                frame: d.frame,
            },
            locals: Some(env),
            depth,
        };
        if let Some(b) = d
            .decl
            .modification
            .as_ref()
            .and_then(|m| m.binding.as_ref())
        {
            return self.value(b, &fctx);
        }
        // a record variable starts with its fields' defaults
        let tname = d.clause.type_name.dotted();
        if matches!(tname.as_str(), "Real" | "Integer" | "Boolean" | "String") {
            return Ok(Value::Unassigned);
        }
        if let Some(found) = self.lookup_class(d.frame, &d.clause.type_name) {
            if self.kind_of(&found) == ast::ClassKind::Record {
                return self.record_constructor(found, &[], d.decl.name.span, &fctx);
            }
        }
        Ok(Value::Unassigned)
    }

    /// `external "builtin"` functions (as `Modelica.Math.sin` is) are
    /// hydro's built-ins; other external functions are not supported.
    fn external_call(
        &mut self,
        fname: &str,
        x: &'a ast::External,
        body: &Body<'a>,
        env: &Locals,
        span: Span,
        _frame: FrameId,
    ) -> Result<Vec<Value>, Diagnostic> {
        let builtin = x.language.as_ref().is_some_and(|l| l.value == "builtin");
        if !builtin {
            return Err(Diagnostic::error(
                format!(
                    "`{fname}` is an external function: external functions are not supported yet"
                ),
                span,
                "called here",
            ));
        }
        let short = fname.rsplit('.').next().unwrap_or(fname);
        let name = x.call.as_ref().map_or(short, |c| c.name.name.as_str());
        let args: Vec<Expr> = body
            .inputs
            .iter()
            .filter_map(|i| env.get(&i.decl.name.name).and_then(|v| v.scalar().cloned()))
            .collect();
        let Some(b) = crate::flat::Builtin::from_name(name) else {
            return Err(Diagnostic::error(
                format!("`{fname}` calls the built-in `{name}`, which hydro does not have"),
                span,
                "called here",
            ));
        };
        if args.len() != b.arity() {
            return Err(Diagnostic::error(
                format!(
                    "`{fname}`: the built-in `{name}` takes {} argument(s)",
                    b.arity()
                ),
                span,
                "called here",
            ));
        }
        Ok(vec![Value::real(Expr::Builtin(b, args))])
    }

    /// A record constructor `R(a = 1, b = 2)`: the fields given, the others
    /// from their defaults (which may read the fields before them).
    pub fn record_constructor(
        &mut self,
        found: Found<'a>,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let Some((id, parent)) = self.long_class_of(found) else {
            return Err(Diagnostic::error("a record without body", span, "here"));
        };
        let rname = self.lib.class(id).full_name.clone();
        let mut body = Body {
            inputs: Vec::new(),
            outputs: Vec::new(),
            locals: Vec::new(),
            algorithm: Vec::new(),
            external: None,
        };
        self.body_of(id, parent, &mut body, &mut Vec::new());
        // (a record's components have no causality: they are all "locals")
        let fields: Vec<Decl<'a>> = body.locals;
        let mut env = Locals::default();
        let mut positional = 0;
        for a in args {
            match a {
                ast::Arg::Positional(e) => {
                    let Some(f) = fields.get(positional) else {
                        return Err(Diagnostic::error(
                            format!("too many arguments for the record `{rname}`"),
                            e.span,
                            "extra argument",
                        ));
                    };
                    let val = self.value(e, ctx)?;
                    env.set(&f.decl.name.name, val);
                    positional += 1;
                }
                ast::Arg::Named(n, e) => {
                    if !fields.iter().any(|f| f.decl.name.name == n.name) {
                        return Err(Diagnostic::error(
                            format!("the record `{rname}` has no field `{}`", n.name),
                            n.span,
                            "unknown field",
                        ));
                    }
                    let val = self.value(e, ctx)?;
                    env.set(&n.name, val);
                }
            }
        }
        let mut out = Vec::new();
        for f in &fields {
            let name = f.decl.name.name.clone();
            let val = match env.get(&name) {
                Some(v) => v.clone(),
                None => {
                    let val = self.initial_local(f, &env, ctx.depth + 1)?;
                    env.set(&name, val.clone());
                    val
                }
            };
            out.push((name, val));
        }
        Ok(Value::Record(Rc::new(Record {
            class: id,
            fields: out,
        })))
    }

    // ------------------------------------------------------------ statements

    fn statement(
        &mut self,
        st: &'a ast::Statement,
        frame: FrameId,
        path: &Expr,
        ex: &mut Exec,
    ) -> Result<(), Diagnostic> {
        // assignments need only where this execution is live; assertions
        // also the conditions of the branches they are in
        let guard = ex.live();
        if v::truth(&ex.guard(path)) == Some(false) {
            return Ok(());
        }
        let scope = Scope { node: None, frame };
        match &st.kind {
            StatementKind::Assign { target, value } => {
                let val = {
                    let ctx = Ctx {
                        scope,
                        locals: Some(&ex.env),
                        depth: ex.depth,
                    };
                    self.value(value, &ctx)?
                };
                self.assign(target, val, &guard, ex)?;
            }
            StatementKind::AssignTuple {
                targets,
                func,
                args,
            } => {
                let outs = {
                    let ctx = Ctx {
                        scope,
                        locals: Some(&ex.env),
                        depth: ex.depth,
                    };
                    let Some(found) = self.lookup_class(frame, func) else {
                        return Err(Diagnostic::error(
                            format!("unknown function `{}`", func.dotted()),
                            func.span,
                            "not found",
                        ));
                    };
                    self.call_function(found, args, st.span, &ctx)?
                };
                if targets.len() > outs.len() {
                    return Err(Diagnostic::error(
                        format!(
                            "`{}` has {} output(s), {} assigned",
                            func.dotted(),
                            outs.len(),
                            targets.len()
                        ),
                        st.span,
                        "here",
                    ));
                }
                for (t, val) in targets.iter().zip(outs) {
                    if let Some(t) = t {
                        self.assign(t, val, &guard, ex)?;
                    }
                }
            }
            StatementKind::If { branches, else_ } => {
                // The conditions read the variables as before the statement;
                // each branch runs on its own copy, then they merge.
                let mut taken = Expr::Bool(false);
                let mut runs: Vec<(Expr, Exec)> = Vec::new();
                let mut other = None;
                for (c, body) in branches {
                    let cond = {
                        let ctx = Ctx {
                            scope,
                            locals: Some(&ex.env),
                            depth: ex.depth,
                        };
                        self.scalar_value(c, &ctx)?.0
                    };
                    match v::truth(&cond) {
                        Some(false) => continue,
                        known => {
                            let p =
                                v::and(path.clone(), v::and(v::not(taken.clone()), cond.clone()));
                            let mut run = ex.clone();
                            for s in body {
                                self.statement(s, frame, &p, &mut run)?;
                            }
                            if known == Some(true) {
                                other = Some(run);
                                break;
                            }
                            runs.push((cond.clone(), run));
                            taken = v::or(taken, cond);
                        }
                    }
                }
                let other = match other {
                    Some(o) => o,
                    None => {
                        let mut run = ex.clone();
                        if let Some(body) = else_ {
                            let p = v::and(path.clone(), v::not(taken));
                            for s in body {
                                self.statement(s, frame, &p, &mut run)?;
                            }
                        }
                        run
                    }
                };
                ex.merge(runs, other)
                    .map_err(|m| Diagnostic::error(m, st.span, "in this if-statement"))?;
            }
            StatementKind::For { indices, body } => {
                self.for_loop(indices, body, frame, path, ex, st.span)?;
            }
            StatementKind::While { condition, body } => {
                ex.brk.push(Expr::Bool(false));
                let mut n = 0usize;
                loop {
                    let cond = {
                        let ctx = Ctx {
                            scope,
                            locals: Some(&ex.env),
                            depth: ex.depth,
                        };
                        self.scalar_value(condition, &ctx)?.0
                    };
                    if v::truth(&ex.guard(path)) == Some(false) {
                        break;
                    }
                    // a condition of parameters is decided now (they become
                    // structural), as a loop range is
                    let known = match v::truth(&cond) {
                        Some(t) => Some(t),
                        None if self.is_parameter_expr(&cond) => Some(
                            self.eval_expr(&cond, condition.span, "the condition of a while loop")?
                                != 0.0,
                        ),
                        None => None,
                    };
                    match known {
                        Some(false) => break,
                        Some(true) => {}
                        None => {
                            // the number of iterations depends on the inputs
                            let r =
                                self.open_while(condition, body, frame, path, cond, ex, st.span);
                            ex.brk.pop();
                            return r;
                        }
                    }
                    n += 1;
                    if n > MAX_ITERATIONS {
                        ex.brk.pop();
                        return Err(Diagnostic::error(
                            format!("this while loop runs more than {MAX_ITERATIONS} times"),
                            st.span,
                            "does it end?",
                        ));
                    }
                    for s in body {
                        self.statement(s, frame, path, ex)?;
                    }
                }
                ex.brk.pop();
            }
            StatementKind::Return => {
                ex.ret = v::or(ex.ret.clone(), guard);
            }
            StatementKind::Break => match ex.brk.last_mut() {
                Some(b) => *b = v::or(b.clone(), guard),
                None => return Err(Diagnostic::error("`break` outside a loop", st.span, "here")),
            },
            StatementKind::Call { func, args } => {
                if func.dotted() == "assert" {
                    let ctx = Ctx {
                        scope,
                        locals: Some(&ex.env),
                        depth: ex.depth,
                    };
                    let reached = ex.guard(path);
                    self.assertion(args, st.span, &ctx, &reached, "")?;
                    return Ok(());
                }
                let Some(found) = self.lookup_class(frame, func) else {
                    return Err(Diagnostic::error(
                        format!(
                            "the function `{}` is not supported in an algorithm",
                            func.dotted()
                        ),
                        func.span,
                        "not supported yet",
                    ));
                };
                // a function called for its assertions
                let ctx = Ctx {
                    scope,
                    locals: Some(&ex.env),
                    depth: ex.depth,
                };
                self.call_function(found, args, st.span, &ctx)?;
            }
            StatementKind::When { .. } => {
                return Err(Diagnostic::error(
                    "when-statements are not allowed in functions",
                    st.span,
                    "here",
                ))
            }
        }
        Ok(())
    }

    /// A while loop whose condition (`cond`, now) depends on the inputs:
    /// unrolled under the condition that it still runs, each iteration's
    /// values kept in auxiliary variables (so that the expressions grow
    /// with the iterations, not exponentially), up to
    /// [`MAX_OPEN_ITERATIONS`]; a run-time check stops a run that would
    /// need more. The conditions are evaluated as they stand (no events),
    /// as relations in functions are.
    #[allow(clippy::too_many_arguments)]
    fn open_while(
        &mut self,
        condition: &'a ast::Expr,
        body: &'a [ast::Statement],
        frame: FrameId,
        path: &Expr,
        mut cond: Expr,
        ex: &mut Exec,
        span: Span,
    ) -> Result<(), Diagnostic> {
        let scope = Scope { node: None, frame };
        let mut running = v::and(ex.live(), no_event(cond.clone()));
        let mut iteration = 0usize;
        loop {
            if v::truth(&running) == Some(false) {
                return Ok(());
            }
            if iteration == MAX_OPEN_ITERATIONS {
                break;
            }
            iteration += 1;
            let before = ex.env.clone();
            let mut run = ex.clone();
            let p = v::and(path.clone(), running.clone());
            for s in body {
                self.statement(s, frame, &p, &mut run)?;
            }
            let other = ex.clone();
            ex.merge(vec![(running.clone(), run)], other)
                .map_err(|m| Diagnostic::error(m, span, "in this while loop"))?;
            self.keep_in_auxiliaries(ex, &before, iteration, span);
            cond = {
                let ctx = Ctx {
                    scope,
                    locals: Some(&ex.env),
                    depth: ex.depth,
                };
                self.scalar_value(condition, &ctx)?.0
            };
            running = v::and(running, v::and(ex.live(), no_event(cond.clone())));
        }
        // still running after the last unrolled iteration: a run needing
        // more is stopped
        let location = self.lib.sources.location(span);
        self.asserts.push(crate::flat::Assert {
            condition: no_event(v::not(running)),
            message: vec![MessagePart::Text(format!(
                "the while loop of `{}` needs more than {MAX_OPEN_ITERATIONS} iterations here (hydro unrolls it that far)",
                ex.fname
            ))],
            level: AssertLevel::Error,
            kind: CheckKind::Assert,
            origin: Origin {
                kind: OriginKind::Equation,
                component: String::new(),
                span,
            },
            location,
        });
        Ok(())
    }

    /// The values that changed since `before` kept in auxiliary variables
    /// (each used from then on by name, not by copying its expression).
    fn keep_in_auxiliaries(
        &mut self,
        ex: &mut Exec,
        before: &Locals,
        iteration: usize,
        span: Span,
    ) {
        let names: Vec<String> = ex.env.vars.iter().map(|(n, _)| n.clone()).collect();
        for n in names {
            let Some(val) = ex.env.get(&n).cloned() else {
                continue;
            };
            if before.get(&n) == Some(&val) {
                continue;
            }
            let kept = self.auxiliary_value(val, &format!("${}.{n}.{iteration}", ex.fname), span);
            ex.env.set(&n, kept);
        }
    }

    fn auxiliary_value(&mut self, val: Value, name: &str, span: Span) -> Value {
        match val {
            Value::Scalar(e, ty) if !matches!(e, Expr::Var(_) | Expr::Num(_) | Expr::Bool(_)) => {
                Value::Scalar(self.auxiliary(name, e, ty, span), ty)
            }
            Value::Record(r) => {
                let mut rec = (*r).clone();
                for (f, x) in rec.fields.iter_mut() {
                    let old = std::mem::replace(x, Value::Unassigned);
                    *x = self.auxiliary_value(old, &format!("{name}.{f}"), span);
                }
                Value::Record(Rc::new(rec))
            }
            other => other,
        }
    }

    fn for_loop(
        &mut self,
        indices: &'a [ast::ForIndex],
        body: &'a [ast::Statement],
        frame: FrameId,
        path: &Expr,
        ex: &mut Exec,
        span: Span,
    ) -> Result<(), Diagnostic> {
        let [idx] = indices else {
            return Err(Diagnostic::error(
                "a for loop over several iterators is not supported yet: nest the loops",
                span,
                "here",
            ));
        };
        let Some(range) = &idx.range else {
            return Err(Diagnostic::error(
                "a for loop needs its range (`for i in 1:n loop`)",
                span,
                "here",
            ));
        };
        let values = {
            let ctx = Ctx {
                scope: Scope { node: None, frame },
                locals: Some(&ex.env),
                depth: ex.depth,
            };
            self.range_values(range, &ctx)?
        };
        if values.len() > MAX_ITERATIONS {
            return Err(Diagnostic::error(
                format!(
                    "this loop runs {} times, more than {MAX_ITERATIONS}",
                    values.len()
                ),
                span,
                "here",
            ));
        }
        let name = idx.name.name.clone();
        let saved = ex.env.get(&name).cloned();
        ex.brk.push(Expr::Bool(false));
        for k in values {
            if v::truth(&ex.guard(path)) == Some(false) {
                break;
            }
            ex.env.set(&name, Value::num(k, Ty::Integer));
            for s in body {
                self.statement(s, frame, path, ex)?;
            }
        }
        ex.brk.pop();
        match saved {
            Some(val) => ex.env.set(&name, val),
            None => ex.env.set(&name, Value::Unassigned),
        }
        Ok(())
    }

    /// The values of a range `a:b` or `a:step:b` known now.
    pub fn range_values(
        &mut self,
        range: &'a ast::Expr,
        ctx: &Ctx<'_>,
    ) -> Result<Vec<f64>, Diagnostic> {
        let ast::ExprKind::Range { start, step, stop } = &range.kind else {
            return Err(super::expr::arrays_not_supported(range.span));
        };
        let mut known = |e: &'a ast::Expr| -> Result<f64, Diagnostic> {
            let (x, _) = self.scalar_value(e, ctx)?;
            self.eval_expr(&x, e.span, "the range of a loop")
        };
        let a = known(start)?;
        let s = match step {
            Some(s) => known(s)?,
            None => 1.0,
        };
        let b = known(stop)?;
        if s == 0.0 || !s.is_finite() || !a.is_finite() || !b.is_finite() {
            return Err(Diagnostic::error(
                format!("the range {a}:{s}:{b} has no finite number of values"),
                range.span,
                "here",
            ));
        }
        let n = ((b - a) / s + 1e-9).floor();
        if n < 0.0 {
            return Ok(Vec::new());
        }
        if n > MAX_ITERATIONS as f64 {
            return Err(Diagnostic::error(
                format!("the range {a}:{s}:{b} has more than {MAX_ITERATIONS} values"),
                range.span,
                "here",
            ));
        }
        Ok((0..=(n as usize)).map(|k| a + s * k as f64).collect())
    }

    /// `target := value` under `guard`.
    fn assign(
        &mut self,
        target: &'a ast::ComponentRef,
        val: Value,
        guard: &Expr,
        ex: &mut Exec,
    ) -> Result<(), Diagnostic> {
        if target.parts.iter().any(|p| !p.subscripts.is_empty()) {
            return Err(super::expr::arrays_not_supported(target.span));
        }
        let head = &target.parts[0].name.name;
        let Some(old) = ex.env.get(head).cloned() else {
            return Err(Diagnostic::error(
                format!("`{head}` is not a variable of this function"),
                target.span,
                "assigned here",
            )
            .with_help("declare it as an output or a protected variable of the function"));
        };
        let new = if target.parts.len() == 1 {
            val
        } else {
            set_field(&old, &target.parts[1..], val, target)?
        };
        let merged = v::select_value(guard, new, old)
            .map_err(|m| Diagnostic::error(m, target.span, "assigned here"))?;
        ex.env.set(head, merged);
        Ok(())
    }

    /// `assert(condition, message, level)`, holding where `guard` does not
    /// (a function's assertion applies only where control reaches it).
    pub fn assertion(
        &mut self,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
        guard: &Expr,
        component: &str,
    ) -> Result<(), Diagnostic> {
        let mut cond = None;
        let mut message = None;
        let mut level = None;
        for (k, a) in args.iter().enumerate() {
            let (key, e) = match a {
                ast::Arg::Positional(e) => (
                    ["condition", "message", "level"]
                        .get(k)
                        .copied()
                        .unwrap_or(""),
                    e,
                ),
                ast::Arg::Named(n, e) => (n.name.as_str(), e),
            };
            match key {
                "condition" => cond = Some(self.scalar_value(e, ctx)?.0),
                "message" => message = Some((self.value(e, ctx)?, e.span)),
                "level" => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    level = Some(self.eval_expr(&x, e.span, "the level of an assertion")?);
                }
                _ => {
                    return Err(Diagnostic::error(
                        "`assert(condition, message, level)` takes three arguments",
                        e.span,
                        "extra argument",
                    ))
                }
            }
        }
        let Some(cond) = cond else {
            return Err(Diagnostic::error(
                "`assert` needs a condition",
                span,
                "here",
            ));
        };
        let parts: Vec<MessagePart> = match message {
            Some((Value::Text(t), _)) => t,
            Some((other, s)) => {
                return Err(Diagnostic::error(
                    format!(
                        "the message of an assertion must be a string, not a {}",
                        other.kind()
                    ),
                    s,
                    "here",
                ))
            }
            None => return Err(Diagnostic::error("`assert` needs a message", span, "here")),
        };
        // AssertionLevel.warning is 1, AssertionLevel.error 2 (the default)
        let level = match level {
            Some(1.0) => AssertLevel::Warning,
            _ => AssertLevel::Error,
        };
        let condition = v::or(v::not(guard.clone()), cond);
        if v::truth(&condition) == Some(true) {
            return Ok(());
        }
        let location = self.lib.sources.location(span);
        self.asserts.push(crate::flat::Assert {
            condition,
            message: parts,
            level,
            kind: CheckKind::Assert,
            origin: Origin {
                kind: OriginKind::Equation,
                component: component.to_string(),
                span,
            },
            location,
        });
        Ok(())
    }
}

/// `annotation(GenerateEvents = true)` of a function.
fn generates_events(info: &crate::library::ClassInfo) -> bool {
    let ClassBody::Long { annotations, .. } = &info.def.body else {
        return false;
    };
    annotations.iter().flat_map(|a| &a.args).any(|a| {
        a.name.dotted() == "GenerateEvents"
            && a.modification
                .as_ref()
                .and_then(|m| m.binding.as_ref())
                .is_some_and(|b| matches!(b.kind, ast::ExprKind::Bool(true)))
    })
}

/// A value whose relations are evaluated as they stand (`noEvent`).
fn without_events(val: Value) -> Value {
    match val {
        Value::Scalar(e, t) if has_event_source(&e) => Value::Scalar(no_event(e), t),
        Value::Record(r) => {
            let mut rec = (*r).clone();
            for (_, x) in rec.fields.iter_mut() {
                let old = std::mem::replace(x, Value::Unassigned);
                *x = without_events(old);
            }
            Value::Record(Rc::new(rec))
        }
        other => other,
    }
}

/// Whether `e` holds something that would generate an event: a relation,
/// `abs`, `sign`, `min` or `max` outside `noEvent`.
fn has_event_source(e: &Expr) -> bool {
    use crate::flat::Builtin as B;
    match e {
        Expr::Builtin(B::NoEvent, _) => false,
        Expr::Builtin(B::Abs | B::Sign | B::Min | B::Max, _) => true,
        Expr::Binary(op, a, b) => {
            matches!(
                op,
                ast::BinOp::Lt | ast::BinOp::Le | ast::BinOp::Gt | ast::BinOp::Ge
            ) || has_event_source(a)
                || has_event_source(b)
        }
        Expr::Unary(_, a) => has_event_source(a),
        Expr::If(bs, o) => {
            bs.iter()
                .any(|(c, x)| has_event_source(c) || has_event_source(x))
                || has_event_source(o)
        }
        Expr::Builtin(_, args) => args.iter().any(has_event_source),
        _ => false,
    }
}

fn no_event(e: Expr) -> Expr {
    match v::truth(&e) {
        Some(_) => e,
        None => Expr::Builtin(crate::flat::Builtin::NoEvent, vec![e]),
    }
}

/// `r.a.b := x` in a record value.
fn set_field(
    old: &Value,
    rest: &[ast::RefPart],
    val: Value,
    target: &ast::ComponentRef,
) -> Result<Value, Diagnostic> {
    let Some((first, more)) = rest.split_first() else {
        return Ok(val);
    };
    let Value::Record(r) = old else {
        return Err(Diagnostic::error(
            format!(
                "`{}`: only the fields of a record can be assigned",
                target.dotted()
            ),
            target.span,
            "here",
        ));
    };
    let mut rec = (**r).clone();
    let Some(slot) = rec.fields.iter_mut().find(|f| f.0 == first.name.name) else {
        return Err(Diagnostic::error(
            format!("`{}` has no field `{}`", target.dotted(), first.name.name),
            first.name.span,
            "unknown field",
        ));
    };
    slot.1 = set_field(&slot.1, more, val, target)?;
    Ok(Value::Record(Rc::new(rec)))
}
