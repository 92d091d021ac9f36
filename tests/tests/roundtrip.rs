//! Every `.hyd` file in the repository parses, prints and parses back to the
//! same tree (spans aside), and printing is idempotent.

use std::path::{Path, PathBuf};

use hydro_dsl::ast::Spans;
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::{printer, syntax};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the repository")
        .to_path_buf()
}

/// All `.hyd` files of the repository except the deliberately broken ones.
fn hyd_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir() {
                if !matches!(name.as_str(), "target" | ".git" | "errors") {
                    walk(&p, out);
                }
            } else if name.ends_with(".hyd") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&repo_root(), &mut out);
    out.sort();
    out
}

#[test]
fn every_hyd_file_round_trips_through_the_printer() {
    hydro_tests::with_large_stack(every_hyd_file_round_trips_through_the_printer_body);
}

fn every_hyd_file_round_trips_through_the_printer_body() {
    let files = hyd_files();
    assert!(
        files.len() >= 19,
        "expected the construct files and the library, found {}",
        files.len()
    );
    let mut failures = Vec::new();
    for path in &files {
        let rel = path
            .strip_prefix(repo_root())
            .unwrap_or(path)
            .display()
            .to_string();
        let text = std::fs::read_to_string(path).expect("readable");
        let (sources, first) = syntax::parse_str(&rel, &text);
        let mut first = match first {
            Ok(a) => a,
            Err(d) => {
                failures.push(render_all(&d, &sources, false));
                continue;
            }
        };
        let printed = printer::print(&first);
        let (sources2, second) = syntax::parse_str(&format!("{rel} (printed)"), &printed);
        let mut second = match second {
            Ok(a) => a,
            Err(d) => {
                failures.push(format!(
                    "{rel}: the printed text does not parse:\n{}",
                    render_all(&d, &sources2, false)
                ));
                continue;
            }
        };
        first.clear_spans();
        second.clear_spans();
        if first != second {
            failures.push(format!("{rel}: the printed text parses to another tree"));
            continue;
        }
        let again = printer::print(&second);
        if again != printed {
            failures.push(format!("{rel}: printing is not idempotent"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
