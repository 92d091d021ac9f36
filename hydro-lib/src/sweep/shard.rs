//! Shards of a sweep: which runs shard K of N does, which shard a cluster task
//! is (`--shard auto`), and the fingerprint that tells the parts of one sweep
//! from those of another.
//!
//! Shard K of N does the runs k with k mod N = K (round robin, so that runs
//! that cost alike, the neighbours of a grid, spread over the shards). A run's
//! parameter values depend only on the design and the run number, so a
//! shard's rows are exactly the rows of the one-machine sweep.

use sha2::{Digest, Sha256};

/// Shard `index` of `count` (0 ≤ index < count).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Whether run `k` belongs to this shard.
    pub fn has(&self, k: usize) -> bool {
        k % self.count == self.index
    }

    /// The runs of this shard among `total`.
    pub fn runs(&self, total: usize) -> impl Iterator<Item = usize> {
        (self.index..total).step_by(self.count)
    }

    /// How many of `total` runs this shard does.
    pub fn len(&self, total: usize) -> usize {
        total.saturating_sub(self.index).div_ceil(self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The most shards a sweep may have (as many as its runs may be).
pub const MAX_SHARDS: usize = 1_000_000;

/// Parse `K/N` (0 ≤ K < N ≤ [`MAX_SHARDS`]).
pub fn parse(s: &str) -> Result<Shard, String> {
    let usage = || {
        format!(
            "`--shard {s}`: expected K/N with 0 <= K < N (shard K of N, counted from 0), or `auto`"
        )
    };
    let (k, n) = s.split_once('/').ok_or_else(usage)?;
    let k: usize = k.trim().parse().map_err(|_| usage())?;
    let n: usize = n.trim().parse().map_err(|_| usage())?;
    if n == 0 || k >= n {
        return Err(usage());
    }
    if n > MAX_SHARDS {
        return Err(format!("`--shard {s}`: at most {MAX_SHARDS} shards"));
    }
    Ok(Shard { index: k, count: n })
}

/// The shard of `--shard SPEC` (`K/N` or `auto`), with `--shards` for
/// Kubernetes and `env` to read the environment.
///
/// `auto` reads Slurm's job array (`SLURM_ARRAY_TASK_ID`,
/// `SLURM_ARRAY_TASK_COUNT`, and `SLURM_ARRAY_TASK_MIN`/`_STEP` for arrays
/// such as `--array=1-8` or `0-30:10`), else a Kubernetes Indexed Job's
/// `JOB_COMPLETION_INDEX` with the count from `--shards`.
pub fn resolve(
    spec: &str,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Shard, String> {
    if spec.trim() != "auto" {
        let s = parse(spec)?;
        if let Some(n) = shards.filter(|&n| n != s.count) {
            return Err(format!(
                "`--shard {spec}` and `--shards {n}` disagree on the number of shards"
            ));
        }
        return Ok(s);
    }
    let number =
        |var: &str| -> Result<Option<usize>, String> {
            match env(var) {
                None => Ok(None),
                Some(v) => v.trim().parse().map(Some).map_err(|_| {
                    format!("`--shard auto`: {var}=`{v}` is not a non-negative integer")
                }),
            }
        };
    if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
        let Some(count) = number("SLURM_ARRAY_TASK_COUNT")?.filter(|&n| n > 0 && n <= MAX_SHARDS)
        else {
            return Err("`--shard auto`: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (Slurm sets both in a job array)".into());
        };
        let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let offset = id.checked_sub(min).filter(|d| d % step == 0);
        let index = offset.map(|d| d / step).filter(|&k| k < count);
        let Some(index) = index else {
            return Err(format!(
                "`--shard auto`: the array task {id} is not one of {count} evenly spaced tasks from {min} in steps of {step}; \
                 give the array as a range (`--array=0-{}`), or the shard as `--shard K/N`",
                count - 1
            ));
        };
        if let Some(n) = shards.filter(|&n| n != count) {
            return Err(format!(
                "`--shard auto`: the Slurm array has {count} tasks but `--shards {n}` was given"
            ));
        }
        return Ok(Shard { index, count });
    }
    if let Some(index) = number("JOB_COMPLETION_INDEX")? {
        let Some(count) = shards else {
            return Err("`--shard auto`: JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job) but not the number of shards: give `--shards N`, the Job's `completions`".into());
        };
        if count == 0 || index >= count || count > MAX_SHARDS {
            return Err(format!(
                "`--shard auto`: JOB_COMPLETION_INDEX={index} is not below `--shards {count}`"
            ));
        }
        return Ok(Shard { index, count });
    }
    Err("`--shard auto`: neither a Slurm job array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) \
         nor a Kubernetes Indexed Job (JOB_COMPLETION_INDEX) is in the environment; give `--shard K/N`"
        .into())
}

/// A SHA-256 fingerprint built from labelled items, in order.
#[derive(Default)]
pub struct Fingerprint(Sha256);

impl Fingerprint {
    pub fn new() -> Fingerprint {
        let mut f = Fingerprint(Sha256::new());
        f.add("hydro sweep", env!("CARGO_PKG_VERSION").as_bytes());
        f
    }

    /// Add one item; the label and length keep items from running together.
    pub fn add(&mut self, label: &str, bytes: &[u8]) {
        self.0.update((label.len() as u64).to_le_bytes());
        self.0.update(label.as_bytes());
        self.0.update((bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
    }

    /// The fingerprint as 64 hexadecimal digits.
    pub fn hex(self) -> String {
        self.0
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shards_partition_the_runs() {
        let total = 10;
        let mut seen = vec![0; total];
        for index in 0..3 {
            let s = Shard { index, count: 3 };
            for k in s.runs(total) {
                assert!(s.has(k));
                seen[k] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
        assert_eq!(Shard { index: 0, count: 3 }.len(10), 4);
        assert_eq!(Shard { index: 2, count: 3 }.len(10), 3);
        assert_eq!(Shard { index: 4, count: 8 }.len(3), 0);
    }

    #[test]
    fn explicit_shards() {
        assert_eq!(parse("2/4"), Ok(Shard { index: 2, count: 4 }));
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(parse(bad).unwrap_err().contains("expected K/N"), "{bad}");
        }
        let none = env(&[]);
        assert!(resolve("1/4", Some(3), &none)
            .unwrap_err()
            .contains("disagree"));
    }

    #[test]
    fn auto_from_slurm_and_kubernetes() {
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            resolve("auto", None, &slurm),
            Ok(Shard { index: 3, count: 4 })
        );
        // --array=1-8
        let one_based = env(&[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        assert_eq!(
            resolve("auto", None, &one_based),
            Ok(Shard { index: 0, count: 8 })
        );
        // --array=0-30:10
        let stepped = env(&[
            ("SLURM_ARRAY_TASK_ID", "20"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "10"),
        ]);
        assert_eq!(
            resolve("auto", None, &stepped),
            Ok(Shard { index: 2, count: 4 })
        );
        // --array=0,5,7: not evenly spaced
        let ragged = env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ]);
        assert!(resolve("auto", None, &ragged)
            .unwrap_err()
            .contains("evenly spaced"));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "5")]);
        assert_eq!(
            resolve("auto", Some(8), &k8s),
            Ok(Shard { index: 5, count: 8 })
        );
        assert!(resolve("auto", None, &k8s)
            .unwrap_err()
            .contains("--shards N"));
        assert!(resolve("auto", Some(5), &k8s)
            .unwrap_err()
            .contains("not below"));
        assert!(resolve("auto", None, &env(&[]))
            .unwrap_err()
            .contains("neither a Slurm job array"));
    }

    #[test]
    fn fingerprints_tell_items_apart() {
        let of = |items: &[(&str, &str)]| {
            let mut f = Fingerprint::new();
            for (l, b) in items {
                f.add(l, b.as_bytes());
            }
            f.hex()
        };
        let a = of(&[("model", "Fig16"), ("set", "F_A=1")]);
        assert_eq!(a.len(), 64);
        assert_eq!(a, of(&[("model", "Fig16"), ("set", "F_A=1")]));
        assert_ne!(a, of(&[("model", "Fig16"), ("set", "F_A=2")]));
        assert_ne!(a, of(&[("model", "Fig16se"), ("t", "F_A=1")]));
    }
}
