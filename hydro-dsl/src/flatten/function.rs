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

use super::array::Sub;
use super::expr::{Ctx, Locals, SubValue};
use super::scope::{Found, FrameId, Scope};
use super::value::{self as v, Record, Value};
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
pub(super) struct Exec {
    pub(super) env: Locals,
    /// True once a `return` has been reached.
    ret: Expr,
    /// True once a `break` of each enclosing loop has been reached.
    brk: Vec<Expr>,
    depth: usize,
    /// The function, for messages and the names of auxiliary variables.
    fname: String,
    /// The instance whose algorithm section this is (`None` in a
    /// function): the names of the model resolve in it, and when-statements
    /// and `terminate` are allowed.
    node: Option<super::NodeId>,
}

impl Exec {
    /// The scope of a statement of this execution in `frame`.
    fn scope(&self, frame: FrameId) -> Scope {
        Scope {
            node: self.node,
            frame,
        }
    }

    /// The context of a statement of this execution in `scope`: its
    /// variables as locals.
    fn ctx(&self, scope: Scope) -> Ctx<'_> {
        Ctx {
            scope,
            locals: Some(&self.env),
            depth: self.depth,
            end: None,
        }
    }

    /// The execution of an algorithm section of instance `node`, on the
    /// initial values `env` of the variables it assigns.
    pub(super) fn of_model(env: Locals, node: super::NodeId, name: String) -> Exec {
        Exec {
            env,
            ret: Expr::Bool(false),
            brk: Vec::new(),
            depth: 0,
            fname: name,
            node: Some(node),
        }
    }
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
        // A function of scalars called with arrays applies element by
        // element (§12.4.6).
        let vectorized: Vec<String> = body
            .inputs
            .iter()
            .filter(|i| i.decl.dims.is_empty() && i.clause.dims.is_empty())
            .map(|i| i.decl.name.name.clone())
            .filter(|n| matches!(env.get(n), Some(Value::Array(_))))
            .collect();
        if let Some(first) = vectorized.first() {
            let dims = env
                .get(first)
                .map(|x| x.dims().to_vec())
                .unwrap_or_default();
            for n in &vectorized {
                let d = env.get(n).map(|x| x.dims().to_vec()).unwrap_or_default();
                if d != dims {
                    return Err(Diagnostic::error(
                        format!(
                            "`{fname}` applied element-wise to arrays of sizes {} and {}",
                            super::array::shape(&dims),
                            super::array::shape(&d)
                        ),
                        span,
                        "in this call",
                    ));
                }
            }
            let count: usize = dims.iter().product();
            let mut per_output: Vec<Vec<Value>> = vec![Vec::new(); body.outputs.len()];
            for k in 0..count {
                let mut e = env.clone();
                for n in &vectorized {
                    if let Some(Value::Array(a)) = env.get(n) {
                        e.set(n, a.elems[k].clone());
                    }
                }
                let outs = self.run_function(id, &fname, &body, e, span, fctx_depth, fframe)?;
                for (o, val) in outs.into_iter().enumerate() {
                    per_output[o].push(val);
                }
            }
            return per_output
                .into_iter()
                .map(|vals| {
                    super::array::assemble(dims.clone(), vals)
                        .map_err(|m| Diagnostic::error(m, span, "in this call"))
                })
                .collect();
        }
        self.run_function(id, &fname, &body, env, span, fctx_depth, fframe)
    }

    /// The body of a function, on the values of the inputs given (`env`):
    /// the defaults of the others, the algorithm, the outputs.
    #[allow(clippy::too_many_arguments)]
    fn run_function(
        &mut self,
        id: ClassId,
        fname: &str,
        body: &Body<'a>,
        mut env: Locals,
        span: Span,
        fctx_depth: usize,
        fframe: FrameId,
    ) -> Result<Vec<Value>, Diagnostic> {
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
                        end: None,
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
        // the inputs of the sizes they are declared with
        for inp in &body.inputs {
            let fctx = Ctx {
                scope: Scope {
                    node: None,
                    frame: inp.frame,
                },
                locals: Some(&env),
                depth: fctx_depth,
                end: None,
            };
            if let Some(sizes) = self.declared_sizes(inp, &fctx)? {
                if let Some(val) = env.get(&inp.decl.name.name) {
                    check_size(&inp.decl.name.name, &sizes, val, span)?;
                }
            }
        }
        if let Some(x) = body.external {
            return self.external_call(fname, x, body, &env, span, fframe);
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
            fname: fname.to_string(),
            node: None,
        };
        for &(st, frame) in &body.algorithm {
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
    /// of its fields' defaults, an array of them, or unassigned.
    fn initial_local(
        &mut self,
        d: &Decl<'a>,
        env: &Locals,
        depth: usize,
    ) -> Result<Value, Diagnostic> {
        let fctx = Ctx {
            scope: Scope {
                node: None,
                frame: d.frame,
            },
            locals: Some(env),
            depth,
            end: None,
        };
        let sizes = self.declared_sizes(d, &fctx)?;
        if let Some(b) = d
            .decl
            .modification
            .as_ref()
            .and_then(|m| m.binding.as_ref())
        {
            let val = self.value(b, &fctx)?;
            if let Some(sizes) = &sizes {
                check_size(&d.decl.name.name, sizes, &val, b.span)?;
            }
            return Ok(val);
        }
        match sizes {
            // an array whose size the algorithm gives
            Some(s) if s.iter().any(Option::is_none) => Ok(Value::Unassigned),
            Some(s) => {
                let dims: Vec<usize> = s.into_iter().flatten().collect();
                let n: usize = dims.iter().product();
                let elem = self.initial_scalar(d, &fctx)?;
                Ok(super::array::make(dims, vec![elem; n]))
            }
            None => self.initial_scalar(d, &fctx),
        }
    }

    /// The sizes a function variable is declared with (`None` where `:`),
    /// or `None` for a scalar.
    fn declared_sizes(
        &mut self,
        d: &Decl<'a>,
        ctx: &Ctx<'_>,
    ) -> Result<Option<Vec<Option<usize>>>, Diagnostic> {
        if d.decl.dims.is_empty() && d.clause.dims.is_empty() {
            return Ok(None);
        }
        let mut out = Vec::new();
        for s in d.decl.dims.iter().chain(&d.clause.dims) {
            match s {
                ast::Subscript::All(_) => out.push(None),
                ast::Subscript::Expr(e) => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    let n = self.eval_expr(&x, e.span, "the size of an array")?;
                    if !(n >= 0.0 && n.fract() == 0.0) {
                        return Err(Diagnostic::error(
                            format!(
                                "the size of `{}` must be a non-negative Integer, not {n}",
                                d.decl.name.name
                            ),
                            e.span,
                            "here",
                        ));
                    }
                    out.push(Some(n as usize));
                }
            }
        }
        Ok(Some(out))
    }

    /// The value a scalar (or record) function variable starts with when
    /// it has no binding: a record of its fields' defaults, or unassigned.
    fn initial_scalar(&mut self, d: &Decl<'a>, fctx: &Ctx<'_>) -> Result<Value, Diagnostic> {
        let tname = d.clause.type_name.dotted();
        if matches!(tname.as_str(), "Real" | "Integer" | "Boolean" | "String") {
            return Ok(Value::Unassigned);
        }
        if let Some(found) = self.lookup_class(d.frame, &d.clause.type_name) {
            if self.kind_of(&found) == ast::ClassKind::Record {
                return self.record_constructor(found, &[], d.decl.name.span, fctx);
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

    pub(super) fn statement(
        &mut self,
        st: &'a ast::Statement,
        frame: FrameId,
        path: &Expr,
        ex: &mut Exec,
    ) -> Result<(), Diagnostic> {
        // assignments need only where this execution is live; assertions
        // also the conditions of the branches they are in
        let guard = ex.live();
        let reached = ex.guard(path);
        if v::truth(&reached) == Some(false) {
            return Ok(());
        }
        self.reached_under(reached, |f| f.statement_reached(st, frame, path, ex, guard))
    }

    /// [`Self::statement`] once it is known to be reached under some
    /// condition (pushed on [`Flattener::reach`]).
    fn statement_reached(
        &mut self,
        st: &'a ast::Statement,
        frame: FrameId,
        path: &Expr,
        ex: &mut Exec,
        guard: Expr,
    ) -> Result<(), Diagnostic> {
        let scope = ex.scope(frame);
        match &st.kind {
            StatementKind::Assign { target, value } => {
                let val = {
                    let ctx = ex.ctx(scope);
                    self.value(value, &ctx)?
                };
                self.assign(target, val, &guard, frame, ex)?;
            }
            StatementKind::AssignTuple {
                targets,
                func,
                args,
            } => {
                let outs = {
                    let ctx = ex.ctx(scope);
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
                        self.assign(t, val, &guard, frame, ex)?;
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
                        let ctx = ex.ctx(scope);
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
                        let ctx = ex.ctx(scope);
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
            StatementKind::Call { func, args }
                if ex.node.is_some() && func.dotted() == "terminate" =>
            {
                let ctx = ex.ctx(scope);
                let origin = Origin {
                    kind: OriginKind::When,
                    component: String::new(),
                    span: st.span,
                };
                let reached = ex.guard(path);
                self.terminate(args, st.span, &ctx, &reached, origin)?;
            }
            StatementKind::Call { func, args } => {
                if func.dotted() == "assert" {
                    let ctx = ex.ctx(scope);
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
                let ctx = ex.ctx(scope);
                self.call_function(found, args, st.span, &ctx)?;
            }
            StatementKind::When { branches } if ex.node.is_some() => {
                // like an if-statement whose conditions are where each
                // branch acts (it fires, and no earlier one does)
                let mut earlier = Expr::Bool(false);
                let mut runs: Vec<(Expr, Exec)> = Vec::new();
                for (cond, body) in branches {
                    let fires = {
                        let ctx = ex.ctx(scope);
                        let origin = Origin {
                            kind: OriginKind::When,
                            component: String::new(),
                            span: cond.span,
                        };
                        self.when_condition(cond, &ctx, &origin)?
                    };
                    let act = v::and(fires.clone(), v::not(earlier.clone()));
                    earlier = v::or(earlier, fires);
                    let when_path = v::and(path.clone(), act.clone());
                    let mut run = ex.clone();
                    for s in body {
                        self.statement(s, frame, &when_path, &mut run)?;
                    }
                    runs.push((act, run));
                }
                let other = ex.clone();
                ex.merge(runs, other)
                    .map_err(|m| Diagnostic::error(m, st.span, "in this when-statement"))?;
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
        let scope = ex.scope(frame);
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
                let ctx = ex.ctx(scope);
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
            Value::Array(a) => {
                let mut elems = Vec::with_capacity(a.elems.len());
                for (k, x) in a.elems.iter().enumerate() {
                    let idx: Vec<String> = super::array::unflatten(&a.dims, k)
                        .iter()
                        .map(|i| (i + 1).to_string())
                        .collect();
                    elems.push(self.auxiliary_value(
                        x.clone(),
                        &format!("{name}[{}]", idx.join(",")),
                        span,
                    ));
                }
                super::array::make(a.dims.clone(), elems)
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
        // (`for i in a, j in b` is `for i in a loop for j in b loop`; a
        // `break` leaves them all)
        ex.brk.push(Expr::Bool(false));
        let r = self.for_levels(indices, body, frame, path, ex, span);
        ex.brk.pop();
        r
    }

    fn for_levels(
        &mut self,
        indices: &'a [ast::ForIndex],
        body: &'a [ast::Statement],
        frame: FrameId,
        path: &Expr,
        ex: &mut Exec,
        span: Span,
    ) -> Result<(), Diagnostic> {
        let Some((idx, rest)) = indices.split_first() else {
            for s in body {
                self.statement(s, frame, path, ex)?;
            }
            return Ok(());
        };
        let values = {
            let ctx = ex.ctx(ex.scope(frame));
            self.iterator_values(idx, &ctx, span)?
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
        for k in values {
            if v::truth(&ex.guard(path)) == Some(false) {
                break;
            }
            ex.env.set(&name, k);
            self.for_levels(rest, body, frame, path, ex, span)?;
        }
        match saved {
            Some(val) => ex.env.set(&name, val),
            None => ex.env.set(&name, Value::Unassigned),
        }
        Ok(())
    }

    /// `target := value` under `guard`.
    fn assign(
        &mut self,
        target: &'a ast::ComponentRef,
        val: Value,
        guard: &Expr,
        frame: FrameId,
        ex: &mut Exec,
    ) -> Result<(), Diagnostic> {
        let head = &target.parts[0].name.name;
        let Some(old) = ex.env.get(head).cloned() else {
            return Err(Diagnostic::error(
                format!("`{head}` is not a variable of this function"),
                target.span,
                "assigned here",
            )
            .with_help("declare it as an output or a protected variable of the function"));
        };
        let new = {
            let ctx = ex.ctx(ex.scope(frame));
            self.update(&old, target, 0, val, &ctx)?
        };
        let merged = v::select_value(guard, new, old)
            .map_err(|m| Diagnostic::error(m, target.span, "assigned here"))?;
        ex.env.set(head, merged);
        Ok(())
    }

    /// `cur` with part `i` of `target` (its subscripts, then the parts
    /// after it) set to `val`.
    fn update(
        &mut self,
        cur: &Value,
        target: &'a ast::ComponentRef,
        i: usize,
        val: Value,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let p = &target.parts[i];
        if p.subscripts.is_empty() {
            return self.update_after(cur, target, i, val, ctx);
        }
        let Value::Array(arr) = cur else {
            return Err(Diagnostic::error(
                format!(
                    "`{}` is {}, not an array with elements to assign",
                    p.name.name,
                    cur.a_describe()
                ),
                p.name.span,
                "assigned here",
            ));
        };
        let subs = self.subscripts(&p.subscripts, &arr.dims, ctx, target, i)?;
        if let Some(k) = subs.iter().position(|s| matches!(s, SubValue::Dynamic(..))) {
            // an index known at run time: each candidate element is set
            // where the index is its own
            let SubValue::Dynamic(x, _) = &subs[k] else {
                return Ok(cur.clone());
            };
            let x = x.clone();
            let mut acc = cur.clone();
            for c in 0..arr.dims[k] {
                let mut s = subs.clone();
                s[k] = SubValue::Known(Sub::One(c));
                let set = self.update_known(arr, &s, target, i, val.clone(), ctx)?;
                let cond = v::binary(ast::BinOp::Eq, x.clone(), Expr::Num((c + 1) as f64));
                acc = v::select_value(&cond, set, acc)
                    .map_err(|m| Diagnostic::error(m, target.span, "assigned here"))?;
            }
            return Ok(acc);
        }
        self.update_known(arr, &subs, target, i, val, ctx)
    }

    fn update_known(
        &mut self,
        arr: &super::array::Array,
        subs: &[SubValue],
        target: &'a ast::ComponentRef,
        i: usize,
        val: Value,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let known: Vec<Sub> = subs
            .iter()
            .map(|s| match s {
                SubValue::Known(k) => k.clone(),
                SubValue::Dynamic(..) => Sub::All,
            })
            .collect();
        let err = |m: String| Diagnostic::error(m, target.span, "assigned here");
        let (sel, flats) = super::array::select(&arr.dims, &known).map_err(err)?;
        let parts: Vec<Value> = if sel.is_empty() {
            vec![val]
        } else {
            if !val.dims().starts_with(&sel) {
                return Err(err(format!(
                    "{} assigned to elements of size {}",
                    val.a_describe(),
                    super::array::shape(&sel)
                )));
            }
            (0..flats.len())
                .map(|j| {
                    let idx: Vec<Sub> = super::array::unflatten(&sel, j)
                        .into_iter()
                        .map(Sub::One)
                        .collect();
                    super::array::subscript(&val, &idx)
                })
                .collect::<Result<_, _>>()
                .map_err(err)?
        };
        let mut elems = arr.elems.clone();
        for (f, part) in flats.into_iter().zip(parts) {
            elems[f] = self.update_after(&arr.elems[f], target, i, part, ctx)?;
        }
        Ok(super::array::make(arr.dims.clone(), elems))
    }

    /// `cur` with the parts of `target` after part `i` set to `val`.
    fn update_after(
        &mut self,
        cur: &Value,
        target: &'a ast::ComponentRef,
        i: usize,
        val: Value,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let Some(next) = target.parts.get(i + 1) else {
            return Ok(val);
        };
        let Value::Record(r) = cur else {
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
        let Some(slot) = rec.fields.iter_mut().find(|f| f.0 == next.name.name) else {
            return Err(Diagnostic::error(
                format!("`{}` has no field `{}`", target.dotted(), next.name.name),
                next.name.span,
                "unknown field",
            ));
        };
        let old = slot.1.clone();
        slot.1 = self.update(&old, target, i + 1, val, ctx)?;
        Ok(Value::Record(Rc::new(rec)))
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
                        "the message of an assertion must be a string, not {}",
                        other.a_describe()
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
        Value::Array(a) => super::array::make(
            a.dims.clone(),
            a.elems.iter().cloned().map(without_events).collect(),
        ),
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

/// A value of the size a function variable is declared with (`None`
/// where it is left open).
fn check_size(
    name: &str,
    sizes: &[Option<usize>],
    val: &Value,
    span: Span,
) -> Result<(), Diagnostic> {
    let dims = val.dims();
    let fits = dims.len() == sizes.len()
        && dims
            .iter()
            .zip(sizes)
            .all(|(d, s)| s.is_none_or(|s| s == *d));
    if fits || matches!(val, Value::Unassigned) {
        return Ok(());
    }
    let want: Vec<String> = sizes
        .iter()
        .map(|s| s.map_or(":".to_string(), |n| n.to_string()))
        .collect();
    Err(Diagnostic::error(
        format!(
            "`{name}` is declared of size [{}], but it is given {}",
            want.join(", "),
            val.a_describe()
        ),
        span,
        "here",
    ))
}
