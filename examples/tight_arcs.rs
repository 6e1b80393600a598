//! Fitted arcs against what their vertices draw: for every arc of every line in the
//! traces given (every feature of a GeoJSON file; default: the 40 F1 circuits of the
//! test fixtures), the ratio of its radius to the tightest circle through three
//! consecutive vertices within 15 m of it. An arc far under 1 is tighter than the trace
//! draws it, which costs mileage that is not there.
//!
//! `cargo run --release --example tight_arcs [-- TRACE ...]` prints how many arcs fall
//! under 0.75, 0.5 and 0.25 of their vertices' circle, and the ten lowest ratios.

use ackertrack::course::{ingest, read_lines, IngestOptions, TraceFormat};
use ackertrack::fit::circle::circumradius;
use ackertrack::fit::{fit, FitOptions, SegmentKind};
use anyhow::Context;
use std::path::Path;
use std::process::ExitCode;

/// How far past an arc's ends its vertices are looked for, metres.
const NEAR_M: f64 = 15.0;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<()> {
    let mut paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        paths.push("tests/fixtures/f1-circuits/f1-circuits.geojson".into());
    }
    // (ratio, line, radius, drawn)
    let mut ratios: Vec<(f64, String, f64, f64)> = Vec::new();
    let (mut arcs, mut skipped) = (0usize, 0usize);
    for path in &paths {
        let bytes = std::fs::read(path).with_context(|| path.clone())?;
        let ext = Path::new(path)
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("");
        let format = TraceFormat::from_extension(ext)
            .ok_or_else(|| anyhow::anyhow!("{path}: unknown trace format"))?;
        let names: Vec<Option<String>> = match format {
            TraceFormat::GeoJson => read_lines(&bytes, format)
                .with_context(|| path.clone())?
                .into_iter()
                .map(|l| l.name)
                .collect(),
            _ => vec![None],
        };
        for name in names {
            let label = name.clone().unwrap_or_else(|| path.clone());
            let opts = IngestOptions {
                feature: name,
                reverse: false,
            };
            let course = ingest(&bytes, format, &opts).with_context(|| path.clone())?;
            let pts = &course.points;
            let n = pts.len();
            let mut s_vertex = vec![0.0; n];
            for i in 1..n {
                s_vertex[i] = s_vertex[i - 1] + ackertrack::course::dist(pts[i - 1], pts[i]);
            }
            let at = |i: usize| pts[i % n];
            let fitted = fit(&course, &FitOptions::default());
            for s in fitted
                .segments
                .iter()
                .filter(|s| s.kind == SegmentKind::Arc)
            {
                let Some(r) = s.radius_m else { continue };
                arcs += 1;
                let near = |v: usize| {
                    [0.0, course.length_m, -course.length_m].iter().any(|lap| {
                        (s.start_m - NEAR_M..=s.end_m + NEAR_M).contains(&(s_vertex[v] + lap))
                    })
                };
                let drawn = (0..n)
                    .filter(|&v| near(v))
                    .filter(|&v| course.closed || (v > 0 && v + 1 < n))
                    .map(|v| circumradius(at(v + n - 1), at(v), at(v + 1)))
                    .filter(|d| d.is_finite())
                    .fold(f64::INFINITY, f64::min);
                if drawn.is_finite() {
                    ratios.push((r / drawn, label.clone(), r, drawn));
                } else {
                    skipped += 1;
                }
            }
        }
    }
    ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!("{arcs} arcs, {skipped} with no three vertices about them");
    for cut in [0.75, 0.5, 0.25] {
        let under = ratios.iter().filter(|r| r.0 < cut).count();
        println!("under {cut} of their vertices' circle: {under}");
    }
    println!("lowest: line, radius_m, drawn_m, ratio");
    for (ratio, line, r, drawn) in ratios.iter().take(10) {
        println!("{line}, {r:.1}, {drawn:.1}, {ratio:.2}");
    }
    Ok(())
}
