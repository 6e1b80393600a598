//! Noise-addition bootstrap of a fit: how far each arc's radius moves when the trace is
//! traced again.
//!
//! The analytic standard error of an arc holds its segmentation fixed: which vertices
//! belong to it, whether its turn was split, where its tangent points are. On a hand
//! trace, and at a logged trace's noise extremes, those choices hang on a vertex or
//! two, and a different tracing of the same corner makes them differently. Adding fresh Gaussian noise of the trace's own size to
//! every vertex and fitting the whole lap again shows that spread directly: for an
//! estimator that is smooth in the data, `fit(y + e*) − fit(y)` has the distribution
//! of `fit(truth + e) − fit(truth)`, and where it is not (a segmentation that flips) the
//! replicates flip with it.
//!
//! Where the estimate is far from smooth, the noise the trace already carries matters:
//! `y + e*` is √2 times as noisy as the trace, and the mileage loss, which goes as a
//! high power of the curvature, is driven by the kinks that extra noise draws. The
//! mileage interval's refits therefore add their noise to the trace the fit says was
//! drawn ([`as_fitted`]), a parametric bootstrap.

use super::{fit_once, FitOptions, FittedCourse, Segment, SegmentKind, TraceKind};
use crate::course::Course;
use crate::rng::Rng;
use rayon::prelude::*;

/// Refits behind [`radius_sd`] by default: the standard deviation of 32 draws is
/// within about 13 % of the truth.
pub const REPLICATES: usize = 32;

/// The mileage interval's refits per refit behind [`radius_sd`] (128 by default). The
/// interval's ends rest on the spread of the refits' log losses, and on a coarse trace
/// a few refits with a tight arc make its tail: with 32, moving one coordinate of
/// Monaco's trace by 10⁻⁹° (which reseeds them) moved its upper end over 12.1–26.5 MPG
/// on five copies, with 128 over 14.6–19.0 (Suzuka's 2.2–4.2 and 2.3–3.2).
pub const INTERVAL_REPLICATES_PER_REFIT: usize = 4;

/// `course` with each vertex inside a fitted arc moved onto the arc's circle, the trace
/// the fit says was drawn: what the mileage interval's refits add their noise to, so a
/// refit's trace is as noisy as the one traced, not √2 times as noisy. Vertices of
/// straights and transitions keep their place (a straight is drawn as its trace), and so
/// do those of an arc whose radius the trace does not hold (a stand-in: its standard
/// error is its radius).
pub fn as_fitted(course: &Course, fitted: &FittedCourse) -> Course {
    let mut out = course.clone();
    let n = course.points.len();
    let lap = course.length_m;
    let mut s = 0.0;
    for k in 0..n {
        if k > 0 {
            s += crate::course::dist(course.points[k - 1], course.points[k]);
        }
        let on = fitted.segments.iter().find(|g| {
            g.kind == SegmentKind::Arc && [s, s + lap].iter().any(|&x| g.start_m < x && x < g.end_m)
        });
        let Some((c, r)) = on
            .filter(|g| g.holds_radius())
            .and_then(|g| g.centre.zip(g.radius_m))
        else {
            continue;
        };
        let p = course.points[k];
        let d = crate::course::dist(p, c);
        if d > 0.0 {
            out.points[k] = [c[0] + r * (p[0] - c[0]) / d, c[1] + r * (p[1] - c[1]) / d];
        }
    }
    out
}

/// `replicates` refits of `course` with `options`, each with Gaussian noise of `noise_m`
/// added to each coordinate of every vertex. Replicate `r` draws its noise from
/// `Rng::new(seed + r)`, vertex by vertex from vertex `start` on round the lap, so the
/// result depends neither on the thread count nor on which vertex a closed lap's trace
/// starts at. Each refit takes the trace as the fit did (`kind`: by hand, dense or
/// logged). The refits' own standard errors are the analytic ones.
pub(crate) fn refits(
    course: &Course,
    options: &FitOptions,
    kind: TraceKind,
    noise_m: f64,
    replicates: usize,
    seed: u64,
    start: usize,
) -> Vec<FittedCourse> {
    (0..replicates as u64)
        .into_par_iter()
        .map(|r| {
            let mut rng = Rng::new(seed.wrapping_add(r));
            let mut again = course.clone();
            let (before, from) = again.points.split_at_mut(start);
            for p in from.iter_mut().chain(before) {
                p[0] += noise_m * rng.normal();
                p[1] += noise_m * rng.normal();
            }
            fit_once(&again, options, Some(kind))
        })
        .collect()
}

/// For each segment of `fitted`, the standard deviation of its radius over `refits`;
/// `None` for straights, transitions and arcs matched in fewer than half the refits. An
/// arc's counterpart in a refit is the arc of the same direction that covers its middle
/// (lap distances scaled to the refit's length), else the one of the same direction
/// whose middle is nearest, within half its length (at least 5 m).
pub fn radius_sd(fitted: &FittedCourse, refits: &[FittedCourse]) -> Vec<Option<f64>> {
    let draws: Vec<Vec<Option<f64>>> = refits
        .iter()
        .map(|refit| {
            let scale = refit.length_m / fitted.length_m;
            fitted
                .segments
                .iter()
                .map(|seg| {
                    let mid = 0.5 * (seg.start_m + seg.end_m) * scale;
                    (seg.kind == SegmentKind::Arc)
                        .then(|| matching_radius(refit, mid, 0.5 * seg.length_m * scale, seg))
                        .flatten()
                })
                .collect()
        })
        .collect();
    (0..fitted.segments.len())
        .map(|i| {
            let r: Vec<f64> = draws.iter().filter_map(|d| d[i]).collect();
            (r.len() * 2 >= refits.len() && r.len() >= 2).then(|| {
                let n = r.len() as f64;
                let mean = r.iter().sum::<f64>() / n;
                (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            })
        })
        .collect()
}

/// The radius of `refit`'s arc that corresponds to `seg`, whose middle lies at lap
/// distance `mid` (replicate scale).
fn matching_radius(refit: &FittedCourse, mid: f64, half_m: f64, seg: &Segment) -> Option<f64> {
    let lap = refit.length_m;
    // Lap distance from a to b the short way round (closed laps wrap).
    let gap = |a: f64, b: f64| {
        if refit.closed {
            let d = (a - b).rem_euclid(lap);
            d.min(lap - d)
        } else {
            (a - b).abs()
        }
    };
    let covers = |s: &Segment| {
        [mid, mid + lap, mid - lap]
            .iter()
            .any(|&m| (s.start_m..=s.end_m).contains(&m))
    };
    let same = refit
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc && s.direction == seg.direction);
    if let Some(s) = same.clone().find(|s| covers(s)) {
        return s.radius_m;
    }
    same.map(|s| (gap(0.5 * (s.start_m + s.end_m), mid), s))
        .filter(|(d, _)| *d <= half_m.max(5.0))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .and_then(|(_, s)| s.radius_m)
}
