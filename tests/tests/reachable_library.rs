//! Start-up loads only the part of the built-in library a model file can
//! reach (`Library::for_file_on_reachable`). The claim is that a model
//! compiles on that part exactly as on the whole library. Here it is checked
//! on every model of the repository's model files and test data: the same
//! tape, instruction for instruction. A model without library classes
//! loads none of it.

use hydro_dsl::ast::ClassKind;
use hydro_dsl::library::Library;
use hydro_dsl::{analysis, flatten, ir};

/// The tape of `name` on `lib`, printed, or `None` where it does not compile.
fn tape(lib: &Library, name: &str) -> Option<String> {
    let mut flat = flatten::flatten(lib, name).ok()?;
    let sorted = analysis::analyse(&mut flat).ok()?;
    let tape = ir::lower(&flat, &sorted).ok()?;
    Some(format!("{tape:?}"))
}

#[test]
fn every_model_compiles_the_same_on_the_part_it_reaches() {
    // (the test data hold deep expressions, which the compiler's phases
    // recurse over)
    std::thread::Builder::new()
        .stack_size(1 << 28)
        .spawn(compare_all)
        .expect("a thread")
        .join()
        .expect("the comparison passes");
}

fn compare_all() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let userlib = root.join("userlib");
    let mut files = vec![
        root.join("../models/lifting_system.hyd"),
        root.join("../models/platform4.hyd"),
    ];
    let mut idioms: Vec<_> = std::fs::read_dir(root.join("idioms"))
        .expect("tests/idioms")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "hyd"))
        .collect();
    idioms.sort();
    files.extend(idioms);
    files.extend(hydro_tests::harness::test_data_files());
    let dirs = std::slice::from_ref(&userlib);
    let (mut compared, mut smaller) = (0, 0);
    for file in &files {
        let shown = file.display().to_string();
        let full = Library::for_file_on(file, &shown, dirs);
        let part = Library::for_file_on_reachable(file, &shown, dirs);
        if !full.diagnostics.is_empty() {
            continue;
        }
        assert!(
            part.diagnostics.is_empty(),
            "{shown}: {:?}",
            part.diagnostics
        );
        if part.sources.files().count() < full.sources.files().count() {
            smaller += 1;
        }
        let names: Vec<String> = full
            .classes()
            .filter(|(_, c)| c.kind() == ClassKind::Model && !c.def.partial)
            .filter(|(_, c)| full.sources.file(c.def.name.span.file).name == shown)
            .map(|(_, c)| c.full_name.clone())
            .collect();
        for name in names {
            let Some(a) = tape(&full, &name) else {
                continue;
            };
            let b = tape(&part, &name);
            assert!(
                b.as_deref() == Some(a.as_str()),
                "{shown}: {name} compiles otherwise on the part of the library it reaches"
            );
            compared += 1;
        }
    }
    assert!(compared >= 40, "only {compared} models compared");
    assert!(
        smaller >= files.len() / 2,
        "{smaller} of {} files loaded less",
        files.len()
    );
}

#[test]
fn a_model_without_library_classes_loads_none_of_it() {
    let dir = std::env::temp_dir().join(format!("hydro-reach-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("decay.hyd");
    std::fs::write(
        &file,
        "model Decay \"a decay\"\n  parameter Real tau = 0.5;\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -x / tau;\nend Decay;\n",
    )
    .unwrap();
    let part = Library::for_file_on_reachable(&file, "decay.hyd", &[]);
    assert_eq!(part.sources.files().count(), 1);
    assert!(tape(&part, "Decay").is_some());
    // and a model of the paper loads a part of the library
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/lifting_system.hyd");
    let full = Library::for_file_on(&file, "lifting_system.hyd", &[]);
    let part = Library::for_file_on_reachable(&file, "lifting_system.hyd", &[]);
    let (a, b) = (full.sources.files().count(), part.sources.files().count());
    assert!(b < a, "{b} of {a} files");
}

/// The review's counterexamples: a file as an entry of the library path,
/// and quoted identifiers holding a quote or a comment mark. In both, a
/// scan that missed the file's words left `Hydro.Blocks.Constant` unloaded,
/// and `import Hydro.Blocks.*` then let `Constant` resolve to the user's
/// own block: another model, compiled without an error.
#[test]
fn what_the_scan_must_not_miss() {
    let dir = std::env::temp_dir().join(format!("hydro-reach-adv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let own_constant = "block Constant \"not the library's\"\n  parameter Real k = 1;\n  Hydro.Interfaces.RealOutput y;\nequation\n  y = 100 * k;\nend Constant;\n";
    // a library path entry that is a file
    let lib_file = dir.join("mylib.hyd");
    std::fs::write(
        &lib_file,
        format!("{own_constant}model UsesLib\n  import Hydro.Blocks.*;\n  Constant c(k = 2);\nend UsesLib;\n"),
    )
    .unwrap();
    let main = dir.join("main.hyd");
    std::fs::write(
        &main,
        "model Main\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -x;\nend Main;\n",
    )
    .unwrap();
    let dirs = [lib_file];
    let full = Library::for_file_on(&main, "main.hyd", &dirs);
    let part = Library::for_file_on_reachable(&main, "main.hyd", &dirs);
    let a = tape(&full, "UsesLib").expect("compiles on the whole library");
    assert_eq!(tape(&part, "UsesLib").as_deref(), Some(a.as_str()));
    // quoted identifiers with a quote and a comment mark in them
    let quoted = dir.join("q.hyd");
    std::fs::write(
        &quoted,
        format!("model Helper\n  Real 'h\"' = 1;\nend Helper;\n{own_constant}model M\n  import Hydro.Blocks.*;\n  Constant c(k = 2);\n  Real 'm//' = 2;\nend M;\n"),
    )
    .unwrap();
    let full = Library::for_file_on(&quoted, "q.hyd", &[]);
    let part = Library::for_file_on_reachable(&quoted, "q.hyd", &[]);
    let a = tape(&full, "M").expect("compiles on the whole library");
    assert_eq!(tape(&part, "M").as_deref(), Some(a.as_str()));
    // an import the partial library cannot resolve loads the whole library
    let imports = dir.join("imports.hyd");
    std::fs::write(
        &imports,
        "model I\n  import Hydro.Valves.*;\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -x;\nend I;\n",
    )
    .unwrap();
    let part = Library::for_file_on_reachable(&imports, "imports.hyd", &[]);
    assert!(!part.has_unresolved_import());
}
