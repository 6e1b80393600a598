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
    let df = DataFrame::new_infer_height(vec![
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
    write_frame(path, df)
}

fn write_frame(path: &Path, mut df: DataFrame) -> Result<(), InputError> {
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

/// Writes fitted segments: `index` (UInt32), `kind`, `direction` (String), `radius_m`,
/// `radius_se_m` (Float64, null for straights), `length_m`, `turn_deg`, `start_m`,
/// `end_m`, `rms_m` (Float64).
pub fn write_segments_parquet(
    path: &Path,
    segments: &[crate::fit::Segment],
) -> Result<(), InputError> {
    let f = |name: &str, v: Vec<f64>| Column::new(name.into(), v);
    let o = |name: &str, v: Vec<Option<f64>>| Column::new(name.into(), v);
    let kind = |s: &crate::fit::Segment| format!("{:?}", s.kind).to_lowercase();
    let dir = |s: &crate::fit::Segment| format!("{:?}", s.direction).to_lowercase();
    let df = DataFrame::new_infer_height(vec![
        Column::new(
            "index".into(),
            segments.iter().map(|s| s.index as u32).collect::<Vec<_>>(),
        ),
        Column::new("kind".into(), segments.iter().map(kind).collect::<Vec<_>>()),
        Column::new(
            "direction".into(),
            segments.iter().map(dir).collect::<Vec<_>>(),
        ),
        o("radius_m", segments.iter().map(|s| s.radius_m).collect()),
        o(
            "radius_se_m",
            segments.iter().map(|s| s.radius_se_m).collect(),
        ),
        f("length_m", segments.iter().map(|s| s.length_m).collect()),
        f(
            "turn_deg",
            segments.iter().map(|s| s.turn_rad.to_degrees()).collect(),
        ),
        f("start_m", segments.iter().map(|s| s.start_m).collect()),
        f("end_m", segments.iter().map(|s| s.end_m).collect()),
        f("rms_m", segments.iter().map(|s| s.rms_m).collect()),
    ])
    .map_err(|e| polars_error(path, e))?;
    write_frame(path, df)
}

/// Writes turn weights: `radius_m` (null for the straight row), `radius_se_m`,
/// `length_m`, `weight` (all Float64), one row per turn and one for the straights.
pub fn write_weights_parquet(
    path: &Path,
    weights: &crate::weights::Weights,
) -> Result<(), InputError> {
    let t = weights.turns();
    let straight_m = weights.straight_weight() * weights.total_length_m();
    let mut radius: Vec<Option<f64>> = t.iter().map(|t| Some(t.radius_m)).collect();
    let mut se: Vec<Option<f64>> = t.iter().map(|t| t.radius_se_m).collect();
    let mut length: Vec<f64> = t.iter().map(|t| t.length_m).collect();
    let mut weight: Vec<f64> = t.iter().map(|t| t.weight).collect();
    radius.push(None);
    se.push(None);
    length.push(straight_m);
    weight.push(weights.straight_weight());
    let df = DataFrame::new_infer_height(vec![
        Column::new("radius_m".into(), radius),
        Column::new("radius_se_m".into(), se),
        Column::new("length_m".into(), length),
        Column::new("weight".into(), weight),
    ])
    .map_err(|e| polars_error(path, e))?;
    write_frame(path, df)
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
