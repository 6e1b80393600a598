//! Pipeline files: `pipelines/NAME.toml` declares one run.
//!
//! ```toml
//! venues = ["silesia-ring"]      # names under tracks/, or ["*"] for all of them
//! vehicles = ["psu-2010"]        # names under data/vehicles/ (or paths)
//!
//! [fit]                          # every stage table and key is optional
//! noise_m = 1.0
//! min_turn_deg = 10.0
//! threshold_sigmas = 3.0
//!
//! [weights]
//! bins_m = [0, 10, 15, 20, 30, 50, 75, 100, 150, inf]
//!
//! [optimize]
//! objective = "mileage"          # area | track | mileage
//! model = "paper"                # paper | induced
//! grid = 48
//! tolerance_scale = 1.0          # multiplies the vehicles' [build] tolerances (0: exact)
//!
//! [mileage]
//! interval_seed = 1
//!
//! [season]                       # one linkage for all the venues (a team builds one car)
//! event_weights = { silesia-ring = 2.0 }   # venues not named weigh 1
//!
//! [report]
//! enabled = true                 # `run` writes data/reports/NAME/
//! grid = 60                      # points per axis of the report's surfaces
//! ```
//!
//! `[ingest]` takes no keys: how a venue's trace is read (feature, direction) is the
//! venue's own, in its `venue.toml`.

use super::inputs::{parse_toml, InputError};
use crate::design::ObjectiveKind;
use crate::fit::FitOptions;
use crate::mileage::LossModel;
use crate::weights::DEFAULT_BIN_EDGES_M;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Objective {
    /// A_total, Eq. 13 (ignores the course).
    Area,
    /// E_total, Eq. 14.
    Track,
    /// Mileage lost, Eq. 17.
    Mileage,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum ModelName {
    Paper,
    Induced,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct IngestTable {}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FitTable {
    noise_m: Option<f64>,
    min_turn_deg: Option<f64>,
    threshold_sigmas: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct WeightsTable {
    bins_m: Option<Vec<f64>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct OptimizeTable {
    objective: Option<Objective>,
    model: Option<ModelName>,
    grid: Option<usize>,
    tolerance_scale: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct MileageTable {
    interval_seed: Option<u64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SeasonTable {
    #[serde(default)]
    event_weights: BTreeMap<String, f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ReportTable {
    enabled: Option<bool>,
    grid: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PipelineFile {
    venues: Vec<String>,
    vehicles: Vec<String>,
    #[serde(default)]
    #[allow(dead_code)] // no keys yet; accepted so every stage can be named
    ingest: IngestTable,
    #[serde(default)]
    fit: FitTable,
    #[serde(default)]
    weights: WeightsTable,
    #[serde(default)]
    optimize: OptimizeTable,
    #[serde(default)]
    mileage: MileageTable,
    season: Option<SeasonTable>,
    #[serde(default)]
    report: ReportTable,
}

/// A loaded, validated pipeline with every default filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct Pipeline {
    /// The file's stem.
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// Venue names, in order (`*` expanded).
    pub venues: Vec<String>,
    /// Vehicle names or paths.
    pub vehicles: Vec<String>,
    /// Fit parameters.
    pub fit: FitOptions,
    /// Histogram bin edges, metres.
    pub bins_m: Vec<f64>,
    /// Objective.
    pub objective: ObjectiveKind,
    /// Loss model.
    pub model: LossModel,
    /// Grid points per axis of the optimizer's basin scan.
    pub grid: usize,
    /// Multiplies every vehicle's build tolerances (0: an exact build).
    pub tolerance_scale: f64,
    /// Seed of the mileage interval's Monte Carlo.
    pub interval_seed: u64,
    /// Season event weights per venue (all venues), when a season optimum is wanted.
    pub season: Option<Vec<(String, f64)>>,
    /// Whether `run` writes the report.
    pub report: bool,
    /// Grid points per axis of the report's surfaces.
    pub report_grid: usize,
}

fn invalid(path: &Path, message: String) -> InputError {
    InputError::Invalid {
        path: path.to_path_buf(),
        message,
    }
}

/// Line of the first `key =` in `text`, for errors about a key's value.
fn line_of(text: &str, table: Option<&str>, key: &str) -> String {
    let mut in_table = table.is_none();
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            in_table = table.is_some_and(|name| t.trim_matches(['[', ']', ' ']) == name);
            continue;
        }
        if in_table && t.split('=').next().is_some_and(|k| k.trim() == key) {
            return format!("line {}: ", i + 1);
        }
    }
    String::new()
}

/// Reads `path`; `all_venues` lists `tracks/` for a `*`.
pub fn load_pipeline(path: &Path, all_venues: &[String]) -> Result<Pipeline, InputError> {
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let f: PipelineFile = parse_toml(path, &text)?;
    let bad = |table: Option<&str>, key: &str, what: String| {
        let at = line_of(&text, table, key);
        let name = table.map_or(key.to_string(), |t| format!("{t}.{key}"));
        invalid(path, format!("{at}`{name}` {what}"))
    };
    let mut venues = Vec::new();
    for v in &f.venues {
        if v == "*" {
            venues.extend(all_venues.iter().cloned());
        } else {
            venues.push(v.clone());
        }
    }
    venues.dedup();
    if venues.is_empty() {
        return Err(bad(None, "venues", "names no venue".into()));
    }
    if f.vehicles.is_empty() {
        return Err(bad(None, "vehicles", "names no vehicle".into()));
    }
    let d = FitOptions::default();
    let positive = |table: &str, key: &str, v: Option<f64>, default: f64| match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(bad(
            Some(table),
            key,
            format!("must be a positive number, not {x}"),
        )),
        Some(x) => Ok(x),
        None => Ok(default),
    };
    let fit = FitOptions {
        noise_m: positive("fit", "noise_m", f.fit.noise_m, d.noise_m)?,
        min_turn_deg: positive("fit", "min_turn_deg", f.fit.min_turn_deg, d.min_turn_deg)?,
        threshold_sigmas: positive(
            "fit",
            "threshold_sigmas",
            f.fit.threshold_sigmas,
            d.threshold_sigmas,
        )?,
        ..d
    };
    let bins_m = f
        .weights
        .bins_m
        .unwrap_or_else(|| DEFAULT_BIN_EDGES_M.to_vec());
    if bins_m.len() < 2
        || bins_m.windows(2).any(|w| !(w[0] < w[1]))
        || bins_m[0] < 0.0
        || bins_m[0].is_nan()
    {
        return Err(bad(
            Some("weights"),
            "bins_m",
            "must be at least two ascending edges from 0 or more (inf allowed last)".into(),
        ));
    }
    let grid = f
        .optimize
        .grid
        .unwrap_or(crate::linkage::Precision::default().grid);
    if !(4..=400).contains(&grid) {
        return Err(bad(
            Some("optimize"),
            "grid",
            format!("must be 4 to 400, not {grid}"),
        ));
    }
    let tolerance_scale = f.optimize.tolerance_scale.unwrap_or(1.0);
    if !(tolerance_scale.is_finite() && tolerance_scale >= 0.0) {
        return Err(bad(
            Some("optimize"),
            "tolerance_scale",
            format!("must be a number >= 0, not {tolerance_scale}"),
        ));
    }
    let season = match f.season {
        None => None,
        Some(s) => {
            for (v, w) in &s.event_weights {
                if !venues.contains(v) {
                    return Err(bad(
                        Some("season"),
                        "event_weights",
                        format!("names `{v}`, which is not one of the pipeline's venues"),
                    ));
                }
                if !(w.is_finite() && *w >= 0.0) {
                    return Err(bad(
                        Some("season"),
                        "event_weights",
                        format!("gives `{v}` the weight {w}; weights are 0 or more"),
                    ));
                }
            }
            let weights: Vec<(String, f64)> = venues
                .iter()
                .map(|v| (v.clone(), s.event_weights.get(v).copied().unwrap_or(1.0)))
                .collect();
            if weights.iter().all(|w| w.1 == 0.0) {
                return Err(bad(Some("season"), "event_weights", "are all zero".into()));
            }
            Some(weights)
        }
    };
    let report_grid = f.report.grid.unwrap_or(60);
    if !(8..=400).contains(&report_grid) {
        return Err(bad(
            Some("report"),
            "grid",
            format!("must be 8 to 400, not {report_grid}"),
        ));
    }
    Ok(Pipeline {
        tolerance_scale,
        report: f.report.enabled.unwrap_or(true),
        report_grid,
        name: path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("pipeline")
            .to_string(),
        path: path.to_path_buf(),
        venues,
        vehicles: f.vehicles,
        fit,
        bins_m,
        objective: match f.optimize.objective.unwrap_or(Objective::Mileage) {
            Objective::Area => ObjectiveKind::Area,
            Objective::Track => ObjectiveKind::Track,
            Objective::Mileage => ObjectiveKind::Mileage,
        },
        model: match f.optimize.model {
            Some(ModelName::Induced) => LossModel::Induced,
            _ => LossModel::Paper,
        },
        grid,
        interval_seed: f.mileage.interval_seed.unwrap_or(1),
        season,
    })
}

/// The pipeline files in `dir`, sorted.
pub fn pipeline_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// The text `venue add` writes: the new venue with one vehicle, defaults elsewhere.
pub fn single_venue_pipeline(venue: &str, vehicle: &str) -> String {
    format!(
        "# The venue {venue} with the vehicle {vehicle}; every stage at its defaults\n\
         # (see the README's \"Pipelines\" for the keys).\n\
         venues = [\"{venue}\"]\nvehicles = [\"{vehicle}\"]\n"
    )
}
