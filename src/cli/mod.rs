//! Subcommands: each loads its inputs through `ackertrack::pipeline`, calls the core,
//! and prints an output record. Degrees and units at the edges, radians inside.

pub mod accuracy;
pub mod audit;
mod format;
mod output;
mod pipelines;

use ackertrack::course::TraceFormat;
use ackertrack::design;
use ackertrack::design::{assess, price, recommend, DesignQuery};
use ackertrack::fit::{checks, fit, FitMethod, FitOptions, FittedCourse};
use ackertrack::linkage::{
    area_total, linspace, radius_for_outside_m, surface, valley_fit, Layout, Linkage, Objective,
    Precision, Sweep,
};
use ackertrack::mileage::{mileage_loss, LossModel};
use ackertrack::pipeline::records::DesignDetail;
use ackertrack::pipeline::spec::single_venue_pipeline;
use ackertrack::pipeline::{
    add_venue, load_course, load_vehicle, load_weights, write_fit_geojson, write_segments_parquet,
    write_surface_parquet, write_weights_parquet, LoadedCourse, NewVenue, TraceOptions,
};
use ackertrack::vehicle::Vehicle;
use ackertrack::weights::Weights;
use ackertrack::weights::DEFAULT_BIN_EDGES_M;
use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use format::{render, Format};
use output::*;
use std::path::PathBuf;

/// Course-weighted optimisation of Ackermann steering linkages.
#[derive(Parser, Debug)]
#[command(name = "ackertrack", version, about)]
pub struct Cli {
    /// Folder holding `vehicles/` and `tires/` [env: ACKERTRACK_DATA]
    #[arg(long, global = true, env = "ACKERTRACK_DATA", default_value = "data")]
    data_dir: PathBuf,
    /// Folder holding one folder per venue [env: ACKERTRACK_TRACKS]
    #[arg(
        long,
        global = true,
        env = "ACKERTRACK_TRACKS",
        default_value = "tracks"
    )]
    tracks_dir: PathBuf,
    /// Folder holding the pipeline files [env: ACKERTRACK_PIPELINES]
    #[arg(
        long,
        global = true,
        env = "ACKERTRACK_PIPELINES",
        default_value = "pipelines"
    )]
    pipelines_dir: PathBuf,
    /// The stage cache; `DATA_DIR/cache` by default [env: ACKERTRACK_CACHE]
    #[arg(long, global = true, env = "ACKERTRACK_CACHE")]
    cache_dir: Option<PathBuf>,
    /// Where `run` writes each pipeline's report; `DATA_DIR/reports` by default [env: ACKERTRACK_REPORTS]
    #[arg(long, global = true, env = "ACKERTRACK_REPORTS")]
    reports_dir: Option<PathBuf>,
    /// Output format.
    #[arg(long, global = true, value_enum, default_value_t = Format::Table)]
    format: Format,
    #[command(subcommand)]
    command: Command,
}

impl Cli {
    fn reports_root(&self) -> PathBuf {
        self.reports_dir
            .clone()
            .unwrap_or_else(|| self.data_dir.join("reports"))
    }

    fn dirs(&self) -> pipelines::Dirs<'_> {
        pipelines::Dirs {
            data: &self.data_dir,
            tracks: &self.tracks_dir,
            pipelines: &self.pipelines_dir,
            cache: self
                .cache_dir
                .clone()
                .unwrap_or_else(|| self.data_dir.join("cache")),
            reports: Some((self.reports_root(), false)),
        }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Cornering stiffness of the vehicle's tire at its load and pressure (Eq. 16).
    Tire(VehicleArg),
    /// Inside-wheel angles of one linkage from straight ahead to lock (Eqs. 1–12).
    Sweep(SweepArgs),
    /// Evaluate an objective over an (R3, AA) grid, write it as Parquet, print best cell and valley.
    Surface(SurfaceArgs),
    /// Find the best linkage for an objective within the vehicle's constraints.
    Optimize(OptimizeArgs),
    /// Mileage lost by one linkage on a course (Eq. 17).
    Mileage(MileageArgs),
    /// Fit straights and arcs to a venue's or a trace file's course.
    Fit(FitArgs),
    /// The distance-by-radius turn weights of a course (Fig. 8).
    Weights(WeightsArgs),
    /// Manage venues under `tracks/`.
    #[command(subcommand)]
    Venue(VenueCommand),
    /// Accuracy of the fitter on synthetic traced courses with known geometry.
    FitAccuracy(AccuracyArgs),
    /// Fit every line of a trace file and run the fit's self-checks on each.
    FitAudit(AuditArgs),
    /// Run pipelines (the main job): every stage through the cache, then the summary.
    Run(RunArgs),
    /// Inspect, verify or clean the stage cache.
    #[command(subcommand)]
    Cache(CacheCommand),
    /// Which stages of a pipeline the next run would compute, and why.
    Explain(ExplainArgs),
    /// Run one pipeline and write its report (figures and index.html).
    Report(ReportArgs),
}

#[derive(Args, Debug)]
struct ReportArgs {
    /// The pipeline: a name under `pipelines/` or a path.
    pipeline: String,
    /// The report's folder; `DATA_DIR/reports/PIPELINE/` by default.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Pipelines: names under `pipelines/` or paths; all of `pipelines/` when none is given.
    pipelines: Vec<String>,
    /// Recompute every stage, whatever the cache holds.
    #[arg(long)]
    force: bool,
    /// Multiply every vehicle's build tolerances by K (0: an exact build); overrides the
    /// pipelines' `tolerance_scale`.
    #[arg(long, value_name = "K")]
    tolerance_scale: Option<f64>,
}

#[derive(Subcommand, Debug)]
enum CacheCommand {
    /// Entries per stage and their size; unfinished files.
    Status,
    /// Check every entry against its manifest (size, BLAKE3, key); fails if any is corrupt.
    Verify,
    /// Remove temp files, unfinished and corrupt entries, and entries no pipeline uses.
    Clean {
        /// Remove every entry.
        #[arg(long)]
        all: bool,
    },
}

#[derive(Args, Debug)]
struct ExplainArgs {
    /// The pipeline: a name under `pipelines/` or a path.
    pipeline: String,
}

#[derive(Subcommand, Debug)]
enum VenueCommand {
    /// Copy a trace into `tracks/NAME/`, write its `venue.toml`, print the fitted turns.
    Add(VenueAddArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum InputFormat {
    Geojson,
    Kml,
    Kmz,
    Gpx,
    Csv,
}

impl From<InputFormat> for TraceFormat {
    fn from(f: InputFormat) -> Self {
        match f {
            InputFormat::Geojson => TraceFormat::GeoJson,
            InputFormat::Kml => TraceFormat::Kml,
            InputFormat::Kmz => TraceFormat::Kmz,
            InputFormat::Gpx => TraceFormat::Gpx,
            InputFormat::Csv => TraceFormat::ShellCsv,
        }
    }
}

#[derive(Args, Debug, Clone)]
struct TraceArgs {
    /// Pick this feature or placemark (its name, `id`, or 0-based index).
    #[arg(long)]
    feature: Option<String>,
    /// Drive the course against the trace's direction.
    #[arg(long)]
    reverse: bool,
    /// Trace format (default: by the file's extension).
    #[arg(long, value_enum)]
    input_format: Option<InputFormat>,
}

/// The fitter to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Method {
    /// The rule-based fitter.
    Rules,
    /// Experimental: the rules' segments refined as one G1 chain.
    Chain,
    /// Experimental: the heading profile partitioned, then one G1 chain.
    Partition,
}

impl From<Method> for FitMethod {
    fn from(m: Method) -> Self {
        match m {
            Method::Rules => FitMethod::Rules,
            Method::Chain => FitMethod::RulesChain,
            Method::Partition => FitMethod::Partition,
        }
    }
}

#[derive(Args, Debug, Clone)]
struct FitOpts {
    /// Position noise of the trace, metres (hand-traced maps: 0.5–2).
    #[arg(long, default_value_t = FitOptions::default().noise_m)]
    noise_m: f64,
    /// The fitter: `rules` (the default), or the experiments `chain` and `partition`
    /// (issue 35; see the README, *Fitting*).
    #[arg(long, value_enum, default_value_t = Method::Rules)]
    method: Method,
}

#[derive(Args, Debug)]
struct FitArgs {
    /// A venue name under `tracks/`, or a trace file.
    course: String,
    #[command(flatten)]
    trace: TraceArgs,
    #[command(flatten)]
    fit: FitOpts,
    /// Also write the segments: `.parquet`, `.csv` or `.geojson`.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct WeightsArgs {
    /// A venue name under `tracks/`, or a trace file.
    course: String,
    #[command(flatten)]
    trace: TraceArgs,
    #[command(flatten)]
    fit: FitOpts,
    /// Histogram bin edges in metres, comma-separated (`inf` for open-ended).
    #[arg(long, value_delimiter = ',')]
    bins: Option<Vec<f64>>,
    /// Also write the weights (`.parquet` or `.csv`), readable by `--weights`.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct VenueAddArgs {
    /// The venue's name (its folder under `tracks/`).
    name: String,
    /// The trace file to copy in.
    trace: PathBuf,
    #[command(flatten)]
    trace_opts: TraceArgs,
    /// Where the trace comes from.
    #[arg(long, default_value = "unknown")]
    source: String,
    /// The trace's licence.
    #[arg(long, default_value = "unknown")]
    licence: String,
    /// Replace an existing venue.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    fit: FitOpts,
}

#[derive(Args, Debug)]
struct AccuracyArgs {
    /// Synthetic courses per noise level.
    #[arg(long, default_value_t = 40)]
    courses: usize,
    /// Seed of the course generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Noise levels, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.5,1,2")]
    noise_m: Vec<f64>,
    /// Trace the courses as a logger does, a vertex every this many metres, instead of
    /// by hand.
    #[arg(long)]
    logged_spacing_m: Option<f64>,
    /// The fit's `min_turn_deg` (as a pipeline's `[fit]` sets it).
    #[arg(long, default_value_t = FitOptions::default().min_turn_deg)]
    min_turn_deg: f64,
    /// The fit's `threshold_sigmas` (as a pipeline's `[fit]` sets it).
    #[arg(long, default_value_t = FitOptions::default().threshold_sigmas)]
    threshold_sigmas: f64,
    /// The fitter: `rules` (the default), or the experiments `chain` and `partition`.
    #[arg(long, value_enum, default_value_t = Method::Rules)]
    method: Method,
}

#[derive(Args, Debug)]
struct AuditArgs {
    /// A trace file of many lines (a GeoJSON FeatureCollection, a KML of placemarks, ...).
    file: PathBuf,
    /// Trace format (default: by the file's extension).
    #[arg(long, value_enum)]
    input_format: Option<InputFormat>,
    #[command(flatten)]
    fit: FitOpts,
}

#[derive(Args, Debug)]
struct VehicleArg {
    /// Vehicle name under `data/vehicles/`, or a path to a vehicle TOML file.
    #[arg(long)]
    vehicle: String,
}

#[derive(Args, Debug)]
struct LinkageArgs {
    /// Tie-rod length R3, metres.
    #[arg(long, conflicts_with = "r2", required_unless_present = "r2")]
    r3: Option<f64>,
    /// Steering-arm length R2, metres (R3 then follows from Eq. 3).
    #[arg(long)]
    r2: Option<f64>,
    /// Ackermann angle, degrees.
    #[arg(long, allow_negative_numbers = true)]
    aa: f64,
    /// Where the tie rod runs: behind the axle (R3 < track) or ahead of it (R3 > track).
    #[arg(long, value_enum, default_value_t = LayoutArg::Behind)]
    layout: LayoutArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum LayoutArg {
    /// Arms pointing backwards and inwards, tie rod behind the axle.
    Behind,
    /// Arms pointing forwards and outwards, tie rod ahead of the axle.
    Ahead,
}

impl From<LayoutArg> for Layout {
    fn from(l: LayoutArg) -> Self {
        match l {
            LayoutArg::Behind => Layout::Behind,
            LayoutArg::Ahead => Layout::Ahead,
        }
    }
}

#[derive(Args, Debug)]
struct SweepOpts {
    /// Number of outside-wheel angles from the start to lock.
    #[arg(long, default_value_t = Sweep::default().points)]
    points: usize,
    /// First outside-wheel angle of the sweep, degrees.
    #[arg(long, default_value_t = 1.0)]
    start_deg: f64,
    /// Last outside-wheel angle, degrees. Default for `sweep`: the linkage's lock; for
    /// `surface` and `optimize`: the angle the vehicle's minimum turning radius needs
    /// (lock when it has none), so every design is judged over the same radii.
    #[arg(long)]
    end_deg: Option<f64>,
    /// With `surface` and `optimize`: sweep every design to its own lock, as the paper
    /// does (this favours designs that lock early).
    #[arg(long, conflicts_with = "end_deg")]
    to_lock: bool,
}

#[derive(Args, Debug)]
struct SweepArgs {
    #[command(flatten)]
    vehicle: VehicleArg,
    #[command(flatten)]
    linkage: LinkageArgs,
    #[command(flatten)]
    sweep: SweepOpts,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ObjectiveKind {
    /// A_total, Eq. 13: area between ideal and actual inside angle over the sweep (deg·m).
    Area,
    /// E_total, Eq. 14: the course-weighted inside-wheel error (deg); needs weights.
    Track,
    /// Mileage lost, Eq. 17 (MPG); needs weights.
    Mileage,
}

#[derive(Args, Debug)]
struct SurfaceArgs {
    #[command(flatten)]
    vehicle: VehicleArg,
    /// R3 grid, LO:HI:N in metres.
    #[arg(long)]
    r3: String,
    /// AA grid, LO:HI:N in degrees.
    #[arg(long)]
    aa: String,
    #[command(flatten)]
    sweep: SweepOpts,
    /// What to evaluate.
    #[arg(long, value_enum, default_value_t = ObjectiveKind::Area)]
    objective: ObjectiveKind,
    /// Turn weights (CSV or Parquet with radius_m,length_m), for `track` and `mileage`.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Mileage model, for `--objective mileage`.
    #[arg(long, value_enum, default_value_t = Model::Paper)]
    model: Model,
    /// Parquet file to write the surface to.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args, Debug)]
struct OptimizeArgs {
    #[command(flatten)]
    vehicle: VehicleArg,
    /// Turn weights (CSV or Parquet with radius_m,length_m).
    #[arg(long, conflicts_with = "venue")]
    weights: Option<PathBuf>,
    /// Take the weights from a venue's fitted course.
    #[arg(long)]
    venue: Option<String>,
    /// What to minimise.
    #[arg(long, value_enum)]
    objective: ObjectiveKind,
    /// Mileage model used for `mileage`, the reported loss and the sensitivity.
    #[arg(long, value_enum, default_value_t = Model::Paper)]
    model: Model,
    /// Multiply the vehicle's build tolerances by K (0: an exact build, the nominal optimum).
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    tolerance_scale: f64,
    #[command(flatten)]
    sweep: SweepOpts,
}

#[derive(Args, Debug)]
struct MileageArgs {
    #[command(flatten)]
    vehicle: VehicleArg,
    #[command(flatten)]
    linkage: LinkageArgs,
    /// Turn weights (CSV or Parquet with radius_m,length_m).
    #[arg(long, conflicts_with = "venue", required_unless_present = "venue")]
    weights: Option<PathBuf>,
    /// Take the weights from a venue's fitted course.
    #[arg(long)]
    venue: Option<String>,
    /// How lateral force becomes lost mileage.
    #[arg(long, value_enum, default_value_t = Model::Paper)]
    model: Model,
    /// Multiply the vehicle's build tolerances by K (0: an exact build).
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    tolerance_scale: f64,
}

/// The mileage model as the command line names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Model {
    /// Eq. 17: the whole lateral force Cα·α is extra drag (the paper's model).
    Paper,
    /// Stricter: only the component along the direction of travel, Fy·sin α, costs energy.
    Induced,
}

impl From<Model> for LossModel {
    fn from(m: Model) -> Self {
        match m {
            Model::Paper => LossModel::Paper,
            Model::Induced => LossModel::Induced,
        }
    }
}

pub fn run(cli: Cli) -> Result<()> {
    let text = match &cli.command {
        Command::Tire(a) => render(&tire(&cli, a)?, cli.format)?,
        Command::Sweep(a) => render(&sweep(&cli, a)?, cli.format)?,
        Command::Surface(a) => render(&surface_cmd(&cli, a)?, cli.format)?,
        Command::Optimize(a) => render(&optimize_cmd(&cli, a)?, cli.format)?,
        Command::Mileage(a) => render(&mileage_cmd(&cli, a)?, cli.format)?,
        Command::Fit(a) => render(&fit_cmd(&cli, a)?, cli.format)?,
        Command::Weights(a) => render(&weights_cmd(&cli, a)?, cli.format)?,
        Command::Venue(VenueCommand::Add(a)) => render(&venue_add(&cli, a)?, cli.format)?,
        Command::Run(a) => render(
            &pipelines::run(&cli.dirs(), &a.pipelines, a.force, a.tolerance_scale)?,
            cli.format,
        )?,
        Command::Report(a) => {
            let mut dirs = cli.dirs();
            if let Some(out) = &a.out {
                dirs.reports = Some((out.clone(), true));
            }
            let out = pipelines::run(&dirs, std::slice::from_ref(&a.pipeline), false, None)?;
            let dir = a
                .out
                .clone()
                .unwrap_or_else(|| cli.reports_root().join(&out.names[0]));
            eprintln!("report: {}", dir.join("index.html").display());
            render(&out, cli.format)?
        }
        Command::Explain(a) => render(
            &pipelines::explain_cmd(&cli.dirs(), &a.pipeline)?,
            cli.format,
        )?,
        Command::Cache(c) => {
            let (action, all) = match c {
                CacheCommand::Status => ("status", false),
                CacheCommand::Verify => ("verify", false),
                CacheCommand::Clean { all } => ("clean", *all),
            };
            let out = pipelines::cache_cmd(&cli.dirs(), action, all)?;
            let text = render(&out, cli.format)?;
            if action == "verify" && !out.corrupt.is_empty() {
                print!("{text}");
                bail!(
                    "{}: {} corrupt cache entries",
                    out.cache_dir,
                    out.corrupt.len()
                );
            }
            text
        }
        Command::FitAudit(a) => render(
            &audit::run(
                &a.file,
                a.input_format.map(Into::into),
                FitOptions {
                    // The checks need the fit's segments only, not their refits.
                    bootstrap_replicates: 0,
                    ..a.fit.options()?
                },
            )?,
            cli.format,
        )?,
        Command::FitAccuracy(a) => render(
            &super::cli::accuracy::run(
                a.courses,
                a.seed,
                &a.noise_m,
                a.logged_spacing_m,
                FitOptions {
                    min_turn_deg: a.min_turn_deg,
                    threshold_sigmas: a.threshold_sigmas,
                    method: a.method.into(),
                    ..FitOptions::default()
                },
            )?,
            cli.format,
        )?,
    };
    print!("{text}");
    Ok(())
}

fn vehicle(cli: &Cli, a: &VehicleArg) -> Result<Vehicle> {
    let v = load_vehicle(&cli.data_dir, &a.vehicle)?;
    let c = v.cornering_stiffness();
    if !c.in_validity_range {
        let r = v.tire.validity;
        eprintln!(
            "warning: {}: {} is used at {:.4} kN and {:.2} bar, outside the range its coefficients hold for ({}–{} kN, {}–{} bar)",
            v.name, v.tire_name, c.load_kn, c.pressure_bar, r.load_kn.0, r.load_kn.1, r.pressure_bar.0, r.pressure_bar.1
        );
    }
    Ok(v)
}

fn build_linkage(v: &Vehicle, a: &LinkageArgs) -> Result<Linkage> {
    let t = v.chassis.track_m();
    let aa = a.aa.to_radians();
    let layout: Layout = a.layout.into();
    let l = match (a.r3, a.r2) {
        (Some(r3), _) => Linkage::from_tie_rod_in(layout, t, r3, aa),
        (None, Some(r2)) => Linkage::from_arm_in(layout, t, r2, aa),
        (None, None) => bail!("give --r3 or --r2"),
    };
    l.with_context(|| format!("impossible linkage for {}", v.name))
}

/// The sweep the options ask for; `common_end` is the vehicle's required angle, used
/// by `surface` and `optimize` unless the user says otherwise.
fn sweep_of(o: &SweepOpts, common_end: Option<f64>) -> Result<Sweep> {
    if o.points < 2 {
        bail!("--points must be at least 2");
    }
    if !(o.start_deg > 0.0 && o.start_deg < 90.0) {
        bail!(
            "--start-deg must be between 0 and 90 degrees (exclusive), not {}",
            o.start_deg
        );
    }
    let end_rad = match (o.end_deg, o.to_lock) {
        (Some(end), _) if !(end > o.start_deg && end < 90.0) => {
            bail!(
                "--end-deg {end} must lie between --start-deg {} and 90",
                o.start_deg
            )
        }
        (Some(end), _) => Some(end.to_radians()),
        (None, true) => None,
        (None, false) => common_end,
    };
    Ok(Sweep {
        start_rad: o.start_deg.to_radians(),
        end_rad,
        points: o.points,
    })
}

fn weights_of(
    cli: &Cli,
    path: &Option<PathBuf>,
    venue: Option<&str>,
    objective: ObjectiveKind,
) -> Result<Option<Weights>> {
    if let Some(v) = venue {
        return Ok(Some(
            course_weights(cli, v, &TraceArgs::none(), &FitOpts::default_opts())?.1,
        ));
    }
    match path {
        Some(p) => Ok(Some(load_weights(p)?)),
        None if objective != ObjectiveKind::Area => {
            bail!(
                "--objective {objective:?} needs --weights FILE",
                objective = objective
            )
        }
        None => Ok(None),
    }
}

/// The objective as a closure in core units, and how its values are shown at the edge.
fn objective_fn<'a>(
    v: &'a Vehicle,
    kind: ObjectiveKind,
    sweep: Sweep,
    weights: Option<&'a Weights>,
    model: LossModel,
) -> (Box<Objective<'a>>, impl Fn(f64) -> f64 + Copy) {
    let kind: design::ObjectiveKind = kind.into();
    (
        design::objective(v, kind, sweep, weights, model),
        move |x| kind.to_edge(x),
    )
}

impl From<ObjectiveKind> for design::ObjectiveKind {
    fn from(k: ObjectiveKind) -> Self {
        match k {
            ObjectiveKind::Area => Self::Area,
            ObjectiveKind::Track => Self::Track,
            ObjectiveKind::Mileage => Self::Mileage,
        }
    }
}

fn tire(cli: &Cli, a: &VehicleArg) -> Result<TireOut> {
    let v = vehicle(cli, a)?;
    let c = v.cornering_stiffness();
    Ok(TireOut {
        vehicle: v.name.clone(),
        tire: v.tire_name.clone(),
        cornering_stiffness_n_per_deg: c.n_per_deg(),
        cornering_stiffness_n_per_rad: c.n_per_rad,
        normal_load_kn: c.load_kn,
        pressure_bar: c.pressure_bar,
        in_validity_range: c.in_validity_range,
    })
}

fn sweep(cli: &Cli, a: &SweepArgs) -> Result<SweepOut> {
    let v = vehicle(cli, &a.vehicle)?;
    let l = build_linkage(&v, &a.linkage)?;
    let s = sweep_of(&a.sweep, None)?;
    let poses = s.poses(&v.chassis, &l).with_context(|| {
        format!(
            "the linkage locks at {:.3}°, before the sweep's end",
            l.lock_outside_rad().to_degrees(),
        )
    })?;
    Ok(SweepOut {
        r2_m: l.r2_m(),
        r3_m: l.r3_m(),
        aa_deg: l.aa_rad().to_degrees(),
        lock_outside_deg: l.lock_outside_rad().to_degrees(),
        lock_radius_m: radius_for_outside_m(&v.chassis, l.lock_outside_rad()),
        area_total_deg_m: area_total(&v.chassis, &l, &s).map(f64::to_degrees),
        points: poses.iter().map(PointOut::from).collect(),
    })
}

/// Parses `LO:HI:N`.
fn grid(spec: &str, what: &str) -> Result<(f64, f64, usize)> {
    let parts: Vec<&str> = spec.split(':').collect();
    let bad = || format!("--{what} `{spec}`: expected LO:HI:N, for example 0.3:0.6:100");
    if parts.len() != 3 {
        bail!(bad());
    }
    let lo: f64 = parts[0].trim().parse().with_context(bad)?;
    let hi: f64 = parts[1].trim().parse().with_context(bad)?;
    let n: usize = parts[2].trim().parse().with_context(bad)?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi && n >= 1) {
        bail!("--{what} `{spec}`: need LO <= HI and N >= 1");
    }
    Ok((lo, hi, n))
}

fn surface_cmd(cli: &Cli, a: &SurfaceArgs) -> Result<SurfaceOut> {
    let v = vehicle(cli, &a.vehicle)?;
    let (r3_lo, r3_hi, r3_n) = grid(&a.r3, "r3")?;
    let (aa_lo, aa_hi, aa_n) = grid(&a.aa, "aa")?;
    let s = sweep_of(&a.sweep, v.required_outside_rad())?;
    let weights = weights_of(cli, &a.weights, None, a.objective)?;
    let (objective, to_edge) = objective_fn(&v, a.objective, s, weights.as_ref(), a.model.into());
    let r3 = linspace(r3_lo, r3_hi, r3_n);
    let aa: Vec<f64> = linspace(aa_lo, aa_hi, aa_n)
        .into_iter()
        .map(f64::to_radians)
        .collect();
    let surf = surface(&v.chassis, &r3, &aa, &*objective);
    write_surface_parquet(&a.out, &surf, to_edge)?;
    let best = surf
        .best()
        .context("no cell of the grid is a linkage that can be evaluated (check R3 < track and 0 < AA < 90°)")?;
    let valley = surf.valley();
    let fit = valley_fit(&valley);
    Ok(SurfaceOut {
        objective: format!("{:?}", a.objective).to_lowercase(),
        out: a.out.display().to_string(),
        cells: surf.cells.len(),
        best: CellOut {
            r3_m: best.r3_m,
            aa_deg: best.aa_rad.to_degrees(),
            value: to_edge(best.value.expect("best has a value")),
        },
        valley: valley
            .iter()
            .map(|p| CellOut {
                r3_m: p.r3_m,
                aa_deg: p.aa_rad.to_degrees(),
                value: to_edge(p.value),
            })
            .collect(),
        fit: fit.map(|(slope, intercept)| LineFitOut {
            slope_deg_per_m: slope.to_degrees(),
            intercept_deg: intercept.to_degrees(),
        }),
    })
}

fn tolerance_scale(k: f64) -> Result<f64> {
    if !(k.is_finite() && k >= 0.0) {
        bail!("--tolerance-scale must be a number >= 0, not {k}");
    }
    Ok(k)
}

fn optimize_cmd(cli: &Cli, a: &OptimizeArgs) -> Result<OptimizeOut> {
    let v = vehicle(cli, &a.vehicle)?;
    let s = sweep_of(&a.sweep, v.required_outside_rad())?;
    let weights = weights_of(cli, &a.weights, a.venue.as_deref(), a.objective)?;
    let events: Vec<(Weights, f64)> = weights.into_iter().map(|w| (w, 1.0)).collect();
    let kind: design::ObjectiveKind = a.objective.into();
    let q = DesignQuery {
        vehicle: &v,
        events: &events,
        objective: kind,
        model: a.model.into(),
        sweep: s,
        precision: Precision::default(),
        tolerance_scale: tolerance_scale(a.tolerance_scale)?,
    };
    let rec =
        recommend(&q).with_context(|| format!("optimizing {} for {:?}", v.name, a.objective))?;
    let assessed = assess(&q, &rec, 1)
        .transpose()
        .with_context(|| format!("{}: the design cannot steer this course", v.name))?;
    let best = rec.recommended;
    let l = best.linkage;
    let row = assessed.as_ref().map(|x| &x.recommended);
    let detail = match &assessed {
        Some(x) => DesignDetail::of(&rec, x),
        None => DesignDetail {
            layout: l.layout().name().into(),
            at_bound: rec.at_bound.iter().map(|b| b.name().to_string()).collect(),
            ..DesignDetail::default()
        },
    };
    for b in &rec.at_bound {
        eprintln!(
            "note: {}: the design sits on a bound: {}",
            v.name,
            b.describe()
        );
    }
    Ok(OptimizeOut {
        vehicle: v.name.clone(),
        objective: format!("{:?}", a.objective).to_lowercase(),
        r3_m: l.r3_m(),
        aa_deg: l.aa_rad().to_degrees(),
        r2_m: l.r2_m(),
        value: kind.to_edge(best.value),
        e_total_deg: row.map(|m| m.e_total_rad.to_degrees()),
        mpg_lost: row.map(|m| m.mpg_lost),
        mpg_lost_pct: row.map(|m| m.mpg_lost_pct),
        mpg_lost_interval: row.and_then(|m| m.interval).map(|(lo, hi)| [lo, hi]),
        lock_outside_deg: l.lock_outside_rad().to_degrees(),
        lock_radius_m: radius_for_outside_m(&v.chassis, l.lock_outside_rad()),
        near_optimal: NearOut {
            within_pct: Precision::default().near_fraction * 100.0,
            axis: match best.near.axis {
                ackertrack::linkage::Axis::TieRod => "r3_m".into(),
                ackertrack::linkage::Axis::Arm(_) => "r2_m".into(),
            },
            length_m: [best.near.x_m.0, best.near.x_m.1],
            aa_deg: [
                best.near.aa_rad.0.to_degrees(),
                best.near.aa_rad.1.to_degrees(),
            ],
        },
        sensitivity: row.and_then(|m| m.sensitivity).map(|s| SensOut {
            mpg_per_mm_r3: s.mpg_per_mm_r3,
            mpg_per_deg_aa: s.mpg_per_deg_aa,
        }),
        current: assessed
            .as_ref()
            .and_then(|x| x.current.as_ref())
            .map(|c| CurrentOut {
                r3_m: c.linkage.r3_m(),
                aa_deg: c.linkage.aa_rad().to_degrees(),
                r2_m: c.linkage.r2_m(),
                mpg_lost: c.mpg_lost,
                mpg_lost_pct: c.mpg_lost_pct,
            }),
        detail,
    })
}

fn mileage_cmd(cli: &Cli, a: &MileageArgs) -> Result<MileageOut> {
    let v = vehicle(cli, &a.vehicle)?;
    let l = build_linkage(&v, &a.linkage)?;
    let w = weights_of(cli, &a.weights, a.venue.as_deref(), ObjectiveKind::Track)?
        .expect("clap requires --weights or --venue");
    let what = a
        .venue
        .clone()
        .or(a.weights.as_ref().map(|p| p.display().to_string()))
        .unwrap_or_default();
    let m = mileage_loss(&v.chassis, &l, &w, &v.energy(), a.model.into())
        .with_context(|| format!("{what}: the linkage cannot steer this course"))?;
    let straight_weight = w.straight_weight();
    let events = [(w, 1.0)];
    let q = DesignQuery {
        model: a.model.into(),
        tolerance_scale: tolerance_scale(a.tolerance_scale)?,
        ..DesignQuery::new(&v, &events)
    };
    let priced = price(&q, &l, 1)
        .with_context(|| format!("{what}: the linkage cannot steer this course"))?;
    Ok(MileageOut {
        model: format!("{:?}", a.model).to_lowercase(),
        layout: l.layout().name().into(),
        mpg_lost: m.mpg_lost,
        mpg_lost_pct: m.mpg_lost_pct,
        e_total_deg: m.e_total_rad.to_degrees(),
        mpg_lost_interval: priced.interval.map(|(lo, hi)| [lo, hi]),
        expected_mpg_lost: priced.build.expected_mpg,
        p90_mpg_lost: priced.build.p90_mpg,
        straight_weight,
        turns: m
            .turns
            .iter()
            .map(|t| TurnOut {
                radius_m: t.radius_m,
                weight: t.weight,
                slip_deg: t.slip_rad.to_degrees(),
                lateral_force_n: t.lateral_force_n,
            })
            .collect(),
    })
}

impl TraceArgs {
    fn none() -> Self {
        Self {
            feature: None,
            reverse: false,
            input_format: None,
        }
    }
    fn options(&self) -> TraceOptions {
        TraceOptions {
            feature: self.feature.clone(),
            reverse: self.reverse,
            format: self.input_format.map(Into::into),
        }
    }
}

impl FitOpts {
    fn default_opts() -> Self {
        Self {
            noise_m: FitOptions::default().noise_m,
            method: Method::Rules,
        }
    }
    fn options(&self) -> Result<FitOptions> {
        if !(self.noise_m > 0.0 && self.noise_m.is_finite()) {
            bail!(
                "--noise-m must be a positive number of metres, not {}",
                self.noise_m
            );
        }
        Ok(FitOptions {
            noise_m: self.noise_m,
            method: self.method.into(),
            ..FitOptions::default()
        })
    }
}

fn warn_course(c: &LoadedCourse) {
    for w in &c.course.warnings {
        eprintln!("warning: {}: {w}", c.trace_path.display());
    }
}

/// Loads and fits a course.
fn fitted(
    cli: &Cli,
    course: &str,
    trace: &TraceArgs,
    opts: &FitOpts,
) -> Result<(LoadedCourse, FittedCourse)> {
    let loaded = load_course(&cli.tracks_dir, course, &trace.options())?;
    warn_course(&loaded);
    let f = fit(&loaded.course, &opts.options()?);
    Ok((loaded, f))
}

fn course_weights(
    cli: &Cli,
    course: &str,
    trace: &TraceArgs,
    opts: &FitOpts,
) -> Result<(LoadedCourse, Weights, FittedCourse)> {
    let (loaded, f) = fitted(cli, course, trace, opts)?;
    let w = Weights::from_fit(&f)
        .with_context(|| format!("{}: no weights from the fitted course", loaded.label))?;
    Ok((loaded, w, f))
}

/// The fit's result, its failed self-checks printed as warnings.
fn fit_out(loaded: &LoadedCourse, f: &FittedCourse, noise_m: f64) -> FitOut {
    let fit_checks: Vec<String> = checks::check(&loaded.course, f, noise_m)
        .into_iter()
        .map(|c| c.message)
        .collect();
    for c in &fit_checks {
        eprintln!("warning: {}: fit check: {c}", loaded.trace_path.display());
    }
    FitOut {
        course: loaded.label.clone(),
        length_m: f.length_m,
        closed: f.closed,
        noise_m: f.noise_m,
        warnings: loaded.course.warnings.clone(),
        fit_checks,
        segments: f.segments.iter().map(SegmentOut::from).collect(),
    }
}

/// The file's extension, lower-cased ("" for none).
fn lower_extension(path: &std::path::Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Writes `text` to `path` atomically.
fn write_text(path: &std::path::Path, text: &str) -> Result<()> {
    ackertrack::pipeline::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
        .with_context(|| format!("{}: cannot write", path.display()))
}

fn fit_cmd(cli: &Cli, a: &FitArgs) -> Result<FitOut> {
    let (loaded, f) = fitted(cli, &a.course, &a.trace, &a.fit)?;
    let noise_m = a.fit.noise_m;
    if let Some(out) = &a.out {
        match lower_extension(out).as_str() {
            "parquet" => write_segments_parquet(out, &f)?,
            "geojson" | "json" => write_fit_geojson(out, &loaded.course, &f)?,
            "csv" => {
                write_text(
                    out,
                    &format::render(&fit_out(&loaded, &f, noise_m), Format::Csv)?,
                )?;
            }
            _ => bail!(
                "{}: --out must end in .parquet, .csv or .geojson",
                out.display()
            ),
        }
    }
    Ok(fit_out(&loaded, &f, noise_m))
}

fn weights_cmd(cli: &Cli, a: &WeightsArgs) -> Result<WeightsOut> {
    let edges = match &a.bins {
        Some(b) => {
            if b.len() < 2 || b.windows(2).any(|w| w[0].is_nan() || w[0] >= w[1]) || b[0] < 0.0 {
                bail!("--bins needs at least two increasing edges >= 0, for example 0,20,50,inf");
            }
            b.clone()
        }
        None => DEFAULT_BIN_EDGES_M.to_vec(),
    };
    let (loaded, w, _) = course_weights(cli, &a.course, &a.trace, &a.fit)?;
    if let Some(out) = &a.out {
        match lower_extension(out).as_str() {
            "parquet" => write_weights_parquet(out, &w, &edges)?,
            "csv" => {
                let mut text = String::from("radius_m,length_m,weight,radius_se_m\n");
                for t in w.turns() {
                    text += &format!(
                        "{},{},{},{}\n",
                        t.radius_m,
                        t.length_m,
                        t.weight,
                        t.radius_se_m.map_or(String::new(), |v| v.to_string())
                    );
                }
                text += &format!(",{},{},\n", w.straight_length_m(), w.straight_weight());
                write_text(out, &text)?;
            }
            _ => bail!("{}: --out must end in .parquet or .csv", out.display()),
        }
    }
    Ok(WeightsOut {
        course: loaded.label,
        length_m: w.total_length_m(),
        turns: w
            .turns()
            .iter()
            .map(|t| WeightTurnOut {
                radius_m: t.radius_m,
                radius_se_m: t.radius_se_m,
                length_m: t.length_m,
                weight: t.weight,
            })
            .collect(),
        bins: w
            .histogram(&edges)
            .into_iter()
            .map(|b| BinOut {
                label: b.label,
                radius_lo_m: b.radius_lo_m,
                radius_hi_m: b.radius_hi_m.is_finite().then_some(b.radius_hi_m),
                length_m: b.length_m,
                weight: b.weight,
            })
            .collect(),
        straight_weight: w.straight_weight(),
    })
}

/// The first vehicle under `data/vehicles/`, by name.
fn first_vehicle(data_dir: &std::path::Path) -> Result<String> {
    let dir = data_dir.join("vehicles");
    let mut v: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| format!("{}: cannot list vehicles", dir.display()))?
        .flatten()
        .filter_map(|e| {
            e.file_name()
                .to_str()
                .and_then(|n| n.strip_suffix(".toml"))
                .map(str::to_string)
        })
        .collect();
    v.sort();
    v.into_iter()
        .next()
        .with_context(|| format!("{}: no vehicle files", dir.display()))
}

fn venue_add(cli: &Cli, a: &VenueAddArgs) -> Result<FitOut> {
    let new = NewVenue {
        name: &a.name,
        trace: &a.trace,
        options: a.trace_opts.options(),
        source: a.source.clone(),
        licence: a.licence.clone(),
        force: a.force,
    };
    let opts = a.fit.options()?;
    let pipeline = cli.pipelines_dir.join(format!("{}.toml", a.name));
    if pipeline.exists() && !a.force {
        bail!(
            "{}: a pipeline of that name exists (--force replaces it)",
            pipeline.display()
        );
    }
    let vehicle = first_vehicle(&cli.data_dir)?;
    let (dir, course) = add_venue(&cli.tracks_dir, &new)?;
    std::fs::create_dir_all(&cli.pipelines_dir)
        .with_context(|| format!("{}: cannot create", cli.pipelines_dir.display()))?;
    write_text(&pipeline, &single_venue_pipeline(&a.name, &vehicle))?;
    eprintln!(
        "added venue {} in {} and its pipeline {}",
        a.name,
        dir.display(),
        pipeline.display()
    );
    let loaded = LoadedCourse {
        label: a.name.clone(),
        trace_path: a.trace.clone(),
        venue: None,
        course,
    };
    warn_course(&loaded);
    let f = fit(&loaded.course, &opts);
    Ok(fit_out(&loaded, &f, opts.noise_m))
}
