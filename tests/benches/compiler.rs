//! The compiler and the two backends, measured.
//!
//! `cargo bench -p hydro-tests --bench compiler` prints, for the paper's Fig16
//! and for generated chains of N cylinders fed through a cascade of N-1 flow
//! dividers (N = 2, 4, …, 64): the time of each phase from `.hyd` text to
//! generated Rust (parse of the model, flatten, analyse, lower, codegen —
//! together what `hydro_model!` does at expansion), the size of the result,
//! and the evaluation time of f and of the Jacobian, interpreted and (for the
//! models of the `models` crate) native, with their ratio. Times are the best
//! of several repetitions, in the same process.
//!
//! With `HYD_BENCH_RUSTC=1` it also builds the generated Rust of each model
//! as a small crate (`cargo build --release`, the hydro dependencies built
//! once beforehand) and prints the rustc time and the native evaluation
//! times measured by that binary, for the code as `hydro_model!` emits it
//! (functions of at most `codegen::PART_SIZE` instructions, or
//! `HYD_BENCH_PART_SIZE`) and as one function per entry point, in the same
//! run. Each crate's `main` simulates its model briefly, as a user crate
//! does, so that every entry point the solver calls is compiled.
//! `HYD_BENCH_RUSTC=parts` builds only the split form, and
//! `HYD_BENCH_RUSTC_REPS=r` keeps the fastest of r builds of each crate.
//!
//! The models also include `Hydro.Lines.Pipe` lines of N = 10, 100 and 1000
//! segments (arrays scalarised: 2N states), whose rustc times show how the
//! generated code grows with an array's size. `HYD_BENCH_ONLY=Pipe` keeps
//! the models whose name starts so.

use std::fmt::Write as _;
use std::hint::black_box;
use std::time::Instant;

use hydro::interpreted::InterpretedModel;
use hydro::Model;
use hydro_dsl::library::Library;
use hydro_dsl::{analysis, codegen, flatten, ir};

/// A pressure step into a closed line of `n` segments (arrays of size n).
fn pipe(n: usize) -> String {
    format!(
        "model Pipe{n} \"A pressure step into a closed line of {n} segments\"\n  \
         Hydro.Blocks.Step step(height = 1e6, offset = 0, startTime = 1e-3);\n  \
         Hydro.Sources.PressureSource source;\n  \
         Hydro.Lines.Pipe pipe(L = 10, d = 0.02, n = {n}, modelStructure = Hydro.Types.ModelStructure.a_vb);\n\
         equation\n  connect(step.y, source.p_in);\n  connect(source.port, pipe.port_a);\nend Pipe{n};\n"
    )
}

/// Calls per timing of f and of the dense Jacobian: fewer for a large
/// model, so that each timing takes a comparable while.
fn calls_for(ops: usize, unknowns: usize) -> usize {
    (4_000_000 / (ops + unknowns * unknowns).max(1)).clamp(5, 20_000)
}

/// A cascade of `n - 1` dividers feeding `n` cylinders (n a power of two).
fn chain(n: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "model Chain{n} \"{n} cylinders through a cascade of flow dividers\""
    );
    s.push_str(
        "  Hydro.Sources.Tank tank(p = 0);\n  Hydro.Blocks.Step setting(height = 1, offset = 0, startTime = 0.05);\n  \
         Hydro.Pumps.VariablePump pump;\n  Hydro.Volumes.Volume supply(V = 1.5e-3, B = 1.2e9, p_start = 0);\n  \
         Hydro.Valves.ReliefValve relief(p_cr = 25e6, G = 6.8e-10);\n  Hydro.Blocks.Constant zero(k = 0);\n",
    );
    for k in 1..n {
        let _ = writeln!(s, "  Hydro.Valves.FlowDivider d{k};");
        if k >= 2 {
            let _ = writeln!(
                s,
                "  Hydro.Volumes.Volume line{k}(V = 1e-4, B = 1e9, p_start = 0);"
            );
        }
    }
    for i in 1..=n {
        let _ = writeln!(
            s,
            "  Hydro.Actuators.CylinderRodToTank cyl{i}(m = {} / 9.81);",
            20e3 + 1e3 * i as f64
        );
    }
    s.push_str(
        "equation\n  connect(setting.y, pump.eps);\n  connect(pump.port_S, tank.port);\n  \
         connect(pump.port_P, supply.port);\n  connect(relief.port_a, supply.port);\n  \
         connect(relief.port_b, tank.port);\n  connect(d1.port_P, supply.port);\n",
    );
    for k in 1..n {
        for (side, c) in [("A", 2 * k), ("B", 2 * k + 1)] {
            if c < n {
                let _ = writeln!(s, "  connect(d{k}.port_{side}, line{c}.port);");
                let _ = writeln!(s, "  connect(d{c}.port_P, line{c}.port);");
            } else {
                let _ = writeln!(s, "  connect(d{k}.port_{side}, cyl{}.port_A);", c - n + 1);
            }
        }
    }
    for i in 1..=n {
        let _ = writeln!(s, "  connect(cyl{i}.port_B, tank.port);");
        let _ = writeln!(s, "  connect(zero.y, cyl{i}.F_ext);");
    }
    let _ = writeln!(s, "end Chain{n};");
    s
}

fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut t = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps {
        let s = Instant::now();
        let r = f();
        t = t.min(s.elapsed().as_secs_f64());
        out = Some(r);
    }
    match out {
        Some(r) => (t, r),
        None => (t, f()),
    }
}

/// Per-call time of f and of the Jacobian at the model's start.
fn eval_times<M: Model>(m: &M, calls: usize) -> (f64, f64) {
    let (n, na) = (m.n_states(), m.n_algebraic());
    let mut x = vec![0.0; n];
    let mut z = vec![0.0; na];
    m.start(&mut x, &mut z);
    // A state away from zero, so that every branch computes something.
    for (i, v) in x.iter_mut().enumerate() {
        *v += 1e-3 * (i as f64 + 1.0);
    }
    let mut modes = vec![false; m.n_zero_crossings()];
    m.initial_modes(0.1, &x, &z, &mut modes);
    let (mut dx, mut res) = (vec![0.0; n], vec![0.0; na]);
    let mut jac = vec![0.0; (n + na) * (n + na)];
    let (tf, _) = best(5, || {
        for _ in 0..calls {
            m.eval(0.1, black_box(&x), &z, &modes, &mut dx, &mut res);
            black_box(&dx);
        }
    });
    let (tj, _) = best(5, || {
        for _ in 0..calls {
            m.jacobian_dense(0.1, black_box(&x), &z, &modes, &mut jac);
            black_box(&jac);
        }
    });
    (tf / calls as f64, tj / calls as f64)
}

fn main() {
    let (t_lib, lib) = best(3, || {
        let mut lib = Library::new();
        lib.load(&Library::builtin_dir());
        lib
    });
    println!(
        "loading the built-in library (parse of every .hyd file): {:.2} ms\n",
        t_lib * 1e3
    );
    println!(
        "{:<10} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>12} {:>12}",
        "model",
        "eqs",
        "states",
        "flat ms",
        "sort ms",
        "lower ms",
        "gen ms",
        "total ms",
        "us/eq",
        "f interp",
        "jac interp"
    );
    let mut models: Vec<(String, Option<String>)> = vec![("Fig16".to_string(), None)];
    for k in 1..=6 {
        let n = 1usize << k;
        models.push((format!("Chain{n}"), Some(chain(n))));
    }
    for n in [10, 100, 1000] {
        models.push((format!("Pipe{n}"), Some(pipe(n))));
    }
    if let Ok(only) = std::env::var("HYD_BENCH_ONLY") {
        models.retain(|(name, _)| name.starts_with(&only));
    }
    // With HYD_BENCH_RUSTC: each model's code in parts and as one function per
    // entry point, for rustc to build both in this run.
    let part_size = std::env::var("HYD_BENCH_PART_SIZE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(codegen::PART_SIZE);
    let mut generated: Vec<Generated> = Vec::new();
    for (name, text) in &models {
        let mut lib2 = Library::new();
        lib2.load(&Library::builtin_dir());
        let t_parse = match text {
            Some(t) => best(1, || lib2.load_text(&format!("{name}.hyd"), t)).0,
            None => 0.0,
        };
        let (t_flat, flat) = best(3, || flatten::flatten(&lib2, name));
        let mut flat = match flat {
            Ok(f) => f,
            Err(d) => {
                eprintln!(
                    "{}",
                    hydro_dsl::diagnostic::render_all(&d, &lib2.sources, false)
                );
                return;
            }
        };
        let (t_sort, sorted) = best(3, || analysis::analyse(&mut flat));
        let Ok(sorted) = sorted else { return };
        let (t_lower, tape) = best(3, || ir::lower(&flat, &sorted));
        let Ok(tape) = tape else { return };
        let (t_gen, code) = best(3, || codegen::rust_model(&tape, "Bench").to_string());
        let total = t_parse + t_flat + t_sort + t_lower + t_gen;
        let eqs = flat.equations.len();
        let interp = InterpretedModel::new(tape.clone());
        let unknowns = tape.n_states + tape.n_alg;
        let calls = calls_for(tape.ops.len(), unknowns);
        let (f_i, j_i) = eval_times(&interp, calls.min(2000));
        // With HYD_BENCH_DUMP=<dir>: the generated code (as hydro_model! emits
        // it), one file per model, for inspection (`rustc --emit=llvm-ir`).
        if let Ok(dir) = std::env::var("HYD_BENCH_DUMP") {
            let _ = std::fs::create_dir_all(&dir);
            let code =
                codegen::rust_source(&codegen::rust_model_in_parts(&tape, "Bench", part_size));
            let _ = std::fs::write(format!("{dir}/{}.rs", name.to_lowercase()), code);
            if let Some(t) = text {
                let _ = std::fs::write(format!("{dir}/{}.hyd", name.to_lowercase()), t);
            }
        }
        if std::env::var("HYD_BENCH_RUSTC").is_ok() {
            generated.push(Generated {
                name: name.clone(),
                parts: codegen::rust_source(&codegen::rust_model_in_parts(
                    &tape, "Bench", part_size,
                )),
                whole: codegen::rust_source(&codegen::rust_model_in_parts(
                    &tape,
                    "Bench",
                    usize::MAX,
                )),
                ops: tape.ops.len(),
                calls,
                f_i,
                j_i,
            });
        }
        println!(
            "{:<10} {:>6} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} us {:>9.2} us   ({} tape ops, {} KB of Rust)",
            name,
            eqs,
            tape.n_states,
            t_flat * 1e3,
            t_sort * 1e3,
            t_lower * 1e3,
            t_gen * 1e3,
            total * 1e3,
            total * 1e6 / eqs as f64,
            f_i * 1e6,
            j_i * 1e6,
            tape.ops.len(),
            code.len() / 1024
        );
    }
    let _ = lib;
    if !generated.is_empty() {
        rustc_times(&generated, part_size);
    }
    // Native against interpreted, same process, same states.
    println!("\nnative (hydro_model!) against interpreted, per call:");
    let mut lib3 = Library::new();
    lib3.load(&Library::builtin_dir());
    for name in ["Fig16", "Platform4"] {
        let Ok((interp, _)) = InterpretedModel::compile(&lib3, name) else {
            return;
        };
        let (fi, ji) = eval_times(&interp, 5000);
        let (fnat, jnat) = if name == "Fig16" {
            eval_times(&models::Fig16::default(), 5000)
        } else {
            eval_times(&models::Platform4::default(), 5000)
        };
        println!(
            "  {name:<10} f: native {:.3} us, interpreted {:.3} us (x{:.1});  Jacobian: native {:.3} us, interpreted {:.3} us (x{:.1})",
            fnat * 1e6,
            fi * 1e6,
            fi / fnat,
            jnat * 1e6,
            ji * 1e6,
            ji / jnat
        );
    }
}

/// Build each generated model as a crate and run it: rustc time and native
/// evaluation times.
/// A model's generated code, split and whole, and its interpreted times.
struct Generated {
    name: String,
    parts: String,
    whole: String,
    ops: usize,
    /// Calls per timing in the native binary.
    calls: usize,
    f_i: f64,
    j_i: f64,
}

fn rustc_times(generated: &[Generated], part_size: usize) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = root.canonicalize().unwrap_or(root);
    let work = std::env::temp_dir().join(format!("hydro-rustc-bench-{}", std::process::id()));
    let target = work.join("target");
    // `HYD_BENCH_RUSTC=parts` skips the one-function builds;
    // `HYD_BENCH_RUSTC_REPS=r` builds each crate r times (rewriting its
    // main.rs in between) and keeps the fastest, against a noisy machine.
    let parts_only = std::env::var("HYD_BENCH_RUSTC").is_ok_and(|v| v == "parts");
    let reps: usize = std::env::var("HYD_BENCH_RUSTC_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
        .max(1);
    let build = |dir: &std::path::Path| -> Option<f64> {
        let mut best = f64::INFINITY;
        for rep in 0..reps {
            if rep > 0 {
                // a new modification time: cargo rebuilds the crate alone
                let main = dir.join("src/main.rs");
                let text = std::fs::read(&main).ok()?;
                std::fs::write(&main, text).ok()?;
            }
            let t = Instant::now();
            let ok = std::process::Command::new("cargo")
                .args(["build", "--release", "--quiet"])
                .env("CARGO_TARGET_DIR", &target)
                .current_dir(dir)
                .status()
                .ok()?
                .success();
            if !ok {
                return None;
            }
            best = best.min(t.elapsed().as_secs_f64());
        }
        Some(best)
    };
    let make = |name: &str, code: &str, calls: usize| -> std::path::PathBuf {
        let dir = work.join(name.to_lowercase());
        let _ = std::fs::create_dir_all(dir.join("src"));
        let _ = std::fs::write(
            dir.join("Cargo.toml"),
            format!(
                "[package]\nname = \"bench-{}\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n[dependencies]\nhydro = {{ package = \"hydro-lib\", path = \"{}/hydro-lib\", default-features = false }}\n\n[workspace]\n",
                name.to_lowercase(),
                root.display()
            ),
        );
        let main = format!(
            "{code}\nfn main() {{\n    use hydro::Model;\n    let m = Bench::default();\n    let (n, na) = (m.n_states(), m.n_algebraic());\n    let mut x = vec![0.0; n];\n    let mut z = vec![0.0; na];\n    m.start(&mut x, &mut z);\n    for (i, v) in x.iter_mut().enumerate() {{ *v += 1e-3 * (i as f64 + 1.0); }}\n    let mut modes = vec![false; m.n_zero_crossings()];\n    m.initial_modes(0.1, &x, &z, &mut modes);\n    let (mut dx, mut res) = (vec![0.0; n], vec![0.0; na]);\n    let mut jac = vec![0.0; (n + na) * (n + na)];\n    let calls = {calls};\n    let mut best_f = f64::INFINITY;\n    let mut best_j = f64::INFINITY;\n    for _ in 0..5 {{\n        let t = std::time::Instant::now();\n        for _ in 0..calls {{ m.eval(0.1, std::hint::black_box(&x), &z, &modes, &mut dx, &mut res); std::hint::black_box(&dx); }}\n        best_f = best_f.min(t.elapsed().as_secs_f64() / calls as f64);\n        let t = std::time::Instant::now();\n        for _ in 0..calls {{ m.jacobian_dense(0.1, std::hint::black_box(&x), &z, &modes, &mut jac); std::hint::black_box(&jac); }}\n        best_j = best_j.min(t.elapsed().as_secs_f64() / calls as f64);\n    }}\n    println!(\"{{}} {{}}\", best_f, best_j);\n    // as a user crate does: the solver drives every entry point, so all of\n    // them are compiled (a main that only timed f and the Jacobian let rustc\n    // drop the outputs, the zero crossings and the initialization)\n    let opts = hydro::SimulationOptions {{ t_end: 1e-4, ..Default::default() }};\n    let steps = match hydro::simulate(&m, &opts) {{ Ok(r) => r.stats.steps, Err((_, r)) => r.stats.steps }};\n    std::hint::black_box(steps);\n}}\n"
        );
        let _ = std::fs::write(dir.join("src/main.rs"), main);
        dir
    };
    // The dependencies once, with the smallest model.
    let Some(first) = generated.first() else {
        return;
    };
    let warm = make(&format!("{}-warmup", first.name), &first.parts, first.calls);
    if build(&warm).is_none() {
        println!("\n(cargo build of the generated code failed: no rustc figures)");
        return;
    }
    // Native evaluation times (f, Jacobian) of the binary built in `dir`.
    let run = |name: &str| -> (f64, f64) {
        let bin = target
            .join("release")
            .join(format!("bench-{}", name.to_lowercase()));
        let out = std::process::Command::new(&bin).output().ok();
        let text = out
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        let mut it = text
            .split_whitespace()
            .filter_map(|v| v.parse::<f64>().ok());
        (it.next().unwrap_or(f64::NAN), it.next().unwrap_or(f64::NAN))
    };
    println!(
        "\nrustc (cargo build --release of the generated code alone), functions in parts of at most \
         {part_size} instructions against one function per entry point, and the native binaries:"
    );
    println!(
        "  {:<10} {:>7} {:>10} {:>10} {:>7} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "model",
        "ops",
        "rustc prt",
        "rustc one",
        "ratio",
        "us/op",
        "marginal",
        "f prt",
        "f one",
        "jac prt",
        "jac one"
    );
    // The marginal cost (extra time over extra instructions against the
    // model before it in the list) is the figure to read for linearity: the
    // total per instruction also carries the fixed cost of the crate (the
    // solver monomorphized for the model, the link).
    let mut prev: Option<(usize, f64)> = None;
    for g in generated {
        let split = format!("{}-parts", g.name);
        let one = format!("{}-one", g.name);
        let t_split = build(&make(&split, &g.parts, g.calls));
        let t_one = if parts_only {
            Some(f64::NAN)
        } else {
            build(&make(&one, &g.whole, g.calls))
        };
        let (Some(t_split), Some(t_one)) = (t_split, t_one) else {
            println!("  {:<10} build failed", g.name);
            continue;
        };
        let (f_s, j_s) = run(&split);
        let (f_o, j_o) = run(&one);
        let marginal = match prev {
            Some((ops, t)) if g.ops > ops => {
                format!("{:.1}", (t_split - t) * 1e6 / (g.ops - ops) as f64)
            }
            _ => "-".to_string(),
        };
        prev = Some((g.ops, t_split));
        println!(
            "  {:<10} {:>7} {:>8.2} s {:>8.2} s {:>7.2} {:>8.1} {:>8} {:>6.3} us {:>6.3} us {:>6.3} us {:>6.3} us   (interpreted: f {:.3} us, jac {:.3} us)",
            g.name,
            g.ops,
            t_split,
            t_one,
            t_split / t_one,
            t_split * 1e6 / g.ops as f64,
            marginal,
            f_s * 1e6,
            f_o * 1e6,
            j_s * 1e6,
            j_o * 1e6,
            g.f_i * 1e6,
            g.j_i * 1e6
        );
    }
    let _ = std::fs::remove_dir_all(&work);
}
