//! Embeds the built-in library (the package `Hydro`, every `.hyd` file of
//! `models/Hydro/`) in the crate, so that a binary or a proc-macro built
//! from it finds `Hydro` wherever it runs, without the source tree
//! (`Library::load_builtin`). The system models beside it
//! (`models/lifting_system.hyd`, …) are not part of it: they load when their
//! file is named, as a user's model does.

use std::path::{Path, PathBuf};

// the scan of the library's words, shared with the crate
#[allow(dead_code)]
#[path = "src/scan.rs"]
mod scan;

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "hyd") {
            out.push(p);
        }
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let models = manifest.join("..").join("models");
    let models = models.canonicalize().unwrap_or(models);
    println!("cargo:rerun-if-changed={}", models.join("Hydro").display());
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/scan.rs");
    let mut files = Vec::new();
    collect(&models.join("Hydro"), &mut files);
    // the order `Library::load` gives a directory: packages first, so that
    // classes find their `within` package
    files.sort_by_key(|p| {
        let is_pkg = p.file_name().is_some_and(|n| n == "package.hyd");
        (p.components().count(), !is_pkg, p.clone())
    });
    let mut code = String::from(
        "/// The built-in library: (name, text) of each file, in loading order.\n\
         pub static BUILTIN: &[(&str, &str)] = &[\n",
    );
    let base = models.parent().unwrap_or(&models);
    for f in &files {
        let rel = f.strip_prefix(base).unwrap_or(f);
        // names with `/` on every platform, as the messages show them
        let name: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        code.push_str(&format!(
            "    ({:?}, include_str!({:?})),\n",
            name.join("/"),
            f.display().to_string()
        ));
    }
    code.push_str("];\n");
    // the classes each file defines and the distinct words of its code
    // (comments and strings left out), for loading only what a model reaches
    let mut defines = String::from(
        "/// The names of the classes each file of [`BUILTIN`] defines.\n\
         pub static BUILTIN_DEFINES: &[&[&str]] = &[\n",
    );
    let mut words = String::from(
        "/// The distinct words of the code of each file of [`BUILTIN`].\n\
         pub static BUILTIN_WORDS: &[&[&str]] = &[\n",
    );
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        let c = scan::code_only(&text);
        let mut d: Vec<&str> = scan::defined_names(&c);
        d.sort_unstable();
        d.dedup();
        let mut w: Vec<&str> = scan::words(&c).collect();
        w.sort_unstable();
        w.dedup();
        defines.push_str(&format!("    &{d:?},\n"));
        words.push_str(&format!("    &{w:?},\n"));
    }
    defines.push_str("];\n");
    words.push_str("];\n");
    code.push_str(&defines);
    code.push_str(&words);
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out.join("builtin_library.rs"), code).expect("OUT_DIR is writable");
}
