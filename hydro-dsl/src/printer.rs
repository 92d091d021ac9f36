//! AST back to `.hyd` text.
//!
//! The output is canonical (two-space indentation, one element per line,
//! parentheses only where precedence needs them) and parses back to the same
//! tree: `parse(print(ast)) == ast` up to spans.

use std::fmt::Write;

use crate::ast::*;

/// Print a whole file.
pub fn print(def: &StoredDefinition) -> String {
    let mut p = Printer::default();
    if let Some(w) = &def.within {
        match &w.name {
            Some(n) => p.line(&format!("within {};", n.dotted())),
            None => p.line("within;"),
        }
        p.out.push('\n');
    }
    for (i, c) in def.classes.iter().enumerate() {
        if i > 0 {
            p.out.push('\n');
        }
        p.class(c);
    }
    p.out
}

/// Print one expression.
pub fn print_expr(e: &Expr) -> String {
    expr(e, 0)
}

#[derive(Default)]
struct Printer {
    out: String,
    indent: usize,
}

impl Printer {
    fn line(&mut self, s: &str) {
        for _ in 0..self.indent {
            self.out.push_str("  ");
        }
        self.out.push_str(s);
        self.out.push('\n');
    }

    fn class(&mut self, c: &ClassDef) {
        let mut head = element_prefixes(c.final_, &c.prefixes);
        if c.encapsulated {
            head.push_str("encapsulated ");
        }
        head.push_str(&class_prefixes(c));
        head.push_str(&c.name.name);
        let constraint = constraint(&c.prefixes);
        match &c.body {
            ClassBody::Short {
                causality,
                base,
                dims,
                modification,
                comment: cm,
            } => {
                head.push_str(" = ");
                if let Some(k) = causality {
                    head.push_str(causality_kw(*k));
                    head.push(' ');
                }
                head.push_str(&base.dotted());
                head.push_str(&subscripts(dims));
                if let Some(m) = modification {
                    head.push_str(&class_mod(m));
                }
                head.push_str(&comment(cm));
                head.push_str(&constraint);
                head.push(';');
                self.line(&head);
            }
            ClassBody::Enumeration {
                literals,
                open,
                comment: cm,
            } => {
                head.push_str(" = ");
                head.push_str(&enumeration(literals, *open));
                head.push_str(&comment(cm));
                head.push_str(&constraint);
                head.push(';');
                self.line(&head);
            }
            ClassBody::Der {
                base,
                wrt,
                comment: cm,
            } => {
                let names: Vec<&str> = wrt.iter().map(|i| i.name.as_str()).collect();
                let _ = write!(head, " = der({}, {})", base.dotted(), names.join(", "));
                head.push_str(&comment(cm));
                head.push(';');
                self.line(&head);
            }
            ClassBody::Long {
                description,
                sections,
                annotations,
                end_name,
                extends,
                external,
            } => {
                if let Some(x) = extends {
                    // `model extends Base(…)`: the name follows `extends`
                    let kind_end = head.len() - c.name.name.len();
                    head.insert_str(kind_end, "extends ");
                    if let Some(m) = &x.modification {
                        head.push_str(&class_mod(m));
                    }
                }
                head.push_str(&desc(description));
                self.line(&head);
                self.indent += 1;
                for s in sections {
                    self.section(s);
                }
                if let Some(x) = external {
                    let mut s = String::from("external");
                    if let Some(l) = &x.language {
                        let _ = write!(s, " \"{}\"", l.value);
                    }
                    if let Some(call) = &x.call {
                        s.push(' ');
                        if let Some(o) = &call.output {
                            let _ = write!(s, "{} = ", cref(o));
                        }
                        let args: Vec<String> = call.args.iter().map(|a| expr(a, 0)).collect();
                        let _ = write!(s, "{}({})", call.name.name, args.join(", "));
                    }
                    if let Some(a) = &x.annotation {
                        let _ = write!(s, " annotation{}", class_mod(a));
                    }
                    s.push(';');
                    self.indent -= 1;
                    self.line(&s);
                    self.indent += 1;
                    for a in &x.annotations {
                        let text = format!("annotation{};", class_mod(a));
                        self.line(&text);
                    }
                }
                for a in annotations {
                    let text = format!("annotation{};", class_mod(a));
                    self.line(&text);
                }
                self.indent -= 1;
                // (a replaceable class's constraint follows its `end`)
                self.line(&format!("end {}{constraint};", end_name.name));
            }
        }
    }

    fn section(&mut self, s: &Section) {
        match s {
            Section::Elements {
                visibility,
                explicit,
                elements,
                ..
            } => {
                if *explicit {
                    self.indent -= 1;
                    self.line(match visibility {
                        Visibility::Public => "public",
                        Visibility::Protected => "protected",
                    });
                    self.indent += 1;
                }
                for e in elements {
                    self.element(e);
                }
            }
            Section::Equations {
                initial, equations, ..
            } => {
                self.indent -= 1;
                self.line(if *initial {
                    "initial equation"
                } else {
                    "equation"
                });
                self.indent += 1;
                for e in equations {
                    self.equation(e);
                }
            }
            Section::Algorithm {
                initial,
                statements,
                ..
            } => {
                self.indent -= 1;
                self.line(if *initial {
                    "initial algorithm"
                } else {
                    "algorithm"
                });
                self.indent += 1;
                for s in statements {
                    self.statement(s);
                }
            }
        }
    }

    fn element(&mut self, e: &Element) {
        match e {
            Element::Import(i) => {
                let body = match &i.kind {
                    ImportKind::Qualified(n) => n.dotted(),
                    ImportKind::Renamed(a, n) => format!("{} = {}", a.name, n.dotted()),
                    ImportKind::Unqualified(n) => format!("{}.*", n.dotted()),
                    ImportKind::Multiple(n, list) => format!(
                        "{}.{{{}}}",
                        n.dotted(),
                        list.iter()
                            .map(|i| i.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                self.line(&format!("import {body}{};", comment(&i.comment)));
            }
            Element::Extends(x) => {
                let mut s = format!("extends {}", x.base.dotted());
                if let Some(m) = &x.modification {
                    s.push_str(&class_mod(m));
                }
                if let Some(a) = &x.annotation {
                    let _ = write!(s, " annotation{}", class_mod(a));
                }
                s.push(';');
                self.line(&s);
            }
            Element::Class(c) => self.class(c),
            Element::Component(c) => {
                let s = format!("{};", component_clause(c));
                self.line(&s);
            }
        }
    }

    fn equation(&mut self, e: &Equation) {
        let cm = comment(&e.comment);
        match &e.kind {
            EquationKind::Simple { lhs, rhs } => {
                // The left side is a simple expression: an if-expression there
                // needs parentheses.
                let l = expr(lhs, 1);
                self.line(&format!("{l} = {}{cm};", expr(rhs, 0)));
            }
            EquationKind::Connect { a, b } => {
                self.line(&format!("connect({}, {}){cm};", cref(a), cref(b)));
            }
            EquationKind::Call { func, args } => {
                self.line(&format!("{}({}){cm};", func.dotted(), call_args(args)));
            }
            EquationKind::If { branches, else_ } => {
                for (i, (c, body)) in branches.iter().enumerate() {
                    let kw = if i == 0 { "if" } else { "elseif" };
                    self.line(&format!("{kw} {} then", expr(c, 0)));
                    self.indent += 1;
                    for q in body {
                        self.equation(q);
                    }
                    self.indent -= 1;
                }
                if let Some(body) = else_ {
                    self.line("else");
                    self.indent += 1;
                    for q in body {
                        self.equation(q);
                    }
                    self.indent -= 1;
                }
                self.line(&format!("end if{cm};"));
            }
            EquationKind::For { indices, body } => {
                self.line(&format!("for {} loop", for_indices(indices)));
                self.indent += 1;
                for q in body {
                    self.equation(q);
                }
                self.indent -= 1;
                self.line(&format!("end for{cm};"));
            }
            EquationKind::When { branches } => {
                for (i, (c, body)) in branches.iter().enumerate() {
                    let kw = if i == 0 { "when" } else { "elsewhen" };
                    self.line(&format!("{kw} {} then", expr(c, 0)));
                    self.indent += 1;
                    for q in body {
                        self.equation(q);
                    }
                    self.indent -= 1;
                }
                self.line(&format!("end when{cm};"));
            }
        }
    }

    fn statement(&mut self, s: &Statement) {
        let cm = comment(&s.comment);
        match &s.kind {
            StatementKind::Assign { target, value } => {
                self.line(&format!("{} := {}{cm};", cref(target), expr(value, 0)));
            }
            StatementKind::Call { func, args } => {
                self.line(&format!("{}({}){cm};", func.dotted(), call_args(args)));
            }
            StatementKind::If { branches, else_ } => {
                for (i, (c, body)) in branches.iter().enumerate() {
                    let kw = if i == 0 { "if" } else { "elseif" };
                    self.line(&format!("{kw} {} then", expr(c, 0)));
                    self.indent += 1;
                    for q in body {
                        self.statement(q);
                    }
                    self.indent -= 1;
                }
                if let Some(body) = else_ {
                    self.line("else");
                    self.indent += 1;
                    for q in body {
                        self.statement(q);
                    }
                    self.indent -= 1;
                }
                self.line(&format!("end if{cm};"));
            }
            StatementKind::For { indices, body } => {
                self.line(&format!("for {} loop", for_indices(indices)));
                self.indent += 1;
                for q in body {
                    self.statement(q);
                }
                self.indent -= 1;
                self.line(&format!("end for{cm};"));
            }
            StatementKind::While { condition, body } => {
                self.line(&format!("while {} loop", expr(condition, 0)));
                self.indent += 1;
                for q in body {
                    self.statement(q);
                }
                self.indent -= 1;
                self.line(&format!("end while{cm};"));
            }
            StatementKind::When { branches } => {
                for (i, (c, body)) in branches.iter().enumerate() {
                    let kw = if i == 0 { "when" } else { "elsewhen" };
                    self.line(&format!("{kw} {} then", expr(c, 0)));
                    self.indent += 1;
                    for q in body {
                        self.statement(q);
                    }
                    self.indent -= 1;
                }
                self.line(&format!("end when{cm};"));
            }
            StatementKind::AssignTuple {
                targets,
                func,
                args,
            } => {
                let t: Vec<String> = targets
                    .iter()
                    .map(|t| t.as_ref().map(cref).unwrap_or_default())
                    .collect();
                self.line(&format!(
                    "({}) := {}({}){cm};",
                    t.join(", "),
                    func.dotted(),
                    call_args(args)
                ));
            }
            StatementKind::Return => self.line(&format!("return{cm};")),
            StatementKind::Break => self.line(&format!("break{cm};")),
        }
    }
}

/// `redeclare final inner outer replaceable ` as written.
fn element_prefixes(final_: bool, p: &ElementPrefixes) -> String {
    let mut s = String::new();
    for (on, kw) in [
        (p.redeclare, "redeclare "),
        (final_, "final "),
        (p.inner, "inner "),
        (p.outer, "outer "),
        (p.replaceable, "replaceable "),
    ] {
        if on {
            s.push_str(kw);
        }
    }
    s
}

/// `partial expandable connector `, `pure operator function `, …
fn class_prefixes(c: &ClassDef) -> String {
    let mut s = String::new();
    if c.partial {
        s.push_str("partial ");
    }
    if c.expandable {
        s.push_str("expandable ");
    }
    match c.purity {
        Some(Purity::Pure) => s.push_str("pure "),
        Some(Purity::Impure) => s.push_str("impure "),
        None => {}
    }
    if c.operator {
        s.push_str("operator ");
    }
    s.push_str(c.kind.keyword());
    s.push(' ');
    s
}

/// ` constrainedby Base(…) "description"`, or nothing.
fn constraint(p: &ElementPrefixes) -> String {
    match &p.constraint {
        Some(c) => {
            let mut s = format!(" constrainedby {}", c.name.dotted());
            if let Some(m) = &c.modification {
                s.push_str(&class_mod(m));
            }
            s.push_str(&comment(&c.comment));
            s
        }
        None => String::new(),
    }
}

fn enumeration(literals: &[EnumLiteral], open: bool) -> String {
    if open {
        return "enumeration(:)".to_string();
    }
    let lits: Vec<String> = literals
        .iter()
        .map(|l| format!("{}{}", l.name.name, comment(&l.comment)))
        .collect();
    format!("enumeration({})", lits.join(", "))
}

/// A component clause without the `;`.
fn component_clause(c: &ComponentClause) -> String {
    let mut s = element_prefixes(c.final_, &c.prefixes);
    match c.connection {
        Some(Connection::Flow) => s.push_str("flow "),
        Some(Connection::Stream) => s.push_str("stream "),
        None => {}
    }
    match c.variability {
        Some(Variability::Discrete) => s.push_str("discrete "),
        Some(Variability::Parameter) => s.push_str("parameter "),
        Some(Variability::Constant) => s.push_str("constant "),
        None => {}
    }
    if let Some(k) = c.causality {
        s.push_str(causality_kw(k));
        s.push(' ');
    }
    s.push_str(&c.type_name.dotted());
    s.push_str(&subscripts(&c.dims));
    s.push(' ');
    let decls: Vec<String> = c
        .components
        .iter()
        .map(|d| {
            let mut t = d.name.name.clone();
            t.push_str(&subscripts(&d.dims));
            if let Some(m) = &d.modification {
                t.push_str(&modification(m));
            }
            if let Some(cond) = &d.condition {
                let _ = write!(t, " if {}", expr(cond, 0));
            }
            t.push_str(&comment(&d.comment));
            t
        })
        .collect();
    s.push_str(&decls.join(", "));
    s.push_str(&constraint(&c.prefixes));
    s
}

/// The element of a `redeclare`/`replaceable` modification argument.
fn mod_element(e: &Element) -> String {
    match e {
        Element::Component(c) => component_clause(c),
        Element::Class(c) => {
            let mut p = Printer::default();
            p.class(c);
            p.out.trim_end().trim_end_matches(';').to_string()
        }
        Element::Import(_) | Element::Extends(_) => String::new(),
    }
}

fn causality_kw(c: Causality) -> &'static str {
    match c {
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn for_indices(ix: &[ForIndex]) -> String {
    ix.iter()
        .map(|i| match &i.range {
            Some(r) => format!("{} in {}", i.name.name, expr(r, 0)),
            None => i.name.name.clone(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn desc(d: &[StringLit]) -> String {
    if d.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = d.iter().map(|s| format!("\"{}\"", s.value)).collect();
    format!(" {}", parts.join(" + "))
}

fn comment(c: &Comment) -> String {
    let mut s = desc(&c.description);
    if let Some(a) = &c.annotation {
        let _ = write!(s, " annotation{}", class_mod(a));
    }
    s
}

fn class_mod(m: &ClassMod) -> String {
    let args: Vec<String> = m
        .args
        .iter()
        .map(|a| {
            let mut s = String::new();
            if a.redeclare {
                s.push_str("redeclare ");
            }
            if a.each {
                s.push_str("each ");
            }
            if a.final_ {
                s.push_str("final ");
            }
            if let Some(e) = &a.element {
                s.push_str(&mod_element(e));
                return s;
            }
            s.push_str(&a.name.dotted());
            if let Some(m) = &a.modification {
                s.push_str(&modification(m));
            }
            s.push_str(&desc(&a.description));
            s
        })
        .collect();
    format!("({})", args.join(", "))
}

fn modification(m: &Modification) -> String {
    let mut s = String::new();
    if let Some(c) = &m.class_mod {
        s.push_str(&class_mod(c));
    }
    if let Some(b) = &m.binding {
        let _ = write!(s, " = {}", expr(b, 0));
    }
    s
}

fn subscripts(subs: &[Subscript]) -> String {
    if subs.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = subs
        .iter()
        .map(|s| match s {
            Subscript::All(_) => ":".to_string(),
            Subscript::Expr(e) => expr(e, 0),
        })
        .collect();
    format!("[{}]", parts.join(", "))
}

fn cref(r: &ComponentRef) -> String {
    let mut s = String::new();
    if r.global {
        s.push('.');
    }
    for (i, p) in r.parts.iter().enumerate() {
        if i > 0 {
            s.push('.');
        }
        s.push_str(&p.name.name);
        s.push_str(&subscripts(&p.subscripts));
    }
    s
}

fn for_clause(body: &Expr, indices: &[ForIndex]) -> String {
    format!("{} for {}", expr(body, 0), for_indices(indices))
}

fn call_args(args: &[Arg]) -> String {
    args.iter()
        .map(|a| match a {
            Arg::Positional(e) => expr(e, 0),
            Arg::Named(n, e) => format!("{} = {}", n.name, expr(e, 0)),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Precedence levels used for parenthesisation: 0 = any expression (an
/// if-expression is allowed), 1 = a simple expression (a range is allowed),
/// 2 = an operator expression, then [`BinOp::precedence`] and
/// [`UnOp::precedence`] up to 9 = a primary.
const PRIMARY: u8 = 9;

fn prec(e: &Expr) -> u8 {
    match &e.kind {
        ExprKind::If { .. } => 0,
        ExprKind::Range { .. } => 1,
        ExprKind::Binary { op, .. } => op.precedence(),
        ExprKind::Unary { op, .. } => op.precedence(),
        _ => PRIMARY,
    }
}

/// Print `e` in a position that needs at least precedence `min`.
fn expr(e: &Expr, min: u8) -> String {
    let s = match &e.kind {
        ExprKind::Integer(i) => i.to_string(),
        ExprKind::Real { text, .. } => text.clone(),
        ExprKind::Bool(b) => b.to_string(),
        ExprKind::String(s) => format!("\"{}\"", s.value),
        ExprKind::Ref(r) => cref(r),
        ExprKind::Call { func, args } => format!("{}({})", func.dotted(), call_args(args)),
        ExprKind::Reduce {
            func,
            body,
            indices,
        } => format!("{}({})", func.dotted(), for_clause(body, indices)),
        ExprKind::Comprehension { body, indices } => format!("{{{}}}", for_clause(body, indices)),
        ExprKind::Matrix(rows) => {
            let rows: Vec<String> = rows
                .iter()
                .map(|r| r.iter().map(|e| expr(e, 0)).collect::<Vec<_>>().join(", "))
                .collect();
            format!("[{}]", rows.join("; "))
        }
        ExprKind::End => "end".to_string(),
        ExprKind::Tuple(items) => {
            let items: Vec<String> = items
                .iter()
                .map(|i| i.as_ref().map(|e| expr(e, 0)).unwrap_or_default())
                .collect();
            format!("({})", items.join(", "))
        }
        ExprKind::PartialApplication { func, args } => {
            let args: Vec<String> = args
                .iter()
                .map(|(n, e)| format!("{} = {}", n.name, expr(e, 0)))
                .collect();
            format!("function {}({})", func.dotted(), args.join(", "))
        }
        ExprKind::Array(items) => format!(
            "{{{}}}",
            items
                .iter()
                .map(|i| expr(i, 0))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        ExprKind::If { branches, else_ } => {
            let mut s = String::new();
            for (i, (c, v)) in branches.iter().enumerate() {
                let kw = if i == 0 { "if" } else { " elseif" };
                let _ = write!(s, "{kw} {} then {}", expr(c, 0), expr(v, 0));
            }
            let _ = write!(s, " else {}", expr(else_, 0));
            s
        }
        ExprKind::Range { start, step, stop } => match step {
            Some(st) => format!("{}:{}:{}", expr(start, 2), expr(st, 2), expr(stop, 2)),
            None => format!("{}:{}", expr(start, 2), expr(stop, 2)),
        },
        ExprKind::Unary { op, operand } => {
            let p = op.precedence();
            match op {
                // `not` binds looser than relations: `not a < b` is `not (a < b)`.
                UnOp::Not => format!("not {}", expr(operand, p + 1)),
                // `-a*b` is `-(a*b)`, so the operand needs only a term.
                UnOp::Neg => format!("-{}", expr(operand, p + 1)),
                UnOp::Plus => format!("+{}", expr(operand, p + 1)),
            }
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let p = op.precedence();
            let (lmin, rmin) = if op.is_relation() {
                // Relations do not chain.
                (p + 1, p + 1)
            } else if op.is_power() {
                // `a^b` takes primaries on both sides (plus a signed exponent).
                (PRIMARY, p + 1)
            } else {
                (p, p + 1)
            };
            let l = expr(lhs, lmin);
            // A unary minus may only start an additive chain: `a + (-b)`.
            let r = match &rhs.kind {
                ExprKind::Unary {
                    op: UnOp::Neg | UnOp::Plus,
                    ..
                } => format!("({})", expr(rhs, 0)),
                _ => expr(rhs, rmin),
            };
            let l = match &lhs.kind {
                ExprKind::Unary {
                    op: UnOp::Neg | UnOp::Plus,
                    ..
                } if p > UnOp::Neg.precedence() => format!("({})", expr(lhs, 0)),
                _ => l,
            };
            format!("{l} {} {r}", op.symbol())
        }
    };
    if prec(e) < min {
        format!("({s})")
    } else {
        s
    }
}
