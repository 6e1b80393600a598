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
use crate::linkage::Layout;
use crate::pipeline::run::SummaryRow;
use crate::pipeline::write_atomic;
use data::{map_data, pair_data, plan_data, PairInputs};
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
    /// Its summary row (the recommended design, its build sheet).
    pub row: &'a SummaryRow,
    /// The fit's failed self-checks, a line each ([`crate::fit::checks`]).
    pub fit_checks: Vec<String>,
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
        let plan = plan_data(
            &format!(
                "{} × {} — build drawing (to scale)",
                p.inputs.venue, p.inputs.vehicle.name
            ),
            p.inputs.vehicle,
            &p.inputs.optimum,
        );
        let s = add("build", "The recommended linkage to scale, seen from above (x to the right, y forward, origin at the front axle centre): straight ahead with each arm's line drawn on to the rear axle (through its centre is the rule of thumb), and at lock in a left turn with each front wheel's axis drawn to the rear axle line.");
        figure!(dir, &s, &mut out, |root| figures::plan_view(root, &plan))?;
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
    let html = index_html(pipeline, rows, &format!("{}{sections}", build_sheets(rows)));
    write_file(dir, "index.html", html.as_bytes(), &mut out)?;
    Ok(out)
}

fn section(p: &ReportPair, figs: &[(String, String)]) -> String {
    let mut s = format!(
        "<h2>{} × {}</h2>\n{}<h3>Turns</h3>\n<table>\n<tr><th>#</th><th>kind</th><th>direction</th>\
         <th>radius_m</th><th>radius_se_m</th><th>length_m</th><th>turn_deg</th><th>start_m</th></tr>\n",
        esc(p.inputs.venue),
        esc(&p.inputs.vehicle.name),
        sheet_html(p.row),
    );
    for seg in &p.fitted.segments {
        let kind = seg.kind.name();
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
    s.push_str(&checks_html(&p.fit_checks));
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

/// The fit's self-checks: what failed, or that it passed.
fn checks_html(failed: &[String]) -> String {
    if failed.is_empty() {
        return "<p>The fit passes its self-checks (segments meet, every traced vertex near the \
                fitted course, no straight that turns, no curve past a full circle, the lap's \
                turns adding up).</p>\n"
            .to_string();
    }
    let mut s = format!(
        "<p class=\"warn\"><b>The fit fails {} self-check{}</b>: the turns and weights below may \
         not describe the course. Trace these places again, or check the trace.</p>\n<ul>\n",
        failed.len(),
        if failed.len() == 1 { "" } else { "s" }
    );
    for m in failed {
        s.push_str(&format!("<li>{}</li>\n", esc(m)));
    }
    s.push_str("</ul>\n");
    s
}

/// "What to build": one line per venue × vehicle (and season) at the top of the page.
fn build_sheets(rows: &[SummaryRow]) -> String {
    let mut t = String::from(
        "<h2>What to build</h2>\n<p>The recommended design for each venue (and the season), \
         with the least <em>expected</em> loss over the vehicle's build tolerances where it gives \
         them. Pickup coordinates are in each venue's build sheet below.</p>\n<table>\n\
         <tr><th>venue</th><th>vehicle</th><th>tie rod</th><th>arm (mm)</th><th>AA (°)</th>\
         <th>tie rod (mm)</th><th>MPG lost, built exactly</th><th>expected</th><th>90th pct.</th>\
         <th>on a bound</th></tr>\n",
    );
    for r in rows {
        t.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td>\
             <td>{:.3}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(&r.venue),
            esc(&r.vehicle),
            esc(&r.detail.layout),
            r.r2_m * 1000.0,
            r.aa_deg,
            r.r3_m * 1000.0,
            r.mpg_lost,
            r.detail
                .expected_mpg_lost
                .map_or("–".into(), |v| format!("{v:.3}")),
            r.detail
                .p90_mpg_lost
                .map_or("–".into(), |v| format!("{v:.3}")),
            if r.detail.at_bound.is_empty() {
                "none".to_string()
            } else {
                esc(&r.detail.at_bound.join(", "))
            },
        ));
    }
    t.push_str("</table>\n");
    for r in rows.iter().filter(|r| !r.detail.season_venues.is_empty()) {
        t.push_str(&format!(
            "<h3>Season design for {} on each venue</h3>\n<table>\n<tr><th>venue</th>\
             <th>event weight</th><th>season design MPG lost</th><th>expected</th>\
             <th>venue's own design</th><th>expected</th></tr>\n",
            esc(&r.vehicle)
        ));
        for v in &r.detail.season_venues {
            let o = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.3}"));
            t.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>\n",
                esc(&v.venue),
                v.event_weight,
                v.mpg_lost,
                v.expected_mpg_lost,
                o(v.own_mpg_lost),
                o(v.own_expected_mpg_lost)
            ));
        }
        t.push_str("</table>\n");
    }
    t
}

/// A venue's build sheet: pickups, lengths, lock, bounds, tolerances, the rule of thumb
/// and the valley.
fn sheet_html(r: &SummaryRow) -> String {
    let Some(b) = &r.detail.build_sheet else {
        return String::new();
    };
    let mut s = format!(
        "<h3>Build sheet</h3>\n<p>Tie rod <b>{}</b>. Coordinates in mm, origin at the \
         front axle centre, x to the right, y forward.</p>\n<table>\n\
         <tr><th>point</th><th>x (mm)</th><th>y (mm)</th></tr>\n",
        esc(Layout::from_name(&b.layout).map_or(b.layout.as_str(), |l| l.describe()))
    );
    for (name, p) in [
        ("left kingpin axis", b.kingpin_left_mm),
        ("right kingpin axis", b.kingpin_right_mm),
        ("left arm tip", b.arm_tip_left_mm),
        ("right arm tip", b.arm_tip_right_mm),
    ] {
        s.push_str(&format!(
            "<tr><td>{name}</td><td>{:.2}</td><td>{:.2}</td></tr>\n",
            p[0], p[1]
        ));
    }
    s.push_str("</table>\n<ul>\n");
    s.push_str(&format!(
        "<li>Arms {:.2} mm (kingpin axis to tie-rod ball joint), AA {:.2}°, tie rod {:.2} mm between ball-joint centres.</li>\n",
        b.arm_mm, b.aa_deg, b.tie_rod_mm
    ));
    s.push_str(&format!(
        "<li>Lock: {:.2}° outside, {:.2}° inside; turning radius {:.2} m to the outer front wheel{}.</li>\n",
        b.lock_outside_deg,
        b.lock_inside_deg,
        b.turning_radius_m,
        b.required_turning_radius_m
            .map_or(String::new(), |m| format!(" (the rules allow at most {m} m)"))
    ));
    if !r.detail.at_bound.is_empty() {
        s.push_str(&format!(
            "<li><b>On a bound</b>: {} — the design would move past it if it could.</li>\n",
            esc(&r.detail.at_bound.join(", "))
        ));
    }
    if let (Some(e), Some(p)) = (r.detail.expected_mpg_lost, r.detail.p90_mpg_lost) {
        s.push_str(&format!(
            "<li>Built exactly it loses {:.3} MPG; built to the vehicle's tolerances, {:.3} MPG \
             expected and {:.3} MPG at the 90th percentile.</li>\n",
            r.mpg_lost, e, p
        ));
    }
    if let Some(n) = &r.detail.nominal_optimum {
        s.push_str(&format!(
            "<li>The best design built exactly (tie rod {}, arms {:.1} mm, AA {:.2}°) loses {:.3} MPG \
             exactly, {:.3} MPG expected.</li>\n",
            esc(&n.layout), n.r2_m * 1000.0, n.aa_deg, n.mpg_lost, n.expected_mpg_lost
        ));
    }
    if r.detail.layouts.len() > 1 {
        let each: Vec<String> = r
            .detail
            .layouts
            .iter()
            .map(|l| {
                format!(
                    "{}: arms {:.1} mm, AA {:.2}°, {:.3} MPG expected",
                    esc(&l.layout),
                    l.r2_m * 1000.0,
                    l.aa_deg,
                    l.expected_mpg_lost
                )
            })
            .collect();
        s.push_str(&format!(
            "<li>The best of each layout: {}.</li>\n",
            each.join("; ")
        ));
    }
    if let Some(t) = &b.tolerances {
        // How far the vehicle's own tolerances are from that: the build errors' share.
        let ratio = r
            .detail
            .expected_mpg_lost
            .filter(|_| r.mpg_lost > 0.0)
            .map_or(String::new(), |e| {
                format!(
                    " At the vehicle's own tolerances the expected loss is {:.1} times the exact build's.",
                    e / r.mpg_lost
                )
            });
        s.push_str(&format!(
            "<li>To keep the expected loss within {}% of the exact build's: hold the arm-tip holes to \
             ±{:.3} mm and the kingpin axes to ±{:.3} mm (two standard deviations), which holds each \
             arm's angle to ±{:.3}°.{}</li>\n",
            t.within_pct, t.arm_tip_mm, t.kingpin_mm, t.aa_deg, ratio
        ));
    }
    if let Some(a) = &r.detail.alignment {
        s.push_str(&format!(
            "<li>Toe left at alignment costs {:.1} MPG under the paper's Eq. 17 and {:.3} MPG under \
             the induced-drag model, whatever the design.</li>\n",
            a.paper_mpg_lost, a.induced_mpg_lost
        ));
    }
    if let Some(t) = &b.rule_of_thumb {
        s.push_str(&format!(
            "<li>The rule of thumb at this arm length (arms at the rear axle centre, AA {:.2}°) loses \
             {:.3} MPG ({:.3} expected).</li>\n",
            t.aa_deg, t.mpg_lost, t.expected_mpg_lost
        ));
    }
    s.push_str("</ul>\n");
    if !b.valley.is_empty() {
        s.push_str(
            "<p>If the arms must change: the best AA at each arm length.</p>\n<table>\n\
             <tr><th>arm (mm)</th><th>AA (°)</th><th>MPG lost, exactly</th><th>expected</th></tr>\n",
        );
        for v in &b.valley {
            s.push_str(&format!(
                "<tr><td>{:.0}</td><td>{:.2}</td><td>{:.3}</td><td>{:.3}</td></tr>\n",
                v.arm_mm, v.aa_deg, v.mpg_lost, v.expected_mpg_lost
            ));
        }
        s.push_str("</table>\n");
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
        "near_axis",
        "near_lo_m",
        "near_hi_m",
        "near_aa_lo_deg",
        "near_aa_hi_deg",
        "mpg_per_mm_r3",
        "mpg_per_deg_aa",
        "layout",
        "expected_mpg_lost",
        "p90_mpg_lost",
        "at_bound",
        "nominal_layout",
        "nominal_r3_m",
        "nominal_aa_deg",
        "nominal_r2_m",
        "nominal_mpg_lost",
        "nominal_expected_mpg_lost",
        "toe_paper_mpg_lost",
        "toe_induced_mpg_lost",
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
            r.near_axis.clone(),
            r.near_x_m.0.to_string(),
            r.near_x_m.1.to_string(),
            r.near_aa_deg.0.to_string(),
            r.near_aa_deg.1.to_string(),
            opt(r.mpg_per_mm_r3),
            opt(r.mpg_per_deg_aa),
            r.detail.layout.clone(),
            opt(r.detail.expected_mpg_lost),
            opt(r.detail.p90_mpg_lost),
            r.detail.at_bound.join(";"),
            r.detail
                .nominal_optimum
                .as_ref()
                .map_or(String::new(), |n| n.layout.clone()),
            opt(r.detail.nominal_optimum.as_ref().map(|n| n.r3_m)),
            opt(r.detail.nominal_optimum.as_ref().map(|n| n.aa_deg)),
            opt(r.detail.nominal_optimum.as_ref().map(|n| n.r2_m)),
            opt(r.detail.nominal_optimum.as_ref().map(|n| n.mpg_lost)),
            opt(r
                .detail
                .nominal_optimum
                .as_ref()
                .map(|n| n.expected_mpg_lost)),
            opt(r.detail.alignment.as_ref().map(|a| a.paper_mpg_lost)),
            opt(r.detail.alignment.as_ref().map(|a| a.induced_mpg_lost)),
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
            r.near_x_m.0,
            r.near_x_m.1,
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
