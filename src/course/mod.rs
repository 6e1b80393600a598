//! Traced courses: lon/lat polylines read from GeoJSON, KML/KMZ, GPX or Shell's track
//! CSV, validated, and projected to metres.
//!
//! Readers take bytes and return every line they find ([`TraceLine`]); [`ingest`] picks
//! the course among them (by `--feature`, or by joining placemarks that chain end to
//! start), checks it, and projects it about its centre ([`Projection`]).

mod geojson_reader;
mod gpx;
mod kml;
mod project;
mod shell_csv;

pub use project::Projection;

/// A lon/lat line found in a trace file, before any checks.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceLine {
    /// The feature's or placemark's name (or `id`), if it has one.
    pub name: Option<String>,
    /// Other names `--feature` may use for it (a GeoJSON feature's `Name`, `id`, ...).
    pub aliases: Vec<String>,
    /// `(lon, lat)` in degrees, in file order.
    pub points: Vec<(f64, f64)>,
}

/// The trace formats ackertrack reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraceFormat {
    /// RFC 7946 GeoJSON.
    GeoJson,
    /// KML (Google Earth).
    Kml,
    /// Zipped KML.
    Kmz,
    /// GPX tracks and routes.
    Gpx,
    /// Shell Eco-marathon track CSV (`LongX`, `LatY` columns).
    ShellCsv,
}

impl TraceFormat {
    /// The format a file name's extension stands for.
    pub fn from_extension(ext: &str) -> Option<Self> {
        Some(match ext.to_ascii_lowercase().as_str() {
            "geojson" | "json" => Self::GeoJson,
            "kml" => Self::Kml,
            "kmz" => Self::Kmz,
            "gpx" => Self::Gpx,
            "csv" => Self::ShellCsv,
            _ => return None,
        })
    }
}

/// A trace that cannot become a course. Messages are in the user's terms; the caller
/// adds the file name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CourseError {
    /// The file could not be parsed at all.
    #[error("{0}")]
    Parse(String),
    /// No line geometry in the file.
    #[error("no line in the file (a course is a LineString, a KML path or track, or a GPX track or route){0}")]
    NoLine(String),
    /// Several candidate lines and no way to choose.
    #[error("{count} lines that do not join into one lap: pick one with --feature ({names})")]
    Ambiguous {
        /// How many.
        count: usize,
        /// Their names or indices.
        names: String,
    },
    /// `--feature` named nothing.
    #[error("no feature named or numbered `{wanted}` (there are: {names})")]
    NoSuchFeature {
        /// What was asked for.
        wanted: String,
        /// What there is.
        names: String,
    },
    /// Bad coordinates.
    #[error("{feature}: point {index}: {message}")]
    Coordinate {
        /// The feature.
        feature: String,
        /// 1-based point number.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Too few points.
    #[error("{feature} has {distinct} distinct points; a course needs at least 3")]
    TooFewPoints {
        /// The feature.
        feature: String,
        /// How many distinct points.
        distinct: usize,
    },
}

/// How to turn a trace into a course.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IngestOptions {
    /// Pick the line with this name, `id`, or 0-based index.
    pub feature: Option<String>,
    /// Drive the course the other way round.
    pub reverse: bool,
}

/// Ends closer than this (metres) make a closed lap.
pub const CLOSED_TOLERANCE_M: f64 = 30.0;

/// A validated course in a local metric frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Course {
    /// The chosen feature's name (or `#index`).
    pub name: String,
    /// Vertices, metres (`x` east, `y` north), without duplicates and, for a closed
    /// lap, without repeating the first vertex at the end.
    pub points: Vec<[f64; 2]>,
    /// Whether the last vertex joins back to the first.
    pub closed: bool,
    /// Polyline length, including the closing edge of a closed lap, metres.
    pub length_m: f64,
    /// The projection back to lon/lat.
    pub projection: Projection,
    /// Things the user should know that do not stop the analysis.
    pub warnings: Vec<String>,
}

/// Reads every line of a trace file.
pub fn read_lines(bytes: &[u8], format: TraceFormat) -> Result<Vec<TraceLine>, CourseError> {
    match format {
        TraceFormat::GeoJson => geojson_reader::read(text(bytes)?),
        TraceFormat::Kml => kml::read(bytes),
        TraceFormat::Kmz => kml::read_kmz(bytes),
        TraceFormat::Gpx => gpx::read(bytes),
        TraceFormat::ShellCsv => shell_csv::read(text(bytes)?),
    }
}

/// A quick-xml error at the reader's position, in the user's terms.
fn xml_error(position: u64, e: quick_xml::Error) -> CourseError {
    CourseError::Parse(format!("not valid XML at byte {position}: {e}"))
}

fn text(bytes: &[u8]) -> Result<&str, CourseError> {
    std::str::from_utf8(bytes).map_err(|e| CourseError::Parse(format!("not UTF-8 text: {e}")))
}

/// Reads, picks, checks and projects a course.
pub fn ingest(
    bytes: &[u8],
    format: TraceFormat,
    options: &IngestOptions,
) -> Result<Course, CourseError> {
    let lines = read_lines(bytes, format)?;
    let (name, mut lonlat) = pick(lines, options.feature.as_deref())?;
    check_coordinates(&name, &lonlat)?;
    if options.reverse {
        lonlat.reverse();
    }
    build(name, &lonlat)
}

/// One line of a corpus: its name, and the course it makes or why it cannot.
pub type CorpusEntry = (String, Result<Course, CourseError>);

/// Every line of a trace file as a course of its own (a corpus to audit), each named by
/// the last name it answers to (a GeoJSON feature's `id`, else its name, else `#index`).
pub fn every_course(bytes: &[u8], format: TraceFormat) -> Result<Vec<CorpusEntry>, CourseError> {
    Ok(read_lines(bytes, format)?
        .into_iter()
        .enumerate()
        .filter(|(_, l)| !l.points.is_empty())
        .map(|(i, l)| {
            let id = l.aliases.last().cloned().unwrap_or_else(|| label(i, &l));
            let name = label(i, &l);
            let course = check_coordinates(&name, &l.points).and_then(|()| build(name, &l.points));
            (id, course)
        })
        .collect())
}

fn label(i: usize, l: &TraceLine) -> String {
    l.name.clone().unwrap_or_else(|| format!("#{i}"))
}

/// Chooses the course: the named feature, the only line, or lines that chain end to
/// start (a lap drawn as several placemarks).
fn pick(
    lines: Vec<TraceLine>,
    feature: Option<&str>,
) -> Result<(String, Vec<(f64, f64)>), CourseError> {
    let lines: Vec<TraceLine> = lines.into_iter().filter(|l| !l.points.is_empty()).collect();
    let names = || {
        lines
            .iter()
            .enumerate()
            .map(|(i, l)| label(i, l))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(wanted) = feature {
        let found = lines
            .iter()
            .enumerate()
            .filter(|(i, l)| {
                l.name.as_deref() == Some(wanted)
                    || l.aliases.iter().any(|a| a == wanted)
                    || wanted == i.to_string()
                    || wanted == format!("#{i}")
            })
            .map(|(i, l)| (label(i, l), l.points.clone()))
            .next();
        return found.ok_or_else(|| CourseError::NoSuchFeature {
            wanted: wanted.into(),
            names: names(),
        });
    }
    match lines.len() {
        0 => Err(CourseError::NoLine(String::new())),
        1 => {
            let l = lines.into_iter().next().expect("one line");
            Ok((label(0, &l), l.points))
        }
        n => match chain(&lines) {
            Some(points) => Ok((label(0, &lines[0]), points)),
            None => Err(CourseError::Ambiguous {
                count: n,
                names: names(),
            }),
        },
    }
}

/// Joins lines whose ends meet (within a few metres), in file order.
fn chain(lines: &[TraceLine]) -> Option<Vec<(f64, f64)>> {
    const JOIN_M: f64 = 5.0;
    let near = |a: (f64, f64), b: (f64, f64)| approx_distance_m(a, b) <= JOIN_M;
    let mut out = lines[0].points.clone();
    for l in &lines[1..] {
        let (first, last) = (l.points[0], *l.points.last().expect("non-empty"));
        let end = *out.last().expect("non-empty");
        if near(end, first) {
            out.extend_from_slice(&l.points[1..]);
        } else if near(end, last) {
            out.extend(l.points.iter().rev().skip(1));
        } else {
            return None;
        }
    }
    Some(out)
}

/// Equirectangular distance, good to well under 1 % over the few metres it is used for.
fn approx_distance_m(a: (f64, f64), b: (f64, f64)) -> f64 {
    let r = 6_371_008.8;
    let mean_lat = (0.5 * (a.1 + b.1)).to_radians();
    let dx = (b.0 - a.0).to_radians() * mean_lat.cos() * r;
    let dy = (b.1 - a.1).to_radians() * r;
    dx.hypot(dy)
}

fn check_coordinates(feature: &str, points: &[(f64, f64)]) -> Result<(), CourseError> {
    for (i, &(lon, lat)) in points.iter().enumerate() {
        let bad = |message: String| CourseError::Coordinate {
            feature: feature.into(),
            index: i + 1,
            message,
        };
        if !(lon.is_finite() && lat.is_finite()) {
            return Err(bad(format!("coordinate ({lon}, {lat}) is not a number")));
        }
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            let hint = if lon.abs() <= 90.0 && lat.abs() <= 180.0 {
                " — it looks like latitude and longitude are swapped (GeoJSON and KML give longitude first)"
            } else {
                ""
            };
            return Err(bad(format!(
                "longitude {lon}, latitude {lat} is out of range{hint}"
            )));
        }
    }
    Ok(())
}

fn build(name: String, lonlat: &[(f64, f64)]) -> Result<Course, CourseError> {
    // Centre of the bounding box; longitudes unwrapped around the first point so a
    // course across the antimeridian stays in one piece.
    let lon_ref = lonlat[0].0;
    let unwrap = |lon: f64| lon_ref + (lon - lon_ref + 180.0).rem_euclid(360.0) - 180.0;
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for &(lon, lat) in lonlat {
        let lon = unwrap(lon);
        lo = (lo.0.min(lon), lo.1.min(lat));
        hi = (hi.0.max(lon), hi.1.max(lat));
    }
    let projection = Projection::centred_at(0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
    let mut points: Vec<[f64; 2]> = Vec::with_capacity(lonlat.len());
    for &(lon, lat) in lonlat {
        let p = projection.forward(lon, lat);
        // Duplicate consecutive points (within a millimetre) carry no information.
        if points.last().is_none_or(|q| dist(*q, p) > 1e-3) {
            points.push(p);
        }
    }
    let mut warnings = Vec::new();
    let mut closed = false;
    if points.len() >= 3 {
        let gap = dist(points[0], *points.last().expect("non-empty"));
        if gap <= 1e-3 {
            points.pop();
            closed = true;
        } else if gap <= CLOSED_TOLERANCE_M {
            closed = true;
        } else {
            warnings.push(format!(
                "the ends are {gap:.0} m apart: treated as an open course (not a lap)"
            ));
        }
    }
    if points.len() < 3 {
        return Err(CourseError::TooFewPoints {
            feature: name,
            distinct: points.len(),
        });
    }
    let length_m = polyline_length(&points, closed);
    if let Some((a, b)) = first_crossing(&points, closed) {
        warnings.push(format!(
            "the course crosses itself (edges {a} and {b}); fine for a figure-eight on a bridge, otherwise check the trace"
        ));
    }
    Ok(Course {
        name,
        points,
        closed,
        length_m,
        projection,
        warnings,
    })
}

impl Course {
    /// The point at lap distance `s_m` from the first vertex (wrapping round a closed lap).
    pub fn point_at(&self, s_m: f64) -> [f64; 2] {
        let n = self.points.len();
        let edges = if self.closed { n } else { n - 1 };
        let mut s = if self.closed {
            s_m.rem_euclid(self.length_m)
        } else {
            s_m.clamp(0.0, self.length_m)
        };
        for k in 0..edges {
            let (a, b) = (self.points[k], self.points[(k + 1) % n]);
            let len = dist(a, b);
            if s <= len || k + 1 == edges {
                let t = if len > 0.0 {
                    (s / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            }
            s -= len;
        }
        self.points[0]
    }

    /// The vertices strictly between lap distances `from_m` and `to_m`, with the two end
    /// points: the course's own shape over that stretch.
    pub fn stretch(&self, from_m: f64, to_m: f64) -> Vec<[f64; 2]> {
        let n = self.points.len();
        let mut out = vec![self.point_at(from_m)];
        let mut acc = 0.0;
        let laps = if self.closed { 2 } else { 1 };
        let edges = if self.closed { n } else { n - 1 };
        'outer: for lap in 0..laps {
            for k in 0..edges {
                let s_vertex = acc;
                acc += dist(self.points[k], self.points[(k + 1) % n]);
                let _ = lap;
                if s_vertex > from_m && s_vertex < to_m {
                    out.push(self.points[k]);
                } else if s_vertex >= to_m {
                    break 'outer;
                }
            }
        }
        out.push(self.point_at(to_m));
        out
    }
}

/// Euclidean distance between two points, metres.
pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    // Not `hypot`: its overflow guard costs several times a square root, and course
    // coordinates are metres.
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The point of the segment `a`–`b` nearest to `q`, and how far along it lies (0 to 1).
pub fn nearest_on_segment(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> ([f64; 2], f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([a[0] + t * dx, a[1] + t * dy], t)
}

/// Length of a polyline, with its closing edge when `closed`.
pub fn polyline_length(points: &[[f64; 2]], closed: bool) -> f64 {
    let open: f64 = points.windows(2).map(|w| dist(w[0], w[1])).sum();
    if closed {
        open + dist(points[points.len() - 1], points[0])
    } else {
        open
    }
}

/// The first pair of non-adjacent edges that cross, found with a uniform grid so that
/// the check stays linear in the number of edges for a course of bounded density.
fn first_crossing(points: &[[f64; 2]], closed: bool) -> Option<(usize, usize)> {
    let n = points.len();
    let edges = if closed { n } else { n - 1 };
    let edge = |i: usize| (points[i], points[(i + 1) % n]);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    // Cells a few edges wide hold a handful of edges each wherever the line runs, so the
    // pairs tested grow with the number of edges, not its square.
    let mut lengths: Vec<f64> = (0..edges).map(|e| dist(edge(e).0, edge(e).1)).collect();
    lengths.sort_by(f64::total_cmp);
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let cell = (4.0 * lengths[lengths.len() / 2])
        .max(span / 65_536.0)
        .max(1e-3);
    let key = |x: f64, y: f64| (((x - lo[0]) / cell) as u32, ((y - lo[1]) / cell) as u32);
    // (cell, edge) for every cell an edge's box touches, sorted so each cell's edges
    // are adjacent: no per-cell allocation.
    let mut entries: Vec<(u64, usize)> = Vec::with_capacity(edges + edges / 4);
    for e in 0..edges {
        let (a, b) = edge(e);
        let (i0, j0) = key(a[0].min(b[0]), a[1].min(b[1]));
        let (i1, j1) = key(a[0].max(b[0]), a[1].max(b[1]));
        for i in i0..=i1 {
            for j in j0..=j1 {
                entries.push(((u64::from(i) << 32) | u64::from(j), e));
            }
        }
    }
    entries.sort_unstable();
    let adjacent =
        |a: usize, b: usize| a.abs_diff(b) <= 1 || (closed && a.abs_diff(b) == edges - 1);
    let mut best: Option<(usize, usize)> = None;
    for group in entries.chunk_by(|x, y| x.0 == y.0) {
        for (k, &(_, a)) in group.iter().enumerate() {
            for &(_, b) in &group[k + 1..] {
                if !adjacent(a, b) && segments_cross(edge(a), edge(b)) {
                    let pair = (a.min(b), a.max(b));
                    best = Some(best.map_or(pair, |q| q.min(pair)));
                }
            }
        }
    }
    best
}

fn segments_cross((a, b): ([f64; 2], [f64; 2]), (c, d): ([f64; 2], [f64; 2])) -> bool {
    let orient = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    let (d1, d2) = (orient(a, b, c), orient(a, b, d));
    let (d3, d4) = (orient(c, d, a), orient(c, d, b));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(name: &str, pts: &[(f64, f64)]) -> TraceLine {
        TraceLine {
            name: Some(name.into()),
            aliases: vec![],
            points: pts.to_vec(),
        }
    }

    #[test]
    fn chained_placemarks_join() {
        let a = line("a", &[(0.0, 0.0), (0.001, 0.0)]);
        let b = line("b", &[(0.002, 0.001), (0.001, 0.0)]); // drawn backwards
        let (_, pts) = pick(vec![a, b], None).unwrap();
        assert_eq!(pts, vec![(0.0, 0.0), (0.001, 0.0), (0.002, 0.001)]);
    }

    #[test]
    fn swapped_coordinates_get_a_hint() {
        let e = check_coordinates("lap", &[(50.5, 118.1)]).unwrap_err();
        assert!(e.to_string().contains("swapped"), "{e}");
    }

    #[test]
    fn closed_lap_and_crossing_detection() {
        let ring: Vec<(f64, f64)> = (0..=40)
            .map(|i| {
                let t = i as f64 / 40.0 * std::f64::consts::TAU;
                (0.001 * t.cos(), 0.001 * t.sin())
            })
            .collect();
        let c = build("ring".into(), &ring).unwrap();
        assert!(c.closed && c.points.len() == 40 && c.warnings.is_empty());
        let eight: Vec<(f64, f64)> = (0..40)
            .map(|i| {
                let t = i as f64 / 40.0 * std::f64::consts::TAU;
                (0.001 * t.sin(), 0.001 * (t.sin() * t.cos()))
            })
            .collect();
        let c = build("eight".into(), &eight).unwrap();
        assert!(
            c.warnings.iter().any(|w| w.contains("crosses itself")),
            "{:?}",
            c.warnings
        );
    }

    #[test]
    fn too_few_points() {
        let e = build("p".into(), &[(0.0, 0.0), (0.0, 0.0), (0.001, 0.0)]).unwrap_err();
        assert_eq!(
            e,
            CourseError::TooFewPoints {
                feature: "p".into(),
                distinct: 2
            }
        );
    }
}
