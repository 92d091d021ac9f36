//! Phase 3's data type: the flat model.
//!
//! Every variable has its full name (`cylA.x`), every equation its origin;
//! connections are expanded into equations; user functions are inlined; the
//! remaining expressions refer to variables by index.

use std::fmt::{self, Write};

use crate::ast::{BinOp, UnOp};
use crate::source::{SourceMap, Span};

pub type VarId = usize;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Parameter,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
    /// An enumeration, by its index in [`FlatModel::enums`]; its values are
    /// the literals' positions 1, 2, …
    Enumeration(usize),
}

impl BaseType {
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
            BaseType::Enumeration(_) => "enumeration",
        }
    }
}

/// An enumeration type of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct EnumType {
    /// Its full name (`Hydro.Types.ValveMode`).
    pub name: String,
    /// The literals, in order: literal `k` (from 0) has the value `k + 1`.
    pub literals: Vec<String>,
}

/// The built-in functions (and operators written as calls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Builtin {
    Abs,
    Sign,
    Sqrt,
    Exp,
    Log,
    Log10,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Sinh,
    Cosh,
    Tanh,
    Min,
    Max,
    NoEvent,
    Smooth,
    /// `pre(v)`: the value of the discrete variable `v` before the event
    /// (its value held since the last event); of a continuous variable,
    /// its value at the event.
    Pre,
    /// `initial()`: true in the discrete update at initialization.
    Initial,
    /// `terminal()`: true in the discrete update at the end of the run.
    Terminal,
    /// `sample(start, interval)`: true in the first pass of the event at
    /// `start + k·interval`, k = 0, 1, …
    Sample,
}

impl Builtin {
    pub fn from_name(name: &str) -> Option<Builtin> {
        use Builtin::*;
        Some(match name {
            "abs" => Abs,
            "sign" => Sign,
            "sqrt" => Sqrt,
            "exp" => Exp,
            "log" => Log,
            "log10" => Log10,
            "sin" => Sin,
            "cos" => Cos,
            "tan" => Tan,
            "asin" => Asin,
            "acos" => Acos,
            "atan" => Atan,
            "atan2" => Atan2,
            "sinh" => Sinh,
            "cosh" => Cosh,
            "tanh" => Tanh,
            "min" => Min,
            "max" => Max,
            "noEvent" => NoEvent,
            "smooth" => Smooth,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        use Builtin::*;
        match self {
            Abs => "abs",
            Sign => "sign",
            Sqrt => "sqrt",
            Exp => "exp",
            Log => "log",
            Log10 => "log10",
            Sin => "sin",
            Cos => "cos",
            Tan => "tan",
            Asin => "asin",
            Acos => "acos",
            Atan => "atan",
            Atan2 => "atan2",
            Sinh => "sinh",
            Cosh => "cosh",
            Tanh => "tanh",
            Min => "min",
            Max => "max",
            NoEvent => "noEvent",
            Smooth => "smooth",
            Pre => "pre",
            Initial => "initial",
            Terminal => "terminal",
            Sample => "sample",
        }
    }

    /// Number of arguments.
    pub fn arity(self) -> usize {
        match self {
            Builtin::Atan2 | Builtin::Min | Builtin::Max | Builtin::Smooth | Builtin::Sample => 2,
            Builtin::Initial | Builtin::Terminal => 0,
            _ => 1,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Num(f64),
    Bool(bool),
    Str(String),
    Var(VarId),
    Time,
    Der(VarId),
    Unary(UnOp, Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    If(Vec<(Expr, Expr)>, Box<Expr>),
    Builtin(Builtin, Vec<Expr>),
}

impl Expr {
    pub fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
        Expr::Binary(op, Box::new(a), Box::new(b))
    }

    /// `pre`, `initial()`, `terminal()` or `sample`: a value of the
    /// discrete update at events, never of parameters alone.
    pub fn is_event_operator(&self) -> bool {
        matches!(
            self,
            Expr::Builtin(
                Builtin::Pre | Builtin::Initial | Builtin::Terminal | Builtin::Sample,
                _
            )
        )
    }

    /// The expression with every sub-expression for which `f` gives a
    /// replacement replaced (outermost first).
    pub fn replace(&self, f: &dyn Fn(&Expr) -> Option<Expr>) -> Expr {
        if let Some(r) = f(self) {
            return r;
        }
        match self {
            Expr::Unary(op, a) => Expr::Unary(*op, Box::new(a.replace(f))),
            Expr::Binary(op, a, b) => Expr::bin(*op, a.replace(f), b.replace(f)),
            Expr::If(branches, e) => Expr::If(
                branches
                    .iter()
                    .map(|(c, v)| (c.replace(f), v.replace(f)))
                    .collect(),
                Box::new(e.replace(f)),
            ),
            Expr::Builtin(b, args) => {
                Expr::Builtin(*b, args.iter().map(|a| a.replace(f)).collect())
            }
            other => other.clone(),
        }
    }

    /// Visit every sub-expression (pre-order).
    pub fn visit(&self, f: &mut dyn FnMut(&Expr)) {
        f(self);
        match self {
            Expr::Unary(_, a) => a.visit(f),
            Expr::Binary(_, a, b) => {
                a.visit(f);
                b.visit(f);
            }
            Expr::If(branches, e) => {
                for (c, v) in branches {
                    c.visit(f);
                    v.visit(f);
                }
                e.visit(f);
            }
            Expr::Builtin(_, args) => {
                for a in args {
                    a.visit(f);
                }
            }
            _ => {}
        }
    }

    /// The variables this expression reads (with repetitions).
    pub fn vars(&self, out: &mut Vec<VarId>) {
        self.visit(&mut |e| {
            if let Expr::Var(v) | Expr::Der(v) = e {
                out.push(*v);
            }
        });
    }
}

/// Where an equation comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum OriginKind {
    /// An equation of a class.
    Equation,
    /// The binding `= expr` of a non-parameter variable.
    Binding,
    /// A connection set (equal potentials or the sum of flows).
    Connection,
    /// A flow variable of a connector that is connected nowhere.
    Unconnected,
    /// An assignment of a when-equation (`v = if <it fires> then e else
    /// pre(v)`), or the condition of one (`$when3 = h < 0`).
    When,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Origin {
    pub kind: OriginKind,
    /// The instance the equation belongs to (`cylA`, or `` for the model).
    pub component: String,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Equation {
    pub lhs: Expr,
    pub rhs: Expr,
    pub origin: Origin,
}

/// How a value is written into a message: `String(x, significantDigits = 3,
/// minimumLength = 8, leftJustified = false)`, Modelica's `String`.
#[derive(Debug, Clone, PartialEq)]
pub struct Format {
    pub kind: FormatKind,
    pub min_length: usize,
    pub left_justified: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub enum FormatKind {
    /// A real number with this many significant digits (C's `%.*g`).
    Real {
        significant_digits: usize,
    },
    Integer,
    Boolean,
    /// The literal's name, by the index of the enumeration type.
    Enum(usize),
    /// `String(x, format = "…")`: a C format specifier such as `"8.3f"`.
    Printf(String),
}

/// A part of a message built at run time.
#[derive(Debug, Clone, PartialEq)]
pub enum MessagePart {
    Text(String),
    Value(Expr, Format),
}

/// `AssertionLevel.error` stops the run; `AssertionLevel.warning` reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssertLevel {
    Error,
    Warning,
}

/// What a run-time check comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckKind {
    /// `assert(…)` of an equation section or of a function.
    Assert,
    /// The `min` attribute of the variable.
    Min(VarId),
    /// The `max` attribute of the variable.
    Max(VarId),
    /// The `fixed` start value of the variable, which index reduction made
    /// redundant: it must agree with the constraint at initialization.
    Initial(VarId),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Assert {
    /// True where the assertion holds.
    pub condition: Expr,
    pub message: Vec<MessagePart>,
    pub level: AssertLevel,
    pub kind: CheckKind,
    pub origin: Origin,
    /// `file:line:column` of the assertion.
    pub location: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    pub name: String,
    pub ty: BaseType,
    pub variability: Variability,
    pub input: bool,
    pub output: bool,
    pub flow: bool,
    pub final_: bool,
    /// Parameters and constants: their value expression. Other variables'
    /// bindings become equations.
    pub binding: Option<Expr>,
    pub start: Option<Expr>,
    pub fixed: Option<bool>,
    pub unit: Option<String>,
    pub min: Option<Expr>,
    pub max: Option<Expr>,
    pub nominal: Option<Expr>,
    pub display_unit: Option<String>,
    /// `stateSelect`: never 1, avoid 2, default 3, prefer 4, always 5.
    pub state_select: Option<u8>,
    /// Declared `protected` (in the class that declares it, or above).
    pub protected: bool,
    /// Made by the compiler (the value of a function variable in one
    /// iteration of an inlined loop): not an output of the model.
    pub hidden: bool,
    /// A parameter whose value the structure of the model depends on (an
    /// array size, the condition of a conditional component or of an
    /// if-equation): fixed when the model is flattened.
    pub structural: bool,
    pub description: String,
    pub span: Span,
}

/// `annotation(experiment(…))` of the model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Experiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub interval: Option<f64>,
    pub tolerance: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FlatModel {
    pub name: String,
    pub vars: Vec<Var>,
    pub equations: Vec<Equation>,
    pub initial_equations: Vec<Equation>,
    pub asserts: Vec<Assert>,
    pub enums: Vec<EnumType>,
    /// The variables a `der(expression)` put under `der` by the chain rule,
    /// with the place of that `der` (for the messages of a higher index).
    pub chain_rule: Vec<(VarId, Span)>,
    pub experiment: Experiment,
    /// What flattening warns of (the use of an obsolete class).
    pub warnings: Vec<crate::diagnostic::Diagnostic>,
    /// The `reinit(x, e)` of when-equations, each with the condition under
    /// which it acts (its branch fires).
    pub reinits: Vec<Reinit>,
    /// The `terminate(message)` of when-equations.
    pub terminates: Vec<Terminate>,
    /// What index reduction did to the model (set by the analysis, which
    /// rewrites the model it reduces; `None` for a model of index 1).
    pub index_reduction: Option<crate::analysis::IndexReduction>,
}

/// `reinit(state, value)` in a when-equation, acting where `condition`
/// holds (the branch fires at this event).
#[derive(Debug, Clone, PartialEq)]
pub struct Reinit {
    pub condition: Expr,
    pub state: VarId,
    pub value: Expr,
    pub origin: Origin,
}

/// `terminate(message)` in a when-equation: the run ends successfully at
/// the event where `condition` holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Terminate {
    pub condition: Expr,
    pub message: String,
    pub origin: Origin,
}

impl FlatModel {
    pub fn var_index(&self, name: &str) -> Option<VarId> {
        self.vars.iter().position(|v| v.name == name)
    }

    pub fn is_unknown(&self, v: VarId) -> bool {
        matches!(
            self.vars[v].variability,
            Variability::Continuous | Variability::Discrete
        )
    }

    /// Whether `e` reads parameters and constants only (no unknown, no
    /// `time`, no derivative, no `pre`, `sample` or `initial()`).
    pub fn reads_parameters_only(&self, e: &Expr) -> bool {
        let mut ok = true;
        e.visit(&mut |s| match s {
            Expr::Var(v) if self.is_unknown(*v) => ok = false,
            Expr::Der(_) | Expr::Time => ok = false,
            e if e.is_event_operator() => ok = false,
            _ => {}
        });
        ok
    }

    pub fn unknowns(&self) -> impl Iterator<Item = VarId> + '_ {
        (0..self.vars.len()).filter(|&v| self.is_unknown(v))
    }

    /// The readable flat model: every variable with its full name and
    /// attributes, every equation with its origin. `sources` (optional)
    /// turns origins into `file:line:column`.
    pub fn to_text(&self, sources: Option<&SourceMap>) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "model {} // flattened", self.name);
        for v in &self.vars {
            let mut line = String::from("  ");
            match v.variability {
                Variability::Constant => line.push_str("constant "),
                Variability::Parameter => {
                    if v.final_ {
                        line.push_str("final ");
                    }
                    line.push_str("parameter ")
                }
                Variability::Discrete => line.push_str("discrete "),
                Variability::Continuous => {}
            }
            if v.flow {
                line.push_str("flow ");
            }
            if v.input {
                line.push_str("input ");
            }
            if v.output {
                line.push_str("output ");
            }
            let ty = match v.ty {
                BaseType::Enumeration(k) => self.enums.get(k).map_or("?", |e| e.name.as_str()),
                t => t.name(),
            };
            if v.protected {
                line.insert_str(2, "protected ");
            }
            let _ = write!(line, "{ty} {}", v.name);
            let mut attrs = Vec::new();
            if let Some(u) = &v.unit {
                attrs.push(format!("unit = \"{u}\""));
            }
            if let Some(e) = &v.start {
                attrs.push(format!("start = {}", self.expr_text(e)));
            }
            if let Some(f) = v.fixed {
                attrs.push(format!("fixed = {f}"));
            }
            if let Some(d) = &v.display_unit {
                attrs.push(format!("displayUnit = \"{d}\""));
            }
            if let Some(s) = v.state_select {
                let names = ["never", "avoid", "default", "prefer", "always"];
                let name = names.get(usize::from(s).wrapping_sub(1)).unwrap_or(&"?");
                attrs.push(format!("stateSelect = StateSelect.{name}"));
            }
            if let Some(e) = &v.min {
                attrs.push(format!("min = {}", self.expr_text(e)));
            }
            if let Some(e) = &v.max {
                attrs.push(format!("max = {}", self.expr_text(e)));
            }
            if let Some(e) = &v.nominal {
                attrs.push(format!("nominal = {}", self.expr_text(e)));
            }
            if !attrs.is_empty() {
                let _ = write!(line, "({})", attrs.join(", "));
            }
            if let Some(b) = &v.binding {
                let text = match (v.ty, b) {
                    // an enumeration's value by its literal
                    (BaseType::Enumeration(k), Expr::Num(x)) => self
                        .enums
                        .get(k)
                        .and_then(|e| {
                            let i = (*x as usize).checked_sub(1)?;
                            Some(format!("{}.{}", e.name, e.literals.get(i)?))
                        })
                        .unwrap_or_else(|| self.expr_text(b)),
                    _ => self.expr_text(b),
                };
                let _ = write!(line, " = {text}");
            }
            if v.structural {
                line.push_str(" /* structural */");
            }
            if !v.description.is_empty() {
                let _ = write!(line, " \"{}\"", v.description);
            }
            line.push(';');
            s.push_str(&line);
            s.push('\n');
        }
        let section = |title: &str, eqs: &[Equation], s: &mut String| {
            if eqs.is_empty() {
                return;
            }
            let _ = writeln!(s, "{title}");
            for e in eqs {
                let origin = match e.origin.kind {
                    OriginKind::Equation => "",
                    OriginKind::Binding => "binding ",
                    OriginKind::Connection => "connection ",
                    OriginKind::Unconnected => "unconnected flow ",
                    OriginKind::When => "when ",
                };
                let loc = sources
                    .map(|m| m.location(e.origin.span))
                    .unwrap_or_default();
                let comp = if e.origin.component.is_empty() {
                    String::new()
                } else {
                    format!("{} ", e.origin.component)
                };
                let mut lhs = String::new();
                let _ = self.write_expr(&mut lhs, &e.lhs, 1);
                let _ = writeln!(
                    s,
                    "  {lhs} = {}; // {comp}{origin}{loc}",
                    self.expr_text(&e.rhs)
                );
            }
        };
        section("equation", &self.equations, &mut s);
        section("initial equation", &self.initial_equations, &mut s);
        for a in &self.asserts {
            if a.kind != CheckKind::Assert {
                continue;
            }
            let level = match a.level {
                AssertLevel::Error => "",
                AssertLevel::Warning => ", AssertionLevel.warning",
            };
            let _ = writeln!(
                s,
                "  assert({}, {}{level});",
                self.expr_text(&a.condition),
                self.message_text(&a.message)
            );
        }
        for r in &self.reinits {
            let _ = writeln!(
                s,
                "  when {} then reinit({}, {}); end when;",
                self.expr_text(&r.condition),
                self.vars[r.state].name,
                self.expr_text(&r.value)
            );
        }
        for t in &self.terminates {
            let _ = writeln!(
                s,
                "  when {} then terminate(\"{}\"); end when;",
                self.expr_text(&t.condition),
                escape(&t.message)
            );
        }
        let _ = writeln!(s, "end {};", self.name);
        s
    }

    /// A message as a string expression: `"x = " + String(x)`.
    pub fn message_text(&self, parts: &[MessagePart]) -> String {
        if parts.is_empty() {
            return "\"\"".to_string();
        }
        let texts: Vec<String> = parts
            .iter()
            .map(|p| match p {
                MessagePart::Text(t) => format!("\"{}\"", escape(t)),
                MessagePart::Value(e, f) => {
                    let mut args = vec![self.expr_text(e)];
                    match &f.kind {
                        FormatKind::Real { significant_digits } if *significant_digits != 6 => {
                            args.push(format!("significantDigits = {significant_digits}"))
                        }
                        FormatKind::Printf(p) => args.push(format!("format = \"{}\"", escape(p))),
                        _ => {}
                    }
                    if f.min_length > 0 {
                        args.push(format!("minimumLength = {}", f.min_length));
                    }
                    if !f.left_justified {
                        args.push("leftJustified = false".to_string());
                    }
                    format!("String({})", args.join(", "))
                }
            })
            .collect();
        texts.join(" + ")
    }

    pub fn expr_text(&self, e: &Expr) -> String {
        let mut s = String::new();
        let _ = self.write_expr(&mut s, e, 0);
        s
    }

    fn write_expr(&self, s: &mut String, e: &Expr, min: u8) -> fmt::Result {
        let prec = match e {
            Expr::If(..) => 0,
            Expr::Binary(op, ..) => op.precedence(),
            Expr::Unary(op, _) => op.precedence(),
            Expr::Num(n) if *n < 0.0 => UnOp::Neg.precedence(),
            _ => 9,
        };
        if prec < min {
            s.push('(');
        }
        match e {
            Expr::Num(n) => s.push_str(&fmt_num(*n)),
            Expr::Bool(b) => write!(s, "{b}")?,
            Expr::Str(t) => write!(s, "\"{t}\"")?,
            Expr::Var(v) => s.push_str(self.vars.get(*v).map_or("?", |v| v.name.as_str())),
            Expr::Time => s.push_str("time"),
            Expr::Der(v) => write!(
                s,
                "der({})",
                self.vars.get(*v).map_or("?", |v| v.name.as_str())
            )?,
            Expr::Unary(op, a) => {
                s.push_str(match op {
                    UnOp::Neg => "-",
                    UnOp::Plus => "+",
                    UnOp::Not => "not ",
                });
                self.write_expr(s, a, op.precedence() + 1)?;
            }
            Expr::Binary(op, a, b) => {
                let p = op.precedence();
                self.write_expr(s, a, if op.is_relation() { p + 1 } else { p })?;
                write!(s, " {} ", op.symbol())?;
                self.write_expr(s, b, p + 1)?;
            }
            Expr::If(branches, other) => {
                for (i, (c, v)) in branches.iter().enumerate() {
                    s.push_str(if i == 0 { "if " } else { " elseif " });
                    self.write_expr(s, c, 0)?;
                    s.push_str(" then ");
                    self.write_expr(s, v, 0)?;
                }
                s.push_str(" else ");
                self.write_expr(s, other, 0)?;
            }
            Expr::Builtin(b, args) => {
                write!(s, "{}(", b.name())?;
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        s.push_str(", ");
                    }
                    self.write_expr(s, a, 0)?;
                }
                s.push(')');
            }
        }
        if prec < min {
            s.push(')');
        }
        Ok(())
    }
}

/// A string's text with `"` and `\` escaped, as in a `.hyd` string.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out
}

/// A number as a modeller writes it: `870`, `0.05`, `2.8e-5`, `1.2e9`.
pub fn fmt_num(n: f64) -> String {
    let a = n.abs();
    if n == 0.0 || (1e-3..1e7).contains(&a) {
        format!("{n}")
    } else {
        format!("{n:e}")
    }
}
