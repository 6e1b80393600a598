//! GPX 1.0/1.1: `trk`/`trkseg`/`trkpt` (segments of a track joined in order) and
//! `rte`/`rtept`, points in their `lat`/`lon` attributes.

use super::{CourseError, TraceLine};
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

pub fn read(bytes: &[u8]) -> Result<Vec<TraceLine>, CourseError> {
    let mut reader = Reader::from_reader(bytes);
    let mut buf = Vec::new();
    let mut out: Vec<TraceLine> = Vec::new();
    let mut current: Option<TraceLine> = None;
    let mut in_name = false;
    let mut depth_of_owner = 0usize;
    let mut depth = 0usize;
    loop {
        let position = reader.buffer_position();
        let event = reader
            .read_event_into(&mut buf)
            .map_err(|e| super::xml_error(position, e))?;
        match event {
            Event::Start(e) => {
                depth += 1;
                match e.local_name().as_ref() {
                    "trk" | "rte" => {
                        current = Some(TraceLine {
                            name: None,
                            aliases: Vec::new(),
                            points: Vec::new(),
                        });
                        depth_of_owner = depth;
                    }
                    "trkpt" | "rtept" => point(&e, &mut current, reader.buffer_position())?,
                    "name" if depth == depth_of_owner + 1 => in_name = true,
                    _ => {}
                }
            }
            Event::Empty(e) => {
                if matches!(e.local_name().as_ref(), "trkpt" | "rtept") {
                    point(&e, &mut current, reader.buffer_position())?;
                }
            }
            Event::Text(t) if in_name => {
                if let Some(c) = current.as_mut() {
                    c.name = Some(t.xml10_content().trim().to_string());
                }
            }
            Event::End(e) => {
                match e.local_name().as_ref() {
                    "trk" | "rte" => out.extend(current.take()),
                    "name" => in_name = false,
                    _ => {}
                }
                depth = depth.saturating_sub(1);
            }
            Event::Eof => break,
            _ => {}
        }
        buf.clear();
    }
    out.retain(|l| !l.points.is_empty());
    if out.is_empty() {
        return Err(CourseError::NoLine(
            "; the GPX has no trk or rte with points".into(),
        ));
    }
    Ok(out)
}

fn point(e: &BytesStart, current: &mut Option<TraceLine>, pos: u64) -> Result<(), CourseError> {
    let mut lat = None;
    let mut lon = None;
    for a in e.attributes().flatten() {
        let v = a.value.trim().parse::<f64>().ok();
        match a.key.local_name().as_ref() {
            "lat" => lat = v,
            "lon" => lon = v,
            _ => {}
        }
    }
    match (current.as_mut(), lat, lon) {
        (Some(c), Some(lat), Some(lon)) => {
            c.points.push((lon, lat));
            Ok(())
        }
        (None, _, _) => Ok(()),
        _ => Err(CourseError::Parse(format!(
            "a point near byte {pos} lacks a numeric lat or lon attribute"
        ))),
    }
}
