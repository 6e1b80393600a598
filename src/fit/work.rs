//! The working polyline: how a trace is taken (by hand, dense or logged), its noise,
//! and the vertices turns are found on — thinned, and for a logged trace smoothed and
//! simplified ([`working_noise`], [`thin`], [`smooth_for_turns`], [`simplify`]).

use super::*;

/// The working polyline: open, with cumulative distances and a map back to the
/// original vertices and the lap's distance origin.
pub(super) struct Work {
    pub(super) pts: Vec<[f64; 2]>,
    pub(super) s: Vec<f64>,
    /// Lap distance of `pts[0]`.
    pub(super) offset_m: f64,
    pub(super) length_m: f64,
    pub(super) closed: bool,
}

/// The vertex a closed lap's fit starts from, whichever vertex the trace starts at: the
/// one after its longest edge (0 for an open course).
pub(super) fn lap_start(course: &Course) -> usize {
    let p = &course.points;
    let n = p.len();
    if !course.closed {
        return 0;
    }
    let (i, _) = (0..n)
        .map(|i| (i, dist(p[i], p[(i + 1) % n])))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a course has points");
    (i + 1) % n
}

impl Work {
    pub(super) fn new(course: &Course) -> Self {
        let p = &course.points;
        let n = p.len();
        let (pts, offset_m) = if course.closed {
            // Cut in the middle of the longest edge: it lies on a straight.
            let j = lap_start(course);
            let i = (j + n - 1) % n;
            let mid = [0.5 * (p[i][0] + p[j][0]), 0.5 * (p[i][1] + p[j][1])];
            let along: f64 = (0..i).map(|k| dist(p[k], p[k + 1])).sum::<f64>() + dist(p[i], mid);
            let mut v = vec![mid];
            v.extend((0..n).map(|k| p[(j + k) % n]));
            v.push(mid);
            (v, along)
        } else {
            (p.clone(), 0.0)
        };
        let mut s = vec![0.0; pts.len()];
        for k in 1..pts.len() {
            s[k] = s[k - 1] + dist(pts[k - 1], pts[k]);
        }
        let length_m = *s.last().expect("non-empty");
        Self {
            pts,
            s,
            offset_m,
            length_m,
            closed: course.closed,
        }
    }

    pub(super) fn heading(&self, k: usize) -> f64 {
        bearing(self.pts[k], self.pts[k + 1])
    }

    /// The vertices `first..=last` of a turn and one more on either side, a dense trace's
    /// thinned to about 24 (what its clothoid and compound curves are fitted to), with
    /// the first and last index taken.
    pub(super) fn near_points(&self, first: usize, last: usize) -> (usize, usize, Vec<[f64; 2]>) {
        let (lo, hi) = (first.saturating_sub(1), (last + 1).min(self.pts.len() - 1));
        let stride = ((hi - lo + 1) / 24).max(1);
        let pts = self.pts[lo..=hi].iter().step_by(stride).copied().collect();
        (lo, hi, pts)
    }

    /// Mean edge length of vertices `lo..=hi`, metres (`None` for a single vertex).
    pub(super) fn mean_edge_m(&self, (lo, hi): (usize, usize)) -> Option<f64> {
        (hi > lo).then(|| (self.s[hi] - self.s[lo]) / (hi - lo) as f64)
    }

    /// Distance along the working polyline of the point nearest `q` on edges `lo..hi`.
    pub(super) fn project(&self, q: [f64; 2], lo: usize, hi: usize) -> f64 {
        let mut best = (f64::INFINITY, self.s[lo]);
        for k in lo..hi.min(self.pts.len() - 1) {
            let (a, b) = (self.pts[k], self.pts[k + 1]);
            let (p, t) = crate::course::nearest_on_segment(q, a, b);
            let d = dist(p, q);
            if d < best.0 {
                best = (d, self.s[k] + t * dist(a, b));
            }
        }
        best.1
    }
}

/// The noise to judge turns by, the vertices to find turns on, and whether the trace
/// was logged.
///
/// A hand trace (edges much longer than its noise) is taken at the user's noise and
/// thinned to edges of ten times that (at most 8 m) for finding turns: between closer
/// vertices the heading change is mostly noise (at 0.5 m of noise and 3 m edges, ±15°),
/// and such runs split one tight turn into several. The circles are still fitted
/// to every vertex. A dense trace — a logger's or a survey's points a metre or so
/// apart, or a logger's at any steady spacing — says more about its own noise than the
/// user can: each vertex's distance from the chord of its neighbours is noise plus a sagitta that is tiny at such
/// spacing, so a robust spread of those distances (MAD, scaled for Gaussian noise and
/// for the chord's own noise, `√1.5`) estimates σ. Such a trace is thinned to 5 m edges,
/// long enough for a 250 m bend to turn measurably from vertex to vertex.
///
/// `as_traced` takes the trace as that kind instead of judging it: a refit's fresh noise
/// makes the edges of a logger's trace at 5 m and 1 m of noise as uneven as a hand
/// trace's, and its refits were taken by hand while the trace was not.
pub(super) fn working_noise(
    pts: &[[f64; 2]],
    user_sigma: f64,
    as_traced: Option<TraceKind>,
) -> Working {
    let by_hand = as_traced.map_or_else(
        || {
            let mut edges: Vec<f64> = pts.windows(2).map(|p| dist(p[0], p[1])).collect();
            edges.sort_by(f64::total_cmp);
            let median_edge = edges[edges.len() / 2];
            (median_edge >= 4.0 * user_sigma && !evenly_spaced(&edges)) || pts.len() < 20
        },
        |kind| kind == TraceKind::Hand,
    );
    if by_hand {
        let thin_edge_m = (10.0 * user_sigma).min(8.0);
        return Working {
            sigma: user_sigma,
            keep: thin(pts, thin_edge_m),
            thin_edge_m,
            kind: TraceKind::Hand,
        };
    }
    let mut dev: Vec<f64> = pts
        .windows(3)
        .filter_map(|p| {
            let (dx, dy) = (p[2][0] - p[0][0], p[2][1] - p[0][1]);
            let l = dx.hypot(dy);
            (l > 0.0).then(|| (dx * (p[1][1] - p[0][1]) - dy * (p[1][0] - p[0][0])) / l)
        })
        .collect();
    dev.sort_by(f64::total_cmp);
    let med = dev[dev.len() / 2];
    let mut abs: Vec<f64> = dev.iter().map(|d| (d - med).abs()).collect();
    abs.sort_by(f64::total_cmp);
    let sigma = (1.4826 * abs[abs.len() / 2] / 1.5f64.sqrt()).clamp(0.005, user_sigma);
    let min_edge_m = 5.0f64.max(2.0 * sigma);
    // Whether it was logged shows at the thinned spacing: noise of the order of the
    // spacing makes a logger's raw edges as uneven as a hand trace's.
    let keep = thin(pts, min_edge_m);
    let logged = as_traced.map_or_else(
        || {
            let mut thinned: Vec<f64> = keep
                .windows(2)
                .map(|k| dist(pts[k[0]], pts[k[1]]))
                .collect();
            thinned.sort_by(f64::total_cmp);
            evenly_spaced(&thinned)
        },
        |kind| kind == TraceKind::Logged,
    );
    Working {
        sigma,
        keep,
        thin_edge_m: min_edge_m,
        kind: if logged {
            TraceKind::Logged
        } else {
            TraceKind::Dense
        },
    }
}

/// Whether sorted edge lengths are as even as a logger's: its vertices come at a steady
/// spacing, a hand trace's are metres apart in the turns and hundreds on the straights
/// (the F1 traces: the 90th percentile edge is 4–19 times the 10th).
pub(super) fn evenly_spaced(sorted_edges: &[f64]) -> bool {
    let n = sorted_edges.len();
    n >= 10 && sorted_edges[n * 9 / 10] < 3.0 * sorted_edges[n / 10]
}

/// How [`working_noise`] takes a trace.
pub(super) struct Working {
    /// The noise to judge turns by, metres.
    pub(super) sigma: f64,
    /// The vertices kept for finding turns ([`thin`]).
    pub(super) keep: Vec<usize>,
    /// The shortest edge [`thin`] kept, metres.
    pub(super) thin_edge_m: f64,
    /// How the trace was taken.
    pub(super) kind: TraceKind,
}

/// How a trace was taken, as [`working_noise`] judges it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum TraceKind {
    /// By hand: vertices metres apart in turns, its noise the user's.
    Hand,
    /// Dense but unevenly spaced: its noise measured from the trace.
    Dense,
    /// Dense and evenly spaced, as a logger spaces them: its noise measured too.
    Logged,
}

impl TraceKind {
    /// Whether the trace was logged.
    pub(super) fn logged(self) -> bool {
        self == Self::Logged
    }

    /// Whether its noise was measured from the trace, not taken from the user.
    pub(super) fn measured(self) -> bool {
        self != Self::Hand
    }
}

/// Indices of a thinned polyline: vertices kept so that no kept edge is shorter than
/// `min_edge_m` (ends always kept).
pub(super) fn thin(pts: &[[f64; 2]], min_edge_m: f64) -> Vec<usize> {
    let mut keep = vec![0];
    for k in 1..pts.len() - 1 {
        if dist(pts[*keep.last().expect("non-empty")], pts[k]) >= min_edge_m {
            keep.push(k);
        }
    }
    keep.push(pts.len() - 1);
    keep
}

/// A logged trace keeps a vertex for finding turns where it lies this many noise
/// deviations off the chord ([`simplify`]): one vertex of a straight in 16 000 scatters
/// that far from the line, so a straight keeps its ends and now and then one of its
/// noise's extremes. On 300 synthetic laps logged at 5 m (`fit-accuracy --courses 100
/// --logged-spacing-m 5`, seeds 7, 11, 13) at 0.5 / 1 / 2 m of noise, 3 deviations (one
/// in 370) left 15 / 29 / 192 phantom turns against 8 / 10 / 65 at 4, and a median
/// mileage error higher by 0.8–1.3 points at 0.5 m; 5 left as many phantoms as 4 but
/// found 0.4–1.6 points fewer turns at 2 m.
pub(super) const LOGGED_SIMPLIFY_SIGMAS: f64 = 4.0;

/// The Ramer–Douglas–Peucker simplification of `pts` to `eps_m`: the ends, and
/// recursively the vertex farthest from the chord of each stretch while it lies more
/// than `eps_m` off it. Each kept vertex comes with its *anchor*, where the chords to it
/// end: an end is its own anchor, any other kept vertex is anchored at its foot on the
/// line through it and its two neighbours either side. A kept vertex is where the line
/// bends or one of the noise's extremes, and a chord from an extreme tilts: its
/// neighbours then come out past `eps_m`, and each one kept tilts the next chord. On a
/// straight logged at 5 m with 0.5 m of noise that chain kept vertex pairs 10 m apart
/// whose chords zigzagged by ±13°, and each pair became two phantom turns. From the
/// anchor, on the line its neighbourhood runs along, the chord does not tilt. Over 300
/// synthetic laps logged at 5 m (seeds 7, 11, 13) at 0.5 / 1 / 2 m of noise, anchoring
/// cut the phantom turns from 69 / 56 / 226 to 8 / 10 / 65 and the median mileage
/// error from 5.23–5.73 % to 3.77–5.15 % at 0.5 m (held out, seeds 17, 19, 23: 54 / 79 /
/// 214 → 3 / 21 / 63 phantoms, the median error within ±0.7 points at 0.5 m). Lines
/// through one or three neighbours either side did worse at 0.5 m (4.9–5.5 %, 4.6–5.5 %).
pub(super) fn simplify(pts: &[[f64; 2]], eps_m: f64) -> Vec<(usize, [f64; 2])> {
    let n = pts.len();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut anchor = pts.to_vec();
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (far, d) = (i + 1..j)
            .map(|k| {
                let (p, _) = crate::course::nearest_on_segment(pts[k], anchor[i], anchor[j]);
                (k, dist(p, pts[k]))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("a vertex between");
        if d > eps_m {
            keep[far] = true;
            let around = &pts[far.saturating_sub(2).max(i)..=(far + 2).min(j)];
            if let Some(l) = fit_line(around) {
                anchor[far] = l.line.foot(pts[far]);
            }
            stack.push((i, far));
            stack.push((far, j));
        }
    }
    (0..n)
        .filter(|&k| keep[k])
        .map(|k| (k, anchor[k]))
        .collect()
}

/// The tightest turn a logged trace's moving average must keep sharp, metres: the
/// tightest arc of the synthetic laps and of Eco-marathon street corners.
pub const LOGGED_SMOOTH_RADIUS_M: f64 = 12.0;

/// A logged trace's vertices averaged over a window of `L = (24·R·σ·√s)^(2/5)` metres
/// (`s` the spacing, `R` = [`LOGGED_SMOOTH_RADIUS_M`]; the odd number of vertices
/// nearest `L/s`, at most 21), and the noise left, `σ/√(vertices)`. On a turn of radius
/// R the average moves inward by `L²/(24R)`, and the noise it leaves is `σ·√(s/L)`: the
/// window sets the two equal. At a vertex a metre it averages 3 vertices at 0.1 m of
/// noise and 5 at 0.5 and 1 m; at 5 m spacing, none at 0.1 and 0.5 m and 3 at 1 m (a
/// 15 m window at 0.1 m cost those laps a point of recall and more than doubled their
/// mileage error). Only turns are found on it; lines and circles are fitted to the trace
/// itself.
pub(super) fn smooth_for_turns(pts: &[[f64; 2]], sigma: f64) -> (Vec<[f64; 2]>, f64) {
    // Noise lengthens every edge: E|e|² = s² + 4σ² (both ends move, σ per coordinate).
    let edges: Vec<f64> = pts.windows(2).map(|p| dist(p[0], p[1])).collect();
    let mut sorted = edges.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let mean_square = edges.iter().map(|e| e * e).sum::<f64>() / edges.len() as f64;
    let spacing = (mean_square - 4.0 * sigma * sigma)
        .max(0.25 * median * median)
        .sqrt();
    let window_m = (24.0 * LOGGED_SMOOTH_RADIUS_M * sigma * spacing.sqrt()).powf(0.4);
    let h = ((window_m / spacing - 1.0) / 2.0).round().clamp(0.0, 10.0) as usize;
    if h == 0 {
        return (pts.to_vec(), sigma);
    }
    let n = pts.len();
    let mut sum = vec![[0.0f64; 2]; n + 1];
    for (i, p) in pts.iter().enumerate() {
        sum[i + 1] = [sum[i][0] + p[0], sum[i][1] + p[1]];
    }
    let smoothed = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h).min(n - 1));
            let k = (b - a + 1) as f64;
            [
                (sum[b + 1][0] - sum[a][0]) / k,
                (sum[b + 1][1] - sum[a][1]) / k,
            ]
        })
        .collect();
    (smoothed, sigma / ((2 * h + 1) as f64).sqrt())
}
