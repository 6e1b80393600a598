//! The figures, drawn with plotters on any backend: each function draws one figure on
//! a drawing area, so the same code makes the SVG and the PNG.

use super::data::{Grid, MapData, PairData, PlanData, PlanPose};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

/// What a figure function returns.
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

const FONT: &str = "sans-serif";
const TITLE: u32 = 26;
const LABEL: u32 = 20;
const TICK: u32 = 16;

/// The smallest and largest of some numbers (infinities when there are none).
fn extent(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

/// A chart's legend: tick-sized labels on white at `opacity`, framed in black.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    c: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    opacity: f64,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    c.configure_series_labels()
        .position(position)
        .label_font((FONT, TICK))
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn viridis(v: f64, lo: f64, hi: f64) -> RGBColor {
    let h = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    ViridisRGB::get_color_normalized(h, 0.0, 1.0)
}

/// Colour of a turn radius on the map (log scale, 10–250 m).
pub fn radius_color(radius_m: f64) -> RGBColor {
    viridis(radius_m.max(1.0).ln(), 10f64.ln(), 250f64.ln())
}

/// A vertical colorbar in `area` for values `lo..hi` (a log axis when `log`), titled `label`.
fn colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    log: bool,
    label: &str,
    color: impl Fn(f64) -> RGBColor,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let area = area.titled(label, (FONT, TICK))?;
    let n = 120;
    let at = |i: usize| {
        let t = i as f64 / n as f64;
        if log {
            (lo.ln() + t * (hi.ln() - lo.ln())).exp()
        } else {
            lo + t * (hi - lo)
        }
    };
    let mut b = ChartBuilder::on(&area);
    b.margin_top(30)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(60);
    macro_rules! draw {
        ($c:expr) => {{
            let mut c = $c;
            c.configure_mesh()
                .disable_x_mesh()
                .disable_y_mesh()
                .disable_x_axis()
                .y_label_style((FONT, TICK))
                .draw()?;
            c.draw_series((0..n).map(|i| {
                let (a, b) = (at(i), at(i + 1));
                Rectangle::new([(0.0, a), (1.0, b)], color(0.5 * (a + b)).filled())
            }))?;
        }};
    }
    if log {
        draw!(b.build_cartesian_2d(0.0..1.0, (lo..hi).log_scale())?);
    } else {
        draw!(b.build_cartesian_2d(0.0..1.0, lo..hi)?);
    }
    Ok(())
}

/// The course: the trace as points, straights grey, arcs coloured by radius and
/// labelled, a north arrow and a scale bar.
pub fn map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &MapData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 130);
    // Equal scale on both axes: pad the shorter extent.
    let (w, h) = main.dim_in_pixel();
    let (mut x0, mut x1, mut y0, mut y1) = d.extent;
    let (dx, dy) = (x1 - x0, y1 - y0);
    let aspect = (w as f64 - 80.0) / (h as f64 - 110.0);
    if dx / dy < aspect {
        let pad = 0.5 * (dy * aspect - dx);
        x0 -= pad;
        x1 += pad;
    } else {
        let pad = 0.5 * (dx / aspect - dy);
        y0 -= pad;
        y1 += pad;
    }
    let mut c = ChartBuilder::on(&main)
        .caption(&d.title, (FONT, TITLE))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh()
        .x_desc("east (m)")
        .y_desc("north (m)")
        .label_style((FONT, TICK))
        .axis_desc_style((FONT, LABEL))
        .light_line_style(WHITE)
        .draw()?;
    // The trace under the fit: a dense logger trace would hide it otherwise.
    let (dot, ink) = if d.trace.len() > 400 {
        (1, RGBColor(60, 60, 60))
    } else {
        (3, BLACK)
    };
    c.draw_series(d.trace.iter().map(|&p| Circle::new(p, dot, ink.filled())))?
        .label("traced vertices")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, ink.filled()));
    for s in &d.straights {
        c.draw_series(LineSeries::new(
            s.iter().copied(),
            RGBColor(170, 170, 170).mix(0.9).stroke_width(3),
        ))?;
    }
    for a in &d.arcs {
        c.draw_series(LineSeries::new(
            a.points.iter().copied(),
            radius_color(a.radius_m).stroke_width(6),
        ))?;
    }
    for a in &d.arcs {
        c.draw_series(std::iter::once(Text::new(
            a.label.clone(),
            a.label_at,
            (FONT, TICK).into_font().color(&BLACK),
        )))?;
    }
    // North arrow (the projection's grid north is true north at its centre) and scale bar.
    let (ax, ay) = (x1 - 0.04 * (x1 - x0), y0 + 0.04 * (y1 - y0));
    let len = 0.08 * (y1 - y0);
    c.draw_series(std::iter::once(PathElement::new(
        vec![(ax, ay), (ax, ay + len)],
        BLACK.stroke_width(3),
    )))?;
    c.draw_series(std::iter::once(Polygon::new(
        vec![
            (ax - 0.012 * (x1 - x0), ay + 0.7 * len),
            (ax + 0.012 * (x1 - x0), ay + 0.7 * len),
            (ax, ay + 1.15 * len),
        ],
        BLACK.filled(),
    )))?;
    c.draw_series(std::iter::once(Text::new(
        "N",
        (ax - 0.01 * (x1 - x0), ay - 0.02 * (y1 - y0)),
        (FONT, LABEL).into_font().color(&BLACK),
    )))?;
    let bar_m = d.scale_bar_m;
    let (bx, by) = (x0 + 0.05 * (x1 - x0), y0 + 0.05 * (y1 - y0));
    c.draw_series(std::iter::once(Rectangle::new(
        [(bx, by), (bx + bar_m, by + 0.008 * (y1 - y0))],
        BLACK.filled(),
    )))?;
    c.draw_series(std::iter::once(Text::new(
        format!("{bar_m} m"),
        (bx, by + 0.025 * (y1 - y0)),
        (FONT, TICK).into_font().color(&BLACK),
    )))?;
    legend(&mut c, SeriesLabelPosition::UpperLeft, 0.8)?;
    colorbar(&bar, 10.0, 250.0, true, "arc radius (m)", radius_color)?;
    Ok(())
}

/// Fig. 8: the distance-by-radius weights as bars, and as a pie.
pub fn weights<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PairData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 * 3 / 5);
    let bins = &d.bins;
    let top = bins.iter().map(|b| b.1).fold(0.0f64, f64::max).max(1e-9) * 110.0;
    let mut c = ChartBuilder::on(&left)
        .caption(
            format!("Distance by turn radius, {}", d.venue),
            (FONT, TITLE),
        )
        .margin(15)
        .x_label_area_size(70)
        .y_label_area_size(60)
        .build_cartesian_2d((0..bins.len()).into_segmented(), 0.0..top)?;
    c.configure_mesh()
        .disable_x_mesh()
        .x_desc("turn radius bin")
        .y_desc("share of the lap (%)")
        .x_label_formatter(&|x| match x {
            SegmentValue::CenterOf(i) => bins.get(*i).map_or(String::new(), |b| b.0.clone()),
            _ => String::new(),
        })
        .x_label_style((FONT, 12))
        .y_label_style((FONT, TICK))
        .axis_desc_style((FONT, LABEL))
        .draw()?;
    c.draw_series(bins.iter().enumerate().map(|(i, b)| {
        let color = if b.0 == "straight" {
            RGBColor(150, 150, 150)
        } else {
            viridis(i as f64, 0.0, bins.len() as f64)
        };
        Rectangle::new(
            [
                (SegmentValue::Exact(i), 0.0),
                (SegmentValue::Exact(i + 1), b.1 * 100.0),
            ],
            color.filled(),
        )
    }))?;
    // The pie, of the non-empty bins.
    let (w, h) = right.dim_in_pixel();
    // Pie takes backend coordinates: offset by where the right half starts.
    let base = right.get_base_pixel();
    let centre = (base.0 + w as i32 / 2, base.1 + h as i32 / 2 + 10);
    let radius = (w.min(h) as f64) * 0.33;
    let shown: Vec<(usize, &(String, f64))> =
        bins.iter().enumerate().filter(|(_, b)| b.1 > 0.0).collect();
    let sizes: Vec<f64> = shown.iter().map(|(_, b)| b.1).collect();
    let colors: Vec<RGBColor> = shown
        .iter()
        .map(|(i, b)| {
            if b.0 == "straight" {
                RGBColor(150, 150, 150)
            } else {
                viridis(*i as f64, 0.0, bins.len() as f64)
            }
        })
        .collect();
    let labels: Vec<String> = shown
        .iter()
        // Slivers stay unlabelled (the bars show them); their labels would overlap.
        .map(|(_, b)| {
            if b.1 >= 0.03 {
                format!("{} {:.0}%", b.0, b.1 * 100.0)
            } else {
                String::new()
            }
        })
        .collect();
    let mut pie = Pie::new(&centre, &radius, &sizes, &colors, &labels);
    pie.label_style((FONT, 13).into_font().color(&BLACK));
    pie.label_offset(20.0);
    right.draw(&pie)?;
    Ok(())
}

/// Fig. 5: inside-wheel angle, ideal and four-bar, against turn radius.
pub fn angles<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PairData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let top = d
        .angles
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1.max(p.2)))
        .fold(0.0f64, f64::max)
        * 1.05;
    let mut c = ChartBuilder::on(root)
        .caption(
            format!("Inside-wheel angle against turn radius, {}", d.vehicle),
            (FONT, TITLE),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((4.0f64..250.0).log_scale(), 0.0..top.max(1.0))?;
    c.configure_mesh()
        .x_labels(8)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("turn radius (m, log scale)")
        .y_desc("inside-wheel angle (deg)")
        .label_style((FONT, TICK))
        .axis_desc_style((FONT, LABEL))
        .draw()?;
    let palette = [BLUE, RED, GREEN];
    if let Some(first) = d.angles.first() {
        c.draw_series(LineSeries::new(
            first.points.iter().map(|p| (p.0, p.2)),
            BLACK.stroke_width(3),
        ))?
        .label("ideal (Ackermann)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3)));
    }
    for (k, s) in d.angles.iter().enumerate() {
        let color = palette[k % palette.len()];
        c.draw_series(LineSeries::new(
            s.points.iter().map(|p| (p.0, p.1)),
            color.stroke_width(2),
        ))?
        .label(format!("four-bar: {}", s.label))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    legend(&mut c, SeriesLabelPosition::UpperRight, 0.8)?;
    Ok(())
}

/// Marching squares: the segments where `grid` crosses `level`.
fn contour(g: &Grid, level: f64) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    let (nx, ny) = (g.r3_m.len(), g.aa_deg.len());
    let v = |i: usize, j: usize| g.values[i * ny + j];
    let lerp = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        let t = (level - a.2) / (b.2 - a.2);
        (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
    };
    for i in 0..nx.saturating_sub(1) {
        for j in 0..ny.saturating_sub(1) {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let vals: Vec<Option<f64>> = corners.iter().map(|&(a, b)| v(a, b)).collect();
            if vals.iter().any(Option::is_none) {
                continue;
            }
            let p: Vec<(f64, f64, f64)> = corners
                .iter()
                .zip(&vals)
                .map(|(&(a, b), val)| (g.r3_m[a], g.aa_deg[b], val.expect("checked")))
                .collect();
            let mut cross = Vec::new();
            for e in 0..4 {
                let (a, b) = (p[e], p[(e + 1) % 4]);
                if (a.2 < level) != (b.2 < level) {
                    cross.push(lerp(a, b));
                }
            }
            if cross.len() == 2 {
                out.push([cross[0], cross[1]]);
            } else if cross.len() == 4 {
                out.push([cross[0], cross[1]]);
                out.push([cross[2], cross[3]]);
            }
        }
    }
    out
}

/// Figs. 6, 9, 10: a surface over (R3, AA) as a heat map with contours, the optimum,
/// the current linkage and the near-optimal region marked; with the valley and its
/// linear fit (Fig. 7) when `valley` is set.
pub fn surface<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &PairData,
    g: &Grid,
    valley: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 140);
    let mut vals: Vec<f64> = g.values.iter().flatten().copied().collect();
    vals.sort_by(f64::total_cmp);
    let lo = vals.first().copied().unwrap_or(0.0);
    // The cap (90th percentile) keeps the walls from washing out the valley.
    let hi = vals
        .get(vals.len() * 9 / 10)
        .copied()
        .unwrap_or(lo)
        .max(lo * (1.0 + 1e-6) + 1e-12);
    // A log scale when the values are positive: they span decades.
    let log = lo > 0.0;
    let tr = move |v: f64| if log { v.max(lo).ln() } else { v };
    let (tlo, thi) = (tr(lo), tr(hi));
    let (x0, x1) = (g.r3_m[0], *g.r3_m.last().expect("grid"));
    let (y0, y1) = (g.aa_deg[0], *g.aa_deg.last().expect("grid"));
    let mut c = ChartBuilder::on(&main)
        .caption(&g.title, (FONT, TITLE))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh()
        .disable_mesh()
        .x_desc("tie-rod length R3 (m)")
        .y_desc("Ackermann angle AA (deg)")
        .label_style((FONT, TICK))
        .axis_desc_style((FONT, LABEL))
        .draw()?;
    let (nx, ny) = (g.r3_m.len(), g.aa_deg.len());
    let half = |v: &[f64], i: usize| {
        let a = if i == 0 {
            v[0]
        } else {
            0.5 * (v[i - 1] + v[i])
        };
        let b = if i + 1 == v.len() {
            v[i]
        } else {
            0.5 * (v[i] + v[i + 1])
        };
        (a, b)
    };
    c.draw_series((0..nx).flat_map(|i| {
        (0..ny).map(move |j| {
            let (xa, xb) = half(&g.r3_m, i);
            let (ya, yb) = half(&g.aa_deg, j);
            let color = match g.values[i * ny + j] {
                Some(v) => viridis(tr(v.min(hi)), tlo, thi),
                None => RGBColor(225, 225, 225),
            };
            Rectangle::new([(xa, ya), (xb, yb)], color.filled())
        })
    }))?;
    // Contours at levels evenly spaced in the colour scale.
    for k in 1..=7 {
        let t = tlo + (thi - tlo) * k as f64 / 8.0;
        let level = if log { t.exp() } else { t };
        for seg in contour(g, level) {
            c.draw_series(std::iter::once(PathElement::new(
                seg.to_vec(),
                WHITE.mix(0.8).stroke_width(1),
            )))?;
        }
    }
    // The near-optimal region (the optimizer's ranges) and the designs.
    // Drawn at least 1 % of each axis wide, to be seen.
    if let Some((r, a)) = d.near {
        let (mr, ma) = (0.005 * (x1 - x0), 0.005 * (y1 - y0));
        c.draw_series(std::iter::once(Rectangle::new(
            [
                (
                    r.0.min(0.5 * (r.0 + r.1) - mr),
                    a.0.min(0.5 * (a.0 + a.1) - ma),
                ),
                (
                    r.1.max(0.5 * (r.0 + r.1) + mr),
                    a.1.max(0.5 * (a.0 + a.1) + ma),
                ),
            ],
            RED.stroke_width(2),
        )))?
        .label("near-optimal (within 1 %)")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], RED.stroke_width(2)));
    }
    // A tie rod ahead of the axle (R3 > T) lies off this map of the paper's layout:
    // the legend still names it.
    let on_map = (x0..=x1).contains(&d.optimum.0) && (y0..=y1).contains(&d.optimum.1);
    let marks = on_map.then(|| Cross::new((d.optimum.0, d.optimum.1), 8, RED.stroke_width(3)));
    c.draw_series(marks)?
        .label(format!(
            "optimum (pipeline objective): R3 {:.3} m, AA {:.2}°{}",
            d.optimum.0,
            d.optimum.1,
            if on_map {
                ""
            } else {
                " (tie rod ahead, off this map)"
            }
        ))
        .legend(|(x, y)| Cross::new((x + 8, y), 6, RED.stroke_width(3)));
    if let Some(cur) = d.current {
        c.draw_series(std::iter::once(TriangleMarker::new(
            cur,
            9,
            MAGENTA.filled(),
        )))?
        .label(format!("current R3 {:.3} m, AA {:.2}°", cur.0, cur.1))
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 6, MAGENTA.filled()));
    }
    if valley {
        c.draw_series(
            g.valley
                .iter()
                .map(|&(x, y)| Circle::new((x, y), 3, WHITE.filled())),
        )?
        .label("valley: best AA per R3")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, WHITE.filled()));
        if let Some((slope, icpt)) = g.valley_fit {
            let (va, vb) = extent(g.valley.iter().map(|p| p.0));
            c.draw_series(LineSeries::new(
                [va, vb].map(|x| (x, icpt + slope * x)),
                BLACK.stroke_width(2),
            ))?
            .label(format!("linear fit AA = {icpt:.2} + {slope:.2}·R3"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        }
    }
    legend(&mut c, SeriesLabelPosition::UpperRight, 0.85)?;
    colorbar(&bar, lo, hi, log, &g.unit, |v| viridis(tr(v), tlo, thi))?;
    Ok(())
}

/// Fig. 7: the valley of A_total (best AA per R3) and its linear fit.
pub fn valley<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, g: &Grid) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    if g.valley.is_empty() {
        return Ok(());
    }
    let (x0, x1) = extent(g.valley.iter().map(|p| p.0));
    let (y0, y1) = extent(g.valley.iter().map(|p| p.1));
    let pad = |a: f64, b: f64| 0.05 * (b - a).max(1e-3);
    let mut c = ChartBuilder::on(root)
        .caption(
            "The valley of A_total and its linear fit (Fig. 7)",
            (FONT, TITLE),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (x0 - pad(x0, x1))..(x1 + pad(x0, x1)),
            (y0 - pad(y0, y1))..(y1 + pad(y0, y1)),
        )?;
    c.configure_mesh()
        .x_desc("tie-rod length R3 (m)")
        .y_desc("best Ackermann angle AA (deg)")
        .label_style((FONT, TICK))
        .axis_desc_style((FONT, LABEL))
        .draw()?;
    c.draw_series(g.valley.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?
        .label("best AA for each R3 (grid)")
        .legend(|(x, y)| Circle::new((x + 8, y), 4, BLUE.filled()));
    if let Some((slope, icpt)) = g.valley_fit {
        c.draw_series(LineSeries::new(
            [x0, x1].map(|x| (x, icpt + slope * x)),
            BLACK.stroke_width(2),
        ))?
        .label(format!("AA = {icpt:.2}° + {slope:.2}°/m · R3"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    legend(&mut c, SeriesLabelPosition::UpperLeft, 0.85)?;
    Ok(())
}

/// Mileage lost against tie-rod length error and Ackermann-angle error around the optimum.
pub fn sensitivity<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PairData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    for (area, pts, xdesc, title) in [
        (
            &left,
            &d.sens_r3,
            "tie-rod length error (mm)",
            "Mileage lost vs. tie-rod error",
        ),
        (
            &right,
            &d.sens_aa,
            "Ackermann-angle error (deg)",
            "Mileage lost vs. Ackermann-angle error",
        ),
    ] {
        if pts.is_empty() {
            continue;
        }
        let (xa, xb) = (pts[0].0, pts[pts.len() - 1].0);
        let (ya, yb) = extent(pts.iter().map(|p| p.1));
        let pad = (yb - ya).max(1e-6) * 0.1;
        let mut c = ChartBuilder::on(area)
            .caption(title, (FONT, 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xa..xb, (ya - pad)..(yb + pad))?;
        c.configure_mesh()
            .x_desc(xdesc)
            .y_desc("mileage lost (MPG)")
            .label_style((FONT, TICK))
            .axis_desc_style((FONT, LABEL))
            .draw()?;
        c.draw_series(LineSeries::new(pts.iter().copied(), BLUE.stroke_width(2)))?;
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))?;
    }
    Ok(())
}

/// Equal-scale ranges around `(x0..x1, y0..y1)` for a plot of `w × h` pixels.
fn equal_scale(
    (mut x0, mut x1, mut y0, mut y1): (f64, f64, f64, f64),
    (w, h): (u32, u32),
) -> (f64, f64, f64, f64) {
    let (dx, dy) = (x1 - x0, y1 - y0);
    let aspect = w as f64 / h as f64;
    if dx / dy < aspect {
        let pad = 0.5 * (dy * aspect - dx);
        (x0, x1) = (x0 - pad, x1 + pad);
    } else {
        let pad = 0.5 * (dx / aspect - dy);
        (y0, y1) = (y0 - pad, y1 + pad);
    }
    (x0, x1, y0, y1)
}

/// The build drawing, to scale in plan view: straight ahead (left), with each arm's
/// line drawn on to the rear axle; at lock in a left turn (right), with each wheel's
/// axis drawn to where it meets the rear axle line, beside the rear axle centre.
pub fn plan_view<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PlanData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&d.title, (FONT, TITLE))?;
    let (top, body) = root.split_vertically(34);
    top.draw(&Text::new(
        d.dimensions.clone(),
        (12, 6),
        (FONT, TICK).into_font().color(&BLACK),
    ))?;
    let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
    let t = d.track_m;
    let wb = d.wheelbase_m;
    let wheel_m = 0.40; // a wheel's drawn length (a 16-inch tire is about 0.45 m)
    for (area, pose, title, lock) in [
        (&left, &d.straight, "straight ahead", false),
        (&right, &d.lock, "at lock, turning left", true),
    ] {
        let (w, h) = area.dim_in_pixel();
        let lo_x = if lock {
            // The turn centre lies on the rear axle line, inside the turn.
            let r = wb / pose.wheel_rad[0].tan().max(1e-3) - t / 2.0;
            (-r - 0.2).max(-4.0 * wb)
        } else {
            -t / 2.0 - 0.35
        };
        let ext = equal_scale((lo_x, t / 2.0 + 0.35, -wb - 0.35, 0.35), (w - 70, h - 70));
        let mut c = ChartBuilder::on(area)
            .caption(title, (FONT, LABEL))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(ext.0..ext.1, ext.2..ext.3)?;
        c.configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style((FONT, TICK))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .draw()?;
        let grey = RGBColor(120, 120, 120);
        // Frame: the front axle (kingpin to kingpin), the spine, the rear axle and wheel.
        c.draw_series([
            PathElement::new(vec![(-t / 2.0, 0.0), (t / 2.0, 0.0)], grey.stroke_width(2)),
            PathElement::new(vec![(0.0, 0.0), (0.0, -wb)], grey.stroke_width(1)),
        ])?;
        c.draw_series(std::iter::once(Circle::new((0.0, -wb), 5, BLACK.filled())))?
            .label("rear axle centre")
            .legend(|(x, y)| Circle::new((x + 7, y), 4, BLACK.filled()));
        c.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, -wb - wheel_m / 2.0), (0.0, -wb + wheel_m / 2.0)],
            BLACK.stroke_width(6),
        )))?;
        draw_pose(&mut c, d, pose, wheel_m)?;
        let blue = RGBColor(30, 90, 200);
        if lock {
            // Each front wheel's axis, to the rear axle line: where the two meet the
            // rear axle centre's line is where a perfect Ackermann geometry turns.
            let mut first = true;
            for (k, a) in d.kingpins_m.iter().zip(pose.wheel_rad) {
                // The axis is perpendicular to the wheel: direction (−cos a, −sin a).
                let s = (k[1] + wb) / a.sin().max(1e-9);
                let end = (k[0] - s * a.cos(), -wb);
                let s = c.draw_series(std::iter::once(PathElement::new(
                    vec![(k[0], k[1]), end],
                    blue.stroke_width(1),
                )))?;
                if first {
                    s.label("front wheels' axes").legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 15, y)], blue.stroke_width(1))
                    });
                    first = false;
                }
            }
            c.draw_series(std::iter::once(PathElement::new(
                vec![(ext.0, -wb), (0.0, -wb)],
                grey.stroke_width(1),
            )))?;
        } else {
            // Each arm's line on to the rear axle: through its centre is the rule of thumb.
            let mut first = true;
            for (k, tip) in d.kingpins_m.iter().zip(pose.tips_m) {
                let (dx, dy) = (tip[0] - k[0], tip[1] - k[1]);
                let s = (-wb - k[1]) / dy;
                let end = (k[0] + s * dx, -wb);
                let s = c.draw_series(DashedLineSeries::new(
                    vec![(k[0], k[1]), end],
                    6,
                    4,
                    blue.stroke_width(1),
                ))?;
                if first {
                    s.label("arm lines, to the rear axle")
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 15, y)], blue.stroke_width(1))
                        });
                    first = false;
                }
            }
        }
        legend(&mut c, SeriesLabelPosition::LowerRight, 0.9)?;
    }
    Ok(())
}

/// The front wheels, arms and tie rod of one pose.
fn draw_pose<DB: DrawingBackend, CT: CoordTranslate<From = (f64, f64)>>(
    c: &mut ChartContext<'_, DB, CT>,
    d: &PlanData,
    pose: &PlanPose,
    wheel_m: f64,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let red = RGBColor(200, 40, 40);
    for (k, a) in d.kingpins_m.iter().zip(pose.wheel_rad) {
        let (s, co) = a.sin_cos();
        let h = wheel_m / 2.0;
        // The wheel points along (−sin a, cos a).
        c.draw_series(std::iter::once(PathElement::new(
            vec![(k[0] + h * s, k[1] - h * co), (k[0] - h * s, k[1] + h * co)],
            BLACK.stroke_width(6),
        )))?;
    }
    for (k, tip) in d.kingpins_m.iter().zip(pose.tips_m) {
        c.draw_series(std::iter::once(PathElement::new(
            vec![(k[0], k[1]), (tip[0], tip[1])],
            red.stroke_width(3),
        )))?;
        c.draw_series(std::iter::once(Circle::new(
            (tip[0], tip[1]),
            3,
            red.filled(),
        )))?;
    }
    c.draw_series(std::iter::once(PathElement::new(
        vec![
            (pose.tips_m[0][0], pose.tips_m[0][1]),
            (pose.tips_m[1][0], pose.tips_m[1][1]),
        ],
        red.stroke_width(2),
    )))?
    .label("arms and tie rod")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], red.stroke_width(3)));
    Ok(())
}
