//! What is sampled from a running scene (SPEC.md, Scene and Observables), as plain numbers.
//!
//! - apex: the centre of the highest mobile grain that touches another grain or a wall (2D:
//!   x_top, y_top);
//! - k_l, k_r: total kinetic energy, translational plus rotational, of the mobile grains with
//!   x < -d and with x > d [m g d];
//! - N_l, N_r: mobile grains with x < -1.5 d and x > 1.5 d;
//! - the number of mobile grains;
//! - the kinetic energy summed in x bins (for the space-time map of Fig. 8).
//!
//! Samples are collected into a [`Series`] of named columns with units, which writes itself as CSV.

use crate::dem::dim::Dim;
use crate::dem::grain::Grains;
use std::io::Write;
use std::path::Path;

/// One sample of the 2D observables.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time [sqrt(d/g)].
    pub t: f64,
    /// Apex x [d] (NaN-free: 0 when no grain touches another).
    pub x_top: f64,
    /// Apex height [d].
    pub y_top: f64,
    /// Kinetic energy of grains with x < -1 [m g d].
    pub k_l: f64,
    /// Kinetic energy of grains with x > 1 [m g d].
    pub k_r: f64,
    /// Grains with x < -1.5 [1].
    pub n_l: f64,
    /// Grains with x > 1.5 [1].
    pub n_r: f64,
    /// Mobile grains [1].
    pub n_grains: f64,
}

/// The 2D observables of `grains` at time `t` (in 3D, x is the first horizontal coordinate and the
/// apex height is z).
pub fn sample<D: Dim>(grains: &Grains<D>, t: f64) -> Sample {
    let mut s = Sample {
        t,
        y_top: f64::NEG_INFINITY,
        ..Default::default()
    };
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let x = D::x(grains.x[i]);
        let h = D::height(grains.x[i]);
        s.n_grains += 1.0;
        if grains.n_contacts[i] > 0 && h > s.y_top {
            s.y_top = h;
            s.x_top = x;
        }
        let ke = grains.kinetic_energy(i);
        if x < -1.0 {
            s.k_l += ke;
        } else if x > 1.0 {
            s.k_r += ke;
        }
        if x < -1.5 {
            s.n_l += 1.0;
        } else if x > 1.5 {
            s.n_r += 1.0;
        }
    }
    if s.y_top == f64::NEG_INFINITY {
        s.y_top = 0.0;
    }
    s
}

/// Kinetic energy [m g d] summed over mobile grains in `n_bins` x bins of width `bin` covering
/// [-n_bins bin / 2, n_bins bin / 2); grains outside are not counted.
pub fn ke_bins<D: Dim>(grains: &Grains<D>, bin: f64, n_bins: usize, out: &mut Vec<f64>) {
    out.clear();
    out.resize(n_bins, 0.0);
    let lo = -0.5 * n_bins as f64 * bin;
    for i in 0..grains.len() {
        if grains.is_fixed(i) {
            continue;
        }
        let k = ((D::x(grains.x[i]) - lo) / bin).floor();
        if k >= 0.0 && (k as usize) < n_bins {
            out[k as usize] += grains.kinetic_energy(i);
        }
    }
}

/// Columns of equal length, each with a name and a unit, written as CSV with `name [unit]`
/// headers. Floats are written in Rust's shortest round-trip form, so reading back is exact.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// (name, unit) per column.
    pub header: Vec<(String, String)>,
    /// Values per column.
    pub columns: Vec<Vec<f64>>,
}

impl Series {
    /// An empty series with these columns.
    pub fn new(header: &[(&str, &str)]) -> Self {
        Series {
            header: header
                .iter()
                .map(|(n, u)| (n.to_string(), u.to_string()))
                .collect(),
            columns: vec![Vec::new(); header.len()],
        }
    }

    /// The columns of the 2D observables.
    pub fn observables() -> Self {
        Series::new(&[
            ("t", "sqrt(d/g)"),
            ("x_top", "d"),
            ("y_top", "d"),
            ("k_l", "m g d"),
            ("k_r", "m g d"),
            ("n_l", "1"),
            ("n_r", "1"),
            ("n_grains", "1"),
        ])
    }

    /// Appends one row (one value per column).
    pub fn push(&mut self, row: &[f64]) {
        assert_eq!(row.len(), self.columns.len(), "row length");
        for (c, &v) in self.columns.iter_mut().zip(row) {
            c.push(v);
        }
    }

    /// Appends a [`Sample`] (to a series made by [`Series::observables`]).
    pub fn push_sample(&mut self, s: &Sample) {
        self.push(&[
            s.t, s.x_top, s.y_top, s.k_l, s.k_r, s.n_l, s.n_r, s.n_grains,
        ]);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|(n, _)| n == name)
            .map(|k| self.columns[k].as_slice())
    }

    /// The CSV text.
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        let head: Vec<String> = self
            .header
            .iter()
            .map(|(n, u)| format!("{n} [{u}]"))
            .collect();
        out.push_str(&head.join(","));
        out.push('\n');
        for r in 0..self.len() {
            for (k, c) in self.columns.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                out.push_str(&format!("{}", c[r]));
            }
            out.push('\n');
        }
        out
    }

    /// Writes the CSV atomically (a temporary file in the same folder, then a rename).
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        write_atomic(path, self.to_csv().as_bytes())
    }
}

/// Writes `bytes` to `path` atomically: a sibling temporary file, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}
