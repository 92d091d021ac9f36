//! Every ```modelica block of docs/language.md is a complete `.hyd` text
//! that parses cleanly, and every model and block in it compiles as a
//! component with the built-in library: every construct it shows is
//! supported (a few show declarations only and are not balanced; their
//! balance is not asked). A block tagged
//! ```modelica parse-only shows a construct the compiler does not support
//! yet: it must parse, and must be rejected (so the tag cannot outlive the
//! limitation). Examples meant to fail are tagged ```text. An excerpt of the
//! library itself (`within Hydro…`) is only parsed: loading it beside the
//! library would define its class twice.

use hydro_dsl::ast::ClassKind;
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;
use hydro_dsl::{check, flatten, syntax};

struct Block {
    line: usize,
    text: String,
    parse_only: bool,
}

fn blocks() -> Vec<Block> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/language.md");
    let doc = std::fs::read_to_string(&path).expect("docs/language.md exists");
    let mut out = Vec::new();
    let mut current: Option<Block> = None;
    for (n, line) in doc.lines().enumerate() {
        let fence = line.trim_start();
        match &mut current {
            None if fence == "```modelica" || fence == "```modelica parse-only" => {
                current = Some(Block {
                    line: n + 1,
                    text: String::new(),
                    parse_only: fence.ends_with("parse-only"),
                })
            }
            Some(_) if fence == "```" => out.extend(current.take()),
            Some(b) => {
                b.text.push_str(line);
                b.text.push('\n');
            }
            None => {}
        }
    }
    out
}

#[test]
fn language_reference_examples_parse_and_compile() {
    let blocks = blocks();
    assert!(blocks.len() >= 30, "only {} examples found", blocks.len());
    let mut compiled = 0;
    for b in blocks {
        let name = format!("docs/language.md:{}", b.line);
        let (sources, result) = syntax::parse_str(&name, &b.text);
        let diags = match &result {
            Ok(ast) => check::check_file(ast),
            Err(d) => d.clone(),
        };
        assert!(
            diags.is_empty(),
            "the example at {name} does not parse:\n{}",
            render_all(&diags, &sources, false)
        );
        if b.text.trim_start().starts_with("within Hydro") {
            continue;
        }
        // Compile every model and block of the example, as `hydro check` does.
        let mut lib = Library::new();
        lib.load(&Library::builtin_dir());
        let names = lib.load_text(&name, &b.text);
        assert!(
            lib.diagnostics.is_empty(),
            "{name}: {}",
            render_all(&lib.diagnostics, &lib.sources, false)
        );
        let mut problems = Vec::new();
        let mut stack: Vec<String> = names;
        while let Some(full) = stack.pop() {
            let Some(id) = lib.by_full_name(&full) else {
                continue;
            };
            let c = lib.class(id);
            stack.extend(c.children.keys().map(|k| format!("{full}.{k}")));
            if matches!(c.kind(), ClassKind::Model | ClassKind::Block) && !c.def.partial {
                problems.extend(
                    flatten::check_component(&lib, &full)
                        .into_iter()
                        .filter(|d| !d.message.contains("is not balanced")),
                );
            }
        }
        if b.parse_only {
            assert!(
                !problems.is_empty(),
                "{name} is tagged parse-only but compiles: drop the tag"
            );
        } else {
            assert!(
                problems.is_empty(),
                "the example at {name} does not compile:\n{}",
                render_all(&problems, &lib.sources, false)
            );
            compiled += 1;
        }
    }
    assert!(compiled >= 25, "only {compiled} examples compiled");
}
