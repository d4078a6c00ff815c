//! Learning-curve pictures (PNG) next to the CSV files.

use super::train::CurveRow;
use std::path::Path;

/// Writes the learning curve of a stage as a PNG. Not drawn yet: the PNG comes with the
/// shared `plot` crate (DECISIONS.md 6); the CSV beside it has every number.
pub fn learning_curve(_path: &Path, _title: &str, _rows: &[CurveRow]) -> anyhow::Result<()> {
    Ok(())
}
