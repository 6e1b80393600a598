//! Splitting a turn into two to four circles where a χ² test says one does not fit
//! ([`split_turn`], [`split_sampled`]).

use super::*;

/// One circle of a turn split in parts: its points are `start..start + count` of the
/// turn's.
#[derive(Clone, Copy, Debug)]
pub(super) struct Part {
    pub(super) start: usize,
    pub(super) count: usize,
    pub(super) circle: circle::Circle,
    /// Variance of its radius from the choice of split, m².
    pub(super) model_var_m2: f64,
}

impl Part {
    pub(super) fn rss(&self) -> f64 {
        self.circle.rms_m.powi(2) * self.count as f64
    }
}

/// How many times a part may be split again: a turn becomes at most 2^depth circles.
pub(super) const SPLIT_DEPTH: usize = 2;

/// Points of a turn the split is searched on: a dense trace's turn of hundreds of points
/// is thinned to about this many (the split's position and need show at that spacing).
pub(super) const SPLIT_POINTS: usize = 16;

/// [`SPLIT_POINTS`] for a dense turn whose clothoid transitions passed their test but
/// missed by more than the noise allows: its curvature changes along it otherwise, and
/// a stretch tighter than the rest can be shorter than 16 samples resolve. Three logged
/// corners tightening from 50 to 20 m (the 20 m arc 7.7 m long) came out 22 % short of
/// their mileage loss at 16, 6 % at 32; on 300 synthetic laps logged every 5 m, whose
/// corners never tighten so, the median mileage error moved by at most 0.5 points.
pub(super) const MISFIT_SPLIT_POINTS: usize = 32;

/// [`split_turn`] on at most about `points` of the turn's points, each part then
/// refitted to all of its own points. On a hand trace (`hand`) each part is then split
/// again on its own points, `depth` times at most; split again on the sample instead, a
/// part keeps only the sample's resolution: a 43 m and 95 m compound of nine vertices,
/// merged across a 43 m straight with the 164° turn after it into one run of 25, was
/// split on every other vertex, which left it five, too few for a second split (at
/// 0.5 m of noise its second radius shows by 96 noise variances). Over 1 200 synthetic
/// laps (seeds 7, 11, 13, 17) the turns found rose from 98.40 / 95.19 / 88.81 % to
/// 98.43 / 95.38 / 88.88 % at 0.5 / 1 / 2 m of noise, the phantoms from 8 / 41 / 105 to
/// 8 / 46 / 114 and the mean of the median mileage errors went from 4.07 / 6.60 /
/// 11.37 % to 4.08 / 6.63 / 11.35 % (over seeds 19, 23, 29 and 31: 98.26 / 94.96 / 88.45
/// → 98.30 / 95.06 / 88.57 %, 7 / 32 / 110 → 7 / 35 / 115 phantoms, 4.47 / 6.62 / 12.27 →
/// 4.44 / 6.62 / 12.17 %). A logged trace's turns are sampled as a matter of course,
/// and there the same raised the median mileage error at 0.5 and 1 m of noise (laps
/// logged every 5 m, seeds 7 and 11: 4.48 / 7.48 % to 4.86 / 7.85 %).
#[allow(clippy::too_many_arguments)]
pub(super) fn split_sampled(
    pts: &[[f64; 2]],
    entry: Option<Line>,
    exit: Option<Line>,
    one: &circle::Circle,
    sigma: f64,
    points: usize,
    depth: usize,
    hand: bool,
) -> (Option<Vec<Part>>, f64) {
    let stride = pts.len().div_ceil(points).max(1);
    if stride == 1 || depth == 0 {
        return split_turn(pts, entry, exit, one, sigma, depth);
    }
    // A dense turn that one circle fits as well as noise allows has nothing for a split
    // to explain.
    if within_noise(circle_rss(pts, one), sigma, pts.len() - 3) {
        return (None, 0.0);
    }
    let sample: Vec<[f64; 2]> = pts.iter().step_by(stride).copied().collect();
    let sample_depth = if hand { 1 } else { depth };
    let (parts, declined) = split_turn(&sample, entry, exit, one, sigma, sample_depth);
    let Some(parts) = parts else {
        return (None, declined);
    };
    let last = parts.len() - 1;
    let starts: Vec<usize> = parts.iter().map(|p| p.start * stride).collect();
    let mut out = Vec::with_capacity(parts.len());
    for (i, p) in parts.iter().enumerate() {
        let end = if i == last { pts.len() } else { starts[i + 1] };
        let own = &pts[starts[i]..end];
        let (line_in, line_out) = (entry.filter(|_| i == 0), exit.filter(|_| i == last));
        let lines: Vec<Line> = [line_in, line_out].into_iter().flatten().collect();
        let circle =
            fit_circle(own, &lines, (p.circle.centre, p.circle.radius_m)).unwrap_or(p.circle);
        let again = if hand {
            split_sampled(
                own,
                line_in,
                line_out,
                &circle,
                sigma,
                points,
                depth - 1,
                hand,
            )
        } else {
            (None, 0.0)
        };
        match again {
            (Some(sub), _) => out.extend(sub.into_iter().map(|q| Part {
                start: starts[i] + q.start,
                ..q
            })),
            (None, declined) => out.push(Part {
                start: starts[i],
                count: own.len(),
                circle,
                model_var_m2: p.model_var_m2 + declined,
            }),
        }
    }
    (Some(out), declined)
}

/// Splits a turn's points where two circles (the first tangent to the entry line, the
/// second to the exit line) explain them significantly better than `one`: the residual
/// sum of squares falls by more than [`COMPOUND_CHI2`] noise variances, and the radii
/// differ by more than 30 % or the single circle misses by more than three times the
/// noise (two turns of like radius merged across a short straight). Each part is then
/// split again, `depth` times at most. `None` when one circle will do.
///
/// The decision is uncertain near the threshold: with `p` the split's plausibility (a
/// logistic in the gain over the threshold, as BIC weights are), each part carries
/// `(1 − p)` times its radius's squared disagreement with the single circle as a model
/// variance, and a declined split returns `p` times the two circles' mean squared
/// disagreement for the single circle.
pub(super) fn split_turn(
    pts: &[[f64; 2]],
    entry: Option<Line>,
    exit: Option<Line>,
    one: &circle::Circle,
    sigma: f64,
    depth: usize,
) -> (Option<Vec<Part>>, f64) {
    let n = pts.len();
    if depth == 0 || n < 6 || !one.rms_m.is_finite() {
        return (None, 0.0);
    }
    let rss_one = circle_rss(pts, one);
    let fit_part = |p: &[[f64; 2]], line: Option<Line>| {
        let lines: Vec<Line> = line.into_iter().collect();
        let start = taubin(p).filter(|g| g.1 < 1e5)?;
        fit_circle(p, &lines, start)
    };
    // The turn split before point `q`: (rss, q, first circle, second circle).
    let try_split = |q: usize| {
        let (c1, c2) = (fit_part(&pts[..q], entry)?, fit_part(&pts[q..], exit)?);
        let rss = circle_rss(&pts[..q], &c1) + circle_rss(&pts[q..], &c2);
        Some((rss, q, c1, c2))
    };
    // Every split point (the caller, `split_sampled`, keeps a turn to about
    // `SPLIT_POINTS` points).
    let tried: Vec<(f64, usize, circle::Circle, circle::Circle)> =
        (3..=n - 3).filter_map(try_split).collect();
    let Some((rss, q, c1, c2)) = tried.iter().copied().min_by(|a, b| a.0.total_cmp(&b.0)) else {
        return (None, 0.0);
    };
    // Where the turn changes radius is uncertain too: each part's radius varies over the
    // split points as their likelihoods weigh them.
    let (mut w_sum, mut m1, mut m2, mut s1, mut s2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for t in &tried {
        let w = (-(t.0 - rss) / (2.0 * sigma * sigma)).exp();
        w_sum += w;
        m1 += w * t.2.radius_m;
        m2 += w * t.3.radius_m;
        s1 += w * t.2.radius_m.powi(2);
        s2 += w * t.3.radius_m.powi(2);
    }
    let spread = |m: f64, s: f64| (s / w_sum - (m / w_sum).powi(2)).max(0.0);
    let split_var = [spread(m1, s1), spread(m2, s2)];
    let ratio = c1.radius_m.max(c2.radius_m) / c1.radius_m.min(c2.radius_m);
    let gain = (rss_one - rss) / (sigma * sigma);
    let misfit = rss_one / n as f64 > (3.0 * sigma).powi(2);
    if !(ratio > 1.3 || misfit) {
        return (None, 0.0);
    }
    let p = plausibility(gain, COMPOUND_CHI2);
    let disagreement = |c: &circle::Circle| (c.radius_m - one.radius_m).powi(2);
    if gain <= COMPOUND_CHI2 {
        return (None, p * 0.5 * (disagreement(&c1) + disagreement(&c2)));
    }
    let mut parts = Vec::new();
    for (start, count, line_in, line_out, c, var) in [
        (0, q, entry, None, c1, split_var[0]),
        (q, n - q, None, exit, c2, split_var[1]),
    ] {
        let sub_pts = &pts[start..start + count];
        match split_turn(sub_pts, line_in, line_out, &c, sigma, depth - 1) {
            (Some(sub), _) => parts.extend(sub.into_iter().map(|p| Part {
                start: start + p.start,
                ..p
            })),
            (None, declined) => parts.push(Part {
                start,
                count,
                circle: c,
                model_var_m2: (1.0 - p) * disagreement(&c) + declined + var,
            }),
        }
    }
    (Some(parts), 0.0)
}

/// A turn is split into two circles when that lowers its residual sum of squares by more
/// than this many noise variances: the 99.9th percentile of χ² with four degrees of
/// freedom (the second circle's centre and radius and the split point, less the
/// tangency the first circle gives up), so noise alone splits one turn in a thousand.
pub(super) const COMPOUND_CHI2: f64 = 18.47;
