//! The native backend as data: the generated Rust (formatted with
//! prettyplease) of every model under `data/codegen`, and the structure of
//! the paper's Fig16.

use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;
use hydro_dsl::{analysis, codegen, flatten, ir};

fn tape_of(lib: &Library, model: &str) -> ir::Tape {
    let mut flat = flatten::flatten(lib, model)
        .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
    let sorted = analysis::analyse(&mut flat)
        .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
    ir::lower(&flat, &sorted).unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)))
}

fn pretty(ts: proc_macro2::TokenStream) -> String {
    let file: syn::File = syn::parse2(ts).expect("generated code is valid Rust");
    prettyplease::unparse(&file)
}

#[test]
fn generated_code_of_small_models() {
    insta::glob!("data/codegen/*.hyd", |path| {
        let mut lib = Library::new();
        lib.load(&Library::builtin_dir());
        let text = std::fs::read_to_string(path).expect("readable");
        lib.load_text("codegen/test.hyd", &text);
        let tape = tape_of(&lib, "Test");
        insta::assert_snapshot!(pretty(codegen::rust_model(&tape, "Test")));
    });
}

#[test]
fn fig16_compiles_to_an_explicit_ode_with_the_spec_events() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let mut flat = flatten::flatten(&lib, "Fig16").expect("flattens");
    let sorted = analysis::analyse(&mut flat).expect("sorts");
    // Counted by hand on the flat model: 14 connection equations between two
    // variables (3 + 4 equal pressures at the supply and tank nodes, 2 x 2 at
    // the cylinder lines, 3 signals) and 13 inside components (port flows
    // `= ±q`, port pressures `= p`, flange positions, rod-side pressures):
    // 27 of the 66 equations are aliases.
    assert_eq!(sorted.aliases, 27, "aliases");
    let tape = tape_of(&lib, "Fig16");
    assert_eq!(tape.n_states, 11);
    assert_eq!(tape.n_alg, 0);
    // The spec's switching functions: the pump step (a time event), the
    // relief valve, the two gaps, and for each cylinder the two stops with
    // their push-only contact (`max`).
    assert_eq!(tape.relations.len(), 12);
    let time: Vec<&str> = tape
        .relations
        .iter()
        .filter(|r| r.time_event.is_some())
        .map(|r| r.text.as_str())
        .collect();
    assert_eq!(time, ["time >= setting.startTime"]);
    // A sparse Jacobian: far fewer entries than 11 x 11.
    assert!(tape.jac.len() < 60, "{} Jacobian entries", tape.jac.len());
    // The generated code is valid Rust; its full text is a snapshot, as is
    // the flat model it comes from.
    let code = pretty(codegen::rust_model(&tape, "Fig16"));
    assert!(code.contains("impl ::hydro::Model for Fig16"));
    insta::assert_snapshot!("fig16_generated", code);
    insta::assert_snapshot!("fig16_flat", flat.to_text(Some(&lib.sources)));
}

#[test]
fn bad_initialisation_is_refused_with_its_place() {
    insta::glob!("data/lower_errors/*.hyd", |path| {
        let mut lib = Library::new();
        lib.load(&Library::builtin_dir());
        let text = std::fs::read_to_string(path).expect("readable");
        lib.load_text("lower_errors/test.hyd", &text);
        let mut flat = flatten::flatten(&lib, "Test")
            .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
        let sorted = analysis::analyse(&mut flat)
            .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
        let d = ir::lower(&flat, &sorted).expect_err("must be refused");
        insta::assert_snapshot!(render_all(&d, &lib.sources, false));
    });
}

#[test]
fn initial_equation_sets_the_start_value() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/codegen/initial_equation.hyd"),
    )
    .expect("readable");
    lib.load_text("init.hyd", &text);
    let tape = tape_of(&lib, "Test");
    let p = tape.parameter_values(&[]);
    assert_eq!(ir::Tape::eval_start(&tape.start_x[0], &p), 6.0);
}

/// The source text for files has the same tokens as the generated code, on
/// short lines (rustc's column look-ups are linear in the line's length).
#[test]
fn source_text_has_the_same_tokens_on_short_lines() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let tape = tape_of(&lib, "Fig16");
    for part_size in [40, usize::MAX] {
        let code = codegen::rust_model_in_parts(&tape, "Fig16", part_size);
        let text = codegen::rust_source(&code);
        let back: proc_macro2::TokenStream = text.parse().expect("the text lexes");
        assert_eq!(back.to_string(), code.to_string());
        let longest = text.lines().map(str::len).max().unwrap_or(0);
        assert!(longest < 2000, "a line of {longest} characters");
    }
}
