//! A columnar table of `f64` with units, and its exact CSV form.
//!
//! [`Table`] is what tasks return and what experiments write as data: named columns of equal
//! length, each with a unit in the paper's units (`t [sqrt(d/g)]`, `x_top [d]`, `k_l [m g d]`).
//! The CSV header cell of a column is `name [unit]`, or just `name` for a dimensionless column with
//! an empty unit. Values are written with Rust's shortest round-trip formatting (`{}` for
//! magnitudes in [1e-5, 1e16) and zero, `{:e}` otherwise, so `1e300` stays short), and read back
//! with `str::parse::<f64>`, which gives back the identical bits: `-0.0`, subnormals and extreme
//! exponents included. NaN and infinities are refused on write and on read, with an error naming
//! the column and row; an experiment that needs "no value" must say so in another column.

use std::path::Path;

use super::atomic::write_atomic;
use super::error::{ExperimentError, Result};

/// One named column of a [`Table`].
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// The column's name, e.g. `x_top`. Non-empty; no `[`, `]`, line breaks.
    pub name: String,
    /// The unit in the paper's units, e.g. `d`, `sqrt(d/g)`, `m g d`; empty if dimensionless.
    pub unit: String,
    /// The values, one per row; finite.
    pub values: Vec<f64>,
}

impl Column {
    /// A column from its parts.
    pub fn new(name: impl Into<String>, unit: impl Into<String>, values: Vec<f64>) -> Self {
        Column {
            name: name.into(),
            unit: unit.into(),
            values,
        }
    }

    /// The CSV header cell: `name [unit]`, or `name` when the unit is empty.
    pub fn header(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

/// Named columns of equal length. See the module documentation for the CSV form.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The columns, in output order.
    pub columns: Vec<Column>,
}

impl Table {
    /// An empty table.
    pub fn new() -> Self {
        Table::default()
    }

    /// Builder form of [`Table::push`] that defers checks to [`Table::validate`] (done on write).
    pub fn with(
        mut self,
        name: impl Into<String>,
        unit: impl Into<String>,
        values: Vec<f64>,
    ) -> Self {
        self.columns.push(Column::new(name, unit, values));
        self
    }

    /// Appends a column; refuses a duplicate name or a length different from the others.
    pub fn push(
        &mut self,
        name: impl Into<String>,
        unit: impl Into<String>,
        values: Vec<f64>,
    ) -> Result<()> {
        let col = Column::new(name, unit, values);
        if self.get(&col.name).is_some() {
            return Err(ExperimentError::Table(format!(
                "duplicate column `{}`",
                col.name
            )));
        }
        if let Some(first) = self.columns.first() {
            if first.values.len() != col.values.len() {
                return Err(ExperimentError::Table(format!(
                    "column `{}` has {} rows but `{}` has {}",
                    col.name,
                    col.values.len(),
                    first.name,
                    first.values.len()
                )));
            }
        }
        self.columns.push(col);
        Ok(())
    }

    /// The number of rows (0 for a table without columns).
    pub fn n_rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    /// The number of columns.
    pub fn n_cols(&self) -> usize {
        self.columns.len()
    }

    /// The column names in order.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// The column called `name`, if any.
    pub fn get(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// The column called `name`, or an error listing the columns there are.
    pub fn column(&self, name: &str) -> Result<&Column> {
        self.get(name).ok_or_else(|| {
            ExperimentError::Table(format!(
                "no column `{name}`; columns are: {}",
                self.names().join(", ")
            ))
        })
    }

    /// The values of the column called `name` (see [`Table::column`]).
    pub fn values(&self, name: &str) -> Result<&[f64]> {
        Ok(&self.column(name)?.values)
    }

    /// Checks names (non-empty, unique, no brackets or line breaks), units, equal lengths and
    /// finiteness of every value.
    pub fn validate(&self) -> Result<()> {
        let n = self.n_rows();
        for (i, c) in self.columns.iter().enumerate() {
            let bad = |s: &str| s.contains(['[', ']', '\n', '\r']);
            if c.name.trim().is_empty() || bad(&c.name) || c.name.trim() != c.name {
                return Err(ExperimentError::Table(format!(
                    "column {i} has an invalid name `{}` (must be non-empty, without brackets, \
                     line breaks or surrounding spaces)",
                    c.name
                )));
            }
            if bad(&c.unit) {
                return Err(ExperimentError::Table(format!(
                    "column `{}` has an invalid unit `{}` (no brackets or line breaks)",
                    c.name, c.unit
                )));
            }
            if self.columns[..i].iter().any(|o| o.name == c.name) {
                return Err(ExperimentError::Table(format!(
                    "duplicate column `{}`",
                    c.name
                )));
            }
            if c.values.len() != n {
                return Err(ExperimentError::Table(format!(
                    "column `{}` has {} rows but `{}` has {n}",
                    c.name,
                    c.values.len(),
                    self.columns[0].name
                )));
            }
            if let Some((row, v)) = c.values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ExperimentError::Table(format!(
                    "column `{}` row {row} holds {v}, which is not a finite number",
                    c.name
                )));
            }
        }
        Ok(())
    }

    /// True if both tables have the same names, units and bit-identical values (unlike `==`,
    /// which treats `-0.0 == 0.0`).
    pub fn bit_eq(&self, other: &Table) -> bool {
        self.columns.len() == other.columns.len()
            && self.columns.iter().zip(&other.columns).all(|(a, b)| {
                a.name == b.name
                    && a.unit == b.unit
                    && a.values.len() == b.values.len()
                    && a.values
                        .iter()
                        .zip(&b.values)
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            })
    }

    /// The CSV text: a header row of `name [unit]` cells, then one row per value, `\n` line ends.
    pub fn to_csv_string(&self) -> Result<String> {
        self.validate()?;
        if self.columns.is_empty() {
            return Ok(String::new());
        }
        let mut w = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        let csv_err = |e: csv::Error| ExperimentError::Csv {
            path: "<memory>".into(),
            message: e.to_string(),
        };
        w.write_record(self.columns.iter().map(Column::header))
            .map_err(csv_err)?;
        let mut row = Vec::with_capacity(self.columns.len());
        for r in 0..self.n_rows() {
            row.clear();
            for c in &self.columns {
                row.push(format_f64(c.values[r]));
            }
            w.write_record(&row).map_err(csv_err)?;
        }
        let bytes = w.into_inner().map_err(|e| ExperimentError::Csv {
            path: "<memory>".into(),
            message: e.to_string(),
        })?;
        String::from_utf8(bytes).map_err(|e| ExperimentError::Csv {
            path: "<memory>".into(),
            message: e.to_string(),
        })
    }

    /// Parses CSV text written by [`Table::to_csv_string`]; `origin` names the source in errors.
    pub fn from_csv_str(text: &str, origin: &Path) -> Result<Table> {
        let err = |message: String| ExperimentError::Csv {
            path: origin.to_path_buf(),
            message,
        };
        if text.is_empty() {
            return Ok(Table::new());
        }
        let mut r = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(text.as_bytes());
        let headers = r
            .headers()
            .map_err(|e| err(format!("bad header: {e}")))?
            .clone();
        let mut columns: Vec<Column> = headers
            .iter()
            .map(|h| {
                let (name, unit) = parse_header(h);
                Column::new(name, unit, Vec::new())
            })
            .collect();
        for (row, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| err(format!("data row {row}: {e}")))?;
            for (c, cell) in columns.iter_mut().zip(rec.iter()) {
                let v = parse_f64(cell)
                    .map_err(|m| err(format!("column `{}` row {row}: {m}", c.name)))?;
                c.values.push(v);
            }
        }
        let t = Table { columns };
        t.validate().map_err(|e| err(e.to_string()))?;
        Ok(t)
    }

    /// Writes the CSV form to `path` atomically; gzip-compressed (level 9, no name or time in
    /// the header, so the bytes depend on the table only) when `path` ends in `.gz`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let text = self.to_csv_string().map_err(|e| match e {
            ExperimentError::Table(m) => ExperimentError::Csv {
                path: path.to_path_buf(),
                message: m,
            },
            other => other,
        })?;
        if is_gz(path) {
            write_atomic(path, &gzip(text.as_bytes()))
        } else {
            write_atomic(path, text.as_bytes())
        }
    }

    /// Reads a CSV file written by [`Table::write_csv`] (decompressed if it ends in `.gz`).
    pub fn read_csv(path: &Path) -> Result<Table> {
        let bytes = std::fs::read(path).map_err(|e| ExperimentError::io(path, e))?;
        Table::from_csv_bytes(&bytes, path)
    }

    /// Parses CSV bytes read from `origin`: gunzipped first if `origin` ends in `.gz`.
    pub fn from_csv_bytes(bytes: &[u8], origin: &Path) -> Result<Table> {
        let csv_err = |message: String| ExperimentError::Csv {
            path: origin.to_path_buf(),
            message,
        };
        let text = if is_gz(origin) {
            let mut out = String::new();
            std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(bytes), &mut out)
                .map_err(|e| csv_err(format!("not a readable gzip of UTF-8 text: {e}")))?;
            out
        } else {
            String::from_utf8(bytes.to_vec()).map_err(|e| csv_err(e.to_string()))?
        };
        Table::from_csv_str(&text, origin)
    }
}

/// Whether `path` names a gzip-compressed file (ends in `.gz`).
pub fn is_gz(path: &Path) -> bool {
    path.extension().is_some_and(|x| x == "gz")
}

/// `bytes` gzip-compressed at level 9 with an empty header (no file name, time 0).
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::GzBuilder::new()
        .mtime(0)
        .write(Vec::new(), flate2::Compression::best());
    std::io::Write::write_all(&mut enc, bytes).expect("writing to memory");
    enc.finish().expect("writing to memory")
}

/// Splits a header cell `name [unit]` into name and unit; a cell without a bracketed unit is a
/// name with an empty unit.
fn parse_header(cell: &str) -> (String, String) {
    if let Some(stripped) = cell.strip_suffix(']') {
        if let Some(pos) = stripped.rfind(" [") {
            return (stripped[..pos].to_string(), stripped[pos + 2..].to_string());
        }
    }
    (cell.to_string(), String::new())
}

/// The shortest text that parses back to exactly `v`: `{}` for zero and magnitudes in
/// [1e-5, 1e16), `{:e}` otherwise. Both forms of Rust's float formatting are shortest
/// round-trip. The caller ensures `v` is finite.
pub fn format_f64(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Parses a value written by [`format_f64`]; refuses NaN, infinities and non-numbers.
pub fn parse_f64(cell: &str) -> std::result::Result<f64, String> {
    let v: f64 = cell
        .trim()
        .parse()
        .map_err(|_| format!("`{cell}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{cell}` is not a finite number"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn awkward_values() -> Vec<f64> {
        vec![
            0.0,
            -0.0,
            1.0,
            -2.5,
            0.1,
            1.0 / 3.0,
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 3.0, // subnormal
            5e-324,                  // smallest subnormal
            -5e-324,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            1e-5,
            9.999999999999999e-6,
            1e16,
            9999999999999998.0,
            123_456_789.123_456_78,
            std::f64::consts::PI,
        ]
    }

    #[test]
    fn every_value_round_trips_bit_identically() {
        for v in awkward_values() {
            let s = format_f64(v);
            let back = parse_f64(&s).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:?} -> {s} -> {back:?}");
        }
        assert_eq!(format_f64(1e300), "1e300");
        assert_eq!(format_f64(-0.0), "-0");
        assert_eq!(format_f64(2.0), "2");
    }

    #[test]
    fn pseudo_random_bits_round_trip() {
        // A cheap xorshift over raw bit patterns: covers exponents and mantissas broadly.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut n = 0;
        while n < 20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            n += 1;
            let back = parse_f64(&format_f64(v)).unwrap();
            assert_eq!(back.to_bits(), v.to_bits());
        }
    }

    #[test]
    fn csv_round_trip_with_units() {
        let vals = awkward_values();
        let n = vals.len();
        let t = Table::new()
            .with("t", "sqrt(d/g)", (0..n).map(|i| i as f64 * 0.01).collect())
            .with("x_top", "d", vals.clone())
            .with("k_l", "m g d", vals.iter().rev().copied().collect())
            .with("K", "", vec![1.0; n]);
        let text = t.to_csv_string().unwrap();
        let header = text.lines().next().unwrap();
        assert_eq!(header, "t [sqrt(d/g)],x_top [d],k_l [m g d],K");
        let back = Table::from_csv_str(&text, Path::new("mem.csv")).unwrap();
        assert!(back.bit_eq(&t));
        assert_eq!(back.column("k_l").unwrap().unit, "m g d");
        assert_eq!(back.values("x_top").unwrap().len(), n);
        // And once more through the file system.
        let p = std::env::temp_dir().join(format!("sandpile-table-{}.csv", std::process::id()));
        t.write_csv(&p).unwrap();
        assert!(Table::read_csv(&p).unwrap().bit_eq(&t));
        // Compressed: the same table back, and the same bytes for the same table.
        let gz = p.with_extension("csv.gz");
        t.write_csv(&gz).unwrap();
        assert!(Table::read_csv(&gz).unwrap().bit_eq(&t));
        let first = std::fs::read(&gz).unwrap();
        t.write_csv(&gz).unwrap();
        assert_eq!(std::fs::read(&gz).unwrap(), first);
        assert!(first.len() < std::fs::read(&p).unwrap().len());
        let _ = std::fs::remove_file(&gz);
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn names_with_commas_and_quotes_survive() {
        let t = Table::new().with("a,b \"q\"", "m g d", vec![1.0, 2.0]);
        let back = Table::from_csv_str(&t.to_csv_string().unwrap(), Path::new("m")).unwrap();
        assert!(back.bit_eq(&t));
    }

    #[test]
    fn empty_and_zero_row_tables_round_trip() {
        let empty = Table::new();
        assert_eq!(empty.to_csv_string().unwrap(), "");
        assert!(Table::from_csv_str("", Path::new("m"))
            .unwrap()
            .bit_eq(&empty));
        let zero_rows = Table::new()
            .with("f", "1/sqrt(d/g)", vec![])
            .with("S", "", vec![]);
        let back =
            Table::from_csv_str(&zero_rows.to_csv_string().unwrap(), Path::new("m")).unwrap();
        assert!(back.bit_eq(&zero_rows));
        assert_eq!(back.n_rows(), 0);
    }

    #[test]
    fn non_finite_refused_naming_column_and_row() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let t = Table::new()
                .with("ok", "", vec![1.0, 2.0])
                .with("S", "", vec![1.0, bad]);
            let e = t.to_csv_string().unwrap_err().to_string();
            assert!(e.contains("`S`") && e.contains("row 1"), "{e}");
            let p = std::env::temp_dir().join("sandpile-never-written.csv");
            let e = t.write_csv(&p).unwrap_err().to_string();
            assert!(
                e.contains("`S`") && e.contains("sandpile-never-written"),
                "{e}"
            );
            assert!(!p.exists());
        }
        for cell in ["NaN", "inf", "-inf", "nan", "abc", ""] {
            let text = format!("x [d],y\n1,2\n3,{cell}\n");
            let e = Table::from_csv_str(&text, Path::new("bad.csv"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("bad.csv") && e.contains("`y`") && e.contains("row 1"),
                "{e}"
            );
        }
    }

    #[test]
    fn length_and_name_checks() {
        let mut t = Table::new();
        t.push("a", "d", vec![1.0, 2.0]).unwrap();
        assert!(t
            .push("b", "d", vec![1.0])
            .unwrap_err()
            .to_string()
            .contains("rows"));
        assert!(t.push("a", "d", vec![1.0, 2.0]).is_err());
        let ragged = Table::new().with("a", "", vec![1.0]).with("b", "", vec![]);
        assert!(ragged.validate().is_err());
        let bracket = Table::new().with("a[0]", "", vec![1.0]);
        assert!(bracket.validate().is_err());
        let e = t.column("zzz").unwrap_err().to_string();
        assert!(e.contains("zzz") && e.contains("a"), "{e}");
        let short_row = "a,b\n1\n";
        assert!(Table::from_csv_str(short_row, Path::new("m")).is_err());
    }
}
