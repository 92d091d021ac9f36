//! The instance tree: each component of the model becomes a node, a scalar
//! variable or an instance of a class, with its merged modification.
//!
//! A class body is first *registered* into its instance node (its elements
//! and those of its bases, with the modification each gets from outside),
//! then its elements are instantiated in order. An element referred to
//! before its turn (a parameter giving an array size, declared further
//! down) is instantiated on demand. Packages are instances too, whose
//! elements (constants) are instantiated only when a name reaches them.

use std::collections::HashMap;

use crate::ast::{
    self, Causality, ClassBody, ClassKind, Element, Section, Variability as AV, Visibility,
};
use crate::diagnostic::Diagnostic;
use crate::flat::{BaseType, Var, VarId, Variability};
use crate::library::{edit_distance, ClassId};
use crate::source::Span;

use super::modifier::{is_attribute, merge, Mod};
use super::scope::{Found, FrameId, Scope};
use super::value::Ty;
use super::{quote_list, ConnectorInfo, Flattener, NodeId, PendingEq, VarInfo};

pub(crate) struct Node<'a> {
    /// The full path (`cylA.chamber.p`; the package's name for a package).
    pub path: String,
    pub parent: Option<NodeId>,
    pub kind: NodeKind<'a>,
}

pub(crate) enum NodeKind<'a> {
    Scalar(VarId),
    Instance(Box<Inst<'a>>),
    /// An array of components: its elements (scalars or instances, named
    /// `x[1]`, `A[1,2]`) in row-major order.
    Array {
        dims: Vec<usize>,
        /// (shared: a reference to an element copies no list of n)
        elems: std::rc::Rc<[NodeId]>,
    },
}

/// An instance of a long class.
pub(crate) struct Inst<'a> {
    pub class: ClassId,
    pub kind: ClassKind,
    pub connector: bool,
    /// A package: its elements are instantiated when referred to.
    pub package: bool,
    pub elems: Vec<Elem<'a>>,
    pub by_name: HashMap<String, usize>,
    /// The classes this instance redeclares, by name.
    pub classes: HashMap<String, Found<'a>>,
}

/// A component declared in the class (or a base) of an instance.
pub(crate) struct Elem<'a> {
    pub name: String,
    pub clause: &'a ast::ComponentClause,
    pub decl: &'a ast::ComponentDecl,
    /// The frame of the class that declares it.
    pub frame: FrameId,
    /// Its modification from outside (the instance's, an extends clause's).
    pub outer: Mod<'a>,
    pub pre: Prefixes,
    pub protected: bool,
    pub state: ElemState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ElemState {
    Pending,
    Busy,
    Done(NodeId),
    /// A conditional component whose condition is false.
    Disabled,
    Failed,
}

/// Prefixes that flow from a component clause into the scalars it holds.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Prefixes {
    pub variability: Option<AV>,
    pub causality: Option<Causality>,
    pub flow: bool,
    pub final_: bool,
    pub protected: bool,
}

/// A component's type after short class definitions.
#[derive(Clone, Copy)]
enum Resolved {
    Builtin(Ty),
    Enum(usize),
    Class {
        id: ClassId,
        parent: Option<FrameId>,
    },
    /// An error was reported.
    Failed,
}

/// A component declaration with its type resolved: what each element of
/// it is made of.
struct Declared {
    resolved: Resolved,
    connector: bool,
    /// The type's name, for the connector's class.
    cname: String,
    pre: Prefixes,
    span: Span,
    desc: String,
}

const BUILTIN_TYPES: [&str; 4] = ["Real", "Integer", "Boolean", "String"];

fn builtin_ty(name: &str) -> Option<Ty> {
    Some(match name {
        "Real" => Ty::Real,
        "Integer" => Ty::Integer,
        "Boolean" => Ty::Boolean,
        "String" => Ty::String,
        _ => return None,
    })
}

pub(crate) fn description(c: &ast::Comment) -> String {
    c.description
        .iter()
        .map(|s| s.unescaped())
        .collect::<Vec<_>>()
        .join("")
}

pub(crate) fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

impl<'a> Flattener<'a> {
    pub fn inst(&self, node: NodeId) -> Option<&Inst<'a>> {
        match &self.nodes[node].kind {
            NodeKind::Instance(i) => Some(i),
            _ => None,
        }
    }

    fn inst_mut(&mut self, node: NodeId) -> Option<&mut Inst<'a>> {
        match &mut self.nodes[node].kind {
            NodeKind::Instance(i) => Some(i),
            _ => None,
        }
    }

    /// The classes `node` redeclares, by name.
    pub fn redeclared_class(&self, node: NodeId, name: &str) -> Option<Found<'a>> {
        self.inst(node).and_then(|i| i.classes.get(name).copied())
    }

    /// The root instance of the model.
    pub fn instantiate_root(&mut self, id: ClassId) -> NodeId {
        let node = self.new_instance(None, String::new(), id, false, false);
        let frame = self.frame(id, Some(node), None);
        self.register_body(node, id, frame, &Mod::default(), Prefixes::default());
        self.instantiate_all(node);
        node
    }

    fn new_instance(
        &mut self,
        parent: Option<NodeId>,
        path: String,
        class: ClassId,
        connector: bool,
        package: bool,
    ) -> NodeId {
        let kind = self.lib.class(class).kind();
        let id = self.nodes.len();
        self.nodes.push(Node {
            path,
            parent,
            kind: NodeKind::Instance(Box::new(Inst {
                class,
                kind,
                connector: connector || kind == ClassKind::Connector,
                package,
                elems: Vec::new(),
                by_name: HashMap::new(),
                classes: HashMap::new(),
            })),
        });
        id
    }

    /// The instance node of package `id` (its constants are instantiated
    /// when referred to), at the package's full name.
    pub fn package_node(&mut self, id: ClassId) -> NodeId {
        if let Some(&n) = self.package_nodes.get(&id) {
            return n;
        }
        let path = self.lib.class(id).full_name.clone();
        let node = self.new_instance(None, path, id, false, true);
        self.package_nodes.insert(id, node);
        let frame = self.static_frame(id);
        self.register_body(node, id, frame, &Mod::default(), Prefixes::default());
        node
    }

    /// Register the elements and equations of class `class` (a long
    /// class, the instance's own or a base) into `node`, with the
    /// modification `m` from outside.
    pub fn register_body(
        &mut self,
        node: NodeId,
        class: ClassId,
        frame: FrameId,
        m: &Mod<'a>,
        pre: Prefixes,
    ) {
        let lib = self.lib;
        let info = lib.class(class);
        if self.extends_stack.contains(&class) {
            self.err(
                Diagnostic::error(
                    format!("`{}` extends itself", info.full_name),
                    info.def.name.span,
                    "in a cycle of extends clauses",
                )
                .with_help("a class cannot be its own base class, directly or through others"),
            );
            return;
        }
        self.extends_stack.push(class);
        // Classes redeclared by the modification; the outer ones are in
        // already and win.
        for (n, am) in m.names() {
            if let Some(r) = &am.redeclare {
                if let Element::Class(cd) = r.element {
                    let found = Found::Alias {
                        def: cd,
                        scope: r.scope,
                    };
                    if let Some(i) = self.inst_mut(node) {
                        i.classes.entry(n.to_string()).or_insert(found);
                    }
                }
            }
        }
        let is_record = info.kind() == ClassKind::Record;
        let package = self.inst(node).is_some_and(|i| i.package);
        if let ClassBody::Long {
            extends: Some(_), ..
        } = &info.def.body
        {
            self.err(Diagnostic::error(
                format!(
                    "`{}` is a class extension (`model extends {}`): class extensions are not supported yet",
                    info.full_name, info.name
                ),
                info.def.name.span,
                "declared here",
            ));
        }
        if let ClassBody::Long { sections, .. } = &info.def.body {
            for s in sections {
                match s {
                    Section::Elements {
                        visibility,
                        elements,
                        ..
                    } => {
                        let protected = *visibility == Visibility::Protected;
                        for e in elements {
                            match e {
                                Element::Extends(x) => self.extends(node, frame, x, m, pre),
                                Element::Component(c) => {
                                    for d in &c.components {
                                        let name = d.name.name.clone();
                                        let mut outer = m.arg(&name);
                                        if is_record && outer.binding.is_none() {
                                            if let Some(b) = &m.binding {
                                                outer.binding = Some(b.field(&name));
                                            }
                                        }
                                        let Some(i) = self.inst_mut(node) else {
                                            continue;
                                        };
                                        if i.by_name.contains_key(&name) {
                                            // (the same element inherited twice)
                                            continue;
                                        }
                                        i.by_name.insert(name.clone(), i.elems.len());
                                        i.elems.push(Elem {
                                            name,
                                            clause: c,
                                            decl: d,
                                            frame,
                                            outer,
                                            pre,
                                            protected: protected || pre.protected,
                                            state: ElemState::Pending,
                                        });
                                    }
                                }
                                Element::Class(cd) => {
                                    if cd.prefixes.redeclare {
                                        if let Some(&id) = info.children.get(&cd.name.name) {
                                            let found = Found::Class {
                                                id,
                                                parent: Some(frame),
                                            };
                                            if let Some(i) = self.inst_mut(node) {
                                                i.classes
                                                    .entry(cd.name.name.clone())
                                                    .or_insert(found);
                                            }
                                        }
                                    } else if cd.prefixes.replaceable {
                                        self.check_class_redeclaration(node, frame, cd);
                                    }
                                }
                                Element::Import(_) => {}
                            }
                        }
                    }
                    Section::Equations {
                        initial, equations, ..
                    } => {
                        if package {
                            continue;
                        }
                        for eq in equations {
                            self.pending.push(PendingEq {
                                eq,
                                scope: Scope {
                                    node: Some(node),
                                    frame,
                                },
                                initial: *initial,
                            });
                        }
                    }
                    Section::Algorithm {
                        initial: true,
                        span,
                        ..
                    } => {
                        if !package {
                            self.err(
                                Diagnostic::error(
                                    "initial algorithm sections are not supported yet",
                                    *span,
                                    "here",
                                )
                                .with_help("write initial equations"),
                            );
                        }
                    }
                    Section::Algorithm {
                        statements, span, ..
                    } => {
                        if package {
                            continue;
                        }
                        self.pending_algorithms
                            .push(super::algorithm::PendingAlgorithm {
                                statements,
                                scope: Scope {
                                    node: Some(node),
                                    frame,
                                },
                                span: *span,
                            });
                    }
                }
            }
        }
        self.extends_stack.pop();
    }

    fn extends(
        &mut self,
        node: NodeId,
        frame: FrameId,
        x: &'a ast::Extends,
        m: &Mod<'a>,
        pre: Prefixes,
    ) {
        let Some(mut found) = self.lookup_base(frame, &x.base) else {
            let class = self.frames[frame].class;
            self.unknown_class(&x.base, class);
            return;
        };
        let scope = Scope {
            node: Some(node),
            frame,
        };
        let own = x
            .modification
            .as_ref()
            .map(|cm| Mod::from_class_mod(cm, scope))
            .unwrap_or_default();
        let mut merged = merge(m.clone(), own, None, &mut self.diags);
        // `extends SmallOrifice;` with `model SmallOrifice = Orifice(A = 1e-6)`
        for _ in 0..32 {
            match found {
                Found::Class { id, parent } => {
                    let lib = self.lib;
                    match &lib.class(id).def.body {
                        ClassBody::Long { .. } => {
                            let base_frame = self.frame(id, Some(node), parent);
                            self.register_body(node, id, base_frame, &merged, pre);
                            return;
                        }
                        ClassBody::Short {
                            base, modification, ..
                        } => {
                            if builtin_ty(&base.dotted()).is_some() {
                                break;
                            }
                            let sframe = self.short_frame(id, parent);
                            let sscope = Scope {
                                node: self.frames[sframe].node,
                                frame: sframe,
                            };
                            let own = modification
                                .as_ref()
                                .map(|cm| Mod::from_class_mod(cm, sscope))
                                .unwrap_or_default();
                            merged = merge(merged, own, None, &mut self.diags);
                            match self.lookup_class(sframe, base) {
                                Some(f) => found = f,
                                None => {
                                    self.unknown_class(base, id);
                                    return;
                                }
                            }
                        }
                        _ => break,
                    }
                }
                Found::Alias { def, scope } => {
                    let ClassBody::Short {
                        base, modification, ..
                    } = &def.body
                    else {
                        break;
                    };
                    let own = modification
                        .as_ref()
                        .map(|cm| Mod::from_class_mod(cm, scope))
                        .unwrap_or_default();
                    merged = merge(merged, own, None, &mut self.diags);
                    match self.lookup_class(scope.frame, base) {
                        Some(f) => found = f,
                        None => {
                            let class = self.frames[scope.frame].class;
                            self.unknown_class(base, class);
                            return;
                        }
                    }
                }
            }
        }
        self.err(Diagnostic::error(
            "extending a predefined type or an enumeration is not supported yet",
            x.span,
            "here",
        ));
    }

    /// The frame in which the definition of short class `id` (found with
    /// enclosing frame `parent`) is resolved.
    fn short_frame(&mut self, id: ClassId, parent: Option<FrameId>) -> FrameId {
        match parent {
            Some(p) => p,
            None => {
                let lib = self.lib;
                match lib.class(id).parent {
                    Some(p) => self.static_frame(p),
                    None => self.static_frame(id),
                }
            }
        }
    }

    /// Instantiate every element of `node` in order.
    pub fn instantiate_all(&mut self, node: NodeId) {
        let n = self.inst(node).map_or(0, |i| i.elems.len());
        for k in 0..n {
            self.instantiate_elem(node, k);
        }
    }

    /// The element `name` of instance `node`, instantiated if it was not
    /// yet. `None` if there is no such element, and also for a disabled
    /// conditional component (see [`Flattener::elem_state`]).
    pub fn child(&mut self, node: NodeId, name: &str) -> Option<NodeId> {
        let k = *self.inst(node)?.by_name.get(name)?;
        self.instantiate_elem(node, k)
    }

    /// The state of element `name` of `node`, if it has one.
    pub fn elem_state(&self, node: NodeId, name: &str) -> Option<(ElemState, bool)> {
        let i = self.inst(node)?;
        let k = *i.by_name.get(name)?;
        Some((i.elems[k].state, i.elems[k].protected))
    }

    fn instantiate_elem(&mut self, node: NodeId, k: usize) -> Option<NodeId> {
        let (name, clause, decl, frame, outer, pre, protected, state) = {
            let e = &self.inst(node)?.elems[k];
            (
                e.name.clone(),
                e.clause,
                e.decl,
                e.frame,
                e.outer.clone(),
                e.pre,
                e.protected,
                e.state,
            )
        };
        match state {
            ElemState::Done(n) => return Some(n),
            ElemState::Disabled | ElemState::Failed => return None,
            ElemState::Busy => {
                self.err(Diagnostic::error(
                    format!("`{name}` depends on itself"),
                    decl.name.span,
                    "declared here",
                ));
                return None;
            }
            ElemState::Pending => {}
        }
        self.set_state(node, k, ElemState::Busy);
        let scope = Scope {
            node: Some(node),
            frame,
        };
        if let Some(cond) = &decl.condition {
            match self.eval_condition(cond, scope) {
                Ok(true) => {}
                Ok(false) => {
                    self.set_state(node, k, ElemState::Disabled);
                    return None;
                }
                Err(d) => {
                    self.err(d);
                    self.set_state(node, k, ElemState::Failed);
                    return None;
                }
            }
        }
        let state = match self.declare(node, &name, clause, decl, scope, outer, pre, protected) {
            Some(n) => ElemState::Done(n),
            None => ElemState::Failed,
        };
        self.set_state(node, k, state);
        match state {
            ElemState::Done(n) => Some(n),
            _ => None,
        }
    }

    fn set_state(&mut self, node: NodeId, k: usize, s: ElemState) {
        if let Some(i) = self.inst_mut(node) {
            i.elems[k].state = s;
        }
    }

    /// A component declaration in instance `node`.
    #[allow(clippy::too_many_arguments)]
    fn declare(
        &mut self,
        node: NodeId,
        name: &str,
        clause: &'a ast::ComponentClause,
        decl: &'a ast::ComponentDecl,
        scope: Scope,
        outer: Mod<'a>,
        outer_pre: Prefixes,
        protected: bool,
    ) -> Option<NodeId> {
        if clause.connection == Some(ast::Connection::Stream) {
            self.err(Diagnostic::error(
                "stream connectors are not supported yet",
                clause.span,
                "here",
            ));
        }
        if clause.prefixes.inner || clause.prefixes.outer {
            self.err(Diagnostic::error(
                "`inner` and `outer` components are not supported yet",
                decl.name.span,
                "here",
            ));
            return None;
        }
        // (a final modification is caught where the modifications are
        // merged; this is the `final` prefix of the declaration)
        if (outer.binding.is_some() || !outer.args.is_empty())
            && clause.final_
            && outer.redeclare.is_none()
        {
            self.err(
                Diagnostic::error(
                    format!("`{name}` is final and cannot be modified"),
                    outer.span,
                    "modified here",
                )
                .with_label(decl.name.span, "declared final here"),
            );
        }
        let (type_name, type_frame, own, clause, dims) = match outer.redeclare {
            Some(r) => {
                let Element::Component(rc) = r.element else {
                    self.err(Diagnostic::error(
                        format!(
                            "`{name}` is a component: it is redeclared as a component, not a class"
                        ),
                        r.span,
                        "redeclared here",
                    ));
                    return None;
                };
                if !clause.prefixes.replaceable {
                    self.err(
                        Diagnostic::error(
                            format!("`{name}` is not replaceable and cannot be redeclared"),
                            r.span,
                            "redeclared here",
                        )
                        .with_label(decl.name.span, "declared here")
                        .with_help("declare it `replaceable` to allow redeclaring it"),
                    );
                    return None;
                }
                let rd = rc.components.first()?;
                let mut own = rd
                    .modification
                    .as_ref()
                    .map(|x| Mod::from_modification(x, r.scope))
                    .unwrap_or_default();
                // the constraining clause's modification applies to the
                // redeclared component
                if let Some(cm) = clause
                    .prefixes
                    .constraint
                    .as_ref()
                    .and_then(|c| c.modification.as_ref())
                {
                    let cmod = Mod::from_class_mod(cm, scope);
                    own = merge(own, cmod, Some(name), &mut self.diags);
                }
                self.check_constraint(
                    clause
                        .prefixes
                        .constraint
                        .as_ref()
                        .map(|c| &c.name)
                        .unwrap_or(&clause.type_name),
                    scope.frame,
                    &rc.type_name,
                    r.scope.frame,
                    r.span,
                );
                let dims: Vec<(&'a ast::Subscript, Scope)> = rd
                    .dims
                    .iter()
                    .chain(&rc.dims)
                    .map(|d| (d, r.scope))
                    .collect();
                (&rc.type_name, r.scope.frame, own, rc, dims)
            }
            None => {
                let mut own = decl
                    .modification
                    .as_ref()
                    .map(|x| Mod::from_modification(x, scope))
                    .unwrap_or_default();
                // the constraining clause's modification applies to the
                // default too, as OpenModelica merges it
                if let Some(cm) = clause
                    .prefixes
                    .constraint
                    .as_ref()
                    .and_then(|c| c.modification.as_ref())
                {
                    let cmod = Mod::from_class_mod(cm, scope);
                    own = merge(own, cmod, Some(name), &mut self.diags);
                }
                let dims: Vec<(&'a ast::Subscript, Scope)> = decl
                    .dims
                    .iter()
                    .chain(&clause.dims)
                    .map(|d| (d, scope))
                    .collect();
                (&clause.type_name, scope.frame, own, clause, dims)
            }
        };
        let mut outer = outer;
        outer.redeclare = None;
        let merged = merge(outer, own, Some(name), &mut self.diags);
        let pre = Prefixes {
            variability: clause.variability.or(outer_pre.variability),
            causality: clause.causality.or(outer_pre.causality),
            flow: clause.connection == Some(ast::Connection::Flow) || outer_pre.flow,
            final_: clause.final_ || outer_pre.final_,
            protected,
        };
        let path = join(&self.nodes[node].path, name);
        let span = decl.name.span;
        let desc = description(&decl.comment);
        if let Some(ty) = builtin_ty(&type_name.dotted()) {
            let decl = Declared {
                resolved: Resolved::Builtin(ty),
                connector: false,
                cname: ty.name().to_string(),
                pre,
                span,
                desc,
            };
            return self.declared(node, path, &decl, merged, dims);
        }
        let Some(found) = self.lookup_class(type_frame, type_name) else {
            let class = self.frames[type_frame].class;
            self.unknown_class(type_name, class);
            return None;
        };
        self.component(node, path, found, merged, pre, span, desc, dims)
    }

    /// A declared component: one element, or an array of them.
    fn declared(
        &mut self,
        parent: NodeId,
        path: String,
        d: &Declared,
        m: Mod<'a>,
        dims: Vec<(&'a ast::Subscript, Scope)>,
    ) -> Option<NodeId> {
        if dims.is_empty() {
            return self.element_of(parent, path, d, m);
        }
        let sizes = match self.array_sizes(&path, &dims, &m) {
            Ok(s) => s,
            Err(e) => {
                self.err(e);
                return None;
            }
        };
        let id = self.nodes.len();
        self.nodes.push(Node {
            path: path.clone(),
            parent: Some(parent),
            kind: NodeKind::Array {
                dims: sizes.clone(),
                elems: std::rc::Rc::from(Vec::new()),
            },
        });
        let total: usize = sizes.iter().product();
        let mut elems = Vec::with_capacity(total);
        for flat in 0..total {
            let idx = super::array::unflatten(&sizes, flat);
            let text: Vec<String> = idx.iter().map(|i| (i + 1).to_string()).collect();
            let epath = format!("{path}[{}]", text.join(","));
            let em = m.element(&idx, &sizes, &path);
            if let Some(n) = self.element_of(id, epath, d, em) {
                elems.push(n);
            } else {
                return None;
            }
        }
        if let NodeKind::Array { elems: e, .. } = &mut self.nodes[id].kind {
            *e = elems.into();
        }
        Some(id)
    }

    /// The sizes of an array declaration, known now (its parameters become
    /// structural); a `:` takes the size of the binding.
    fn array_sizes(
        &mut self,
        path: &str,
        dims: &[(&'a ast::Subscript, Scope)],
        m: &Mod<'a>,
    ) -> Result<Vec<usize>, Diagnostic> {
        let mut sizes = Vec::with_capacity(dims.len());
        let mut bound: Option<Vec<usize>> = None;
        for (k, (d, scope)) in dims.iter().enumerate() {
            match d {
                ast::Subscript::All(span) => {
                    if bound.is_none() {
                        let Some(b) = m.binding.clone() else {
                            return Err(Diagnostic::error(
                                format!("the size of `{path}` is not given: `:` needs a value to take it from"),
                                *span,
                                "size left open here",
                            )
                            .with_help("give the size, or a binding (`= {…}`) it can be taken from"));
                        };
                        let val = self.binding_value(&b)?;
                        bound = Some(val.dims().to_vec());
                    }
                    let from = bound.as_deref().unwrap_or(&[]);
                    let Some(&n) = from.get(k) else {
                        return Err(Diagnostic::error(
                            format!(
                                "the size of `{path}` is not given, and its value has no dimension {}",
                                k + 1
                            ),
                            *span,
                            "size left open here",
                        ));
                    };
                    sizes.push(n);
                }
                ast::Subscript::Expr(e) => {
                    let ctx = super::expr::Ctx::instance(*scope);
                    let (x, _) = self.scalar_value(e, &ctx)?;
                    let n = self.eval_expr(&x, e.span, "the size of an array")?;
                    if !(n >= 0.0 && n.fract() == 0.0 && n < 1e9) {
                        return Err(Diagnostic::error(
                            format!("the size of `{path}` must be a non-negative Integer, not {n}"),
                            e.span,
                            "here",
                        ));
                    }
                    sizes.push(n as usize);
                }
            }
        }
        Ok(sizes)
    }

    /// One element: a scalar variable or an instance of a class.
    fn element_of(
        &mut self,
        parent: NodeId,
        path: String,
        d: &Declared,
        m: Mod<'a>,
    ) -> Option<NodeId> {
        let (pre, span, desc) = (d.pre, d.span, d.desc.clone());
        match d.resolved {
            Resolved::Failed => None,
            Resolved::Builtin(ty) => {
                let n = self.new_scalar(parent, path, ty, m, pre, span, desc);
                if d.connector {
                    self.register_connector(n, span, Some(d.cname.clone()));
                }
                Some(n)
            }
            Resolved::Enum(k) => {
                let n = self.new_scalar(parent, path, Ty::Enum(k), m, pre, span, desc);
                if d.connector {
                    self.register_connector(n, span, Some(d.cname.clone()));
                }
                Some(n)
            }
            Resolved::Class {
                id,
                parent: cparent,
            } => {
                self.depth += 1;
                let r = if self.depth > 64 {
                    self.err(Diagnostic::error(
                        format!("the instance `{path}` is nested too deeply (recursive class?)"),
                        span,
                        "while instantiating this",
                    ));
                    None
                } else {
                    let lib = self.lib;
                    if let Some(b) = &m.binding {
                        let info = lib.class(id);
                        if info.kind() != ClassKind::Record {
                            self.err(Diagnostic::error(
                                format!(
                                    "`{path}` is an instance of the {} `{}`: it cannot be given a value",
                                    info.kind().keyword(),
                                    info.full_name
                                ),
                                b.span,
                                "value given here",
                            ));
                        }
                    }
                    if let Some(why) = super::annotation::obsolete_of(lib, id) {
                        let full = &lib.class(id).full_name;
                        let mut w =
                            Diagnostic::warning(format!("`{full}` is obsolete"), span, "used here");
                        if !why.is_empty() {
                            w = w.with_help(why);
                        }
                        self.err(w);
                    }
                    let node = self.new_instance(Some(parent), path, id, d.connector, false);
                    let frame = self.frame(id, Some(node), cparent);
                    self.register_body(node, id, frame, &m, pre);
                    self.check_modified_elements(node, &m, id);
                    self.check_protected_modified(node, &m);
                    self.instantiate_all(node);
                    if self.inst(node).is_some_and(|i| i.connector) {
                        self.register_connector(node, span, None);
                    }
                    Some(node)
                };
                self.depth -= 1;
                r
            }
        }
    }

    /// A component of class `found` at `path` in instance `parent`, with
    /// the array dimensions of its declaration.
    #[allow(clippy::too_many_arguments)]
    pub fn component(
        &mut self,
        parent: NodeId,
        path: String,
        found: Found<'a>,
        m: Mod<'a>,
        pre: Prefixes,
        span: Span,
        desc: String,
        mut dims: Vec<(&'a ast::Subscript, Scope)>,
    ) -> Option<NodeId> {
        let cname = self.name_of(&found);
        let (resolved, m, pre, connector, type_dims) = self.resolve_type(found, m, pre, span);
        if let Resolved::Class { id, .. } = resolved {
            let lib = self.lib;
            let info = lib.class(id);
            if matches!(
                info.kind(),
                ClassKind::Function | ClassKind::Package | ClassKind::Operator
            ) {
                self.err(Diagnostic::error(
                    format!(
                        "`{}` is a {} and cannot be a component",
                        info.full_name,
                        info.kind().keyword()
                    ),
                    span,
                    "declared here",
                ));
                return None;
            }
            if info.def.expandable {
                self.err(Diagnostic::error(
                    "expandable connectors are not supported yet",
                    span,
                    "declared here",
                ));
                return None;
            }
        }
        dims.extend(type_dims);
        let d = Declared {
            resolved,
            connector,
            cname,
            pre,
            span,
            desc,
        };
        self.declared(parent, path, &d, m, dims)
    }

    /// Follow short class definitions to a predefined type, an
    /// enumeration or a long class, merging their modifications and
    /// prefixes; also tells whether a connector was on the way
    /// (`connector RealInput = input Real`).
    fn resolve_type(
        &mut self,
        found: Found<'a>,
        mut m: Mod<'a>,
        mut pre: Prefixes,
        span: Span,
    ) -> (
        Resolved,
        Mod<'a>,
        Prefixes,
        bool,
        Vec<(&'a ast::Subscript, Scope)>,
    ) {
        let mut cur = found;
        let mut connector = false;
        // `type Vector3 = Real[3]`: the dimensions of the types, outermost
        // first, after those of the declaration
        let mut type_dims: Vec<(&'a ast::Subscript, Scope)> = Vec::new();
        for _ in 0..32 {
            let (kind, body, sframe, def_span, holder) = match cur {
                Found::Class { id, parent } => {
                    let lib = self.lib;
                    let info = lib.class(id);
                    let sframe = self.short_frame(id, parent);
                    (
                        info.kind(),
                        &info.def.body,
                        sframe,
                        info.def.name.span,
                        Some((id, parent)),
                    )
                }
                Found::Alias { def, scope } => {
                    (def.kind, &def.body, scope.frame, def.name.span, None)
                }
            };
            if kind == ClassKind::Connector {
                connector = true;
            }
            match body {
                ClassBody::Long { .. } => {
                    let Some((id, parent)) = holder else {
                        return (Resolved::Failed, m, pre, connector, type_dims);
                    };
                    return (Resolved::Class { id, parent }, m, pre, connector, type_dims);
                }
                ClassBody::Enumeration { literals, open, .. } => {
                    if *open {
                        self.err(Diagnostic::error(
                            "the enumeration `enumeration(:)` has no literals: redeclare it first",
                            def_span,
                            "declared here",
                        ));
                        return (Resolved::Failed, m, pre, connector, type_dims);
                    }
                    let Some((id, _)) = holder else {
                        self.err(Diagnostic::error(
                            "an enumeration in a redeclaration is not supported yet",
                            def_span,
                            "here",
                        ));
                        return (Resolved::Failed, m, pre, connector, type_dims);
                    };
                    let k = self.enum_index(id, literals);
                    return (Resolved::Enum(k), m, pre, connector, type_dims);
                }
                ClassBody::Der { .. } => {
                    self.err(Diagnostic::error(
                        "`der` types are not supported yet",
                        def_span,
                        "declared here",
                    ));
                    return (Resolved::Failed, m, pre, connector, type_dims);
                }
                ClassBody::Short {
                    causality,
                    base,
                    dims,
                    modification,
                    ..
                } => {
                    let scope = match cur {
                        Found::Alias { scope, .. } => scope,
                        Found::Class { .. } => Scope {
                            node: self.frames[sframe].node,
                            frame: sframe,
                        },
                    };
                    let mut own = modification
                        .as_ref()
                        .map(|cm| Mod::from_class_mod(cm, scope))
                        .unwrap_or_default();
                    // (a type's modification is of each element of an
                    // array declared of it)
                    if dims.is_empty() {
                        own.set_each();
                    }
                    m = merge(m, own, None, &mut self.diags);
                    type_dims.extend(dims.iter().map(|d| (d, scope)));
                    if causality.is_some() {
                        pre.causality = *causality;
                    }
                    if let Some(ty) = builtin_ty(&base.dotted()) {
                        if BUILTIN_TYPES.contains(&base.dotted().as_str()) {
                            return (Resolved::Builtin(ty), m, pre, connector, type_dims);
                        }
                    }
                    match self.lookup_class(sframe, base) {
                        Some(f) => cur = f,
                        None => {
                            let class = self.frames[sframe].class;
                            self.unknown_class(base, class);
                            return (Resolved::Failed, m, pre, connector, type_dims);
                        }
                    }
                }
            }
        }
        self.err(Diagnostic::error(
            "a chain of short class definitions that does not end",
            span,
            "declared here",
        ));
        (Resolved::Failed, m, pre, connector, type_dims)
    }

    /// The index of enumeration type `id` in the model's list.
    pub fn enum_index(&mut self, id: ClassId, literals: &[ast::EnumLiteral]) -> usize {
        if let Some(&k) = self.enum_of.get(&id) {
            return k;
        }
        let k = self.enums.len();
        self.enums.push(crate::flat::EnumType {
            name: self.lib.class(id).full_name.clone(),
            literals: literals.iter().map(|l| l.name.name.clone()).collect(),
        });
        self.enum_of.insert(id, k);
        k
    }

    /// A scalar variable of a predefined type or an enumeration.
    #[allow(clippy::too_many_arguments)]
    pub fn new_scalar(
        &mut self,
        parent: NodeId,
        path: String,
        ty: Ty,
        m: Mod<'a>,
        pre: Prefixes,
        span: Span,
        desc: String,
    ) -> NodeId {
        let variability = match pre.variability {
            Some(AV::Constant) => Variability::Constant,
            Some(AV::Parameter) => Variability::Parameter,
            Some(AV::Discrete) => Variability::Discrete,
            // Integer, Boolean and enumeration variables are discrete-time
            // (MLS §3.8.4)
            None if matches!(ty, Ty::Integer | Ty::Boolean | Ty::Enum(_)) => Variability::Discrete,
            None => Variability::Continuous,
        };
        let base = match ty {
            Ty::Real => BaseType::Real,
            Ty::Integer => BaseType::Integer,
            Ty::Boolean => BaseType::Boolean,
            Ty::String => BaseType::String,
            Ty::Enum(k) => BaseType::Enumeration(k),
        };
        let id = self.vars.len();
        let node = self.nodes.len();
        // (the elements of an array declared by the root class too)
        let mut owner = parent;
        while let Some(NodeKind::Array { .. }) = self.nodes.get(owner).map(|n| &n.kind) {
            owner = self.nodes[owner].parent.unwrap_or(owner);
        }
        let root_owned =
            owner == self.root && self.nodes.get(owner).is_some_and(|n| n.parent.is_none());
        self.vars.push(Var {
            name: path.clone(),
            ty: base,
            variability,
            input: pre.causality == Some(Causality::Input),
            output: pre.causality == Some(Causality::Output),
            flow: pre.flow,
            final_: pre.final_ || m.final_,
            binding: None,
            start: None,
            fixed: None,
            unit: None,
            min: None,
            max: None,
            nominal: None,
            display_unit: None,
            state_select: None,
            protected: pre.protected,
            hidden: false,
            structural: false,
            description: desc,
            span,
        });
        self.info.push(VarInfo {
            node,
            modification: m,
            ty,
            binding: None,
            resolving: false,
            value: None,
            root_owned,
        });
        self.nodes.push(super::instance::Node {
            path,
            parent: Some(parent),
            kind: NodeKind::Scalar(id),
        });
        node
    }

    /// Every element a modification names must exist.
    fn check_modified_elements(&mut self, node: NodeId, m: &Mod<'a>, class: ClassId) {
        let mut missing = Vec::new();
        for (n, am) in m.names() {
            let Some(inst) = self.inst(node) else { return };
            if inst.by_name.contains_key(n) || inst.classes.contains_key(n) || is_attribute(n) {
                continue;
            }
            if am.redeclare.is_some() && self.has_class(class, n) {
                continue;
            }
            missing.push((n.to_string(), am.span));
        }
        if missing.is_empty() {
            return;
        }
        let Some(inst) = self.inst(node) else { return };
        // (in declaration order: the suggestions do not depend on hashing)
        let names: Vec<String> = inst.elems.iter().map(|e| e.name.clone()).collect();
        let full = self.lib.class(class).full_name.clone();
        for (n, span) in missing {
            let near: Vec<String> = names
                .iter()
                .filter(|k| edit_distance(k, &n) <= 2)
                .cloned()
                .collect();
            let mut d = Diagnostic::error(
                format!("`{full}` has no element `{n}` to modify"),
                span,
                "modified here",
            );
            if !near.is_empty() {
                d = d.with_help(format!("did you mean {}?", quote_list(&near)));
            }
            self.err(d);
        }
    }

    /// A protected element cannot be modified from outside its class (a
    /// component's declaration or a short class); an extends clause of a
    /// derived class may.
    fn check_protected_modified(&mut self, node: NodeId, m: &Mod<'a>) {
        let Some(inst) = self.inst(node) else { return };
        let mut bad = Vec::new();
        for (n, am) in m.names() {
            if let Some(&k) = inst.by_name.get(n) {
                if inst.elems[k].protected && !is_attribute(n) {
                    bad.push((n.to_string(), am.span, inst.elems[k].decl.name.span));
                }
            }
        }
        let path = self.nodes[node].path.clone();
        for (n, span, decl) in bad {
            self.err(
                Diagnostic::error(
                    format!("`{path}.{n}` is protected and cannot be modified from outside its class"),
                    span,
                    "modified here",
                )
                .with_label(decl, "declared protected here")
                .with_help("only public elements can be modified; a class that extends it may modify it in its extends clause"),
            );
        }
    }

    /// Whether class `class` has (or inherits) a nested class `name`.
    fn has_class(&mut self, class: ClassId, name: &str) -> bool {
        self.member_class(
            Found::Class {
                id: class,
                parent: None,
            },
            name,
        )
        .is_some()
    }

    /// A replaceable class `cd` declared in a class of `node`: where the
    /// instance redeclares it, the new class must satisfy its constraint.
    fn check_class_redeclaration(&mut self, node: NodeId, frame: FrameId, cd: &'a ast::ClassDef) {
        let Some(Found::Alias { def, scope }) = self.redeclared_class(node, &cd.name.name) else {
            return;
        };
        let ClassBody::Short { base: new_base, .. } = &def.body else {
            return;
        };
        let constraint = match (&cd.prefixes.constraint, &cd.body) {
            (Some(c), _) => &c.name,
            (None, ClassBody::Short { base, .. }) => base,
            _ => return,
        };
        self.check_constraint(constraint, frame, new_base, scope.frame, def.name.span);
    }

    /// A redeclared class (`new`, looked up from `new_frame`) must have
    /// every public component of the constraining class (`constraint`,
    /// looked up from `frame`), as Modelica's subtype rule asks.
    fn check_constraint(
        &mut self,
        constraint: &'a ast::Name,
        frame: FrameId,
        new: &'a ast::Name,
        new_frame: FrameId,
        span: Span,
    ) {
        if builtin_ty(&constraint.dotted()).is_some() {
            return;
        }
        let (Some(c), Some(n)) = (
            self.lookup_class(frame, constraint),
            self.lookup_class(new_frame, new),
        ) else {
            return;
        };
        let want = self.public_components(c);
        let have = self.public_components(n);
        let missing: Vec<String> = want
            .iter()
            .filter(|w| !have.contains(w))
            .map(|w| format!("`{w}`"))
            .collect();
        if !missing.is_empty() {
            let cname = self.name_of(&c);
            let nname = self.name_of(&n);
            self.err(
                Diagnostic::error(
                    format!(
                        "`{nname}` does not satisfy the constraint `{cname}` of this redeclaration"
                    ),
                    span,
                    "redeclared here",
                )
                .with_help(format!(
                    "`{nname}` lacks {} of `{cname}`",
                    missing.join(", ")
                )),
            );
        }
    }

    /// The names of the public components of a class and its bases.
    fn public_components(&mut self, found: Found<'a>) -> Vec<String> {
        let mut out = Vec::new();
        let mut todo = vec![found];
        let mut seen = Vec::new();
        while let Some(f) = todo.pop() {
            let Some((id, parent)) = self.long_class_of(f) else {
                continue;
            };
            if seen.contains(&id) {
                continue;
            }
            seen.push(id);
            let lib = self.lib;
            let frame = self.frame(id, None, parent);
            if let ClassBody::Long { sections, .. } = &lib.class(id).def.body {
                for s in sections {
                    let Section::Elements {
                        visibility: Visibility::Public,
                        elements,
                        ..
                    } = s
                    else {
                        continue;
                    };
                    for e in elements {
                        match e {
                            Element::Component(c) => {
                                out.extend(c.components.iter().map(|d| d.name.name.clone()))
                            }
                            Element::Extends(x) => {
                                if let Some(b) = self.lookup_base(frame, &x.base) {
                                    todo.push(b);
                                }
                            }
                            _ => {}
                        }
                    }
                }
            }
        }
        out
    }

    pub fn unknown_class(&mut self, name: &ast::Name, scope: ClassId) {
        let n = name.dotted();
        let near = self
            .lib
            .similar_names(name.parts.last().map_or("", |p| &p.name));
        let mut d = Diagnostic::error(
            format!(
                "unknown class `{n}` (looked up from `{}`)",
                self.lib.class(scope).full_name
            ),
            name.span,
            "not found",
        );
        if !near.is_empty() {
            d = d.with_help(format!("did you mean {}?", quote_list(&near)));
        }
        self.err(d);
    }

    /// Record a connector instance (or a scalar connector such as a
    /// `RealInput`) and its variables.
    fn register_connector(&mut self, node: NodeId, span: Span, class: Option<String>) {
        let mut vars = Vec::new();
        let base = self.nodes[node].path.clone();
        let mut stack = vec![node];
        while let Some(n) = stack.pop() {
            match &self.nodes[n].kind {
                NodeKind::Scalar(v) => {
                    let name = &self.nodes[n].path;
                    let suffix = name
                        .strip_prefix(&base)
                        .map(|s| s.trim_start_matches('.'))
                        .unwrap_or("")
                        .to_string();
                    vars.push((suffix, *v, self.vars[*v].flow));
                }
                NodeKind::Instance(i) => {
                    for e in i.elems.iter().rev() {
                        if let ElemState::Done(c) = e.state {
                            stack.push(c);
                        }
                    }
                }
                NodeKind::Array { elems, .. } => stack.extend(elems.iter().rev()),
            }
        }
        let class = match (&self.nodes[node].kind, class) {
            (_, Some(c)) => c,
            (NodeKind::Instance(i), None) => self.lib.class(i.class).full_name.clone(),
            (NodeKind::Scalar(v), None) => self.vars[*v].ty.name().to_string(),
            (NodeKind::Array { .. }, None) => String::from("array"),
        };
        self.connectors
            .insert(node, ConnectorInfo { vars, class, span });
    }
}
