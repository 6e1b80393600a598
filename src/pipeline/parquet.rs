//! The Parquet files ackertrack reads and writes. polars lives here and nowhere else.
//!
//! Schemas (units in the column names):
//! * design surface: `r3_m`, `aa_deg`, `r2_m`, `value`, `lock_radius_m` (Float64; null
//!   where the cell is not a buildable or admissible linkage);
//! * turn weights (read): `radius_m` (Float64, null for a straight), `length_m` (Float64),
//!   optionally `radius_se_m` and the `replicates` metadata;
//! * fitted segments and turn weights (written): the stage tables of `docs/cache.md`.

use super::inputs::InputError;
use crate::linkage::Surface;
use crate::weights::Weights;
use polars::prelude::*;
use std::io::Cursor;
use std::path::Path;

/// One column of a [`Table`].
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    /// Float64, no nulls.
    F64(Vec<f64>),
    /// Float64 with nulls.
    OptF64(Vec<Option<f64>>),
    /// UInt32.
    U32(Vec<u32>),
    /// String (UTF-8).
    Str(Vec<String>),
    /// Boolean.
    Bool(Vec<bool>),
}

impl ColumnData {
    fn len(&self) -> usize {
        match self {
            Self::F64(v) => v.len(),
            Self::OptF64(v) => v.len(),
            Self::U32(v) => v.len(),
            Self::Str(v) => v.len(),
            Self::Bool(v) => v.len(),
        }
    }
}

/// A stage's output as it goes to and from Parquet: named columns of equal length
/// and string key–value metadata (the cache key among them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Columns in order.
    pub columns: Vec<(String, ColumnData)>,
    /// File-level key–value metadata.
    pub metadata: Vec<(String, String)>,
}

impl Table {
    /// Adds a column.
    pub fn with(mut self, name: &str, data: ColumnData) -> Self {
        self.columns.push((name.to_string(), data));
        self
    }

    /// Adds a metadata entry.
    pub fn meta(mut self, key: &str, value: impl Into<String>) -> Self {
        self.metadata.push((key.to_string(), value.into()));
        self
    }

    /// Rows (the first column's length; 0 without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.1.len())
    }

    /// A metadata value.
    pub fn meta_value(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn column(&self, name: &str) -> Result<&ColumnData, String> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c)
            .ok_or_else(|| format!("no column `{name}`"))
    }

    /// A Float64 column that may hold nulls.
    pub fn opt_f64s(&self, name: &str) -> Result<Vec<Option<f64>>, String> {
        match self.column(name)? {
            ColumnData::F64(v) => Ok(v.iter().map(|&x| Some(x)).collect()),
            ColumnData::OptF64(v) => Ok(v.clone()),
            _ => Err(format!("column `{name}` is not Float64")),
        }
    }

    /// A Float64 column without nulls.
    pub fn f64s(&self, name: &str) -> Result<Vec<f64>, String> {
        self.opt_f64s(name)?
            .into_iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| format!("column `{name}` row {}: null", i + 1)))
            .collect()
    }

    /// A UInt32 column.
    pub fn u32s(&self, name: &str) -> Result<Vec<u32>, String> {
        match self.column(name)? {
            ColumnData::U32(v) => Ok(v.clone()),
            _ => Err(format!("column `{name}` is not UInt32")),
        }
    }

    /// A String column.
    pub fn strs(&self, name: &str) -> Result<Vec<String>, String> {
        match self.column(name)? {
            ColumnData::Str(v) => Ok(v.clone()),
            _ => Err(format!("column `{name}` is not String")),
        }
    }

    /// A Boolean column.
    pub fn bools(&self, name: &str) -> Result<Vec<bool>, String> {
        match self.column(name)? {
            ColumnData::Bool(v) => Ok(v.clone()),
            _ => Err(format!("column `{name}` is not Boolean")),
        }
    }
}

fn flat(e: PolarsError) -> String {
    e.to_string().replace('\n', " ")
}

/// Encodes a table as Parquet bytes, its metadata in the file's key–value metadata.
pub fn table_to_parquet(table: &Table) -> Result<Vec<u8>, String> {
    let columns = table
        .columns
        .iter()
        .map(|(name, data)| {
            let name = name.as_str().into();
            match data {
                ColumnData::F64(v) => Column::new(name, v),
                ColumnData::OptF64(v) => Column::new(name, v),
                ColumnData::U32(v) => Column::new(name, v),
                ColumnData::Str(v) => Column::new(name, v),
                ColumnData::Bool(v) => Column::new(name, v),
            }
        })
        .collect();
    let mut df = DataFrame::new_infer_height(columns).map_err(flat)?;
    let mut bytes = Vec::new();
    let kv =
        (!table.metadata.is_empty()).then(|| KeyValueMetadata::from_static(table.metadata.clone()));
    ParquetWriter::new(&mut bytes)
        .with_key_value_metadata(kv)
        .finish(&mut df)
        .map_err(flat)?;
    Ok(bytes)
}

/// Decodes Parquet bytes written by [`table_to_parquet`] (or any file of these types).
pub fn table_from_parquet(bytes: &[u8]) -> Result<Table, String> {
    let mut reader = ParquetReader::new(Cursor::new(bytes));
    let metadata = reader
        .get_metadata()
        .map_err(flat)?
        .key_value_metadata()
        .iter()
        .flatten()
        .filter(|kv| !kv.key.starts_with("ARROW:")) // the writer's own schema copy
        .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
        .collect();
    let df = reader.finish().map_err(flat)?;
    let mut columns = Vec::new();
    for c in df.columns() {
        let name = c.name().to_string();
        let data = match c.dtype() {
            DataType::Float64 => {
                let v: Vec<Option<f64>> = c.f64().map_err(flat)?.iter().collect();
                if v.iter().all(Option::is_some) {
                    ColumnData::F64(v.into_iter().flatten().collect())
                } else {
                    ColumnData::OptF64(v)
                }
            }
            DataType::UInt32 => ColumnData::U32(
                c.u32()
                    .map_err(flat)?
                    .iter()
                    .map(|v| v.ok_or_else(|| format!("column `{name}`: null")))
                    .collect::<Result<_, _>>()?,
            ),
            DataType::String => ColumnData::Str(
                c.str()
                    .map_err(flat)?
                    .iter()
                    .map(|v| {
                        v.map(str::to_string)
                            .ok_or_else(|| format!("column `{name}`: null"))
                    })
                    .collect::<Result<_, _>>()?,
            ),
            DataType::Boolean => ColumnData::Bool(
                c.bool()
                    .map_err(flat)?
                    .iter()
                    .map(|v| v.ok_or_else(|| format!("column `{name}`: null")))
                    .collect::<Result<_, _>>()?,
            ),
            other => return Err(format!("column `{name}` has an unsupported type {other}")),
        };
        columns.push((name, data));
    }
    Ok(Table { columns, metadata })
}

/// Writes a design surface atomically, with `value` converted by `value_to_edge`
/// (for example radians to degrees).
pub fn write_surface_parquet(
    path: &Path,
    surface: &Surface,
    value_to_edge: impl Fn(f64) -> f64,
) -> Result<(), InputError> {
    let cells = &surface.cells;
    let col = |v: Vec<Option<f64>>| ColumnData::OptF64(v);
    let table = Table::default()
        .with("r3_m", col(cells.iter().map(|c| Some(c.r3_m)).collect()))
        .with(
            "aa_deg",
            col(cells.iter().map(|c| Some(c.aa_rad.to_degrees())).collect()),
        )
        .with("r2_m", col(cells.iter().map(|c| c.r2_m).collect()))
        .with(
            "value",
            col(cells.iter().map(|c| c.value.map(&value_to_edge)).collect()),
        )
        .with(
            "lock_radius_m",
            col(cells.iter().map(|c| c.lock_radius_m).collect()),
        );
    write_table(path, &table)
}

/// Writes fitted segments: the fit stage's table (schema in `docs/cache.md`) without
/// the refits, so every row is a segment of the fit (`replicate` 0).
pub fn write_segments_parquet(
    path: &Path,
    fitted: &crate::fit::FittedCourse,
) -> Result<(), InputError> {
    let alone = crate::fit::FittedCourse {
        length_m: fitted.length_m,
        closed: fitted.closed,
        segments: fitted.segments.clone(),
        noise_m: fitted.noise_m,
        replicates: Vec::new(),
    };
    write_table(path, &super::stages::fitted_table(&alone))
}

/// Writes turn weights: the weights stage's table, binned by `bin_edges_m` (schema in
/// `docs/cache.md`).
pub fn write_weights_parquet(
    path: &Path,
    weights: &crate::weights::Weights,
    bin_edges_m: &[f64],
) -> Result<(), InputError> {
    write_table(path, &super::stages::weights_table(weights, bin_edges_m))
}

fn write_table(path: &Path, table: &Table) -> Result<(), InputError> {
    let bytes = table_to_parquet(table).map_err(|message| InputError::Invalid {
        path: path.to_path_buf(),
        message,
    })?;
    super::write_atomic(path, |w| std::io::Write::write_all(w, &bytes)).map_err(|source| {
        InputError::Read {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Reads turn weights from a Parquet file: `radius_m` and `length_m`, and what
/// `weights --out FILE.parquet` also writes, the optional `radius_se_m` column and
/// `replicates` metadata (the refits' weights, for the mileage interval).
pub fn read_weights_parquet(path: &Path) -> Result<Weights, InputError> {
    let invalid = |message: String| InputError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = ParquetReader::new(file);
    let metadata = reader.get_metadata().map_err(|e| polars_error(path, e))?;
    let meta = |key: &str| {
        metadata
            .key_value_metadata()
            .iter()
            .flatten()
            .find(|kv| kv.key == key)
            .and_then(|kv| kv.value.clone())
    };
    let (replicates, split) = (meta("replicates"), meta("split_turns"));
    let df = reader.finish().map_err(|e| polars_error(path, e))?;
    let column = |name: &str| -> Result<Option<Vec<Option<f64>>>, InputError> {
        let Ok(c) = df.column(name) else {
            return Ok(None);
        };
        let c = c
            .cast(&DataType::Float64)
            .map_err(|e| polars_error(path, e))?;
        Ok(Some(
            c.f64().map_err(|e| polars_error(path, e))?.iter().collect(),
        ))
    };
    let needed = |name: &str| {
        column(name)?.ok_or_else(|| {
            invalid(format!(
                "no column `{name}` (a weights file has radius_m, length_m)"
            ))
        })
    };
    let radius = needed("radius_m")?;
    let length = needed("length_m")?;
    let se = column("radius_se_m")?.unwrap_or_else(|| vec![None; radius.len()]);
    let rows = radius
        .iter()
        .zip(length)
        .enumerate()
        .map(|(i, (&r, l))| {
            l.map(|l| (r, l))
                .ok_or_else(|| invalid(format!("row {}: length_m is null", i + 1)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let replicates = replicates
        .map_or(Ok(Vec::new()), |json| super::stages::replicates_from(&json))
        .map_err(invalid)?;
    let w = Weights::from_rows(rows)
        .and_then(|w| w.with_row_radius_se(radius.iter().copied().zip(se)))
        .map_err(|e| invalid(e.to_string()))?;
    let split = super::stages::split_turns_from(split.as_deref().unwrap_or("[]"), w.turns().len())
        .map_err(invalid)?;
    let directions = match df.column("direction") {
        Err(_) => Vec::new(),
        Ok(c) => {
            let names: Vec<String> = c
                .str()
                .map_err(|e| polars_error(path, e))?
                .iter()
                .map(|s| s.unwrap_or("").to_string())
                .collect();
            super::stages::directions_from(&radius, &names).map_err(invalid)?
        }
    };
    Ok(w.with_replicates(replicates)
        .with_split(split)
        .with_directions(directions))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_type_round_trips_and_polars_reads_it() {
        let t = Table::default()
            .with("a_m", ColumnData::F64(vec![0.1, -0.0, f64::MAX, 1e-300]))
            .with(
                "b_m",
                ColumnData::OptF64(vec![Some(1.5), None, Some(f64::MIN_POSITIVE), None]),
            )
            .with("n", ColumnData::U32(vec![0, 1, u32::MAX, 7]))
            .with(
                "s",
                ColumnData::Str(vec![
                    "straight".into(),
                    "".into(),
                    "é × ü".into(),
                    "x".into(),
                ]),
            )
            .with("flag", ColumnData::Bool(vec![true, false, false, true]))
            .meta("ackertrack.key", "abc")
            .meta("note", "two words");
        let bytes = table_to_parquet(&t).unwrap();
        let back = table_from_parquet(&bytes).unwrap();
        assert_eq!(back, t);
        // Bit patterns survive (-0.0 included).
        assert_eq!(back.f64s("a_m").unwrap()[1].to_bits(), (-0.0f64).to_bits());
        // polars' own reader, on the same bytes.
        let df = ParquetReader::new(Cursor::new(&bytes)).finish().unwrap();
        assert_eq!(df.height(), 4);
        assert_eq!(df.column("b_m").unwrap().null_count(), 2);
        assert_eq!(df.column("n").unwrap().dtype(), &DataType::UInt32);
        assert_eq!(df.column("s").unwrap().str().unwrap().get(2), Some("é × ü"));
        assert!(table_from_parquet(&bytes[..bytes.len() / 2]).is_err());
    }
}
