//! Phase 3: instantiation and flattening.
//!
//! From a root class of a [`Library`] to a [`FlatModel`]: the instance tree
//! is built with Modelica's rules (extends with merged modifications, outer
//! modifications overriding inner ones, `final` respected, modification
//! expressions resolved in the scope where they are written), connections
//! become equations (equal potentials, flows summing to zero, unconnected
//! flows zero), user functions are inlined, and the result is checked for
//! balance (as many equations as unknowns) before anything else.

use std::collections::{BTreeMap, HashMap, HashSet};

use crate::ast::{self, Causality, ClassBody, ClassKind, Element, Section, Variability as AV};
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::library::{edit_distance, ClassId, Library};
use crate::source::Span;

/// Flatten class `root` (a full name such as `Fig16`) of `lib`.
pub fn flatten(lib: &Library, root: &str) -> Result<FlatModel, Vec<Diagnostic>> {
    flatten_checked(lib, root, false)
}

/// Check a class as a component: flatten it, accepting inputs left open
/// (they are connected where the component is used). Returns every problem.
pub fn check_component(lib: &Library, root: &str) -> Vec<Diagnostic> {
    match flatten_checked(lib, root, true) {
        Ok(_) => Vec::new(),
        Err(d) => d,
    }
}

fn flatten_checked(
    lib: &Library,
    root: &str,
    open_inputs_ok: bool,
) -> Result<FlatModel, Vec<Diagnostic>> {
    let Some(id) = lib.by_full_name(root) else {
        let near = lib.similar_names(root);
        let mut d = Diagnostic::error(format!("no model named `{root}`"), Span::default(), "");
        if !near.is_empty() {
            d = d.with_help(format!("did you mean {}?", quote_list(&near)));
        }
        return Err(vec![d]);
    };
    let mut f = Flattener {
        lib,
        vars: Vec::new(),
        index: HashMap::new(),
        instances: HashMap::new(),
        connectors: BTreeMap::new(),
        pending: Vec::new(),
        connects: Vec::new(),
        diags: Vec::new(),
        depth: 0,
        attrs: Vec::new(),
    };
    let class = lib.class(id);
    if !matches!(
        class.kind(),
        ClassKind::Model | ClassKind::Block | ClassKind::Class
    ) {
        return Err(vec![Diagnostic::error(
            format!(
                "`{root}` is a {}, not a model that can be simulated",
                class.kind().keyword()
            ),
            class.def.name.span,
            "defined here",
        )]);
    }
    if class.def.partial {
        return Err(vec![Diagnostic::error(
            format!("`{root}` is a partial model and cannot be simulated on its own"),
            class.def.name.span,
            "declared `partial` here",
        )
        .with_help("simulate a model that extends it")]);
    }
    f.instantiate(
        id,
        "",
        &Mod::default(),
        &Prefixes::default(),
        class.def.name.span,
    );
    let mut model = FlatModel {
        name: root.to_string(),
        vars: Vec::new(),
        equations: Vec::new(),
        initial_equations: Vec::new(),
        asserts: Vec::new(),
        experiment: experiment_of(lib, id),
    };
    f.finish(&mut model);
    if f.diags.iter().any(|d| d.is_error()) {
        return Err(f.diags);
    }
    balance(&model, lib.class(id).def.name.span, open_inputs_ok)?;
    Ok(model)
}

fn quote_list(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// Prefixes that flow from a component clause into the scalars it holds.
#[derive(Debug, Clone, Copy, Default)]
struct Prefixes {
    variability: Option<AV>,
    causality: Option<Causality>,
    flow: bool,
    final_: bool,
}

/// Where an expression is resolved: the class it is written in, and the
/// instance path of that class.
#[derive(Debug, Clone)]
struct Scope {
    class: ClassId,
    path: String,
}

/// A (merged) modification.
#[derive(Debug, Clone, Default)]
struct Mod {
    binding: Option<(ast::Expr, Scope)>,
    args: Vec<(String, Mod)>,
    final_: bool,
    span: Span,
}

impl Mod {
    fn from_class_mod(cm: &ast::ClassMod, scope: &Scope) -> Mod {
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
            inner.span = a.span;
            // `a.b = 1` is `a(b = 1)`.
            let names: Vec<&str> = a.name.parts.iter().map(|p| p.name.as_str()).collect();
            for n in names.iter().skip(1).rev() {
                inner = Mod {
                    args: vec![(n.to_string(), inner)],
                    span: a.span,
                    ..Mod::default()
                };
            }
            if let Some(first) = names.first() {
                m.args.push((first.to_string(), inner));
            }
        }
        m
    }

    fn from_modification(x: &ast::Modification, scope: &Scope) -> Mod {
        let mut m = match &x.class_mod {
            Some(cm) => Mod::from_class_mod(cm, scope),
            None => Mod::default(),
        };
        m.span = x.span;
        if let Some(b) = &x.binding {
            m.binding = Some((b.clone(), scope.clone()));
        }
        m
    }

    /// The modification of element `name` (merged, if given several times).
    fn arg(&self, name: &str) -> Mod {
        let mut out = Mod::default();
        for (n, m) in &self.args {
            if n == name {
                // (the same element modified twice at one level: the last
                // one wins; not a final violation)
                out = merge_mod(out, m.clone(), None, &mut Vec::new());
            }
        }
        out
    }
}

/// `outer` overrides `inner` (the modification written further out wins),
/// except where `inner` is `final`: then the outer modification is an error
/// (pushed to `errs`, naming the element `name` where it is known) and the
/// final one stays.
fn merge_mod(outer: Mod, inner: Mod, name: Option<&str>, errs: &mut Vec<Diagnostic>) -> Mod {
    if inner.final_ && (outer.binding.is_some() || !outer.args.is_empty()) {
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
    }
    m.final_ |= outer.final_;
    for (n, om) in outer.args {
        if let Some(pos) = m.args.iter().position(|(k, _)| *k == n) {
            let im = m.args.remove(pos).1;
            let merged = merge_mod(om, im, Some(&n), errs);
            m.args.push((n, merged));
        } else {
            m.args.push((n, om));
        }
    }
    m
}

struct ConnectorInfo {
    /// (suffix after the connector path, variable, is flow)
    vars: Vec<(String, VarId, bool)>,
    class: String,
    span: Span,
}

struct Pending {
    eq: ast::Equation,
    scope: Scope,
    initial: bool,
}

struct Flattener<'a> {
    lib: &'a Library,
    vars: Vec<Var>,
    index: HashMap<String, VarId>,
    /// Instance paths of class instances, with their class.
    instances: HashMap<String, ClassId>,
    connectors: BTreeMap<String, ConnectorInfo>,
    pending: Vec<Pending>,
    connects: Vec<(String, String, Scope, Span)>,
    diags: Vec<Diagnostic>,
    depth: usize,
    /// Attribute and binding modifications of each scalar, resolved in
    /// `finish` when every variable exists.
    attrs: Vec<(VarId, Mod)>,
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

fn parent_path(path: &str) -> &str {
    path.rfind('.').map_or("", |i| &path[..i])
}

const BUILTIN_TYPES: [&str; 4] = ["Real", "Integer", "Boolean", "String"];

impl<'a> Flattener<'a> {
    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// Instantiate class `id` at `path` with modification `m`.
    fn instantiate(&mut self, id: ClassId, path: &str, m: &Mod, pre: &Prefixes, span: Span) {
        self.depth += 1;
        if self.depth > 64 {
            self.err(Diagnostic::error(
                format!("the instance `{path}` is nested too deeply (recursive class?)"),
                span,
                "while instantiating this",
            ));
            self.depth -= 1;
            return;
        }
        let info = self.lib.class(id);
        // The variables of this instance are the ones created from here on.
        let first_var = self.vars.len();
        match &info.def.body {
            ClassBody::Short {
                causality,
                base,
                modification,
                dims,
                ..
            } => {
                if !dims.is_empty() {
                    self.err(Diagnostic::error(
                        "array types are not supported yet",
                        info.def.name.span,
                        "array dimensions here",
                    ));
                }
                let scope = Scope {
                    class: info.parent.unwrap_or(id),
                    path: parent_path(path).to_string(),
                };
                let own = modification
                    .as_ref()
                    .map(|cm| Mod::from_class_mod(cm, &scope))
                    .unwrap_or_default();
                let merged = merge_mod(m.clone(), own, None, &mut self.diags);
                let mut pre = *pre;
                if causality.is_some() {
                    pre.causality = *causality;
                }
                let is_connector = info.kind() == ClassKind::Connector;
                let base_name = base.dotted();
                if BUILTIN_TYPES.contains(&base_name.as_str()) {
                    self.scalar(&base_name, path, &merged, &pre, span, info.def.name.span);
                    if is_connector {
                        self.register_connector(path, &info.full_name, span, first_var);
                    }
                } else {
                    match self.lib.lookup_class(info.parent.unwrap_or(id), base) {
                        Some(b) => {
                            self.instantiate(b, path, &merged, &pre, span);
                            if is_connector && !self.connectors.contains_key(path) {
                                self.register_connector(path, &info.full_name, span, first_var);
                            }
                        }
                        None => self.unknown_class(base, id),
                    }
                }
            }
            ClassBody::Enumeration { .. } | ClassBody::Der { .. } => {
                self.err(Diagnostic::error(
                    "enumeration and `der` types are not supported yet",
                    info.def.name.span,
                    "declared here",
                ));
            }
            ClassBody::Long { sections, .. } => {
                if info.kind() == ClassKind::Function || info.kind() == ClassKind::Package {
                    self.err(Diagnostic::error(
                        format!(
                            "`{}` is a {} and cannot be a component",
                            info.full_name,
                            info.kind().keyword()
                        ),
                        span,
                        "declared here",
                    ));
                    self.depth -= 1;
                    return;
                }
                if !path.is_empty() {
                    self.instances.insert(path.to_string(), id);
                }
                let scope = Scope {
                    class: id,
                    path: path.to_string(),
                };
                let mut names: HashSet<String> = HashSet::new();
                self.contents(id, sections, &scope, m, pre, &mut names);
                // Every modified element must exist.
                for (n, am) in &m.args {
                    if !names.contains(n) && !is_attribute(n) {
                        let near: Vec<String> = names
                            .iter()
                            .filter(|k| edit_distance(k, n) <= 2)
                            .cloned()
                            .collect();
                        let mut d = Diagnostic::error(
                            format!("`{}` has no element `{n}` to modify", info.full_name),
                            am.span,
                            "modified here",
                        );
                        if !near.is_empty() {
                            d = d.with_help(format!("did you mean {}?", quote_list(&near)));
                        }
                        self.err(d);
                    }
                }
                if info.kind() == ClassKind::Connector {
                    self.register_connector(path, &info.full_name, span, first_var);
                }
            }
        }
        self.depth -= 1;
    }

    /// The elements and equations of a long class (and its bases) at `scope`.
    fn contents(
        &mut self,
        id: ClassId,
        sections: &[Section],
        scope: &Scope,
        m: &Mod,
        pre: &Prefixes,
        names: &mut HashSet<String>,
    ) {
        let lib = self.lib;
        for s in sections {
            match s {
                Section::Elements { elements, .. } => {
                    for e in elements {
                        match e {
                            Element::Extends(x) => {
                                let Some(b) = lib.lookup_class(id, &x.base) else {
                                    self.unknown_class(&x.base, id);
                                    continue;
                                };
                                let own = x
                                    .modification
                                    .as_ref()
                                    .map(|cm| Mod::from_class_mod(cm, scope))
                                    .unwrap_or_default();
                                let merged = merge_mod(m.clone(), own, None, &mut self.diags);
                                let binfo = lib.class(b);
                                match &binfo.def.body {
                                    ClassBody::Long { sections, .. } => {
                                        let bscope = Scope {
                                            class: b,
                                            path: scope.path.clone(),
                                        };
                                        self.contents(b, sections, &bscope, &merged, pre, names);
                                    }
                                    _ => {
                                        self.err(Diagnostic::error(
                                            "extending a short class is not supported yet",
                                            x.span,
                                            "here",
                                        ));
                                    }
                                }
                            }
                            Element::Component(c) => self.component(id, c, scope, m, pre, names),
                            Element::Import(_) | Element::Class(_) => {}
                        }
                    }
                }
                Section::Equations {
                    initial, equations, ..
                } => {
                    for eq in equations {
                        self.pending.push(Pending {
                            eq: eq.clone(),
                            scope: scope.clone(),
                            initial: *initial,
                        });
                    }
                }
                Section::Algorithm { span, .. } => {
                    self.err(
                        Diagnostic::error(
                            "algorithm sections in models are not supported yet",
                            *span,
                            "here",
                        )
                        .with_help("write equations, or move the algorithm into a function"),
                    );
                }
            }
        }
    }

    fn component(
        &mut self,
        class: ClassId,
        c: &ast::ComponentClause,
        scope: &Scope,
        m: &Mod,
        outer: &Prefixes,
        names: &mut HashSet<String>,
    ) {
        let lib = self.lib;
        let pre = Prefixes {
            variability: c.variability.or(outer.variability),
            causality: c.causality.or(outer.causality),
            flow: c.connection == Some(ast::Connection::Flow) || outer.flow,
            final_: c.final_ || outer.final_,
        };
        if c.connection == Some(ast::Connection::Stream) {
            self.err(Diagnostic::error(
                "stream connectors are not supported yet",
                c.span,
                "here",
            ));
        }
        if !c.dims.is_empty() {
            self.err(Diagnostic::error(
                "arrays are not supported yet",
                c.span,
                "array dimensions here",
            ));
            return;
        }
        for d in &c.components {
            names.insert(d.name.name.clone());
            if !d.dims.is_empty() {
                self.err(Diagnostic::error(
                    "arrays are not supported yet",
                    d.name.span,
                    "array dimensions here",
                ));
                continue;
            }
            if let Some(cond) = &d.condition {
                match cond.kind {
                    ast::ExprKind::Bool(true) => {}
                    ast::ExprKind::Bool(false) => continue,
                    _ => {
                        self.err(Diagnostic::error(
                            "conditional components are supported only with a literal \
                             `true` or `false` condition",
                            cond.span,
                            "condition here",
                        ));
                        continue;
                    }
                }
            }
            let own = d
                .modification
                .as_ref()
                .map(|x| Mod::from_modification(x, scope))
                .unwrap_or_default();
            let outer_mod = m.arg(&d.name.name);
            // (a final modification is caught where the modifications are
            // merged; this is the `final` prefix of the declaration)
            if outer_mod.binding.is_some() && c.final_ {
                self.err(
                    Diagnostic::error(
                        format!("`{}` is final and cannot be modified", d.name.name),
                        outer_mod.span,
                        "modified here",
                    )
                    .with_label(d.name.span, "declared final here"),
                );
            }
            let merged = merge_mod(outer_mod, own, Some(&d.name.name), &mut self.diags);
            let path = join(&scope.path, &d.name.name);
            let tname = c.type_name.dotted();
            let cpre = pre;
            if BUILTIN_TYPES.contains(&tname.as_str()) {
                self.scalar(&tname, &path, &merged, &cpre, d.name.span, d.name.span);
                if let Some(v) = self.index.get(&path).copied() {
                    self.vars[v].description = description(&d.comment);
                }
                continue;
            }
            match lib.lookup_class(class, &c.type_name) {
                Some(t) => {
                    self.instantiate(t, &path, &merged, &cpre, d.name.span);
                    if let Some(v) = self.index.get(&path).copied() {
                        if self.vars[v].description.is_empty() {
                            self.vars[v].description = description(&d.comment);
                        }
                    }
                }
                None => self.unknown_class(&c.type_name, class),
            }
        }
    }

    fn unknown_class(&mut self, name: &ast::Name, scope: ClassId) {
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

    /// A scalar variable of a built-in type.
    fn scalar(&mut self, ty: &str, path: &str, m: &Mod, pre: &Prefixes, span: Span, _decl: Span) {
        let ty = match ty {
            "Integer" => BaseType::Integer,
            "Boolean" => BaseType::Boolean,
            "String" => BaseType::String,
            _ => BaseType::Real,
        };
        let variability = match pre.variability {
            Some(AV::Constant) => Variability::Constant,
            Some(AV::Parameter) => Variability::Parameter,
            Some(AV::Discrete) => Variability::Discrete,
            None => Variability::Continuous,
        };
        if self.index.contains_key(path) {
            return;
        }
        let id = self.vars.len();
        self.index.insert(path.to_string(), id);
        self.vars.push(Var {
            name: path.to_string(),
            ty,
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
            description: String::new(),
            span,
        });
        // Attributes and the binding are resolved in `finish`, when every
        // variable exists; keep the modification for then.
        self.attrs.push((id, m.clone()));
    }

    fn register_connector(&mut self, path: &str, class: &str, span: Span, first_var: VarId) {
        let prefix = format!("{path}.");
        let vars: Vec<(String, VarId, bool)> = self.vars[first_var..]
            .iter()
            .enumerate()
            .map(|(i, v)| (i + first_var, v))
            .filter_map(|(i, v)| {
                if v.name == path {
                    Some((String::new(), i, v.flow))
                } else {
                    v.name
                        .strip_prefix(&prefix)
                        .map(|s| (s.to_string(), i, v.flow))
                }
            })
            .collect();
        self.connectors.insert(
            path.to_string(),
            ConnectorInfo {
                vars,
                class: class.to_string(),
                span,
            },
        );
    }

    // ------------------------------------------------------------ finishing

    fn finish(&mut self, model: &mut FlatModel) {
        let mut equations = Vec::new();
        // Attributes and bindings. Resolving them may instantiate package
        // constants, which add to the list: hence the index loop.
        let mut k = 0;
        while k < self.attrs.len() {
            let (id, m) = self.attrs[k].clone();
            k += 1;
            let name = self.vars[id].name.clone();
            for (attr, am) in &m.args {
                let Some((e, sc)) = &am.binding else {
                    if !am.args.is_empty() {
                        self.err(Diagnostic::error(
                            format!("`{name}` is a scalar: `{attr}` cannot have a modification"),
                            am.span,
                            "here",
                        ));
                    }
                    continue;
                };
                match attr.as_str() {
                    "start" => self.vars[id].start = self.resolve(e, sc),
                    "min" => self.vars[id].min = self.resolve(e, sc),
                    "max" => self.vars[id].max = self.resolve(e, sc),
                    "nominal" => self.vars[id].nominal = self.resolve(e, sc),
                    "fixed" => match e.kind {
                        ast::ExprKind::Bool(b) => self.vars[id].fixed = Some(b),
                        _ => self.err(Diagnostic::error(
                            "`fixed` must be `true` or `false`",
                            e.span,
                            "here",
                        )),
                    },
                    "unit" => match &e.kind {
                        ast::ExprKind::String(s) => self.vars[id].unit = Some(s.unescaped()),
                        _ => self.err(Diagnostic::error("`unit` must be a string", e.span, "here")),
                    },
                    "displayUnit" | "quantity" | "stateSelect" => {}
                    other => self.err(Diagnostic::error(
                        format!("`{name}` is a scalar and has no attribute `{other}`"),
                        am.span,
                        "here",
                    )
                    .with_help("the attributes are start, fixed, unit, min, max, nominal, displayUnit, quantity")),
                }
            }
            if let Some((e, sc)) = &m.binding {
                let Some(value) = self.resolve(e, sc) else {
                    continue;
                };
                match self.vars[id].variability {
                    Variability::Parameter | Variability::Constant => {
                        self.vars[id].binding = Some(value)
                    }
                    _ => equations.push(Equation {
                        lhs: Expr::Var(id),
                        rhs: value,
                        origin: Origin {
                            kind: OriginKind::Binding,
                            component: parent_path(&name).to_string(),
                            span: e.span,
                        },
                    }),
                }
            }
        }
        // Parameters without a value take their start value, as in Modelica.
        for v in &mut self.vars {
            if matches!(
                v.variability,
                Variability::Parameter | Variability::Constant
            ) && v.binding.is_none()
            {
                v.binding = v.start.clone();
            }
        }
        for i in 0..self.vars.len() {
            let v = &self.vars[i];
            if matches!(
                v.variability,
                Variability::Parameter | Variability::Constant
            ) && v.binding.is_none()
                && v.ty != BaseType::String
            {
                let d = Diagnostic::error(
                    format!("the parameter `{}` has no value", v.name),
                    v.span,
                    "declared here",
                )
                .with_help("give it a default (`= value`) or set it through a modification");
                self.err(d);
            }
        }
        // Equations.
        let pending = std::mem::take(&mut self.pending);
        let mut initial = Vec::new();
        let mut asserts = Vec::new();
        for p in &pending {
            let mut out = Vec::new();
            self.equation(&p.eq, &p.scope, &mut out, &mut asserts);
            if p.initial {
                initial.extend(out);
            } else {
                equations.extend(out);
            }
        }
        self.connections(&mut equations);
        model.vars = std::mem::take(&mut self.vars);
        model.equations = equations;
        model.initial_equations = initial;
        model.asserts = asserts;
    }

    fn equation(
        &mut self,
        eq: &ast::Equation,
        scope: &Scope,
        out: &mut Vec<Equation>,
        asserts: &mut Vec<Assert>,
    ) {
        let origin = Origin {
            kind: OriginKind::Equation,
            component: scope.path.clone(),
            span: eq.span,
        };
        match &eq.kind {
            ast::EquationKind::Simple { lhs, rhs } => {
                if let (Some(l), Some(r)) = (self.resolve(lhs, scope), self.resolve(rhs, scope)) {
                    out.push(Equation {
                        lhs: l,
                        rhs: r,
                        origin,
                    });
                }
            }
            ast::EquationKind::Connect { a, b } => {
                let pa = join(&scope.path, &a.dotted());
                let pb = join(&scope.path, &b.dotted());
                for (p, r) in [(&pa, a), (&pb, b)] {
                    if !self.connectors.contains_key(p.as_str()) {
                        self.err(Diagnostic::error(
                            format!("`{}` is not a connector", r.dotted()),
                            r.span,
                            "connect needs two connectors",
                        ));
                        return;
                    }
                }
                self.connects.push((pa, pb, scope.clone(), eq.span));
            }
            ast::EquationKind::If { branches, else_ } => {
                let mut conds = Vec::new();
                let mut blocks = Vec::new();
                for (c, body) in branches {
                    let Some(c) = self.resolve(c, scope) else {
                        return;
                    };
                    conds.push(c);
                    let mut b = Vec::new();
                    for e in body {
                        self.equation(e, scope, &mut b, asserts);
                    }
                    blocks.push(b);
                }
                let mut else_block = Vec::new();
                match else_ {
                    Some(body) => {
                        for e in body {
                            self.equation(e, scope, &mut else_block, asserts);
                        }
                    }
                    None => {
                        self.err(
                            Diagnostic::error(
                                "an if-equation needs an `else` branch",
                                eq.span,
                                "this if-equation",
                            )
                            .with_help(
                                "every branch must give the same number of equations, \
                                 so that the model has as many equations whichever branch is taken",
                            ),
                        );
                        return;
                    }
                }
                let n = else_block.len();
                if blocks.iter().any(|b| b.len() != n) {
                    self.err(Diagnostic::error(
                        "the branches of this if-equation have different numbers of equations",
                        eq.span,
                        "this if-equation",
                    ));
                    return;
                }
                for k in 0..n {
                    let same_lhs = blocks.iter().all(|b| b[k].lhs == else_block[k].lhs);
                    let lhs = if same_lhs {
                        else_block[k].lhs.clone()
                    } else {
                        Expr::If(
                            conds
                                .iter()
                                .cloned()
                                .zip(blocks.iter().map(|b| b[k].lhs.clone()))
                                .collect(),
                            Box::new(else_block[k].lhs.clone()),
                        )
                    };
                    let rhs = Expr::If(
                        conds
                            .iter()
                            .cloned()
                            .zip(blocks.iter().map(|b| b[k].rhs.clone()))
                            .collect(),
                        Box::new(else_block[k].rhs.clone()),
                    );
                    out.push(Equation {
                        lhs,
                        rhs,
                        origin: origin.clone(),
                    });
                }
            }
            ast::EquationKind::For { .. } => self.err(Diagnostic::error(
                "for-equations are not supported yet",
                eq.span,
                "here",
            )),
            ast::EquationKind::When { .. } => self.err(Diagnostic::error(
                "when-equations are not supported yet",
                eq.span,
                "here",
            )),
            ast::EquationKind::Call { func, args } => {
                if func.dotted() == "assert" {
                    let cond = args.first().and_then(|a| match a {
                        ast::Arg::Positional(e) | ast::Arg::Named(_, e) => self.resolve(e, scope),
                    });
                    let message = match args.get(1) {
                        Some(ast::Arg::Positional(e)) | Some(ast::Arg::Named(_, e)) => {
                            string_value(e)
                        }
                        None => String::new(),
                    };
                    if let Some(condition) = cond {
                        asserts.push(Assert {
                            condition,
                            message,
                            origin,
                        });
                    }
                } else {
                    self.err(Diagnostic::error(
                        format!("`{}(…)` cannot be used as an equation", func.dotted()),
                        eq.span,
                        "here",
                    ));
                }
            }
        }
    }

    fn connections(&mut self, equations: &mut Vec<Equation>) {
        // Elements are (connector path, outside?); outside = the connector is
        // declared in the class where the connect is written.
        let mut parent: HashMap<(String, bool), (String, bool)> = HashMap::new();
        fn find(
            p: &mut HashMap<(String, bool), (String, bool)>,
            k: &(String, bool),
        ) -> (String, bool) {
            let mut cur = k.clone();
            while let Some(n) = p.get(&cur) {
                if *n == cur {
                    break;
                }
                cur = n.clone();
            }
            cur
        }
        let connects = std::mem::take(&mut self.connects);
        let mut spans: HashMap<(String, bool), (Span, String)> = HashMap::new();
        for (a, b, scope, span) in &connects {
            let ka = (a.clone(), parent_path(a) == scope.path);
            let kb = (b.clone(), parent_path(b) == scope.path);
            let (ca, cb) = (&self.connectors[a], &self.connectors[b]);
            let sig = |c: &ConnectorInfo| {
                let mut s: Vec<(String, bool)> =
                    c.vars.iter().map(|(n, _, f)| (n.clone(), *f)).collect();
                s.sort();
                s
            };
            if sig(ca) != sig(cb) {
                let d = Diagnostic::error(
                    format!(
                        "cannot connect `{a}` ({}) to `{b}` ({}): their variables differ",
                        ca.class, cb.class
                    ),
                    *span,
                    "incompatible connectors",
                )
                .with_help("connect connectors of the same kind (a hydraulic port to a hydraulic port, a signal output to a signal input)");
                self.err(d);
                continue;
            }
            for k in [&ka, &kb] {
                parent.entry(k.clone()).or_insert_with(|| k.clone());
                spans
                    .entry(k.clone())
                    .or_insert((*span, scope.path.clone()));
            }
            let (ra, rb) = (find(&mut parent, &ka), find(&mut parent, &kb));
            if ra != rb {
                parent.insert(ra, rb);
            }
        }
        let mut sets: BTreeMap<(String, bool), Vec<(String, bool)>> = BTreeMap::new();
        let keys: Vec<(String, bool)> = parent.keys().cloned().collect();
        for k in keys {
            let r = find(&mut parent, &k);
            sets.entry(r).or_default().push(k);
        }
        let mut inside_connected: HashSet<String> = HashSet::new();
        for (_, mut members) in sets {
            members.sort();
            for (p, outside) in &members {
                if !outside {
                    inside_connected.insert(p.clone());
                }
            }
            let (span, component) = spans[&members[0]].clone();
            let origin = Origin {
                kind: OriginKind::Connection,
                component,
                span,
            };
            let first = &self.connectors[&members[0].0];
            for (suffix, v0, flow) in first.vars.clone() {
                let var_of = |c: &ConnectorInfo| {
                    c.vars
                        .iter()
                        .find(|(n, _, _)| *n == suffix)
                        .map(|(_, v, _)| *v)
                        .unwrap_or(v0)
                };
                if flow {
                    let mut sum: Option<Expr> = None;
                    for (p, outside) in &members {
                        let v = Expr::Var(var_of(&self.connectors[p]));
                        let term = if *outside {
                            Expr::Unary(ast::UnOp::Neg, Box::new(v))
                        } else {
                            v
                        };
                        sum = Some(match sum {
                            None => term,
                            Some(s) => match term {
                                Expr::Unary(ast::UnOp::Neg, t) => Expr::bin(ast::BinOp::Sub, s, *t),
                                t => Expr::bin(ast::BinOp::Add, s, t),
                            },
                        });
                    }
                    if let Some(sum) = sum {
                        equations.push(Equation {
                            lhs: Expr::Num(0.0),
                            rhs: sum,
                            origin: origin.clone(),
                        });
                    }
                } else {
                    for (p, _) in members.iter().skip(1) {
                        equations.push(Equation {
                            lhs: Expr::Var(v0),
                            rhs: Expr::Var(var_of(&self.connectors[p])),
                            origin: origin.clone(),
                        });
                    }
                }
            }
        }
        // Flows of connectors connected nowhere from outside are zero.
        for (path, c) in &self.connectors {
            if inside_connected.contains(path) {
                continue;
            }
            for (_, v, flow) in &c.vars {
                if *flow {
                    equations.push(Equation {
                        lhs: Expr::Var(*v),
                        rhs: Expr::Num(0.0),
                        origin: Origin {
                            kind: OriginKind::Unconnected,
                            component: parent_path(path).to_string(),
                            span: c.span,
                        },
                    });
                }
            }
        }
    }

    // ------------------------------------------------------------ expressions

    fn resolve(&mut self, e: &ast::Expr, scope: &Scope) -> Option<Expr> {
        let ctx = Ctx::Instance(scope.clone());
        match self.expr(e, &ctx, 0) {
            Ok(x) => Some(x),
            Err(d) => {
                self.err(d);
                None
            }
        }
    }

    fn expr(&mut self, e: &ast::Expr, ctx: &Ctx, depth: usize) -> Result<Expr, Diagnostic> {
        use ast::ExprKind as K;
        Ok(match &e.kind {
            K::Integer(i) => Expr::Num(*i as f64),
            K::Real { value, .. } => Expr::Num(*value),
            K::Bool(b) => Expr::Bool(*b),
            K::String(s) => Expr::Str(s.unescaped()),
            K::Ref(r) => self.reference(r, ctx)?,
            K::Unary { op, operand } => Expr::Unary(*op, Box::new(self.expr(operand, ctx, depth)?)),
            K::Binary { op, lhs, rhs } => Expr::bin(
                op.scalar(),
                self.expr(lhs, ctx, depth)?,
                self.expr(rhs, ctx, depth)?,
            ),
            K::If { branches, else_ } => {
                let mut bs = Vec::new();
                for (c, v) in branches {
                    bs.push((self.expr(c, ctx, depth)?, self.expr(v, ctx, depth)?));
                }
                Expr::If(bs, Box::new(self.expr(else_, ctx, depth)?))
            }
            K::Call { func, args } => self.call(func, args, e.span, ctx, depth)?,
            K::Array(_)
            | K::Range { .. }
            | K::Matrix(_)
            | K::End
            | K::Tuple(_)
            | K::Reduce { .. }
            | K::Comprehension { .. }
            | K::PartialApplication { .. } => {
                return Err(Diagnostic::error(
                    "arrays and ranges are not supported yet",
                    e.span,
                    "here",
                ))
            }
        })
    }

    fn reference(&mut self, r: &ast::ComponentRef, ctx: &Ctx) -> Result<Expr, Diagnostic> {
        if r.parts.iter().any(|p| !p.subscripts.is_empty()) {
            return Err(Diagnostic::error(
                "subscripts are not supported yet",
                r.span,
                "here",
            ));
        }
        let dotted = r.dotted();
        let class = match ctx {
            Ctx::Instance(s) => s.class,
            Ctx::Function { class, env } => {
                if let Some(v) = env.get(&dotted) {
                    return Ok(v.clone());
                }
                *class
            }
        };
        if let Ctx::Instance(scope) = ctx {
            let full = join(&scope.path, &dotted);
            if let Some(&v) = self.index.get(&full) {
                return Ok(Expr::Var(v));
            }
            let head = join(&scope.path, &r.parts[0].name.name);
            if self.instances.contains_key(&head) || self.index.contains_key(&head) {
                return Err(Diagnostic::error(
                    format!("`{dotted}` is not a variable of `{head}`"),
                    r.span,
                    "unknown variable",
                ));
            }
        }
        if r.parts.len() == 1 {
            match dotted.as_str() {
                "time" => return Ok(Expr::Time),
                "pi" => return Ok(Expr::Num(std::f64::consts::PI)),
                _ => {}
            }
        }
        // A constant of an enclosing class or of a package: `g_n`,
        // `Hydro.Constants.g_n`.
        if let Some(v) = self.class_constant(class, r)? {
            return Ok(Expr::Var(v));
        }
        Err(self.unknown_name(r, ctx))
    }

    fn unknown_name(&self, r: &ast::ComponentRef, ctx: &Ctx) -> Diagnostic {
        let dotted = r.dotted();
        let mut d = Diagnostic::error(format!("unknown name `{dotted}`"), r.span, "not declared");
        if let Ctx::Instance(scope) = ctx {
            let prefix = if scope.path.is_empty() {
                String::new()
            } else {
                format!("{}.", scope.path)
            };
            let mut near: Vec<(usize, String)> = self
                .index
                .keys()
                .filter_map(|k| k.strip_prefix(&prefix).map(|s| s.to_string()))
                .filter(|k| !k.contains('.') || dotted.contains('.'))
                .map(|k| (edit_distance(&k, &dotted), k))
                .filter(|(dist, _)| *dist <= 2)
                .collect();
            near.sort();
            let near: Vec<String> = near.into_iter().take(3).map(|x| x.1).collect();
            if !near.is_empty() {
                d = d.with_help(format!("did you mean {}?", quote_list(&near)));
            }
        }
        d
    }

    /// Find `r` as a constant (or parameter) declared in an enclosing class or
    /// a package, instantiating it under its full name.
    fn class_constant(
        &mut self,
        scope: ClassId,
        r: &ast::ComponentRef,
    ) -> Result<Option<VarId>, Diagnostic> {
        let lib = self.lib;
        let names: Vec<&str> = r.parts.iter().map(|p| p.name.name.as_str()).collect();
        let Some((last, pkg)) = names.split_last() else {
            return Ok(None);
        };
        let owner = if pkg.is_empty() {
            // Enclosing classes, innermost first.
            let mut cur = Some(scope);
            let mut found = None;
            while let Some(c) = cur {
                if declares(lib, c, last) {
                    found = Some(c);
                    break;
                }
                cur = lib.class(c).parent;
            }
            found
        } else {
            let name = ast::Name {
                global: r.global,
                parts: r.parts[..pkg.len()]
                    .iter()
                    .map(|p| p.name.clone())
                    .collect(),
                span: r.span,
            };
            lib.lookup_class(scope, &name)
                .filter(|&c| declares(lib, c, last))
        };
        let Some(owner) = owner else {
            return Ok(None);
        };
        let info = lib.class(owner);
        let full = format!("{}.{}", info.full_name, last);
        if let Some(&v) = self.index.get(&full) {
            return Ok(Some(v));
        }
        // Instantiate the declaration alone, at the package's full name.
        for e in info.elements() {
            if let Element::Component(c) = e {
                if c.variability != Some(AV::Constant) && c.variability != Some(AV::Parameter) {
                    continue;
                }
                for d in &c.components {
                    if d.name.name != *last {
                        continue;
                    }
                    let scope = Scope {
                        class: owner,
                        path: info.full_name.clone(),
                    };
                    let single = ast::ComponentClause {
                        components: vec![d.clone()],
                        ..c.clone()
                    };
                    let mut names = HashSet::new();
                    self.component(
                        owner,
                        &single,
                        &scope,
                        &Mod::default(),
                        &Prefixes::default(),
                        &mut names,
                    );
                    return Ok(self.index.get(&full).copied());
                }
            }
        }
        Ok(None)
    }

    fn call(
        &mut self,
        func: &ast::Name,
        args: &[ast::Arg],
        span: Span,
        ctx: &Ctx,
        depth: usize,
    ) -> Result<Expr, Diagnostic> {
        let lib = self.lib;
        let class = match ctx {
            Ctx::Instance(s) => s.class,
            Ctx::Function { class, .. } => *class,
        };
        let name = func.dotted();
        // A user function of that name shadows a built-in.
        let user = lib
            .lookup_class(class, func)
            .filter(|&c| lib.class(c).kind() == ClassKind::Function);
        if user.is_none() {
            if name == "der" {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error("`der` takes one argument", span, "here"));
                };
                return match self.expr(a, ctx, depth)? {
                    Expr::Var(v) => Ok(Expr::Der(v)),
                    _ => Err(Diagnostic::error(
                        "`der` of an expression is not supported yet: write `der(x)` of a variable",
                        a.span,
                        "not a variable",
                    )),
                };
            }
            if let Some(b) = Builtin::from_name(&name) {
                let mut xs = Vec::new();
                for a in args {
                    match a {
                        ast::Arg::Positional(e) => xs.push(self.expr(e, ctx, depth)?),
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
                return Ok(Expr::Builtin(b, xs));
            }
            return Err(Diagnostic::error(
                format!("unknown function `{name}`"),
                func.span,
                "not a built-in or a function of the library",
            ));
        }
        let Some(f) = user else {
            return Err(Diagnostic::error(
                format!("unknown function `{name}`"),
                func.span,
                "",
            ));
        };
        if depth > 32 {
            return Err(Diagnostic::error(
                format!("calls of `{name}` are nested too deeply (recursion?)"),
                span,
                "here",
            ));
        }
        self.inline(f, args, span, ctx, depth + 1)
    }

    /// Inline a call: symbolic execution of the function's algorithm.
    fn inline(
        &mut self,
        f: ClassId,
        args: &[ast::Arg],
        span: Span,
        ctx: &Ctx,
        depth: usize,
    ) -> Result<Expr, Diagnostic> {
        let lib = self.lib;
        let info = lib.class(f);
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        let mut locals = Vec::new();
        for e in info.elements() {
            if let Element::Component(c) = e {
                for d in &c.components {
                    match c.causality {
                        Some(Causality::Input) => inputs.push(d.clone()),
                        Some(Causality::Output) => outputs.push(d.clone()),
                        None => locals.push(d.clone()),
                    }
                }
            }
        }
        let mut env: HashMap<String, Expr> = HashMap::new();
        let mut positional = 0;
        for a in args {
            match a {
                ast::Arg::Positional(e) => {
                    let Some(inp) = inputs.get(positional) else {
                        return Err(Diagnostic::error(
                            format!("too many arguments for `{}`", info.full_name),
                            e.span,
                            "extra argument",
                        ));
                    };
                    let v = self.expr(e, ctx, depth)?;
                    env.insert(inp.name.name.clone(), v);
                    positional += 1;
                }
                ast::Arg::Named(n, e) => {
                    if !inputs.iter().any(|i| i.name.name == n.name) {
                        return Err(Diagnostic::error(
                            format!("`{}` has no input `{}`", info.full_name, n.name),
                            n.span,
                            "unknown argument",
                        ));
                    }
                    let v = self.expr(e, ctx, depth)?;
                    env.insert(n.name.clone(), v);
                }
            }
        }
        let fctx_class = f;
        for inp in &inputs {
            if env.contains_key(&inp.name.name) {
                continue;
            }
            let default = inp.modification.as_ref().and_then(|m| m.binding.as_ref());
            match default {
                Some(d) => {
                    let fctx = Ctx::Function {
                        class: fctx_class,
                        env: env.clone(),
                    };
                    let v = self.expr(d, &fctx, depth)?;
                    env.insert(inp.name.name.clone(), v);
                }
                None => {
                    return Err(Diagnostic::error(
                        format!(
                            "the call of `{}` gives no value for the input `{}`",
                            info.full_name, inp.name.name
                        ),
                        span,
                        "in this call",
                    ))
                }
            }
        }
        let mut body = Vec::new();
        if let ClassBody::Long { sections, .. } = &info.def.body {
            for s in sections {
                if let Section::Algorithm { statements, .. } = s {
                    body.extend(statements.iter().cloned());
                }
            }
        }
        self.run(&body, fctx_class, &mut env, depth)?;
        let Some(out) = outputs.first() else {
            return Err(Diagnostic::error(
                format!("`{}` has no output", info.full_name),
                info.def.name.span,
                "function without output",
            ));
        };
        env.get(&out.name.name).cloned().ok_or_else(|| {
            Diagnostic::error(
                format!(
                    "`{}` does not assign its output `{}`",
                    info.full_name, out.name.name
                ),
                out.name.span,
                "never assigned",
            )
        })
    }

    fn run(
        &mut self,
        body: &[ast::Statement],
        class: ClassId,
        env: &mut HashMap<String, Expr>,
        depth: usize,
    ) -> Result<(), Diagnostic> {
        for st in body {
            match &st.kind {
                ast::StatementKind::Assign { target, value } => {
                    let ctx = Ctx::Function {
                        class,
                        env: env.clone(),
                    };
                    let v = self.expr(value, &ctx, depth)?;
                    env.insert(target.dotted(), v);
                }
                ast::StatementKind::If { branches, else_ } => {
                    let ctx = Ctx::Function {
                        class,
                        env: env.clone(),
                    };
                    let mut conds = Vec::new();
                    let mut envs = Vec::new();
                    for (c, b) in branches {
                        conds.push(self.expr(c, &ctx, depth)?);
                        let mut e2 = env.clone();
                        self.run(b, class, &mut e2, depth)?;
                        envs.push(e2);
                    }
                    let mut else_env = env.clone();
                    if let Some(b) = else_ {
                        self.run(b, class, &mut else_env, depth)?;
                    }
                    let mut keys: Vec<String> = envs
                        .iter()
                        .chain(std::iter::once(&else_env))
                        .flat_map(|e| e.keys().cloned())
                        .collect();
                    keys.sort();
                    keys.dedup();
                    for k in keys {
                        let values: Vec<Option<&Expr>> = envs.iter().map(|e| e.get(&k)).collect();
                        let other = else_env.get(&k);
                        if values.iter().all(|v| v.is_none()) && other.is_none() {
                            continue;
                        }
                        let missing = || {
                            Diagnostic::error(
                                format!("`{k}` is not assigned on every path of this if-statement"),
                                st.span,
                                "here",
                            )
                        };
                        let mut bs = Vec::new();
                        for (c, v) in conds.iter().zip(values) {
                            bs.push((c.clone(), v.cloned().ok_or_else(missing)?));
                        }
                        let other = other.cloned().ok_or_else(missing)?;
                        env.insert(k, Expr::If(bs, Box::new(other)));
                    }
                }
                ast::StatementKind::Call { func, .. } if func.dotted() == "assert" => {}
                ast::StatementKind::Return => return Ok(()),
                _ => {
                    return Err(Diagnostic::error(
                        "only assignments, if-statements, `assert` and `return` are supported in functions yet",
                        st.span,
                        "unsupported statement",
                    ))
                }
            }
        }
        Ok(())
    }
}

enum Ctx {
    Instance(Scope),
    Function {
        class: ClassId,
        env: HashMap<String, Expr>,
    },
}

fn is_attribute(n: &str) -> bool {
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
    )
}

fn declares(lib: &Library, class: ClassId, name: &str) -> bool {
    lib.class(class).elements().any(|e| match e {
        Element::Component(c) => c.components.iter().any(|d| d.name.name == name),
        _ => false,
    })
}

fn description(c: &ast::Comment) -> String {
    c.description
        .iter()
        .map(|s| s.unescaped())
        .collect::<Vec<_>>()
        .join("")
}

fn string_value(e: &ast::Expr) -> String {
    match &e.kind {
        ast::ExprKind::String(s) => s.unescaped(),
        ast::ExprKind::Binary {
            op: ast::BinOp::Add,
            lhs,
            rhs,
        } => format!("{}{}", string_value(lhs), string_value(rhs)),
        _ => String::new(),
    }
}

/// `annotation(experiment(…))` of class `id` (or of its bases).
fn experiment_of(lib: &Library, id: ClassId) -> Experiment {
    let mut ex = Experiment::default();
    let info = lib.class(id);
    if let ClassBody::Long { annotations, .. } = &info.def.body {
        for a in annotations {
            for arg in &a.args {
                if arg.name.dotted() != "experiment" {
                    continue;
                }
                let Some(cm) = arg.modification.as_ref().and_then(|m| m.class_mod.as_ref()) else {
                    continue;
                };
                for x in &cm.args {
                    let v = x
                        .modification
                        .as_ref()
                        .and_then(|m| m.binding.as_ref())
                        .and_then(number_value);
                    match x.name.dotted().as_str() {
                        "StartTime" => ex.start_time = v,
                        "StopTime" => ex.stop_time = v,
                        "Interval" => ex.interval = v,
                        "Tolerance" => ex.tolerance = v,
                        _ => {}
                    }
                }
            }
        }
    }
    ex
}

fn number_value(e: &ast::Expr) -> Option<f64> {
    match &e.kind {
        ast::ExprKind::Integer(i) => Some(*i as f64),
        ast::ExprKind::Real { value, .. } => Some(*value),
        ast::ExprKind::Unary {
            op: ast::UnOp::Neg,
            operand,
        } => number_value(operand).map(|v| -v),
        _ => None,
    }
}

/// The balance check: as many equations as unknowns, or a message with the
/// counts and the components whose local balance is off.
fn balance(m: &FlatModel, span: Span, open_inputs_ok: bool) -> Result<(), Vec<Diagnostic>> {
    let unknowns = m.unknowns().count();
    let equations = m.equations.len();
    if unknowns == equations {
        return Ok(());
    }
    // Local balance of each top-level component: its unknowns, less the
    // flows and inputs of its own connectors (fixed from outside), against
    // the equations written inside it.
    let mut per: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    // The model itself (key "") owns its own variables and the interface
    // variables of its components, and its equations and connections.
    for v in m.unknowns() {
        let var = &m.vars[v];
        let Some((comp, rest)) = var.name.split_once('.') else {
            per.entry(String::new()).or_default().0 += 1;
            continue;
        };
        // The flows and inputs of the component's own connectors are fixed by
        // its surroundings, not by its equations.
        let interface =
            (rest.matches('.').count() == 1 && var.flow) || (!rest.contains('.') && var.input);
        let owner = if interface {
            String::new()
        } else {
            comp.to_string()
        };
        per.entry(owner).or_default().0 += 1;
    }
    for e in &m.equations {
        let c = &e.origin.component;
        let top = e.origin.kind == OriginKind::Unconnected && !c.contains('.');
        let owner = if top {
            String::new()
        } else {
            c.split('.').next().unwrap_or("").to_string()
        };
        per.entry(owner).or_default().1 += 1;
    }
    let culprits: Vec<String> = per
        .iter()
        .filter(|(_, (u, e))| u != e)
        .map(|(c, (u, e))| {
            let who = if c.is_empty() {
                "the model itself (its own variables, connections and the interfaces of its components)".to_string()
            } else {
                format!("`{c}`")
            };
            format!("{who} has {e} equation(s) for {u} unknown(s)")
        })
        .collect();
    let (more, what) = if unknowns > equations {
        (unknowns - equations, "unknowns than equations")
    } else {
        (equations - unknowns, "equations than unknowns")
    };
    let mut d = Diagnostic::error(
        format!(
            "the model `{}` is not balanced: {unknowns} unknowns, {equations} equations ({more} more {what})",
            m.name
        ),
        span,
        "in this model",
    );
    // Inputs of the model's own components left unconnected (a component
    // simulated on its own, say) are the usual reason.
    let open_inputs: Vec<String> = m
        .unknowns()
        .filter(|&v| {
            let var = &m.vars[v];
            var.input
                && var.name.matches('.').count() <= 1
                && !m.equations.iter().any(|e| {
                    e.origin.kind == OriginKind::Connection
                        && (e.lhs == Expr::Var(v) || e.rhs == Expr::Var(v))
                })
        })
        .map(|v| format!("`{}`", m.vars[v].name))
        .collect();
    if open_inputs_ok && unknowns == equations + open_inputs.len() {
        return Ok(());
    }
    if unknowns > equations && !open_inputs.is_empty() {
        d = d.with_label(
            span,
            format!("unconnected input(s): {}", open_inputs.join(", ")),
        );
        d.help = Some(format!(
            "the input(s) {} have no value: connect them to a signal source \
             (for example Hydro.Blocks.Constant)",
            open_inputs.join(", ")
        ));
        return Err(vec![d]);
    }
    d = d.with_help(if culprits.is_empty() {
        "check the equations of the model itself and its connections".to_string()
    } else {
        format!("locally unbalanced: {}", culprits.join("; "))
    });
    Err(vec![d])
}
