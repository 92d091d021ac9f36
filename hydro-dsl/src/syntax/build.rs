//! From pest's parse tree to the typed AST.
//!
//! The grammar guarantees the shape of every pair, so the walk below only
//! matches on rule names; a shape it does not expect is an internal error that
//! is reported as a diagnostic rather than a panic.

use super::tree::{Children, Pair};

use super::Rule;
use crate::ast::*;
use crate::diagnostic::Diagnostic;
use crate::source::{FileId, Span};

type R<T> = Result<T, Diagnostic>;

pub(super) struct Builder {
    pub file: FileId,
    /// Problems that do not stop the build (a mismatched `end` name).
    pub diagnostics: Vec<Diagnostic>,
}

fn prefix_op(p: &Pair<'_>) -> Option<UnOp> {
    if p.as_rule() != Rule::prefix_op {
        return None;
    }
    Some(match p.as_str() {
        "-" => UnOp::Neg,
        "+" => UnOp::Plus,
        _ => UnOp::Not,
    })
}

fn infix_op(p: &Pair<'_>) -> Option<BinOp> {
    if p.as_rule() != Rule::infix_op {
        return None;
    }
    Some(match p.as_str() {
        "or" => BinOp::Or,
        "and" => BinOp::And,
        "<" => BinOp::Lt,
        "<=" => BinOp::Le,
        ">" => BinOp::Gt,
        ">=" => BinOp::Ge,
        "==" => BinOp::Eq,
        "<>" => BinOp::Ne,
        "+" => BinOp::Add,
        "-" => BinOp::Sub,
        "*" => BinOp::Mul,
        "/" => BinOp::Div,
        _ => BinOp::Pow,
    })
}

/// The span of a pair, without the whitespace pest lets a rule end with.
/// (Byte by byte: the blanks are ASCII, and no byte of a multi-byte
/// character is one of them.)
fn span_of(file: FileId, pair: &Pair<'_>) -> Span {
    let s = pair.as_str().as_bytes();
    let mut n = s.len();
    while n > 0 && matches!(s[n - 1], b' ' | b'\t' | b'\r' | b'\n' | 0x0c) {
        n -= 1;
    }
    Span::new(file, pair.start(), pair.start() + n)
}

/// Token rules that carry no information once the tree is built: those the
/// tree leaves out, and `:` (kept there for the subscript `[:]`).
fn is_punct(rule: Rule) -> bool {
    super::tree::dropped(rule) || rule == Rule::COLON
}

/// The meaningful children of a pair.
fn kids(pair: Pair<'_>) -> impl Iterator<Item = Pair<'_>> {
    pair.into_inner().filter(|p| !is_punct(p.as_rule()))
}

impl Builder {
    pub fn new(file: FileId) -> Builder {
        Builder {
            file,
            diagnostics: Vec::new(),
        }
    }

    fn span(&self, pair: &Pair<'_>) -> Span {
        span_of(self.file, pair)
    }

    fn internal(&self, pair: &Pair<'_>) -> Diagnostic {
        Diagnostic::error(
            format!(
                "internal error: unexpected syntax node {:?}",
                pair.as_rule()
            ),
            self.span(pair),
            "while reading this",
        )
        .with_help("this is a bug in hydro; please report it with this file")
    }

    fn missing(&self, span: Span, what: &str) -> Diagnostic {
        Diagnostic::error(
            format!("internal error: {what} missing from the syntax tree"),
            span,
            "while reading this",
        )
        .with_help("this is a bug in hydro; please report it with this file")
    }

    // -------------------------------------------------------------- files, classes

    pub fn stored_definition(&mut self, pair: Pair<'_>) -> R<StoredDefinition> {
        let span = self.span(&pair);
        let mut within = None;
        let mut classes = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::within_clause => {
                    let wspan = self.span(&p);
                    let name = kids(p)
                        .find(|q| q.as_rule() == Rule::name)
                        .map(|n| self.name(n))
                        .transpose()?;
                    within = Some(Within { name, span: wspan });
                }
                Rule::top_class => {
                    let mut final_ = false;
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::final_kw => final_ = true,
                            Rule::class_definition => {
                                let mut c = self.class_definition(q)?;
                                c.final_ = final_;
                                classes.push(c);
                            }
                            _ => return Err(self.internal(&q)),
                        }
                    }
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(StoredDefinition {
            within,
            classes,
            span,
        })
    }

    fn class_definition(&mut self, pair: Pair<'_>) -> R<ClassDef> {
        let span = self.span(&pair);
        let mut encapsulated = false;
        let mut partial = false;
        let mut kind = ClassKind::Model;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::encapsulated_kw => encapsulated = true,
                Rule::partial_kw => partial = true,
                Rule::class_kind => kind = self.class_kind(p)?,
                Rule::long_class => {
                    let (name, body) = self.long_class(p)?;
                    return Ok(ClassDef {
                        final_: false,
                        encapsulated,
                        partial,
                        kind,
                        name,
                        body,
                        span,
                    });
                }
                Rule::short_class => {
                    let (name, body) = self.short_class(p)?;
                    return Ok(ClassDef {
                        final_: false,
                        encapsulated,
                        partial,
                        kind,
                        name,
                        body,
                        span,
                    });
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Err(self.missing(span, "class body"))
    }

    fn class_kind(&self, pair: Pair<'_>) -> R<ClassKind> {
        let span = self.span(&pair);
        let Some(p) = kids(pair).next() else {
            return Err(self.missing(span, "class kind"));
        };
        Ok(match p.as_rule() {
            Rule::model_kw => ClassKind::Model,
            Rule::block_kw => ClassKind::Block,
            Rule::connector_kw => ClassKind::Connector,
            Rule::function_kw => ClassKind::Function,
            Rule::type_kw => ClassKind::Type,
            Rule::package_kw => ClassKind::Package,
            Rule::record_kw => ClassKind::Record,
            Rule::class_kw => ClassKind::Class,
            _ => return Err(self.internal(&p)),
        })
    }

    fn long_class(&mut self, pair: Pair<'_>) -> R<(Ident, ClassBody)> {
        let span = self.span(&pair);
        let mut name = None;
        let mut end_name = None;
        let mut description = Vec::new();
        let mut sections = Vec::new();
        let mut annotations = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::IDENT if name.is_none() => name = Some(self.ident(&p)),
                Rule::IDENT => end_name = Some(self.ident(&p)),
                Rule::description => description = self.description(p)?,
                Rule::composition => self.composition(p, &mut sections, &mut annotations)?,
                Rule::end_kw => {}
                _ => return Err(self.internal(&p)),
            }
        }
        let (Some(name), Some(end_name)) = (name, end_name) else {
            return Err(self.missing(span, "class name"));
        };
        if name.name != end_name.name {
            self.diagnostics.push(
                Diagnostic::error(
                    format!(
                        "`end {}` does not match the class name `{}`",
                        end_name.name, name.name
                    ),
                    end_name.span,
                    format!("expected `end {};`", name.name),
                )
                .with_label(name.span, "the class is opened here")
                .with_help(format!(
                    "a class ends with its own name: write `end {};`",
                    name.name
                )),
            );
        }
        Ok((
            name,
            ClassBody::Long {
                description,
                sections,
                annotations,
                end_name,
            },
        ))
    }

    fn short_class(&mut self, pair: Pair<'_>) -> R<(Ident, ClassBody)> {
        let span = self.span(&pair);
        let mut name = None;
        let mut causality = None;
        let mut base = None;
        let mut dims = Vec::new();
        let mut modification = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::IDENT => name = Some(self.ident(&p)),
                Rule::base_prefix => {
                    for q in kids(p) {
                        causality = Some(self.causality(&q)?);
                    }
                }
                Rule::type_name => base = Some(self.type_name(p)?),
                Rule::array_subscripts => dims = self.subscripts(p)?,
                Rule::class_modification => modification = Some(self.class_mod(p)?),
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let (Some(name), Some(base)) = (name, base) else {
            return Err(self.missing(span, "short class name"));
        };
        Ok((
            name,
            ClassBody::Short {
                causality,
                base,
                dims,
                modification,
                comment,
            },
        ))
    }

    fn composition(
        &mut self,
        pair: Pair<'_>,
        sections: &mut Vec<Section>,
        annotations: &mut Vec<ClassMod>,
    ) -> R<()> {
        for p in kids(pair) {
            match p.as_rule() {
                Rule::element_list => {
                    let span = self.span(&p);
                    let elements = self.element_list(p, annotations)?;
                    if !elements.is_empty() {
                        sections.push(Section::Elements {
                            visibility: Visibility::Public,
                            explicit: false,
                            elements,
                            span,
                        });
                    }
                }
                Rule::public_section | Rule::protected_section => {
                    let span = self.span(&p);
                    let visibility = if p.as_rule() == Rule::public_section {
                        Visibility::Public
                    } else {
                        Visibility::Protected
                    };
                    let mut elements = Vec::new();
                    for q in kids(p) {
                        if q.as_rule() == Rule::element_list {
                            elements = self.element_list(q, annotations)?;
                        }
                    }
                    sections.push(Section::Elements {
                        visibility,
                        explicit: true,
                        elements,
                        span,
                    });
                }
                Rule::equation_section => {
                    let span = self.span(&p);
                    let mut initial = false;
                    let mut equations = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::initial_kw => initial = true,
                            Rule::equation_kw => {}
                            Rule::annotation_clause => annotations.push(self.annotation(q)?),
                            Rule::equation => equations.push(self.equation(q)?),
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    sections.push(Section::Equations {
                        initial,
                        equations,
                        span,
                    });
                }
                Rule::algorithm_section => {
                    let span = self.span(&p);
                    let mut initial = false;
                    let mut statements = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::initial_kw => initial = true,
                            Rule::algorithm_kw => {}
                            Rule::annotation_clause => annotations.push(self.annotation(q)?),
                            Rule::statement => statements.push(self.statement(q)?),
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    sections.push(Section::Algorithm {
                        initial,
                        statements,
                        span,
                    });
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(())
    }

    fn element_list(&mut self, pair: Pair<'_>, annotations: &mut Vec<ClassMod>) -> R<Vec<Element>> {
        let mut out = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::annotation_clause => annotations.push(self.annotation(p)?),
                Rule::element => out.push(self.element(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(out)
    }

    // -------------------------------------------------------------- elements

    fn element(&mut self, pair: Pair<'_>) -> R<Element> {
        let span = self.span(&pair);
        let Some(p) = kids(pair).next() else {
            return Err(self.missing(span, "element"));
        };
        match p.as_rule() {
            Rule::import_clause => Ok(Element::Import(self.import(p)?)),
            Rule::extends_clause => Ok(Element::Extends(self.extends(p)?)),
            Rule::class_element => {
                let mut final_ = false;
                for q in kids(p) {
                    match q.as_rule() {
                        Rule::final_kw => final_ = true,
                        Rule::class_definition => {
                            let mut c = self.class_definition(q)?;
                            c.final_ = final_;
                            return Ok(Element::Class(Box::new(c)));
                        }
                        _ => return Err(self.internal(&q)),
                    }
                }
                Err(self.missing(span, "class definition"))
            }
            Rule::component_clause => Ok(Element::Component(self.component_clause(p)?)),
            _ => Err(self.internal(&p)),
        }
    }

    fn import(&mut self, pair: Pair<'_>) -> R<Import> {
        let span = self.span(&pair);
        let mut kind = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::import_kw => {}
                Rule::import_renamed => {
                    let mut alias = None;
                    let mut target = None;
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::IDENT => alias = Some(self.ident(&q)),
                            Rule::name => target = Some(self.name(q)?),
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    if let (Some(a), Some(t)) = (alias, target) {
                        kind = Some(ImportKind::Renamed(a, t));
                    }
                }
                Rule::import_path => {
                    let mut path = None;
                    let mut star = false;
                    let mut list = Vec::new();
                    let mut braces = false;
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::name => path = Some(self.name(q)?),
                            Rule::DOT => {}
                            Rule::STAR => star = true,
                            Rule::IDENT => {
                                braces = true;
                                list.push(self.ident(&q));
                            }
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    if let Some(path) = path {
                        kind = Some(if star {
                            ImportKind::Unqualified(path)
                        } else if braces {
                            ImportKind::Multiple(path, list)
                        } else {
                            ImportKind::Qualified(path)
                        });
                    }
                }
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(kind) = kind else {
            return Err(self.missing(span, "import path"));
        };
        Ok(Import {
            kind,
            comment,
            span,
        })
    }

    fn extends(&mut self, pair: Pair<'_>) -> R<Extends> {
        let span = self.span(&pair);
        let mut base = None;
        let mut modification = None;
        let mut annotation = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::extends_kw => {}
                Rule::type_name => base = Some(self.type_name(p)?),
                Rule::class_modification => modification = Some(self.class_mod(p)?),
                Rule::annotation_clause => annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(base) = base else {
            return Err(self.missing(span, "base class"));
        };
        Ok(Extends {
            base,
            modification,
            annotation,
            span,
        })
    }

    fn causality(&self, p: &Pair<'_>) -> R<Causality> {
        match p.as_rule() {
            Rule::input_kw => Ok(Causality::Input),
            Rule::output_kw => Ok(Causality::Output),
            _ => Err(self.internal(p)),
        }
    }

    fn component_clause(&mut self, pair: Pair<'_>) -> R<ComponentClause> {
        let span = self.span(&pair);
        let mut clause = ComponentClause {
            final_: false,
            connection: None,
            variability: None,
            causality: None,
            type_name: Name {
                global: false,
                parts: Vec::new(),
                span,
            },
            dims: Vec::new(),
            components: Vec::new(),
            span,
        };
        for p in kids(pair) {
            match p.as_rule() {
                Rule::final_kw => clause.final_ = true,
                // The type prefixes (the grammar's silent type_prefix).
                Rule::flow_kw => clause.connection = Some(Connection::Flow),
                Rule::stream_kw => clause.connection = Some(Connection::Stream),
                Rule::discrete_kw => clause.variability = Some(Variability::Discrete),
                Rule::parameter_kw => clause.variability = Some(Variability::Parameter),
                Rule::constant_kw => clause.variability = Some(Variability::Constant),
                Rule::input_kw | Rule::output_kw => clause.causality = Some(self.causality(&p)?),
                Rule::type_name => clause.type_name = self.type_name(p)?,
                Rule::array_subscripts => clause.dims = self.subscripts(p)?,
                Rule::component_list => {
                    for q in kids(p) {
                        clause.components.push(self.component_decl(q)?);
                    }
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(clause)
    }

    fn component_decl(&mut self, pair: Pair<'_>) -> R<ComponentDecl> {
        let span = self.span(&pair);
        let mut name = None;
        let mut dims = Vec::new();
        let mut modification = None;
        let mut condition = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::IDENT => name = Some(self.ident(&p)),
                Rule::array_subscripts => dims = self.subscripts(p)?,
                Rule::modification => modification = Some(self.modification(p)?),
                Rule::condition_attribute => {
                    for q in kids(p) {
                        if q.as_rule() == Rule::expression {
                            condition = Some(self.expression(q)?);
                        }
                    }
                }
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(name) = name else {
            return Err(self.missing(span, "component name"));
        };
        Ok(ComponentDecl {
            name,
            dims,
            modification,
            condition,
            comment,
            span,
        })
    }

    fn modification(&mut self, pair: Pair<'_>) -> R<Modification> {
        let span = self.span(&pair);
        let mut class_mod = None;
        let mut binding = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::class_modification => class_mod = Some(self.class_mod(p)?),
                Rule::expression => binding = Some(self.expression(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(Modification {
            class_mod,
            binding,
            span,
        })
    }

    fn class_mod(&mut self, pair: Pair<'_>) -> R<ClassMod> {
        let span = self.span(&pair);
        let mut args = Vec::new();
        for p in kids(pair) {
            let aspan = self.span(&p);
            let mut arg = ModArg {
                each: false,
                final_: false,
                name: Name {
                    global: false,
                    parts: Vec::new(),
                    span: aspan,
                },
                modification: None,
                description: Vec::new(),
                span: aspan,
            };
            for q in kids(p) {
                match q.as_rule() {
                    Rule::each_kw => arg.each = true,
                    Rule::final_kw => arg.final_ = true,
                    Rule::name => arg.name = self.name(q)?,
                    Rule::modification => arg.modification = Some(self.modification(q)?),
                    Rule::description => arg.description = self.description(q)?,
                    _ => return Err(self.internal(&q)),
                }
            }
            args.push(arg);
        }
        Ok(ClassMod { args, span })
    }

    fn annotation(&mut self, pair: Pair<'_>) -> R<ClassMod> {
        let span = self.span(&pair);
        for p in kids(pair) {
            if p.as_rule() == Rule::class_modification {
                return self.class_mod(p);
            }
        }
        Err(self.missing(span, "annotation body"))
    }

    fn description(&mut self, pair: Pair<'_>) -> R<Vec<StringLit>> {
        Ok(kids(pair).map(|p| self.string(&p)).collect())
    }

    fn string(&self, p: &Pair<'_>) -> StringLit {
        let s = p.as_str();
        StringLit {
            value: s
                .get(1..s.len().saturating_sub(1))
                .unwrap_or("")
                .to_string(),
            span: self.span(p),
        }
    }

    // -------------------------------------------------------------- equations

    fn equation(&mut self, pair: Pair<'_>) -> R<Equation> {
        let span = self.span(&pair);
        let mut kind = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::simple_equation => {
                    let mut it = kids(p);
                    let (Some(l), Some(r)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "equation side"));
                    };
                    kind = Some(EquationKind::Simple {
                        lhs: self.simple_expression(l)?,
                        rhs: self.expression(r)?,
                    });
                }
                Rule::call_equation => {
                    let (func, args) = self.call_parts(p)?;
                    kind = Some(EquationKind::Call { func, args });
                }
                Rule::connect_clause => {
                    let mut refs = Vec::new();
                    for q in kids(p) {
                        if q.as_rule() == Rule::component_reference {
                            refs.push(self.component_ref(q)?);
                        }
                    }
                    let mut it = refs.into_iter();
                    let (Some(a), Some(b)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "connect argument"));
                    };
                    kind = Some(EquationKind::Connect { a, b });
                }
                Rule::if_equation => {
                    let (branches, else_) =
                        self.if_parts(p, span, Rule::eq_branch, Rule::eq_block, Self::eq_block)?;
                    kind = Some(EquationKind::If { branches, else_ });
                }
                Rule::for_equation => {
                    let (indices, body) = self.for_parts(p, Rule::eq_block, Self::eq_block)?;
                    kind = Some(EquationKind::For { indices, body });
                }
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(kind) = kind else {
            return Err(self.missing(span, "equation"));
        };
        Ok(Equation {
            kind,
            comment,
            span,
        })
    }

    /// The branches and the else block of an if-equation or if-statement.
    #[allow(clippy::type_complexity)]
    fn if_parts<T>(
        &mut self,
        pair: Pair<'_>,
        span: Span,
        branch_rule: Rule,
        block_rule: Rule,
        block: fn(&mut Self, Pair<'_>) -> R<Vec<T>>,
    ) -> R<(Vec<(Expr, Vec<T>)>, Option<Vec<T>>)> {
        let mut branches = Vec::new();
        let mut else_ = None;
        for q in kids(pair) {
            match q.as_rule() {
                r if r == branch_rule => {
                    let mut it = kids(q);
                    let (Some(c), Some(_then), Some(b)) = (it.next(), it.next(), it.next()) else {
                        return Err(self.missing(span, "if branch"));
                    };
                    branches.push((self.expression(c)?, block(self, b)?));
                }
                r if r == block_rule => else_ = Some(block(self, q)?),
                Rule::if_kw | Rule::elseif_kw | Rule::else_kw | Rule::end_kw => {}
                _ => return Err(self.internal(&q)),
            }
        }
        Ok((branches, else_))
    }

    /// The indices and the body of a for-equation or for-statement.
    fn for_parts<T>(
        &mut self,
        pair: Pair<'_>,
        block_rule: Rule,
        block: fn(&mut Self, Pair<'_>) -> R<Vec<T>>,
    ) -> R<(Vec<ForIndex>, Vec<T>)> {
        let mut indices = Vec::new();
        let mut body = Vec::new();
        for q in kids(pair) {
            match q.as_rule() {
                Rule::for_indices => indices = self.for_indices(q)?,
                r if r == block_rule => body = block(self, q)?,
                Rule::for_kw | Rule::loop_kw | Rule::end_kw => {}
                _ => return Err(self.internal(&q)),
            }
        }
        Ok((indices, body))
    }

    fn eq_block(&mut self, pair: Pair<'_>) -> R<Vec<Equation>> {
        kids(pair).map(|p| self.equation(p)).collect()
    }

    fn for_indices(&mut self, pair: Pair<'_>) -> R<Vec<ForIndex>> {
        let mut out = Vec::new();
        for p in kids(pair) {
            let mut name = None;
            let mut range = None;
            for q in kids(p) {
                match q.as_rule() {
                    Rule::IDENT => name = Some(self.ident(&q)),
                    Rule::in_kw => {}
                    Rule::expression => range = Some(self.expression(q)?),
                    _ => return Err(self.internal(&q)),
                }
            }
            if let Some(name) = name {
                out.push(ForIndex { name, range });
            }
        }
        Ok(out)
    }

    fn call_parts(&mut self, pair: Pair<'_>) -> R<(Name, Vec<Arg>)> {
        let span = self.span(&pair);
        let mut func = None;
        let mut args = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::name => func = Some(self.name(p)?),
                Rule::initial_kw => {
                    let s = self.span(&p);
                    func = Some(Name {
                        global: false,
                        parts: vec![Ident {
                            name: "initial".into(),
                            span: s,
                        }],
                        span: s,
                    });
                }
                Rule::function_call_args => args = self.call_args(p)?,
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(func) = func else {
            return Err(self.missing(span, "function name"));
        };
        Ok((func, args))
    }

    fn call_args(&mut self, pair: Pair<'_>) -> R<Vec<Arg>> {
        let mut args = Vec::new();
        for p in kids(pair) {
            let span = self.span(&p);
            let Some(q) = kids(p).next() else {
                return Err(self.missing(span, "argument"));
            };
            match q.as_rule() {
                Rule::named_argument => {
                    let mut it = kids(q);
                    let (Some(n), Some(e)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "named argument"));
                    };
                    args.push(Arg::Named(self.ident(&n), self.expression(e)?));
                }
                Rule::expression => {
                    if let Some(Arg::Named(n, _)) = args.last() {
                        return Err(Diagnostic::error(
                            "a positional argument cannot follow a named one",
                            span,
                            "positional argument",
                        )
                        .with_label(n.span, "named argument")
                        .with_help("put the positional arguments first: `f(1, d = 2)`"));
                    }
                    args.push(Arg::Positional(self.expression(q)?))
                }
                _ => return Err(self.internal(&q)),
            }
        }
        Ok(args)
    }

    // -------------------------------------------------------------- statements

    fn statement(&mut self, pair: Pair<'_>) -> R<Statement> {
        let span = self.span(&pair);
        let mut kind = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::assign_statement => {
                    let mut it = kids(p);
                    let (Some(t), Some(v)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "assignment"));
                    };
                    kind = Some(StatementKind::Assign {
                        target: self.component_ref(t)?,
                        value: self.expression(v)?,
                    });
                }
                Rule::call_statement => {
                    let (func, args) = self.call_parts(p)?;
                    kind = Some(StatementKind::Call { func, args });
                }
                Rule::if_statement => {
                    let (branches, else_) =
                        self.if_parts(p, span, Rule::st_branch, Rule::st_block, Self::st_block)?;
                    kind = Some(StatementKind::If { branches, else_ });
                }
                Rule::for_statement => {
                    let (indices, body) = self.for_parts(p, Rule::st_block, Self::st_block)?;
                    kind = Some(StatementKind::For { indices, body });
                }
                Rule::while_statement => {
                    let mut condition = None;
                    let mut body = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::expression => condition = Some(self.expression(q)?),
                            Rule::st_block => body = self.st_block(q)?,
                            Rule::while_kw | Rule::loop_kw | Rule::end_kw => {}
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    let Some(condition) = condition else {
                        return Err(self.missing(span, "while condition"));
                    };
                    kind = Some(StatementKind::While { condition, body });
                }
                Rule::return_kw => kind = Some(StatementKind::Return),
                Rule::break_kw => kind = Some(StatementKind::Break),
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(kind) = kind else {
            return Err(self.missing(span, "statement"));
        };
        Ok(Statement {
            kind,
            comment,
            span,
        })
    }

    fn st_block(&mut self, pair: Pair<'_>) -> R<Vec<Statement>> {
        kids(pair).map(|p| self.statement(p)).collect()
    }

    // -------------------------------------------------------------- expressions

    pub fn expression(&mut self, pair: Pair<'_>) -> R<Expr> {
        let span = self.span(&pair);
        let mut it = kids(pair);
        let Some(p) = it.next() else {
            return Err(self.missing(span, "expression"));
        };
        match p.as_rule() {
            Rule::op_expression => self.range_or_single(span, std::iter::once(p).chain(it)),
            Rule::if_expression => {
                let mut conds = Vec::new();
                for q in kids(p) {
                    match q.as_rule() {
                        Rule::expression => conds.push(self.expression(q)?),
                        Rule::if_kw | Rule::then_kw | Rule::elseif_kw | Rule::else_kw => {}
                        _ => return Err(self.internal(&q)),
                    }
                }
                let Some(else_) = conds.pop() else {
                    return Err(self.missing(span, "else branch"));
                };
                let mut branches = Vec::new();
                let mut it = conds.into_iter();
                while let (Some(c), Some(v)) = (it.next(), it.next()) {
                    branches.push((c, v));
                }
                Ok(Expr {
                    kind: ExprKind::If {
                        branches,
                        else_: Box::new(else_),
                    },
                    span,
                })
            }
            _ => Err(self.internal(&p)),
        }
    }

    fn simple_expression(&mut self, pair: Pair<'_>) -> R<Expr> {
        let span = self.span(&pair);
        self.range_or_single(span, kids(pair))
    }

    /// One operator expression, or a range `a:b` / `a:b:c` of two or three
    /// (built without collecting the parts: this runs for every expression).
    fn range_or_single<'t>(
        &mut self,
        span: Span,
        mut parts: impl Iterator<Item = Pair<'t>>,
    ) -> R<Expr> {
        let Some(first) = parts.next() else {
            return Err(self.missing(span, "expression"));
        };
        let start = self.op_expression(first)?;
        let Some(second) = parts.next() else {
            return Ok(start);
        };
        let second = self.op_expression(second)?;
        let third = match parts.next() {
            Some(p) => Some(self.op_expression(p)?),
            None => None,
        };
        if parts.next().is_some() {
            return Err(self.missing(span, "expression"));
        }
        // `a:b` is start and stop; `a:b:c` is start, step and stop.
        let (step, stop) = match third {
            Some(c) => (Some(Box::new(second)), Box::new(c)),
            None => (None, Box::new(second)),
        };
        Ok(Expr {
            kind: ExprKind::Range {
                start: Box::new(start),
                step,
                stop,
            },
            span,
        })
    }

    /// `prefix* primary (infix prefix* primary)*` to a tree, by precedence
    /// climbing over Modelica's operator table ([`BinOp::precedence`]).
    fn op_expression(&mut self, pair: Pair<'_>) -> R<Expr> {
        let span = self.span(&pair);
        let mut items = pair.into_inner().peekable();
        let e = self.climb(&mut items, 0, span)?;
        match items.next() {
            None => Ok(e),
            Some(p) => Err(self.internal(&p)),
        }
    }

    fn climb<'i>(
        &mut self,
        items: &mut std::iter::Peekable<Children<'i>>,
        min: u8,
        span: Span,
    ) -> R<Expr> {
        let Some(first) = items.next() else {
            return Err(self.missing(span, "operand"));
        };
        let mut lhs = match prefix_op(&first) {
            Some(op) => {
                let op_span = self.span(&first);
                // A sign after a tighter operator binds only its operand:
                // `x / -y * z` is `(x / (-y)) * z`.
                let operand = self.climb(items, (op.precedence() + 1).max(min), span)?;
                Expr {
                    span: op_span.to(operand.span),
                    kind: ExprKind::Unary {
                        op,
                        operand: Box::new(operand),
                    },
                }
            }
            None => self.primary(first, items)?,
        };
        let mut previous: Option<BinOp> = None;
        while let Some(op) = items.peek().and_then(infix_op) {
            let p = op.precedence();
            if p < min {
                break;
            }
            let op_pair = items.next();
            // Modelica does not chain relations or powers.
            if let Some(prev) = previous {
                let chained = (prev.is_relation() && op.is_relation())
                    || (prev == BinOp::Pow && op == BinOp::Pow);
                if chained {
                    let at = op_pair.as_ref().map_or(span, |q| self.span(q));
                    let example = if op == BinOp::Pow {
                        "write `(a ^ b) ^ c` or `a ^ (b ^ c)`"
                    } else {
                        "write `a < b and b < c`"
                    };
                    return Err(Diagnostic::error(
                        format!(
                            "`{}` cannot follow `{}` without parentheses",
                            op.symbol(),
                            prev.symbol()
                        ),
                        at,
                        "chained here",
                    )
                    .with_help(example));
                }
            }
            previous = Some(op);
            // All binary operators are left-associative.
            let rhs = self.climb(items, p + 1, span)?;
            lhs = Expr {
                span: lhs.span.to(rhs.span),
                kind: ExprKind::Binary {
                    op,
                    lhs: Box::new(lhs),
                    rhs: Box::new(rhs),
                },
            };
        }
        Ok(lhs)
    }

    /// One operand. A name is followed in `items` by its call arguments, if
    /// any (the grammar's `ref_or_call` is silent).
    fn primary<'i>(
        &mut self,
        p: Pair<'i>,
        items: &mut std::iter::Peekable<Children<'i>>,
    ) -> R<Expr> {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::NUMBER => self.number(&p)?,
            Rule::STRING => ExprKind::String(self.string(&p)),
            Rule::true_kw => ExprKind::Bool(true),
            Rule::false_kw => ExprKind::Bool(false),
            Rule::component_reference => {
                let cref = self.component_ref(p)?;
                match items.next_if(|q| q.as_rule() == Rule::function_call_args) {
                    None => ExprKind::Ref(cref),
                    Some(q) => {
                        // The call's span runs from the name to the `)`.
                        let span = span.to(self.span(&q));
                        let args = self.call_args(q)?;
                        let kind = ExprKind::Call {
                            func: self.function_name(cref)?,
                            args,
                        };
                        return Ok(Expr { kind, span });
                    }
                }
            }
            Rule::initial_call => {
                let (func, args) = self.call_parts(p)?;
                ExprKind::Call { func, args }
            }
            Rule::paren_expression => {
                let Some(inner) = kids(p).next() else {
                    return Err(self.missing(span, "parenthesised expression"));
                };
                // Parentheses only group: the tree keeps the inner expression,
                // with the span of the whole parenthesised text.
                let mut e = self.expression(inner)?;
                e.span = span;
                return Ok(e);
            }
            Rule::array_constructor => {
                let mut items = Vec::new();
                for q in kids(p) {
                    items.push(self.expression(q)?);
                }
                ExprKind::Array(items)
            }
            _ => return Err(self.internal(&p)),
        };
        Ok(Expr { kind, span })
    }

    fn number(&self, p: &Pair<'_>) -> R<ExprKind> {
        let text = p.as_str();
        let is_real = text.contains(['.', 'e', 'E']);
        if !is_real {
            if let Ok(i) = text.parse::<i64>() {
                return Ok(ExprKind::Integer(i));
            }
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(ExprKind::Real {
                value: v,
                text: text.to_string(),
            }),
            _ => Err(Diagnostic::error(
                format!("the number `{text}` is out of range"),
                self.span(p),
                "too large for a 64-bit floating-point value",
            )),
        }
    }

    fn component_ref(&mut self, pair: Pair<'_>) -> R<ComponentRef> {
        let span = self.span(&pair);
        let mut global = false;
        let mut parts = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::DOT if parts.is_empty() => global = true,
                Rule::DOT => {}
                Rule::IDENT => parts.push(RefPart {
                    name: self.ident(&p),
                    subscripts: Vec::new(),
                }),
                Rule::array_subscripts => {
                    let subs = self.subscripts(p)?;
                    match parts.last_mut() {
                        Some(last) => last.subscripts = subs,
                        None => return Err(self.missing(span, "reference name")),
                    }
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(ComponentRef {
            global,
            parts,
            span,
        })
    }

    /// The name of a called function: a reference without subscripts.
    fn function_name(&self, cref: ComponentRef) -> R<Name> {
        if let Some(p) = cref.parts.iter().find(|p| !p.subscripts.is_empty()) {
            return Err(Diagnostic::error(
                format!(
                    "the function name `{}` cannot have subscripts",
                    cref.dotted()
                ),
                p.name.span,
                "a function name is a plain (dotted) name",
            ));
        }
        Ok(Name {
            global: cref.global,
            parts: cref.parts.into_iter().map(|p| p.name).collect(),
            span: cref.span,
        })
    }

    fn subscripts(&mut self, pair: Pair<'_>) -> R<Vec<Subscript>> {
        let mut out = Vec::new();
        for p in kids(pair) {
            let span = self.span(&p);
            match p.into_inner().find(|q| q.as_rule() != Rule::COMMA) {
                Some(q) if q.as_rule() == Rule::COLON => out.push(Subscript::All(span)),
                Some(q) if q.as_rule() == Rule::expression => {
                    out.push(Subscript::Expr(self.expression(q)?))
                }
                _ => return Err(self.missing(span, "subscript")),
            }
        }
        Ok(out)
    }

    fn ident(&self, p: &Pair<'_>) -> Ident {
        Ident {
            name: p.as_str().to_string(),
            span: self.span(p),
        }
    }

    fn name(&self, pair: Pair<'_>) -> R<Name> {
        let span = self.span(&pair);
        let parts: Vec<Ident> = pair
            .into_inner()
            .filter(|p| p.as_rule() == Rule::IDENT)
            .map(|p| self.ident(&p))
            .collect();
        Ok(Name {
            global: false,
            parts,
            span,
        })
    }

    fn type_name(&self, pair: Pair<'_>) -> R<Name> {
        let span = self.span(&pair);
        let mut global = false;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::DOT => global = true,
                Rule::name => {
                    let mut n = self.name(p)?;
                    n.global = global;
                    n.span = span;
                    return Ok(n);
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Err(self.missing(span, "type name"))
    }
}
