//! Connections: `connect` equations become connection sets, and each set
//! equations: equal potentials, flows summing to zero (a flow counted
//! negative where its connector is an *outside* one, declared in the class
//! that writes the connect). A flow of a connector connected nowhere from
//! outside is zero. A connect naming a disabled conditional component is
//! removed with it (Modelica §4.4.5).

use std::collections::{BTreeMap, HashMap, HashSet};

use crate::ast;
use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::source::Span;

use super::array;
use super::expr::{Ctx, SubValue};
use super::instance::{ElemState, NodeKind};
use super::{Flattener, NodeId};

/// A `connect(a, b)` between two connector instances.
pub(crate) struct Connect {
    pub a: (NodeId, bool),
    pub b: (NodeId, bool),
    /// The instance that writes the connect.
    pub scope_path: String,
    pub span: Span,
}

/// A member of a connection set: the connector's path, and whether it is
/// an outside connector (the order of paths orders the equations).
type Key = (String, bool);

impl<'a> Flattener<'a> {
    pub fn connect(
        &mut self,
        a: &'a ast::ComponentRef,
        b: &'a ast::ComponentRef,
        ctx: &Ctx<'_>,
        span: Span,
    ) -> Result<(), Diagnostic> {
        let ra = self.connector_refs(a, ctx)?;
        let rb = self.connector_refs(b, ctx)?;
        // a disabled conditional component: the connect goes with it
        let (Some((da, xa, oa)), Some((db, xb, ob))) = (ra, rb) else {
            return Ok(());
        };
        if da != db || xa.len() != xb.len() {
            return Err(Diagnostic::error(
                format!(
                    "cannot connect `{}` (size {}) to `{}` (size {}): the sizes differ",
                    a.dotted(),
                    array::shape(&da),
                    b.dotted(),
                    array::shape(&db)
                ),
                span,
                "connect of arrays of connectors",
            ));
        }
        let scope_path = ctx
            .scope
            .node
            .map(|n| self.nodes[n].path.clone())
            .unwrap_or_default();
        for (x, y) in xa.into_iter().zip(xb) {
            self.connects.push(Connect {
                a: (x, oa),
                b: (y, ob),
                scope_path: scope_path.clone(),
                span,
            });
        }
        Ok(())
    }

    /// The connectors `r` names from the context's instance (one, or an
    /// array of them with its size), and whether they are outside
    /// connectors; `None` when they lie in a disabled conditional
    /// component.
    #[allow(clippy::type_complexity)]
    fn connector_refs(
        &mut self,
        r: &'a ast::ComponentRef,
        ctx: &Ctx<'_>,
    ) -> Result<Option<(Vec<usize>, Vec<NodeId>, bool)>, Diagnostic> {
        let not_connector = || {
            Diagnostic::error(
                format!("`{}` is not a connector", r.dotted()),
                r.span,
                "connect needs two connectors",
            )
        };
        let Some(start) = ctx.scope.node else {
            return Err(not_connector());
        };
        let mut frontier = vec![start];
        let mut dims = Vec::new();
        let mut outside = false;
        for (i, p) in r.parts.iter().enumerate() {
            let name = p.name.name.as_str();
            let mut next = Vec::with_capacity(frontier.len());
            for (k, &cur) in frontier.iter().enumerate() {
                let Some((state, protected)) = self.elem_state(cur, name) else {
                    return Err(not_connector());
                };
                if state == ElemState::Disabled {
                    return Ok(None);
                }
                if protected && i > 0 {
                    return Err(Diagnostic::error(
                        format!(
                            "`{}` is protected: it cannot be connected from outside its component",
                            r.dotted()
                        ),
                        p.name.span,
                        "protected element",
                    ));
                }
                let Some(n) = self.child(cur, name) else {
                    // (reported where the element failed)
                    return Ok(None);
                };
                if let NodeKind::Array { dims: ndims, elems } = &self.nodes[n].kind {
                    let (ndims, elems) = (ndims.clone(), elems.clone());
                    let subs = self.subscripts(&p.subscripts, &ndims, ctx, r, i)?;
                    let mut known = Vec::with_capacity(subs.len());
                    for s in subs {
                        match s {
                            SubValue::Known(x) => known.push(x),
                            SubValue::Dynamic(_, span) => {
                                return Err(Diagnostic::error(
                                    "the subscripts of a connect must be known when the model is translated",
                                    span,
                                    "depends on the simulation",
                                ))
                            }
                        }
                    }
                    let (sel, flats) = array::select(&ndims, &known)
                        .map_err(|m| Diagnostic::error(m, r.span, "here"))?;
                    if k == 0 {
                        dims.extend(sel);
                    }
                    next.extend(flats.into_iter().map(|f| elems[f]));
                } else if !p.subscripts.is_empty() {
                    return Err(Diagnostic::error(
                        format!("`{name}` is not an array: it cannot be subscripted"),
                        p.name.span,
                        "subscripted here",
                    ));
                } else {
                    next.push(n);
                }
            }
            if i == 0 {
                outside = next
                    .first()
                    .is_some_and(|n| self.connectors.contains_key(n));
            }
            frontier = next;
        }
        if frontier.iter().any(|n| !self.connectors.contains_key(n)) {
            return Err(not_connector());
        }
        Ok(Some((dims, frontier, outside)))
    }

    pub fn connections(&mut self) {
        let connects = std::mem::take(&mut self.connects);
        let mut node_of: HashMap<Key, NodeId> = HashMap::new();
        let mut parent: HashMap<Key, Key> = HashMap::new();
        fn find(p: &mut HashMap<Key, Key>, k: &Key) -> Key {
            // path halving keeps the chains short
            let mut cur = k.clone();
            loop {
                let Some(n) = p.get(&cur).cloned() else {
                    return cur;
                };
                if n == cur {
                    return cur;
                }
                let Some(nn) = p.get(&n).cloned() else {
                    return n;
                };
                p.insert(cur.clone(), nn.clone());
                cur = nn;
            }
        }
        let mut spans: HashMap<Key, (Span, String)> = HashMap::new();
        for c in &connects {
            let ka: Key = (self.nodes[c.a.0].path.clone(), c.a.1);
            let kb: Key = (self.nodes[c.b.0].path.clone(), c.b.1);
            let (ca, cb) = (&self.connectors[&c.a.0], &self.connectors[&c.b.0]);
            let sig = |x: &super::ConnectorInfo| {
                let mut s: Vec<(String, bool)> =
                    x.vars.iter().map(|(n, _, f)| (n.clone(), *f)).collect();
                s.sort();
                s
            };
            if sig(ca) != sig(cb) {
                let d = Diagnostic::error(
                    format!(
                        "cannot connect `{}` ({}) to `{}` ({}): their variables differ",
                        ka.0, ca.class, kb.0, cb.class
                    ),
                    c.span,
                    "incompatible connectors",
                )
                .with_help("connect connectors of the same kind (a hydraulic port to a hydraulic port, a signal output to a signal input)");
                self.err(d);
                continue;
            }
            node_of.insert(ka.clone(), c.a.0);
            node_of.insert(kb.clone(), c.b.0);
            for k in [&ka, &kb] {
                parent.entry(k.clone()).or_insert_with(|| k.clone());
                spans
                    .entry(k.clone())
                    .or_insert((c.span, c.scope_path.clone()));
            }
            let (ra, rb) = (find(&mut parent, &ka), find(&mut parent, &kb));
            if ra != rb {
                parent.insert(ra, rb);
            }
        }
        let mut sets: BTreeMap<Key, Vec<Key>> = BTreeMap::new();
        let keys: Vec<Key> = parent.keys().cloned().collect();
        for k in keys {
            let r = find(&mut parent, &k);
            sets.entry(r).or_default().push(k);
        }
        let mut inside_connected: HashSet<NodeId> = HashSet::new();
        for (_, mut members) in sets {
            members.sort();
            for k in &members {
                if !k.1 {
                    inside_connected.insert(node_of[k]);
                }
            }
            let (span, component) = spans[&members[0]].clone();
            let origin = Origin {
                kind: OriginKind::Connection,
                component,
                span,
            };
            let first = node_of[&members[0]];
            let first_vars = self.connectors[&first].vars.clone();
            for (suffix, v0, flow) in first_vars {
                let var_of = |c: &super::ConnectorInfo| {
                    c.vars
                        .iter()
                        .find(|(n, _, _)| *n == suffix)
                        .map(|(_, v, _)| *v)
                        .unwrap_or(v0)
                };
                if flow {
                    let mut sum: Option<Expr> = None;
                    for k in &members {
                        let v = Expr::Var(var_of(&self.connectors[&node_of[k]]));
                        let term = if k.1 {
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
                        self.equations.push(Equation {
                            lhs: Expr::Num(0.0),
                            rhs: sum,
                            origin: origin.clone(),
                        });
                    }
                } else {
                    for k in members.iter().skip(1) {
                        let rhs = Expr::Var(var_of(&self.connectors[&node_of[k]]));
                        self.equations.push(Equation {
                            lhs: Expr::Var(v0),
                            rhs,
                            origin: origin.clone(),
                        });
                    }
                }
            }
        }
        // Flows of connectors connected nowhere from outside are zero.
        let mut all: Vec<(String, NodeId)> = self
            .connectors
            .keys()
            .filter(|n| !self.is_package_member(**n))
            .map(|&n| (self.nodes[n].path.clone(), n))
            .collect();
        all.sort();
        for (path, n) in all {
            if inside_connected.contains(&n) {
                continue;
            }
            let c = &self.connectors[&n];
            let component = match self.nodes[n].parent {
                Some(p) => self.nodes[p].path.clone(),
                None => parent_path(&path).to_string(),
            };
            let mut eqs = Vec::new();
            for (_, v, flow) in &c.vars {
                if *flow {
                    eqs.push(Equation {
                        lhs: Expr::Var(*v),
                        rhs: Expr::Num(0.0),
                        origin: Origin {
                            kind: OriginKind::Unconnected,
                            component: component.clone(),
                            span: c.span,
                        },
                    });
                }
            }
            self.equations.extend(eqs);
        }
    }

    /// Whether node `n` lies in a package instance (connectors there are
    /// not part of the model).
    fn is_package_member(&self, mut n: NodeId) -> bool {
        loop {
            if let NodeKind::Instance(i) = &self.nodes[n].kind {
                if i.package {
                    return true;
                }
            }
            match self.nodes[n].parent {
                Some(p) => n = p,
                None => return false,
            }
        }
    }
}

fn parent_path(path: &str) -> &str {
    path.rfind('.').map_or("", |i| &path[..i])
}
