//! The Parquet files ackertrack reads and writes. polars lives here and nowhere else.
//!
//! Schemas (units in the column names):
//! * design surface: `r3_m`, `aa_deg`, `r2_m`, `value`, `lock_radius_m` (Float64; null
//!   where the cell is not a buildable or admissible linkage);
//! * turn weights: `radius_m` (Float64, null for a straight), `length_m` (Float64).

use super::inputs::InputError;
use crate::linkage::Surface;
use polars::prelude::*;
use std::path::Path;

/// Writes a design surface atomically, with `value` converted by `value_to_edge`
/// (for example radians to degrees).
pub fn write_surface_parquet(
    path: &Path,
    surface: &Surface,
    value_to_edge: impl Fn(f64) -> f64,
) -> Result<(), InputError> {
    let col = |name: &str, v: Vec<Option<f64>>| Column::new(name.into(), v);
    let cells = &surface.cells;
    let mut df = DataFrame::new_infer_height(vec![
        col("r3_m", cells.iter().map(|c| Some(c.r3_m)).collect()),
        col(
            "aa_deg",
            cells.iter().map(|c| Some(c.aa_rad.to_degrees())).collect(),
        ),
        col("r2_m", cells.iter().map(|c| c.r2_m).collect()),
        col(
            "value",
            cells.iter().map(|c| c.value.map(&value_to_edge)).collect(),
        ),
        col(
            "lock_radius_m",
            cells.iter().map(|c| c.lock_radius_m).collect(),
        ),
    ])
    .map_err(|e| polars_error(path, e))?;
    super::write_atomic(path, |w| {
        ParquetWriter::new(w)
            .finish(&mut df)
            .map(|_| ())
            .map_err(std::io::Error::other)
    })
    .map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads `(radius_m, length_m)` rows from a Parquet weights file.
pub fn read_weights_parquet(path: &Path) -> Result<Vec<(Option<f64>, f64)>, InputError> {
    let file = std::fs::File::open(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| polars_error(path, e))?;
    let column = |name: &str| -> Result<Vec<Option<f64>>, InputError> {
        let c = df.column(name).map_err(|_| InputError::Invalid {
            path: path.to_path_buf(),
            message: format!("no column `{name}` (a weights file has radius_m, length_m)"),
        })?;
        let c = c
            .cast(&DataType::Float64)
            .map_err(|e| polars_error(path, e))?;
        Ok(c.f64().map_err(|e| polars_error(path, e))?.iter().collect())
    };
    let radius = column("radius_m")?;
    let length = column("length_m")?;
    radius
        .into_iter()
        .zip(length)
        .enumerate()
        .map(|(i, (r, l))| {
            l.map(|l| (r, l)).ok_or_else(|| InputError::Invalid {
                path: path.to_path_buf(),
                message: format!("row {}: length_m is null", i + 1),
            })
        })
        .collect()
}

fn polars_error(path: &Path, e: PolarsError) -> InputError {
    InputError::Invalid {
        path: path.to_path_buf(),
        message: format!(
            "not a readable Parquet file: {}",
            e.to_string().replace('\n', " ")
        ),
    }
}
