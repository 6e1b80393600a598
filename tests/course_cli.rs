//! Courses through the CLI and the library: every trace format, every KML variant,
//! all 40 F1 circuits, venues, weights and their files.

use crate::common::*;
use ackertrack::course::{dist, ingest, polyline_length, IngestOptions, TraceFormat};
use ackertrack::fit::circle::circumradius;
use ackertrack::fit::{fit, FitOptions, SegmentKind, MIN_RADIUS_M};
use geographiclib_rs::{Geodesic, InverseGeodesic};
use polars::prelude::*;
use std::io::Write;

const KML_DIR: &str = "tests/fixtures/kml-variants";

#[test]
fn every_kml_variant_loads_or_fails_clearly() {
    let expect_ok = [
        "mapbox-togeojson/gxtrack.kml",
        "mapbox-togeojson/gxmultitrack.kml",
        "mapbox-togeojson/multitrack.kml",
        "mapbox-togeojson/non_gx_multitrack.kml",
        "mapbox-togeojson/multigeometry.kml",
    ];
    let expect_err = [
        ("georust-kml/sample.kml", "--feature"),
        ("mapbox-togeojson/linestring.kml", "--feature"),
        ("mapbox-togeojson/multigeometry_discrete.kml", "at least 3"),
        ("mapbox-togeojson/nogeomplacemark.kml", "no line geometry"),
        ("mapbox-togeojson/selfclosing.kml", "no line geometry"),
    ];
    for name in expect_ok {
        let path = format!("{KML_DIR}/{name}");
        let v = json(&["fit", &path]);
        assert!(f(&v, "length_m") > 0.0, "{name}: {v}");
    }
    for (name, why) in expect_err {
        let path = format!("{KML_DIR}/{name}");
        let e = fails(&["fit", &path]);
        assert!(
            e.contains(name.rsplit('/').next().unwrap()) && e.contains(why),
            "{name}: {e}"
        );
    }
    // A placemark picked by name from the many in Google's samples.
    let v = json(&[
        "fit",
        &format!("{KML_DIR}/georust-kml/sample.kml"),
        "--feature",
        "Absolute Extruded",
    ]);
    assert_eq!(v["closed"], false);
}

/// `(id, official length, lon/lat)` of each circuit.
type Circuit = (String, f64, Vec<(f64, f64)>);

fn f1() -> Vec<Circuit> {
    let text =
        std::fs::read_to_string(root().join("tests/fixtures/f1-circuits/f1-circuits.geojson"))
            .unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let coords = f["geometry"]["coordinates"].as_array().unwrap();
            (
                f["properties"]["id"].as_str().unwrap().to_string(),
                f["properties"]["length"].as_f64().unwrap(),
                coords
                    .iter()
                    .map(|c| (c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
                    .collect(),
            )
        })
        .collect()
}

/// Corners the fit made far tighter than their vertices draw them, each by its apex
/// vertex. Two were fitted as compounds (a tight arc, then a long gentle one) whose
/// joint fit went wrong. The Red Bull Ring's Remus hairpin is drawn by vertices 9–10 m
/// apart, the tightest circle through three of them 9.8 m: the joint fit started from
/// the split's own first arc fell into a valley where that arc touches no vertex and
/// came out 4.5 m, fitting seven times worse than the 13 m pair it missed. Monaco's
/// corner 1.48 km into the lap turns 36° at one vertex (13.8 m through it and its
/// neighbours): the best pair from more guesses put a 7.3 m arc that nothing held
/// ahead of a 190 m one, and the lap's loss rose from 3.1 to 4.7 MPG. The others are
/// gentle bends of one vertex, 11–17°, between edges of 14–209 m, whose vertex lies
/// near where its lines meet: the circle through it tangent to both came out 4–25 m
/// (Imola 7.6 m, Kyalami 4.4 m, Estoril 10 m, Miami 25 m) where the vertices draw
/// 250–610 m. A bend's circle may be no wider than one tangent to both its edges on
/// them, which bounds the drawn circle for Imola and Kyalami.
#[test]
fn f1_corners_are_no_tighter_than_their_vertices_draw_them() {
    let bytes =
        std::fs::read(root().join("tests/fixtures/f1-circuits/f1-circuits.geojson")).unwrap();
    for (id, lon, lat) in [
        ("at-1969", 14.754075, 47.226242),
        ("mc-1929", 7.422253, 43.736779),
        ("it-1953", 11.716291, 44.344060),
        ("za-1961", 28.062503, -25.999461),
        ("pt-1972", -9.395908, 38.746138),
        ("us-2022", -80.242156, 25.955859),
    ] {
        let opts = IngestOptions {
            feature: Some(id.into()),
            reverse: false,
        };
        let course = ingest(&bytes, TraceFormat::GeoJson, &opts).unwrap();
        let apex = course.projection.forward(lon, lat);
        let pts = &course.points;
        let k = (0..pts.len())
            .min_by(|&a, &b| dist(pts[a], apex).total_cmp(&dist(pts[b], apex)))
            .unwrap();
        assert!(dist(pts[k], apex) < 0.1, "{id}: no vertex at the apex");
        let s_apex = polyline_length(&pts[..=k], false);
        // Around the closed lap.
        let n = pts.len();
        let at = |i: usize| pts[i % n];
        let k = k + n;
        // The tightest circle through three consecutive vertices about the apex.
        let drawn = (k - 1..=k + 1)
            .map(|i| circumradius(at(i - 1), at(i), at(i + 1)))
            .fold(f64::INFINITY, f64::min);
        // The widest circle tangent to the apex vertex's two edges on them.
        let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
        let turn = heading(at(k), at(k + 1)) - heading(at(k - 1), at(k));
        let half_tan = (0.5 * turn.sin().atan2(turn.cos())).abs().tan();
        let on_edges = dist(at(k - 1), at(k)).min(dist(at(k), at(k + 1))) / half_tan;
        let tightest = fit(&course, &FitOptions::default())
            .segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Arc)
            .filter(|s| {
                [s_apex, s_apex + course.length_m]
                    .iter()
                    .any(|q| (s.start_m - 15.0..s.end_m + 15.0).contains(q))
            })
            .filter_map(|s| s.radius_m)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (0.75 * drawn.min(on_edges)..3.0 * drawn).contains(&tightest),
            "{id}: tightest arc at the apex {tightest} m, its vertices draw {drawn} m \
             ({on_edges} m on its edges)"
        );
    }
}

#[test]
fn all_forty_f1_circuits_ingest_project_and_fit() {
    let bytes =
        std::fs::read(root().join("tests/fixtures/f1-circuits/f1-circuits.geojson")).unwrap();
    let g = Geodesic::wgs84();
    let circuits = f1();
    assert_eq!(circuits.len(), 40);
    for (id, official_m, lonlat) in circuits {
        let opts = IngestOptions {
            feature: Some(id.clone()),
            reverse: false,
        };
        let course =
            ingest(&bytes, TraceFormat::GeoJson, &opts).unwrap_or_else(|e| panic!("{id}: {e}"));
        assert!(course.closed, "{id} is a lap");
        // Projected length against the geodesic length of the same polyline: 0.01 %.
        let mut geodesic = 0.0;
        let mut pts = lonlat.clone();
        if pts.first() != pts.last() {
            pts.push(pts[0]);
        }
        for w in pts.windows(2) {
            let d: f64 = g.inverse(w[0].1, w[0].0, w[1].1, w[1].0);
            geodesic += d;
        }
        let projected = polyline_length(&course.points, course.closed);
        assert!(
            ((projected - geodesic) / geodesic).abs() < 1e-4,
            "{id}: {projected} vs {geodesic}"
        );
        // The traces are within a few percent of the official lap lengths.
        assert!(
            ((projected - official_m) / official_m).abs() < 0.06,
            "{id}: {projected} vs {official_m}"
        );
        let fitted = fit(&course, &FitOptions::default());
        let total: f64 = fitted.segments.iter().map(|s| s.length_m).sum();
        assert!(
            (total - course.length_m).abs() < 1e-6,
            "{id}: lengths add up"
        );
        let arcs = fitted
            .segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Arc)
            .count();
        assert!(arcs >= 4, "{id}: only {arcs} turns found");
        for s in &fitted.segments {
            assert!(
                s.length_m >= 0.0 && s.start_m >= 0.0 && s.start_m < course.length_m,
                "{id}: {s:?}"
            );
            if let Some(r) = s.radius_m {
                // No tighter than a road turns: an arc under that is a fit gone wrong
                // (a change that let a split keep a 2.17 m circle put Monaco's loss at
                // 112 MPG where it is 3.1).
                assert!(r.is_finite() && r >= MIN_RADIUS_M, "{id}: {s:?}");
            }
        }
    }
}

#[test]
fn reversing_and_rotating_keep_the_radii() {
    let bytes = std::fs::read(root().join("tracks/discovery-green/discovery-green.kml")).unwrap();
    let fwd = ingest(&bytes, TraceFormat::Kml, &IngestOptions::default()).unwrap();
    let rev = ingest(
        &bytes,
        TraceFormat::Kml,
        &IngestOptions {
            feature: None,
            reverse: true,
        },
    )
    .unwrap();
    let radii = |c: &ackertrack::course::Course| {
        let mut r: Vec<f64> = fit(c, &FitOptions::default())
            .segments
            .iter()
            .filter_map(|s| s.radius_m)
            .collect();
        r.sort_by(f64::total_cmp);
        r
    };
    let (a, b) = (radii(&fwd), radii(&rev));
    assert_eq!(a.len(), 4);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 0.05, "{a:?} vs {b:?}");
    }
    // The reconstruction's corners, by construction: 15, 20, 50, 60 m.
    for (x, want) in a.iter().zip([15.0, 20.0, 50.0, 60.0]) {
        assert!((x - want).abs() < 0.1, "{a:?}");
    }
    // Rotated by 37° about the course and moved: the same radii.
    let (s, c) = 37f64.to_radians().sin_cos();
    let mut moved = fwd.clone();
    for p in &mut moved.points {
        *p = [c * p[0] - s * p[1] + 1234.0, s * p[0] + c * p[1] - 987.0];
    }
    let m = radii(&moved);
    for (x, y) in a.iter().zip(&m) {
        assert!((x - y).abs() < 1e-6);
    }
}

#[test]
fn gpx_kmz_and_shell_csv_read() {
    let dir = scratch("formats");
    // GPX: a track of two segments and a route, drawn round a 100 m square.
    let pt = |lat: f64, lon: f64| format!("<trkpt lat=\"{lat}\" lon=\"{lon}\"/>");
    let square: Vec<(f64, f64)> = (0..=40)
        .map(|i| {
            let t = i as f64 / 40.0 * std::f64::consts::TAU;
            (45.0 + 0.001 * t.sin(), 7.0 + 0.0014 * t.cos())
        })
        .collect();
    let (a, b) = square.split_at(20);
    let gpx = format!(
        "<?xml version=\"1.0\"?><gpx version=\"1.1\" xmlns=\"http://www.topografix.com/GPX/1/1\"><trk><name>Lap</name><trkseg>{}</trkseg><trkseg>{}</trkseg></trk></gpx>",
        a.iter().map(|p| pt(p.0, p.1)).collect::<String>(),
        b.iter().map(|p| pt(p.0, p.1)).collect::<String>()
    );
    let gpx_path = dir.join("lap.gpx");
    std::fs::write(&gpx_path, &gpx).unwrap();
    let v = json(&["fit", gpx_path.to_str().unwrap()]);
    assert_eq!(v["closed"], true);
    // KMZ: the Discovery Green KML zipped as Google Earth does (doc.kml).
    let kml = std::fs::read(root().join("tracks/discovery-green/discovery-green.kml")).unwrap();
    let kmz_path = dir.join("dg.kmz");
    let mut zip = ::zip::ZipWriter::new(std::fs::File::create(&kmz_path).unwrap());
    zip.start_file("doc.kml", ::zip::write::SimpleFileOptions::default())
        .unwrap();
    zip.write_all(&kml).unwrap();
    zip.finish().unwrap();
    let from_kmz = json(&["fit", kmz_path.to_str().unwrap()]);
    let from_kml = json(&["fit", "discovery-green"]);
    assert_eq!(from_kmz["segments"], from_kml["segments"]);
    // Shell CSV: the bundled Silesia Ring lap.
    let v = json(&["fit", "silesia-ring"]);
    assert!((f(&v, "length_m") - 1319.6).abs() < 5.0, "{v}");
    // A CSV without LongX/LatY is refused by name.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x,y\n1,2\n").unwrap();
    let e = fails(&["fit", bad.to_str().unwrap()]);
    assert!(e.contains("bad.csv") && e.contains("LongX"), "{e}");
}

#[test]
fn coordinate_errors_name_the_point() {
    let dir = scratch("coords");
    let swapped = dir.join("swapped.geojson");
    std::fs::write(
        &swapped,
        r#"{"type":"LineString","coordinates":[[50.5,118.1],[50.6,118.1],[50.6,118.2]]}"#,
    )
    .unwrap();
    let e = fails(&["fit", swapped.to_str().unwrap()]);
    assert!(
        e.contains("swapped.geojson") && e.contains("point 1") && e.contains("swapped"),
        "{e}"
    );
    let point = dir.join("point.geojson");
    std::fs::write(&point, r#"{"type":"Point","coordinates":[1,2]}"#).unwrap();
    let e = fails(&["fit", point.to_str().unwrap()]);
    assert!(e.contains("no line") && e.contains("Point"), "{e}");
    let broken = dir.join("broken.geojson");
    std::fs::write(&broken, r#"{"type":"LineString","coordinates":[[1,2],"#).unwrap();
    let e = fails(&["fit", broken.to_str().unwrap()]);
    assert!(e.contains("broken.geojson") && e.contains("GeoJSON"), "{e}");
}

/// `mileage`'s 95 % interval (JSON: an array, or null) for the PSU 2010 car at R3 0.5 m,
/// AA 14°, over the weights `weights` name (`--venue NAME` or `--weights FILE`).
fn mileage_interval(weights: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "mileage",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.5",
        "--aa",
        "14",
    ];
    args.extend_from_slice(weights);
    json(&args)["mpg_lost_interval"].clone()
}

#[test]
fn weights_files_feed_the_optimizer() {
    let dir = scratch("weights");
    let pq = dir.join("w.parquet");
    let csv = dir.join("w.csv");
    let v = json(&["weights", "discovery-green", "--out", pq.to_str().unwrap()]);
    json(&["weights", "discovery-green", "--out", csv.to_str().unwrap()]);
    let total: f64 = v["turns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| f(t, "weight"))
        .sum::<f64>()
        + f(&v, "straight_weight");
    assert!((total - 1.0).abs() < 1e-12);
    let bins: f64 = v["bins"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| f(b, "weight"))
        .sum::<f64>()
        + f(&v, "straight_weight");
    assert!((bins - 1.0).abs() < 1e-12);
    let df = ParquetReader::new(std::fs::File::open(&pq).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), 5);
    // The same optimum from the venue, its Parquet and its CSV.
    let by_venue = json(&[
        "optimize",
        "--vehicle",
        "psu-2010",
        "--objective",
        "track",
        "--venue",
        "discovery-green",
    ]);
    let by_pq = json(&[
        "optimize",
        "--vehicle",
        "psu-2010",
        "--objective",
        "track",
        "--weights",
        pq.to_str().unwrap(),
    ]);
    let by_csv = json(&[
        "optimize",
        "--vehicle",
        "psu-2010",
        "--objective",
        "track",
        "--weights",
        csv.to_str().unwrap(),
    ]);
    assert!((f(&by_venue, "value") - f(&by_pq, "value")).abs() < 1e-12);
    assert!((f(&by_venue, "value") - f(&by_csv, "value")).abs() < 1e-9 * f(&by_venue, "value"));
    let interval = by_venue["mpg_lost_interval"].as_array().unwrap();
    let (lo, hi) = (interval[0].as_f64().unwrap(), interval[1].as_f64().unwrap());
    assert!(
        lo <= f(&by_venue, "mpg_lost") + 1e-9 && f(&by_venue, "mpg_lost") <= hi + 1e-9,
        "{by_venue}"
    );
    // The Parquet file carries the refits, so its interval is the venue's; the CSV carries
    // the standard errors only, so its interval is drawn from them; weights typed in by
    // hand have no interval at all (not one of zero width).
    let venue = mileage_interval(&["--venue", "discovery-green"]);
    assert!(venue.is_array(), "{venue}");
    assert_eq!(
        mileage_interval(&["--weights", pq.to_str().unwrap()]),
        venue
    );
    assert!(mileage_interval(&["--weights", csv.to_str().unwrap()]).is_array());
    let typed = dir.join("typed.csv");
    std::fs::write(&typed, "radius_m,length_m\n20,30\n,900\n").unwrap();
    assert!(mileage_interval(&["--weights", typed.to_str().unwrap()]).is_null());
}

#[test]
fn a_weights_file_keeps_which_arcs_are_one_split_turn() {
    // Monza's fit has turns split into several arcs, whose standard errors the interval
    // leaves to the refits. Its Parquet weights file must give the venue's interval: when
    // the file lost the split flags it read 17.05844–34.97028 MPG for the venue's
    // 17.05889–34.96936 (at R3 0.5 m, AA 14°).
    let dir = scratch("split-turns");
    let pq = dir.join("monza.parquet");
    json(&["weights", "monza", "--out", pq.to_str().unwrap()]);
    let venue = mileage_interval(&["--venue", "monza"]);
    assert!(venue.is_array(), "{venue}");
    assert_eq!(
        mileage_interval(&["--weights", pq.to_str().unwrap()]),
        venue
    );
}

#[test]
fn fit_outputs_open_elsewhere() {
    let dir = scratch("fitout");
    let gj = dir.join("monza.geojson");
    let pq = dir.join("monza.parquet");
    let v = json(&["fit", "monza", "--out", gj.to_str().unwrap()]);
    json(&["fit", "monza", "--out", pq.to_str().unwrap()]);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&gj).unwrap()).unwrap();
    let features = doc["features"].as_array().unwrap();
    assert_eq!(features.len(), v["segments"].as_array().unwrap().len());
    // The GeoJSON reads back as a course of its own (every segment is a line).
    let back = ingest(
        std::fs::read(&gj).unwrap().as_slice(),
        TraceFormat::GeoJson,
        &IngestOptions {
            feature: Some("0".into()),
            reverse: false,
        },
    );
    assert!(
        back.is_ok()
            || matches!(
                back,
                Err(ackertrack::course::CourseError::TooFewPoints { .. })
            )
    );
    assert!(features
        .iter()
        .all(|f| f["properties"]["stroke"].as_str().unwrap().starts_with('#')));
    let df = ParquetReader::new(std::fs::File::open(&pq).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), features.len());
    let lengths: f64 = df.column("length_m").unwrap().f64().unwrap().sum().unwrap();
    assert!((lengths - f(&v, "length_m")).abs() < 1e-6);
}

#[test]
fn venue_add_copies_refuses_to_overwrite_and_writes_nothing_on_bad_input() {
    let tracks = scratch("venues");
    let t = tracks.to_str().unwrap();
    let pipes = scratch("venue-pipelines");
    let pd = pipes.to_str().unwrap();
    let trace = root().join("tests/fixtures/f1-circuits/f1-circuits.geojson");
    let trace = trace.to_str().unwrap();
    let v = json(&[
        "venue",
        "add",
        "spa",
        trace,
        "--feature",
        "be-1925",
        "--source",
        "test",
        "--licence",
        "MIT",
        "--tracks-dir",
        t,
        "--pipelines-dir",
        pd,
    ]);
    assert!(f(&v, "length_m") > 6000.0);
    let toml_text = std::fs::read_to_string(tracks.join("spa/venue.toml")).unwrap();
    assert!(
        toml_text.contains("feature = \"be-1925\"") && toml_text.contains("licence = \"MIT\""),
        "{toml_text}"
    );
    assert!(tracks.join("spa/f1-circuits.geojson").is_file());
    // Its pipeline runs the new venue with the bundled vehicle.
    let cache = scratch("venue-cache");
    let r = json(&[
        "run",
        "spa",
        "--tracks-dir",
        t,
        "--pipelines-dir",
        pd,
        "--cache-dir",
        cache.to_str().unwrap(),
        "--reports-dir",
        cache.join("reports").to_str().unwrap(),
    ]);
    assert_eq!(r["rows"][0]["venue"], "spa", "{r}");
    assert!(cache.join("reports/spa/index.html").is_file());
    assert_eq!(r["rows"][0]["vehicle"], "Penn State 2010", "{r}");
    let e = fails(&[
        "venue",
        "add",
        "spa",
        trace,
        "--feature",
        "be-1925",
        "--tracks-dir",
        t,
        "--pipelines-dir",
        pd,
    ]);
    assert!(e.contains("exists") && e.contains("--force"), "{e}");
    json(&[
        "venue",
        "add",
        "spa",
        trace,
        "--feature",
        "it-1922",
        "--force",
        "--tracks-dir",
        t,
        "--pipelines-dir",
        pd,
    ]);
    let w = json(&["weights", "spa", "--tracks-dir", t]);
    assert!(f(&w, "length_m") < 6000.0, "replaced by Monza");
    // A trace that does not ingest leaves no venue behind.
    let bad = tracks.join("bad.geojson");
    std::fs::write(&bad, "{}").unwrap();
    fails(&[
        "venue",
        "add",
        "nothing",
        bad.to_str().unwrap(),
        "--tracks-dir",
        t,
        "--pipelines-dir",
        pd,
    ]);
    assert!(!tracks.join("nothing").exists());
}

#[test]
fn a_smooth_surveys_refits_keep_its_turns_whole() {
    // Silesia's CSV is a smooth survey: its vertices scatter 0.005 m about their
    // neighbours' chords, but its fit leaves 0.46 m (0.25 m since fit v32 splits the
    // corners that tighten), the track's own departure from circles and clothoids.
    // Refitted with 0.46 m of fresh noise, 7 of 32 refits cut a turn into a "straight"
    // and an arc of 2–8 m (the track's tightest is 20–26 m), and the mileage interval
    // ran 0.00–13 MPG around 0.26. The refits' noise is now capped at three times the
    // measured noise.
    let bytes = std::fs::read("tracks/silesia-ring/silesia_ring.csv").unwrap();
    let course = ingest(&bytes, TraceFormat::ShellCsv, &IngestOptions::default()).unwrap();
    let fitted = fit(&course, &FitOptions::default());
    assert!(fitted.noise_m > 0.2, "the fit leaves {} m", fitted.noise_m);
    assert_eq!(fitted.replicates.len(), 32);
    let tightest = |f: &ackertrack::fit::FittedCourse| {
        f.segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Arc)
            .filter_map(|s| s.radius_m)
            .fold(f64::INFINITY, f64::min)
    };
    assert!(tightest(&fitted) > 20.0);
    for (k, r) in fitted.replicates.iter().enumerate() {
        assert!(tightest(r) > 15.0, "refit {k}: an arc of {} m", tightest(r));
    }
}

#[test]
fn synthetic_accuracy_holds_its_measured_floor() {
    // The figures `fit-accuracy` prints, on a small fixed sample: a regression guard on
    // the numbers reported for issue #3, not the goals (which are not all met).
    // Measured on this sample (session 4): recall 95.8 %, median radius error 5.5 %,
    // 95 % intervals holding the radius 96.2 % of the time (85.2 % before the refits'
    // spread joined the standard error), mileage error 7.9 %. Session 5: mileage
    // intervals from the refits' losses hold the true loss on 20 of 20 courses, with a
    // median width of 87 % of the loss; drawing each radius from its standard error held
    // it on 18, with a median width of 331 %. Session 6: with a split turn refitted as one
    // compound curve (two arcs with a common tangent), mileage error 5.9 % (7.9 % before),
    // median radius error 5.3 %, SE coverage 95.1 %, mileage intervals holding the true
    // loss on 19 of 20 courses with a median width of 84 %; with each turn's arcs turning
    // no further than its lines, mileage error 5.6 %, intervals holding 20 of 20 with a
    // median width of 54 %. Session 10: with a straight's vertices by a turn the turn's
    // and a chicane's poorly drawn half touching its other half (fit v22–v23), mileage
    // error 4.7 %, and the refits' spread alone held the true loss on 18 of 20 (91.8 % of
    // 1 200 laps, 93.1 % before); with Student's t and the single-arc turns' propagated
    // standard errors as a floor, 19 of 20 (95–98 % of 1 200), median width 46 %.
    let a = ackertrack::synthetic::accuracy(20, 0.5, 1);
    assert!(a.recall >= 0.93, "{a:?}");
    assert!(a.radius_err.0 <= 0.065, "{a:?}");
    assert!(a.se_coverage >= 0.92, "{a:?}");
    assert!(a.mileage_err_median <= 0.07, "{a:?}");
    assert!(a.mileage_interval_coverage >= 0.95, "{a:?}");
    assert!(a.mileage_interval_width <= 1.5, "{a:?}");
    // The classes by vertex count partition the arcs found, and their coverages average
    // to the whole.
    let found: usize = a.by_vertices.iter().map(|c| c.arcs).sum();
    assert_eq!(found as f64, (a.recall * a.arcs as f64).round(), "{a:?}");
    let held: f64 = a
        .by_vertices
        .iter()
        .map(|c| c.coverage * c.arcs as f64)
        .sum();
    assert!((held / found as f64 - a.se_coverage).abs() < 1e-9, "{a:?}");
    // A turn is found by one of its arcs: a compound turn's two arcs make one turn, so
    // there are fewer turns than arcs (this sample has compound turns), at least one
    // arc found for each turn found, and at most one arc unfound beyond each turn's first.
    let turns_found = (a.turn_recall * a.turns as f64).round() as usize;
    assert!(a.turns < a.arcs, "{a:?}");
    assert!(turns_found <= found, "{a:?}");
    assert!(found <= turns_found + (a.arcs - a.turns), "{a:?}");
}

#[test]
fn logged_traces_hold_their_measured_floor() {
    // A logger's trace: a vertex every metre, 0.1 m of noise (`fit-accuracy
    // --logged-spacing-m 1 --noise-m 0.1 --courses 10 --seed 1`). Measured (session 4):
    // recall 92.8 %, no phantom turns, median radius error 0.54 %, mileage error 7.0 %,
    // 95 % intervals holding the radius 93.5 % of the time (74 % before such traces were
    // refitted for their standard errors). Before logged traces were simplified like a
    // hand trace, these courses drew about a dozen phantom turns each and a mileage error
    // of about 200 %. Session 5: the mileage interval from the refits' losses holds the
    // true loss on 10 of 10 courses (8 when each radius was drawn from its standard error).
    // With the moving average below: recall 91.6 %, median radius error 0.46 %, mileage
    // error 4.6 %, SE coverage 90.8 %. Session 7: on those 10 courses the SE coverage read
    // 88.5 % (69 of 78 arcs) once runs stopped bridging a vertex that turns like a
    // straight, while over 100 courses it is 95.5 %; a sample of 10 moves 1.3 points an
    // arc, so the guard now reads 30 courses (`--courses 30`): recall 91.8 %, no
    // phantoms, median radius error 0.42 %, mileage error 3.5 %, SE coverage 92.7 %,
    // mileage intervals holding the true loss on 96.7 % of courses.
    use ackertrack::synthetic::{accuracy_of, Tracing};
    let logged = Tracing::Logged { spacing_m: 1.0 };
    let at = |noise_m| FitOptions {
        noise_m,
        ..FitOptions::default()
    };
    let a = accuracy_of(30, 1, logged, &at(0.1));
    assert!(a.recall >= 0.9, "{a:?}");
    assert!(a.phantoms <= 1, "{a:?}");
    assert!(a.radius_err.0 <= 0.01, "{a:?}");
    assert!(a.mileage_err_median <= 0.07, "{a:?}");
    assert!(a.se_coverage >= 0.90, "{a:?}");
    assert!(a.mileage_interval_coverage >= 0.9, "{a:?}");
    // At 0.5 m of noise a logged trace's turns are found on a moving average (session
    // 5): recall 96.6 %, no phantoms, mileage error 5.5 % on this sample; without it,
    // 84.1 %, 4 phantoms and 12.9 %. Session 6, with compound pairs: 96.6 %, no phantoms,
    // 7.0 % (over 100 courses the pairs lowered the error from 6.2 to 5.8 %).
    let a = accuracy_of(10, 1, logged, &at(0.5));
    assert!(a.recall >= 0.93, "{a:?}");
    assert!(a.phantoms <= 1, "{a:?}");
    assert!(a.mileage_err_median <= 0.08, "{a:?}");
}

/// The audit's rows and summary agree, and no check fails on more layouts than it did
/// at fit v57 (the floors; issue 35 asks for at most 4 of 400 failing anything).
fn audit_within(file: &str, features: usize, floors: [u64; 5]) {
    let v = json(&["fit-audit", file]);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), features);
    assert_eq!(v["features"].as_u64().unwrap() as usize, features);
    let failing = rows
        .iter()
        .filter(|r| {
            !r["error"].is_null()
                || r["failures"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|n| n.as_u64() > Some(0))
        })
        .count();
    assert_eq!(v["failing"].as_u64().unwrap() as usize, failing);
    let names = [
        "gap",
        "vertex_off_course",
        "straight_turns",
        "curve_turns",
        "lap_turn",
    ];
    for (i, (c, floor)) in v["by_check"]
        .as_array()
        .unwrap()
        .iter()
        .zip(floors)
        .enumerate()
    {
        assert_eq!(c["check"], names[i]);
        let n = c["features"].as_u64().unwrap();
        let counted = rows
            .iter()
            .filter(|r| r["failures"][i].as_u64() > Some(0))
            .count() as u64;
        assert_eq!(n, counted, "{}", names[i]);
        assert!(
            n <= floor,
            "{file}: {} fails on {n} layouts, more than {floor}",
            names[i]
        );
    }
    for r in rows {
        let total: u64 = r["failures"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_u64().unwrap())
            .sum();
        assert_eq!(r["messages"].as_array().unwrap().len() as u64, total, "{r}");
    }
}

#[test]
fn the_fit_audit_of_400_real_layouts_and_the_f1_set_holds_its_floor() {
    audit_within(
        "tests/fixtures/real-layouts/layouts.geojson",
        400,
        [379, 78, 68, 6, 84],
    );
    audit_within(
        "tests/fixtures/f1-circuits/f1-circuits.geojson",
        40,
        [40, 24, 9, 0, 0],
    );
}

#[test]
fn fit_reports_each_failed_check_as_a_warning_and_in_its_output() {
    let out = run(&["fit", "monaco", "--format", "json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let warned: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains(": fit check: "))
        .collect();
    let listed = v["fit_checks"].as_array().unwrap();
    assert_eq!(warned.len(), listed.len(), "{stderr}");
    for (w, l) in warned.iter().zip(listed) {
        assert!(w.ends_with(l.as_str().unwrap()), "{w} / {l}");
    }
}
