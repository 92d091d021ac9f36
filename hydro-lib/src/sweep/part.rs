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
use std::io::{Read as _, Seek as _, Write as _};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::shard::Shard;

const MARK: &str = "# hydro sweep part:";

/// The first line of a part.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    pub shard: Shard,
    /// Runs of the whole sweep.
    pub total: usize,
    /// 64 hexadecimal digits.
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
                "fingerprint" if v.len() == 64 && v.bytes().all(|b| b.is_ascii_hexdigit()) => {
                    fingerprint = Some(v.to_string())
                }
                _ => {}
            }
        }
        Some(Header {
            shard: shard?,
            total: total?,
            fingerprint: fingerprint?,
        })
    }

    fn short(&self) -> &str {
        &self.fingerprint[..12]
    }
}

/// A part as read from its file.
pub struct Part {
    pub header: Header,
    /// The table's header line, with its newline.
    pub columns: String,
    /// The rows by run number, each a whole line with its newline.
    pub rows: BTreeMap<usize, String>,
    /// The bytes up to the end of the last whole, valid row.
    pub whole: usize,
    /// Bytes after it: a row cut short by a kill or a failed write.
    pub torn: usize,
}

/// The fields of a CSV line (without its newline), unquoted.
fn fields(line: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut at_start = true;
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted => {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cur.push('"');
                } else {
                    quoted = false;
                }
            }
            '"' if at_start => quoted = true,
            '"' => return None,
            ',' if !quoted => {
                out.push(std::mem::take(&mut cur));
                at_start = true;
                continue;
            }
            c => cur.push(c),
        }
        at_start = false;
    }
    if quoted {
        return None;
    }
    out.push(cur);
    Some(out)
}

/// Why `line` is not a row of a table of `width` columns, if it is not:
/// run number, parameter values, metrics, `ok` or `failed`, message.
fn row_problem(line: &str, width: usize) -> Option<String> {
    let Some(f) = fields(line.trim_end_matches('\n')) else {
        return Some("a quote is not closed".into());
    };
    if f.len() != width {
        return Some(format!("{} fields, not the {width} of the header", f.len()));
    }
    let status = f[width - 2].as_str();
    let values = &f[1..width - 2];
    match status {
        "ok" if values.iter().all(|v| v.parse::<f64>().is_ok()) && f[width - 1].is_empty() => None,
        "failed" => None,
        "ok" => Some("a value of an `ok` row is not a number".into()),
        _ => Some(format!(
            "the status `{status}` is neither `ok` nor `failed`"
        )),
    }
}

/// Read the part in `bytes` (named `shown` in messages).
fn parse_part(bytes: &[u8], shown: &str) -> Result<Part, String> {
    let whole_lines = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let text = std::str::from_utf8(&bytes[..whole_lines]).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        format!("`{shown}`, line {line}: not UTF-8 text")
    })?;
    if text.contains('\r') {
        return Err(format!(
            "`{shown}` has Windows line ends (CRLF), which hydro does not write: the file was converted; convert it back (`dos2unix`)"
        ));
    }
    let mut lines = text.split_inclusive('\n');
    let header = lines.next().and_then(Header::parse).ok_or_else(|| {
        format!(
            "`{shown}` is not a part of a sharded sweep: it does not begin with `{MARK} shard=K/N runs=… fingerprint=…`"
        )
    })?;
    let columns = lines
        .next()
        .ok_or_else(|| format!("`{shown}` has no table header after its first line"))?
        .to_string();
    let width = fields(columns.trim_end_matches('\n')).map_or(0, |f| f.len());
    let mut rows = BTreeMap::new();
    let mut whole = header.line().len() + columns.len();
    let body: Vec<&str> = lines.collect();
    for (i, line) in body.iter().enumerate() {
        let bad = |why: &str| format!("`{shown}`, line {}: {why}", i + 3);
        if let Some(why) = row_problem(line, width) {
            if i + 1 == body.len() {
                // the last line: a row cut short by a failed write that the
                // next row's newline completed
                break;
            }
            return Err(bad(&format!("not a row of this table: {why}")));
        }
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
        whole += line.len();
    }
    Ok(Part {
        header,
        columns,
        rows,
        whole,
        torn: bytes.len() - whole,
    })
}

/// Read the part at `path`.
pub fn read(path: &Path) -> Result<Part, String> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read `{shown}`: {e}"))?;
    parse_part(&bytes, &shown)
}

/// A part open for appending rows, locked against other writers, and the
/// runs it already holds.
pub struct Writer {
    file: std::sync::Mutex<File>,
    path: std::path::PathBuf,
    pub done: BTreeMap<usize, String>,
    /// Whether an earlier run of the shard had left rows.
    pub resumed: bool,
    /// Set by the first write that fails: nothing is appended after it.
    failed: AtomicBool,
}

impl Writer {
    /// Open the part at `path` for shard `header`: a new file, or one that a
    /// killed run of the same shard of the same sweep left, which is resumed.
    /// The file stays locked (an advisory lock) until the writer is dropped,
    /// so that two processes never write one part.
    pub fn open(path: &Path, header: &Header, columns: &str) -> Result<Writer, String> {
        let shown = path.display();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create the directory `{}`: {e}", dir.display()))?;
        }
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| format!("cannot open `{shown}`: {e}"))?;
        fs4::FileExt::try_lock(&file).map_err(|e| match e {
            fs4::TryLockError::WouldBlock => format!(
                "another process is writing `{shown}` (it holds the file's lock): two tasks of one shard, or two shards given the same `--out`"
            ),
            fs4::TryLockError::Error(e) => format!("cannot lock `{shown}`: {e}"),
        })?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .map_err(|e| format!("cannot read `{shown}`: {e}"))?;
        let fresh = format!("{}{columns}", header.line());
        let (done, resumed, keep) = if fresh.as_bytes().starts_with(&bytes) {
            // new, or killed while its first two lines were written
            (BTreeMap::new(), false, 0)
        } else {
            let part = parse_part(&bytes, &shown.to_string()).map_err(|e| {
                format!("{e}\n  (`--out` of a sharded sweep resumes the part it names; remove the file to start afresh)")
            })?;
            if part.header != *header || part.columns != columns {
                let why = if part.header.fingerprint != header.fingerprint
                    || part.columns != columns
                {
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
            (part.rows, true, part.whole)
        };
        let io = |e: std::io::Error| format!("cannot write `{shown}`: {e}");
        file.set_len(keep as u64).map_err(io)?;
        file.seek(std::io::SeekFrom::End(0)).map_err(io)?;
        if keep == 0 {
            file.write_all(fresh.as_bytes()).map_err(io)?;
        }
        Ok(Writer {
            file: std::sync::Mutex::new(file),
            path: path.to_path_buf(),
            done,
            resumed,
            failed: AtomicBool::new(false),
        })
    }

    /// Append one whole row (with its newline). After a failed write nothing
    /// more is appended, so that no row is completed by another's bytes.
    pub fn append(&self, row: &str) -> Result<(), String> {
        if self.failed() {
            return Err(format!(
                "`{}`: an earlier write failed",
                self.path.display()
            ));
        }
        let mut f = self
            .file
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f.write_all(row.as_bytes()).map_err(|e| {
            self.failed.store(true, Ordering::SeqCst);
            format!("cannot write to `{}`: {e}", self.path.display())
        })
    }

    /// Whether a write has failed.
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::SeqCst)
    }

    /// Make the rows durable (`fsync`: a network file system reports its
    /// write errors here).
    pub fn finish(self) -> Result<(), String> {
        let f = self
            .file
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        f.sync_all()
            .map_err(|e| format!("cannot write `{}`: {e}", self.path.display()))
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
    let mut by_shard: BTreeMap<usize, usize> = BTreeMap::new();
    for (i, (part, path)) in parts.iter().zip(paths).enumerate() {
        let h = &part.header;
        let (a, b) = (path.display(), first_path.display());
        if h.fingerprint != first.header.fingerprint || part.columns != first.columns {
            return Err(format!(
                "`{a}` is a part of another sweep than `{b}` (fingerprint {}…, not {}…: the model, its build, options, design or metrics differ)",
                h.short(),
                first.header.short(),
            ));
        }
        if h.shard.count != count || h.total != first.header.total {
            return Err(format!(
                "`{a}` is shard {} and `{b}` shard {} of the same sweep: parts of one split must have one shard count; rerun the missing shards with `--shard K/{count}`",
                h.shard, first.header.shard
            ));
        }
        if let Some(j) = by_shard.insert(h.shard.index, i) {
            return Err(format!(
                "shard {} is given twice: `{}` and `{}`",
                h.shard,
                paths[j].display(),
                path.display()
            ));
        }
    }
    if by_shard.len() < count {
        let missing: Vec<String> = (0..count)
            .filter(|k| !by_shard.contains_key(k))
            .take(10)
            .map(|k| format!("{k}/{count}"))
            .collect();
        let n_missing = count - by_shard.len();
        let more = if n_missing > missing.len() {
            format!(" and {} more", n_missing - missing.len())
        } else {
            String::new()
        };
        return Err(format!(
            "{n_missing} of {count} shards missing: {}{more}",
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
            fingerprint: "ab12".repeat(16),
        };
        assert_eq!(Header::parse(&h.line()), Some(h.clone()));
        assert_eq!(Header::parse("run,a,status,message\n"), None);
        // a fingerprint is 64 hexadecimal digits
        let odd = h.line().replace("ab12ab12", "ab12abé");
        assert_eq!(Header::parse(&odd), None);
    }

    #[test]
    fn rows_are_checked_field_by_field() {
        assert_eq!(
            fields("1,\"a,b\",\"say \"\"hi\"\"\",ok,"),
            Some(vec![
                "1".into(),
                "a,b".into(),
                "say \"hi\"".into(),
                "ok".into(),
                String::new()
            ])
        );
        assert_eq!(fields("1,\"open"), None);
        assert_eq!(row_problem("3,1e4,2.5e-3,ok,\n", 5), None);
        assert_eq!(
            row_problem("3,1e4,,failed,\"t = 0.1, h = 1e-9\"\n", 5),
            None
        );
        // two rows fused by a torn write
        assert!(row_problem("3,1e4,2.5e-3,ok4,2e4,1.1e-3,ok,\n", 5).is_some());
        assert!(row_problem("3,1e4,2.5e-3,done,\n", 5).is_some());
        assert!(row_problem("3,1e4,x,ok,\n", 5).is_some());
    }
}
