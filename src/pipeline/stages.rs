//! Each stage's output as a [`Table`], and back. The schemas are documented in
//! `docs/cache.md`; every column carries its unit in its name.
//!
//! Downstream stages always start from the decoded table, whether it was just computed
//! or read from the cache, so a run gives bit-identical results either way.

use super::parquet::{ColumnData, Table};
use crate::course::{Course, Projection};
use crate::fit::{Direction, FittedCourse, Pose, Segment, SegmentKind};
use crate::weights::{Bin, Weights};

/// Floats in metadata: Rust's shortest round-trip form, which parses back to the same bits.
pub(super) fn num(v: f64) -> String {
    format!("{v:?}")
}

pub(super) fn meta_f64(t: &Table, key: &str) -> Result<f64, String> {
    t.meta_value(key)
        .ok_or_else(|| format!("no metadata `{key}`"))?
        .parse()
        .map_err(|_| format!("metadata `{key}` is not a number"))
}

fn meta_bool(t: &Table, key: &str) -> Result<bool, String> {
    match t.meta_value(key) {
        Some("true") => Ok(true),
        Some("false") => Ok(false),
        _ => Err(format!("metadata `{key}` is not true/false")),
    }
}

/// The ingested course: `lon_deg`, `lat_deg`, `x_m`, `y_m`, `s_m` per vertex; metadata
/// `name`, `closed`, `length_m`, `origin_lon_deg`, `origin_lat_deg`, `warnings` (JSON).
pub fn course_table(c: &Course) -> Table {
    let lonlat: Vec<(f64, f64)> = c
        .points
        .iter()
        .map(|p| c.projection.inverse(p[0], p[1]))
        .collect();
    let mut s = Vec::with_capacity(c.points.len());
    let mut acc = 0.0;
    for (i, p) in c.points.iter().enumerate() {
        if i > 0 {
            acc += crate::course::dist(c.points[i - 1], *p);
        }
        s.push(acc);
    }
    let (lon0, lat0) = c.projection.origin_deg();
    Table::default()
        .with(
            "lon_deg",
            ColumnData::F64(lonlat.iter().map(|p| p.0).collect()),
        )
        .with(
            "lat_deg",
            ColumnData::F64(lonlat.iter().map(|p| p.1).collect()),
        )
        .with(
            "x_m",
            ColumnData::F64(c.points.iter().map(|p| p[0]).collect()),
        )
        .with(
            "y_m",
            ColumnData::F64(c.points.iter().map(|p| p[1]).collect()),
        )
        .with("s_m", ColumnData::F64(s))
        .meta("name", c.name.clone())
        .meta("closed", c.closed.to_string())
        .meta("length_m", num(c.length_m))
        .meta("origin_lon_deg", num(lon0))
        .meta("origin_lat_deg", num(lat0))
        .meta(
            "warnings",
            serde_json::to_string(&c.warnings).expect("strings serialise"),
        )
}

/// The course back from its table.
pub fn course_from(t: &Table) -> Result<Course, String> {
    let (x, y) = (t.f64s("x_m")?, t.f64s("y_m")?);
    let warnings: Vec<String> = serde_json::from_str(t.meta_value("warnings").unwrap_or("[]"))
        .map_err(|e| format!("metadata `warnings`: {e}"))?;
    Ok(Course {
        name: t.meta_value("name").unwrap_or_default().to_string(),
        points: x.into_iter().zip(y).map(|(x, y)| [x, y]).collect(),
        closed: meta_bool(t, "closed")?,
        length_m: meta_f64(t, "length_m")?,
        projection: Projection::centred_at(
            meta_f64(t, "origin_lon_deg")?,
            meta_f64(t, "origin_lat_deg")?,
        ),
        warnings,
    })
}

fn word<T: std::fmt::Debug>(v: T) -> String {
    format!("{v:?}").to_lowercase()
}

/// The fitted segments: `replicate`, `index` (UInt32), `kind`, `direction` (String),
/// `radius_m`, `radius_se_m`, `centre_x_m`, `centre_y_m` (null for straights),
/// `length_m`, `turn_deg`, `start_m`, `end_m`, `rms_m`, and the segment's exact place
/// where the fit drew one chain (`pose_x_m`, `pose_y_m`, `pose_heading_rad`,
/// `pose_length_m`, `pose_curvature_start`, `pose_curvature_end`, else null); metadata `length_m`, `closed`,
/// `noise_m`, and `replicate_length_m`, `replicate_noise_m` (JSON lists). Replicate 0
/// is the fit, 1…N its refits.
pub fn fitted_table(f: &FittedCourse) -> Table {
    let fits: Vec<&FittedCourse> = std::iter::once(f).chain(&f.replicates).collect();
    let seg: Vec<(u32, &Segment)> = fits
        .iter()
        .enumerate()
        .flat_map(|(r, c)| c.segments.iter().map(move |s| (r as u32, s)))
        .collect();
    let fl = |g: fn(&Segment) -> f64| ColumnData::F64(seg.iter().map(|s| g(s.1)).collect());
    let ol =
        |g: fn(&Segment) -> Option<f64>| ColumnData::OptF64(seg.iter().map(|s| g(s.1)).collect());
    let list = |g: fn(&FittedCourse) -> f64| {
        serde_json::to_string(&f.replicates.iter().map(g).collect::<Vec<f64>>())
            .expect("numbers serialise")
    };
    Table::default()
        .with(
            "replicate",
            ColumnData::U32(seg.iter().map(|s| s.0).collect()),
        )
        .with(
            "index",
            ColumnData::U32(seg.iter().map(|s| s.1.index as u32).collect()),
        )
        .with(
            "kind",
            ColumnData::Str(seg.iter().map(|s| word(s.1.kind)).collect()),
        )
        .with(
            "direction",
            ColumnData::Str(seg.iter().map(|s| word(s.1.direction)).collect()),
        )
        .with("radius_m", ol(|s| s.radius_m))
        .with("radius_se_m", ol(|s| s.radius_se_m))
        .with("centre_x_m", ol(|s| s.centre.map(|c| c[0])))
        .with("centre_y_m", ol(|s| s.centre.map(|c| c[1])))
        .with("length_m", fl(|s| s.length_m))
        .with("turn_deg", fl(|s| s.turn_rad.to_degrees()))
        .with("start_m", fl(|s| s.start_m))
        .with("end_m", fl(|s| s.end_m))
        .with("rms_m", fl(|s| s.rms_m))
        .with("pose_x_m", ol(|s| s.pose.map(|p| p.start[0])))
        .with("pose_y_m", ol(|s| s.pose.map(|p| p.start[1])))
        .with("pose_heading_rad", ol(|s| s.pose.map(|p| p.heading_rad)))
        .with("pose_length_m", ol(|s| s.pose.map(|p| p.path_length_m)))
        .with(
            "pose_curvature_start",
            ol(|s| s.pose.map(|p| p.curvature_start)),
        )
        .with(
            "pose_curvature_end",
            ol(|s| s.pose.map(|p| p.curvature_end)),
        )
        .meta("length_m", num(f.length_m))
        .meta("closed", f.closed.to_string())
        .meta("noise_m", num(f.noise_m))
        .meta("replicate_length_m", list(|c| c.length_m))
        .meta("replicate_noise_m", list(|c| c.noise_m))
}

fn meta_list(t: &Table, key: &str) -> Result<Vec<f64>, String> {
    serde_json::from_str(t.meta_value(key).unwrap_or("[]"))
        .map_err(|e| format!("metadata `{key}`: {e}"))
}

/// The fitted course back from its table.
pub fn fitted_from(t: &Table) -> Result<FittedCourse, String> {
    let replicate = t.u32s("replicate")?;
    let index = t.u32s("index")?;
    let (kind, dir) = (t.strs("kind")?, t.strs("direction")?);
    let (radius, se) = (t.opt_f64s("radius_m")?, t.opt_f64s("radius_se_m")?);
    let (cx, cy) = (t.opt_f64s("centre_x_m")?, t.opt_f64s("centre_y_m")?);
    let (length, turn) = (t.f64s("length_m")?, t.f64s("turn_deg")?);
    let (start, end, rms) = (t.f64s("start_m")?, t.f64s("end_m")?, t.f64s("rms_m")?);
    let pose: Vec<Vec<Option<f64>>> = [
        "pose_x_m",
        "pose_y_m",
        "pose_heading_rad",
        "pose_length_m",
        "pose_curvature_start",
        "pose_curvature_end",
    ]
    .iter()
    .map(|c| t.opt_f64s(c))
    .collect::<Result<_, _>>()?;
    let pose_at = |i: usize| -> Option<Pose> {
        Some(Pose {
            start: [pose[0][i]?, pose[1][i]?],
            heading_rad: pose[2][i]?,
            path_length_m: pose[3][i]?,
            curvature_start: pose[4][i]?,
            curvature_end: pose[5][i]?,
        })
    };
    let closed = meta_bool(t, "closed")?;
    let (lengths, noises) = (
        meta_list(t, "replicate_length_m")?,
        meta_list(t, "replicate_noise_m")?,
    );
    if lengths.len() != noises.len() {
        return Err(
            "metadata `replicate_length_m` and `replicate_noise_m` differ in length".into(),
        );
    }
    let mut fits: Vec<FittedCourse> =
        std::iter::once((meta_f64(t, "length_m")?, meta_f64(t, "noise_m")?))
            .chain(lengths.into_iter().zip(noises))
            .map(|(length_m, noise_m)| FittedCourse {
                length_m,
                closed,
                segments: Vec::new(),
                noise_m,
                replicates: Vec::new(),
            })
            .collect();
    for i in 0..index.len() {
        let fit = fits
            .get_mut(replicate[i] as usize)
            .ok_or_else(|| format!("row {}: replicate {} has no metadata", i + 1, replicate[i]))?;
        fit.segments.push(Segment {
            index: index[i] as usize,
            kind: match kind[i].as_str() {
                "straight" => SegmentKind::Straight,
                "arc" => SegmentKind::Arc,
                "transition" => SegmentKind::Transition,
                k => return Err(format!("row {}: unknown kind `{k}`", i + 1)),
            },
            direction: match dir[i].as_str() {
                "left" => Direction::Left,
                "right" => Direction::Right,
                d => return Err(format!("row {}: unknown direction `{d}`", i + 1)),
            },
            radius_m: radius[i],
            radius_se_m: se[i],
            centre: cx[i].zip(cy[i]).map(|(x, y)| [x, y]),
            length_m: length[i],
            turn_rad: turn[i].to_radians(),
            start_m: start[i],
            end_m: end[i],
            rms_m: rms[i],
            pose: pose_at(i),
        });
    }
    let mut fitted = fits.remove(0);
    fitted.replicates = fits;
    Ok(fitted)
}

/// Turn weights: one row per turn and a last one for the straights: `radius_m` (null
/// for the straights), `radius_se_m`, `length_m`, `weight`, `bin` (the histogram bin's
/// label); metadata `total_length_m`, `histogram` (JSON: label, radius_lo_m,
/// radius_hi_m, length_m, weight per bin) and `replicates` (JSON: per refit of the
/// trace, its `[radius_m, length_m]` rows, radius null for the straights).
pub fn weights_table(w: &Weights, bin_edges_m: &[f64]) -> Table {
    let t = w.turns();
    let bins = w.histogram(bin_edges_m);
    let bin_of = |r: f64| {
        bins.iter()
            .find(|b| r >= b.radius_lo_m && r < b.radius_hi_m)
            .map_or_else(String::new, |b| b.label.clone())
    };
    let mut radius: Vec<Option<f64>> = t.iter().map(|t| Some(t.radius_m)).collect();
    let mut se: Vec<Option<f64>> = t.iter().map(|t| t.radius_se_m).collect();
    let mut length: Vec<f64> = t.iter().map(|t| t.length_m).collect();
    let mut weight: Vec<f64> = t.iter().map(|t| t.weight).collect();
    let mut bin: Vec<String> = t.iter().map(|t| bin_of(t.radius_m)).collect();
    let mut direction: Vec<String> = t
        .iter()
        .map(|t| direction_name(t.direction).into())
        .collect();
    direction.push(String::new());
    radius.push(None);
    se.push(None);
    length.push(w.straight_length_m());
    weight.push(w.straight_weight());
    bin.push("straight".to_string());
    let histogram: Vec<serde_json::Value> = bins
        .iter()
        .map(|b: &Bin| {
            serde_json::json!({
                "label": b.label, "radius_lo_m": b.radius_lo_m,
                "radius_hi_m": if b.radius_hi_m.is_finite() { Some(b.radius_hi_m) } else { None },
                "length_m": b.length_m, "weight": b.weight,
            })
        })
        .collect();
    Table::default()
        .with("radius_m", ColumnData::OptF64(radius))
        .with("radius_se_m", ColumnData::OptF64(se))
        .with("length_m", ColumnData::F64(length))
        .with("weight", ColumnData::F64(weight))
        .with("bin", ColumnData::Str(bin))
        .with("direction", ColumnData::Str(direction))
        .meta("total_length_m", num(w.total_length_m()))
        .meta("histogram", serde_json::Value::from(histogram).to_string())
        .meta(
            "replicates",
            serde_json::to_string(&w.replicates().iter().map(Weights::rows).collect::<Vec<_>>())
                .expect("numbers serialise"),
        )
        .meta(
            "split_turns",
            serde_json::to_string(w.split_turns()).expect("booleans serialise"),
        )
}

/// The weights back from their table.
pub fn weights_from(t: &Table) -> Result<Weights, String> {
    let radius = t.opt_f64s("radius_m")?;
    let length = t.f64s("length_m")?;
    let se = t.opt_f64s("radius_se_m")?;
    let w = Weights::from_rows(radius.iter().copied().zip(length)).map_err(|e| e.to_string())?;
    let ses = radius
        .iter()
        .zip(se)
        .filter(|(r, _)| r.is_some())
        .map(|(_, s)| s);
    let replicates = replicates_from(t.meta_value("replicates").unwrap_or("[]"))?;
    let split = split_turns_from(t.meta_value("split_turns").unwrap_or("[]"), w.turns().len())?;
    let directions = directions_from(&radius, &t.strs("direction")?)?;
    Ok(w.with_radius_se(ses)
        .with_directions(directions)
        .with_replicates(replicates)
        .with_split(split))
}

/// A turn direction's name in a weights table: `left`, `right`, or empty (not known).
pub(super) fn direction_name(d: Option<crate::fit::Direction>) -> &'static str {
    match d {
        Some(crate::fit::Direction::Left) => "left",
        Some(crate::fit::Direction::Right) => "right",
        None => "",
    }
}

/// The turns' directions from a weights table's `direction` column (one per row, the
/// straights' rows skipped).
pub(super) fn directions_from(
    radius: &[Option<f64>],
    names: &[String],
) -> Result<Vec<Option<crate::fit::Direction>>, String> {
    radius
        .iter()
        .zip(names)
        .filter(|(r, _)| r.is_some())
        .map(|(_, n)| match n.as_str() {
            "left" => Ok(Some(crate::fit::Direction::Left)),
            "right" => Ok(Some(crate::fit::Direction::Right)),
            "" => Ok(None),
            other => Err(format!(
                "column `direction`: `{other}` is not left, right or empty"
            )),
        })
        .collect()
}

/// Which turns are arcs of a turn fitted as several, from a weights table's
/// `split_turns` metadata: one flag per turn, or none (not known).
pub(super) fn split_turns_from(json: &str, turns: usize) -> Result<Vec<bool>, String> {
    let split: Vec<bool> =
        serde_json::from_str(json).map_err(|e| format!("metadata `split_turns`: {e}"))?;
    if !split.is_empty() && split.len() != turns {
        return Err(format!(
            "metadata `split_turns`: {} flags for {turns} turns",
            split.len()
        ));
    }
    Ok(split)
}

/// The refits' weights from a weights table's `replicates` metadata.
pub(super) fn replicates_from(json: &str) -> Result<Vec<Weights>, String> {
    let replicates: Vec<Vec<(Option<f64>, f64)>> =
        serde_json::from_str(json).map_err(|e| format!("metadata `replicates`: {e}"))?;
    replicates
        .into_iter()
        .enumerate()
        .map(|(i, rows)| {
            Weights::from_rows(rows)
                .map_err(|e| format!("metadata `replicates`, refit {}: {e}", i + 1))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::course::{ingest, IngestOptions, TraceFormat};
    use crate::fit::{fit, FitOptions};
    use crate::pipeline::parquet::{table_from_parquet, table_to_parquet};

    #[test]
    fn a_fit_and_its_weights_come_back_from_parquet_with_their_refits() {
        let mut rng = crate::rng::Rng::new(5);
        let pieces = crate::synthetic::random_pieces(&mut rng);
        let syn = crate::synthetic::trace(pieces, 0.5, &mut rng);
        let text = crate::synthetic::to_geojson(&syn);
        let course = ingest(
            text.as_bytes(),
            TraceFormat::GeoJson,
            &IngestOptions::default(),
        )
        .expect("synthetic traces ingest");
        let fitted = fit(
            &course,
            &FitOptions {
                bootstrap_replicates: 4,
                ..FitOptions::default()
            },
        );
        // The mileage interval's refits: four per refit behind the standard errors.
        assert_eq!(fitted.replicates.len(), 16);
        let through = |t: &Table| table_from_parquet(&table_to_parquet(t).unwrap()).unwrap();
        let back = fitted_from(&through(&fitted_table(&fitted))).unwrap();
        // Field by field, not ==: an arc of one vertex has a NaN rms, and the turn goes
        // through degrees.
        let fits = |f: &FittedCourse| {
            let mut all = vec![f.clone()];
            all.extend(f.replicates.iter().cloned());
            all
        };
        assert_eq!(fits(&back).len(), 17);
        for (b, f) in fits(&back).iter().zip(fits(&fitted)) {
            assert_eq!(
                (b.length_m, b.closed, b.noise_m),
                (f.length_m, f.closed, f.noise_m)
            );
            assert_eq!(b.segments.len(), f.segments.len());
            for (x, y) in b.segments.iter().zip(&f.segments) {
                assert_eq!(
                    (x.index, x.kind, x.direction),
                    (y.index, y.kind, y.direction)
                );
                assert_eq!(
                    (x.radius_m, x.radius_se_m, x.centre),
                    (y.radius_m, y.radius_se_m, y.centre)
                );
                assert_eq!(
                    (x.length_m, x.start_m, x.end_m),
                    (y.length_m, y.start_m, y.end_m)
                );
                assert!((x.turn_rad - y.turn_rad).abs() < 1e-12);
            }
        }
        let w = Weights::from_fit(&fitted).unwrap();
        assert_eq!(w.replicates().len(), 16);
        let wb = weights_from(&through(&weights_table(&w, &[0.0, 50.0, f64::INFINITY]))).unwrap();
        assert_eq!(wb.replicates(), w.replicates());
        assert_eq!(wb.turns(), w.turns());
        assert_eq!(wb.split_turns(), w.split_turns());
        assert_eq!(w.split_turns().len(), w.turns().len());
    }

    #[test]
    fn split_flags_are_one_per_turn_or_none() {
        assert_eq!(split_turns_from("[]", 3), Ok(Vec::new()));
        assert_eq!(split_turns_from("[false,true]", 2), Ok(vec![false, true]));
        let e = split_turns_from("[true]", 2).unwrap_err();
        assert_eq!(e, "metadata `split_turns`: 1 flags for 2 turns");
        let e = split_turns_from("yes", 1).unwrap_err();
        assert!(e.starts_with("metadata `split_turns`: "), "{e}");
    }
}
