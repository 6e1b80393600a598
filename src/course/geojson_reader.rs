//! GeoJSON (RFC 7946): a Geometry, Feature or FeatureCollection; LineString and
//! MultiLineString (parts joined end to start), 2D or 3D positions.

use super::{CourseError, TraceLine};
use geojson::{Feature, GeoJson, GeometryValue};

pub fn read(text: &str) -> Result<Vec<TraceLine>, CourseError> {
    let gj: GeoJson = text
        .parse()
        .map_err(|e: geojson::Error| CourseError::Parse(format!("not valid GeoJSON: {e}")))?;
    let mut out = Vec::new();
    let mut kinds = Vec::new();
    match gj {
        GeoJson::Geometry(g) => push(&mut out, &mut kinds, None, &g.value),
        GeoJson::Feature(f) => feature(&mut out, &mut kinds, &f),
        GeoJson::FeatureCollection(fc) => {
            for f in &fc.features {
                feature(&mut out, &mut kinds, f);
            }
        }
    }
    if out.is_empty() {
        kinds.sort();
        kinds.dedup();
        let found = if kinds.is_empty() {
            String::new()
        } else {
            format!("; found only {}", kinds.join(", "))
        };
        return Err(CourseError::NoLine(found));
    }
    Ok(out)
}

fn feature(out: &mut Vec<TraceLine>, kinds: &mut Vec<String>, f: &Feature) {
    let prop = |k: &str| {
        f.properties.as_ref().and_then(|p| p.get(k)).and_then(|v| {
            v.as_str()
                .map(str::to_string)
                .or_else(|| v.is_number().then(|| v.to_string()))
        })
    };
    let id = f.id.as_ref().map(|id| match id {
        geojson::feature::Id::String(s) => s.clone(),
        geojson::feature::Id::Number(n) => n.to_string(),
    });
    let name = prop("name")
        .or_else(|| prop("Name"))
        .or_else(|| prop("id"))
        .or(id.clone());
    // `--feature` may use any of them.
    let aliases: Vec<String> = [prop("name"), prop("Name"), prop("id"), id]
        .into_iter()
        .flatten()
        .collect();
    let before = out.len();
    match &f.geometry {
        Some(g) => push(out, kinds, name, &g.value),
        None => kinds.push("a feature without geometry".into()),
    }
    for l in &mut out[before..] {
        l.aliases = aliases.clone();
    }
}

fn push(
    out: &mut Vec<TraceLine>,
    kinds: &mut Vec<String>,
    name: Option<String>,
    g: &GeometryValue,
) {
    let pts = |line: &[geojson::Position]| -> Vec<(f64, f64)> {
        line.iter()
            .map(|p| match p.as_slice() {
                [lon, lat, ..] => (*lon, *lat),
                _ => (f64::NAN, f64::NAN),
            })
            .collect()
    };
    match g {
        GeometryValue::LineString { coordinates } => out.push(TraceLine {
            name,
            aliases: Vec::new(),
            points: pts(coordinates),
        }),
        GeometryValue::MultiLineString { coordinates } => {
            // Parts are joined end to start, in order (a lap drawn in pieces).
            let mut points = Vec::new();
            for part in coordinates {
                let p = pts(part);
                let skip = usize::from(points.last() == p.first() && !points.is_empty());
                points.extend_from_slice(&p[skip..]);
            }
            out.push(TraceLine {
                name,
                aliases: Vec::new(),
                points,
            });
        }
        GeometryValue::GeometryCollection { geometries } => {
            for g in geometries {
                push(out, kinds, name.clone(), &g.value);
            }
        }
        other => kinds.push(other.type_name().to_string()),
    }
}
