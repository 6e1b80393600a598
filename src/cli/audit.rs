//! `fit-audit`: every line of a trace file fitted and self-checked
//! ([`ackertrack::fit::checks`]), one row per feature and a summary.

use super::format::Render;
use ackertrack::course::{every_course, TraceFormat};
use ackertrack::fit::checks::{check, CheckKind};
use ackertrack::fit::{fit, FitOptions};
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
pub struct AuditRow {
    pub feature: String,
    pub vertices: usize,
    pub closed: bool,
    pub segments: usize,
    /// Failures per check, in [`CheckKind::ALL`]'s order.
    pub failures: Vec<usize>,
    /// What failed, a line each (empty when it passes).
    pub messages: Vec<String>,
    /// Why the feature could not be fitted at all, if it could not.
    pub error: Option<String>,
}

#[derive(Serialize)]
pub struct CheckCount {
    pub check: &'static str,
    /// Features failing it.
    pub features: usize,
}

#[derive(Serialize)]
pub struct AuditOut {
    pub file: String,
    pub noise_m: f64,
    pub features: usize,
    /// Features failing at least one check (or not fitted).
    pub failing: usize,
    pub by_check: Vec<CheckCount>,
    pub rows: Vec<AuditRow>,
}

/// Fits and checks every line of `path`.
pub fn run(path: &Path, format: Option<TraceFormat>, options: FitOptions) -> Result<AuditOut> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let format = match format {
        Some(f) => f,
        None => TraceFormat::from_extension(
            &path
                .extension()
                .and_then(|e| e.to_str())
                .unwrap_or("")
                .to_ascii_lowercase(),
        )
        .with_context(|| format!("{}: unknown trace format (--input-format)", path.display()))?,
    };
    let courses = every_course(&bytes, format).with_context(|| format!("{}", path.display()))?;
    let rows: Vec<AuditRow> = courses
        .into_par_iter()
        .map(|(feature, course)| match course {
            Err(e) => AuditRow {
                feature,
                vertices: 0,
                closed: false,
                segments: 0,
                failures: vec![0; CheckKind::ALL.len()],
                messages: Vec::new(),
                error: Some(e.to_string()),
            },
            Ok(c) => {
                let f = fit(&c, &options);
                let failed = check(&c, &f, options.noise_m);
                AuditRow {
                    feature,
                    vertices: c.points.len(),
                    closed: c.closed,
                    segments: f.segments.len(),
                    failures: CheckKind::ALL
                        .iter()
                        .map(|k| failed.iter().filter(|x| x.kind == *k).count())
                        .collect(),
                    messages: failed.into_iter().map(|x| x.message).collect(),
                    error: None,
                }
            }
        })
        .collect();
    let by_check = CheckKind::ALL
        .iter()
        .enumerate()
        .map(|(i, k)| CheckCount {
            check: k.name(),
            features: rows.iter().filter(|r| r.failures[i] > 0).count(),
        })
        .collect();
    Ok(AuditOut {
        file: path.display().to_string(),
        noise_m: options.noise_m,
        features: rows.len(),
        failing: rows
            .iter()
            .filter(|r| r.error.is_some() || r.failures.iter().any(|&n| n > 0))
            .count(),
        by_check,
        rows,
    })
}

impl Render for AuditOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        let mut s = vec![
            ("file", self.file.clone()),
            ("features", self.features.to_string()),
            (
                "failing",
                format!(
                    "{} ({:.1} %)",
                    self.failing,
                    100.0 * self.failing as f64 / self.features.max(1) as f64
                ),
            ),
        ];
        for c in &self.by_check {
            s.push((c.check, format!("{} features", c.features)));
        }
        s
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        let mut header = vec!["feature", "vertices", "closed", "segments"];
        header.extend(CheckKind::ALL.iter().map(|k| k.name()));
        header.push("first_failure");
        (
            header,
            self.rows
                .iter()
                .map(|r| {
                    let mut row = vec![
                        r.feature.clone(),
                        r.vertices.to_string(),
                        r.closed.to_string(),
                        r.segments.to_string(),
                    ];
                    row.extend(r.failures.iter().map(|n| n.to_string()));
                    row.push(
                        r.error
                            .clone()
                            .or_else(|| r.messages.first().cloned())
                            .unwrap_or_default(),
                    );
                    row
                })
                .collect(),
        )
    }
}
