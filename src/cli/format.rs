//! Printing results as a table (default), JSON or CSV.

use serde::Serialize;
use std::fmt::Write as _;

/// How results are printed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned, human-readable text.
    #[default]
    Table,
    /// One JSON document.
    Json,
    /// The main rows as CSV.
    Csv,
}

/// A result that can be printed in every [`Format`].
pub trait Render: Serialize {
    /// `(key, value)` lines shown above the table.
    fn summary(&self) -> Vec<(&'static str, String)>;
    /// The main rows: a header and the cells, for the table and the CSV.
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>);
}

pub fn render(v: &impl Render, format: Format) -> anyhow::Result<String> {
    Ok(match format {
        Format::Json => serde_json::to_string_pretty(v)? + "\n",
        Format::Csv => {
            let (header, rows) = v.rows();
            let (header, rows) = if header.is_empty() {
                let s = v.summary();
                (
                    s.iter().map(|(k, _)| *k).collect(),
                    vec![s.into_iter().map(|(_, v)| v).collect()],
                )
            } else {
                (header, rows)
            };
            let mut w = csv::Writer::from_writer(Vec::new());
            w.write_record(&header)?;
            for r in rows {
                w.write_record(&r)?;
            }
            String::from_utf8(w.into_inner()?)?
        }
        Format::Table => {
            let mut out = String::new();
            let summary = v.summary();
            let width = summary.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
            for (k, val) in &summary {
                writeln!(out, "{k:<width$}  {val}")?;
            }
            let (header, rows) = v.rows();
            if !header.is_empty() {
                if !summary.is_empty() {
                    out.push('\n');
                }
                out.push_str(&table(&header, &rows));
            }
            out
        }
    })
}

/// Right-aligned columns under a header and a rule.
fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.len());
        }
    }
    let line = |cells: Vec<&str>| {
        cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
            + "\n"
    };
    let mut out = line(header.to_vec());
    out += &line(
        widths
            .iter()
            .map(|w| "-".repeat(*w))
            .collect::<Vec<_>>()
            .iter()
            .map(String::as_str)
            .collect(),
    );
    for r in rows {
        out += &line(r.iter().map(String::as_str).collect());
    }
    out
}

/// A number with `digits` decimals, or `-` for none.
pub fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}
