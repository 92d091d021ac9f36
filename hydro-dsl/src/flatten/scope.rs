//! Where names are looked up: scopes, frames, and Modelica's class lookup.
//!
//! A [`Scope`] is where an expression or a modification is written: the
//! instance whose components its names reach (none in a package or a
//! function) and the [`Frame`] of the class it is written in. A frame is a
//! class in the context of one instance: lookup of a class name from it
//! sees first the classes that instance redeclares (`redeclare model Valve
//! = …` in a modification, an extends clause or a class body), then the
//! class's nested classes (its own and inherited), its imports, and the
//! enclosing classes outwards, then the top level.

use crate::ast::{self, ClassBody, ClassKind, Element, ImportKind};
use crate::library::ClassId;

use super::{Flattener, NodeId};

pub type FrameId = usize;

/// Where an expression or a modification is written.
#[derive(Debug, Clone, Copy)]
pub struct Scope {
    /// The instance whose components names reach, if any.
    pub node: Option<NodeId>,
    pub frame: FrameId,
}

/// A class in the context of one instance (or used statically).
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub class: ClassId,
    /// The instance whose redeclared classes apply.
    pub node: Option<NodeId>,
    /// The frame of the enclosing class, if not the class's static parent.
    pub parent: Option<FrameId>,
}

/// A class found by lookup.
#[derive(Debug, Clone, Copy)]
pub enum Found<'a> {
    /// A class of the library; its body is looked up from `parent` outwards.
    Class {
        id: ClassId,
        parent: Option<FrameId>,
    },
    /// The short class definition of a redeclaration in a modification
    /// (`redeclare model Valve = VariableOrifice(A = 1)`), resolved in the
    /// scope of the modifier.
    Alias {
        def: &'a ast::ClassDef,
        scope: Scope,
    },
}

/// Most nested lookups before giving up (a class extending itself through
/// its own nested classes).
const MAX_LOOKUP_DEPTH: usize = 48;

impl<'a> Flattener<'a> {
    /// The frame of class `class` seen from instance `node`, its body's
    /// enclosing scope being `parent` (the class's static parent when
    /// `None`).
    pub fn frame(
        &mut self,
        class: ClassId,
        node: Option<NodeId>,
        parent: Option<FrameId>,
    ) -> FrameId {
        let key = (class, node, parent);
        if let Some(&f) = self.frame_cache.get(&key) {
            return f;
        }
        let id = self.frames.len();
        self.frames.push(Frame {
            class,
            node,
            parent,
        });
        self.frame_cache.insert(key, id);
        id
    }

    /// The frame of a class used statically (a package, a function).
    pub fn static_frame(&mut self, class: ClassId) -> FrameId {
        self.frame(class, None, None)
    }

    /// The frame that encloses frame `f`.
    pub fn enclosing(&mut self, f: FrameId) -> Option<FrameId> {
        let fr = self.frames[f];
        if let Some(p) = fr.parent {
            return Some(p);
        }
        let parent = self.lib.class(fr.class).parent?;
        Some(self.static_frame(parent))
    }

    /// Look up a (dotted) class name from frame `frame`.
    pub fn lookup_class(&mut self, frame: FrameId, name: &ast::Name) -> Option<Found<'a>> {
        self.lookup_depth += 1;
        let r = if self.lookup_depth > MAX_LOOKUP_DEPTH {
            None
        } else {
            self.lookup_class_inner(frame, name)
        };
        self.lookup_depth -= 1;
        r
    }

    fn lookup_class_inner(&mut self, frame: FrameId, name: &ast::Name) -> Option<Found<'a>> {
        let mut parts = name.parts.iter();
        let head = parts.next()?;
        let mut found = if name.global {
            let id = self.lib.by_full_name(&head.name)?;
            Found::Class { id, parent: None }
        } else {
            self.lookup_head(frame, &head.name)?
        };
        for p in parts {
            found = self.member_class(found, &p.name)?;
        }
        Some(found)
    }

    /// The first part of a class name, from frame `frame` outwards.
    pub fn lookup_head(&mut self, frame: FrameId, head: &str) -> Option<Found<'a>> {
        self.lookup_head_from(frame, head, true)
    }

    /// The name of a base class of the class of `frame`: looked up as any
    /// class name, except that the classes the class inherits are not yet
    /// there to be found.
    pub fn lookup_base(&mut self, frame: FrameId, name: &ast::Name) -> Option<Found<'a>> {
        if name.global || name.parts.len() > 1 {
            let head = name.parts.first()?;
            let mut found = if name.global {
                let id = self.lib.by_full_name(&head.name)?;
                Found::Class { id, parent: None }
            } else {
                self.lookup_head_from(frame, &head.name, false)?
            };
            for p in &name.parts[1..] {
                found = self.member_class(found, &p.name)?;
            }
            return Some(found);
        }
        let head = name.parts.first()?;
        self.lookup_head_from(frame, &head.name, false)
    }

    fn lookup_head_from(
        &mut self,
        frame: FrameId,
        head: &str,
        inherited_here: bool,
    ) -> Option<Found<'a>> {
        self.lookup_depth += 1;
        if self.lookup_depth > MAX_LOOKUP_DEPTH {
            self.lookup_depth -= 1;
            return None;
        }
        let r = self.lookup_head_walk(frame, head, inherited_here);
        self.lookup_depth -= 1;
        r
    }

    fn lookup_head_walk(
        &mut self,
        frame: FrameId,
        head: &str,
        inherited_here: bool,
    ) -> Option<Found<'a>> {
        let mut f = Some(frame);
        let mut first = true;
        while let Some(fid) = f {
            let fr = self.frames[fid];
            if let Some(node) = fr.node {
                if let Some(found) = self.redeclared_class(node, head) {
                    return Some(found);
                }
            }
            let lib = self.lib;
            let info = lib.class(fr.class);
            if info.parent.is_none() && info.name == head {
                return Some(Found::Class {
                    id: fr.class,
                    parent: None,
                });
            }
            if let Some(&id) = info.children.get(head) {
                return Some(Found::Class {
                    id,
                    parent: Some(fid),
                });
            }
            if inherited_here || !first {
                if let Some(found) = self.inherited_class(fid, head) {
                    return Some(found);
                }
            }
            if let Some(found) = self.imported_class(fr.class, head) {
                return Some(found);
            }
            first = false;
            f = self.enclosing(fid);
        }
        let id = self.lib.by_full_name(head)?;
        Some(Found::Class { id, parent: None })
    }

    /// A class named by an import of `class`.
    fn imported_class(&mut self, class: ClassId, head: &str) -> Option<Found<'a>> {
        let lib = self.lib;
        for e in lib.class(class).elements() {
            let Element::Import(i) = e else { continue };
            let target = match &i.kind {
                ImportKind::Renamed(alias, target) if alias.name == head => target.dotted(),
                ImportKind::Qualified(target)
                    if target.parts.last().is_some_and(|p| p.name == head) =>
                {
                    target.dotted()
                }
                ImportKind::Unqualified(pkg) => {
                    let Some(p) = lib.by_full_name(&pkg.dotted()) else {
                        continue;
                    };
                    match self.member_class(
                        Found::Class {
                            id: p,
                            parent: None,
                        },
                        head,
                    ) {
                        Some(found) => return Some(found),
                        None => continue,
                    }
                }
                ImportKind::Multiple(pkg, names) if names.iter().any(|n| n.name == head) => {
                    format!("{}.{head}", pkg.dotted())
                }
                _ => continue,
            };
            if let Some(id) = lib.by_full_name(&target) {
                return Some(Found::Class { id, parent: None });
            }
        }
        None
    }

    /// A nested class `head` inherited by the class of frame `fid` from its
    /// bases.
    fn inherited_class(&mut self, fid: FrameId, head: &str) -> Option<Found<'a>> {
        let fr = self.frames[fid];
        let lib = self.lib;
        let bases: Vec<&'a ast::Name> = lib
            .class(fr.class)
            .elements()
            .filter_map(|e| match e {
                Element::Extends(x) => Some(&x.base),
                _ => None,
            })
            .collect();
        for b in bases {
            let Some(base) = self.lookup_base(fid, b) else {
                continue;
            };
            if let Some(found) = self.member_class(base, head) {
                return Some(found);
            }
        }
        None
    }

    /// Class `name` inside the class `found` (its own nested classes or an
    /// inherited one).
    pub fn member_class(&mut self, found: Found<'a>, name: &str) -> Option<Found<'a>> {
        let (id, parent) = self.long_class_of(found)?;
        let frame = self.frame(id, None, parent);
        let lib = self.lib;
        if let Some(&c) = lib.class(id).children.get(name) {
            return Some(Found::Class {
                id: c,
                parent: Some(frame),
            });
        }
        self.inherited_class(frame, name)
    }

    /// The long class a found class stands for, following short class
    /// definitions (`package SI = Hydro.Units`), with the frame enclosing it.
    pub fn long_class_of(&mut self, found: Found<'a>) -> Option<(ClassId, Option<FrameId>)> {
        let mut cur = found;
        for _ in 0..MAX_LOOKUP_DEPTH {
            match cur {
                Found::Class { id, parent } => {
                    let lib = self.lib;
                    match &lib.class(id).def.body {
                        ClassBody::Short { base, .. } => {
                            let frame = match parent {
                                Some(p) => p,
                                None => {
                                    let p = lib.class(id).parent.unwrap_or(id);
                                    self.static_frame(p)
                                }
                            };
                            cur = self.lookup_class(frame, base)?;
                        }
                        _ => return Some((id, parent)),
                    }
                }
                Found::Alias { def, scope } => {
                    let ClassBody::Short { base, .. } = &def.body else {
                        return None;
                    };
                    cur = self.lookup_class(scope.frame, base)?;
                }
            }
        }
        None
    }

    /// The kind of a found class.
    pub fn kind_of(&self, found: &Found<'a>) -> ClassKind {
        match found {
            Found::Class { id, .. } => self.lib.class(*id).kind(),
            Found::Alias { def, .. } => def.kind,
        }
    }

    /// The full name of a found class, for messages.
    pub fn name_of(&self, found: &Found<'a>) -> String {
        match found {
            Found::Class { id, .. } => self.lib.class(*id).full_name.clone(),
            Found::Alias { def, .. } => def.name.name.clone(),
        }
    }
}
