//! The part file of one shard, and `hydro merge`.
//!
//! A part is the shard's rows of the sweep table, written one by one as the
//! runs finish, after two lines: a comment that names the shard, the number
//! of runs of the whole sweep and its fingerprint, and the table's header.
//!
//! ```text
//! # hydro sweep part: shard=1/4 runs=1000 fingerprint=9f2c…
//! run,F_A,max(abs(cylA.x - cylB.x)),status,message
//! 5,6.1e4,2.3e-3,ok,
//! 1,4.9e4,2.2e-3,ok,
//! ```
//!
//! Rows are in the order the runs finished. A shard killed while writing
//! leaves at most its last row cut short; a rerun drops that piece and does
//! only the runs not yet in the file. `merge` puts the rows of all shards in
//! run order under one header: the table a one-machine sweep writes, byte for
//! byte.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write as _;
use std::path::Path;

use super::shard::Shard;

const MARK: &str = "# hydro sweep part:";

/// The first line of a part.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    pub shard: Shard,
    /// Runs of the whole sweep.
    pub total: usize,
    pub fingerprint: String,
}

impl Header {
    pub fn line(&self) -> String {
        format!(
            "{MARK} shard={} runs={} fingerprint={}\n",
            self.shard, self.total, self.fingerprint
        )
    }

    fn parse(line: &str) -> Option<Header> {
        let rest = line.strip_prefix(MARK)?;
        let (mut shard, mut total, mut fingerprint) = (None, None, None);
        for item in rest.split_whitespace() {
            let (k, v) = item.split_once('=')?;
            match k {
                "shard" => shard = super::shard::parse(v).ok(),
                "runs" => total = v.parse().ok(),
                "fingerprint" => fingerprint = Some(v.to_string()),
                _ => {}
            }
        }
        Some(Header {
            shard: shard?,
            total: total?,
            fingerprint: fingerprint?,
        })
    }
}

/// A part as read from its file.
pub struct Part {
    pub header: Header,
    /// The table's header line, with its newline.
    pub columns: String,
    /// The rows by run number, each a whole line with its newline.
    pub rows: BTreeMap<usize, String>,
    /// The bytes up to the end of the last whole line.
    pub whole: usize,
    /// Bytes after it: a row cut short by a kill.
    pub torn: usize,
}

/// Read the part at `path`.
pub fn read(path: &Path) -> Result<Part, String> {
    let shown = path.display();
    let text = std::fs::read(path).map_err(|e| format!("cannot read `{shown}`: {e}"))?;
    let text = String::from_utf8_lossy(&text);
    let whole = text.rfind('\n').map_or(0, |i| i + 1);
    let torn = text.len() - whole;
    let mut lines = text[..whole].split_inclusive('\n');
    let header = lines.next().and_then(Header::parse).ok_or_else(|| {
        format!(
            "`{shown}` is not a part of a sharded sweep: it does not begin with `{MARK} shard=K/N runs=… fingerprint=…`"
        )
    })?;
    let columns = lines
        .next()
        .ok_or_else(|| format!("`{shown}` has no table header after its first line"))?
        .to_string();
    let mut rows = BTreeMap::new();
    for (i, line) in lines.enumerate() {
        let bad = |why: &str| format!("`{shown}`, line {}: {why}", i + 3);
        let run: usize = line
            .split_once(',')
            .and_then(|(k, _)| k.parse().ok())
            .ok_or_else(|| bad("a row must begin with its run number"))?;
        if run >= header.total || !header.shard.has(run) {
            return Err(bad(&format!(
                "run {run} is not a run of shard {} of a sweep of {} runs",
                header.shard, header.total
            )));
        }
        if rows.insert(run, line.to_string()).is_some() {
            return Err(bad(&format!("run {run} appears twice")));
        }
    }
    Ok(Part {
        header,
        columns,
        rows,
        whole,
        torn,
    })
}

/// A part open for appending rows, and the runs it already holds.
pub struct Writer {
    file: std::sync::Mutex<File>,
    pub done: BTreeMap<usize, String>,
    /// Whether an earlier run of the shard had left rows.
    pub resumed: bool,
}

impl Writer {
    /// Open the part at `path` for shard `header`: a new file, or one that a
    /// killed run of the same shard of the same sweep left, which is resumed.
    pub fn open(path: &Path, header: &Header, columns: &str) -> Result<Writer, String> {
        let shown = path.display();
        let existing = std::fs::metadata(path)
            .map(|m| m.len() > 0)
            .unwrap_or(false);
        if !existing {
            let mut file =
                File::create(path).map_err(|e| format!("cannot create `{shown}`: {e}"))?;
            file.write_all(format!("{}{columns}", header.line()).as_bytes())
                .and_then(|()| file.flush())
                .map_err(|e| format!("cannot write `{shown}`: {e}"))?;
            return Ok(Writer {
                file: std::sync::Mutex::new(file),
                done: BTreeMap::new(),
                resumed: false,
            });
        }
        let part = read(path)
            .map_err(|e| format!("{e}\n  (`--out` of a sharded sweep resumes the part it names; remove the file to start afresh)"))?;
        if part.header != *header || part.columns != columns {
            let why = if part.header.fingerprint != header.fingerprint || part.columns != columns {
                "of another sweep (a different model, options, design or metrics)".to_string()
            } else {
                format!(
                    "of shard {} of {} runs",
                    part.header.shard, part.header.total
                )
            };
            return Err(format!(
                "`{shown}` holds a part {why}, not shard {} of this one: remove it or choose another `--out`",
                header.shard
            ));
        }
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|f| {
                f.set_len(part.whole as u64)?;
                Ok(f)
            })
            .map_err(|e| format!("cannot open `{shown}` to resume it: {e}"))?;
        let mut file = file;
        use std::io::Seek as _;
        file.seek(std::io::SeekFrom::End(0))
            .map_err(|e| format!("cannot open `{shown}` to resume it: {e}"))?;
        Ok(Writer {
            file: std::sync::Mutex::new(file),
            resumed: true,
            done: part.rows,
        })
    }

    /// Append one whole row (with its newline) and flush it.
    pub fn append(&self, row: &str) -> std::io::Result<()> {
        let mut f = self
            .file
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f.write_all(row.as_bytes())?;
        f.flush()
    }
}

/// Merge the parts at `paths` into the table of the whole sweep.
pub fn merge(paths: &[std::path::PathBuf]) -> Result<String, String> {
    let Some(first_path) = paths.first() else {
        return Err("no parts to merge".into());
    };
    let parts: Vec<Part> = paths.iter().map(|p| read(p)).collect::<Result<_, _>>()?;
    let first = &parts[0];
    let count = first.header.shard.count;
    let mut by_shard: Vec<Option<usize>> = vec![None; count];
    for (i, (part, path)) in parts.iter().zip(paths).enumerate() {
        let h = &part.header;
        if h.fingerprint != first.header.fingerprint
            || h.total != first.header.total
            || h.shard.count != count
            || part.columns != first.columns
        {
            return Err(format!(
                "`{}` is a part of another sweep than `{}` (fingerprint {}…, not {}…; the model, options, design or metrics differ)",
                path.display(),
                first_path.display(),
                &h.fingerprint[..h.fingerprint.len().min(12)],
                &first.header.fingerprint[..first.header.fingerprint.len().min(12)],
            ));
        }
        if let Some(j) = by_shard[h.shard.index].replace(i) {
            return Err(format!(
                "shard {} is given twice: `{}` and `{}`",
                h.shard,
                paths[j].display(),
                path.display()
            ));
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|&k| by_shard[k].is_none())
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "{} of {count} shards missing: {}",
            missing.len(),
            missing.join(", ")
        ));
    }
    for (part, path) in parts.iter().zip(paths) {
        let h = &part.header;
        let expected = h.shard.len(h.total);
        if part.rows.len() != expected || part.torn > 0 {
            let lacking = h.shard.runs(h.total).find(|k| !part.rows.contains_key(k));
            return Err(format!(
                "`{}` (shard {}) is unfinished: it holds {} of its {expected} runs{}; rerun the shard with the same command, it does only the runs missing",
                path.display(),
                h.shard,
                part.rows.len(),
                lacking.map(|k| format!(", run {k} is missing")).unwrap_or_default(),
            ));
        }
    }
    let mut rows: Vec<(usize, &str)> = parts
        .iter()
        .flat_map(|p| p.rows.iter().map(|(&k, r)| (k, r.as_str())))
        .collect();
    rows.sort_unstable_by_key(|&(k, _)| k);
    let mut text = first.columns.clone();
    for (_, r) in rows {
        text.push_str(r);
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trip() {
        let h = Header {
            shard: Shard { index: 2, count: 5 },
            total: 77,
            fingerprint: "ab12".into(),
        };
        assert_eq!(Header::parse(&h.line()), Some(h));
        assert_eq!(Header::parse("run,a,status,message\n"), None);
    }
}
