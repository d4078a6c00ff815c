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

fn parse_value(s: &str) -> Option<f64> {
    match s.to_ascii_lowercase().as_str() {
        "true" => Some(1.0),
        "false" => Some(0.0),
        other => other.parse::<f64>().ok(),
    }
}

/// Line numbers of the records of a CSV text, counted incrementally: the reader's position
/// of a record is where the previous one ended, before the blank and comment lines it
/// skips.
struct Lines<'a> {
    bytes: &'a [u8],
    /// A byte offset reached, and the newlines before it.
    at: usize,
    newlines: usize,
}

impl Lines<'_> {
    /// The 1-based line of the record at `p` (positions come in increasing order).
    fn of(&mut self, p: Option<&csv::Position>) -> usize {
        let Some(p) = p else { return 0 };
        let b = self.bytes;
        let mut at = (p.byte() as usize).min(b.len());
        while at < b.len() && matches!(b[at], b'\r' | b'\n' | b'#') {
            if b[at] == b'#' {
                while at < b.len() && b[at] != b'\n' {
                    at += 1;
                }
            } else {
                at += 1;
            }
        }
        if at < self.at {
            (self.at, self.newlines) = (0, 0);
        }
        self.newlines += b[self.at..at].iter().filter(|&&c| c == b'\n').count();
        self.at = at;
        self.newlines + 1
    }
}

impl Table {
    /// Reads a CSV file (RFC 4180, read by the `csv` crate): fields trimmed, quoted
    /// fields may hold commas; blank lines and lines starting with `#` are skipped; values
    /// are numbers or `true`/`false`.
    pub fn read(path: &Path) -> Result<Table, CsvError> {
        let err = |line, message: String| CsvError {
            path: path.to_path_buf(),
            line,
            message,
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| err(0, format!("cannot read: {e}")))?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let mut lines = Lines {
            bytes: text.as_bytes(),
            at: 0,
            newlines: 0,
        };
        let mut records = reader.records().filter(|r| match r {
            // Lines of blanks, and comments after blanks.
            Ok(r) => {
                let first = r.get(0).unwrap_or("");
                !(first.starts_with('#') || r.len() <= 1 && first.is_empty())
            }
            Err(_) => true,
        });
        // The next record and its line.
        let mut next = || -> Result<Option<(usize, csv::StringRecord)>, CsvError> {
            match records.next() {
                None => Ok(None),
                Some(Ok(r)) => Ok(Some((lines.of(r.position()), r))),
                Some(Err(e)) => Err(err(lines.of(e.position()), e.to_string())),
            }
        };
        let (hline, header) = next()?.ok_or_else(|| err(0, "the file is empty".into()))?;
        if header.get(0) != Some("time") {
            return Err(err(
                hline,
                format!(
                    "the first column must be 'time' (found '{}')",
                    header.get(0).unwrap_or_default()
                ),
            ));
        }
        let names: Vec<String> = header.iter().skip(1).map(str::to_string).collect();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(err(hline, format!("column {} has an empty name", i + 2)));
            }
            if names[..i].contains(n) {
                return Err(err(hline, format!("column '{n}' appears twice")));
            }
        }
        let mut time = Vec::new();
        let mut columns = vec![Vec::new(); names.len()];
        let mut row = Vec::with_capacity(header.len());
        while let Some((ln, record)) = next()? {
            if record.len() != header.len() {
                return Err(err(
                    ln,
                    format!("expected {} fields, found {}", header.len(), record.len()),
                ));
            }
            row.clear();
            for (c, f) in record.iter().enumerate() {
                let v = parse_value(f).ok_or_else(|| {
                    err(
                        ln,
                        format!("column '{}': '{f}' is not a number", &header[c]),
                    )
                })?;
                row.push(v);
            }
            if !row[0].is_finite() {
                return Err(err(ln, format!("time '{}' is not finite", &record[0])));
            }
            if let Some(&last) = time.last() {
                if row[0] < last {
                    return Err(err(
                        ln,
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
            return Err(err(hline, "the file has a header but no data rows".into()));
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

    /// Writes `text` to a fresh file and reads it.
    fn read_text(text: &str) -> Result<Table, CsvError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        std::fs::write(&path, text).unwrap();
        Table::read(&path)
    }

    /// The error of reading `text`: (line, message).
    fn error(text: &str) -> (usize, String) {
        let e = read_text(text).unwrap_err();
        (e.line, e.message)
    }

    #[test]
    fn tables_with_comments_quotes_spaces_and_booleans() {
        let t = read_text(
            "# a comment\n\n\"time\", speed ,\"a,b\" ,flag\r\n  # indented comment\n0, 1.5,2,true\n\n1,-2e-3 , 3,FALSE\n1,4,5,1\n",
        )
        .unwrap();
        assert_eq!(t.names, ["speed", "a,b", "flag"]);
        assert_eq!(t.time, [0.0, 1.0, 1.0]);
        assert_eq!(
            t.columns,
            [
                vec![1.5, -2e-3, 4.0],
                vec![2.0, 3.0, 5.0],
                vec![1.0, 0.0, 1.0]
            ]
        );
        assert_eq!(t.column("a,b"), Some(1));
        assert_eq!(t.column("time"), None);
    }

    #[test]
    fn every_bad_table_is_refused_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let missing = Table::read(&dir.path().join("none.csv")).unwrap_err();
        assert_eq!(missing.line, 0);
        assert!(
            missing.message.starts_with("cannot read: "),
            "{}",
            missing.message
        );
        for (text, line, message) in [
            ("", 0, "the file is empty"),
            ("# only a comment\n\n", 0, "the file is empty"),
            (
                "# c\n\n# d\ntime,a\n",
                4,
                "the file has a header but no data rows",
            ),
            (
                "t,a\n0,1\n",
                1,
                "the first column must be 'time' (found 't')",
            ),
            ("\n\ntime,a,,b\n0,1,2,3\n", 3, "column 3 has an empty name"),
            ("time,a,b,a\n0,1,2,3\n", 1, "column 'a' appears twice"),
            ("time,a,b\n0,1,2\n1,2\n", 3, "expected 3 fields, found 2"),
            (
                "time,a\n0,1\n# c\n1,x\n",
                4,
                "column 'a': 'x' is not a number",
            ),
            ("time,a\nnan,1\n", 2, "time 'nan' is not finite"),
            (
                "time,a\n0,1\n2,1\n1,1\n",
                4,
                "time 1 is before the previous time 2",
            ),
            ("time,a\n", 1, "the file has a header but no data rows"),
        ] {
            assert_eq!(error(text), (line, message.to_string()), "{text:?}");
        }
        // The Display form names the file and the line.
        let e = read_text("time,a\n0,z\n").unwrap_err();
        assert!(
            e.to_string()
                .ends_with("t.csv:2: column 'a': 'z' is not a number"),
            "{e}"
        );
    }

    #[test]
    fn fields() {
        // Quoted names with commas, spaces around fields.
        let t = read_text("\"time\",\"a,b\" ,c\n0,1,2\n").unwrap();
        assert_eq!(t.names, vec!["a,b", "c"]);
    }
}
