//! The library's documentation pages agree with the `.hyd` sources: every
//! class has its page, and the page's parameter table lists every parameter
//! of the class (its own and the inherited ones) with the default of the
//! source.

use std::collections::HashMap;

use hydro_dsl::ast::{ClassKind, Element, Variability};
use hydro_dsl::library::{ClassId, Library};
use hydro_dsl::printer::print_expr;

fn squash(s: &str) -> String {
    s.chars().filter(|c| !c.is_whitespace()).collect()
}

/// (name, default) of the parameters of `id` and its bases.
fn parameters(lib: &Library, id: ClassId, out: &mut Vec<(String, String)>) {
    for e in lib.class(id).elements() {
        match e {
            Element::Extends(x) => {
                if let Some(b) = lib.lookup_class(id, &x.base) {
                    parameters(lib, b, out);
                }
            }
            Element::Component(c) if c.variability == Some(Variability::Parameter) => {
                for d in &c.components {
                    let default = d
                        .modification
                        .as_ref()
                        .and_then(|m| m.binding.as_ref())
                        .map(print_expr)
                        .unwrap_or_default();
                    out.push((d.name.name.clone(), default));
                }
            }
            _ => {}
        }
    }
}

/// The rows of the table under `## Parameters`: name -> default.
fn parameter_table(page: &str) -> HashMap<String, String> {
    let mut rows = HashMap::new();
    let mut inside = false;
    for line in page.lines() {
        if line.starts_with("## ") {
            inside = line.trim() == "## Parameters";
            continue;
        }
        if !inside || !line.starts_with("| `") {
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 3 {
            rows.insert(
                cells[1].trim_matches('`').to_string(),
                cells[2].trim_matches('`').to_string(),
            );
        }
    }
    rows
}

#[test]
fn every_class_has_a_page_with_its_parameters() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/library");
    let mut problems = Vec::new();
    let mut checked = 0;
    for (id, c) in lib.classes() {
        let top_package = c.parent.is_none() && c.kind() == ClassKind::Package;
        if !c.full_name.starts_with("Hydro.") || c.kind() == ClassKind::Package || top_package {
            continue;
        }
        // Types of Hydro.Units are documented together on its page, and a
        // class nested in a model (a replaceable flow law) on the model's.
        if c.kind() == ClassKind::Type {
            continue;
        }
        if c.parent
            .is_some_and(|p| lib.class(p).kind() != ClassKind::Package)
        {
            continue;
        }
        let path = docs.join(format!("{}.md", c.full_name));
        let in_examples = c.full_name.starts_with("Hydro.Examples.");
        let page = match std::fs::read_to_string(&path) {
            Ok(p) => p,
            Err(_) if in_examples => {
                match std::fs::read_to_string(docs.join("Hydro.Examples.md")) {
                    Ok(p) => {
                        if !p.contains(&c.full_name) && !p.contains(&c.name) {
                            problems.push(format!(
                                "{}: not described in Hydro.Examples.md",
                                c.full_name
                            ));
                        }
                        continue;
                    }
                    Err(_) => {
                        problems.push("Hydro.Examples.md is missing".to_string());
                        continue;
                    }
                }
            }
            Err(_) => {
                problems.push(format!("{}: no page {}", c.full_name, path.display()));
                continue;
            }
        };
        checked += 1;
        let table = parameter_table(&page);
        let mut params = Vec::new();
        parameters(&lib, id, &mut params);
        for (name, default) in params {
            match table.get(&name) {
                None => problems.push(format!("{}: parameter `{name}` is not on its page", c.full_name)),
                Some(d) if squash(d) != squash(&default) => problems.push(format!(
                    "{}: parameter `{name}` has default `{default}` in the source, `{d}` on the page",
                    c.full_name
                )),
                Some(_) => {}
            }
        }
    }
    assert!(checked >= 25, "only {checked} pages checked");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
