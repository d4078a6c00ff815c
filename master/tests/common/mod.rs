//! Test helpers: the C test FMU (tests/c_fmu/mod.rs), scratch directories, CSV reading.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

#[path = "../c_fmu/mod.rs"]
mod c_fmu;
pub use c_fmu::*;

pub mod foreign;

/// The workspace root (the parent of master/).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Whether dist/ holds `<name>.fmu` for every name; says which are missing (the test that
/// asks then skips: `cargo run --release -p packaging` builds them).
pub fn have_dist(names: &[&str]) -> bool {
    let missing: Vec<_> = names
        .iter()
        .map(|n| root().join("dist").join(format!("{n}.fmu")))
        .filter(|p| !p.is_file())
        .collect();
    if !missing.is_empty() {
        eprintln!("skipped: {missing:?} missing (run `cargo run --release -p packaging`)");
    }
    missing.is_empty()
}

/// A fresh directory under the scratch directory.
pub fn fresh_dir(label: &str) -> PathBuf {
    let d = tempfile::Builder::new()
        .prefix(&format!("{label}-"))
        .tempdir_in(scratch())
        .unwrap();
    d.keep()
}

/// Reads a result.csv: header and rows (`True`/`False` read as 1/0).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| match v {
                    // `simulate` writes Booleans as FMPy does
                    "True" => 1.0,
                    "False" => 0.0,
                    v => v.parse::<f64>().unwrap(),
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// The column index of `name`.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// Path of the yawguard binary built for the tests.
pub fn yawguard() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_yawguard"))
}

/// Lists every path under `dir` (relative), sorted.
pub fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        if let Ok(rd) = std::fs::read_dir(d) {
            for e in rd.flatten() {
                let p = e.path();
                out.push(p.strip_prefix(base).unwrap().display().to_string());
                if p.is_dir() && !p.is_symlink() {
                    walk(base, &p, out);
                }
            }
        }
    }
    walk(dir, dir, &mut out);
    out.sort();
    out
}
