//! Modifications: built from the syntax tree with the scope they are written
//! in, merged outer over inner (the modification written further out wins,
//! except over a `final` one), and narrowed to the elements they modify.
//! A binding may be projected into a record field (`data = d1` gives the
//! field `m` the binding `d1.m`), so that a record binding reaches every
//! field it sets.

use crate::ast;
use crate::diagnostic::Diagnostic;
use crate::source::Span;

use super::scope::Scope;

/// Where the value of a binding comes from: an expression of the model
/// text, resolved in the binding's scope. (The values given from outside,
/// the command line's `--set` of a structural parameter, replace the
/// binding of their variable: see [`super::Options::overrides`].)
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    Ast(&'a ast::Expr),
}

/// A step into the value of a binding.
#[derive(Debug, Clone, PartialEq)]
pub enum Proj {
    /// The field of a record.
    Field(String),
    /// The element `index` (0-based) of the array `array` of size `dims`:
    /// the value must be an array with these leading dimensions.
    Index {
        index: Vec<usize>,
        dims: Vec<usize>,
        array: String,
        /// The binding of the array itself (else of a part of each element).
        own: bool,
    },
}

#[derive(Debug, Clone)]
pub struct Binding<'a> {
    pub source: Source<'a>,
    pub scope: Scope,
    pub proj: Vec<Proj>,
    pub span: Span,
}

impl<'a> Binding<'a> {
    /// The binding of field `name` of the record this binding gives.
    pub fn field(&self, name: &str) -> Binding<'a> {
        let mut b = self.clone();
        b.proj.push(Proj::Field(name.to_string()));
        b
    }
}

/// The element of a `redeclare` argument, with the scope of the modifier
/// (where its type name is looked up).
#[derive(Debug, Clone, Copy)]
pub struct Redeclare<'a> {
    pub element: &'a ast::Element,
    pub scope: Scope,
    pub span: Span,
}

/// A (merged) modification.
#[derive(Debug, Clone, Default)]
pub struct Mod<'a> {
    pub binding: Option<Binding<'a>>,
    pub args: Vec<(String, Mod<'a>)>,
    pub final_: bool,
    pub each: bool,
    /// `redeclare …` of the element this modification is for.
    pub redeclare: Option<Redeclare<'a>>,
    pub span: Span,
}

impl<'a> Mod<'a> {
    pub fn is_empty(&self) -> bool {
        self.binding.is_none() && self.args.is_empty() && self.redeclare.is_none()
    }

    pub fn from_class_mod(cm: &'a ast::ClassMod, scope: Scope) -> Mod<'a> {
        let mut m = Mod {
            span: cm.span,
            ..Mod::default()
        };
        for a in &cm.args {
            let mut inner = match &a.modification {
                Some(x) => Mod::from_modification(x, scope),
                None => Mod::default(),
            };
            inner.final_ = a.final_;
            inner.each = a.each;
            inner.span = a.span;
            if let Some(e) = &a.element {
                inner.redeclare = Some(Redeclare {
                    element: e,
                    scope,
                    span: a.span,
                });
            }
            // `a.b = 1` is `a(b = 1)`.
            let names: Vec<&str> = a.name.parts.iter().map(|p| p.name.as_str()).collect();
            for n in names.iter().skip(1).rev() {
                inner = Mod {
                    args: vec![(n.to_string(), inner)],
                    span: a.span,
                    each: a.each,
                    ..Mod::default()
                };
            }
            if let Some(first) = names.first() {
                m.args.push((first.to_string(), inner));
            }
        }
        m
    }

    pub fn from_modification(x: &'a ast::Modification, scope: Scope) -> Mod<'a> {
        let mut m = match &x.class_mod {
            Some(cm) => Mod::from_class_mod(cm, scope),
            None => Mod::default(),
        };
        m.span = x.span;
        if let Some(b) = &x.binding {
            m.binding = Some(Binding {
                source: Source::Ast(b),
                scope,
                proj: Vec::new(),
                span: b.span,
            });
        }
        m
    }

    /// The modification of element `name` (merged, if given several times:
    /// the last one wins).
    pub fn arg(&self, name: &str) -> Mod<'a> {
        let mut out = Mod::default();
        let mut found = false;
        for (n, m) in &self.args {
            if n == name {
                out = if found {
                    merge(m.clone(), out, None, &mut Vec::new())
                } else {
                    m.clone()
                };
                found = true;
            }
        }
        out
    }

    /// The modification of element `index` of an array of size `dims`
    /// (named `array`): each binding is projected into its element, except
    /// under `each`, which gives every element the same modification.
    pub fn element(&self, index: &[usize], dims: &[usize], array: &str) -> Mod<'a> {
        self.element_of(index, dims, array, true)
    }

    fn element_of(&self, index: &[usize], dims: &[usize], array: &str, own: bool) -> Mod<'a> {
        let mut m = self.clone();
        if self.each {
            m.each = false;
            return m;
        }
        if let Some(b) = &mut m.binding {
            b.proj.push(Proj::Index {
                index: index.to_vec(),
                dims: dims.to_vec(),
                array: array.to_string(),
                own,
            });
        }
        m.args = self
            .args
            .iter()
            .map(|(n, a)| (n.clone(), a.element_of(index, dims, array, false)))
            .collect();
        m
    }

    /// Mark the arguments of this modification `each`: they apply to
    /// each element of an array as they stand.
    pub fn set_each(&mut self) {
        for (_, a) in &mut self.args {
            a.each = true;
        }
    }

    /// The names this modification modifies (attributes included).
    pub fn names(&self) -> impl Iterator<Item = (&str, &Mod<'a>)> {
        self.args.iter().map(|(n, m)| (n.as_str(), m))
    }
}

/// `outer` overrides `inner` (the modification written further out wins),
/// except where `inner` is `final`: then the outer modification is an error
/// (pushed to `errs`, naming the element `name` where it is known) and the
/// final one stays.
pub fn merge<'a>(
    outer: Mod<'a>,
    inner: Mod<'a>,
    name: Option<&str>,
    errs: &mut Vec<Diagnostic>,
) -> Mod<'a> {
    if inner.final_ && !outer.is_empty() {
        let what = name.map_or("this element".to_string(), |n| format!("`{n}`"));
        errs.push(
            Diagnostic::error(
                format!("{what} is final and cannot be modified"),
                outer.span,
                "modified here",
            )
            .with_label(inner.span, "made final here"),
        );
        return inner;
    }
    let mut m = inner;
    if outer.binding.is_some() {
        m.binding = outer.binding;
        m.span = outer.span;
        // (`each` goes with the value that replaces the inner one)
        m.each = outer.each;
    }
    if outer.redeclare.is_some() {
        m.redeclare = outer.redeclare;
        m.span = outer.span;
    }
    m.final_ |= outer.final_;
    m.each |= outer.each;
    for (n, om) in outer.args {
        if let Some(pos) = m.args.iter().position(|(k, _)| *k == n) {
            let im = m.args.remove(pos).1;
            let merged = merge(om, im, Some(&n), errs);
            m.args.push((n, merged));
        } else {
            m.args.push((n, om));
        }
    }
    m
}

/// The attributes of the predefined types that a modification may set.
pub fn is_attribute(n: &str) -> bool {
    matches!(
        n,
        "start"
            | "fixed"
            | "unit"
            | "min"
            | "max"
            | "nominal"
            | "displayUnit"
            | "quantity"
            | "stateSelect"
            | "unbounded"
    )
}
