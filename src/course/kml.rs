//! KML and KMZ: placemarks in any Document/Folder nesting, with `LineString`,
//! `LinearRing`, `MultiGeometry`, `gx:Track`/`gx:MultiTrack` and KML 2.3
//! `Track`/`MultiTrack`. quick-xml does the XML; this module only knows KML's shapes.
//!
//! Coordinates are read the way Google Earth writes them and people edit them: tuples
//! separated by any white space (spaces, tabs, newlines), a stray space after a comma,
//! an altitude or none. A placemark without a line (a point, or no geometry at all) is
//! skipped. The parts of one placemark are joined when they chain end to start.

use super::{chain, CourseError, TraceLine};
use quick_xml::events::Event;
use quick_xml::Reader;
use std::io::Read;

pub fn read_kmz(bytes: &[u8]) -> Result<Vec<TraceLine>, CourseError> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| CourseError::Parse(format!("not a KMZ (zip) archive: {e}")))?;
    // Google Earth puts the document in `doc.kml`; otherwise take the first .kml at the root.
    let names: Vec<String> = zip
        .file_names()
        .filter_map(|n| n.ok().map(|n| n.to_string()))
        .collect();
    let pick = names
        .iter()
        .find(|n| n.eq_ignore_ascii_case("doc.kml"))
        .or_else(|| {
            names
                .iter()
                .find(|n| n.to_ascii_lowercase().ends_with(".kml"))
        })
        .ok_or_else(|| CourseError::Parse("the KMZ archive holds no .kml file".into()))?
        .clone();
    let mut kml = Vec::new();
    zip.by_name(&pick)
        .and_then(|mut f| f.read_to_end(&mut kml).map_err(Into::into))
        .map_err(|e| CourseError::Parse(format!("cannot unpack {pick} from the KMZ: {e}")))?;
    read(&kml)
}

#[derive(Default)]
struct Placemark {
    name: Option<String>,
    parts: Vec<Vec<(f64, f64)>>,
}

pub fn read(bytes: &[u8]) -> Result<Vec<TraceLine>, CourseError> {
    let mut reader = Reader::from_reader(bytes);
    let mut buf = Vec::new();
    let mut stack: Vec<String> = Vec::new();
    let mut text = String::new();
    let mut placemark: Option<Placemark> = None;
    let mut track: Option<Vec<(f64, f64)>> = None;
    let mut out = Vec::new();
    let mut skipped = 0usize;
    loop {
        let position = reader.buffer_position();
        let event = reader
            .read_event_into(&mut buf)
            .map_err(|e| super::xml_error(position, e))?;
        match event {
            Event::Start(e) => {
                let name = e.local_name().as_ref().to_string();
                match name.as_str() {
                    "Placemark" => placemark = Some(Placemark::default()),
                    "Track" => track = Some(Vec::new()),
                    _ => {}
                }
                stack.push(name);
                text.clear();
            }
            // `<Placemark/>` and friends: an element with nothing in it.
            Event::Empty(e) if e.local_name().as_ref() == "Placemark" => skipped += 1,
            Event::Text(t) => text.push_str(&t.xml10_content()),
            Event::CData(t) => text.push_str(&t.into_inner()),
            Event::GeneralRef(r) => {
                let name = r.as_ref().to_string();
                match r.resolve_char_ref().ok().flatten() {
                    Some(c) => text.push(c),
                    None => text.push_str(match name.as_str() {
                        "amp" => "&",
                        "lt" => "<",
                        "gt" => ">",
                        "quot" => "\"",
                        "apos" => "'",
                        _ => "",
                    }),
                }
            }
            Event::End(_) => {
                let name = stack.pop().unwrap_or_default();
                let parent = stack.last().map(String::as_str).unwrap_or("");
                match name.as_str() {
                    "name" if parent == "Placemark" => {
                        if let Some(p) = placemark.as_mut() {
                            p.name = Some(text.trim().to_string());
                        }
                    }
                    "coordinates" if matches!(parent, "LineString" | "LinearRing") => {
                        let line = parse_coordinates(&text);
                        if let (Some(p), false) = (placemark.as_mut(), line.is_empty()) {
                            p.parts.push(line);
                        }
                    }
                    "coord" if parent == "Track" => {
                        if let Some(t) = track.as_mut() {
                            let v: Vec<f64> = text
                                .split_whitespace()
                                .filter_map(|s| s.parse().ok())
                                .collect();
                            t.push(match v.as_slice() {
                                [lon, lat, ..] => (*lon, *lat),
                                _ => (f64::NAN, f64::NAN),
                            });
                        }
                    }
                    "Track" => {
                        if let (Some(t), Some(p)) = (track.take(), placemark.as_mut()) {
                            if !t.is_empty() {
                                p.parts.push(t);
                            }
                        }
                    }
                    "Placemark" => {
                        if let Some(p) = placemark.take() {
                            if p.parts.is_empty() {
                                skipped += 1;
                            } else {
                                out.extend(join_parts(p));
                            }
                        }
                    }
                    _ => {}
                }
                text.clear();
            }
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    if out.is_empty() {
        let why = if skipped > 0 {
            format!("; {skipped} placemark(s) have no line geometry")
        } else {
            String::new()
        };
        return Err(CourseError::NoLine(why));
    }
    Ok(out)
}

/// The parts of one placemark as one line when they chain, else one line each.
fn join_parts(p: Placemark) -> Vec<TraceLine> {
    let lines: Vec<TraceLine> = p
        .parts
        .into_iter()
        .map(|points| TraceLine {
            name: p.name.clone(),
            aliases: Vec::new(),
            points,
        })
        .collect();
    if lines.len() == 1 {
        return lines;
    }
    match chain(&lines) {
        Some(points) => vec![TraceLine {
            name: p.name,
            aliases: Vec::new(),
            points,
        }],
        None => lines
            .into_iter()
            .enumerate()
            .map(|(i, l)| TraceLine {
                name: l.name.map(|n| format!("{n} (part {})", i + 1)),
                aliases: Vec::new(),
                points: l.points,
            })
            .collect(),
    }
}

/// `lon,lat[,alt]` tuples separated by white space; white space next to a comma is
/// part of the tuple, not a separator.
fn parse_coordinates(text: &str) -> Vec<(f64, f64)> {
    let mut joined = String::with_capacity(text.len());
    let mut pending_space = false;
    for c in text.chars() {
        if c.is_whitespace() {
            pending_space = true;
            continue;
        }
        if pending_space && c != ',' && !joined.ends_with(',') && !joined.is_empty() {
            joined.push(' ');
        }
        pending_space = false;
        joined.push(c);
    }
    joined
        .split(' ')
        .filter(|t| !t.is_empty())
        .map(|t| {
            let mut it = t.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN));
            match (it.next(), it.next()) {
                (Some(lon), Some(lat)) => (lon, lat),
                _ => (f64::NAN, f64::NAN),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinate_quirks() {
        let text = "\n\t-112.08,36.10,0\n  -112.09, 36.11\t-112.10 ,36.12,5 \n";
        assert_eq!(
            parse_coordinates(text),
            vec![(-112.08, 36.10), (-112.09, 36.11), (-112.10, 36.12)]
        );
        assert!(parse_coordinates("   ").is_empty());
    }

    #[test]
    fn nested_folders_track_and_names() {
        let kml = r#"<?xml version="1.0"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">
<Document><Folder><Folder>
  <Placemark><name>Pin</name><Point><coordinates>1,2</coordinates></Point></Placemark>
  <Placemark><name>Lap &amp; more</name>
    <gx:Track><when>t</when><gx:coord>10 20 3</gx:coord><gx:coord>10.001 20 3</gx:coord><gx:coord>10.001 20.001 3</gx:coord></gx:Track>
  </Placemark>
</Folder></Folder></Document></kml>"#;
        let lines = read(kml.as_bytes()).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].name.as_deref(), Some("Lap & more"));
        assert_eq!(lines[0].points.len(), 3);
    }
}
