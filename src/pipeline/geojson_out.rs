//! Fitted segments as GeoJSON, to open in QGIS or geojson.io: one LineString feature
//! per segment, arcs drawn along their fitted circle and colored by radius (the
//! `stroke` property of the simplestyle convention), straights in grey.

use super::inputs::InputError;
use crate::course::Course;
use crate::fit::{FittedCourse, SegmentKind};
use serde_json::{json, Value};
use std::path::Path;

/// A color from red (tight) through yellow to blue (wide) on a log scale of 8–250 m.
pub fn radius_color(radius_m: f64) -> String {
    let t = ((radius_m.max(8.0).ln() - 8f64.ln()) / (250f64.ln() - 8f64.ln())).clamp(0.0, 1.0);
    let (r, g, b) = if t < 0.5 {
        let u = t / 0.5;
        (215.0 + 40.0 * u, 48.0 + 207.0 * u * 0.85, 39.0 + 100.0 * u)
    } else {
        let u = (t - 0.5) / 0.5;
        (255.0 - 186.0 * u, 224.0 - 107.0 * u, 139.0 + 41.0 * u)
    };
    format!("#{:02x}{:02x}{:02x}", r as u8, g as u8, b as u8)
}

/// Writes the fitted course atomically.
pub fn write_fit_geojson(
    path: &Path,
    course: &Course,
    fit: &FittedCourse,
) -> Result<(), InputError> {
    let p = &course.projection;
    let features: Vec<Value> = fit
        .segments
        .iter()
        .map(|s| {
            let xy: Vec<[f64; 2]> = match (s.kind, s.centre, s.radius_m) {
                (SegmentKind::Arc, Some(c), Some(r)) => {
                    let a = course.point_at(s.start_m);
                    let a0 = (a[1] - c[1]).atan2(a[0] - c[0]);
                    let n = ((s.turn_rad.abs().to_degrees() / 3.0).ceil() as usize).max(2);
                    (0..=n)
                        .map(|i| {
                            let ang = a0 + s.turn_rad * i as f64 / n as f64;
                            [c[0] + r * ang.cos(), c[1] + r * ang.sin()]
                        })
                        .collect()
                }
                _ => course.stretch(s.start_m, s.end_m),
            };
            let coords: Vec<[f64; 2]> = xy
                .iter()
                .map(|q| {
                    let (lon, lat) = p.inverse(q[0], q[1]);
                    [(lon * 1e7).round() / 1e7, (lat * 1e7).round() / 1e7]
                })
                .collect();
            let stroke = s.radius_m.map_or("#888888".to_string(), radius_color);
            json!({
                "type": "Feature",
                "properties": {
                    "index": s.index,
                    "kind": format!("{:?}", s.kind).to_lowercase(),
                    "direction": format!("{:?}", s.direction).to_lowercase(),
                    "radius_m": s.radius_m,
                    "radius_se_m": s.radius_se_m,
                    "length_m": s.length_m,
                    "turn_deg": s.turn_rad.to_degrees(),
                    "start_m": s.start_m,
                    "end_m": s.end_m,
                    "stroke": stroke,
                    "stroke-width": if s.kind == SegmentKind::Arc { 4 } else { 2 },
                },
                "geometry": { "type": "LineString", "coordinates": coords },
            })
        })
        .collect();
    let doc = json!({ "type": "FeatureCollection", "name": course.name, "features": features });
    super::write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &doc).map_err(std::io::Error::other)?;
        std::io::Write::write_all(w, b"\n")
    })
    .map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })
}
