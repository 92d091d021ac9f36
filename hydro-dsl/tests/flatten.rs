//! Flattening as data: the flat model of every file under `data/flatten`
//! (model `Test`, with the built-in library on the path) and of the paper's
//! system, and the messages for the models under `data/flatten_errors`.

use hydro_dsl::diagnostic::render_all;
use hydro_dsl::flat::{OriginKind, Variability};
use hydro_dsl::flatten::flatten;
use hydro_dsl::library::Library;

fn library_with(path: Option<&std::path::Path>) -> Library {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    if let Some(p) = path {
        let text = std::fs::read_to_string(p).expect("readable");
        let name = format!(
            "{}/{}",
            p.parent()
                .and_then(|d| d.file_name())
                .and_then(|n| n.to_str())
                .unwrap_or(""),
            p.file_name().and_then(|n| n.to_str()).unwrap_or("")
        );
        lib.load_text(&name, &text);
    }
    assert!(
        lib.diagnostics.is_empty(),
        "{}",
        render_all(&lib.diagnostics, &lib.sources, false)
    );
    lib
}

#[test]
fn flat_models_of_the_test_data() {
    insta::glob!("data/flatten/*.hyd", |path| {
        let lib = library_with(Some(path));
        let flat = match flatten(&lib, "Test") {
            Ok(f) => f,
            Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
        };
        insta::assert_snapshot!(flat.to_text(Some(&lib.sources)));
    });
}

#[test]
fn flattening_errors_are_reported_with_their_place() {
    insta::glob!("data/flatten_errors/*.hyd", |path| {
        let lib = library_with(Some(path));
        let diags = flatten(&lib, "Test").expect_err("must be rejected");
        let shorts: Vec<String> = diags.iter().map(|d| d.short(&lib.sources)).collect();
        insta::assert_snapshot!(format!(
            "{}\n\n{}",
            shorts.join("\n"),
            render_all(&diags, &lib.sources, false)
        ));
    });
}

#[test]
fn lifting_system_flattens_balanced_with_the_spec_names() {
    let lib = library_with(None);
    for model in ["LiftingSystem", "Fig16", "Fig17"] {
        let flat = match flatten(&lib, model) {
            Ok(f) => f,
            Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
        };
        // The count the library documents: 66 unknowns and equations, plus the
        // positioning error and its binding.
        assert_eq!(flat.unknowns().count(), 67, "{model}");
        assert_eq!(flat.equations.len(), 67, "{model}");
        for name in [
            "supply.p",
            "divider.psA",
            "divider.psB",
            "divider.xs",
            "divider.vs",
            "cylA.p",
            "cylB.p",
            "cylA.x",
            "cylA.v",
            "cylB.x",
            "cylB.v",
        ] {
            let v = flat
                .var_index(name)
                .unwrap_or_else(|| panic!("{model}: no {name}"));
            assert_eq!(flat.vars[v].variability, Variability::Continuous, "{name}");
        }
        // Exactly the spec's switching: the two unconnected flanges give the
        // only unconnected-flow equations.
        let unconnected = flat
            .equations
            .iter()
            .filter(|e| e.origin.kind == OriginKind::Unconnected)
            .count();
        assert_eq!(unconnected, 2, "{model}");
    }
    // Fig17's modifications override the defaults; derived parameters keep
    // their bindings to the system-level names.
    let fig17 = flatten(&lib, "Fig17").expect("flattens");
    let binding = |n: &str| {
        let v = fig17.var_index(n).expect("exists");
        fig17.expr_text(fig17.vars[v].binding.as_ref().expect("has a binding"))
    };
    assert_eq!(binding("F_B"), "50000");
    assert_eq!(binding("V_B0"), "0.0012");
    assert_eq!(binding("F_ext_amp"), "10000");
    assert_eq!(binding("cylB.m"), "F_B / g");
    assert_eq!(binding("cylB.V0A"), "V_B0");
    assert_eq!(binding("cylA.x_start"), "-cylA.m * cylA.g / cylA.k_e");
}

#[test]
fn unknown_models_get_suggestions() {
    let lib = library_with(None);
    let d = flatten(&lib, "Fig61").expect_err("no such model");
    assert!(d[0].message.contains("Fig61"), "{}", d[0].message);
    assert!(
        d[0].help.as_deref().unwrap_or("").contains("Fig16"),
        "{:?}",
        d[0].help
    );
    let d = flatten(&lib, "Hydro.Actuators.PartialCylinder").expect_err("partial");
    assert!(d[0].message.contains("partial"), "{}", d[0].message);
}

#[test]
fn every_model_of_the_library_flattens_balanced() {
    let lib = library_with(None);
    let mut failures = Vec::new();
    let mut count = 0;
    for (_, c) in lib.classes() {
        if c.kind() != hydro_dsl::ast::ClassKind::Model || c.def.partial {
            continue;
        }
        count += 1;
        if let Err(d) = flatten(&lib, &c.full_name) {
            // A component with an input is balanced only once the input is
            // connected: the message must say so.
            let about_inputs = d.len() == 1
                && d[0]
                    .help
                    .as_deref()
                    .unwrap_or("")
                    .contains("have no value: connect them");
            if !about_inputs {
                failures.push(format!(
                    "{}:\n{}",
                    c.full_name,
                    render_all(&d, &lib.sources, false)
                ));
            }
        }
    }
    assert!(count >= 20, "only {count} models found");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn structural_errors_name_equations_and_variables() {
    insta::glob!("data/analysis_errors/*.hyd", |path| {
        let lib = library_with(Some(path));
        let mut flat = flatten(&lib, "Test")
            .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
        let diags = hydro_dsl::analysis::analyse(&mut flat).expect_err("must be rejected");
        let shorts: Vec<String> = diags.iter().map(|d| d.short(&lib.sources)).collect();
        insta::assert_snapshot!(format!(
            "{}\n\n{}",
            shorts.join("\n"),
            render_all(&diags, &lib.sources, false)
        ));
    });
}

/// Index reduction as data: each model of `data/index_reduction/` is
/// reduced to index 1; the snapshot holds what was differentiated, the
/// states and dummy derivatives chosen, and the rewritten flat model, which
/// the analysis must then sort.
#[test]
fn index_reduction_rewrites_higher_index_models() {
    insta::glob!("data/index_reduction/*.hyd", |path| {
        let lib = library_with(Some(path));
        let mut flat = flatten(&lib, "Test")
            .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
        let sorted = hydro_dsl::analysis::analyse(&mut flat)
            .unwrap_or_else(|d| panic!("{}", render_all(&d, &lib.sources, false)));
        let r = flat
            .index_reduction
            .clone()
            .expect("the model is of higher index");
        let states: Vec<&str> = sorted
            .states
            .iter()
            .map(|&v| flat.vars[v].name.as_str())
            .collect();
        insta::assert_snapshot!(format!(
            "differentiated: {:?}\n{}\nstates: {}\ndummy derivatives: {}\ndropped starts: {}\nsorted states: {}\nwarnings:\n{}\n{}",
            r.differentiated,
            r.equations.join("\n"),
            r.states.join(", "),
            r.dummies.join(", "),
            r.dropped_starts.join(", "),
            states.join(", "),
            render_all(&flat.warnings, &lib.sources, false),
            flat.to_text(None)
        ));
    });
}
