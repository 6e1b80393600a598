//! The report: the paper's figures (SVG and PNG) and a map of each course, and an
//! `index.html` that shows them with the summary and turn tables. A static page with
//! relative links only: it opens from disk, without a network.
//!
//! Figures are drawn with plotters; text is rendered with the DejaVu Sans font embedded
//! from the `dejavu` crate (no system fonts), so the same pictures come out anywhere.

pub mod data;
pub mod figures;

use crate::course::Course;
use crate::fit::{FittedCourse, SegmentKind};
use crate::pipeline::run::SummaryRow;
use crate::pipeline::write_atomic;
use data::{map_data, pair_data, PairInputs};
use figures::DrawResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// Pixel size of every figure.
pub const SIZE: (u32, u32) = (1100, 760);

fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let bytes = match style {
                FontStyle::Bold => dejavu::sans::bold(),
                _ => dejavu::sans::regular(),
            };
            plotters::style::register_font("sans-serif", style, bytes)
                .unwrap_or_else(|_| panic!("the embedded DejaVu Sans font parses"));
        }
    });
}

/// A written file: name in the report folder, BLAKE3 of its bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    /// File name.
    pub file: String,
    /// Content hash.
    pub blake3: String,
}

fn write_file(dir: &Path, name: &str, bytes: &[u8], out: &mut Vec<Written>) -> Result<(), String> {
    let path = dir.join(name);
    write_atomic(&path, |w| w.write_all(bytes)).map_err(|e| format!("{}: {e}", path.display()))?;
    out.push(Written {
        file: name.to_string(),
        blake3: blake3::hash(bytes).to_hex().to_string(),
    });
    Ok(())
}

fn png_bytes(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(rgb).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Draws one figure twice, as `stem.svg` and `stem.png`.
fn save(
    dir: &Path,
    stem: &str,
    out: &mut Vec<Written>,
    svg: impl Fn(&DrawingArea<SVGBackend, Shift>) -> DrawResult,
    bitmap: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> Result<(), String> {
    let fail = |e: Box<dyn std::error::Error>| format!("drawing {stem}: {e}");
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        svg(&root).map_err(fail)?;
        root.present().map_err(|e| fail(e.into()))?;
    }
    write_file(dir, &format!("{stem}.svg"), text.as_bytes(), out)?;
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        bitmap(&root).map_err(fail)?;
        root.present().map_err(|e| fail(e.into()))?;
    }
    write_file(dir, &format!("{stem}.png"), &png_bytes(&rgb, SIZE)?, out)
}

macro_rules! figure {
    ($dir:expr, $stem:expr, $out:expr, |$root:ident| $body:expr) => {
        save($dir, $stem, $out, |$root| $body, |$root| $body)
    };
}

/// One venue × vehicle of a report.
pub struct ReportPair<'a> {
    /// The figures' inputs.
    pub inputs: PairInputs<'a>,
    /// The ingested course.
    pub course: &'a Course,
    /// Its fit.
    pub fitted: &'a FittedCourse,
}

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect::<String>()
        .split('-')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("-")
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The figures of each pair and `index.html`, written into `dir` (created); returns
/// every file written with its hash.
pub fn write_report(
    dir: &Path,
    pipeline: &str,
    rows: &[SummaryRow],
    pairs: &[ReportPair],
) -> Result<Vec<Written>, String> {
    fonts();
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out = Vec::new();
    let mut sections = String::new();
    for p in pairs {
        let stem = slug(&format!("{}-{}", p.inputs.venue, p.inputs.vehicle.name));
        let map = map_data(
            &format!("{} — fitted course", p.inputs.venue),
            p.course,
            p.fitted,
        );
        let d = pair_data(&p.inputs);
        let mut figs: Vec<(String, String)> = Vec::new();
        let mut add = |name: &str, caption: &str| {
            figs.push((format!("{stem}-{name}"), caption.to_string()));
            format!("{stem}-{name}")
        };
        let s = add("map", "The course: traced vertices, fitted straights (grey) and arcs coloured by radius, each labelled with its radius and length.");
        figure!(dir, &s, &mut out, |root| figures::map(root, &map))?;
        let s = add(
            "weights",
            "Fig. 8: the share of the lap driven at each turn radius, as bars and as a pie.",
        );
        figure!(dir, &s, &mut out, |root| figures::weights(root, &d))?;
        let s = add("angles", "Fig. 5: inside-wheel angle of the ideal Ackermann geometry and of the four-bar, against turn radius.");
        figure!(dir, &s, &mut out, |root| figures::angles(root, &d))?;
        for (name, g) in &d.grids {
            let caption = match name.as_str() {
                "area" => "Figs. 6 and 7: A_total over (R3, AA), its valley (best AA per R3) and the valley's linear fit.",
                "track" => "Fig. 9: the course-weighted inside-wheel error E_total.",
                _ => "Fig. 10: mileage lost over the design space.",
            };
            let s = add(name, caption);
            let valley = name == "area";
            figure!(dir, &s, &mut out, |root| figures::surface(
                root, &d, g, valley
            ))?;
            if valley {
                let s = add(
                    "valley",
                    "Fig. 7: the valley of A_total (the best Ackermann angle for each tie-rod length) and its linear fit.",
                );
                figure!(dir, &s, &mut out, |root| figures::valley(root, g))?;
            }
        }
        let s = add(
            "sensitivity",
            "Mileage lost when the built tie rod or Ackermann angle misses the optimum.",
        );
        figure!(dir, &s, &mut out, |root| figures::sensitivity(root, &d))?;
        sections.push_str(&section(p, &figs));
    }
    write_file(dir, "summary.csv", summary_csv(rows)?.as_bytes(), &mut out)?;
    let html = index_html(pipeline, rows, &sections);
    write_file(dir, "index.html", html.as_bytes(), &mut out)?;
    Ok(out)
}

fn section(p: &ReportPair, figs: &[(String, String)]) -> String {
    let mut s = format!(
        "<h2>{} × {}</h2>\n<h3>Turns</h3>\n<table>\n<tr><th>#</th><th>kind</th><th>direction</th>\
         <th>radius_m</th><th>radius_se_m</th><th>length_m</th><th>turn_deg</th><th>start_m</th></tr>\n",
        esc(p.inputs.venue),
        esc(&p.inputs.vehicle.name)
    );
    for seg in &p.fitted.segments {
        let kind = match seg.kind {
            SegmentKind::Straight => "straight",
            SegmentKind::Arc => "arc",
            SegmentKind::Transition => "transition",
        };
        let f = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |v| format!("{v:.d$}"));
        s.push_str(&format!(
            "<tr><td>{}</td><td>{kind}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{:.1}</td></tr>\n",
            seg.index,
            if seg.kind == SegmentKind::Straight { "" } else { match seg.direction { crate::fit::Direction::Left => "left", crate::fit::Direction::Right => "right" } },
            f(seg.radius_m, 1),
            f(seg.radius_se_m, 1),
            seg.length_m,
            seg.turn_rad.to_degrees(),
            seg.start_m,
        ));
    }
    s.push_str("</table>\n");
    for (stem, caption) in figs {
        s.push_str(&format!(
            "<figure><img src=\"{stem}.svg\" alt=\"{}\" width=\"{}\"><figcaption>{} \
             (<a href=\"{stem}.png\">PNG</a>)</figcaption></figure>\n",
            esc(caption),
            SIZE.0,
            esc(caption)
        ));
    }
    s
}

/// The summary as CSV, for a spreadsheet (units in the column names).
fn summary_csv(rows: &[SummaryRow]) -> Result<String, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    w.write_record([
        "pipeline",
        "venue",
        "vehicle",
        "objective",
        "objective_value",
        "r3_m",
        "aa_deg",
        "r2_m",
        "mpg_lost",
        "mpg_lost_lo",
        "mpg_lost_hi",
        "current_mpg_lost",
        "near_r3_lo_m",
        "near_r3_hi_m",
        "near_aa_lo_deg",
        "near_aa_hi_deg",
        "mpg_per_mm_r3",
        "mpg_per_deg_aa",
    ])
    .map_err(|e| e.to_string())?;
    for r in rows {
        w.write_record([
            r.pipeline.clone(),
            r.venue.clone(),
            r.vehicle.clone(),
            r.objective.clone(),
            r.objective_value.to_string(),
            r.r3_m.to_string(),
            r.aa_deg.to_string(),
            r.r2_m.to_string(),
            r.mpg_lost.to_string(),
            opt(r.mpg_lost_interval.map(|i| i.0)),
            opt(r.mpg_lost_interval.map(|i| i.1)),
            opt(r.current_mpg_lost),
            r.near_r3_m.0.to_string(),
            r.near_r3_m.1.to_string(),
            r.near_aa_deg.0.to_string(),
            r.near_aa_deg.1.to_string(),
            opt(r.mpg_per_mm_r3),
            opt(r.mpg_per_deg_aa),
        ])
        .map_err(|e| e.to_string())?;
    }
    String::from_utf8(w.into_inner().map_err(|e| e.to_string())?).map_err(|e| e.to_string())
}

fn index_html(pipeline: &str, rows: &[SummaryRow], sections: &str) -> String {
    let mut t = String::from(
        "<table>\n<tr><th>venue</th><th>vehicle</th><th>R3 (m)</th><th>AA (°)</th><th>R2 (m)</th>\
         <th>MPG lost</th><th>95 % interval</th><th>current linkage MPG lost</th>\
         <th>near-optimal R3 (m)</th><th>near-optimal AA (°)</th></tr>\n",
    );
    for r in rows {
        t.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.3}</td><td>{:.4}</td><td>{:.3}</td>\
             <td>{}</td><td>{}</td><td>{:.4}–{:.4}</td><td>{:.2}–{:.2}</td></tr>\n",
            esc(&r.venue),
            esc(&r.vehicle),
            r.r3_m,
            r.aa_deg,
            r.r2_m,
            r.mpg_lost,
            r.mpg_lost_interval
                .map_or("–".into(), |i| format!("{:.2}–{:.2}", i.0, i.1)),
            r.current_mpg_lost.map_or("–".into(), |v| format!("{v:.3}")),
            r.near_r3_m.0,
            r.near_r3_m.1,
            r.near_aa_deg.0,
            r.near_aa_deg.1,
        ));
    }
    t.push_str("</table>\n");
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>ackertrack — {p}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1160px; margin: 2em auto; color: #222; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }}\n\
         th {{ background: #eee; }}\nimg {{ max-width: 100%; height: auto; border: 1px solid #ddd; }}\n\
         figure {{ margin: 1.5em 0; }}\n</style>\n</head>\n<body>\n\
         <h1>Steering linkage report: {p}</h1>\n\
         <p>The linkage that loses the least mileage on each course, after <em>Optimization of \
         Steering Geometry for Ultra-High-Mileage Vehicles</em>. A row <code>season</code> is the \
         one design for all the pipeline's venues.</p>\n<h2>Summary</h2>\n\
         <p>Also as <a href=\"summary.csv\">summary.csv</a>.</p>\n{t}{sections}</body>\n</html>\n",
        p = esc(pipeline)
    )
}
