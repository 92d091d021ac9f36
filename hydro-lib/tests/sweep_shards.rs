//! Sharded sweeps: the parts of `hydro sweep --shard K/N`, joined by `hydro
//! merge`, are the one-machine table byte for byte, for grid and Monte Carlo
//! designs; parts of different sweeps, missing, repeated and unfinished
//! shards are refused; a killed shard resumes. The real-Slurm run of the same
//! is `scripts/slurm-test.sh`.
#![cfg(feature = "cli")]

mod common;
use common::{Out, MODEL};

use std::path::{Path, PathBuf};
use std::process::Command;

/// What `--shard auto` reads: cleared, so that the tests run the same
/// inside a cluster job.
const SHARD_VARS: [&str; 5] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_STEP",
    "JOB_COMPLETION_INDEX",
];

fn hydro() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hydro"));
    for v in SHARD_VARS {
        c.env_remove(v);
    }
    c
}

fn run(cmd: &mut Command) -> Out {
    cmd.output().expect("the hydro binary runs").into()
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("shards", name)
}

/// A sweep of Fig16 over 0.1 s with the `design` arguments.
fn sweep(design: &[&str]) -> Command {
    sweep_to("0.1", design)
}

/// A sweep of Fig16 over `t_end` seconds.
fn sweep_to(t_end: &str, design: &[&str]) -> Command {
    let mut c = hydro();
    c.args(["sweep", MODEL, "--model", "Fig16", "--t-end", t_end])
        .args(design)
        .args(["--metric", "max(abs(cylA.x - cylB.x))"])
        .args(["--metric", "final(cylA.x)"]);
    c
}

/// Run shard `k` of `n` into `dir/part-k.csv`.
fn shard(design: &[&str], dir: &Path, k: usize, n: usize) -> (PathBuf, Out) {
    let part = dir.join(format!("part-{k}.csv"));
    let o = run(sweep(design)
        .args(["--shard", &format!("{k}/{n}"), "--out"])
        .arg(&part));
    (part, o)
}

fn merge(parts: &[PathBuf]) -> Out {
    run(hydro().arg("merge").args(parts))
}

const GRID: &[&str] = &["--vary", "F_A=40e3:80e3:3", "--vary", "F_B=50e3:70e3:2"];
const MONTE_CARLO: &[&str] = &[
    "--sample",
    "F_A=uniform(40e3,80e3)",
    "--sample",
    "F_B=normal(60e3,5e3)",
    "--samples",
    "7",
    "--seed",
    "11",
];

fn sharded_equals_one_machine(name: &str, design: &[&str], n: usize) {
    let one = run(&mut sweep(design));
    assert_eq!(one.code, 0, "{}", one.stderr);
    let d = scratch(name);
    let mut parts: Vec<PathBuf> = (0..n)
        .map(|k| {
            let (p, o) = shard(design, &d, k, n);
            assert_eq!(o.code, 0, "{}", o.stderr);
            assert!(o.stdout.is_empty(), "a shard writes its part only");
            p
        })
        .collect();
    // every run is in exactly one part, and each part is a real part
    let rows: usize = parts
        .iter()
        .map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            assert!(text.starts_with("# hydro sweep part: shard="));
            text.lines().count() - 2
        })
        .sum();
    assert_eq!(rows, one.stdout.lines().count() - 1);
    // the order of the parts does not matter
    parts.reverse();
    let m = merge(&parts);
    assert_eq!(m.code, 0, "{}", m.stderr);
    assert_eq!(
        m.stdout, one.stdout,
        "the merged table is the one-machine table"
    );
}

#[test]
fn grid_in_shards_merges_to_the_one_machine_table() {
    sharded_equals_one_machine("grid", GRID, 4);
    // more shards than runs: the last one is empty and still a part
    sharded_equals_one_machine("grid-many", GRID, 8);
}

#[test]
fn monte_carlo_in_shards_merges_to_the_one_machine_table() {
    sharded_equals_one_machine("mc", MONTE_CARLO, 3);
}

#[test]
fn merge_refuses_mixed_missing_repeated_and_unfinished_shards() {
    let d = scratch("refuse");
    let parts: Vec<PathBuf> = (0..3)
        .map(|k| {
            let (p, o) = shard(MONTE_CARLO, &d, k, 3);
            assert_eq!(o.code, 0, "{}", o.stderr);
            p
        })
        .collect();
    // a part of another sweep: another seed
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let mut seed12 = MONTE_CARLO.to_vec();
    let last = seed12.len() - 1;
    seed12[last] = "12";
    let (foreign, o) = shard(&seed12, &other, 1, 3);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = merge(&[parts[0].clone(), foreign.clone(), parts[2].clone()]);
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("is a part of another sweep") && o.stderr.contains("other/part-1.csv"),
        "{}",
        o.stderr
    );
    assert!(o.stdout.is_empty());
    // another metric is another sweep too
    let (foreign, _) = {
        let p = other.join("metric.csv");
        let o = run(hydro()
            .args(["sweep", MODEL, "--model", "Fig16", "--t-end", "0.1"])
            .args(MONTE_CARLO)
            .args(["--metric", "max(abs(cylA.x - cylB.x))"])
            .args(["--metric", "final(cylB.x)"])
            .args(["--shard", "1/3", "--out"])
            .arg(&p));
        (p, o)
    };
    let o = merge(&[parts[0].clone(), foreign, parts[2].clone()]);
    assert!(o.stderr.contains("another sweep"), "{}", o.stderr);
    // a missing shard, named
    let o = merge(&[parts[0].clone(), parts[2].clone()]);
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("shards missing: 1/3"), "{}", o.stderr);
    // a repeated shard, named with both files
    let copy = d.join("copy-of-2.csv");
    std::fs::copy(&parts[2], &copy).unwrap();
    let o = merge(&[parts[0].clone(), parts[1].clone(), parts[2].clone(), copy]);
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("shard 2/3 is given twice") && o.stderr.contains("copy-of-2.csv"),
        "{}",
        o.stderr
    );
    // an unfinished shard: its last row lost
    let text = std::fs::read_to_string(&parts[1]).unwrap();
    let cut = text.trim_end_matches('\n').rfind('\n').unwrap() + 1;
    std::fs::write(&parts[1], &text[..cut]).unwrap();
    let o = merge(&parts);
    assert_eq!(o.code, 1);
    assert!(
        o.stderr
            .contains("(shard 1/3) is unfinished: it holds 1 of its 2 runs"),
        "{}",
        o.stderr
    );
    // not a part at all: a one-machine table
    let table = d.join("table.csv");
    std::fs::write(&table, run(&mut sweep(MONTE_CARLO)).stdout).unwrap();
    let o = merge(&[table]);
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("is not a part of a sharded sweep"),
        "{}",
        o.stderr
    );
    // a shard rerun on the part of another sweep refuses to touch it
    let o = shard(&seed12, &d, 0, 3).1;
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("holds a part of another sweep"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_killed_shard_resumes_with_the_runs_missing() {
    let design = [
        "--sample",
        "F_A=uniform(40e3,80e3)",
        "--samples",
        "120",
        "--seed",
        "5",
    ];
    let d = scratch("killed");
    let part = d.join("part-0.csv");
    let rows_in = |p: &Path| {
        std::fs::read_to_string(p)
            .map(|t| t.lines().count().saturating_sub(2))
            .unwrap_or(0)
    };
    let mut child = sweep_to("5", &design)
        .env("RAYON_NUM_THREADS", "1")
        .args(["--shard", "0/2", "--out"])
        .arg(&part)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("the hydro binary runs");
    let started = std::time::Instant::now();
    while rows_in(&part) < 3 && started.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // a second process on the same part is refused while the first runs
    let o = run(sweep_to("5", &design)
        .args(["--shard", "0/2", "--out"])
        .arg(&part));
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("another process is writing"),
        "{}",
        o.stderr
    );
    child.kill().expect("the shard is killed");
    let _ = child.wait();
    let before = rows_in(&part);
    assert!(
        (3..60).contains(&before),
        "the shard was killed after {before} of its 60 runs"
    );
    // a kill in the middle of a write leaves a row cut short
    let mut torn = std::fs::read(&part).unwrap();
    torn.extend_from_slice(b"118,7.3");
    std::fs::write(&part, torn).unwrap();

    let o = run(sweep_to("5", &design)
        .args(["--shard", "0/2", "--out"])
        .arg(&part));
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr.contains(&format!(
            "resuming shard 0/2 in `{}`: {before} of its 60 runs are done, {} to run",
            part.display(),
            60 - before
        )),
        "{}",
        o.stderr
    );
    // (the whole 5 s of Fig16, so that the shard still runs when the second
    // process comes)
    let other = d.join("part-1.csv");
    let o = run(sweep_to("5", &design)
        .args(["--shard", "1/2", "--out"])
        .arg(&other));
    assert_eq!(o.code, 0, "{}", o.stderr);
    let m = merge(&[part.clone(), other]);
    assert_eq!(m.code, 0, "{}", m.stderr);
    assert_eq!(m.stdout, run(&mut sweep_to("5", &design)).stdout);
    // a finished shard rerun does nothing
    let o = run(sweep_to("5", &design)
        .args(["--shard", "0/2", "--out"])
        .arg(&part));
    assert!(
        o.stderr.contains("60 of its 60 runs are done, 0 to run"),
        "{}",
        o.stderr
    );
}

#[test]
fn shard_auto_reads_slurm_and_kubernetes() {
    let d = scratch("auto");
    let auto = |envs: &[(&str, &str)], extra: &[&str], name: &str| {
        let p = d.join(name);
        let mut c = sweep(MONTE_CARLO);
        c.args(["--shard", "auto"]).args(extra).arg("--out").arg(&p);
        for (k, v) in envs {
            c.env(k, v);
        }
        (p, run(&mut c))
    };
    // a Slurm array --array=1-3
    let slurm: Vec<PathBuf> = (1..=3)
        .map(|id| {
            let id = id.to_string();
            let (p, o) = auto(
                &[
                    ("SLURM_ARRAY_TASK_ID", &id),
                    ("SLURM_ARRAY_TASK_COUNT", "3"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                ],
                &[],
                &format!("slurm-{id}.csv"),
            );
            assert_eq!(o.code, 0, "{}", o.stderr);
            p
        })
        .collect();
    let first = std::fs::read_to_string(&slurm[0]).unwrap();
    assert!(
        first.starts_with("# hydro sweep part: shard=0/3 runs=7 "),
        "{first}"
    );
    let one = run(&mut sweep(MONTE_CARLO)).stdout;
    assert_eq!(merge(&slurm).stdout, one);
    // a Kubernetes Indexed Job with 3 completions
    let k8s: Vec<PathBuf> = (0..3)
        .map(|k| {
            let k = k.to_string();
            let (p, o) = auto(
                &[("JOB_COMPLETION_INDEX", &k)],
                &["--shards", "3"],
                &format!("k8s-{k}.csv"),
            );
            assert_eq!(o.code, 0, "{}", o.stderr);
            p
        })
        .collect();
    assert_eq!(merge(&k8s).stdout, one);
    // the errors
    let (_, o) = auto(&[], &[], "none.csv");
    assert_eq!(o.code, 1);
    assert!(
        o.stderr.contains("neither a Slurm job array"),
        "{}",
        o.stderr
    );
    let (_, o) = auto(&[("JOB_COMPLETION_INDEX", "1")], &[], "k.csv");
    assert!(o.stderr.contains("give `--shards N`"), "{}", o.stderr);
    let o = run(sweep(MONTE_CARLO).args(["--shard", "1/3"]));
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains("give `--out FILE`"), "{}", o.stderr);
    let o = run(sweep(MONTE_CARLO).args(["--shard", "3/3", "--out", "x.csv"]));
    assert!(o.stderr.contains("expected K/N"), "{}", o.stderr);
}

/// The command of a container in a manifest of `examples/kubernetes/`: the
/// folded text from the line that starts `hydro` to the end of the block.
fn manifest_command(file: &str) -> String {
    let path = format!(
        "{}/../examples/kubernetes/{file}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("the manifest exists");
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let start = lines
        .iter()
        .position(|l| l.starts_with("hydro ") || l.starts_with("- hydro "))
        .expect("the manifest runs hydro");
    let mut cmd: Vec<&str> = Vec::new();
    for l in &lines[start..] {
        if l.is_empty() || l.ends_with(':') {
            break;
        }
        cmd.push(l.trim_start_matches("- "));
    }
    cmd.join(" ")
}

#[test]
fn the_kubernetes_manifests_commands_run_and_merge() {
    let d = scratch("k8s");
    let bin = Path::new(env!("CARGO_BIN_EXE_hydro")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let local = |cmd: String| {
        assert!(cmd.contains("/results"), "{cmd}");
        cmd.replace("/opt/hydro/models/lifting_system.hyd", MODEL)
            .replace("--samples 1000", "--samples 6 --t-end 0.05")
            .replace("/results", d.to_str().unwrap())
    };
    let sh = || {
        let mut c = Command::new("sh");
        for v in SHARD_VARS {
            c.env_remove(v);
        }
        c.env("PATH", &path);
        c
    };
    let sweep = local(manifest_command("sweep-job.yaml"));
    assert!(sweep.contains("--shard auto --shards 4"), "{sweep}");
    assert!(sweep.contains("--samples 6 --t-end 0.05"), "{sweep}");
    assert!(sweep.contains(MODEL), "{sweep}");
    for k in 0..4 {
        let o = run(sh()
            .args(["-c", &sweep])
            .env("JOB_COMPLETION_INDEX", k.to_string()));
        assert_eq!(o.code, 0, "{sweep}\n{}", o.stderr);
    }
    let merge = local(manifest_command("merge-job.yaml"));
    let o = run(sh().args(["-c", &merge]));
    assert_eq!(o.code, 0, "{merge}\n{}", o.stderr);
    // the one-machine sweep: the same command without the shard
    let cut = sweep.find("--shard auto").unwrap();
    let one = run(sh().args(["-c", &sweep[..cut]]));
    assert_eq!(one.code, 0, "{}", one.stderr);
    assert_eq!(
        std::fs::read_to_string(d.join("sweep.csv")).unwrap(),
        one.stdout
    );
}

#[test]
fn the_fingerprint_sees_options_parameter_values_and_sources() {
    let d = scratch("fingerprint");
    let part = |name: &str, extra: &[&str], model: &str| {
        let p = d.join(name);
        let o = run(hydro()
            .args(["sweep", model, "--model", "Fig16", "--t-end", "0.1"])
            .args(MONTE_CARLO)
            .args(["--metric", "max(abs(cylA.x - cylB.x))"])
            .args(extra)
            .args(["--shard", "1/2", "--out"])
            .arg(&p));
        assert_eq!(o.code, 0, "{}", o.stderr);
        p
    };
    let (zero, o) = {
        let p = d.join("zero.csv");
        let o = run(hydro()
            .args(["sweep", MODEL, "--model", "Fig16", "--t-end", "0.1"])
            .args(MONTE_CARLO)
            .args(["--metric", "max(abs(cylA.x - cylB.x))"])
            .args(["--set", "cylA.alpha=2500", "--shard", "0/2", "--out"])
            .arg(&p));
        (p, o)
    };
    assert_eq!(o.code, 0, "{}", o.stderr);
    // the same value spelled otherwise is the same sweep
    let same = part("same.csv", &["--set", "cylA.alpha=2.5e3"], MODEL);
    let m = merge(&[zero.clone(), same]);
    assert_eq!(m.code, 0, "{}", m.stderr);
    // another value, other options, an edited model file: other sweeps
    let edited = d.join("lifting_system.hyd");
    let mut text = std::fs::read_to_string(MODEL).unwrap();
    text.push_str("\n// edited\n");
    std::fs::write(&edited, text).unwrap();
    for other in [
        part("value.csv", &["--set", "cylA.alpha=2600"], MODEL),
        part(
            "rtol.csv",
            &["--set", "cylA.alpha=2500", "--rtol", "1e-5"],
            MODEL,
        ),
        part(
            "file.csv",
            &["--set", "cylA.alpha=2500"],
            edited.to_str().unwrap(),
        ),
    ] {
        let m = merge(&[zero.clone(), other.clone()]);
        assert_eq!(m.code, 1, "{}", other.display());
        assert!(m.stderr.contains("another sweep"), "{}", m.stderr);
    }
    // parts of one sweep split two ways
    let (third, o) = shard(MONTE_CARLO, &d, 1, 3);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let (half, o) = shard(MONTE_CARLO, &d.join("halves"), 0, 2);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let m = merge(&[half, third]);
    assert!(
        m.stderr.contains("is shard 1/3 and") && m.stderr.contains("shard 0/2"),
        "{}",
        m.stderr
    );
}

#[test]
fn torn_headers_and_fused_rows() {
    let d = scratch("torn");
    // killed while its first line was written: the shard starts afresh
    let part = d.join("part-0.csv");
    std::fs::write(&part, "# hydro sweep pa").unwrap();
    let (p, o) = shard(MONTE_CARLO, &d, 0, 2);
    assert_eq!(p, part);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(!o.stderr.contains("resuming"), "{}", o.stderr);
    let (q, o) = shard(MONTE_CARLO, &d, 1, 2);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        merge(&[p.clone(), q.clone()]).stdout,
        run(&mut sweep(MONTE_CARLO)).stdout
    );
    // a row cut short that another row's bytes completed, inside the file
    let text = std::fs::read_to_string(&p).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let fused = format!(
        "{}\n{}\n{}{}\n{}\n",
        lines[0],
        lines[1],
        &lines[2][..6],
        lines[3],
        lines[4]
    );
    std::fs::write(&p, fused).unwrap();
    let m = merge(&[p.clone(), q.clone()]);
    assert_eq!(m.code, 1);
    assert!(
        m.stderr.contains("line 3: not a row of this table"),
        "{}",
        m.stderr
    );
}

#[test]
fn failure_messages_do_not_depend_on_where_the_model_was_given_from() {
    // some draws of the dead volume fall below its minimum: failed runs,
    // whose messages name the model file's line
    let design = [
        "--sample",
        "Vz=normal(1.5e-3,2e-3)",
        "--samples",
        "6",
        "--seed",
        "3",
    ];
    let d = scratch("paths");
    let one = run(&mut sweep(&design));
    assert_eq!(one.code, 0, "{}", one.stderr);
    assert!(one.stdout.contains(",failed,"), "{}", one.stdout);
    let models = Path::new(MODEL).parent().unwrap();
    let mut parts = Vec::new();
    for (k, (dir, file)) in [
        (models.to_path_buf(), "lifting_system.hyd".to_string()),
        (models.join("Hydro"), "../lifting_system.hyd".to_string()),
    ]
    .into_iter()
    .enumerate()
    {
        let p = d.join(format!("part-{k}.csv"));
        let o = run(hydro()
            .current_dir(dir)
            .args(["sweep", &file, "--model", "Fig16", "--t-end", "0.1"])
            .args(design)
            .args(["--metric", "max(abs(cylA.x - cylB.x))"])
            .args(["--metric", "final(cylA.x)"])
            .args(["--shard", &format!("{k}/2"), "--out"])
            .arg(&p));
        assert_eq!(o.code, 0, "{}", o.stderr);
        parts.push(p);
    }
    let m = merge(&parts);
    assert_eq!(m.code, 0, "{}", m.stderr);
    assert_eq!(m.stdout, one.stdout);
}
