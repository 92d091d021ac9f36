//! The symbolic Jacobian of every model of the repository against finite
//! differences, at the start and along the trajectory; and its sparse form
//! (fixed pattern, values) against the dense one for every mode vector
//! tried, so that the pattern holds in every mode.

use hydro::interpreted::InterpretedModel;
use hydro::model::jacobian_fd_deviation;
use hydro::{Model, OutputTimes, SimulationOptions};
use hydro_dsl::ast::ClassKind;
use hydro_dsl::library::Library;

/// Check model `name` of `lib` along a short run; `Ok(false)` when it has
/// no unknowns (nothing to differentiate), `Err` when it does not compile.
fn check(lib: &Library, name: &str, problems: &mut Vec<String>) -> Result<bool, String> {
    let m = match InterpretedModel::compile(lib, name) {
        Ok((m, _)) => m,
        Err(d) => return Err(d.first().map(|d| d.message.clone()).unwrap_or_default()),
    };
    if m.n_states() + m.n_algebraic() == 0 {
        return Ok(false);
    }
    // Along a short run (the start itself is often all zeros, where a
    // finite-difference step relative to the state says nothing).
    let n = m.n_states();
    let mut points = Vec::new();
    for t_end in [0.3, 1.0] {
        let opts = SimulationOptions {
            t0: 0.0,
            t_end,
            output: OutputTimes::Intervals(2),
            ..Default::default()
        };
        match hydro::simulate(&m, &opts) {
            Ok(traj) => {
                let y = traj.final_state;
                points.push((t_end, y[..n].to_vec(), y[n..].to_vec()));
            }
            Err((e, _)) => {
                problems.push(format!("{name}: does not run: {e}"));
                return Ok(true);
            }
        }
    }
    for (t, x, z) in points {
        let mut modes = vec![false; m.n_zero_crossings()];
        m.initial_modes(t, &x, &z, &mut modes);
        match jacobian_fd_deviation(&m, t, &x, &z, &modes) {
            // Central differences carry roundoff of order eps/h on the
            // small entries of a row; a wrong derivative shows as O(1).
            Some(dev) if dev < 1e-3 => {}
            Some(dev) => problems.push(format!("{name} at t = {t}: deviation {dev:e}")),
            None => problems.push(format!("{name}: no Jacobian")),
        }
        // the modes of the run, all off, all on and all flipped
        let flipped: Vec<bool> = modes.iter().map(|b| !b).collect();
        let (off, on) = (vec![false; modes.len()], vec![true; modes.len()]);
        for ms in [&modes, &off, &on, &flipped] {
            if let Err(msg) = sparse_matches_dense(&m, t, &x, &z, ms) {
                problems.push(format!("{name} at t = {t}, modes {ms:?}: {msg}"));
            }
        }
    }
    Ok(true)
}

/// The sparse Jacobian, scattered into a dense matrix, equals the dense
/// Jacobian: every nonzero of the dense one lies on the pattern, and the
/// values agree.
fn sparse_matches_dense(
    m: &InterpretedModel,
    t: f64,
    x: &[f64],
    z: &[f64],
    modes: &[bool],
) -> Result<(), String> {
    let nn = m.n_states() + m.n_algebraic();
    let mut dense = vec![0.0; nn * nn];
    if !m.jacobian_dense(t, x, z, modes, &mut dense) {
        return Err("no dense Jacobian".into());
    }
    let pattern = m.jacobian_pattern();
    let mut values = vec![f64::NAN; pattern.len()];
    if !m.jacobian_sparse(t, x, z, modes, &mut values) {
        return Err("no sparse Jacobian".into());
    }
    let mut scattered = vec![0.0; nn * nn];
    let mut on_pattern = vec![false; nn * nn];
    for (&(i, j), &v) in pattern.iter().zip(&values) {
        if i >= nn || j >= nn || on_pattern[i + j * nn] {
            return Err(format!("pattern entry ({i}, {j}) out of range or repeated"));
        }
        on_pattern[i + j * nn] = true;
        scattered[i + j * nn] = v;
    }
    for j in 0..nn {
        for i in 0..nn {
            let (a, b) = (dense[i + j * nn], scattered[i + j * nn]);
            if a != 0.0 && !on_pattern[i + j * nn] {
                return Err(format!("dense entry ({i}, {j}) = {a:e} is off the pattern"));
            }
            // both come from the same expressions: equal up to roundoff
            if a.is_nan() != b.is_nan() || (a - b).abs() > 1e-12 * a.abs().max(1.0) {
                return Err(format!("entry ({i}, {j}): dense {a:e}, sparse {b:e}"));
            }
        }
    }
    Ok(())
}

#[test]
fn every_model_jacobian_matches_finite_differences() {
    hydro_tests::with_large_stack(every_model_jacobian_matches_finite_differences_body);
}

fn every_model_jacobian_matches_finite_differences_body() {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let mut checked = Vec::new();
    let mut problems = Vec::new();
    for (_, c) in lib.classes() {
        if c.kind() != ClassKind::Model || c.def.partial {
            continue;
        }
        let name = &c.full_name;
        match check(&lib, name, &mut problems) {
            Ok(true) => checked.push(name.clone()),
            Ok(false) => {}
            // A library component (its ports open) is not a model on its
            // own; every system and example model must compile.
            Err(msg) => {
                let component = name.starts_with("Hydro.") && !name.starts_with("Hydro.Examples.");
                if !component {
                    problems.push(format!("{name}: does not compile: {msg}"));
                }
            }
        }
    }
    for system in [
        "LiftingSystem",
        "Fig16",
        "Fig17",
        "Platform4",
        "Fig16Rigid",
        "Platform4Rigid",
        "Hydro.Valves.FlowDivider",
    ] {
        assert!(
            checked.iter().any(|c| c == system),
            "{system} not checked: {checked:?}"
        );
    }
    // The models of the test data, each file in a library of its own (they
    // share names), with the tests' user library on the path.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let userlib = root.join("userlib");
    let files = hydro_tests::harness::test_data_files();
    let mut data_checked = 0;
    for file in &files {
        let lib = Library::for_file_on(
            file,
            &file.display().to_string(),
            std::slice::from_ref(&userlib),
        );
        assert!(lib.diagnostics.is_empty(), "{}", file.display());
        let names: Vec<String> = lib
            .classes()
            .filter(|(_, c)| c.kind() == ClassKind::Model && !c.def.partial)
            .filter(|(_, c)| {
                lib.sources.file(c.def.name.span.file).name == file.display().to_string()
            })
            .map(|(_, c)| c.full_name.clone())
            .collect();
        assert!(!names.is_empty(), "{}: no model found", file.display());
        // a model the file declares components of is a component, which
        // need not compile on its own (as the library's components)
        let text = std::fs::read_to_string(file).unwrap_or_default();
        let is_component = |name: &str| {
            text.lines()
                .any(|l| l.trim_start().starts_with(&format!("{name} ")))
        };
        for name in names {
            match check(&lib, &name, &mut problems) {
                Ok(true) => data_checked += 1,
                Ok(false) => {}
                Err(_) if is_component(&name) => {}
                Err(msg) => problems.push(format!("{}: {name}: {msg}", file.display())),
            }
        }
    }
    assert!(
        data_checked >= 10,
        "only {data_checked} test-data models checked"
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
