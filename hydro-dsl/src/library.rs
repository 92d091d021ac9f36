//! Phase 2: the class tree of a library path, and Modelica's name lookup.
//!
//! A [`Library`] holds every class of the files it was given: the built-in
//! library (`models/` of this repository), user directories (like
//! `MODELICAPATH`) and single files. Classes are addressed by [`ClassId`] and
//! by their full name (`Hydro.Valves.Orifice`). Directories follow Modelica's
//! convention: a directory is a package when it holds `package.hyd`, and each
//! other `X.hyd` in it holds class `X` (with `within Package;`). A file
//! outside such a structure contributes its classes under its `within`
//! clause, or at the top level.

use std::collections::HashMap;

use crate::scan;
use std::path::{Path, PathBuf};

use crate::ast::{ClassBody, ClassDef, ClassKind, Element, ImportKind, Name, Section};
use crate::diagnostic::Diagnostic;
use crate::source::{SourceMap, Span};
use crate::syntax;

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, PartialOrd, Ord)]
pub struct ClassId(pub u32);

#[derive(Debug, Clone)]
pub struct ClassInfo {
    /// The short name (`Orifice`).
    pub name: String,
    /// The full name (`Hydro.Valves.Orifice`).
    pub full_name: String,
    pub def: ClassDef,
    pub parent: Option<ClassId>,
    pub children: HashMap<String, ClassId>,
}

impl ClassInfo {
    pub fn kind(&self) -> ClassKind {
        self.def.kind
    }

    /// The elements of a long class, in order, with their visibility.
    pub fn elements(&self) -> impl Iterator<Item = &Element> {
        let sections: &[Section] = match &self.def.body {
            ClassBody::Long { sections, .. } => sections,
            _ => &[],
        };
        sections.iter().flat_map(|s| match s {
            Section::Elements { elements, .. } => elements.as_slice(),
            _ => &[],
        })
    }
}

/// All classes of a compilation, with their sources.
#[derive(Debug, Default)]
pub struct Library {
    pub sources: SourceMap,
    classes: Vec<ClassInfo>,
    top: HashMap<String, ClassId>,
    /// Problems found while loading (syntax errors, duplicate classes).
    pub diagnostics: Vec<Diagnostic>,
}

impl Library {
    pub fn new() -> Library {
        Library::default()
    }

    /// Where the built-in library's sources were when this crate was built
    /// (`models/` of the repository). The library itself is embedded
    /// ([`Library::load_builtin`]); the directory serves to recognise a
    /// model file of it, and the tests.
    pub fn builtin_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .map(|p| p.join("models"))
            .unwrap_or_else(|| PathBuf::from("models"))
    }

    /// The built-in library plus the user's `file` (named `name` in
    /// messages), unless the file is part of the built-in library already:
    /// [`Library::for_file_on`] without user library directories.
    pub fn for_file(file: &Path, name: &str) -> Library {
        Library::for_file_on(file, name, &[])
    }

    /// The built-in library, then the user's library directories `dirs` in
    /// order (see [`Library::path_from_env`]), plus the user's `file` (named
    /// `name` in messages) unless it lies in one of them. A directory that
    /// does not exist is a diagnostic of the library, not silence. What the
    /// command line and `hydro_model!` load for one model file.
    pub fn for_file_on(file: &Path, name: &str, dirs: &[PathBuf]) -> Library {
        let mut lib = Library::with_user_dirs(dirs);
        if !lies_in_a_library(file, dirs) {
            lib.load_file_named(file, name);
        }
        lib
    }

    /// The built-in library, then the user's library directories `dirs` in
    /// order (a missing one is reported): the library path without a model
    /// file, as for the inline form of `hydro_model!`. A directory of `dirs`
    /// with a package `Hydro` of its own replaces the built-in one.
    pub fn with_user_dirs(dirs: &[PathBuf]) -> Library {
        let mut lib = Library::new();
        if !has_own_hydro(dirs) {
            lib.load_builtin();
        }
        for d in dirs {
            lib.load_library_dir(d);
        }
        lib
    }

    /// The name of the environment variable that lists the user's library
    /// directories, as `MODELICAPATH` does for Modelica tools.
    pub const PATH_VAR: &'static str = "HYDRO_PATH";

    /// The user's library directories from `HYDRO_PATH` (separated as in
    /// `PATH`: `:` on Unix, `;` on Windows; empty entries skipped), in order.
    pub fn path_from_env() -> Vec<PathBuf> {
        std::env::var_os(Library::PATH_VAR)
            .map(|v| {
                std::env::split_paths(&v)
                    .filter(|p| !p.as_os_str().is_empty())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Load a user library directory: each package in it becomes a
    /// top-level class, its files named relative to the directory's parent
    /// in messages. A missing directory is reported.
    pub fn load_library_dir(&mut self, dir: &Path) {
        if !dir.exists() {
            let name = dir.display().to_string();
            let id = self.sources.add(name.clone(), String::new());
            self.diagnostics.push(
                Diagnostic::error(
                    format!("the library directory `{name}` does not exist"),
                    Span::new(id, 0, 0),
                    "",
                )
                .with_help(format!(
                    "library directories come from `--library` and from `{}`",
                    Library::PATH_VAR
                )),
            );
            return;
        }
        self.load(dir);
    }

    /// A library holding, in order, the given directories and files (later
    /// entries may not redefine earlier classes); not the built-in library
    /// unless it is one of them.
    pub fn with_path(entries: &[PathBuf]) -> Library {
        let mut lib = Library::new();
        for e in entries {
            lib.load(e);
        }
        lib
    }

    pub fn class(&self, id: ClassId) -> &ClassInfo {
        &self.classes[id.0 as usize]
    }

    pub fn classes(&self) -> impl Iterator<Item = (ClassId, &ClassInfo)> {
        self.classes
            .iter()
            .enumerate()
            .map(|(i, c)| (ClassId(i as u32), c))
    }

    /// Look a class up by its full dotted name.
    pub fn by_full_name(&self, name: &str) -> Option<ClassId> {
        let mut parts = name.split('.');
        let mut id = *self.top.get(parts.next()?)?;
        for p in parts {
            id = *self.class(id).children.get(p)?;
        }
        Some(id)
    }

    /// Load a directory tree or a single `.hyd` file. Files are named (in
    /// diagnostics) relative to the parent of `path` for a directory, so that
    /// the built-in library's files read `models/Hydro/…`.
    pub fn load(&mut self, path: &Path) {
        let base = path.parent().map(Path::to_path_buf);
        self.load_relative(path, base.as_deref());
    }

    fn load_relative(&mut self, path: &Path, base: Option<&Path>) {
        if path.is_dir() {
            let mut files = Vec::new();
            collect_hyd(path, &mut files);
            // Packages first, so that classes find their `within` package.
            files.sort_by_key(|p| {
                let is_pkg = p.file_name().is_some_and(|n| n == "package.hyd");
                (p.components().count(), !is_pkg, p.clone())
            });
            for f in files {
                let name = base
                    .and_then(|b| f.strip_prefix(b).ok())
                    .map(|r| r.display().to_string())
                    .unwrap_or_else(|| f.display().to_string());
                self.load_file_named(&f, &name);
            }
        } else {
            self.load_file(path);
        }
    }

    /// [`Library::for_file_on`] with only the files of the built-in library
    /// that the model file and the user's libraries can reach: start-up then
    /// grows with the model, not with the library. A name is looked up
    /// segment by segment, each segment a class's simple name, so a file is
    /// loaded when a class it defines has a simple name that occurs as a word
    /// in a loaded text (the closure over the files so loaded), with the
    /// packages that hold it. That is a superset of what the lookup can
    /// reach: a model that compiles on this library compiles the same on the
    /// whole one. Where it does not compile, load the whole library for the
    /// diagnostics ([`Library::for_file_on`]), whose suggestions ("did you
    /// mean") draw on every class.
    pub fn for_file_on_reachable(file: &Path, name: &str, dirs: &[PathBuf]) -> Library {
        if has_own_hydro(dirs) || lies_in_a_library(file, dirs) {
            // a library of its own, or a file of a library: all of it
            return Library::for_file_on(file, name, dirs);
        }
        // the user's texts: the model file and every file of the user's
        // library directories (read once more by the loading below: cheap
        // beside parsing)
        let mut texts: Vec<String> = std::fs::read_to_string(file).into_iter().collect();
        for d in dirs {
            let mut files = Vec::new();
            if d.is_dir() {
                collect_hyd(d, &mut files);
            } else {
                // (an entry of the library path may be a file)
                files.push(d.clone());
            }
            texts.extend(files.iter().filter_map(|f| std::fs::read_to_string(f).ok()));
        }
        let mut lib = Library::new();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        lib.load_builtin_reachable(&refs);
        for d in dirs {
            lib.load_library_dir(d);
        }
        lib.load_file_named(file, name);
        // an import whose target is not loaded would be skipped by the
        // lookup, which could then find another class of the same name: the
        // whole library then, where the import may resolve
        if lib.has_unresolved_import() {
            return Library::for_file_on(file, name, dirs);
        }
        lib
    }

    /// Whether `parts` names a loaded class, or a component (a constant) of
    /// a loaded class.
    fn member_loaded(&self, parts: &[&str]) -> bool {
        if self.by_full_name(&parts.join(".")).is_some() {
            return true;
        }
        let Some((last, parent)) = parts.split_last() else {
            return false;
        };
        self.by_full_name(&parent.join(".")).is_some_and(|p| {
            self.class(p).elements().any(|e| match e {
                Element::Component(c) => c.components.iter().any(|d| d.name.name == *last),
                _ => false,
            })
        })
    }

    /// Whether some import of a loaded class names a class or package that
    /// is not loaded (or a component of one).
    pub fn has_unresolved_import(&self) -> bool {
        self.classes.iter().any(|c| {
            c.elements().any(|e| {
                let Element::Import(i) = e else {
                    return false;
                };
                match &i.kind {
                    ImportKind::Qualified(t) | ImportKind::Renamed(_, t) => {
                        let parts: Vec<&str> = t.parts.iter().map(|p| p.name.as_str()).collect();
                        !self.member_loaded(&parts)
                    }
                    ImportKind::Unqualified(t) => self.by_full_name(&t.dotted()).is_none(),
                    ImportKind::Multiple(pkg, names) => names.iter().any(|n| {
                        let mut parts: Vec<&str> =
                            pkg.parts.iter().map(|p| p.name.as_str()).collect();
                        parts.push(n.name.as_str());
                        !self.member_loaded(&parts)
                    }),
                }
            })
        })
    }

    /// Load the files of the built-in library that `texts` can reach (see
    /// [`Library::for_file_on_reachable`]), in the library's order.
    pub fn load_builtin_reachable(&mut self, texts: &[&str]) {
        let files = builtin::BUILTIN;
        // the classes each file defines (a keyword and a name: a scan, not a
        // parse, which may find a few too many) and the words of its code,
        // both found by the build script
        let mut by_name: HashMap<&str, Vec<usize>> = HashMap::new();
        for (k, names) in builtin::BUILTIN_DEFINES.iter().enumerate() {
            for &n in *names {
                by_name.entry(n).or_default().push(k);
            }
        }
        let package_of = |k: usize| -> Vec<usize> {
            let path = Path::new(files[k].0);
            path.ancestors()
                .skip(1)
                .filter_map(|dir| {
                    let pkg = dir.join("package.hyd");
                    files.iter().position(|(n, _)| Path::new(n) == pkg)
                })
                .filter(|&p| p != k)
                .collect()
        };
        let mut wanted = vec![false; files.len()];
        let mut work: Vec<usize> = Vec::new();
        let visit = |words: &mut dyn Iterator<Item = &str>,
                     wanted: &mut Vec<bool>,
                     work: &mut Vec<usize>| {
            for w in words {
                for &k in by_name.get(w).into_iter().flatten() {
                    if !wanted[k] {
                        wanted[k] = true;
                        work.push(k);
                    }
                }
            }
        };
        for t in texts {
            let code = scan::code_only(t);
            visit(&mut scan::words(&code), &mut wanted, &mut work);
        }
        while let Some(k) = work.pop() {
            for p in package_of(k) {
                if !wanted[p] {
                    wanted[p] = true;
                    work.push(p);
                }
            }
            visit(
                &mut builtin::BUILTIN_WORDS[k].iter().copied(),
                &mut wanted,
                &mut work,
            );
        }
        for (k, (name, text)) in files.iter().enumerate() {
            if wanted[k] {
                self.load_text(name, text);
            }
        }
    }

    /// Load the built-in library, the package `Hydro`, as embedded in this
    /// crate when it was built (the files of `models/Hydro/`, named
    /// `models/Hydro/…` in messages): it needs no source tree at run time.
    pub fn load_builtin(&mut self) {
        for (name, text) in builtin::BUILTIN {
            self.load_text(name, text);
        }
    }

    /// Load one `.hyd` file; its classes go under its `within` package.
    pub fn load_file(&mut self, path: &Path) {
        self.load_file_named(path, &path.display().to_string());
    }

    fn load_file_named(&mut self, path: &Path, name: &str) {
        let name = name.to_string();
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => {
                let id = self.sources.add(name.clone(), String::new());
                self.diagnostics.push(Diagnostic::error(
                    format!("cannot read `{name}`: {e}"),
                    Span::new(id, 0, 0),
                    "",
                ));
                return;
            }
        };
        self.load_text(&name, &text);
    }

    /// Add the classes of a source text (a file, or the inline text of the
    /// proc-macro). Returns the full names of its top-level classes.
    pub fn load_text(&mut self, name: &str, text: &str) -> Vec<String> {
        let file = self.sources.add(name, text);
        let def = match syntax::parse(&self.sources, file) {
            Ok(d) => d,
            Err(mut d) => {
                self.diagnostics.append(&mut d);
                return Vec::new();
            }
        };
        let parent = match &def.within {
            Some(w) => match &w.name {
                Some(n) => match self.by_full_name(&n.dotted()) {
                    Some(p) => Some(p),
                    None => {
                        self.diagnostics.push(
                            Diagnostic::error(
                                format!(
                                    "the package `{}` of this `within` is not known",
                                    n.dotted()
                                ),
                                n.span,
                                "unknown package",
                            )
                            .with_help(
                                "load the directory of the package (with its package.hyd) \
                                 before this file",
                            ),
                        );
                        return Vec::new();
                    }
                },
                None => None,
            },
            None => None,
        };
        let mut names = Vec::new();
        for c in def.classes {
            if let Some(id) = self.insert(c, parent) {
                names.push(self.class(id).full_name.clone());
            }
        }
        names
    }

    fn insert(&mut self, def: ClassDef, parent: Option<ClassId>) -> Option<ClassId> {
        let name = def.name.name.clone();
        let full_name = match parent {
            Some(p) => format!("{}.{}", self.class(p).full_name, name),
            None => name.clone(),
        };
        let existing = match parent {
            Some(p) => self.class(p).children.get(&name).copied(),
            None => self.top.get(&name).copied(),
        };
        if let Some(old) = existing {
            // A package declared in package.hyd and reopened by a nested
            // definition is an error, as in Modelica.
            let first = self.class(old).def.name.span;
            self.diagnostics.push(
                Diagnostic::error(
                    format!("the class `{full_name}` is defined twice"),
                    def.name.span,
                    "defined again here",
                )
                .with_label(first, "first defined here"),
            );
            return None;
        }
        let id = ClassId(self.classes.len() as u32);
        let nested: Vec<ClassDef> = match &def.body {
            ClassBody::Long { sections, .. } => sections
                .iter()
                .flat_map(|s| match s {
                    Section::Elements { elements, .. } => elements.as_slice(),
                    _ => &[],
                })
                .filter_map(|e| match e {
                    Element::Class(c) => Some((**c).clone()),
                    _ => None,
                })
                .collect(),
            _ => Vec::new(),
        };
        self.classes.push(ClassInfo {
            name: name.clone(),
            full_name,
            def,
            parent,
            children: HashMap::new(),
        });
        match parent {
            Some(p) => {
                self.classes[p.0 as usize].children.insert(name, id);
            }
            None => {
                self.top.insert(name, id);
            }
        }
        for n in nested {
            self.insert(n, Some(id));
        }
        Some(id)
    }

    /// Modelica's lookup of the first part of a name from within class
    /// `scope`: the class's own nested classes, its imports, then the
    /// enclosing classes outwards, then the top level. Inherited nested
    /// classes are not searched (the library does not use them).
    pub fn lookup_class_head(&self, scope: ClassId, head: &str) -> Option<ClassId> {
        let mut cur = Some(scope);
        while let Some(c) = cur {
            let info = self.class(c);
            if info.name == head && info.parent.is_none() {
                return Some(c);
            }
            if let Some(&id) = info.children.get(head) {
                return Some(id);
            }
            for e in info.elements() {
                if let Element::Import(i) = e {
                    match &i.kind {
                        ImportKind::Renamed(alias, target) if alias.name == head => {
                            return self.by_full_name(&target.dotted());
                        }
                        ImportKind::Qualified(target)
                            if target.parts.last().is_some_and(|p| p.name == head) =>
                        {
                            return self.by_full_name(&target.dotted());
                        }
                        ImportKind::Unqualified(pkg) => {
                            if let Some(p) = self.by_full_name(&pkg.dotted()) {
                                if let Some(&id) = self.class(p).children.get(head) {
                                    return Some(id);
                                }
                            }
                        }
                        ImportKind::Multiple(pkg, names)
                            if names.iter().any(|n| n.name == head) =>
                        {
                            return self.by_full_name(&format!("{}.{head}", pkg.dotted()));
                        }
                        _ => {}
                    }
                }
            }
            cur = info.parent;
        }
        self.top.get(head).copied()
    }

    /// Look up a (dotted) class name from within class `scope`.
    pub fn lookup_class(&self, scope: ClassId, name: &Name) -> Option<ClassId> {
        let mut parts = name.parts.iter();
        let head = parts.next()?;
        let mut id = if name.global {
            *self.top.get(&head.name)?
        } else {
            self.lookup_class_head(scope, &head.name)?
        };
        for p in parts {
            id = *self.class(id).children.get(&p.name)?;
        }
        Some(id)
    }

    /// Every class with a name close to `name` (for "did you mean" help).
    pub fn similar_names(&self, name: &str) -> Vec<String> {
        let mut v: Vec<(usize, String)> = self
            .classes
            .iter()
            .filter_map(|c| {
                let d = edit_distance(&c.name, name);
                (d <= 2 || c.full_name.ends_with(name)).then(|| (d, c.full_name.clone()))
            })
            .collect();
        v.sort();
        v.into_iter().take(3).map(|x| x.1).collect()
    }
}

/// Whether a user library directory of `dirs` holds a package `Hydro` of
/// its own: it comes first, as on MODELICAPATH, and replaces the built-in
/// one.
fn has_own_hydro(dirs: &[PathBuf]) -> bool {
    dirs.iter()
        .any(|d| d.join("Hydro").join("package.hyd").is_file() || d.join("Hydro.hyd").is_file())
}

/// Whether `file` is part of the built-in library (the package `Hydro`;
/// the system models beside it load as any model file) or of a directory
/// of `dirs`.
fn lies_in_a_library(file: &Path, dirs: &[PathBuf]) -> bool {
    file.canonicalize().is_ok_and(|f| {
        std::iter::once(Library::builtin_dir().join("Hydro"))
            .chain(dirs.iter().cloned())
            .filter_map(|r| r.canonicalize().ok())
            .any(|r| f.starts_with(r))
    })
}

fn collect_hyd(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect_hyd(&p, out);
        } else if p.extension().is_some_and(|x| x == "hyd") {
            out.push(p);
        }
    }
}

/// Levenshtein distance, for suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The built-in library's sources, embedded at build time.
pub mod builtin {
    include!(concat!(env!("OUT_DIR"), "/builtin_library.rs"));
}
