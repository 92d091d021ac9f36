//! `hydro sweep`: parameter studies and Monte Carlo runs, in parallel,
//! deterministic for a given seed whatever the thread count; sharded over
//! the tasks of a cluster job and merged (`shard`, `part`). Shared by the
//! `hydro` command line (interpreted models) and `hydro-native` (compiled).

pub mod metric;
pub mod part;
pub mod shard;
mod study;

pub use study::{run_study, Subject, SweepOpts};

use crate::Model;
use rayon::prelude::*;

use metric::Metric;

/// How one parameter varies.
#[derive(Clone, Debug)]
pub enum Spec {
    /// `NAME=START:STOP:N`, N equally spaced values
    Grid { start: f64, stop: f64, n: usize },
    /// `NAME=uniform(A,B)`
    Uniform(f64, f64),
    /// `NAME=normal(MEAN,SD)`
    Normal(f64, f64),
}

fn num(s: &str, what: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("{what}: `{}` is not a number", s.trim()))
}

/// Parse `NAME=START:STOP:N`.
pub fn parse_vary(s: &str) -> Result<(String, Spec), String> {
    let what = format!("`--vary {s}`");
    let (name, rest) = s.split_once('=').ok_or_else(|| {
        format!("{what}: expected NAME=START:STOP:N, for example --vary F_A=40e3:80e3:5")
    })?;
    let parts: Vec<&str> = rest.split(':').collect();
    let [a, b, n] = parts.as_slice() else {
        return Err(format!(
            "{what}: expected NAME=START:STOP:N, for example --vary F_A=40e3:80e3:5"
        ));
    };
    let n: usize = n
        .trim()
        .parse()
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| format!("{what}: the count `{}` is not a positive integer", n.trim()))?;
    Ok((
        name.trim().to_string(),
        Spec::Grid {
            start: num(a, &what)?,
            stop: num(b, &what)?,
            n,
        },
    ))
}

/// Parse `NAME=uniform(A,B)` or `NAME=normal(MEAN,SD)`.
pub fn parse_sample(s: &str) -> Result<(String, Spec), String> {
    let what = format!("`--sample {s}`");
    let usage = format!("{what}: expected NAME=uniform(A,B) or NAME=normal(MEAN,SD)");
    let (name, rest) = s.split_once('=').ok_or_else(|| usage.clone())?;
    let rest = rest.trim();
    let (dist, args) = rest.split_once('(').ok_or_else(|| usage.clone())?;
    let args = args.strip_suffix(')').ok_or_else(|| usage.clone())?;
    let (a, b) = args.split_once(',').ok_or_else(|| usage.clone())?;
    let (a, b) = (num(a, &what)?, num(b, &what)?);
    let spec = match dist.trim() {
        "uniform" => Spec::Uniform(a, b),
        "normal" => Spec::Normal(a, b),
        _ => return Err(usage),
    };
    Ok((name.trim().to_string(), spec))
}

/// splitmix64: a small, well-mixed generator; one stream per run.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The random stream of run `index` for `seed`: independent of the order in
/// which runs execute.
fn stream(seed: u64, index: usize) -> SplitMix {
    let mut s = SplitMix(seed);
    let a = s.next_u64();
    let mut t = SplitMix(a ^ (index as u64).wrapping_mul(0xD605_BBB5_8C8A_BD2F));
    t.next_u64();
    t
}

/// The parameter values of every run: the full grid (first `--vary` slowest),
/// or `samples` random draws.
pub fn design(specs: &[(usize, Spec)], samples: usize, seed: u64) -> Vec<Vec<f64>> {
    let random = specs.iter().any(|(_, s)| !matches!(s, Spec::Grid { .. }));
    if random {
        (0..samples)
            .map(|i| {
                let mut r = stream(seed, i);
                specs
                    .iter()
                    .map(|(_, s)| match *s {
                        Spec::Uniform(a, b) => a + (b - a) * r.unit(),
                        Spec::Normal(m, sd) => {
                            // Box–Muller
                            let u1 = 1.0 - r.unit();
                            let u2 = r.unit();
                            m + sd * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
                        }
                        Spec::Grid { start, .. } => start,
                    })
                    .collect()
            })
            .collect()
    } else {
        let mut rows: Vec<Vec<f64>> = vec![Vec::new()];
        for (_, s) in specs {
            let Spec::Grid { start, stop, n } = *s else {
                continue;
            };
            let values: Vec<f64> = (0..n)
                .map(|k| {
                    if n == 1 {
                        start
                    } else if k == n - 1 {
                        stop
                    } else {
                        start + (stop - start) * k as f64 / (n - 1) as f64
                    }
                })
                .collect();
            rows = rows
                .into_iter()
                .flat_map(|r| {
                    values.iter().map(move |&v| {
                        let mut r = r.clone();
                        r.push(v);
                        r
                    })
                })
                .collect();
        }
        rows
    }
}

/// The outcome of one run.
pub struct RunResult {
    pub values: Vec<f64>,
    pub metrics: Result<Vec<f64>, String>,
}

/// What every run of a sweep shares.
pub struct RunSpec<'a> {
    pub opts: &'a crate::SimulationOptions,
    pub metrics: &'a [Metric],
    /// Directory prefixes cut from the locations in failure messages.
    pub dirs: &'a [String],
}

/// Run the design points `runs` (run number, parameter values) in parallel,
/// each on a model from `make` with `params` set to the values; `done` sees
/// each result as it finishes. Once `stop` says so, no more runs start.
/// Results come back in the order of `runs`.
pub fn run_all<M: Model>(
    make: &(dyn Fn() -> M + Sync),
    params: &[usize],
    runs: Vec<(usize, Vec<f64>)>,
    spec: &RunSpec,
    stop: &(dyn Fn() -> bool + Sync),
    done: &(dyn Fn(usize, &RunResult) + Sync),
) -> Vec<(usize, RunResult)> {
    runs.into_par_iter()
        .filter(|_| !stop())
        .map(|(k, values)| {
            let mut model = make();
            for (&i, &v) in params.iter().zip(&values) {
                model.set_parameter(i, v);
            }
            let metrics = match crate::simulate(&model, spec.opts) {
                Ok(traj) => Ok(spec.metrics.iter().map(|m| m.value(&traj)).collect()),
                Err((e, _)) => Err(study::relative_locations(&e.to_string(), spec.dirs)),
            };
            let r = RunResult { values, metrics };
            done(k, &r);
            (k, r)
        })
        .collect()
}

/// A CSV field, quoted when needed.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_string()
    }
}

/// The table's header line: `run,<parameters>,<metrics>,status,message`.
pub fn columns(names: &[String], metrics: &[Metric]) -> String {
    let mut text = String::from("run");
    for n in names {
        text.push(',');
        text.push_str(&field(n));
    }
    for m in metrics {
        text.push(',');
        text.push_str(&field(&m.text));
    }
    text.push_str(",status,message\n");
    text
}

/// The table's line of run `k`, with its newline.
pub fn row(k: usize, r: &RunResult, n_metrics: usize) -> String {
    let mut text = k.to_string();
    for v in &r.values {
        text.push_str(&format!(",{v:e}"));
    }
    match &r.metrics {
        Ok(ms) => {
            for v in ms {
                text.push_str(&format!(",{v:e}"));
            }
            text.push_str(",ok,\n");
        }
        Err(msg) => {
            for _ in 0..n_metrics {
                text.push(',');
            }
            text.push_str(&format!(",failed,{}\n", field(msg)));
        }
    }
    text
}

/// The table of a whole sweep: header, then one row per run in run order.
pub fn table(names: &[String], metrics: &[Metric], results: &[(usize, RunResult)]) -> String {
    let mut text = columns(names, metrics);
    for (k, r) in results {
        text.push_str(&row(*k, r, metrics.len()));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_a_full_factorial_first_slowest() {
        let specs = vec![
            (0, parse_vary("a=0:1:3").unwrap().1),
            (1, parse_vary("b=10:20:2").unwrap().1),
        ];
        let d = design(&specs, 0, 0);
        assert_eq!(
            d,
            vec![
                vec![0.0, 10.0],
                vec![0.0, 20.0],
                vec![0.5, 10.0],
                vec![0.5, 20.0],
                vec![1.0, 10.0],
                vec![1.0, 20.0]
            ]
        );
    }

    #[test]
    fn draws_depend_on_seed_and_index_only() {
        let specs = vec![(0, parse_sample("a=uniform(2, 3)").unwrap().1)];
        let d = design(&specs, 50, 9);
        assert_eq!(d, design(&specs, 50, 9));
        assert_ne!(d, design(&specs, 50, 10));
        assert!(d.iter().all(|r| (2.0..3.0).contains(&r[0])));
        // a longer study starts with the same runs
        assert_eq!(&design(&specs, 80, 9)[..50], &d[..]);
        let mean = d.iter().map(|r| r[0]).sum::<f64>() / 50.0;
        assert!((mean - 2.5).abs() < 0.1, "{mean}");
    }

    #[test]
    fn bad_specs() {
        assert!(parse_vary("a=1:2").is_err());
        assert!(parse_vary("a=1:2:0").is_err());
        assert!(parse_sample("a=gauss(1,2)").is_err());
        assert!(parse_sample("a=uniform(1)").is_err());
        assert!(field("a,b") == "\"a,b\"");
    }
}
