//! The typed syntax tree of a `.hyd` file.
//!
//! Every node carries the [`Span`] it was parsed from. The tree keeps what the
//! pretty-printer needs to reproduce the same tree (section order, description
//! strings, annotations), but not layout or comments. The tree covers the
//! concrete syntax of Modelica 3.6 (appendix A of the specification): what the
//! compiler does not support yet is reported by the compiler, as "not
//! supported yet", never as a syntax error.

use crate::source::Span;

/// A whole file: an optional `within` clause and its classes.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredDefinition {
    pub within: Option<Within>,
    pub classes: Vec<ClassDef>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Within {
    /// `None` for a bare `within;` (the top level).
    pub name: Option<Name>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A dotted name such as `Hydraulics.Valves.Orifice`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Name {
    /// A leading dot: look the name up from the top level only.
    pub global: bool,
    pub parts: Vec<Ident>,
    pub span: Span,
}

impl Name {
    /// The name as written, `A.B.C`.
    pub fn dotted(&self) -> String {
        let mut s = String::new();
        if self.global {
            s.push('.');
        }
        for (i, p) in self.parts.iter().enumerate() {
            if i > 0 {
                s.push('.');
            }
            s.push_str(&p.name);
        }
        s
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClassKind {
    Model,
    Block,
    Connector,
    Function,
    Type,
    Package,
    Record,
    Class,
    /// `operator` (a package of operator functions, in an `operator record`)
    Operator,
}

impl ClassKind {
    pub fn keyword(self) -> &'static str {
        match self {
            ClassKind::Model => "model",
            ClassKind::Block => "block",
            ClassKind::Connector => "connector",
            ClassKind::Function => "function",
            ClassKind::Type => "type",
            ClassKind::Package => "package",
            ClassKind::Record => "record",
            ClassKind::Class => "class",
            ClassKind::Operator => "operator",
        }
    }
}

/// `pure` or `impure` before `function`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purity {
    Pure,
    Impure,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ClassDef {
    pub final_: bool,
    pub encapsulated: bool,
    pub partial: bool,
    /// `expandable connector`
    pub expandable: bool,
    /// `operator record`, `operator function`
    pub operator: bool,
    pub purity: Option<Purity>,
    pub kind: ClassKind,
    pub name: Ident,
    pub body: ClassBody,
    /// The prefixes of a class declared as an element of another class
    /// (`replaceable model Valve = Orifice constrainedby PartialTwoPort`).
    pub prefixes: ElementPrefixes,
    pub span: Span,
}

/// What can stand before a component or a nested class, besides `final`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ElementPrefixes {
    pub redeclare: bool,
    pub inner: bool,
    pub outer: bool,
    pub replaceable: bool,
    /// `constrainedby Name(…) "description"` of a replaceable element.
    pub constraint: Option<Constraint>,
}

/// `constrainedby PartialTwoPort(…) "description"`
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    pub name: Name,
    pub modification: Option<ClassMod>,
    pub comment: Comment,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ClassBody {
    /// `model M "description" … end M;`
    Long {
        description: Vec<StringLit>,
        /// Element lists and sections in source order.
        sections: Vec<Section>,
        /// Class annotations (`annotation(…);` among the elements or equations).
        annotations: Vec<ClassMod>,
        /// The name after `end`, checked against [`ClassDef::name`].
        end_name: Ident,
        /// `model extends Base(…) … end Base;`: the class extends the
        /// class of the same name it redeclares.
        extends: Option<ClassExtends>,
        /// `external "C" y = f(x) annotation(…);` of an external function.
        external: Option<Box<External>>,
    },
    /// `type Pressure = Real(unit = "Pa") "description";`
    Short {
        causality: Option<Causality>,
        base: Name,
        dims: Vec<Subscript>,
        modification: Option<ClassMod>,
        comment: Comment,
    },
    /// `type Mode = enumeration(lift "Lifting", hold, lower) "description";`
    Enumeration {
        literals: Vec<EnumLiteral>,
        /// `enumeration(:)`: a replaceable enumeration of any literals.
        open: bool,
        comment: Comment,
    },
    /// `type dx = der(x, t);`
    Der {
        base: Name,
        wrt: Vec<Ident>,
        comment: Comment,
    },
}

/// The modification of a class extension, `model extends Base(mods)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassExtends {
    pub modification: Option<ClassMod>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EnumLiteral {
    pub name: Ident,
    pub comment: Comment,
}

/// The external clause of a function.
#[derive(Debug, Clone, PartialEq)]
pub struct External {
    /// `"C"`, `"builtin"`, `"FORTRAN 77"`
    pub language: Option<StringLit>,
    pub call: Option<ExternalCall>,
    pub annotation: Option<ClassMod>,
    /// Annotations after the clause.
    pub annotations: Vec<ClassMod>,
    pub span: Span,
}

/// `y = name(args)` of an external clause.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalCall {
    pub output: Option<ComponentRef>,
    pub name: Ident,
    pub args: Vec<Expr>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Section {
    /// The elements before the first section keyword, or after `public`/`protected`.
    Elements {
        visibility: Visibility,
        /// True when the list was introduced by a `public`/`protected` keyword.
        explicit: bool,
        elements: Vec<Element>,
        span: Span,
    },
    Equations {
        initial: bool,
        equations: Vec<Equation>,
        span: Span,
    },
    Algorithm {
        initial: bool,
        statements: Vec<Statement>,
        span: Span,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visibility {
    Public,
    Protected,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Element {
    Import(Import),
    Extends(Extends),
    Class(Box<ClassDef>),
    Component(ComponentClause),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Import {
    pub kind: ImportKind,
    pub comment: Comment,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ImportKind {
    /// `import A.B.C;`
    Qualified(Name),
    /// `import X = A.B.C;`
    Renamed(Ident, Name),
    /// `import A.B.*;`
    Unqualified(Name),
    /// `import A.B.{C, D};`
    Multiple(Name, Vec<Ident>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Extends {
    pub base: Name,
    pub modification: Option<ClassMod>,
    pub annotation: Option<ClassMod>,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Discrete,
    Parameter,
    Constant,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connection {
    Flow,
    Stream,
}

/// `final parameter Real a = 1, b(start = 2) "doc";`
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentClause {
    pub final_: bool,
    pub prefixes: ElementPrefixes,
    pub connection: Option<Connection>,
    pub variability: Option<Variability>,
    pub causality: Option<Causality>,
    pub type_name: Name,
    /// Dimensions written after the type name (`Real[3] x;`).
    pub dims: Vec<Subscript>,
    pub components: Vec<ComponentDecl>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ComponentDecl {
    pub name: Ident,
    pub dims: Vec<Subscript>,
    pub modification: Option<Modification>,
    pub condition: Option<Expr>,
    pub comment: Comment,
    pub span: Span,
}

/// `(start = 1, fixed = true) = expr`, or `= expr`, or `:= expr`.
#[derive(Debug, Clone, PartialEq)]
pub struct Modification {
    pub class_mod: Option<ClassMod>,
    pub binding: Option<Expr>,
    pub span: Span,
}

/// A parenthesised list of modification arguments, also used for annotations.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMod {
    pub args: Vec<ModArg>,
    pub span: Span,
}

/// `each final name(…) = expr "doc"`, or an element in a modification:
/// `redeclare model Valve = VariableOrifice`, `redeclare Orifice v(A = 1e-5)`,
/// `replaceable Real x`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModArg {
    pub each: bool,
    pub final_: bool,
    /// The element modified, or the name of the element redeclared.
    pub name: Name,
    pub modification: Option<Modification>,
    pub description: Vec<StringLit>,
    /// `redeclare …`
    pub redeclare: bool,
    /// The element of a `redeclare` or `replaceable` argument: a short class
    /// definition or a component clause of one declaration (its
    /// `prefixes.replaceable` and `constraint` as written).
    pub element: Option<Box<Element>>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Comment {
    pub description: Vec<StringLit>,
    pub annotation: Option<ClassMod>,
}

/// A string literal; `value` is the text between the quotes, escapes as written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StringLit {
    pub value: String,
    pub span: Span,
}

impl StringLit {
    /// The string with Modelica's escape sequences resolved.
    pub fn unescaped(&self) -> String {
        unescape(&self.value)
    }
}

/// Resolve `\"`, `\\`, `\n`, `\t` and the other C escapes Modelica allows.
pub fn unescape(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some('r') => out.push('\r'),
            Some('a') => out.push('\u{7}'),
            Some('b') => out.push('\u{8}'),
            Some('f') => out.push('\u{c}'),
            Some('v') => out.push('\u{b}'),
            Some(o) => out.push(o),
            None => out.push('\\'),
        }
    }
    out
}

// ------------------------------------------------------------------ equations

#[derive(Debug, Clone, PartialEq)]
pub struct Equation {
    pub kind: EquationKind,
    pub comment: Comment,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EquationKind {
    /// `lhs = rhs;`
    Simple { lhs: Expr, rhs: Expr },
    /// `connect(a.p, b.p);`
    Connect { a: ComponentRef, b: ComponentRef },
    /// `if c then … elseif d then … else … end if;`
    If {
        branches: Vec<(Expr, Vec<Equation>)>,
        else_: Option<Vec<Equation>>,
    },
    /// `for i in 1:n loop … end for;`
    For {
        indices: Vec<ForIndex>,
        body: Vec<Equation>,
    },
    /// A call used as an equation: `assert(cond, "message");`
    Call { func: Name, args: Vec<Arg> },
    /// `when c then … elsewhen d then … end when;`
    When {
        branches: Vec<(Expr, Vec<Equation>)>,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct ForIndex {
    pub name: Ident,
    pub range: Option<Expr>,
}

// ------------------------------------------------------------------ statements

#[derive(Debug, Clone, PartialEq)]
pub struct Statement {
    pub kind: StatementKind,
    pub comment: Comment,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum StatementKind {
    /// `target := value;`
    Assign {
        target: ComponentRef,
        value: Expr,
    },
    /// `f(args);`
    Call {
        func: Name,
        args: Vec<Arg>,
    },
    If {
        branches: Vec<(Expr, Vec<Statement>)>,
        else_: Option<Vec<Statement>>,
    },
    For {
        indices: Vec<ForIndex>,
        body: Vec<Statement>,
    },
    While {
        condition: Expr,
        body: Vec<Statement>,
    },
    /// `when c then … elsewhen d then … end when;`
    When {
        branches: Vec<(Expr, Vec<Statement>)>,
    },
    /// `(a, , b) := f(x);`: the outputs of a call, `None` where skipped.
    AssignTuple {
        targets: Vec<Option<ComponentRef>>,
        func: Name,
        args: Vec<Arg>,
    },
    Return,
    Break,
}

// ------------------------------------------------------------------ expressions

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// An integer literal.
    Integer(i64),
    /// A real literal; `text` is the literal as written (kept for printing).
    Real {
        value: f64,
        text: String,
    },
    Bool(bool),
    String(StringLit),
    /// A component reference, including `time`.
    Ref(ComponentRef),
    /// A call of a built-in or user function, including `der(x)`, `noEvent(e)`.
    Call {
        func: Name,
        args: Vec<Arg>,
    },
    Unary {
        op: UnOp,
        operand: Box<Expr>,
    },
    Binary {
        op: BinOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
    /// `if c1 then e1 elseif c2 then e2 else e3`
    If {
        branches: Vec<(Expr, Expr)>,
        else_: Box<Expr>,
    },
    /// `{a, b, c}`
    Array(Vec<Expr>),
    /// `start:stop` or `start:step:stop`
    Range {
        start: Box<Expr>,
        step: Option<Box<Expr>>,
        stop: Box<Expr>,
    },
    /// `[a, b; c, d]`: rows of a matrix.
    Matrix(Vec<Vec<Expr>>),
    /// `end` inside a subscript: the size of the dimension.
    End,
    /// `(a, , b)`: the outputs of a multi-output call on the left of `=` or
    /// `:=`, `None` where skipped.
    Tuple(Vec<Option<Expr>>),
    /// A reduction `sum(x[i]^2 for i in 1:n)`.
    Reduce {
        func: Name,
        body: Box<Expr>,
        indices: Vec<ForIndex>,
    },
    /// An array comprehension `{f(i) for i in 1:n}`.
    Comprehension {
        body: Box<Expr>,
        indices: Vec<ForIndex>,
    },
    /// `function f(k = 1)`: a function with some inputs bound, passed as
    /// an argument.
    PartialApplication {
        func: Name,
        args: Vec<(Ident, Expr)>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Plus,
    Not,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Or,
    And,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    /// The element-wise operators `.+ .- .* ./ .^`.
    EAdd,
    ESub,
    EMul,
    EDiv,
    EPow,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Or => "or",
            BinOp::And => "and",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "<>",
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::EAdd => ".+",
            BinOp::ESub => ".-",
            BinOp::EMul => ".*",
            BinOp::EDiv => "./",
            BinOp::EPow => ".^",
        }
    }

    /// Binding strength, higher binds tighter (Modelica's operator table).
    pub fn precedence(self) -> u8 {
        match self {
            BinOp::Or => 1,
            BinOp::And => 2,
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => 4,
            BinOp::Add | BinOp::Sub | BinOp::EAdd | BinOp::ESub => 5,
            BinOp::Mul | BinOp::Div | BinOp::EMul | BinOp::EDiv => 7,
            BinOp::Pow | BinOp::EPow => 8,
        }
    }

    pub fn is_relation(self) -> bool {
        self.precedence() == 4
    }

    /// The scalar operator of an element-wise one (`.*` is `*` on scalars),
    /// else the operator itself.
    pub fn scalar(self) -> BinOp {
        match self {
            BinOp::EAdd => BinOp::Add,
            BinOp::ESub => BinOp::Sub,
            BinOp::EMul => BinOp::Mul,
            BinOp::EDiv => BinOp::Div,
            BinOp::EPow => BinOp::Pow,
            op => op,
        }
    }

    /// `^` or `.^`, which do not chain.
    pub fn is_power(self) -> bool {
        self.precedence() == 8
    }
}

impl UnOp {
    pub fn precedence(self) -> u8 {
        match self {
            UnOp::Not => 3,
            UnOp::Neg | UnOp::Plus => 6,
        }
    }
}

/// A function-call argument, positional or named.
#[derive(Debug, Clone, PartialEq)]
pub enum Arg {
    Positional(Expr),
    Named(Ident, Expr),
}

/// `a.b[1].c`
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentRef {
    pub global: bool,
    pub parts: Vec<RefPart>,
    pub span: Span,
}

impl ComponentRef {
    /// The reference as written, without subscripts: `a.b.c`.
    pub fn dotted(&self) -> String {
        let mut s = String::new();
        if self.global {
            s.push('.');
        }
        for (i, p) in self.parts.iter().enumerate() {
            if i > 0 {
                s.push('.');
            }
            s.push_str(&p.name.name);
        }
        s
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RefPart {
    pub name: Ident,
    pub subscripts: Vec<Subscript>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Subscript {
    /// `:`
    All(Span),
    Expr(Expr),
}

// ------------------------------------------------------------------ span walking

/// Visit every span in a tree mutably. Used to compare trees modulo positions
/// (the print/parse round trip) and to move trees between files.
pub trait Spans {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span));

    /// Set every span to the default, so that two trees compare by content.
    fn clear_spans(&mut self) {
        self.spans_mut(&mut |s| *s = Span::default());
    }
}

impl Spans for Span {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        f(self)
    }
}

impl<T: Spans> Spans for Vec<T> {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        for x in self {
            x.spans_mut(f)
        }
    }
}

impl<T: Spans> Spans for Option<T> {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        if let Some(x) = self {
            x.spans_mut(f)
        }
    }
}

impl<T: Spans> Spans for Box<T> {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        (**self).spans_mut(f)
    }
}

impl<A: Spans, B: Spans> Spans for (A, B) {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        self.0.spans_mut(f);
        self.1.spans_mut(f);
    }
}

/// Implements [`Spans`] for a struct by visiting the listed fields.
macro_rules! spans_struct {
    ($t:ty { $($field:ident),* }) => {
        impl Spans for $t {
            fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
                $( self.$field.spans_mut(f); )*
            }
        }
    };
}

spans_struct!(StoredDefinition {
    within,
    classes,
    span
});
spans_struct!(Within { name, span });
spans_struct!(Ident { span });
spans_struct!(Name { parts, span });
spans_struct!(ClassDef {
    name,
    body,
    prefixes,
    span
});
spans_struct!(ElementPrefixes { constraint });
spans_struct!(Constraint {
    name,
    modification,
    comment
});
spans_struct!(ClassExtends { modification });
spans_struct!(EnumLiteral { name, comment });
spans_struct!(External {
    language,
    call,
    annotation,
    annotations,
    span
});
spans_struct!(ExternalCall { output, name, args });
spans_struct!(Import {
    kind,
    comment,
    span
});
spans_struct!(Extends {
    base,
    modification,
    annotation,
    span
});
spans_struct!(ComponentClause {
    prefixes,
    type_name,
    dims,
    components,
    span
});
spans_struct!(ComponentDecl {
    name,
    dims,
    modification,
    condition,
    comment,
    span
});
spans_struct!(Modification {
    class_mod,
    binding,
    span
});
spans_struct!(ClassMod { args, span });
spans_struct!(ModArg {
    name,
    modification,
    description,
    element,
    span
});
spans_struct!(Comment {
    description,
    annotation
});
spans_struct!(StringLit { span });
spans_struct!(Equation {
    kind,
    comment,
    span
});
spans_struct!(ForIndex { name, range });
spans_struct!(Statement {
    kind,
    comment,
    span
});
spans_struct!(Expr { kind, span });
spans_struct!(ComponentRef { parts, span });
spans_struct!(RefPart { name, subscripts });

impl Spans for ClassBody {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            ClassBody::Long {
                description,
                sections,
                annotations,
                end_name,
                extends,
                external,
            } => {
                description.spans_mut(f);
                sections.spans_mut(f);
                annotations.spans_mut(f);
                end_name.spans_mut(f);
                extends.spans_mut(f);
                external.spans_mut(f);
            }
            ClassBody::Short {
                base,
                dims,
                modification,
                comment,
                ..
            } => {
                base.spans_mut(f);
                dims.spans_mut(f);
                modification.spans_mut(f);
                comment.spans_mut(f);
            }
            ClassBody::Enumeration {
                literals, comment, ..
            } => {
                literals.spans_mut(f);
                comment.spans_mut(f);
            }
            ClassBody::Der { base, wrt, comment } => {
                base.spans_mut(f);
                wrt.spans_mut(f);
                comment.spans_mut(f);
            }
        }
    }
}

impl Spans for Section {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            Section::Elements { elements, span, .. } => {
                elements.spans_mut(f);
                span.spans_mut(f);
            }
            Section::Equations {
                equations, span, ..
            } => {
                equations.spans_mut(f);
                span.spans_mut(f);
            }
            Section::Algorithm {
                statements, span, ..
            } => {
                statements.spans_mut(f);
                span.spans_mut(f);
            }
        }
    }
}

impl Spans for Element {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            Element::Import(x) => x.spans_mut(f),
            Element::Extends(x) => x.spans_mut(f),
            Element::Class(x) => x.spans_mut(f),
            Element::Component(x) => x.spans_mut(f),
        }
    }
}

impl Spans for ImportKind {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            ImportKind::Qualified(n) | ImportKind::Unqualified(n) => n.spans_mut(f),
            ImportKind::Renamed(i, n) => {
                i.spans_mut(f);
                n.spans_mut(f);
            }
            ImportKind::Multiple(n, is) => {
                n.spans_mut(f);
                is.spans_mut(f);
            }
        }
    }
}

impl Spans for EquationKind {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            EquationKind::Simple { lhs, rhs } => {
                lhs.spans_mut(f);
                rhs.spans_mut(f);
            }
            EquationKind::Connect { a, b } => {
                a.spans_mut(f);
                b.spans_mut(f);
            }
            EquationKind::If { branches, else_ } => {
                branches.spans_mut(f);
                else_.spans_mut(f);
            }
            EquationKind::For { indices, body } => {
                indices.spans_mut(f);
                body.spans_mut(f);
            }
            EquationKind::Call { func, args } => {
                func.spans_mut(f);
                args.spans_mut(f);
            }
            EquationKind::When { branches } => branches.spans_mut(f),
        }
    }
}

impl Spans for StatementKind {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            StatementKind::Assign { target, value } => {
                target.spans_mut(f);
                value.spans_mut(f);
            }
            StatementKind::Call { func, args } => {
                func.spans_mut(f);
                args.spans_mut(f);
            }
            StatementKind::If { branches, else_ } => {
                branches.spans_mut(f);
                else_.spans_mut(f);
            }
            StatementKind::For { indices, body } => {
                indices.spans_mut(f);
                body.spans_mut(f);
            }
            StatementKind::While { condition, body } => {
                condition.spans_mut(f);
                body.spans_mut(f);
            }
            StatementKind::When { branches } => branches.spans_mut(f),
            StatementKind::AssignTuple {
                targets,
                func,
                args,
            } => {
                targets.spans_mut(f);
                func.spans_mut(f);
                args.spans_mut(f);
            }
            StatementKind::Return | StatementKind::Break => {}
        }
    }
}

impl Spans for ExprKind {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            ExprKind::Integer(_) | ExprKind::Real { .. } | ExprKind::Bool(_) => {}
            ExprKind::String(s) => s.spans_mut(f),
            ExprKind::Ref(r) => r.spans_mut(f),
            ExprKind::Call { func, args } => {
                func.spans_mut(f);
                args.spans_mut(f);
            }
            ExprKind::Unary { operand, .. } => operand.spans_mut(f),
            ExprKind::Binary { lhs, rhs, .. } => {
                lhs.spans_mut(f);
                rhs.spans_mut(f);
            }
            ExprKind::If { branches, else_ } => {
                branches.spans_mut(f);
                else_.spans_mut(f);
            }
            ExprKind::Array(xs) => xs.spans_mut(f),
            ExprKind::Range { start, step, stop } => {
                start.spans_mut(f);
                step.spans_mut(f);
                stop.spans_mut(f);
            }
            ExprKind::Matrix(rows) => rows.spans_mut(f),
            ExprKind::End => {}
            ExprKind::Tuple(xs) => xs.spans_mut(f),
            ExprKind::Reduce {
                func,
                body,
                indices,
            } => {
                func.spans_mut(f);
                body.spans_mut(f);
                indices.spans_mut(f);
            }
            ExprKind::Comprehension { body, indices } => {
                body.spans_mut(f);
                indices.spans_mut(f);
            }
            ExprKind::PartialApplication { func, args } => {
                func.spans_mut(f);
                args.spans_mut(f);
            }
        }
    }
}

impl Spans for Arg {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            Arg::Positional(e) => e.spans_mut(f),
            Arg::Named(i, e) => {
                i.spans_mut(f);
                e.spans_mut(f);
            }
        }
    }
}

impl Spans for Subscript {
    fn spans_mut(&mut self, f: &mut dyn FnMut(&mut Span)) {
        match self {
            Subscript::All(s) => s.spans_mut(f),
            Subscript::Expr(e) => e.spans_mut(f),
        }
    }
}
