//! What the end-to-end tests of the `hydro` binary share.
#![allow(dead_code)]

use std::path::PathBuf;

/// The outcome of one command.
pub struct Out {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl From<std::process::Output> for Out {
    fn from(o: std::process::Output) -> Out {
        Out {
            code: o.status.code().unwrap_or(-1),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
}

/// The repository's lifting system.
pub const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/lifting_system.hyd");

/// A fresh scratch directory `hydro-<group>-<pid>-<name>` for one test.
pub fn scratch(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hydro-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}
