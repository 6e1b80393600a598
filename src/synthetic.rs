//! Synthetic traced courses with known geometry, and the fitter's accuracy on them.
//!
//! A course is a random closed lap of straights, circular arcs (12–250 m), clothoid
//! transitions, chicanes, compound turns and hairpins, placed anywhere on the globe. It
//! is then "traced" as a person traces a map: a vertex every 6–18° of heading in curves
//! (median 12°) and every 30–300 m on straights, with Gaussian position noise, and
//! written as GeoJSON or KML text. [`accuracy`] runs the real ingest and fit on those
//! texts and compares with the truth and with an *oracle*: a geometric circle fit told
//! exactly which traced vertices lie on each true arc.

use crate::course::{ingest, IngestOptions, Projection, TraceFormat};
use crate::fit::{circle, fit, FitOptions, FittedCourse, SegmentKind};
use crate::linkage::{Chassis, Linkage};
use crate::mileage::{loss_interval, mileage_loss, Energy, LossModel};
use crate::rng::Rng;
use crate::weights::Weights;
use std::f64::consts::PI;

/// One piece of a true course.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Piece {
    /// A straight of this length, metres.
    Straight(f64),
    /// An arc: radius (m) and signed turn (rad, positive left).
    Arc(f64, f64),
    /// A clothoid: length (m), curvature at start and end (1/m, signed).
    Transition(f64, f64, f64),
}

/// A true arc of the course, for scoring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrueArc {
    /// Index of the piece.
    pub piece: usize,
    /// Radius, metres.
    pub radius_m: f64,
    /// Signed turn, radians.
    pub turn_rad: f64,
    /// Midpoint, metres in the generator's frame.
    pub mid: [f64; 2],
}

/// A synthetic course and its trace.
#[derive(Clone, Debug)]
pub struct SyntheticCourse {
    /// The pieces, in driving order.
    pub pieces: Vec<Piece>,
    /// The arcs, for scoring.
    pub arcs: Vec<TrueArc>,
    /// The traced vertices (noisy), metres.
    pub trace_xy: Vec<[f64; 2]>,
    /// For each traced vertex, the piece it was sampled on.
    pub trace_piece: Vec<usize>,
    /// The traced vertices before their noise, metres.
    pub trace_true: Vec<[f64; 2]>,
    /// The traced vertices as (lon, lat).
    pub lonlat: Vec<(f64, f64)>,
    /// The generator's projection.
    pub projection: Projection,
    /// The true `(radius or None, length)` distance table, transitions split finely.
    pub true_rows: Vec<(Option<f64>, f64)>,
}

const STEP_M: f64 = 0.25;

struct Sample {
    p: [f64; 2],
    heading: f64,
    curvature: f64,
    piece: usize,
}

/// Integrates the pieces from the origin heading east.
fn integrate(pieces: &[Piece]) -> Vec<Sample> {
    let mut out = Vec::new();
    let (mut p, mut h) = ([0.0, 0.0], 0.0f64);
    for (i, piece) in pieces.iter().enumerate() {
        let (len, k0, k1) = match *piece {
            Piece::Straight(l) => (l, 0.0, 0.0),
            Piece::Arc(r, t) => (r * t.abs(), t.signum() / r, t.signum() / r),
            Piece::Transition(l, a, b) => (l, a, b),
        };
        let n = (len / STEP_M).ceil().max(1.0) as usize;
        let ds = len / n as f64;
        for j in 0..n {
            let u = (j as f64 + 0.5) / n as f64;
            let k = k0 + (k1 - k0) * u;
            out.push(Sample {
                p,
                heading: h,
                curvature: k0 + (k1 - k0) * j as f64 / n as f64,
                piece: i,
            });
            // Midpoint rule for the heading within the step: exact for arcs and straights.
            let hm = h + 0.5 * k * ds;
            p = [p[0] + ds * hm.cos(), p[1] + ds * hm.sin()];
            h += k * ds;
        }
    }
    out.push(Sample {
        p,
        heading: h,
        curvature: 0.0,
        piece: pieces.len() - 1,
    });
    out
}

fn log_uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    (rng.range(lo.ln(), hi.ln())).exp()
}

/// A random closed lap (heading east at the origin, counter-clockwise overall).
pub fn random_pieces(rng: &mut Rng) -> Vec<Piece> {
    loop {
        let n_turns = 5 + (rng.uniform() * 7.0) as usize;
        // Turn groups: each a list of (radius, signed turn) arcs driven back to back.
        let mut groups: Vec<Vec<(f64, f64)>> = Vec::new();
        for _ in 0..n_turns {
            let kind = rng.uniform();
            let sign = if rng.uniform() < 0.75 { 1.0 } else { -1.0 };
            let r = log_uniform(rng, 12.0, 250.0);
            let g = if kind < 0.12 {
                // Chicane: left then right (or right then left).
                let t = rng.range(30.0, 60.0).to_radians();
                vec![
                    (r.min(80.0), sign * t),
                    (log_uniform(rng, 12.0, 80.0), -sign * t),
                ]
            } else if kind < 0.22 {
                // Compound: two radii, one direction, the second 1.6–2.5 times the first
                // (both within the 250 m the courses use).
                let ratio = rng.range(1.6, 2.5);
                let r1 = r.min(250.0 / ratio);
                vec![
                    (r1, sign * rng.range(40.0, 90.0).to_radians()),
                    (r1 * ratio, sign * rng.range(40.0, 90.0).to_radians()),
                ]
            } else if kind < 0.30 {
                // Hairpin beyond 180°.
                vec![(
                    rng.range(12.0, 40.0),
                    sign * rng.range(170.0, 200.0).to_radians(),
                )]
            } else {
                vec![(r, sign * rng.range(30.0, 140.0).to_radians())]
            };
            groups.push(g);
        }
        // Scale the left turns so the lap turns exactly +360°.
        let pos: f64 = groups
            .iter()
            .flatten()
            .filter(|a| a.1 > 0.0)
            .map(|a| a.1)
            .sum();
        let neg: f64 = groups
            .iter()
            .flatten()
            .filter(|a| a.1 < 0.0)
            .map(|a| a.1)
            .sum();
        if pos <= 0.0 {
            continue;
        }
        let scale = (2.0 * PI - neg) / pos;
        if !(0.4..=2.5).contains(&scale) {
            continue;
        }
        let mut ok = true;
        for a in groups.iter_mut().flatten() {
            if a.1 > 0.0 {
                a.1 *= scale;
            }
            if a.1.abs() > 210f64.to_radians() || a.1.abs() < 20f64.to_radians() {
                ok = false;
            }
        }
        if !ok {
            continue;
        }
        // Pieces: straight, then the group (single arcs may get clothoid transitions).
        let mut pieces = Vec::new();
        for g in &groups {
            pieces.push(Piece::Straight(rng.range(30.0, 400.0)));
            if g.len() == 1 && rng.uniform() < 0.5 {
                let (r, t) = g[0];
                let lt = (rng.range(0.2, 0.6) * r).min(40.0);
                let k = t.signum() / r;
                let arc_turn = t - t.signum() * lt / r; // each transition turns lt/(2r)
                if arc_turn.abs() > 10f64.to_radians() {
                    pieces.push(Piece::Transition(lt, 0.0, k));
                    pieces.push(Piece::Arc(r, arc_turn));
                    pieces.push(Piece::Transition(lt, k, 0.0));
                    continue;
                }
            }
            for &(r, t) in g {
                pieces.push(Piece::Arc(r, t));
            }
        }
        if let Some(closed) = close(pieces) {
            return closed;
        }
    }
}

/// Adjusts two straights so the lap ends where it starts; `None` if that needs a
/// straight shorter than 20 m.
fn close(mut pieces: Vec<Piece>) -> Option<Vec<Piece>> {
    let samples = integrate(&pieces);
    let end = samples.last().expect("non-empty").p;
    // Headings of the straights.
    let straights: Vec<(usize, f64)> = pieces
        .iter()
        .enumerate()
        .filter(|(_, p)| matches!(p, Piece::Straight(_)))
        .map(|(i, _)| {
            (
                i,
                samples
                    .iter()
                    .find(|s| s.piece == i)
                    .map_or(0.0, |s| s.heading),
            )
        })
        .collect();
    // The pair closest to perpendicular.
    let mut best = None;
    for a in 0..straights.len() {
        for b in a + 1..straights.len() {
            let cross = (straights[b].1 - straights[a].1).sin().abs();
            if best.is_none_or(|(_, _, c)| cross > c) {
                best = Some((a, b, cross));
            }
        }
    }
    let (a, b, cross) = best?;
    if cross < 0.5 {
        return None;
    }
    let (ia, ha) = straights[a];
    let (ib, hb) = straights[b];
    // Solve da·ua + db·ub = −end.
    let (ua, ub) = ([ha.cos(), ha.sin()], [hb.cos(), hb.sin()]);
    let det = ua[0] * ub[1] - ua[1] * ub[0];
    let da = (-end[0] * ub[1] + end[1] * ub[0]) / det;
    let db = (ua[0] * -end[1] - ua[1] * -end[0]) / det;
    let len = |p: &Piece| if let Piece::Straight(l) = p { *l } else { 0.0 };
    let (la, lb) = (len(&pieces[ia]) + da, len(&pieces[ib]) + db);
    if la < 20.0 || lb < 20.0 {
        return None;
    }
    pieces[ia] = Piece::Straight(la);
    pieces[ib] = Piece::Straight(lb);
    Some(pieces)
}

/// Rows of the true distance table per transition.
const TRANSITION_ROWS: usize = 16;

/// The true arcs of a course, and its `(radius or None, length)` distance table with
/// transitions split finely.
#[allow(clippy::type_complexity)]
fn truth(pieces: &[Piece], samples: &[Sample]) -> (Vec<TrueArc>, Vec<(Option<f64>, f64)>) {
    let mut arcs = Vec::new();
    let mut true_rows = Vec::new();
    for (i, piece) in pieces.iter().enumerate() {
        match *piece {
            Piece::Straight(l) => true_rows.push((None, l)),
            Piece::Arc(r, t) => {
                let own: Vec<&Sample> = samples.iter().filter(|s| s.piece == i).collect();
                arcs.push(TrueArc {
                    piece: i,
                    radius_m: r,
                    turn_rad: t,
                    mid: own[own.len() / 2].p,
                });
                true_rows.push((Some(r), r * t.abs()));
            }
            Piece::Transition(l, a, b) => {
                let n = TRANSITION_ROWS as f64;
                for j in 0..TRANSITION_ROWS {
                    let k = (a + (b - a) * (j as f64 + 0.5) / n).abs();
                    true_rows.push(((k > 1e-9).then(|| 1.0 / k), l / n));
                }
            }
        }
    }
    (arcs, true_rows)
}

/// Traces `pieces` as a person would, with `noise_m` of noise, at a random place.
pub fn trace(pieces: Vec<Piece>, noise_m: f64, rng: &mut Rng) -> SyntheticCourse {
    let samples = integrate(&pieces);
    let mut trace_xy = Vec::new();
    // The sample each vertex was traced from.
    let mut traced = Vec::new();
    let mut last_s = 0usize;
    let mut target_dh = rng.range(6.0, 18.0).to_radians();
    let mut target_ds = rng.range(30.0, 300.0);
    let push = |i: usize, xy: &mut Vec<[f64; 2]>, from: &mut Vec<usize>, rng: &mut Rng| {
        let p = samples[i].p;
        xy.push([p[0] + noise_m * rng.normal(), p[1] + noise_m * rng.normal()]);
        from.push(i);
    };
    push(0, &mut trace_xy, &mut traced, rng);
    for i in 1..samples.len() - 1 {
        let curved = samples[i].curvature != 0.0;
        let dh = (samples[i].heading - samples[last_s].heading).abs();
        let ds = (i - last_s) as f64 * STEP_M;
        let boundary = (samples[i].curvature != 0.0) != (samples[i - 1].curvature != 0.0);
        if (curved && dh >= target_dh)
            || (!curved && ds >= target_ds)
            || (boundary && ds > 5.0 && rng.uniform() < 0.5)
        {
            push(i, &mut trace_xy, &mut traced, rng);
            last_s = i;
            target_dh = rng.range(6.0, 18.0).to_radians();
            target_ds = rng.range(30.0, 300.0);
        }
    }
    let lon = rng.range(-180.0, 180.0);
    let lat = rng.range(-60.0, 60.0);
    let projection = Projection::centred_at(lon, lat);
    let mut lonlat: Vec<(f64, f64)> = trace_xy
        .iter()
        .map(|p| projection.inverse(p[0], p[1]))
        .collect();
    lonlat.push(lonlat[0]);
    let (arcs, true_rows) = truth(&pieces, &samples);
    let trace_true = traced.iter().map(|&i| samples[i].p).collect();
    let trace_piece = traced.iter().map(|&i| samples[i].piece).collect();
    SyntheticCourse {
        pieces,
        arcs,
        trace_xy,
        trace_piece,
        trace_true,
        lonlat,
        projection,
        true_rows,
    }
}

/// A dense trace of `n` vertices, one a metre, as a logger would record it: the course
/// scaled (closure is scale-free) to `n` metres and sampled evenly, with `noise_m` of noise.
pub fn dense_trace(pieces: &[Piece], n: usize, noise_m: f64, rng: &mut Rng) -> SyntheticCourse {
    let f = n as f64 / course_length(pieces);
    let scaled: Vec<Piece> = pieces
        .iter()
        .map(|p| match *p {
            Piece::Straight(l) => Piece::Straight(l * f),
            Piece::Arc(r, t) => Piece::Arc(r * f, t),
            Piece::Transition(l, a, b) => Piece::Transition(l * f, a / f, b / f),
        })
        .collect();
    logged(scaled, 1.0, noise_m, rng)
}

/// The length of a course's pieces, metres.
fn course_length(pieces: &[Piece]) -> f64 {
    pieces
        .iter()
        .map(|p| match *p {
            Piece::Straight(l) | Piece::Transition(l, _, _) => l,
            Piece::Arc(r, t) => r * t.abs(),
        })
        .sum()
}

/// The course as a logger records it: a vertex every `spacing_m` along it, whatever
/// the curvature, each with `noise_m` of Gaussian noise, at a random place.
pub fn logged(pieces: Vec<Piece>, spacing_m: f64, noise_m: f64, rng: &mut Rng) -> SyntheticCourse {
    let samples = integrate(&pieces);
    let every = ((spacing_m / STEP_M).round() as usize).max(1);
    let picked: Vec<&Sample> = samples.iter().step_by(every).collect();
    let trace_xy: Vec<[f64; 2]> = picked
        .iter()
        .map(|s| {
            [
                s.p[0] + noise_m * rng.normal(),
                s.p[1] + noise_m * rng.normal(),
            ]
        })
        .collect();
    let projection = Projection::centred_at(rng.range(-180.0, 180.0), rng.range(-60.0, 60.0));
    let lonlat = trace_xy
        .iter()
        .map(|p| projection.inverse(p[0], p[1]))
        .collect();
    let (arcs, true_rows) = truth(&pieces, &samples);
    SyntheticCourse {
        trace_piece: picked.iter().map(|s| s.piece).collect(),
        trace_true: picked.iter().map(|s| s.p).collect(),
        pieces,
        arcs,
        trace_xy,
        lonlat,
        projection,
        true_rows,
    }
}

/// The trace as GeoJSON text.
pub fn to_geojson(c: &SyntheticCourse) -> String {
    let coords: Vec<String> = c
        .lonlat
        .iter()
        .map(|(lon, lat)| format!("[{lon:.8},{lat:.8}]"))
        .collect();
    format!(
        r#"{{"type":"FeatureCollection","features":[{{"type":"Feature","properties":{{"name":"synthetic"}},"geometry":{{"type":"LineString","coordinates":[{}]}}}}]}}"#,
        coords.join(",")
    )
}

/// The trace as KML text, tuples split over lines as Google Earth writes them.
pub fn to_kml(c: &SyntheticCourse) -> String {
    let coords: Vec<String> = c
        .lonlat
        .iter()
        .map(|(lon, lat)| format!("{lon:.8},{lat:.8},0"))
        .collect();
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\"><Document><Folder><Placemark><name>synthetic</name><LineString><coordinates>\n{}\n</coordinates></LineString></Placemark></Folder></Document></kml>\n",
        coords.join("\n")
    )
}

/// The fitter's figures at one noise level.
#[derive(Clone, Debug, PartialEq)]
pub struct Accuracy {
    /// Noise, metres.
    pub noise_m: f64,
    /// Courses generated.
    pub courses: usize,
    /// True arcs turning at least 30°.
    pub arcs: usize,
    /// Share of them found.
    pub recall: f64,
    /// Of the true arcs turning at least 30°, the halves of compound turns whose second
    /// radius the trace does not show ([`second_radius_evidence`] under
    /// [`RESOLVE_CHI2`]).
    pub unresolved: usize,
    /// Share of the other arcs found.
    pub recall_resolved: f64,
    /// True turns holding an arc of at least 30°: each a run of arcs and transitions
    /// one way between straights or turns the other way ([`turns_of`]), so a compound
    /// turn is one turn and a chicane two.
    pub turns: usize,
    /// Share of them found: at least one of their arcs of 30° or more found.
    pub turn_recall: f64,
    /// Fitted arcs with no true curve within 20 m of their middle.
    pub phantoms: usize,
    /// Of those, the ones no true curve comes within 10 m of anywhere along them
    /// ([`Phantom::OnStraight`]); the others overlap a real turn and misplace it.
    pub phantoms_on_straights: usize,
    /// Median and 90th percentile of |radius error| / radius, ours.
    pub radius_err: (f64, f64),
    /// The same over arcs the oracle can fit (≥ 3 vertices): ours, then the oracle's.
    pub radius_err_common: (f64, f64),
    /// The oracle's median and 90th percentile on those arcs.
    pub oracle_err: (f64, f64),
    /// Share of found arcs whose 95 % interval holds the true radius.
    pub se_coverage: f64,
    /// The found arcs by how many traced vertices lie on the true arc (at most one, two,
    /// three, four or more): how many, and of them the shares whose 95 % interval holds
    /// the true radius and whose fitted radius is under it.
    pub by_vertices: [VertexClass; 4],
    /// Median over courses of |mileage loss from the fit − from the truth| / truth.
    pub mileage_err_median: f64,
    /// The same for the oracle's weights ([`oracle_rows`]).
    pub oracle_mileage_err_median: f64,
    /// Share of courses whose 95 % mileage interval holds the true loss.
    pub mileage_interval_coverage: f64,
    /// Median over courses of the mileage interval's width over the fitted loss.
    pub mileage_interval_width: f64,
}

/// Found arcs of one vertex count ([`Accuracy::by_vertices`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VertexClass {
    /// Found arcs in the class.
    pub arcs: usize,
    /// Share whose 95 % interval holds the true radius.
    pub coverage: f64,
    /// Share fitted tighter than the truth.
    pub tighter: f64,
}

/// How a fitted arc with no true curve near its middle lies ([`phantom`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phantom {
    /// No true curve within [`PHANTOM_TOUCH_M`] of any point along it: a turn made up
    /// on a straight.
    OnStraight,
    /// A true curve comes that close somewhere along it: a real turn fitted too wide or
    /// displaced, so that its middle lies on a straight.
    Misplaced,
}

/// How far from every true curve a fitted arc's middle lies for it to be a phantom, m.
pub const PHANTOM_MIDDLE_M: f64 = 20.0;

/// How near a true curve must come to a phantom somewhere along it for it to be
/// [`Phantom::Misplaced`], m.
pub const PHANTOM_TOUCH_M: f64 = 10.0;

/// Intervals a fitted arc is sampled at for [`phantom`].
const PHANTOM_SAMPLES: usize = 40;

/// Whether a fitted arc of middle `middle`, through the points `along` it, is a
/// phantom among the true curves' points `curve`, and of which kind.
pub fn phantom(
    middle: [f64; 2],
    along: impl IntoIterator<Item = [f64; 2]>,
    curve: &[[f64; 2]],
) -> Option<Phantom> {
    let near = |p: [f64; 2], d: f64| curve.iter().any(|q| crate::course::dist(*q, p) < d);
    if near(middle, PHANTOM_MIDDLE_M) {
        return None;
    }
    if along.into_iter().any(|p| near(p, PHANTOM_TOUCH_M)) {
        Some(Phantom::Misplaced)
    } else {
        Some(Phantom::OnStraight)
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The 95 % point of χ² with three degrees of freedom. A compound turn's half whose
/// [`second_radius_evidence`] falls short of it is one the trace cannot resolve: the
/// test of a second radius (three more parameters), even told which vertices lie on
/// each half, would see it at most 64 % of the time at the 5 % level, and at most 11 %
/// at the fit's own threshold for a split (χ² of 18.47).
pub const RESOLVE_CHI2: f64 = 7.81;

/// How plainly a trace shows that true arc `piece` and its neighbour `other`, turning
/// the same way, have two radii: the squared distances of the two arcs' traced vertices,
/// before their noise, from the one circle that fits them best, in noise variances. It
/// is the non-centrality of the test of a second radius told where it begins (a noisy
/// trace's gain from the second radius is about this plus three). It leaves out the
/// straights beside the turn, which hold one circle tangent to them, so it can only
/// understate what the whole trace shows. Three vertices or fewer lie on one circle:
/// they show nothing.
pub fn second_radius_evidence(
    c: &SyntheticCourse,
    piece: usize,
    other: usize,
    noise_m: f64,
) -> f64 {
    let pts = vertices_on(c, &c.trace_true, &[piece, other]);
    if pts.len() < 4 {
        return 0.0;
    }
    circle_fit(&pts).map_or(0.0, |one| {
        circle::misfit(&pts, &[], one.centre, one.radius_m) / (noise_m * noise_m)
    })
}

/// Of the trace's vertices `xy` (noisy or true), those sampled on any of `pieces`.
fn vertices_on(c: &SyntheticCourse, xy: &[[f64; 2]], pieces: &[usize]) -> Vec<[f64; 2]> {
    xy.iter()
        .zip(&c.trace_piece)
        .filter(|(_, p)| pieces.contains(p))
        .map(|(q, _)| *q)
        .collect()
}

/// A geometric circle fit to `pts`, started from Taubin's (`None` with fewer than three).
fn circle_fit(pts: &[[f64; 2]]) -> Option<circle::Circle> {
    circle::taubin(pts).and_then(|start| circle::geometric(pts, &[], start))
}

/// Whether true arc `piece` is half of a compound turn whose second radius the trace
/// does not show.
fn unresolved_half(c: &SyntheticCourse, piece: usize, noise_m: f64) -> bool {
    let Piece::Arc(_, turn) = c.pieces[piece] else {
        return false;
    };
    [piece.checked_sub(1), Some(piece + 1)]
        .into_iter()
        .flatten()
        .filter(|&o| matches!(c.pieces.get(o), Some(Piece::Arc(_, t)) if t * turn > 0.0))
        .any(|o| second_radius_evidence(c, piece, o, noise_m) < RESOLVE_CHI2)
}

/// The oracle's circle for piece `piece`: a geometric fit to the traced vertices sampled
/// on it (`None` with fewer than three).
fn oracle_circle(c: &SyntheticCourse, piece: usize) -> Option<circle::Circle> {
    circle_fit(&vertices_on(c, &c.trace_xy, &[piece]))
}

/// The distance table an oracle would give: each true arc at the radius of a geometric
/// circle fit to the traced vertices sampled on it, over its true turn (a length of
/// turn × radius, as a fit held tangent to its lines gives), and every transition and
/// straight as it truly is. An arc with fewer than three vertices, which no circle fit
/// can take, keeps its true radius. It is a generous benchmark: told which vertices
/// belong to each arc and how far each arc turns, it knows more than any fit of the
/// trace can.
pub fn oracle_rows(c: &SyntheticCourse) -> Vec<(Option<f64>, f64)> {
    let mut rows = Vec::with_capacity(c.true_rows.len());
    let mut true_rows = c.true_rows.iter();
    for (i, piece) in c.pieces.iter().enumerate() {
        match *piece {
            Piece::Arc(r, t) => {
                let radius = oracle_circle(c, i).map_or(r, |fit| fit.radius_m);
                rows.push((Some(radius), radius * t.abs()));
                true_rows.next();
            }
            Piece::Straight(_) => rows.extend(true_rows.next()),
            Piece::Transition(..) => rows.extend(true_rows.by_ref().take(TRANSITION_ROWS)),
        }
    }
    rows
}

/// How far from a true arc's middle a fitted arc's middle may lie to be that arc,
/// found, metres: 0.35 of the arc's length, and 10 m more.
fn match_tolerance_m(arc: &TrueArc) -> f64 {
    0.35 * arc.radius_m * arc.turn_rad.abs() + 10.0
}

/// The turn each piece belongs to: consecutive arcs and transitions turning one way
/// share one, which a straight or a change of direction ends (`None` for straights).
pub fn turns_of(pieces: &[Piece]) -> Vec<Option<usize>> {
    let sign = |p: &Piece| match *p {
        Piece::Straight(_) => 0.0,
        Piece::Arc(_, t) => t.signum(),
        Piece::Transition(_, a, b) => (a + b).signum(),
    };
    let mut out = Vec::with_capacity(pieces.len());
    let (mut next, mut last) = (0usize, 0.0);
    for p in pieces {
        let s = sign(p);
        if s == 0.0 {
            out.push(None);
        } else {
            if s != last {
                next += 1;
            }
            out.push(Some(next - 1));
        }
        last = s;
    }
    out
}

/// Which fitted arc, if any, is each true arc found as: `fitted` holds each fitted
/// arc's middle and signed turn. A fitted arc turning the same way with its middle
/// within [`match_tolerance_m`] of a true arc's is a candidate for it; each fitted arc
/// is found as one true arc at most, and as many true arcs are found as can be (a
/// maximum bipartite matching), the nearest pairs taken first. Matched greedily in the
/// true arcs' order instead, a wide arc where the lap passes by a later turn took that
/// turn's fitted arc before the turn was looked at.
fn match_arcs(arcs: &[&TrueArc], fitted: &[([f64; 2], f64)]) -> Vec<Option<usize>> {
    // Each true arc's candidates, nearest first: (distance, fitted arc).
    let candidates: Vec<Vec<(f64, usize)>> = arcs
        .iter()
        .map(|arc| {
            let mut c: Vec<(f64, usize)> = fitted
                .iter()
                .enumerate()
                .filter(|(_, (_, turn_rad))| turn_rad.signum() == arc.turn_rad.signum())
                .map(|(j, (mid, _))| (crate::course::dist(*mid, arc.mid), j))
                .filter(|&(d, _)| d < match_tolerance_m(arc))
                .collect();
            c.sort_by(|x, y| x.0.total_cmp(&y.0));
            c
        })
        .collect();
    // `owner[j]`: the true arc fitted arc `j` is found as.
    let mut owner: Vec<Option<usize>> = vec![None; fitted.len()];
    fn augment(
        a: usize,
        candidates: &[Vec<(f64, usize)>],
        owner: &mut [Option<usize>],
        seen: &mut [bool],
    ) -> bool {
        for &(_, j) in &candidates[a] {
            if !seen[j] {
                seen[j] = true;
                if owner[j].is_none_or(|b| augment(b, candidates, owner, seen)) {
                    owner[j] = Some(a);
                    return true;
                }
            }
        }
        false
    }
    // Nearest pairs first, then augmenting paths for the true arcs left over: from any
    // start, one pass over them gives a maximum matching.
    let mut pairs: Vec<(f64, usize, usize)> = candidates
        .iter()
        .enumerate()
        .flat_map(|(a, c)| c.iter().map(move |&(d, j)| (d, a, j)))
        .collect();
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut taken = vec![false; arcs.len()];
    for (_, a, j) in pairs {
        if !taken[a] && owner[j].is_none() {
            owner[j] = Some(a);
            taken[a] = true;
        }
    }
    for a in (0..arcs.len()).filter(|&a| !taken[a]) {
        augment(a, &candidates, &mut owner, &mut vec![false; fitted.len()]);
    }
    let mut matched = vec![None; arcs.len()];
    for (j, a) in owner.iter().enumerate() {
        if let Some(a) = a {
            matched[*a] = Some(j);
        }
    }
    matched
}

/// How the synthetic courses are traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tracing {
    /// By hand on a map ([`trace`]).
    Hand,
    /// By a logger, a vertex every so many metres ([`logged`]).
    Logged {
        /// Distance between vertices, metres.
        spacing_m: f64,
    },
}

/// Generates `courses` synthetic courses at `noise_m`, fits them through the real
/// ingest (GeoJSON and KML alternately), and scores the result.
pub fn accuracy(courses: usize, noise_m: f64, seed: u64) -> Accuracy {
    let options = FitOptions {
        noise_m,
        ..FitOptions::default()
    };
    accuracy_of(courses, seed, Tracing::Hand, &options)
}

/// The car the accuracy figures score mileage with: the Penn State 2010 car of the
/// paper (track 0.6255 m, wheelbase 1.6 m, its tire's cornering stiffness, drag and
/// mileage) on a linkage of a 0.50 m tie rod and a 14° Ackermann angle.
pub fn benchmark_car() -> (Chassis, Linkage, Energy) {
    let chassis = Chassis::new(0.6255, 1.6).expect("valid chassis");
    let linkage = Linkage::from_tie_rod(0.6255, 0.50, 14f64.to_radians()).expect("valid linkage");
    let energy = Energy {
        cornering_stiffness_n_per_rad: 5695.65,
        drag_n: 17.15,
        mileage_mpg: 4700.0,
    };
    (chassis, linkage, energy)
}

/// [`accuracy`] for courses traced as `tracing` says, with noise of `options.noise_m`,
/// fitted with `options` (so the fit is told the noise).
pub fn accuracy_of(courses: usize, seed: u64, tracing: Tracing, options: &FitOptions) -> Accuracy {
    let noise_m = options.noise_m;
    let (chassis, linkage, energy) = benchmark_car();
    let mut rng = Rng::new(seed ^ noise_m.to_bits());
    let (mut errs, mut common_ours, mut common_oracle) = (Vec::new(), Vec::new(), Vec::new());
    let (mut arcs_total, mut found, mut phantoms, mut covered) = (0usize, 0usize, 0usize, 0usize);
    let mut phantoms_on_straights = 0usize;
    let (mut unresolved, mut unresolved_found) = (0usize, 0usize);
    let (mut turns_total, mut turns_found) = (0usize, 0usize);
    let (mut mileage_errs, mut interval_hits, mut widths) = (Vec::new(), 0usize, Vec::new());
    let mut oracle_mileage_errs = Vec::new();
    // Per vertex class: found, covered, tighter.
    let mut classes = [[0usize; 3]; 4];
    for k in 0..courses {
        let pieces = random_pieces(&mut rng);
        let syn = match tracing {
            Tracing::Hand => trace(pieces, noise_m, &mut rng),
            Tracing::Logged { spacing_m } => logged(pieces, spacing_m, noise_m, &mut rng),
        };
        let (text, format) = if k % 2 == 0 {
            (to_geojson(&syn), TraceFormat::GeoJson)
        } else {
            (to_kml(&syn), TraceFormat::Kml)
        };
        let course = ingest(text.as_bytes(), format, &IngestOptions::default())
            .expect("synthetic traces ingest");
        let fitted: FittedCourse = fit(&course, options);
        // Fitted arcs' middles in the generator's frame.
        let to_gen = |q: [f64; 2]| {
            let (lon, lat) = course.projection.inverse(q[0], q[1]);
            syn.projection.forward(lon, lat)
        };
        let fitted_arcs: Vec<(usize, [f64; 2])> = fitted
            .segments
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == SegmentKind::Arc)
            .map(|(i, s)| (i, to_gen(course.point_at(0.5 * (s.start_m + s.end_m)))))
            .collect();
        let scored: Vec<&TrueArc> = syn
            .arcs
            .iter()
            .filter(|a| a.turn_rad.abs() >= 30f64.to_radians())
            .collect();
        let fitted_turns: Vec<([f64; 2], f64)> = fitted_arcs
            .iter()
            .map(|(i, m)| (*m, fitted.segments[*i].turn_rad))
            .collect();
        let matches = match_arcs(&scored, &fitted_turns);
        // Per turn holding a scored arc: whether any of them is found.
        let turn_of = turns_of(&syn.pieces);
        let mut turn_found: std::collections::BTreeMap<usize, bool> = Default::default();
        for (arc, matched) in scored.iter().zip(&matches) {
            let turn = turn_of[arc.piece].expect("an arc belongs to a turn");
            *turn_found.entry(turn).or_default() |= matched.is_some();
        }
        turns_total += turn_found.len();
        turns_found += turn_found.values().filter(|&&f| f).count();
        for (arc, matched) in scored.iter().zip(matches) {
            arcs_total += 1;
            let resolved = !unresolved_half(&syn, arc.piece, noise_m);
            unresolved += usize::from(!resolved);
            let Some(j) = matched else { continue };
            let i = &fitted_arcs[j].0;
            found += 1;
            unresolved_found += usize::from(!resolved);
            let s = &fitted.segments[*i];
            let r = s.radius_m.expect("arcs have a radius");
            let err = (r - arc.radius_m).abs() / arc.radius_m;
            errs.push(err);
            let holds = s
                .radius_se_m
                .is_some_and(|se| (r - arc.radius_m).abs() <= 1.96 * se);
            covered += usize::from(holds);
            // The traced vertices on the true arc: its vertex class, and the oracle's fit.
            let on_arc = vertices_on(&syn, &syn.trace_xy, &[arc.piece]);
            let class = &mut classes[on_arc.len().clamp(1, 4) - 1];
            class[0] += 1;
            class[1] += usize::from(holds);
            class[2] += usize::from(r < arc.radius_m);
            if let Some(c) = circle_fit(&on_arc) {
                common_ours.push(err);
                common_oracle.push((c.radius_m - arc.radius_m).abs() / arc.radius_m);
            }
        }
        // Phantoms: fitted arcs with no true curve near their middle.
        let curve_points: Vec<[f64; 2]> = integrate(&syn.pieces)
            .into_iter()
            .filter(|s| s.curvature != 0.0)
            .map(|s| s.p)
            .collect();
        for (i, m) in &fitted_arcs {
            let s = &fitted.segments[*i];
            let along = (0..=PHANTOM_SAMPLES).map(|t| {
                let f = t as f64 / PHANTOM_SAMPLES as f64;
                to_gen(course.point_at(s.start_m + f * (s.end_m - s.start_m)))
            });
            if let Some(kind) = phantom(*m, along, &curve_points) {
                phantoms += 1;
                phantoms_on_straights += usize::from(kind == Phantom::OnStraight);
            }
        }
        // Mileage from fitted weights against the truth.
        let truth = Weights::from_rows(syn.true_rows.iter().copied()).expect("true weights");
        let est = Weights::from_fit(&fitted).expect("fitted weights");
        if let (Ok(t), Ok(e)) = (
            mileage_loss(&chassis, &linkage, &truth, &energy, LossModel::Paper),
            mileage_loss(&chassis, &linkage, &est, &energy, LossModel::Paper),
        ) {
            mileage_errs.push((e.mpg_lost - t.mpg_lost).abs() / t.mpg_lost);
            let oracle = Weights::from_rows(oracle_rows(&syn)).expect("oracle weights");
            if let Ok(o) = mileage_loss(&chassis, &linkage, &oracle, &energy, LossModel::Paper) {
                oracle_mileage_errs.push((o.mpg_lost - t.mpg_lost).abs() / t.mpg_lost);
            }
            if let Some((lo, hi)) = loss_interval(
                &chassis,
                &linkage,
                &est,
                &energy,
                LossModel::Paper,
                k as u64,
            ) {
                if (lo..=hi).contains(&t.mpg_lost) {
                    interval_hits += 1;
                }
                widths.push((hi - lo) / e.mpg_lost);
            }
        }
    }
    let n_mileage = mileage_errs.len().max(1);
    Accuracy {
        noise_m,
        courses,
        arcs: arcs_total,
        recall: found as f64 / arcs_total.max(1) as f64,
        unresolved,
        recall_resolved: (found - unresolved_found) as f64
            / (arcs_total - unresolved).max(1) as f64,
        turns: turns_total,
        turn_recall: turns_found as f64 / turns_total.max(1) as f64,
        phantoms,
        phantoms_on_straights,
        radius_err: (quantile(&mut errs.clone(), 0.5), quantile(&mut errs, 0.9)),
        radius_err_common: (
            quantile(&mut common_ours.clone(), 0.5),
            quantile(&mut common_ours, 0.9),
        ),
        oracle_err: (
            quantile(&mut common_oracle.clone(), 0.5),
            quantile(&mut common_oracle, 0.9),
        ),
        se_coverage: covered as f64 / found.max(1) as f64,
        by_vertices: classes.map(|[n, held, tighter]| VertexClass {
            arcs: n,
            coverage: held as f64 / n.max(1) as f64,
            tighter: tighter as f64 / n.max(1) as f64,
        }),
        mileage_err_median: quantile(&mut mileage_errs, 0.5),
        oracle_mileage_err_median: quantile(&mut oracle_mileage_errs, 0.5),
        mileage_interval_coverage: interval_hits as f64 / n_mileage as f64,
        mileage_interval_width: quantile(&mut widths, 0.5),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_true_arc_is_found_as_the_fitted_arc_nearest_it_that_no_other_needs() {
        let arc = |piece: usize, mid: [f64; 2]| TrueArc {
            piece,
            radius_m: 100.0,
            turn_rad: 1.0,
            mid,
        };
        // Tolerance 45 m. A wide turn passes 30 m from a later turn drawn with its own
        // arc 1 m off, and has an arc of its own 40 m off: taken in lap order, the wide
        // turn took the later one's arc and left it unfound.
        let (wide, later) = (arc(1, [0.0, 0.0]), arc(9, [30.0, 0.0]));
        let fitted = [([31.0, 0.0], 0.9), ([-40.0, 0.0], 0.8)];
        assert_eq!(match_arcs(&[&wide, &later], &fitted), [Some(1), Some(0)]);
        // The nearest pair alone would leave the wide turn out: it has no other
        // candidate, so the later turn takes its second nearest.
        let fitted = [([20.0, 0.0], 0.9), ([70.0, 0.0], 0.8)];
        assert_eq!(match_arcs(&[&wide, &later], &fitted), [Some(0), Some(1)]);
        // A fitted arc turning the other way, or too far, is no candidate.
        let fitted = [([1.0, 0.0], -0.9), ([46.0, 0.0], 0.9)];
        assert_eq!(match_arcs(&[&wide], &fitted), [None]);
    }

    #[test]
    fn a_compound_turn_is_one_turn_and_a_chicane_two() {
        let (left, right) = (1.0, -1.0);
        let pieces = [
            Piece::Straight(100.0),
            // A compound left turn.
            Piece::Arc(20.0, left),
            Piece::Arc(50.0, left),
            Piece::Straight(100.0),
            // A chicane: right, then left.
            Piece::Arc(30.0, right),
            Piece::Arc(30.0, left),
            Piece::Straight(100.0),
            // A transitioned left turn, then, after a straight, another.
            Piece::Transition(10.0, 0.0, 0.02),
            Piece::Arc(50.0, left),
            Piece::Transition(10.0, 0.02, 0.0),
            Piece::Straight(100.0),
            Piece::Arc(40.0, left),
        ];
        assert_eq!(
            turns_of(&pieces),
            [
                None,
                Some(0),
                Some(0),
                None,
                Some(1),
                Some(2),
                None,
                Some(3),
                Some(3),
                Some(3),
                None,
                Some(4)
            ]
        );
    }

    #[test]
    fn laps_close_and_turn_once() {
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            let pieces = random_pieces(&mut rng);
            let s = integrate(&pieces);
            let end = s.last().unwrap();
            assert!(end.p[0].hypot(end.p[1]) < 1e-6 * 1e4, "{:?}", end.p);
            assert!((end.heading - 2.0 * PI).abs() < 1e-9);
        }
    }

    #[test]
    fn a_phantom_is_on_a_straight_only_where_no_true_curve_comes_near_it() {
        // A true curve: a quarter circle of 50 m about the origin, a point a metre.
        let curve: Vec<[f64; 2]> = (0..=78)
            .map(|i| {
                let a = f64::from(i) / 50.0;
                [50.0 * a.cos(), 50.0 * a.sin()]
            })
            .collect();
        let line = |from: [f64; 2], to: [f64; 2]| {
            (0..=40).map(move |t| {
                let f = f64::from(t) / 40.0;
                [
                    from[0] + f * (to[0] - from[0]),
                    from[1] + f * (to[1] - from[1]),
                ]
            })
        };
        // Middle on the curve: no phantom, however far the arc runs.
        let on = line([50.0, 0.0], [50.0, -300.0]);
        assert_eq!(phantom([50.0, -5.0], on, &curve), None);
        // Middle 25 m off, one end on the curve: a real turn misplaced.
        let misplaced = line([50.0, 0.0], [50.0, -50.0]);
        assert_eq!(
            phantom([50.0, -25.0], misplaced, &curve),
            Some(Phantom::Misplaced)
        );
        // 12 m from the curve at its nearest: made up on a straight.
        let apart = line([62.0, 0.0], [62.0, -50.0]);
        assert_eq!(
            phantom([62.0, -25.0], apart, &curve),
            Some(Phantom::OnStraight)
        );
    }

    #[test]
    fn a_compounds_second_radius_shows_by_how_far_its_vertices_lie_off_one_circle() {
        let lap = |r1: f64, r2: f64| {
            let pieces = vec![
                Piece::Straight(200.0),
                Piece::Arc(r1, 90f64.to_radians()),
                Piece::Arc(r2, 90f64.to_radians()),
                Piece::Straight(200.0),
            ];
            trace(pieces, 0.5, &mut Rng::new(1))
        };
        // 100 m then 250 m: the vertices of the two arcs lie metres off any one circle.
        let plain = lap(100.0, 250.0);
        let e = second_radius_evidence(&plain, 1, 2, 0.5);
        assert!(e > 100.0 * RESOLVE_CHI2, "{e}");
        assert!(!unresolved_half(&plain, 1, 0.5) && !unresolved_half(&plain, 2, 0.5));
        // Twice the noise hides four times less of it.
        let e2 = second_radius_evidence(&plain, 1, 2, 1.0);
        assert!((e2 * 4.0 / e - 1.0).abs() < 1e-9, "{e2} against {e}");
        // 40 m then 44 m: within centimetres of one circle.
        let hidden = lap(40.0, 44.0);
        let e = second_radius_evidence(&hidden, 1, 2, 0.5);
        assert!(e < RESOLVE_CHI2, "{e}");
        assert!(unresolved_half(&hidden, 1, 0.5) && unresolved_half(&hidden, 2, 0.5));
        // A straight's neighbour is no compound.
        assert!(!unresolved_half(&hidden, 0, 0.5));
    }

    #[test]
    fn the_oracle_without_noise_gives_the_true_table() {
        let mut rng = Rng::new(5);
        for _ in 0..10 {
            let c = trace(random_pieces(&mut rng), 1e-6, &mut rng);
            let oracle = oracle_rows(&c);
            assert_eq!(oracle.len(), c.true_rows.len());
            for (o, t) in oracle.iter().zip(&c.true_rows) {
                match (o.0, t.0) {
                    (Some(ro), Some(rt)) => {
                        assert!((ro / rt - 1.0).abs() < 1e-4, "{ro} against {rt}");
                        assert!((o.1 / t.1 - 1.0).abs() < 1e-4, "{} against {}", o.1, t.1);
                    }
                    (None, None) => assert_eq!(o.1, t.1),
                    _ => panic!("{o:?} against {t:?}"),
                }
            }
        }
    }
}
