//! Time-series CSV inputs (cross-check format: header row, `time` first) and
//! their interpolation, with the same rules as FMPy's `Input` class so that
//! `yawguard simulate` and `fmpy.simulate_fmu` see the same input values.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// How a column is interpolated between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Linear between samples; at a time event (repeated time) the value after it.
    Linear,
    /// The last sample at or before the time (zero-order hold).
    Hold,
}

/// A problem reading a CSV file.
#[derive(Debug, Error)]
#[error("{path}:{line}: {message}")]
pub struct CsvError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line number (0 when the whole file is concerned).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// A table read from a CSV file: a time column and value columns.
#[derive(Debug, Clone)]
pub struct Table {
    /// The file it came from.
    pub path: PathBuf,
    /// Column names after `time`.
    pub names: Vec<String>,
    /// Sample times (non-decreasing).
    pub time: Vec<f64>,
    /// Column-major values: `columns[c][row]`.
    pub columns: Vec<Vec<f64>>,
}

fn split_fields(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    fields.push(cur);
    fields.into_iter().map(|f| f.trim().to_string()).collect()
}

fn parse_value(s: &str) -> Option<f64> {
    match s.to_ascii_lowercase().as_str() {
        "true" => Some(1.0),
        "false" => Some(0.0),
        other => other.parse::<f64>().ok(),
    }
}

impl Table {
    /// Reads a CSV file.
    pub fn read(path: &Path) -> Result<Table, CsvError> {
        let err = |line, message: String| CsvError {
            path: path.to_path_buf(),
            line,
            message,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| err(0, format!("cannot read: {e}")))?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (hline, header) = lines
            .next()
            .ok_or_else(|| err(0, "the file is empty".into()))?;
        let header = split_fields(header);
        if header.first().map(String::as_str) != Some("time") {
            return Err(err(
                hline + 1,
                format!(
                    "the first column must be 'time' (found '{}')",
                    header.first().cloned().unwrap_or_default()
                ),
            ));
        }
        let names: Vec<String> = header[1..].to_vec();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(err(
                    hline + 1,
                    format!("column {} has an empty name", i + 2),
                ));
            }
            if names[..i].contains(n) {
                return Err(err(hline + 1, format!("column '{n}' appears twice")));
            }
        }
        let mut time = Vec::new();
        let mut columns = vec![Vec::new(); names.len()];
        for (ln, line) in lines {
            let fields = split_fields(line);
            if fields.len() != header.len() {
                return Err(err(
                    ln + 1,
                    format!("expected {} fields, found {}", header.len(), fields.len()),
                ));
            }
            let mut row = Vec::with_capacity(fields.len());
            for (c, f) in fields.iter().enumerate() {
                let v = parse_value(f).ok_or_else(|| {
                    err(
                        ln + 1,
                        format!("column '{}': '{f}' is not a number", header[c]),
                    )
                })?;
                row.push(v);
            }
            if !row[0].is_finite() {
                return Err(err(ln + 1, format!("time '{}' is not finite", fields[0])));
            }
            if let Some(&last) = time.last() {
                if row[0] < last {
                    return Err(err(
                        ln + 1,
                        format!("time {} is before the previous time {last}", row[0]),
                    ));
                }
            }
            time.push(row[0]);
            for (c, v) in row[1..].iter().enumerate() {
                columns[c].push(*v);
            }
        }
        if time.is_empty() {
            return Err(err(
                hline + 1,
                "the file has a header but no data rows".into(),
            ));
        }
        Ok(Table {
            path: path.to_path_buf(),
            names,
            time,
            columns,
        })
    }

    /// The index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

fn isclose(a: f64, b: f64) -> bool {
    // Python's math.isclose with rel_tol = 1e-9, abs_tol = 0.
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Index of the first sample with `t[i] >= time` (numpy.searchsorted, side left).
fn search_left(t: &[f64], time: f64) -> usize {
    t.partition_point(|&x| x < time)
}

/// Evaluates column values at `time` the way FMPy's `Input.interpolate` does
/// with `after_event = True` (which is how FMPy applies inputs before a CS step).
pub fn interpolate(t: &[f64], col: &[f64], time: f64, mode: Interpolation) -> f64 {
    interpolate_at(t, col, time, mode, search_left(t, time))
}

/// [`interpolate`] with `i0` = `search_left(t, time)` already known (one search serves
/// every column of a table).
fn interpolate_at(t: &[f64], col: &[f64], time: f64, mode: Interpolation, mut i0: usize) -> f64 {
    if t.len() < 2 {
        return col[0];
    }
    if i0 == 0 {
        return col[0];
    }
    if i0 == t.len() {
        return col[t.len() - 1];
    }
    match mode {
        Interpolation::Hold => {
            let mut i = i0 - 1;
            while i + 1 < t.len() && (t[i + 1] < time || isclose(time, t[i + 1])) {
                i += 1;
            }
            col[i]
        }
        Interpolation::Linear => {
            if isclose(time, t[i0]) && i0 < t.len() - 1 && isclose(t[i0], t[i0 + 1]) {
                while i0 < t.len() - 1 && isclose(t[i0], t[i0 + 1]) {
                    i0 += 1;
                }
                return col[i0];
            }
            let (a, b) = (i0 - 1, i0);
            let (t0, t1) = (t[a], t[b]);
            let w0 = (t1 - time) / (t1 - t0);
            let w1 = 1.0 - w0;
            w0 * col[a] + w1 * col[b]
        }
    }
}

/// A table evaluated column by column at one time after another (one search of the time
/// column per time, shared by the columns).
pub struct Source {
    /// The table.
    pub table: Table,
    /// Interpolation per column.
    pub modes: Vec<Interpolation>,
    /// Current values per column (updated by [`Source::advance`]).
    pub values: Vec<f64>,
}

impl Source {
    /// Wraps a table; every column gets `mode` until changed.
    pub fn new(table: Table, mode: Interpolation) -> Source {
        let n = table.names.len();
        Source {
            table,
            modes: vec![mode; n],
            values: vec![0.0; n],
        }
    }

    /// Updates `values` for `time`.
    #[inline]
    pub fn advance(&mut self, time: f64) {
        let t = &self.table.time;
        let i0 = search_left(t, time);
        for c in 0..self.values.len() {
            self.values[c] = interpolate_at(t, &self.table.columns[c], time, self.modes[c], i0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_and_hold() {
        let t = [0.0, 1.0, 2.0, 2.0, 3.0];
        let v = [0.0, 10.0, 20.0, 50.0, 60.0];
        let l = |x| interpolate(&t, &v, x, Interpolation::Linear);
        let h = |x| interpolate(&t, &v, x, Interpolation::Hold);
        assert_eq!(l(-1.0), 0.0);
        assert_eq!(l(0.5), 5.0);
        assert_eq!(l(1.0), 10.0);
        assert_eq!(l(2.0), 50.0); // after the event
        assert_eq!(l(2.5), 55.0);
        assert_eq!(l(9.0), 60.0);
        assert_eq!(h(0.5), 0.0);
        assert_eq!(h(1.0), 10.0);
        assert_eq!(h(1.999), 10.0);
        assert_eq!(h(2.0), 50.0);
        assert_eq!(h(9.0), 60.0);
    }

    #[test]
    fn source_advance_matches_interpolate_per_column() {
        let time = vec![0.0, 1.0, 2.0, 2.0, 3.0];
        let table = Table {
            path: PathBuf::from("t.csv"),
            names: vec!["a".into(), "b".into()],
            time: time.clone(),
            columns: vec![
                vec![0.0, 10.0, 20.0, 50.0, 60.0],
                vec![1.0, -1.0, 2.0, 4.0, 8.0],
            ],
        };
        let mut src = Source::new(table, Interpolation::Linear);
        src.modes[1] = Interpolation::Hold;
        for x in [-1.0, 0.0, 0.25, 1.0, 1.5, 2.0, 2.0 + 1e-12, 2.5, 3.0, 7.0] {
            src.advance(x);
            for (c, mode) in [Interpolation::Linear, Interpolation::Hold]
                .into_iter()
                .enumerate()
            {
                let want = interpolate(&time, &src.table.columns[c], x, mode);
                assert_eq!(src.values[c].to_bits(), want.to_bits(), "column {c} at {x}");
            }
        }
    }

    #[test]
    fn fields() {
        assert_eq!(
            split_fields("\"time\", \"a,b\" ,c"),
            vec!["time", "a,b", "c"]
        );
    }
}
