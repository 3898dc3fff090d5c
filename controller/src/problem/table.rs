//! Time tables: a column of time stamps and named value columns, read from
//! an FMI cross-check CSV (`time` first, then one column per variable) or
//! given inline in the TOML, evaluated by linear interpolation between rows
//! and held before the first row and after the last. A repeated time stamp
//! is a step: at that instant and after it, the later row counts.

use std::collections::BTreeMap;
use std::path::Path;

use super::ProblemError;

/// A table of values over time.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeTable {
    /// Where it came from (a file, or a TOML key), for error messages.
    pub origin: String,
    /// The column names.
    pub names: Vec<String>,
    /// The time stamps (s), non-decreasing.
    pub time: Vec<f64>,
    /// `columns[j][i]`: column j at `time[i]`.
    pub columns: Vec<Vec<f64>>,
}

impl TimeTable {
    /// Reads an FMI cross-check CSV (with the limits of `fmu::host::read_csv`).
    pub fn read_csv(path: &Path) -> Result<Self, ProblemError> {
        let t = fmu::host::read_csv(path).map_err(|e| ProblemError::Table {
            origin: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::new(path.display().to_string(), t.names, t.time, t.columns)
    }

    /// A table given inline: `time` and one list per name, as long as `time`.
    pub fn inline(
        origin: &str,
        time: &[f64],
        values: &BTreeMap<String, Vec<f64>>,
    ) -> Result<Self, ProblemError> {
        for (name, v) in values {
            if v.len() != time.len() {
                return Err(ProblemError::Table {
                    origin: format!("{origin}.values.{name}"),
                    reason: format!("{} values for {} time stamps", v.len(), time.len()),
                });
            }
        }
        Self::new(
            origin.to_string(),
            values.keys().cloned().collect(),
            time.to_vec(),
            values.values().cloned().collect(),
        )
    }

    /// Checks a table: at least one row and one column, time stamps finite
    /// and non-decreasing, every value finite, no column named twice.
    pub fn new(
        origin: String,
        names: Vec<String>,
        time: Vec<f64>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self, ProblemError> {
        let bad = |reason: String| ProblemError::Table {
            origin: origin.clone(),
            reason,
        };
        if time.is_empty() {
            return Err(bad("no rows".into()));
        }
        if names.is_empty() {
            return Err(bad("no columns besides the time".into()));
        }
        if names.len() >= fmu::limits::MAX_TABLE_COLUMNS {
            return Err(bad(format!(
                "{} columns besides the time, more than the limit of {}",
                names.len(),
                fmu::limits::MAX_TABLE_COLUMNS - 1
            )));
        }
        let mut seen = std::collections::HashSet::with_capacity(names.len());
        if let Some(name) = names.iter().find(|n| !seen.insert(n.as_str())) {
            return Err(bad(format!("column \"{name}\" appears twice")));
        }
        for (i, t) in time.iter().enumerate() {
            if !t.is_finite() {
                return Err(bad(format!("row {}: time {t} is not finite", i + 1)));
            }
            if i > 0 && *t < time[i - 1] {
                return Err(bad(format!(
                    "row {}: time {t} is before the row above ({}): times must not decrease",
                    i + 1,
                    time[i - 1]
                )));
            }
        }
        for (name, col) in names.iter().zip(&columns) {
            if let Some((i, v)) = col.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(bad(format!(
                    "row {}, column \"{name}\": {v} is not finite",
                    i + 1
                )));
            }
        }
        Ok(Self {
            origin,
            names,
            time,
            columns,
        })
    }

    /// Column `j` at time `t`: linear between rows, held outside them,
    /// right-continuous at a repeated time stamp.
    pub fn value(&self, j: usize, t: f64) -> f64 {
        let col = &self.columns[j];
        let after = self.time.partition_point(|&ti| ti <= t);
        if after == 0 {
            return col[0];
        }
        if after == self.time.len() {
            return col[after - 1];
        }
        let (t0, t1) = (self.time[after - 1], self.time[after]);
        let (v0, v1) = (col[after - 1], col[after]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// Every column at time `t`.
    pub fn row(&self, t: f64) -> Vec<f64> {
        (0..self.names.len()).map(|j| self.value(j, t)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> TimeTable {
        TimeTable::new(
            "t".into(),
            vec!["a".into()],
            vec![0.0, 1.0, 2.0, 2.0],
            vec![vec![1.0, 3.0, 3.0, 5.0]],
        )
        .unwrap()
    }

    #[test]
    fn interpolates_holds_and_steps() {
        let t = table();
        assert_eq!(t.value(0, -1.0), 1.0, "held before the first row");
        assert_eq!(t.value(0, 0.25), 1.5);
        assert_eq!(t.value(0, 1.5), 3.0);
        assert_eq!(t.value(0, 1.999), 3.0);
        assert_eq!(t.value(0, 2.0), 5.0, "the later row of a step");
        assert_eq!(t.value(0, 9.0), 5.0, "held after the last row");
    }

    #[test]
    fn bad_tables_are_refused_naming_row_and_column() {
        let e = TimeTable::new(
            "f.csv".into(),
            vec!["a".into()],
            vec![0.0, -1.0],
            vec![vec![1.0, 2.0]],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("f.csv") && e.contains("row 2"), "{e}");
        let e = TimeTable::new(
            "f.csv".into(),
            vec!["a".into()],
            vec![0.0],
            vec![vec![f64::NAN]],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("column \"a\""), "{e}");
        let mut v = BTreeMap::new();
        v.insert("T1".to_string(), vec![1.0]);
        let e = TimeTable::inline("reference", &[0.0, 1.0], &v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("reference.values.T1"), "{e}");
    }
}
