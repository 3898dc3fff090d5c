//! FMI cross-check CSV tables: a header of quoted names with `time` first,
//! then one row per time stamp (as fmpy's `read_csv` / `write_csv`).

use std::io::Write;
use std::path::Path;

use crate::desc::Value;

use super::{Error, InputTable, SimulationResult};

fn bad(path: &Path, message: String) -> Error {
    Error::Table {
        path: path.to_path_buf(),
        message,
    }
}

/// Passes bytes through while counting them: more than `total` bytes in
/// all, or a line longer than `line`, is an error, so that an endless or
/// line-less source (`/dev/zero`) is refused after a bounded read.
struct Capped<R> {
    inner: R,
    read: u64,
    since_newline: u64,
    total: u64,
    line: u64,
}

impl<R: std::io::Read> std::io::Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read += n as u64;
        if self.read > self.total {
            return Err(crate::limits::too_large(self.total));
        }
        for &b in &buf[..n] {
            if b == b'\n' {
                self.since_newline = 0;
            } else {
                self.since_newline += 1;
                if self.since_newline > self.line {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!(
                            "a line is longer than the limit of {}",
                            crate::limits::bytes_text(self.line)
                        ),
                    ));
                }
            }
        }
        Ok(n)
    }
}

/// Reads an input table. Every field must be a number. The file may hold
/// at most [`crate::limits::MAX_TABLE_SIZE`] bytes, in lines of at most
/// [`crate::limits::MAX_TABLE_LINE`].
pub fn read_csv(path: &Path) -> Result<InputTable, Error> {
    let file = std::fs::File::open(path).map_err(|e| bad(path, e.to_string()))?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(bad(path, "is a folder, not a CSV file".into()));
    }
    let capped = Capped {
        inner: file,
        read: 0,
        since_newline: 0,
        total: crate::limits::MAX_TABLE_SIZE,
        line: crate::limits::MAX_TABLE_LINE,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(capped);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| bad(path, format!("no header line: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.is_empty() || header[0].is_empty() {
        return Err(bad(path, "the first column must be the time".into()));
    }
    let mut table = InputTable {
        names: header[1..].to_vec(),
        time: vec![],
        columns: vec![vec![]; header.len() - 1],
    };
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| bad(path, format!("line {line}: {e}")))?;
        if record.len() != header.len() {
            return Err(bad(
                path,
                format!(
                    "line {line} has {} fields, the header {}",
                    record.len(),
                    header.len()
                ),
            ));
        }
        for (j, field) in record.iter().enumerate() {
            let x: f64 = field.parse().map_err(|_| {
                bad(
                    path,
                    format!(
                        "line {line}, column \"{}\": \"{field}\" is not a number",
                        header[j]
                    ),
                )
            })?;
            if j == 0 {
                table.time.push(x);
            } else {
                table.columns[j - 1].push(x);
            }
        }
    }
    if table.time.is_empty() {
        return Err(bad(path, "no data rows".into()));
    }
    Ok(table)
}

/// Writes a result table; Reals round-trip exactly, Booleans are 1/0.
pub fn write_csv(out: impl Write, result: &SimulationResult) -> Result<(), Error> {
    let io = |e: std::io::Error| Error::Io {
        path: "CSV output".into(),
        source: e,
    };
    let mut w = std::io::BufWriter::new(out);
    let header: Vec<String> = std::iter::once("time")
        .chain(result.names.iter().map(String::as_str))
        .map(|n| format!("\"{}\"", n.replace('"', "\"\"")))
        .collect();
    writeln!(w, "{}", header.join(",")).map_err(io)?;
    let mut line = String::new();
    for (t, row) in &result.rows {
        line.clear();
        line.push_str(&format!("{t:?}"));
        for v in row {
            line.push(',');
            match v {
                Value::Real(x) => line.push_str(&format!("{x:?}")),
                Value::Integer(x) => line.push_str(&x.to_string()),
                Value::Boolean(b) => line.push_str(if *b { "1" } else { "0" }),
                Value::String(s) => line.push_str(s),
            }
        }
        writeln!(w, "{line}").map_err(io)?;
    }
    w.flush().map_err(io)
}
