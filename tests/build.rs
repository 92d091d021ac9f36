//! Generates Fig16's native code split into parts of a few dozen
//! instructions (`hydro_model!` splits only large models), so that
//! `tests/backends.rs` can check the split code against the interpreter;
//! and puts `userlib/` on the library path of this crate's `hydro_model!`.

use std::path::PathBuf;

use hydro_dsl::library::Library;
use hydro_dsl::{analysis, codegen, diagnostic, flatten, ir};

fn main() {
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models");
    println!("cargo:rerun-if-changed={}", models.display());
    println!("cargo:rerun-if-changed=build.rs");
    // A user library directory on the library path of this crate's
    // `hydro_model!` calls (tests/user_library.rs), as a user would set
    // `HYDRO_PATH`. Absolute: cargo also sets the variable when it runs the
    // tests, and the README crate's test removes it for the crate it builds.
    let userlib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("userlib");
    println!(
        "cargo:rustc-env={}={}",
        Library::PATH_VAR,
        userlib.display()
    );
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let tape = flatten::flatten(&lib, "Fig16")
        .and_then(|mut flat| {
            let sorted = analysis::analyse(&mut flat)?;
            ir::lower(&flat, &sorted)
        })
        .unwrap_or_else(|d| panic!("{}", diagnostic::render_all(&d, &lib.sources, false)));
    let code = codegen::rust_source(&codegen::rust_model_in_parts(&tape, "Fig16InParts", 40));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out.join("fig16_in_parts.rs"), code).expect("OUT_DIR is writable");
}
