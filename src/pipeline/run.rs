//! Running a pipeline through the cache: keys first, then only what is missing, in
//! parallel.
//!
//! Stages and their keys (each also hashes its own name and version):
//!
//! | stage | per | parameters | inputs |
//! | --- | --- | --- | --- |
//! | `ingest` | venue | feature, reverse, format | the trace file's bytes |
//! | `fit` | venue | noise_m, min_turn_deg, threshold_sigmas | ingest |
//! | `weights` | venue | bins_m | fit |
//! | `optimize` | venue × vehicle | objective, model, grid, tolerance_scale | weights, vehicle |
//! | `mileage` | venue × vehicle | model, interval_seed | optimize, weights, vehicle |
//! | `season` | vehicle | objective, model, grid, tolerance_scale, event weights | every venue's weights, vehicle |
//! | `summary` | pipeline | pipeline name | every mileage and season entry |
//!
//! A vehicle's hash is that of its loaded value (the vehicle file and its tire file,
//! as parsed: comments and layout do not count). A warm run computes every key (reading
//! the trace files and vehicles), finds the summary in the cache and reads nothing else.

use super::cache::{content_hash, Cache, CacheError, KeyParts, Status};
use super::inputs::{load_vehicle, InputError};
use super::parquet::{ColumnData, Table};
use super::records::{DesignDetail, SeasonVenueRecord};
use super::spec::Pipeline;
use super::stages::{
    course_from, course_table, fitted_from, fitted_table, meta_f64, num, weights_from,
    weights_table,
};
use super::venue::{read_venue, trace_format};
use crate::course::{ingest, IngestOptions};
use crate::design::{
    assess, common_sweep, recommend, Assessment, Bound, DesignQuery, DesignRow, ObjectiveKind,
    Recommendation,
};
use crate::fit::{checks, fit};
use crate::linkage::{Axis, Layout, Linkage, NearOptimal, Optimum, Precision};
use crate::vehicle::Vehicle;
use crate::weights::Weights;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// `f` over `items` on one thread per core, in order. Plain threads pulling the next
/// index, not rayon tasks: a rayon worker blocked inside polars' own pool steals more
/// of our tasks onto its stack, and 500 venues of that overflow it.
fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                let r = f(item);
                results.lock().expect("not poisoned")[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .expect("not poisoned")
        .into_iter()
        .map(|r| r.expect("every item was mapped"))
        .collect()
}

/// Stage versions: bump one when its code changes what it computes.
pub const STAGE_VERSIONS: [(&str, u32); 8] = [
    ("ingest", 1),
    ("fit", 58),
    ("weights", 6),
    ("optimize", 2),
    ("mileage", 4),
    ("season", 2),
    ("summary", 2),
    ("report", 5),
];

fn version(stage: &str) -> u32 {
    STAGE_VERSIONS
        .iter()
        .find(|s| s.0 == stage)
        .map(|s| s.1)
        .expect("known stage")
}

/// A pipeline run failed: the message names the file or entry.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunError(pub String);

impl From<CacheError> for RunError {
    fn from(e: CacheError) -> Self {
        Self(e.to_string())
    }
}

impl From<InputError> for RunError {
    fn from(e: InputError) -> Self {
        Self(e.to_string())
    }
}

/// Where things are and how to run.
pub struct Context<'a> {
    /// `tracks/`.
    pub tracks_dir: PathBuf,
    /// `data/`.
    pub data_dir: PathBuf,
    /// The cache.
    pub cache: Cache,
    /// Recompute everything.
    pub force: bool,
    /// Where reports go (`DIR/PIPELINE/`); `None`: no report stage.
    pub reports_dir: Option<PathBuf>,
    /// The report goes into `reports_dir` itself, not a folder per pipeline.
    pub report_exact: bool,
    /// Warnings and notes for the user (stderr).
    pub warn: &'a (dyn Fn(String) + Sync),
    /// Called once per finished unit of work, with the number of units in the run.
    pub tick: &'a (dyn Fn(usize) + Sync),
}

/// How one entry was obtained.
#[derive(Clone, Debug, PartialEq)]
pub struct StageRecord {
    /// The stage.
    pub stage: String,
    /// Venue, vehicle or pipeline it is for.
    pub label: String,
    /// What happened.
    pub status: Status,
}

/// One row of a summary: a venue × vehicle, or a vehicle's season design (venue `season`).
/// An output record (serialised by the CLI), not a core type.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SummaryRow {
    /// Pipeline.
    pub pipeline: String,
    /// Venue, or `season`.
    pub venue: String,
    /// Vehicle.
    pub vehicle: String,
    /// Objective name.
    pub objective: String,
    /// Objective value at the optimum (deg·m, deg or MPG).
    pub objective_value: f64,
    /// Tie-rod length, metres.
    pub r3_m: f64,
    /// Ackermann angle, degrees.
    pub aa_deg: f64,
    /// Steering-arm length, metres.
    pub r2_m: f64,
    /// Mileage lost at the optimum (season: event-weighted mean), MPG.
    pub mpg_lost: f64,
    /// 95 % interval of it, when the radii have standard errors.
    pub mpg_lost_interval: Option<(f64, f64)>,
    /// Mileage lost by the vehicle's current linkage, MPG.
    pub current_mpg_lost: Option<f64>,
    /// What the near-optimal length range measures: `r3_m` (tie rod) or `r2_m` (arm).
    pub near_axis: String,
    /// Near-optimal length range along it, metres.
    pub near_x_m: (f64, f64),
    /// Near-optimal Ackermann-angle range, degrees.
    pub near_aa_deg: (f64, f64),
    /// MPG lost per mm of tie-rod error.
    pub mpg_per_mm_r3: Option<f64>,
    /// MPG lost per degree of Ackermann-angle error.
    pub mpg_per_deg_aa: Option<f64>,
    /// Build errors, bounds, layouts, the build sheet and a season's venues.
    #[serde(flatten)]
    pub detail: DesignDetail,
}

impl SummaryRow {
    /// The recommended linkage, rebuilt from its layout, arm length and angle.
    pub fn linkage(&self, track_m: f64) -> Result<Linkage, crate::linkage::LinkageError> {
        let layout = Layout::from_name(&self.detail.layout).unwrap_or(Layout::Behind);
        match layout {
            Layout::Behind => Linkage::from_tie_rod(track_m, self.r3_m, self.aa_deg.to_radians()),
            Layout::Ahead => {
                Linkage::from_arm_in(layout, track_m, self.r2_m, self.aa_deg.to_radians())
            }
        }
    }
}

/// What a run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    /// The pipeline.
    pub pipeline: String,
    /// Its summary.
    pub rows: Vec<SummaryRow>,
    /// Every entry the run touched.
    pub stages: Vec<StageRecord>,
}

struct VenueKeys {
    name: String,
    trace_path: PathBuf,
    format: crate::course::TraceFormat,
    feature: Option<String>,
    reverse: bool,
    ingest: KeyParts,
    fit: KeyParts,
    weights: KeyParts,
}

struct VehicleKeys {
    name: String,
    vehicle: Vehicle,
    hash: String,
}

/// Every key of a pipeline, computed from its inputs without running anything.
pub struct Plan {
    pipeline: Pipeline,
    venues: Vec<VenueKeys>,
    vehicles: Vec<VehicleKeys>,
    /// (venue index, vehicle index) → (optimize, mileage).
    pairs: Vec<(usize, usize, KeyParts, KeyParts)>,
    /// Per vehicle.
    seasons: Vec<KeyParts>,
    summary: KeyParts,
    /// The report, unless the pipeline turns it off.
    report: Option<KeyParts>,
}

/// Computes every key of `pipeline`: reads its venues' traces and its vehicles.
pub fn plan(ctx: &Context, pipeline: &Pipeline) -> Result<Plan, RunError> {
    let venues = par_map(&pipeline.venues, |name| venue_keys(ctx, pipeline, name))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let vehicles = pipeline
        .vehicles
        .iter()
        .map(|name| {
            let vehicle = load_vehicle(&ctx.data_dir, name)?;
            let hash = content_hash(format!("{vehicle:?}").as_bytes());
            Ok(VehicleKeys {
                name: vehicle.name.clone(),
                vehicle,
                hash,
            })
        })
        .collect::<Result<Vec<_>, RunError>>()?;
    let kind = pipeline.objective;
    let model = format!("{:?}", pipeline.model).to_lowercase();
    let mut pairs = Vec::new();
    for (vi, v) in venues.iter().enumerate() {
        for (ci, c) in vehicles.iter().enumerate() {
            let mut opt = KeyParts::new("optimize", version("optimize"))
                .str("objective", kind.name())
                .str("model", &model)
                .u64("grid", pipeline.grid as u64)
                .f64("tolerance_scale", pipeline.tolerance_scale)
                .input("vehicle", &c.hash);
            if kind != ObjectiveKind::Area {
                opt = opt.input("weights", &v.weights.key());
            }
            let mil = KeyParts::new("mileage", version("mileage"))
                .str("model", &model)
                .u64("interval_seed", pipeline.interval_seed)
                .input("optimize", &opt.key())
                .input("weights", &v.weights.key())
                .input("vehicle", &c.hash);
            pairs.push((vi, ci, opt, mil));
        }
    }
    let seasons = match &pipeline.season {
        None => Vec::new(),
        Some(events) => vehicles
            .iter()
            .map(|c| {
                let mut k = KeyParts::new("season", version("season"))
                    .str("objective", kind.name())
                    .str("model", &model)
                    .u64("grid", pipeline.grid as u64)
                    .f64("tolerance_scale", pipeline.tolerance_scale)
                    .str(
                        "venues",
                        &events
                            .iter()
                            .map(|e| e.0.as_str())
                            .collect::<Vec<_>>()
                            .join(","),
                    )
                    .f64s(
                        "event_weights",
                        &events.iter().map(|e| e.1).collect::<Vec<_>>(),
                    )
                    .input("vehicle", &c.hash);
                for v in &venues {
                    k = k.input(&format!("weights:{}", v.name), &v.weights.key());
                }
                k
            })
            .collect(),
    };
    let mut summary = KeyParts::new("summary", version("summary")).str("pipeline", &pipeline.name);
    for (vi, ci, _, mil) in &pairs {
        summary = summary.input(
            &format!("mileage:{}:{}", venues[*vi].name, vehicles[*ci].name),
            &mil.key(),
        );
    }
    for (ci, s) in seasons.iter().enumerate() {
        summary = summary.input(&format!("season:{}", vehicles[ci].name), &s.key());
    }
    let report = pipeline.report.then(|| {
        let mut k = KeyParts::new("report", version("report"))
            .u64("grid", pipeline.report_grid as u64)
            .input("summary", &summary.key());
        for v in &venues {
            k = k
                .input(&format!("ingest:{}", v.name), &v.ingest.key())
                .input(&format!("fit:{}", v.name), &v.fit.key())
                .input(&format!("weights:{}", v.name), &v.weights.key());
        }
        for c in &vehicles {
            k = k.input(&format!("vehicle:{}", c.name), &c.hash);
        }
        k
    });
    Ok(Plan {
        pipeline: pipeline.clone(),
        venues,
        vehicles,
        pairs,
        seasons,
        summary,
        report,
    })
}

fn venue_keys(ctx: &Context, p: &Pipeline, name: &str) -> Result<VenueKeys, RunError> {
    let toml = ctx.tracks_dir.join(name).join("venue.toml");
    if !toml.is_file() {
        return Err(RunError(format!(
            "{}: venue `{name}` has no {}",
            p.path.display(),
            toml.display()
        )));
    }
    let venue = read_venue(&toml)?;
    let trace_path = ctx.tracks_dir.join(name).join(&venue.trace);
    let format = trace_format(&trace_path, None)?;
    let bytes = std::fs::read(&trace_path).map_err(|source| InputError::Read {
        path: trace_path.clone(),
        source,
    })?;
    let ingest = KeyParts::new("ingest", version("ingest"))
        .str("feature", venue.feature.as_deref().unwrap_or(""))
        .bool("reverse", venue.reverse)
        .str("format", &format!("{format:?}").to_lowercase())
        .input("trace", &content_hash(&bytes));
    let fit = KeyParts::new("fit", version("fit"))
        .f64("noise_m", p.fit.noise_m)
        .f64("min_turn_deg", p.fit.min_turn_deg)
        .f64("threshold_sigmas", p.fit.threshold_sigmas)
        .u64("bootstrap_replicates", p.fit.bootstrap_replicates as u64)
        .input("course", &ingest.key());
    let weights = KeyParts::new("weights", version("weights"))
        .f64s("bins_m", &p.bins_m)
        .input("fit", &fit.key());
    Ok(VenueKeys {
        name: name.to_string(),
        trace_path,
        format,
        feature: venue.feature,
        reverse: venue.reverse,
        ingest,
        fit,
        weights,
    })
}

struct Recorder<'a> {
    ctx: &'a Context<'a>,
    records: Mutex<Vec<StageRecord>>,
}

impl Recorder<'_> {
    fn get(
        &self,
        parts: &KeyParts,
        label: &str,
        compute: impl FnOnce() -> Result<Table, RunError>,
    ) -> Result<Table, RunError> {
        let (t, status) =
            self.ctx
                .cache
                .get_or_compute(parts, label, self.ctx.force, self.ctx.warn, compute)?;
        self.note(&parts.stage, label, status);
        Ok(t)
    }

    fn note(&self, stage: &str, label: &str, status: Status) {
        self.records
            .lock()
            .expect("not poisoned")
            .push(StageRecord {
                stage: stage.to_string(),
                label: label.to_string(),
                status,
            });
    }
}

fn bad_entry<'a>(stage: &'a str, label: &'a str) -> impl Fn(String) -> RunError + 'a {
    move |e| RunError(format!("{stage} of {label}: {e}"))
}

/// Runs `plan`, computing only what the cache lacks.
pub fn execute(ctx: &Context, plan: &Plan) -> Result<RunReport, RunError> {
    let p = &plan.pipeline;
    let rec = Recorder {
        ctx,
        records: Mutex::new(Vec::new()),
    };
    let units = 1 + plan.venues.len() + plan.pairs.len() + plan.seasons.len();
    // Whether the report (when there is one) is in the cache and on disk as it listed.
    let report_fresh = match (ctx.report_dir(&p.name), &plan.report) {
        (Some(dir), Some(parts)) => ctx
            .cache
            .read(parts)
            .ok()
            .flatten()
            .is_some_and(|t| report_on_disk(&dir, &t)),
        _ => true,
    };
    if !ctx.force && report_fresh {
        if let Ok(Some(t)) = ctx.cache.read(&plan.summary) {
            let rows = summary_from(&t).map_err(bad_entry("summary", &p.name))?;
            for _ in 0..units {
                (ctx.tick)(units);
            }
            let mut stages = vec![StageRecord {
                stage: "summary".into(),
                label: p.name.clone(),
                status: Status::Cached,
            }];
            if ctx.reports_dir.is_some() && plan.report.is_some() {
                stages.push(StageRecord {
                    stage: "report".into(),
                    label: p.name.clone(),
                    status: Status::Cached,
                });
            }
            return Ok(RunReport {
                pipeline: p.name.clone(),
                rows,
                stages,
            });
        }
    }
    // Venues whose weights some missing entry needs.
    let need_all = ctx.force || plan.seasons.iter().any(|s| !ctx.cache.has(s));
    let needed: Vec<usize> = (0..plan.venues.len())
        .filter(|&vi| {
            need_all
                || plan
                    .pairs
                    .iter()
                    .any(|(v, _, _, mil)| *v == vi && !ctx.cache.has(mil))
        })
        .collect();
    let ingest_of = |vi: usize| -> Result<Table, RunError> {
        let v = &plan.venues[vi];
        rec.get(&v.ingest, &v.name, || {
            let bytes = std::fs::read(&v.trace_path).map_err(|source| InputError::Read {
                path: v.trace_path.clone(),
                source,
            })?;
            let course = ingest(
                &bytes,
                v.format,
                &IngestOptions {
                    feature: v.feature.clone(),
                    reverse: v.reverse,
                },
            )
            .map_err(|e| RunError(format!("{}: {e}", v.trace_path.display())))?;
            for w in &course.warnings {
                (ctx.warn)(format!("warning: {}: {w}", v.trace_path.display()));
            }
            Ok(course_table(&course))
        })
    };
    let fit_from = |vi: usize, course: &Table| -> Result<Table, RunError> {
        let v = &plan.venues[vi];
        let course = course_from(course).map_err(bad_entry("ingest", &v.name))?;
        let fitted = fit(&course, &p.fit);
        // One line per check (`fit` lists every failure).
        for line in checks::summarise(&checks::check(&course, &fitted, p.fit.noise_m)) {
            (ctx.warn)(format!("warning: {}: {line}", v.trace_path.display()));
        }
        Ok(fitted_table(&fitted))
    };
    let weights_from_fit = |vi: usize, fitted: &Table| -> Result<Table, RunError> {
        let v = &plan.venues[vi];
        let fitted = fitted_from(fitted).map_err(bad_entry("fit", &v.name))?;
        let w = Weights::from_fit(&fitted)
            .map_err(|e| RunError(format!("{}: {e}", v.trace_path.display())))?;
        Ok(weights_table(&w, &p.bins_m))
    };
    // Upstream entries are read only when the one below them is missing.
    let venue_weights = |vi: usize| -> Result<Weights, RunError> {
        let v = &plan.venues[vi];
        let t = rec.get(&v.weights, &v.name, || {
            let fitted = rec.get(&v.fit, &v.name, || fit_from(vi, &ingest_of(vi)?))?;
            weights_from_fit(vi, &fitted)
        })?;
        weights_from(&t).map_err(bad_entry("weights", &v.name))
    };
    let prepared: BTreeMap<usize, Weights> = par_map(&needed, |&vi| {
        let w = venue_weights(vi);
        (ctx.tick)(units);
        w.map(|w| (vi, w))
    })
    .into_iter()
    .collect::<Result<_, _>>()?;
    let weights_of = |vi: usize| -> Result<Weights, RunError> {
        match prepared.get(&vi) {
            Some(w) => Ok(w.clone()),
            None => venue_weights(vi),
        }
    };
    for _ in needed.len()..plan.venues.len() {
        (ctx.tick)(units);
    }
    let kind = p.objective;
    let mileage_tables: Vec<Table> = par_map(&plan.pairs, |(vi, ci, opt, mil)| {
        let (venue, car) = (&plan.venues[*vi], &plan.vehicles[*ci]);
        let label = format!("{} × {}", venue.name, car.name);
        let t = rec.get(mil, &label, || {
            let events = [(weights_of(*vi)?, 1.0)];
            let v = &car.vehicle;
            let q = query(v, &events, p);
            let o = rec.get(opt, &label, || {
                let r = recommend(&q).map_err(|e| RunError(format!("optimizing {label}: {e}")))?;
                Ok(optimum_table(&r, kind))
            })?;
            let r = recommendation_from(&o, v, kind).map_err(bad_entry("optimize", &label))?;
            mileage_table(&q, &r, p, &label)
        })?;
        (ctx.tick)(units);
        Ok(t)
    })
    .into_iter()
    .collect::<Result<_, RunError>>()?;
    let season_tables: Vec<Table> = plan
        .seasons
        .iter()
        .enumerate()
        .map(|(ci, s)| {
            let car = &plan.vehicles[ci];
            let label = format!("season × {}", car.name);
            let t = rec.get(s, &label, || {
                let events: Vec<(Weights, f64)> = p
                    .season
                    .as_ref()
                    .expect("seasons come from the pipeline's [season]")
                    .iter()
                    .enumerate()
                    .map(|(vi, (_, e))| Ok((weights_of(vi)?, *e)))
                    .collect::<Result<_, RunError>>()?;
                let v = &car.vehicle;
                let q = query(v, &events, p);
                let r = recommend(&q).map_err(|e| RunError(format!("optimizing {label}: {e}")))?;
                season_table(&q, &r, &plan.venues, p, &label)
            })?;
            (ctx.tick)(units);
            Ok(t)
        })
        .collect::<Result<_, RunError>>()?;
    let summary = rec.get(&plan.summary, &p.name, || {
        let mut rows = Vec::new();
        for ((vi, ci, _, _), t) in plan.pairs.iter().zip(&mileage_tables) {
            let label = format!("{} × {}", plan.venues[*vi].name, plan.vehicles[*ci].name);
            rows.push(
                row_from_mileage(t, p, &plan.venues[*vi].name, &plan.vehicles[*ci].name)
                    .map_err(bad_entry("mileage", &label))?,
            );
        }
        for (ci, t) in season_tables.iter().enumerate() {
            let label = format!("season × {}", plan.vehicles[ci].name);
            let mut row = row_from_mileage(t, p, "season", &plan.vehicles[ci].name)
                .map_err(bad_entry("season", &label))?;
            // Each venue's own design beside the season's.
            for sv in &mut row.detail.season_venues {
                if let Some(own) = rows
                    .iter()
                    .find(|r| r.venue == sv.venue && r.vehicle == plan.vehicles[ci].name)
                {
                    sv.own_mpg_lost = Some(own.mpg_lost);
                    sv.own_expected_mpg_lost = own.detail.expected_mpg_lost;
                }
            }
            rows.push(row);
        }
        Ok(summary_table(&rows))
    })?;
    (ctx.tick)(units);
    let rows = summary_from(&summary).map_err(bad_entry("summary", &p.name))?;
    if let (Some(dir), Some(parts)) = (ctx.report_dir(&p.name), &plan.report) {
        if ctx.force || !report_fresh {
            // Forced: a listed file may be missing even where the entry is cached.
            let (_, status) = ctx
                .cache
                .get_or_compute(parts, &p.name, true, ctx.warn, || {
                    // Every venue's course, fit and weights, read (or computed) in turn.
                    let venues = par_map(&(0..plan.venues.len()).collect::<Vec<_>>(), |&vi| {
                        let v = &plan.venues[vi];
                        let ing = ingest_of(vi)?;
                        let fitted = rec.get(&v.fit, &v.name, || fit_from(vi, &ing))?;
                        let w = rec.get(&v.weights, &v.name, || weights_from_fit(vi, &fitted))?;
                        Ok((
                            course_from(&ing).map_err(bad_entry("ingest", &v.name))?,
                            fitted_from(&fitted).map_err(bad_entry("fit", &v.name))?,
                            weights_from(&w).map_err(bad_entry("weights", &v.name))?,
                        ))
                    })
                    .into_iter()
                    .collect::<Result<Vec<_>, RunError>>()?;
                    let pairs: Vec<crate::report::ReportPair> = plan
                        .pairs
                        .iter()
                        .zip(&rows)
                        .map(|((vi, ci, _, _), row)| {
                            let v = &plan.vehicles[*ci].vehicle;
                            let (course, fitted, weights) = &venues[*vi];
                            let fit_checks = checks::check(course, fitted, p.fit.noise_m)
                                .into_iter()
                                .map(|c| c.message)
                                .collect();
                            let optimum = row
                                .linkage(v.chassis.track_m())
                                .map_err(|e| RunError(format!("summary of {}: {e}", p.name)))?;
                            Ok(crate::report::ReportPair {
                                inputs: crate::report::data::PairInputs {
                                    venue: &plan.venues[*vi].name,
                                    vehicle: v,
                                    weights,
                                    bins_m: &p.bins_m,
                                    optimum,
                                    near: (row.near_axis == "r3_m")
                                        .then_some((row.near_x_m, row.near_aa_deg)),
                                    model: p.model,
                                    grid: p.report_grid,
                                },
                                course,
                                fitted,
                                row,
                                fit_checks,
                            })
                        })
                        .collect::<Result<_, RunError>>()?;
                    let written = crate::report::write_report(&dir, &p.name, &rows, &pairs)
                        .map_err(RunError)?;
                    Ok::<_, RunError>(
                        Table::default()
                            .with(
                                "file",
                                ColumnData::Str(written.iter().map(|w| w.file.clone()).collect()),
                            )
                            .with(
                                "blake3",
                                ColumnData::Str(written.iter().map(|w| w.blake3.clone()).collect()),
                            ),
                    )
                })?;
            rec.note("report", &p.name, status);
        } else {
            rec.note("report", &p.name, Status::Cached);
        }
    }
    let mut stages = rec.records.into_inner().expect("not poisoned");
    let order = |s: &str| STAGE_VERSIONS.iter().position(|v| v.0 == s).unwrap_or(99);
    stages.sort_by(|a, b| {
        order(&a.stage)
            .cmp(&order(&b.stage))
            .then(a.label.cmp(&b.label))
    });
    // An entry read twice (for the weights, then for the report) is reported once, by
    // what happened to it first.
    stages.dedup_by(|b, a| a.stage == b.stage && a.label == b.label);
    Ok(RunReport {
        pipeline: p.name.clone(),
        rows,
        stages,
    })
}

impl Context<'_> {
    /// The folder of `pipeline`'s report, when this run writes reports.
    pub fn report_dir(&self, pipeline: &str) -> Option<PathBuf> {
        self.reports_dir.as_ref().map(|dir| {
            if self.report_exact {
                dir.clone()
            } else {
                dir.join(pipeline)
            }
        })
    }
}

/// Whether every file a report entry lists is in `dir` with the same content.
fn report_on_disk(dir: &std::path::Path, t: &Table) -> bool {
    let (Ok(files), Ok(hashes)) = (t.strs("file"), t.strs("blake3")) else {
        return false;
    };
    files
        .iter()
        .zip(&hashes)
        .all(|(f, h)| std::fs::read(dir.join(f)).is_ok_and(|b| &content_hash(&b) == h))
}

/// The design query of pipeline `p` for `v` on `events`.
fn query<'a>(v: &'a Vehicle, events: &'a [(Weights, f64)], p: &Pipeline) -> DesignQuery<'a> {
    DesignQuery {
        vehicle: v,
        events,
        objective: p.objective,
        model: p.model,
        sweep: common_sweep(v),
        precision: Precision {
            grid: p.grid,
            ..Precision::default()
        },
        tolerance_scale: p.tolerance_scale,
    }
}

/// The optimize stage's table: one row per design (`design`: `recommended`, `nominal`,
/// `layout:behind`, `layout:ahead`) with `layout`, `from` (`r3` or `r2`: the length the
/// linkage is rebuilt from, as the search built it), `r3_m`, `aa_deg`, `r2_m`,
/// `objective_value` (edge units); metadata `objective`, `robust`, `at_bound` (JSON
/// names), the recommended design's near-optimal region (`near_axis`, `near_lo_m`,
/// `near_hi_m`, `near_aa_lo_deg`, `near_aa_hi_deg`) and `objective_value`.
fn optimum_table(r: &Recommendation, kind: ObjectiveKind) -> Table {
    let mut designs: Vec<(String, &Optimum)> = vec![
        ("recommended".into(), &r.recommended),
        ("nominal".into(), &r.nominal),
    ];
    for (layout, o) in &r.layouts {
        designs.push((format!("layout:{}", layout.name()), o));
    }
    let col =
        |f: &dyn Fn(&Optimum) -> f64| ColumnData::F64(designs.iter().map(|d| f(d.1)).collect());
    let from = |o: &Optimum| match o.near.axis {
        Axis::TieRod => "r3",
        Axis::Arm(_) => "r2",
    };
    let n = &r.recommended.near;
    Table::default()
        .with(
            "design",
            ColumnData::Str(designs.iter().map(|d| d.0.clone()).collect()),
        )
        .with(
            "layout",
            ColumnData::Str(
                designs
                    .iter()
                    .map(|d| d.1.linkage.layout().name().into())
                    .collect(),
            ),
        )
        .with(
            "from",
            ColumnData::Str(designs.iter().map(|d| from(d.1).into()).collect()),
        )
        .with("r3_m", col(&|o| o.linkage.r3_m()))
        .with("aa_deg", col(&|o| o.linkage.aa_rad().to_degrees()))
        .with("r2_m", col(&|o| o.linkage.r2_m()))
        .with("objective_value", col(&|o| kind.to_edge(o.value)))
        .meta("objective", kind.name())
        .meta("robust", r.robust.to_string())
        .meta(
            "at_bound",
            serde_json::to_string(&r.at_bound.iter().map(|b| b.name()).collect::<Vec<_>>())
                .expect("strings serialise"),
        )
        .meta(
            "near_axis",
            if from(&r.recommended) == "r3" {
                "r3_m"
            } else {
                "r2_m"
            },
        )
        .meta("near_lo_m", num(n.x_m.0))
        .meta("near_hi_m", num(n.x_m.1))
        .meta("near_aa_lo_deg", num(n.aa_rad.0.to_degrees()))
        .meta("near_aa_hi_deg", num(n.aa_rad.1.to_degrees()))
        .meta("objective_value", num(kind.to_edge(r.recommended.value)))
}

/// The recommendation back from the optimize stage's table.
fn recommendation_from(
    t: &Table,
    v: &Vehicle,
    kind: ObjectiveKind,
) -> Result<Recommendation, String> {
    let (design, layout, from) = (t.strs("design")?, t.strs("layout")?, t.strs("from")?);
    let (r3, aa, r2, value) = (
        t.f64s("r3_m")?,
        t.f64s("aa_deg")?,
        t.f64s("r2_m")?,
        t.f64s("objective_value")?,
    );
    let track = v.chassis.track_m();
    let mut out: Vec<(String, Optimum)> = Vec::new();
    for i in 0..design.len() {
        let lay = Layout::from_name(&layout[i])
            .ok_or_else(|| format!("unknown layout `{}`", layout[i]))?;
        let aa_rad = aa[i].to_radians();
        let (linkage, axis) = match from[i].as_str() {
            "r3" => (
                Linkage::from_tie_rod_in(lay, track, r3[i], aa_rad),
                Axis::TieRod,
            ),
            _ => (
                Linkage::from_arm_in(lay, track, r2[i], aa_rad),
                Axis::Arm(lay),
            ),
        };
        let linkage = linkage.map_err(|e| e.to_string())?;
        out.push((
            design[i].clone(),
            Optimum {
                linkage,
                value: kind.from_edge(value[i]),
                near: NearOptimal {
                    threshold: f64::NAN,
                    axis,
                    x_m: (axis.of(&linkage), axis.of(&linkage)),
                    aa_rad: (aa_rad, aa_rad),
                },
            },
        ));
    }
    let get = |name: &str| {
        out.iter()
            .find(|d| d.0 == name)
            .map(|d| d.1)
            .ok_or_else(|| format!("no `{name}` design"))
    };
    let mut recommended = get("recommended")?;
    recommended.near.x_m = (meta_f64(t, "near_lo_m")?, meta_f64(t, "near_hi_m")?);
    recommended.near.aa_rad = (
        meta_f64(t, "near_aa_lo_deg")?.to_radians(),
        meta_f64(t, "near_aa_hi_deg")?.to_radians(),
    );
    let at_bound: Vec<String> = serde_json::from_str(t.meta_value("at_bound").unwrap_or("[]"))
        .map_err(|e| format!("metadata `at_bound`: {e}"))?;
    Ok(Recommendation {
        recommended,
        nominal: get("nominal")?,
        layouts: out
            .iter()
            .filter_map(|(name, o)| {
                let l = Layout::from_name(name.strip_prefix("layout:")?)?;
                Some((l, *o))
            })
            .collect(),
        robust: t.meta_value("robust") == Some("true"),
        at_bound: at_bound
            .iter()
            .map(|b| Bound::from_name(b).ok_or_else(|| format!("unknown bound `{b}`")))
            .collect::<Result<_, _>>()?,
    })
}

/// Mileage of one venue × vehicle (or of a season): rows `recommended`, `nominal`,
/// `current` (when the vehicle has one) and `layout:NAME` per layout searched, with
/// `linkage` (String), `layout`, `r3_m`, `aa_deg`, `r2_m`, `mpg_lost`, `mpg_lost_pct`,
/// `e_total_deg`, `mpg_lost_lo`, `mpg_lost_hi`, `mpg_per_mm_r3`, `mpg_per_deg_aa`,
/// `expected_mpg_lost`, `p90_mpg_lost` (Float64, null where not known); metadata
/// `detail` (JSON: [`DesignDetail`]) and the optimize stage's summary values.
fn mileage_table(
    q: &DesignQuery,
    r: &Recommendation,
    p: &Pipeline,
    label: &str,
) -> Result<Table, RunError> {
    let a: Assessment = assess(q, r, p.interval_seed)
        .ok_or_else(|| RunError(format!("{label}: no course to price the design on")))?
        .map_err(|e| {
            RunError(format!(
                "the recommended linkage of {label} cannot steer: {e}"
            ))
        })?;
    let mut rows: Vec<(String, &DesignRow)> = vec![
        ("recommended".into(), &a.recommended),
        ("nominal".into(), &a.nominal),
    ];
    if let Some(c) = &a.current {
        rows.push(("current".into(), c));
    }
    for (layout, d) in &a.layouts {
        rows.push((format!("layout:{}", layout.name()), d));
    }
    let opt = |f: &dyn Fn(&DesignRow) -> Option<f64>| {
        ColumnData::OptF64(rows.iter().map(|(_, d)| f(d)).collect())
    };
    let t = Table::default()
        .with(
            "linkage",
            ColumnData::Str(rows.iter().map(|r| r.0.clone()).collect()),
        )
        .with(
            "layout",
            ColumnData::Str(
                rows.iter()
                    .map(|r| r.1.linkage.layout().name().into())
                    .collect(),
            ),
        )
        .with("r3_m", opt(&|d| Some(d.linkage.r3_m())))
        .with("aa_deg", opt(&|d| Some(d.linkage.aa_rad().to_degrees())))
        .with("r2_m", opt(&|d| Some(d.linkage.r2_m())))
        .with("mpg_lost", opt(&|d| Some(d.mpg_lost)))
        .with("mpg_lost_pct", opt(&|d| Some(d.mpg_lost_pct)))
        .with("e_total_deg", opt(&|d| Some(d.e_total_rad.to_degrees())))
        .with("mpg_lost_lo", opt(&|d| d.interval.map(|i| i.0)))
        .with("mpg_lost_hi", opt(&|d| d.interval.map(|i| i.1)))
        .with(
            "mpg_per_mm_r3",
            opt(&|d| d.sensitivity.map(|s| s.mpg_per_mm_r3)),
        )
        .with(
            "mpg_per_deg_aa",
            opt(&|d| d.sensitivity.map(|s| s.mpg_per_deg_aa)),
        )
        .with(
            "expected_mpg_lost",
            opt(&|d| Some(d.build.expected_mpg).filter(|x| x.is_finite())),
        )
        .with(
            "p90_mpg_lost",
            opt(&|d| Some(d.build.p90_mpg).filter(|x| x.is_finite())),
        )
        .meta(
            "detail",
            serde_json::to_string(&DesignDetail::of(r, &a)).expect("records serialise"),
        );
    Ok(with_optimum_meta(t, &optimum_table(r, q.objective)))
}

/// The season design: [`mileage_table`] over the events, and metadata `season_venues`
/// (JSON: per venue, its event weight and the season design's nominal and expected loss
/// there).
fn season_table(
    q: &DesignQuery,
    r: &Recommendation,
    venues: &[VenueKeys],
    p: &Pipeline,
    label: &str,
) -> Result<Table, RunError> {
    let l = &r.recommended.linkage;
    let mut per_venue = Vec::new();
    for (vk, (w, e)) in venues.iter().zip(q.events) {
        let one = [(w.clone(), *e)];
        let sub = DesignQuery { events: &one, ..*q };
        let miss = || RunError(format!("the season design cannot steer {}", vk.name));
        per_venue.push(SeasonVenueRecord {
            venue: vk.name.clone(),
            event_weight: *e,
            mpg_lost: sub.nominal_loss(l).ok_or_else(miss)?,
            expected_mpg_lost: sub.expected_loss(l, q.tolerance_scale).ok_or_else(miss)?,
            own_mpg_lost: None,
            own_expected_mpg_lost: None,
        });
    }
    Ok(mileage_table(q, r, p, label)?.meta(
        "season_venues",
        serde_json::to_string(&per_venue).expect("records serialise"),
    ))
}

/// `t` with the optimize table's metadata (objective value, near-optimal region,
/// bounds), so a summary needs no other entry.
fn with_optimum_meta(mut t: Table, optimum: &Table) -> Table {
    for (k, v) in &optimum.metadata {
        t = t.meta(k, v.clone());
    }
    t
}

/// A summary row from a mileage or season entry (its `recommended` row).
fn row_from_mileage(
    t: &Table,
    p: &Pipeline,
    venue: &str,
    vehicle: &str,
) -> Result<SummaryRow, String> {
    let kind = p.objective;
    let which = t.strs("linkage")?;
    let col = |k: &str| t.opt_f64s(k);
    let at = |k: &str, row: &str| -> Result<Option<f64>, String> {
        let c = col(k)?;
        Ok(which
            .iter()
            .position(|w| w == row)
            .and_then(|i| c.get(i).copied().flatten()))
    };
    let need = |k: &str| at(k, "recommended")?.ok_or_else(|| format!("no recommended `{k}`"));
    let mut detail: DesignDetail = serde_json::from_str(t.meta_value("detail").unwrap_or("{}"))
        .map_err(|e| format!("metadata `detail`: {e}"))?;
    if let Some(sv) = t.meta_value("season_venues") {
        detail.season_venues =
            serde_json::from_str(sv).map_err(|e| format!("metadata `season_venues`: {e}"))?;
    }
    Ok(SummaryRow {
        pipeline: p.name.clone(),
        venue: venue.into(),
        vehicle: vehicle.into(),
        objective: kind.name().into(),
        objective_value: meta_f64(t, "objective_value")?,
        r3_m: need("r3_m")?,
        aa_deg: need("aa_deg")?,
        r2_m: need("r2_m")?,
        mpg_lost: need("mpg_lost")?,
        mpg_lost_interval: at("mpg_lost_lo", "recommended")?.zip(at("mpg_lost_hi", "recommended")?),
        current_mpg_lost: at("mpg_lost", "current")?,
        near_axis: t.meta_value("near_axis").unwrap_or("r3_m").to_string(),
        near_x_m: (meta_f64(t, "near_lo_m")?, meta_f64(t, "near_hi_m")?),
        near_aa_deg: (
            meta_f64(t, "near_aa_lo_deg")?,
            meta_f64(t, "near_aa_hi_deg")?,
        ),
        mpg_per_mm_r3: at("mpg_per_mm_r3", "recommended")?,
        mpg_per_deg_aa: at("mpg_per_deg_aa", "recommended")?,
        detail,
    })
}

const SUMMARY_F64: [&str; 9] = [
    "objective_value",
    "r3_m",
    "aa_deg",
    "r2_m",
    "mpg_lost",
    "near_lo_m",
    "near_hi_m",
    "near_aa_lo_deg",
    "near_aa_hi_deg",
];

/// The summary: `pipeline`, `venue`, `vehicle`, `objective` (String); `objective_value`,
/// `r3_m`, `aa_deg`, `r2_m`, `mpg_lost`, near-optimal `near_lo_m` … `near_aa_hi_deg`
/// (Float64); `mpg_lost_lo`, `mpg_lost_hi`, `current_mpg_lost`, `mpg_per_mm_r3`,
/// `mpg_per_deg_aa` (Float64, null where not known); `near_axis` and `detail` (JSON:
/// [`DesignDetail`]) (String).
fn summary_table(rows: &[SummaryRow]) -> Table {
    let s = |g: fn(&SummaryRow) -> String| ColumnData::Str(rows.iter().map(g).collect());
    let o = |g: fn(&SummaryRow) -> Option<f64>| ColumnData::OptF64(rows.iter().map(g).collect());
    let vals: [fn(&SummaryRow) -> f64; 9] = [
        |r| r.objective_value,
        |r| r.r3_m,
        |r| r.aa_deg,
        |r| r.r2_m,
        |r| r.mpg_lost,
        |r| r.near_x_m.0,
        |r| r.near_x_m.1,
        |r| r.near_aa_deg.0,
        |r| r.near_aa_deg.1,
    ];
    let mut t = Table::default()
        .with("pipeline", s(|r| r.pipeline.clone()))
        .with("venue", s(|r| r.venue.clone()))
        .with("vehicle", s(|r| r.vehicle.clone()))
        .with("objective", s(|r| r.objective.clone()));
    for (name, g) in SUMMARY_F64.iter().zip(vals) {
        t = t.with(name, ColumnData::F64(rows.iter().map(g).collect()));
    }
    t.with("mpg_lost_lo", o(|r| r.mpg_lost_interval.map(|i| i.0)))
        .with("mpg_lost_hi", o(|r| r.mpg_lost_interval.map(|i| i.1)))
        .with("current_mpg_lost", o(|r| r.current_mpg_lost))
        .with("mpg_per_mm_r3", o(|r| r.mpg_per_mm_r3))
        .with("mpg_per_deg_aa", o(|r| r.mpg_per_deg_aa))
        .with("near_axis", s(|r| r.near_axis.clone()))
        .with(
            "detail",
            s(|r| serde_json::to_string(&r.detail).expect("records serialise")),
        )
}

fn summary_from(t: &Table) -> Result<Vec<SummaryRow>, String> {
    let (pipe, venue, vehicle, obj) = (
        t.strs("pipeline")?,
        t.strs("venue")?,
        t.strs("vehicle")?,
        t.strs("objective")?,
    );
    let v: Vec<Vec<f64>> = SUMMARY_F64
        .iter()
        .map(|k| {
            t.opt_f64s(k)
                .map(|c| c.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
        })
        .collect::<Result<_, _>>()?;
    let (lo, hi, cur) = (
        t.opt_f64s("mpg_lost_lo")?,
        t.opt_f64s("mpg_lost_hi")?,
        t.opt_f64s("current_mpg_lost")?,
    );
    let (sr3, saa) = (t.opt_f64s("mpg_per_mm_r3")?, t.opt_f64s("mpg_per_deg_aa")?);
    let (axis, detail) = (t.strs("near_axis")?, t.strs("detail")?);
    let details = detail
        .iter()
        .map(|d| serde_json::from_str(d).map_err(|e| format!("column `detail`: {e}")))
        .collect::<Result<Vec<DesignDetail>, String>>()?;
    Ok((0..pipe.len())
        .map(|i| SummaryRow {
            pipeline: pipe[i].clone(),
            venue: venue[i].clone(),
            vehicle: vehicle[i].clone(),
            objective: obj[i].clone(),
            objective_value: v[0][i],
            r3_m: v[1][i],
            aa_deg: v[2][i],
            r2_m: v[3][i],
            mpg_lost: v[4][i],
            mpg_lost_interval: lo[i].zip(hi[i]),
            current_mpg_lost: cur[i],
            near_axis: axis[i].clone(),
            near_x_m: (v[5][i], v[6][i]),
            near_aa_deg: (v[7][i], v[8][i]),
            mpg_per_mm_r3: sr3[i],
            mpg_per_deg_aa: saa[i],
            detail: details[i].clone(),
        })
        .collect())
}

impl Plan {
    /// Every entry of the pipeline, with what it is for, upstream first.
    pub fn entries(&self) -> Vec<(&KeyParts, String)> {
        let mut out = Vec::new();
        for v in &self.venues {
            out.push((&v.ingest, v.name.clone()));
            out.push((&v.fit, v.name.clone()));
            out.push((&v.weights, v.name.clone()));
        }
        for (vi, ci, opt, mil) in &self.pairs {
            let label = format!("{} × {}", self.venues[*vi].name, self.vehicles[*ci].name);
            out.push((opt, label.clone()));
            out.push((mil, label));
        }
        for (ci, s) in self.seasons.iter().enumerate() {
            out.push((s, format!("season × {}", self.vehicles[ci].name)));
        }
        out.push((&self.summary, self.pipeline.name.clone()));
        if let Some(r) = &self.report {
            out.push((r, self.pipeline.name.clone()));
        }
        out
    }

    /// The pipeline planned.
    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }
}

/// Why an entry would or would not be computed by the next run.
#[derive(Clone, Debug, PartialEq)]
pub struct Explanation {
    /// The stage.
    pub stage: String,
    /// What it is for.
    pub label: String,
    /// Whether the next run computes it.
    pub reruns: bool,
    /// Why.
    pub why: String,
}

fn show_value(v: &str) -> String {
    if let Some(hex) = v.strip_prefix("f64:") {
        return u64::from_str_radix(hex, 16)
            .map(|b| format!("{:?}", f64::from_bits(b)))
            .unwrap_or_else(|_| v.to_string());
    }
    if let Some(list) = v.strip_prefix("f64s:") {
        let vals: Vec<String> = list
            .split(',')
            .filter(|s| !s.is_empty())
            .map(|h| show_value(&format!("f64:{h}")))
            .collect();
        return format!("[{}]", vals.join(", "));
    }
    v.split_once(':').map_or(v, |(_, x)| x).to_string()
}

/// What changed between the parts of an earlier entry and the current ones.
fn diff(old: &KeyParts, new: &KeyParts) -> Vec<String> {
    let mut out = Vec::new();
    if old.version != new.version {
        out.push(format!("stage version {} → {}", old.version, new.version));
    }
    for (k, v) in &new.params {
        match old.params.get(k) {
            Some(o) if o == v => {}
            Some(o) => out.push(format!("{k} {} → {}", show_value(o), show_value(v))),
            None => out.push(format!("new parameter {k} = {}", show_value(v))),
        }
    }
    for k in old.params.keys().filter(|k| !new.params.contains_key(*k)) {
        out.push(format!("parameter {k} dropped"));
    }
    for (k, v) in &new.inputs {
        match old.inputs.get(k) {
            Some(o) if o == v => {}
            Some(_) => out.push(format!("input {k} changed")),
            None => out.push(format!("new input {k}")),
        }
    }
    for k in old.inputs.keys().filter(|k| !new.inputs.contains_key(*k)) {
        out.push(format!("input {k} dropped"));
    }
    out
}

/// For every entry of `plan`: would the next run compute it, and why.
/// `report_dir` is where the pipeline's report is (`None`: no report stage).
pub fn explain(
    cache: &Cache,
    plan: &Plan,
    report_dir: Option<&std::path::Path>,
) -> Vec<Explanation> {
    let entries = plan.entries();
    let summary_cached = cache.read(&plan.summary).ok().flatten().is_some();
    let report_state = |parts: &KeyParts| match (report_dir, cache.read(parts)) {
        (Some(dir), Ok(Some(t))) if report_on_disk(dir, &t) => (false, "cached".to_string()),
        (Some(dir), Ok(Some(_))) => (
            true,
            format!("its files in {} are missing or changed", dir.display()),
        ),
        (None, _) => (false, "not written by this command".to_string()),
        _ => (true, "not in the cache".to_string()),
    };
    // The newest earlier manifest per (stage, label).
    let mut earlier: BTreeMap<(String, String), (std::time::SystemTime, KeyParts)> =
        BTreeMap::new();
    if !summary_cached {
        for (path, m) in cache.manifests() {
            let Ok(m) = m else { continue };
            let t = std::fs::metadata(&path)
                .and_then(|md| md.modified())
                .unwrap_or(std::time::UNIX_EPOCH);
            let slot = (m.parts.stage.clone(), m.label.clone());
            if earlier.get(&slot).is_none_or(|(t0, _)| t > *t0) {
                earlier.insert(slot, (t, m.parts));
            }
        }
    }
    entries
        .into_iter()
        .map(|(parts, label)| {
            let (reruns, why) = if parts.stage == "report"
                && (summary_cached || cache.read(parts).ok().flatten().is_some())
            {
                report_state(parts)
            } else if summary_cached {
                let own = parts.stage == "summary";
                (
                    false,
                    if own {
                        "cached".to_string()
                    } else {
                        "not needed: the summary is cached".to_string()
                    },
                )
            } else {
                match cache.read(parts) {
                    Ok(Some(_)) => (false, "cached".to_string()),
                    Err(e) => (true, format!("corrupt in the cache ({})", e.message)),
                    Ok(None) => match earlier.get(&(parts.stage.clone(), label.clone())) {
                        Some((_, old)) => {
                            let d = diff(old, parts);
                            (
                                true,
                                if d.is_empty() {
                                    "not in the cache (removed)".to_string()
                                } else {
                                    d.join("; ")
                                },
                            )
                        }
                        None => (true, "never computed".to_string()),
                    },
                }
            };
            Explanation {
                stage: parts.stage.clone(),
                label,
                reruns,
                why,
            }
        })
        .collect()
}
