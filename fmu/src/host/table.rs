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

/// Reads an input table. Every field must be a number, no column named
/// twice. The file may hold at most [`crate::limits::MAX_TABLE_SIZE`]
/// bytes, in lines of at most [`crate::limits::MAX_TABLE_LINE`], and at
/// most [`crate::limits::MAX_TABLE_COLUMNS`] columns.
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
    if header.len() > crate::limits::MAX_TABLE_COLUMNS {
        return Err(bad(
            path,
            format!(
                "the header has {} columns, more than the limit of {}",
                header.len(),
                crate::limits::MAX_TABLE_COLUMNS
            ),
        ));
    }
    let mut seen = std::collections::HashSet::with_capacity(header.len());
    if let Some(name) = header.iter().find(|n| !seen.insert(n.as_str())) {
        return Err(bad(path, format!("column \"{name}\" appears twice")));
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

/// Appends `x` in the shortest digits that read back to the same f64,
/// through zmij (core::fmt's float formatting was most of a `cosim`
/// step): laid out as `{x:?}` writes it; magnitudes outside [2e-4, 1e16)
/// but 0 (where zmij's layout differs: `0.0000123`, `1e+16`) and
/// non-finite values go through core::fmt. Where two shortest digit
/// strings are equally close (an exact tie), zmij rounds the last digit
/// half to even, core::fmt up.
fn push_real(line: &mut String, digits: &mut zmij::Buffer, x: f64) {
    use std::fmt::Write as _;
    if (2e-4..1e16).contains(&x.abs()) || x == 0.0 {
        line.push_str(digits.format_finite(x));
    } else {
        let _ = write!(line, "{x:?}");
    }
}

/// Writes a result table; Reals round-trip exactly (written as `{:?}`
/// writes them), Booleans are 1/0.
pub fn write_csv(out: impl Write, result: &SimulationResult) -> Result<(), Error> {
    use std::fmt::Write as _;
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
    let mut digits = zmij::Buffer::new();
    for (t, row) in &result.rows {
        line.clear();
        push_real(&mut line, &mut digits, *t);
        for v in row {
            line.push(',');
            match v {
                Value::Real(x) => push_real(&mut line, &mut digits, *x),
                Value::Integer(x) => {
                    let _ = write!(line, "{x}");
                }
                Value::Boolean(b) => line.push_str(if *b { "1" } else { "0" }),
                Value::String(s) => line.push_str(s),
            }
        }
        line.push('\n');
        w.write_all(line.as_bytes()).map_err(io)?;
    }
    w.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every Real reads back to the same bits, in as many characters as
    /// `{:?}` writes (the same layout, the shortest digits), and equals
    /// `{:?}`'s text but for a last digit rounded the other way at an exact
    /// tie: on bit patterns across the whole range, the boundaries of the
    /// fixed notation and the special values.
    #[test]
    fn reals_round_trip_in_the_layout_of_debug() {
        let mut xs = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            18.2,
            18.0 + 2f64.powi(-16),
            1e-4,
            1e-5,
            1e16,
            1e15,
            9999999999999998.0,
            1e-7,
            1.5e-7,
            123456789.0,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for e in -330..=310 {
            let p = 10f64.powi(e);
            let (below, above) = (p.to_bits().wrapping_sub(1), p.to_bits() + 1);
            xs.extend([p, -p, f64::from_bits(below), f64::from_bits(above)]);
            xs.extend([1.2345 * p, 9.87654321 * p]);
        }
        // a fixed xorshift: bit patterns of every exponent
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            xs.push(f64::from_bits(s));
        }
        let (mut ties, mut digits, mut line) = (0, zmij::Buffer::new(), String::new());
        for x in xs {
            line.clear();
            push_real(&mut line, &mut digits, x);
            let debug = format!("{x:?}");
            let back: f64 = line.parse().unwrap();
            assert!(
                back.to_bits() == x.to_bits() || (x.is_nan() && back.is_nan()),
                "{line} for {debug}"
            );
            assert_eq!(line.len(), debug.len(), "{line} for {debug}");
            if line != debug {
                // the same digits but the last (before an exponent)
                let end = line.find('e').unwrap_or(line.len());
                assert_eq!(line[end..], debug[end..], "{line} for {debug}");
                assert_eq!(line[..end - 1], debug[..end - 1], "{line} for {debug}");
                ties += 1;
            }
        }
        assert!(ties < 100, "{ties} ties");
    }
}
