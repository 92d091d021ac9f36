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

/// The arguments of a call, or the body and iterators of a reduction.
enum CallArgs {
    Args(Vec<Arg>),
    Reduce(Expr, Vec<ForIndex>),
}

pub(super) struct Builder {
    pub file: FileId,
    /// Problems that do not stop the build (a mismatched `end` name).
    pub diagnostics: Vec<Diagnostic>,
}

fn prefix_op(p: &Pair<'_>) -> Option<UnOp> {
    if p.as_rule() != Rule::prefix_op {
        return None;
    }
    // (`.-` and `.+` are the same operators as `-` and `+` on any operand)
    Some(match p.as_str() {
        "-" | ".-" => UnOp::Neg,
        "+" | ".+" => UnOp::Plus,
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
        "^" => BinOp::Pow,
        ".+" => BinOp::EAdd,
        ".-" => BinOp::ESub,
        ".*" => BinOp::EMul,
        "./" => BinOp::EDiv,
        _ => BinOp::EPow,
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
        let mut def = ClassDef {
            final_: false,
            encapsulated: false,
            partial: false,
            expandable: false,
            operator: false,
            purity: None,
            kind: ClassKind::Model,
            name: Ident {
                name: String::new(),
                span,
            },
            body: ClassBody::Enumeration {
                literals: Vec::new(),
                open: false,
                comment: Comment::default(),
            },
            prefixes: ElementPrefixes::default(),
            span,
        };
        for p in kids(pair) {
            match p.as_rule() {
                Rule::encapsulated_kw => def.encapsulated = true,
                Rule::partial_kw => def.partial = true,
                Rule::class_kind => self.class_kind(p, &mut def)?,
                Rule::long_class => {
                    (def.name, def.body) = self.long_class(p)?;
                    return Ok(def);
                }
                Rule::short_class => {
                    (def.name, def.body) = self.short_class(p)?;
                    return Ok(def);
                }
                _ => return Err(self.internal(&p)),
            }
        }
        Err(self.missing(span, "class body"))
    }

    /// The kind of a class and the prefixes that go with it (`expandable
    /// connector`, `pure operator function`, …).
    fn class_kind(&self, pair: Pair<'_>, def: &mut ClassDef) -> R<()> {
        let span = self.span(&pair);
        let mut kind = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::expandable_kw => def.expandable = true,
                Rule::pure_kw => def.purity = Some(Purity::Pure),
                Rule::impure_kw => def.purity = Some(Purity::Impure),
                Rule::operator_kw => def.operator = true,
                Rule::model_kw => kind = Some(ClassKind::Model),
                Rule::block_kw => kind = Some(ClassKind::Block),
                Rule::connector_kw => kind = Some(ClassKind::Connector),
                Rule::function_kw => kind = Some(ClassKind::Function),
                Rule::type_kw => kind = Some(ClassKind::Type),
                Rule::package_kw => kind = Some(ClassKind::Package),
                Rule::record_kw => kind = Some(ClassKind::Record),
                Rule::class_kw => kind = Some(ClassKind::Class),
                _ => return Err(self.internal(&p)),
            }
        }
        def.kind = match kind {
            Some(k) => k,
            // `operator` alone is a kind of its own
            None if def.operator => {
                def.operator = false;
                ClassKind::Operator
            }
            None => return Err(self.missing(span, "class kind")),
        };
        Ok(())
    }

    fn long_class(&mut self, pair: Pair<'_>) -> R<(Ident, ClassBody)> {
        let span = self.span(&pair);
        let mut name = None;
        let mut end_name = None;
        let mut description = Vec::new();
        let mut sections = Vec::new();
        let mut annotations = Vec::new();
        let mut extends = None;
        let mut external = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::IDENT if name.is_none() => name = Some(self.ident(&p)),
                Rule::IDENT => end_name = Some(self.ident(&p)),
                Rule::extends_kw => extends = Some(ClassExtends { modification: None }),
                Rule::class_modification => {
                    let m = self.class_mod(p)?;
                    if let Some(x) = &mut extends {
                        x.modification = Some(m);
                    }
                }
                Rule::description => description = self.description(p)?,
                Rule::composition => {
                    external = self.composition(p, &mut sections, &mut annotations)?
                }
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
                extends,
                external,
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
        let mut enumeration = None;
        let mut der = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::IDENT => name = Some(self.ident(&p)),
                Rule::enumeration_spec => {
                    let mut literals = Vec::new();
                    let mut open = false;
                    // (not `kids`: the `:` of `enumeration(:)` matters here)
                    for q in p
                        .into_inner()
                        .filter(|q| !super::tree::dropped(q.as_rule()))
                    {
                        match q.as_rule() {
                            Rule::enumeration_kw => {}
                            Rule::COLON => open = true,
                            Rule::enum_literal => {
                                let mut lit_name = None;
                                let mut lit_comment = Comment::default();
                                for r in kids(q) {
                                    match r.as_rule() {
                                        Rule::IDENT => lit_name = Some(self.ident(&r)),
                                        Rule::description => {
                                            lit_comment.description = self.description(r)?
                                        }
                                        Rule::annotation_clause => {
                                            lit_comment.annotation = Some(self.annotation(r)?)
                                        }
                                        _ => return Err(self.internal(&r)),
                                    }
                                }
                                let Some(n) = lit_name else {
                                    return Err(self.missing(span, "enumeration literal"));
                                };
                                literals.push(EnumLiteral {
                                    name: n,
                                    comment: lit_comment,
                                });
                            }
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    enumeration = Some((literals, open));
                }
                Rule::der_spec => {
                    let mut b = None;
                    let mut wrt = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::der_word => {}
                            Rule::type_name => b = Some(self.type_name(q)?),
                            Rule::IDENT => wrt.push(self.ident(&q)),
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    der = Some((b, wrt));
                }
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
        let Some(name) = name else {
            return Err(self.missing(span, "short class name"));
        };
        if let Some((literals, open)) = enumeration {
            return Ok((
                name,
                ClassBody::Enumeration {
                    literals,
                    open,
                    comment,
                },
            ));
        }
        if let Some((b, wrt)) = der {
            let Some(base) = b else {
                return Err(self.missing(span, "der base"));
            };
            return Ok((name, ClassBody::Der { base, wrt, comment }));
        }
        let Some(base) = base else {
            return Err(self.missing(span, "short class base"));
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

    /// The sections of a long class; returns its external clause, if any.
    fn composition(
        &mut self,
        pair: Pair<'_>,
        sections: &mut Vec<Section>,
        annotations: &mut Vec<ClassMod>,
    ) -> R<Option<Box<External>>> {
        let mut external = None;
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
                Rule::external_clause => external = Some(Box::new(self.external(p)?)),
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(external)
    }

    fn external(&mut self, pair: Pair<'_>) -> R<External> {
        let span = self.span(&pair);
        let mut ext = External {
            language: None,
            call: None,
            annotation: None,
            annotations: Vec::new(),
            span,
        };
        for p in kids(pair) {
            match p.as_rule() {
                Rule::external_kw => {}
                Rule::STRING => ext.language = Some(self.string(&p)),
                Rule::external_call => {
                    let mut output = None;
                    let mut name = None;
                    let mut args = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::component_reference => output = Some(self.component_ref(q)?),
                            Rule::IDENT => name = Some(self.ident(&q)),
                            Rule::expression => args.push(self.expression(q)?),
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    let Some(name) = name else {
                        return Err(self.missing(span, "external function name"));
                    };
                    ext.call = Some(ExternalCall { output, name, args });
                }
                Rule::annotation_clause
                    if ext.annotation.is_none() && ext.annotations.is_empty() =>
                {
                    ext.annotation = Some(self.annotation(p)?)
                }
                Rule::annotation_clause => ext.annotations.push(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        Ok(ext)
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
            Rule::declaration => self.declaration(p),
            _ => Err(self.internal(&p)),
        }
    }

    /// A component clause or a class definition with its element prefixes.
    fn declaration(&mut self, pair: Pair<'_>) -> R<Element> {
        let span = self.span(&pair);
        let mut prefixes = ElementPrefixes::default();
        let mut final_ = false;
        let mut element = None;
        for p in kids(pair) {
            match p.as_rule() {
                Rule::redeclare_kw => prefixes.redeclare = true,
                Rule::final_kw => final_ = true,
                Rule::inner_kw => prefixes.inner = true,
                Rule::outer_kw => prefixes.outer = true,
                Rule::replaceable_kw => prefixes.replaceable = true,
                Rule::constraining_clause => prefixes.constraint = Some(self.constraint(p)?),
                Rule::class_definition => {
                    element = Some(Element::Class(Box::new(self.class_definition(p)?)))
                }
                Rule::component_clause => {
                    element = Some(Element::Component(self.component_clause(p)?))
                }
                _ => return Err(self.internal(&p)),
            }
        }
        match element {
            Some(Element::Class(mut c)) => {
                c.final_ = final_;
                c.prefixes = prefixes;
                Ok(Element::Class(c))
            }
            Some(Element::Component(mut c)) => {
                c.final_ = final_;
                c.prefixes = prefixes;
                Ok(Element::Component(c))
            }
            _ => Err(self.missing(span, "declaration")),
        }
    }

    fn constraint(&mut self, pair: Pair<'_>) -> R<Constraint> {
        let span = self.span(&pair);
        let mut name = None;
        let mut modification = None;
        let mut comment = Comment::default();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::constrainedby_kw => {}
                Rule::type_name => name = Some(self.type_name(p)?),
                Rule::class_modification => modification = Some(self.class_mod(p)?),
                Rule::description => comment.description = self.description(p)?,
                Rule::annotation_clause => comment.annotation = Some(self.annotation(p)?),
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(name) = name else {
            return Err(self.missing(span, "constraining class"));
        };
        Ok(Constraint {
            name,
            modification,
            comment,
        })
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
            prefixes: ElementPrefixes::default(),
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
                redeclare: false,
                element: None,
                span: aspan,
            };
            for q in kids(p) {
                match q.as_rule() {
                    Rule::redeclare_kw => arg.redeclare = true,
                    Rule::each_kw => arg.each = true,
                    Rule::final_kw => arg.final_ = true,
                    Rule::name => arg.name = self.name(q)?,
                    Rule::modification => arg.modification = Some(self.modification(q)?),
                    Rule::description => arg.description = self.description(q)?,
                    Rule::mod_replaceable | Rule::mod_element => {
                        let e = self.mod_element(q)?;
                        let (name, ispan) = match &e {
                            Element::Class(c) => (c.name.name.clone(), c.name.span),
                            Element::Component(c) => match c.components.first() {
                                Some(d) => (d.name.name.clone(), d.name.span),
                                None => return Err(self.missing(aspan, "redeclared component")),
                            },
                            _ => return Err(self.missing(aspan, "redeclared element")),
                        };
                        arg.name = Name {
                            global: false,
                            parts: vec![Ident { name, span: ispan }],
                            span: ispan,
                        };
                        arg.element = Some(Box::new(e));
                    }
                    _ => return Err(self.internal(&q)),
                }
            }
            args.push(arg);
        }
        Ok(ClassMod { args, span })
    }

    /// The element of a `redeclare` or `replaceable` modification argument.
    fn mod_element(&mut self, pair: Pair<'_>) -> R<Element> {
        let span = self.span(&pair);
        if pair.as_rule() == Rule::mod_replaceable {
            let mut element = None;
            let mut constraint = None;
            for q in kids(pair) {
                match q.as_rule() {
                    Rule::replaceable_kw => {}
                    Rule::mod_element => element = Some(self.mod_element(q)?),
                    Rule::constraining_clause => constraint = Some(self.constraint(q)?),
                    _ => return Err(self.internal(&q)),
                }
            }
            return match element {
                Some(Element::Class(mut c)) => {
                    c.prefixes.replaceable = true;
                    c.prefixes.constraint = constraint;
                    Ok(Element::Class(c))
                }
                Some(Element::Component(mut c)) => {
                    c.prefixes.replaceable = true;
                    c.prefixes.constraint = constraint;
                    Ok(Element::Component(c))
                }
                _ => Err(self.missing(span, "replaceable element")),
            };
        }
        // A short class definition, or a component clause of one declaration.
        let mut def = ClassDef {
            final_: false,
            encapsulated: false,
            partial: false,
            expandable: false,
            operator: false,
            purity: None,
            kind: ClassKind::Model,
            name: Ident {
                name: String::new(),
                span,
            },
            body: ClassBody::Enumeration {
                literals: Vec::new(),
                open: false,
                comment: Comment::default(),
            },
            prefixes: ElementPrefixes::default(),
            span,
        };
        let mut is_class = false;
        let mut clause = ComponentClause {
            final_: false,
            prefixes: ElementPrefixes::default(),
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
        for q in kids(pair) {
            match q.as_rule() {
                Rule::class_kind => {
                    is_class = true;
                    self.class_kind(q, &mut def)?;
                }
                Rule::short_class => (def.name, def.body) = self.short_class(q)?,
                Rule::flow_kw => clause.connection = Some(Connection::Flow),
                Rule::stream_kw => clause.connection = Some(Connection::Stream),
                Rule::discrete_kw => clause.variability = Some(Variability::Discrete),
                Rule::parameter_kw => clause.variability = Some(Variability::Parameter),
                Rule::constant_kw => clause.variability = Some(Variability::Constant),
                Rule::input_kw | Rule::output_kw => clause.causality = Some(self.causality(&q)?),
                Rule::type_name => clause.type_name = self.type_name(q)?,
                Rule::array_subscripts => clause.dims = self.subscripts(q)?,
                Rule::component_declaration => clause.components.push(self.component_decl(q)?),
                _ => return Err(self.internal(&q)),
            }
        }
        Ok(if is_class {
            Element::Class(Box::new(def))
        } else {
            Element::Component(clause)
        })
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
                    let args = self.plain_args(args, span)?;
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
                Rule::when_equation => {
                    let branches = self.when_parts(p, span, Rule::eq_branch, Self::eq_block)?;
                    kind = Some(EquationKind::When { branches });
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

    /// The branches of a when-equation or when-statement.
    #[allow(clippy::type_complexity)]
    fn when_parts<T>(
        &mut self,
        pair: Pair<'_>,
        span: Span,
        branch_rule: Rule,
        block: fn(&mut Self, Pair<'_>) -> R<Vec<T>>,
    ) -> R<Vec<(Expr, Vec<T>)>> {
        let mut branches = Vec::new();
        for q in kids(pair) {
            match q.as_rule() {
                r if r == branch_rule => {
                    let mut it = kids(q);
                    let (Some(c), Some(_then), Some(b)) = (it.next(), it.next(), it.next()) else {
                        return Err(self.missing(span, "when branch"));
                    };
                    branches.push((self.expression(c)?, block(self, b)?));
                }
                Rule::when_kw | Rule::elsewhen_kw | Rule::end_kw => {}
                _ => return Err(self.internal(&q)),
            }
        }
        Ok(branches)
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

    /// The name and the arguments of a call equation or statement, or of
    /// `initial()` and `pure(…)`, whose names are keywords.
    fn call_parts(&mut self, pair: Pair<'_>) -> R<(Name, CallArgs)> {
        let span = self.span(&pair);
        let mut func = None;
        let mut args = CallArgs::Args(Vec::new());
        for p in kids(pair) {
            match p.as_rule() {
                Rule::name => func = Some(self.name(p)?),
                Rule::initial_kw | Rule::pure_kw => {
                    let s = self.span(&p);
                    func = Some(Name {
                        global: false,
                        parts: vec![Ident {
                            name: p.as_str().trim().to_string(),
                            span: s,
                        }],
                        span: s,
                    });
                }
                Rule::function_call_args => args = self.call_or_reduce_args(p)?,
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(func) = func else {
            return Err(self.missing(span, "function name"));
        };
        Ok((func, args))
    }

    fn plain_args(&self, args: CallArgs, span: Span) -> R<Vec<Arg>> {
        match args {
            CallArgs::Args(a) => Ok(a),
            CallArgs::Reduce(..) => Err(Diagnostic::error(
                "a reduction `f(e for i in r)` is an expression, not an equation or a statement",
                span,
                "here",
            )),
        }
    }

    /// Arguments that must not be a reduction (a call equation or statement).
    fn call_args(&mut self, pair: Pair<'_>) -> R<Vec<Arg>> {
        let span = self.span(&pair);
        match self.call_or_reduce_args(pair)? {
            CallArgs::Args(a) => Ok(a),
            CallArgs::Reduce(..) => Err(Diagnostic::error(
                "a reduction `f(e for i in r)` is an expression, not a call statement",
                span,
                "here",
            )),
        }
    }

    /// The arguments of a call: a list, or the body and the iterators of a
    /// reduction `sum(e for i in r)`.
    fn call_or_reduce_args(&mut self, pair: Pair<'_>) -> R<CallArgs> {
        let mut args = Vec::new();
        let mut indices = None;
        for p in kids(pair) {
            let span = self.span(&p);
            match p.as_rule() {
                Rule::for_kw => continue,
                Rule::for_indices => {
                    indices = Some(self.for_indices(p)?);
                    continue;
                }
                _ => {}
            }
            let Some(q) = kids(p).next() else {
                return Err(self.missing(span, "argument"));
            };
            match q.as_rule() {
                Rule::named_argument => {
                    let mut it = kids(q);
                    let (Some(n), Some(e)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "named argument"));
                    };
                    let value = if e.as_rule() == Rule::partial_application {
                        self.partial_application(e)?
                    } else {
                        self.expression(e)?
                    };
                    args.push(Arg::Named(self.ident(&n), value));
                }
                Rule::partial_application => {
                    let e = self.partial_application(q)?;
                    args.push(Arg::Positional(e));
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
        if let Some(indices) = indices {
            return match (args.pop(), args.is_empty()) {
                (Some(Arg::Positional(body)), true) => Ok(CallArgs::Reduce(body, indices)),
                _ => Err(self.missing(self.span(&pair), "reduction body")),
            };
        }
        Ok(CallArgs::Args(args))
    }

    /// `function f(k = 1)` as an argument.
    fn partial_application(&mut self, pair: Pair<'_>) -> R<Expr> {
        let span = self.span(&pair);
        let mut func = None;
        let mut args = Vec::new();
        for p in kids(pair) {
            match p.as_rule() {
                Rule::function_kw => {}
                Rule::type_name => func = Some(self.type_name(p)?),
                Rule::named_argument => {
                    let mut it = kids(p);
                    let (Some(n), Some(e)) = (it.next(), it.next()) else {
                        return Err(self.missing(span, "named argument"));
                    };
                    let name = self.ident(&n);
                    let value = if e.as_rule() == Rule::partial_application {
                        self.partial_application(e)?
                    } else {
                        self.expression(e)?
                    };
                    args.push((name, value));
                }
                _ => return Err(self.internal(&p)),
            }
        }
        let Some(func) = func else {
            return Err(self.missing(span, "function name"));
        };
        Ok(Expr {
            kind: ExprKind::PartialApplication { func, args },
            span,
        })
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
                    let args = self.plain_args(args, span)?;
                    kind = Some(StatementKind::Call { func, args });
                }
                Rule::tuple_statement => {
                    let mut targets = Vec::new();
                    let mut func = None;
                    let mut args = Vec::new();
                    for q in kids(p) {
                        match q.as_rule() {
                            Rule::output_list => {
                                for item in self.output_items(q)? {
                                    targets.push(match item {
                                        None => None,
                                        Some(Expr {
                                            kind: ExprKind::Ref(r),
                                            ..
                                        }) => Some(r),
                                        Some(e) => {
                                            return Err(Diagnostic::error(
                                                "the outputs of a call are assigned to names only",
                                                e.span,
                                                "not a name",
                                            )
                                            .with_help("write `(a, b) := f(x);`"))
                                        }
                                    });
                                }
                            }
                            Rule::name => func = Some(self.name(q)?),
                            Rule::function_call_args => args = self.call_args(q)?,
                            _ => return Err(self.internal(&q)),
                        }
                    }
                    let Some(func) = func else {
                        return Err(self.missing(span, "called function"));
                    };
                    kind = Some(StatementKind::AssignTuple {
                        targets,
                        func,
                        args,
                    });
                }
                Rule::when_statement => {
                    let branches = self.when_parts(p, span, Rule::st_branch, Self::st_block)?;
                    kind = Some(StatementKind::When { branches });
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
                let chained =
                    (prev.is_relation() && op.is_relation()) || (prev.is_power() && op.is_power());
                if chained {
                    let at = op_pair.as_ref().map_or(span, |q| self.span(q));
                    let example = if op.is_power() {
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
                        let args = self.call_or_reduce_args(q)?;
                        let func = self.function_name(cref)?;
                        return self.call_expr(func, args, span);
                    }
                }
            }
            Rule::initial_call | Rule::pure_call => {
                let (func, args) = self.call_parts(p)?;
                return self.call_expr(func, args, span);
            }
            Rule::output_list => {
                let mut items = self.output_items(p)?;
                if items.len() == 1 {
                    let Some(mut e) = items.pop().flatten() else {
                        return Err(Diagnostic::error(
                            "empty parentheses",
                            span,
                            "expected an expression inside",
                        ));
                    };
                    // Parentheses only group: the tree keeps the inner
                    // expression, with the span of the whole parenthesised text.
                    e.span = span;
                    return Ok(e);
                }
                ExprKind::Tuple(items)
            }
            Rule::array_constructor => {
                let mut items = Vec::new();
                let mut indices = None;
                for q in kids(p) {
                    match q.as_rule() {
                        Rule::expression => items.push(self.expression(q)?),
                        Rule::for_kw => {}
                        Rule::for_indices => indices = Some(self.for_indices(q)?),
                        _ => return Err(self.internal(&q)),
                    }
                }
                match (indices, items.pop()) {
                    (Some(indices), Some(body)) => ExprKind::Comprehension {
                        body: Box::new(body),
                        indices,
                    },
                    (_, last) => {
                        items.extend(last);
                        ExprKind::Array(items)
                    }
                }
            }
            Rule::matrix_constructor => {
                let mut rows = Vec::new();
                for q in kids(p) {
                    let mut row = Vec::new();
                    for r in kids(q) {
                        row.push(self.expression(r)?);
                    }
                    rows.push(row);
                }
                ExprKind::Matrix(rows)
            }
            Rule::end_subscript => ExprKind::End,
            _ => return Err(self.internal(&p)),
        };
        Ok(Expr { kind, span })
    }

    /// The items of `(a, , b)`: `None` where skipped.
    fn output_items(&mut self, pair: Pair<'_>) -> R<Vec<Option<Expr>>> {
        let mut items = Vec::new();
        for q in kids(pair) {
            let e = match kids(q).next() {
                Some(x) => Some(self.expression(x)?),
                None => None,
            };
            items.push(e);
        }
        Ok(items)
    }

    /// A call, or a reduction `sum(e for i in r)` (its arguments as
    /// [`Builder::call_args`] gives them).
    fn call_expr(&mut self, func: Name, args: CallArgs, span: Span) -> R<Expr> {
        let kind = match args {
            CallArgs::Args(args) => ExprKind::Call { func, args },
            CallArgs::Reduce(body, indices) => ExprKind::Reduce {
                func,
                body: Box::new(body),
                indices,
            },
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
