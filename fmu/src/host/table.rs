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

/// Reads an input table. Every field must be a number.
pub fn read_csv(path: &Path) -> Result<InputTable, Error> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| bad(path, e.to_string()))?;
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
