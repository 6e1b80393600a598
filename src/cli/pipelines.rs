//! `run`, `cache` and `explain`: the declared pipelines and their cache.

use super::format::{num, Render};
use ackertrack::pipeline::cache::Cache;
use ackertrack::pipeline::run::{execute, explain, plan, Context, Plan, RunReport, SummaryRow};
use ackertrack::pipeline::spec::{load_pipeline, pipeline_files, Pipeline};
use ackertrack::pipeline::venue_names;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Where the pipeline commands look.
pub struct Dirs<'a> {
    pub data: &'a Path,
    pub tracks: &'a Path,
    pub pipelines: &'a Path,
    pub cache: PathBuf,
    /// Reports: `None` for no report stage; the flag puts it in the folder itself.
    pub reports: Option<(PathBuf, bool)>,
}

/// The pipelines named (a name under `pipelines/` or a path), or all of them.
pub fn pipelines(dirs: &Dirs, names: &[String]) -> Result<Vec<Pipeline>> {
    let files: Vec<PathBuf> = if names.is_empty() {
        let all = pipeline_files(dirs.pipelines);
        if all.is_empty() {
            bail!("{}: no pipeline files", dirs.pipelines.display());
        }
        all
    } else {
        names
            .iter()
            .map(|n| {
                if n.ends_with(".toml") {
                    PathBuf::from(n)
                } else {
                    dirs.pipelines.join(format!("{n}.toml"))
                }
            })
            .collect()
    };
    let venues = venue_names(dirs.tracks);
    files
        .iter()
        .map(|f| Ok(load_pipeline(f, &venues)?))
        .collect()
}

fn context<'a>(
    dirs: &Dirs,
    force: bool,
    warn: &'a (dyn Fn(String) + Sync),
    tick: &'a (dyn Fn(usize) + Sync),
) -> Context<'a> {
    Context {
        tracks_dir: dirs.tracks.to_path_buf(),
        data_dir: dirs.data.to_path_buf(),
        cache: Cache::new(&dirs.cache),
        force,
        reports_dir: dirs.reports.as_ref().map(|r| r.0.clone()),
        report_exact: dirs.reports.as_ref().is_some_and(|r| r.1),
        warn,
        tick,
    }
}

#[derive(Serialize)]
pub struct StageOut {
    pub pipeline: String,
    pub stage: String,
    pub label: String,
    pub status: String,
}

#[derive(Serialize)]
pub struct RunOut {
    /// The pipelines run, in order.
    #[serde(skip)]
    pub names: Vec<String>,
    pub rows: Vec<SummaryRow>,
    pub stages: Vec<StageOut>,
}

impl Render for RunOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        Vec::new()
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec![
                "pipeline",
                "venue",
                "vehicle",
                "layout",
                "r2_mm",
                "aa_deg",
                "r3_mm",
                "mpg_lost",
                "expected",
                "p90",
                "mpg_lost_95pct",
                "current",
                "at_bound",
                "mpg_per_deg_aa",
            ],
            self.rows
                .iter()
                .map(|r| {
                    vec![
                        r.pipeline.clone(),
                        r.venue.clone(),
                        r.vehicle.clone(),
                        r.detail.layout.clone(),
                        format!("{:.1}", r.r2_m * 1000.0),
                        format!("{:.2}", r.aa_deg),
                        format!("{:.1}", r.r3_m * 1000.0),
                        format!("{:.3}", r.mpg_lost),
                        num(r.detail.expected_mpg_lost, 3),
                        num(r.detail.p90_mpg_lost, 3),
                        r.mpg_lost_interval
                            .map_or("-".into(), |i| format!("{:.2}-{:.2}", i.0, i.1)),
                        num(r.current_mpg_lost, 3),
                        if r.detail.at_bound.is_empty() {
                            "-".into()
                        } else {
                            r.detail.at_bound.join(",")
                        },
                        num(r.mpg_per_deg_aa, 2),
                    ]
                })
                .collect(),
        )
    }
}

/// Per stage, how many entries were computed, cached, …: `ingest 5 computed, fit 5 cached`.
fn stage_line(r: &RunReport) -> String {
    let mut counts: Vec<(String, BTreeMap<&'static str, usize>)> = Vec::new();
    for s in &r.stages {
        if counts.last().is_none_or(|c| c.0 != s.stage) {
            counts.push((s.stage.clone(), BTreeMap::new()));
        }
        let last = counts.last_mut().expect("pushed");
        *last.1.entry(s.status.word()).or_default() += 1;
    }
    let parts: Vec<String> = counts
        .iter()
        .map(|(stage, c)| {
            let what: Vec<String> = c.iter().map(|(w, n)| format!("{n} {w}")).collect();
            format!("{stage} {}", what.join(" + "))
        })
        .collect();
    let mut line = format!("{}: {}", r.pipeline, parts.join(", "));
    if r.stages
        .iter()
        .all(|s| s.stage == "summary" || s.stage == "report")
    {
        line.push_str(" (nothing upstream needed)");
    }
    line
}

/// `run`.
pub fn run(
    dirs: &Dirs,
    names: &[String],
    force: bool,
    tolerance_scale: Option<f64>,
) -> Result<RunOut> {
    let mut pipes = pipelines(dirs, names)?;
    if let Some(k) = tolerance_scale {
        if !(k.is_finite() && k >= 0.0) {
            bail!("--tolerance-scale must be a number >= 0, not {k}");
        }
        for p in &mut pipes {
            p.tolerance_scale = k;
        }
    }
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{prefix:>16} [{bar:30}] {pos}/{len}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let warn = |m: String| bar.suspend(|| eprintln!("{m}"));
    let tick = |n: usize| {
        bar.set_length(n as u64);
        bar.inc(1);
    };
    let ctx = context(dirs, force, &warn, &tick);
    let mut out = RunOut {
        names: pipes.iter().map(|p| p.name.clone()).collect(),
        rows: Vec::new(),
        stages: Vec::new(),
    };
    for p in &pipes {
        bar.set_prefix(p.name.clone());
        bar.set_position(0);
        let report = execute(&ctx, &plan(&ctx, p)?)?;
        bar.suspend(|| eprintln!("{}", stage_line(&report)));
        out.rows.extend(report.rows);
        for s in report.stages {
            out.stages.push(StageOut {
                pipeline: p.name.clone(),
                stage: s.stage,
                label: s.label,
                status: match s.status {
                    ackertrack::pipeline::cache::Status::Recomputed(why) => {
                        format!("recomputed ({why})")
                    }
                    other => other.word().to_string(),
                },
            });
        }
    }
    bar.finish_and_clear();
    Ok(out)
}

#[derive(Serialize)]
pub struct ExplainRow {
    pub stage: String,
    pub label: String,
    pub reruns: bool,
    pub why: String,
}

#[derive(Serialize)]
pub struct ExplainOut {
    pub pipeline: String,
    pub entries: Vec<ExplainRow>,
}

impl Render for ExplainOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        let n = self.entries.iter().filter(|e| e.reruns).count();
        vec![
            ("pipeline", self.pipeline.clone()),
            ("would_rerun", format!("{n} of {}", self.entries.len())),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec!["stage", "for", "reruns", "why"],
            self.entries
                .iter()
                .map(|e| {
                    vec![
                        e.stage.clone(),
                        e.label.clone(),
                        if e.reruns { "yes" } else { "no" }.into(),
                        e.why.clone(),
                    ]
                })
                .collect(),
        )
    }
}

/// `explain PIPELINE`.
pub fn explain_cmd(dirs: &Dirs, name: &str) -> Result<ExplainOut> {
    let p = pipelines(dirs, &[name.to_string()])?.remove(0);
    let (warn, tick) = (|_: String| {}, |_: usize| {});
    let ctx = context(dirs, false, &warn, &tick);
    let plan = plan(&ctx, &p)?;
    Ok(ExplainOut {
        pipeline: p.name.clone(),
        entries: explain(&ctx.cache, &plan, ctx.report_dir(&p.name).as_deref())
            .into_iter()
            .map(|e| ExplainRow {
                stage: e.stage,
                label: e.label,
                reruns: e.reruns,
                why: e.why,
            })
            .collect(),
    })
}

#[derive(Serialize)]
pub struct StageCount {
    pub stage: String,
    pub entries: usize,
    pub bytes: u64,
}

#[derive(Serialize)]
pub struct CacheOut {
    pub cache_dir: String,
    pub action: String,
    pub stages: Vec<StageCount>,
    /// Files that are not a finished entry: temp files, Parquet files without a manifest.
    pub unfinished: usize,
    pub corrupt: Vec<String>,
    pub removed: usize,
}

impl Render for CacheOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        let mut v = vec![
            ("cache_dir", self.cache_dir.clone()),
            ("action", self.action.clone()),
            ("unfinished", self.unfinished.to_string()),
            ("corrupt", self.corrupt.len().to_string()),
        ];
        if self.action == "clean" {
            v.push(("removed_files", self.removed.to_string()));
        }
        v
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        let mut rows: Vec<Vec<String>> = self
            .stages
            .iter()
            .map(|s| vec![s.stage.clone(), s.entries.to_string(), s.bytes.to_string()])
            .collect();
        for c in &self.corrupt {
            rows.push(vec!["corrupt".into(), c.clone(), String::new()]);
        }
        (vec!["stage", "entries", "bytes"], rows)
    }
}

/// What the cache holds: per stage, finished entries and their size; and the files that
/// are not part of a finished entry.
/// The finished entries' manifests are returned too, read once.
type Survey = (
    Vec<StageCount>,
    BTreeSet<PathBuf>,
    Vec<(PathBuf, String)>,
    Vec<ackertrack::pipeline::cache::Manifest>,
);

fn survey(cache: &Cache) -> Survey {
    let mut stages: BTreeMap<String, StageCount> = BTreeMap::new();
    let mut finished: BTreeSet<PathBuf> = BTreeSet::new();
    let mut broken = Vec::new();
    let mut sound = Vec::new();
    for (path, m) in cache.manifests() {
        match m {
            Ok(m) => {
                let p = cache.paths(&m.parts.stage, &m.key);
                let s = stages.entry(m.parts.stage.clone()).or_insert(StageCount {
                    stage: m.parts.stage.clone(),
                    entries: 0,
                    bytes: 0,
                });
                s.entries += 1;
                s.bytes += m.bytes;
                finished.extend([p.parquet, p.manifest, p.lock]);
                sound.push(m);
            }
            Err(e) => broken.push((path, e)),
        }
    }
    (stages.into_values().collect(), finished, broken, sound)
}

/// `cache status|verify|clean`.
pub fn cache_cmd(dirs: &Dirs, action: &str, all: bool) -> Result<CacheOut> {
    let cache = Cache::new(&dirs.cache);
    let (stages, finished, broken, manifests) = survey(&cache);
    let files = cache.files();
    let unfinished: Vec<&PathBuf> = files
        .iter()
        .filter(|f| !finished.contains(*f) && f.extension().is_none_or(|e| e != "lock"))
        .collect();
    let mut corrupt: Vec<String> = broken
        .iter()
        .map(|(p, e)| format!("{}: unreadable manifest ({e})", p.display()))
        .collect();
    let mut removed = 0;
    if action == "verify" || action == "clean" {
        for m in &manifests {
            if let Err(e) = cache.verify(m) {
                corrupt.push(e.to_string());
            }
        }
    }
    if action == "clean" {
        let keep: BTreeSet<PathBuf> = if all {
            BTreeSet::new()
        } else {
            // Entries some current pipeline uses, and only if sound.
            let (warn, tick) = (|_: String| {}, |_: usize| {});
            let ctx = context(dirs, false, &warn, &tick);
            let mut keep = BTreeSet::new();
            for p in pipelines(dirs, &[])? {
                let plan: Plan = plan(&ctx, &p)?;
                for (parts, _) in plan.entries() {
                    if cache.read(parts).ok().flatten().is_some() {
                        let e = cache.paths(&parts.stage, &parts.key());
                        keep.extend([e.parquet, e.manifest, e.lock]);
                    }
                }
            }
            keep
        };
        for f in &files {
            if !keep.contains(f) && std::fs::remove_file(f).is_ok() {
                removed += 1;
            }
        }
    }
    Ok(CacheOut {
        cache_dir: dirs.cache.display().to_string(),
        action: action.to_string(),
        stages,
        unfinished: unfinished.len(),
        corrupt,
        removed,
    })
}
