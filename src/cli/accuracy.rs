//! `fit-accuracy`: the fitter against synthetic courses, one row per noise level.

use super::format::Render;
use ackertrack::fit::FitOptions;
use ackertrack::synthetic::{accuracy_of, Accuracy, Tracing, VertexClass};
use anyhow::{bail, Result};
use serde::Serialize;

#[derive(Serialize)]
pub struct AccuracyRow {
    pub noise_m: f64,
    pub courses: usize,
    pub arcs_ge_30deg: usize,
    pub recall_pct: f64,
    pub unresolved_compound_halves: usize,
    pub recall_resolved_pct: f64,
    /// Turns holding an arc of at least 30° (a compound turn is one, a chicane two).
    pub turns_ge_30deg: usize,
    pub turn_recall_pct: f64,
    pub phantom_arcs: usize,
    pub phantom_arcs_on_straights: usize,
    pub radius_err_median_pct: f64,
    pub radius_err_p90_pct: f64,
    pub common_radius_err_median_pct: f64,
    pub common_radius_err_p90_pct: f64,
    pub oracle_radius_err_median_pct: f64,
    pub oracle_radius_err_p90_pct: f64,
    pub se95_coverage_pct: f64,
    /// Found arcs by the traced vertices on the true arc: ≤ 1, 2, 3, ≥ 4.
    pub by_vertices: Vec<VertexClassRow>,
    pub mileage_err_median_pct: f64,
    pub oracle_mileage_err_median_pct: f64,
    pub mileage_interval_coverage_pct: f64,
    pub mileage_interval_width_median_pct: f64,
}

#[derive(Serialize)]
pub struct VertexClassRow {
    pub vertices: &'static str,
    pub arcs: usize,
    /// Null where the class has no arcs.
    pub se95_coverage_pct: Option<f64>,
    pub tighter_pct: Option<f64>,
}

#[derive(Serialize)]
pub struct AccuracyOut {
    pub seed: u64,
    pub rows: Vec<AccuracyRow>,
}

impl From<Accuracy> for AccuracyRow {
    fn from(a: Accuracy) -> Self {
        Self {
            noise_m: a.noise_m,
            courses: a.courses,
            arcs_ge_30deg: a.arcs,
            recall_pct: 100.0 * a.recall,
            unresolved_compound_halves: a.unresolved,
            recall_resolved_pct: 100.0 * a.recall_resolved,
            turns_ge_30deg: a.turns,
            turn_recall_pct: 100.0 * a.turn_recall,
            phantom_arcs: a.phantoms,
            phantom_arcs_on_straights: a.phantoms_on_straights,
            radius_err_median_pct: 100.0 * a.radius_err.0,
            radius_err_p90_pct: 100.0 * a.radius_err.1,
            common_radius_err_median_pct: 100.0 * a.radius_err_common.0,
            common_radius_err_p90_pct: 100.0 * a.radius_err_common.1,
            oracle_radius_err_median_pct: 100.0 * a.oracle_err.0,
            oracle_radius_err_p90_pct: 100.0 * a.oracle_err.1,
            se95_coverage_pct: 100.0 * a.se_coverage,
            by_vertices: ["<=1", "2", "3", ">=4"]
                .into_iter()
                .zip(a.by_vertices)
                .map(|(vertices, c): (_, VertexClass)| VertexClassRow {
                    vertices,
                    arcs: c.arcs,
                    se95_coverage_pct: (c.arcs > 0).then_some(100.0 * c.coverage),
                    tighter_pct: (c.arcs > 0).then_some(100.0 * c.tighter),
                })
                .collect(),
            mileage_err_median_pct: 100.0 * a.mileage_err_median,
            oracle_mileage_err_median_pct: 100.0 * a.oracle_mileage_err_median,
            mileage_interval_coverage_pct: 100.0 * a.mileage_interval_coverage,
            mileage_interval_width_median_pct: 100.0 * a.mileage_interval_width,
        }
    }
}

impl Render for AccuracyOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![("seed", self.seed.to_string())]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec![
                "noise_m",
                "courses",
                "arcs",
                "recall%",
                "unresolved",
                "recall_res%",
                "turns",
                "turn_recall%",
                "phantoms",
                "ph_straight",
                "med_err%",
                "p90_err%",
                "common_med%",
                "common_p90%",
                "oracle_med%",
                "oracle_p90%",
                "se95_cov%",
                "se95_cov_1/2/3/4+v%",
                "mpg_err_med%",
                "oracle_mpg_med%",
                "mpg_int_cov%",
                "mpg_int_width%",
            ],
            self.rows
                .iter()
                .map(|r| {
                    vec![
                        format!("{}", r.noise_m),
                        r.courses.to_string(),
                        r.arcs_ge_30deg.to_string(),
                        format!("{:.1}", r.recall_pct),
                        r.unresolved_compound_halves.to_string(),
                        format!("{:.1}", r.recall_resolved_pct),
                        r.turns_ge_30deg.to_string(),
                        format!("{:.1}", r.turn_recall_pct),
                        r.phantom_arcs.to_string(),
                        r.phantom_arcs_on_straights.to_string(),
                        format!("{:.2}", r.radius_err_median_pct),
                        format!("{:.2}", r.radius_err_p90_pct),
                        format!("{:.2}", r.common_radius_err_median_pct),
                        format!("{:.2}", r.common_radius_err_p90_pct),
                        format!("{:.2}", r.oracle_radius_err_median_pct),
                        format!("{:.2}", r.oracle_radius_err_p90_pct),
                        format!("{:.1}", r.se95_coverage_pct),
                        r.by_vertices
                            .iter()
                            .map(|c| {
                                c.se95_coverage_pct
                                    .map_or_else(|| "-".into(), |p| format!("{p:.0}"))
                            })
                            .collect::<Vec<_>>()
                            .join("/"),
                        format!("{:.2}", r.mileage_err_median_pct),
                        format!("{:.2}", r.oracle_mileage_err_median_pct),
                        format!("{:.1}", r.mileage_interval_coverage_pct),
                        format!("{:.0}", r.mileage_interval_width_median_pct),
                    ]
                })
                .collect(),
        )
    }
}

pub fn run(
    courses: usize,
    seed: u64,
    noise_m: &[f64],
    logged_spacing_m: Option<f64>,
    fit: FitOptions,
) -> Result<AccuracyOut> {
    if courses == 0 || noise_m.iter().any(|n| n.is_nan() || *n <= 0.0) {
        bail!("--courses must be at least 1 and every --noise-m positive");
    }
    for (flag, v) in [
        ("--min-turn-deg", fit.min_turn_deg),
        ("--threshold-sigmas", fit.threshold_sigmas),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} must be a positive number, not {v}");
        }
    }
    let tracing = match logged_spacing_m {
        None => Tracing::Hand,
        Some(s) if s.is_finite() && s >= 0.25 => Tracing::Logged { spacing_m: s },
        Some(s) => bail!("--logged-spacing-m must be at least 0.25 m, not {s}"),
    };
    Ok(AccuracyOut {
        seed,
        rows: noise_m
            .iter()
            .map(|&noise_m| {
                let options = FitOptions { noise_m, ..fit };
                accuracy_of(courses, seed, tracing, &options).into()
            })
            .collect(),
    })
}
