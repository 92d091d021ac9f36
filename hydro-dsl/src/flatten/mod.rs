//! Phase 3: instantiation and flattening.
//!
//! From a root class of a [`Library`] to a [`FlatModel`], one job per file:
//!
//! - [`scope`]: scopes, frames and Modelica's class lookup (redeclared
//!   classes first, then nested, inherited and imported classes, then the
//!   enclosing classes);
//! - [`modifier`]: modifications, merged outer over inner with `final`
//!   respected, projected into record fields;
//! - [`instance`]: the instance tree: components, `extends` (cycles are a
//!   diagnostic), short classes, redeclarations, conditional components,
//!   enumerations, records, `protected`;
//! - [`expr`]: expressions to values (scalars with their type, records,
//!   strings, arrays), name lookup, subscripts;
//! - [`array`]: array values: shapes, constructors, subscripts, element-wise
//!   and matrix arithmetic;
//! - [`builtin`]: the built-in functions (scalar ones applied element-wise,
//!   the array functions, reductions);
//! - [`eval`]: values known while flattening (structural parameters);
//! - [`function`]: calls of user functions, inlined by symbolic execution of
//!   their algorithm;
//! - [`equation`]: equations, assertions, the binding equations of
//!   variables;
//! - [`connect`]: connection sets to equations;
//! - [`balance`]: the balance check, naming what the matching leaves over;
//! - [`annotation`]: the `experiment` annotation.
//!
//! The result is checked for balance (as many equations as unknowns) before
//! anything else.

mod algorithm;
mod annotation;
mod array;
mod balance;
mod builtin;
mod connect;
mod equation;
mod eval;
mod expr;
mod function;
mod instance;
mod modifier;
mod scope;
mod value;
mod when;

use std::collections::{BTreeSet, HashMap};

use crate::ast::ClassKind;
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::library::{ClassId, Library};
use crate::source::Span;

pub use value::Ty;

use instance::Node;
use scope::{Frame, FrameId, Scope};

pub(crate) type NodeId = usize;

/// How to flatten.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Parameter values fixed from outside (the command line's `--set` of a
    /// structural parameter): full name and value. They replace the
    /// parameters' bindings.
    pub overrides: Vec<(String, f64)>,
    /// Check a class as a component: its inputs may stay open (they are
    /// connected where it is used), and its own parameters may lack a
    /// value (they get one where it is instantiated).
    pub as_component: bool,
}

/// Flatten class `root` (a full name such as `Fig16`) of `lib`.
pub fn flatten(lib: &Library, root: &str) -> Result<FlatModel, Vec<Diagnostic>> {
    flatten_with(lib, root, &Options::default())
}

/// Check a class as a component: flatten it, accepting inputs left open
/// and parameters without a value. Returns every problem.
pub fn check_component(lib: &Library, root: &str) -> Vec<Diagnostic> {
    let opts = Options {
        as_component: true,
        ..Options::default()
    };
    match flatten_with(lib, root, &opts) {
        Ok(m) => m.warnings,
        Err(d) => d,
    }
}

/// [`flatten`] with options.
pub fn flatten_with(
    lib: &Library,
    root: &str,
    opts: &Options,
) -> Result<FlatModel, Vec<Diagnostic>> {
    let Some(id) = lib.by_full_name(root) else {
        let near = lib.similar_names(root);
        let mut d = Diagnostic::error(format!("no model named `{root}`"), Span::default(), "");
        if !near.is_empty() {
            d = d.with_help(format!("did you mean {}?", quote_list(&near)));
        }
        return Err(vec![d]);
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
    let mut f = Flattener::new(lib, opts);
    let mut model = f.run(id, root);
    let mut diags = std::mem::take(&mut f.diags);
    dedupe(&mut diags);
    if diags.iter().any(|d| d.is_error()) {
        return Err(diags);
    }
    balance::check(&model, class.def.name.span, opts.as_component)?;
    model.warnings = diags;
    Ok(model)
}

/// Each problem once: a class reached through several `extends` or a
/// function called from several places report the same error at the same
/// place.
fn dedupe(diags: &mut Vec<Diagnostic>) {
    let mut seen: std::collections::HashSet<(String, Span)> = std::collections::HashSet::new();
    diags.retain(|d| seen.insert((d.message.clone(), d.primary.span)));
}

pub(crate) fn quote_list(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// A connector instance and its scalar variables.
pub(crate) struct ConnectorInfo {
    /// (path below the connector, variable, is flow)
    pub vars: Vec<(String, VarId, bool)>,
    pub class: String,
    pub span: Span,
}

/// An equation waiting for the whole instance tree.
pub(crate) struct PendingEq<'a> {
    pub eq: &'a crate::ast::Equation,
    pub scope: Scope,
    pub initial: bool,
}

/// What is known about a variable while flattening.
pub(crate) struct VarInfo<'a> {
    /// Its node in the instance tree.
    pub node: NodeId,
    /// Its merged modification: attributes and binding, resolved late.
    pub modification: modifier::Mod<'a>,
    /// The value type (enumerations by their index).
    pub ty: Ty,
    /// The binding, once resolved (`Some(None)`: it has none).
    pub binding: Option<Option<Expr>>,
    /// Its binding is being resolved (a cycle otherwise).
    pub resolving: bool,
    /// Its value, once evaluated while flattening.
    pub value: Option<f64>,
    /// Declared directly by the root class (or its bases).
    pub root_owned: bool,
}

pub(crate) struct Flattener<'a> {
    pub lib: &'a Library,
    pub opts: &'a Options,
    pub nodes: Vec<Node<'a>>,
    pub frames: Vec<Frame>,
    frame_cache: HashMap<(ClassId, Option<NodeId>, Option<FrameId>), FrameId>,
    pub package_nodes: HashMap<ClassId, NodeId>,
    pub vars: Vec<Var>,
    pub info: Vec<VarInfo<'a>>,
    pub connectors: HashMap<NodeId, ConnectorInfo>,
    pub pending: Vec<PendingEq<'a>>,
    pub pending_algorithms: Vec<algorithm::PendingAlgorithm<'a>>,
    pub connects: Vec<connect::Connect>,
    pub equations: Vec<Equation>,
    pub initial_equations: Vec<Equation>,
    pub asserts: Vec<Assert>,
    pub diags: Vec<Diagnostic>,
    /// Nesting of instantiation (a recursive class otherwise).
    pub depth: usize,
    pub lookup_depth: usize,
    /// The classes being extended, innermost last (a cycle otherwise).
    pub extends_stack: Vec<ClassId>,
    pub enums: Vec<EnumType>,
    pub enum_of: HashMap<ClassId, usize>,
    /// Parameters evaluated while flattening.
    pub structural: BTreeSet<VarId>,
    /// The root instance.
    pub root: NodeId,
    /// The variables put under `der` by the chain rule, and where.
    pub chain_rule: Vec<(VarId, Span)>,
    /// The values of bindings shared by the elements of arrays, by
    /// expression and scope.
    pub binding_cache: HashMap<(usize, Option<NodeId>, FrameId), value::Value>,
    /// The conditions under which the expression being evaluated is
    /// reached (branches of if-expressions, guards of statements in
    /// functions): a run-time check made there holds only where it is.
    pub reach: Vec<crate::flat::Expr>,
    /// What the when-equations reinitialise and terminate with.
    pub reinits: Vec<crate::flat::Reinit>,
    pub terminates: Vec<crate::flat::Terminate>,
    /// The number of when-condition variables made (`$when1`, …).
    pub whens: usize,
}

impl<'a> Flattener<'a> {
    fn new(lib: &'a Library, opts: &'a Options) -> Flattener<'a> {
        Flattener {
            lib,
            opts,
            nodes: Vec::new(),
            frames: Vec::new(),
            frame_cache: HashMap::new(),
            package_nodes: HashMap::new(),
            vars: Vec::new(),
            info: Vec::new(),
            connectors: HashMap::new(),
            pending: Vec::new(),
            pending_algorithms: Vec::new(),
            connects: Vec::new(),
            equations: Vec::new(),
            initial_equations: Vec::new(),
            asserts: Vec::new(),
            diags: Vec::new(),
            depth: 0,
            lookup_depth: 0,
            extends_stack: Vec::new(),
            enums: Vec::new(),
            enum_of: HashMap::new(),
            structural: BTreeSet::new(),
            root: 0,
            chain_rule: Vec::new(),
            binding_cache: HashMap::new(),
            reach: Vec::new(),
            reinits: Vec::new(),
            terminates: Vec::new(),
            whens: 0,
        }
    }

    pub fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn run(&mut self, id: ClassId, root: &str) -> FlatModel {
        self.root = self.instantiate_root(id);
        self.finish();
        let vars = std::mem::take(&mut self.vars);
        FlatModel {
            name: root.to_string(),
            vars,
            equations: std::mem::take(&mut self.equations),
            initial_equations: std::mem::take(&mut self.initial_equations),
            asserts: std::mem::take(&mut self.asserts),
            enums: std::mem::take(&mut self.enums),
            chain_rule: std::mem::take(&mut self.chain_rule),
            experiment: annotation::experiment_of(self.lib, id),
            warnings: Vec::new(),
            reinits: std::mem::take(&mut self.reinits),
            terminates: std::mem::take(&mut self.terminates),
            index_reduction: None,
        }
    }

    /// Everything after the instance tree: equations, bindings and
    /// attributes, connections, checks.
    fn finish(&mut self) {
        // Equations, in the order their classes were instantiated. Resolving
        // them may instantiate package constants (which add no equations).
        let pending = std::mem::take(&mut self.pending);
        for p in &pending {
            if p.initial && matches!(p.eq.kind, crate::ast::EquationKind::When { .. }) {
                self.err(
                    Diagnostic::error(
                        "a when-equation cannot be an initial equation",
                        p.eq.span,
                        "in an initial equation section",
                    )
                    .with_help(
                        "write it in an equation section: `when initial() then` acts at the start",
                    ),
                );
                continue;
            }
            let mut out = Vec::new();
            self.equation(p.eq, &expr::Ctx::instance(p.scope), &mut out);
            if p.initial {
                self.initial_equations.extend(out);
            } else {
                self.equations.extend(out);
            }
        }
        // Bindings and attributes of every variable; this may instantiate
        // package constants, which add to the list: hence the index loop.
        let mut binding_eqs = Vec::new();
        let mut v = 0;
        while v < self.vars.len() {
            self.attributes(v, &mut binding_eqs);
            v += 1;
        }
        // binding equations come first, as the variables are declared
        binding_eqs.append(&mut self.equations);
        self.equations = binding_eqs;
        // algorithm sections, with the start values known
        let algorithms = std::mem::take(&mut self.pending_algorithms);
        for a in &algorithms {
            if let Err(d) = self.model_algorithm(a) {
                self.err(d);
            }
        }
        self.missing_values();
        self.connections();
        self.bound_checks();
        self.fixed_false_parameters();
        for &v in &self.structural {
            self.vars[v].structural = true;
        }
    }
}
