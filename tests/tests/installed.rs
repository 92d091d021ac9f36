//! `cargo install` gives a `hydro` that works with no checkout on the
//! machine: the sources are copied to a temporary directory, the binary is
//! installed from the copy, the copy is deleted, and the README's quick
//! start runs from another directory, with the built-in library embedded
//! in the binary and the system model given as a file of the user's.

use std::path::{Path, PathBuf};
use std::process::Command;

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("a directory");
    for e in std::fs::read_dir(from)
        .expect("a source directory")
        .flatten()
    {
        let p = e.path();
        let name = e.file_name();
        if name == "target" || name == ".git" {
            continue;
        }
        if p.is_dir() {
            copy_tree(&p, &to.join(&name));
        } else {
            std::fs::copy(&p, to.join(&name)).expect("a copy");
        }
    }
}

#[test]
fn an_installed_binary_runs_the_quick_start_without_the_sources() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let work = std::env::temp_dir().join(format!("hydro-installed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    let src = work.join("src");
    for d in ["hydro-dsl", "hydro-macros", "hydro-lib", "models", "tests"] {
        copy_tree(&repo.join(d), &src.join(d));
    }
    for f in ["Cargo.toml", "Cargo.lock"] {
        std::fs::copy(repo.join(f), src.join(f)).expect("a copy");
    }
    // the user's model file, outside the sources
    let user = work.join("user");
    std::fs::create_dir_all(&user).expect("a directory");
    std::fs::copy(
        repo.join("models/lifting_system.hyd"),
        user.join("lifting_system.hyd"),
    )
    .expect("a copy");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = work.join("root");
    let status = Command::new(&cargo)
        .args(["install", "--quiet", "--locked", "--path"])
        .arg(src.join("hydro-lib"))
        .arg("--root")
        .arg(&root)
        .env("CARGO_TARGET_DIR", work.join("target"))
        .status()
        .expect("cargo runs");
    assert!(status.success(), "cargo install failed");
    std::fs::remove_dir_all(&src).expect("the sources deleted");
    std::fs::remove_dir_all(work.join("target")).expect("the build deleted");
    let hydro = root.join("bin").join("hydro");
    let out = Command::new(&hydro)
        .current_dir(&user)
        .args([
            "simulate",
            "lifting_system.hyd",
            "--model",
            "Fig16",
            "--vars",
            "cylA.x,cylB.x",
            "--stats",
        ])
        .env_remove("HYDRO_PATH")
        .output()
        .expect("the installed hydro runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last: Vec<f64> = stdout
        .lines()
        .last()
        .expect("rows")
        .split(',')
        .map(|x| x.parse().expect("a number"))
        .collect();
    // Fig16 at t = 5 s (docs/library/LiftingSystem.md): 0.20742, 0.20469 m
    assert_eq!(last[0], 5.0);
    assert!((last[1] - 0.20742).abs() < 1e-4, "{last:?}");
    assert!((last[2] - 0.20469).abs() < 1e-4, "{last:?}");
    // and a model of the user's that uses the library alone
    std::fs::write(
        user.join("rig.hyd"),
        "model Rig\n  Hydro.Sources.FlowSource source;\n  Hydro.Blocks.Constant q(k = 1e-5);\n  \
         Hydro.Volumes.Volume v(V = 1.5e-3, B = 1.2e9);\nequation\n  connect(q.y, source.q_in);\n  \
         connect(source.port, v.port);\nend Rig;\n",
    )
    .expect("a model file");
    let out = Command::new(&hydro)
        .current_dir(&user)
        .args([
            "simulate", "rig.hyd", "--model", "Rig", "--t-end", "1", "--dt", "1", "--vars", "v.p",
        ])
        .output()
        .expect("the installed hydro runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    // B Q t / V = 1.2e9 * 1e-5 / 1.5e-3 = 8e6 Pa at 1 s
    let p: f64 = stdout
        .lines()
        .last()
        .and_then(|l| l.split(',').nth(1))
        .and_then(|x| x.parse().ok())
        .expect("a number");
    assert!((p - 8e6).abs() < 1.0, "{p}");
    let _ = std::fs::remove_dir_all(&work);
}
