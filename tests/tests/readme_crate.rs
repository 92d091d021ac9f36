//! The README's minimal user crate compiles as written and runs: its
//! `Cargo.toml` dependency lines, `decay.hyd` and `src/main.rs` are taken
//! from README.md, put in a scratch crate (the dependency's path pointed at
//! this repository's hydro-lib), built with cargo, and its printed x(1) is
//! checked against the closed form e^(-1/tau) for the tau it sets.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The first fenced code block after the line `marker` in `text`.
fn block_after<'a>(text: &'a str, marker: &str) -> &'a str {
    let at = text
        .find(marker)
        .unwrap_or_else(|| panic!("README has no `{marker}`"));
    let rest = &text[at..];
    let open = rest.find("```").expect("a code block follows");
    let body = &rest[open..];
    let start = body.find('\n').expect("fence line") + 1;
    let end = body[start..].find("```").expect("closing fence");
    &body[start..start + end]
}

#[test]
fn the_readme_user_crate_compiles_as_written_and_runs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = root.canonicalize().unwrap_or(root);
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let section = &readme[readme
        .find("## Embedding a model in your crate")
        .expect("the embedding section")..];
    let deps = block_after(section, "`Cargo.toml`:");
    let hyd = block_after(section, "`decay.hyd` beside it:");
    let main = block_after(section, "`src/main.rs`:");
    assert!(
        deps.contains("path = \"../hydro/hydro-lib\""),
        "the README's dependency line changed: {deps}"
    );
    let deps = deps.replace(
        "../hydro/hydro-lib",
        &root.join("hydro-lib").display().to_string(),
    );
    let dir = std::env::temp_dir().join(format!("hydro-readme-crate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("src")).expect("scratch crate");
    std::fs::write(
        dir.join("Cargo.toml"),
        format!(
            "[package]\nname = \"readme-user\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n{deps}\n[workspace]\n"
        ),
    )
    .expect("write");
    std::fs::write(dir.join("decay.hyd"), hyd).expect("write");
    std::fs::write(dir.join("src/main.rs"), main).expect("write");
    // The workspace's lock file: the same dependency versions, no new
    // downloads (so the build can run offline).
    std::fs::copy(root.join("Cargo.lock"), dir.join("Cargo.lock")).expect("Cargo.lock");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let target: PathBuf = root.join("target/readme-crate");
    let build = |offline: bool| {
        let mut c = Command::new(&cargo);
        c.args(["run", "--quiet"])
            .env("CARGO_TARGET_DIR", &target)
            .env_remove("HYDRO_PATH")
            .env_remove("RUSTFLAGS")
            .current_dir(&dir);
        if offline {
            c.arg("--offline");
        }
        c.output().expect("cargo runs")
    };
    let mut out = build(true);
    if !out.status.success() {
        out = build(false);
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the README crate does not build or run:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // `model.set("tau", 0.25)`: x(1) = e^(-4)
    let tau = 0.25;
    assert!(main.contains("model.set(\"tau\", 0.25)"), "{main}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("x(1) = "))
        .unwrap_or_else(|| panic!("no x(1) line in {stdout}"));
    let x: f64 = line["x(1) = ".len()..]
        .split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    let exact = (-1.0f64 / tau).exp();
    assert!((x - exact).abs() < 1e-5, "x(1) = {x}, exact {exact}");
    assert!(stdout.contains("1 states"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
