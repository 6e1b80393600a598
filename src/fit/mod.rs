//! Fitting a course: straights and circular arcs, with each arc's radius, length and
//! the uncertainty a traced map allows.
//!
//! 1. **Working polyline.** A hand trace is thinned for finding turns to edges of ten
//!    times its noise (at most 8 m), where one vertex's heading change stops being mostly
//!    noise; arcs are still fitted to every vertex. A dense trace — points closer than
//!    four noise deviations, or spaced as evenly as a logger spaces them — estimates its
//!    own noise from the scatter of its vertices about their neighbours' chords and is
//!    thinned to 5 m edges (`working_noise`). An evenly spaced (logged) one is then
//!    averaged over a window that balances the noise left against how far the average
//!    cuts a 12 m turn (`smooth_for_turns`) and simplified as a person traces a map:
//!    Ramer–Douglas–Peucker to four deviations of the noise left, so its straights keep
//!    a handful of vertices and its curves one every √(8Rε) metres or so (`simplify`).
//!    Turns are found on that; lines and circles are fitted to the trace itself.
//! 2. **Turns.** At every vertex, the heading change. Windows of up to 13 vertices whose
//!    total change exceeds `threshold_sigmas` noise deviations of their two end edges
//!    (a vertex's own window; half a deviation fewer for two or three, and one more
//!    than that for wider windows: [`WINDOW_RELIEF_SIGMAS`]), and which do not span a
//!    straight drawn as one long chord, seed turns; runs of seeds of one sign grow
//!    over neighbours that turn alike, bridge a vertex or two that noise flipped (even
//!    when they formed a short opposite run that undoes less than half the turn), and
//!    never chain or bridge across a straight drawn as one long chord, nor over a
//!    vertex that turns far short of its neighbours' curvature (a straight drawn as two
//!    chords, which splits the run); a sign change
//!    starts a new turn, so chicanes split (`find_runs`). On a hand trace, a chicane
//!    whose halves' heading changes cancel, which the windows miss (or see one half
//!    of), is found by the offset between the straights on either side of it
//!    (`find_chicanes`). Turns whose total
//!    heading change is below `min_turn_deg` stay in the straights. A closed lap is cut
//!    in the middle of its longest edge, so a turn across the start/finish line stays
//!    one turn.
//! 3. **Lines.** Each straight gets a total-least-squares line through its vertices;
//!    one drawn as a single chord, or whose vertices bunch at one end of it, also
//!    through the end vertices of the turns on either side (which lie on the turns, up
//!    to a vertex spacing past their tangent points: such a chord's tangency is weighted
//!    down by their likely offset, `CHORD_END_OFFSET`). A line's normal faces a turn
//!    by the direction of travel and the turn's sign.
//! 4. **Arcs.** Each turn gets a geometric circle fit (Taubin start, else one from the
//!    turn's path length over its heading change) through every original vertex in its
//!    span, held tangent to the straights on either side
//!    ([`circle::geometric`]), each tangency weighted by the inverse variance of its
//!    line's offset where the arc meets it (a line of few vertices extrapolated far to
//!    the turn is a weak constraint, and one whose vertices scatter more than the noise
//!    is weaker by as much). Where no circle of a road's radius fits (vertices bunched
//!    closer than the noise shows curvature), the circle tangent to both lines through
//!    their centroid stands in ([`circle::tangent_through`]); where even that fails (a
//!    turn of one vertex where both its lines meet, chords through it), a stand-in
//!    radius, centred tangent to both lines on their corner, whose standard error is
//!    the radius itself (`Circle::unfitted`). On a hand trace a fitted circle its
//!    vertices do not hold (standard error at least the radius) that is tighter than
//!    any three consecutive vertices of the turn draw gives way to such a stand-in at
//!    the drawn radius (`drawn_radius`): a bend of one vertex near its lines' corner
//!    otherwise fits a circle of a few metres. A vertex at the turn's
//!    edge that sits far off the circle belongs to the straight and is dropped. A turn
//!    that two circles explain significantly better than one (a χ² test on the fall in
//!    residuals, every vertex of the turn counted) is split, and each part may split
//!    once more (`split_turn`):
//!    compound turns of two or three radii, and turns the trace merged across a short
//!    straight. A turn that test leaves whole is also fitted as one compound curve
//!    between its lines ([`twoarc`]) against the plain arc tangent to both, a χ² test
//!    with two degrees of freedom, which sees compounds drawn as three or four vertices
//!    an arc (`pair_split`). A turn split in two is then refitted as one compound
//!    curve: two arcs tangent to each other where they meet and each to its own line,
//!    three parameters in all ([`twoarc`]), kept when it fits as well as the noise
//!    allows (`join_pairs`). A turn of many vertices is searched on about 16 of its points
//!    (each part then refitted to all of its own; on a hand trace, where only turns merged
//!    into one run have so many, each part is then split again on all of its own, so a
//!    compound in such a run keeps its resolution: `split_sampled`), and only when one
//!    circle misses by more than the noise allows, and not when clothoid transitions
//!    passed their test and fit within the noise; where they passed but miss by more (a
//!    corner that tightens), on about 32. The
//!    radius's standard error comes from the fit's covariance, scaled by the larger of
//!    the arc's own scatter and the lap's pooled residual noise, plus
//!    the variance of the choices the trace cannot settle: whether to split (and
//!    where), whether the turn has transitions — each alternative's radius weighted by
//!    its plausibility, as in Bayesian model averaging. The standard error is then
//!    raised to the spread of the radius over refits of the trace with fresh noise (of
//!    the lap's pooled residual, at most [`REFIT_NOISE_MAX_RATIO`] times the noise a
//!    dense trace shows), where that is larger ([`bootstrap`]); refits of the trace the
//!    fit says was drawn (its arcs' vertices on their circles) are kept for the mileage
//!    interval. Which vertices an arc gets, and whether its
//!    turn splits, hang on a vertex or two, and the analytic error holds them fixed
//!    (traces of more than [`BOOTSTRAP_MAX_VERTICES`] are not refitted).
//! 5. **Extents.** An arc runs between its tangent points on the neighbouring lines
//!    (where it heads along a line whose few vertices put its centre beyond it,
//!    `arc_end_at`; or the middle of the edge to a neighbouring arc); straights fill the
//!    rest, so the segments' lengths add up to the course length exactly. On a hand
//!    trace a turn's arcs are then shortened, about their middles, until together they
//!    turn (length over radius) no further than the turn's lines deflect
//!    (`clip_to_deflection`).
//!    An arc left under a metre long or turning under half `min_turn_deg`, or on a hand
//!    trace (on any trace, with straights on either side) under `min_turn_deg` with a
//!    radius its vertices do not hold (standard error at least the radius), joins the
//!    straights (`merge_degenerate`). A straight turns by
//!    the change of heading from where the curve before it ends to where the one after
//!    it begins (`turn_straights`).
//!
//! 6. **Transitions.** A turn of 20–170° between two lines is also fitted as straight →
//!    clothoid → arc → clothoid → straight (symmetric clothoids of length L, the lines
//!    fixed; [`transition`]); the clothoids are kept when they lower the residual sum of
//!    squares by more than `ln n` noise variances, and then take precedence over a
//!    compound split unless two circles fit four times better (on a dense trace,
//!    outright). Each clothoid becomes a [`SegmentKind::Transition`] whose `radius_m`
//!    is the radius it reaches.
//!
//! Hairpins (≥ 170°, near-parallel lines) are not given transitions.

pub mod bootstrap;
pub mod circle;
pub mod sbend;
pub mod transition;
pub mod twoarc;

use crate::course::{dist, Course};
use circle::{geometric, taubin, Line};
use std::borrow::Cow;
use std::f64::consts::PI;

/// How to fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Standard deviation of the trace's position noise, metres (hand traces: 0.5–2 m).
    pub noise_m: f64,
    /// Turns with a smaller total heading change stay part of the straight, degrees.
    pub min_turn_deg: f64,
    /// A vertex turns when its heading change exceeds this many noise deviations of its
    /// edges (a window of two or three vertices, of its end edges, needs
    /// [`WINDOW_RELIEF_SIGMAS`] fewer).
    pub threshold_sigmas: f64,
    /// Refits of the trace with fresh noise behind each radius's standard error
    /// ([`bootstrap`]), and a quarter of the mileage interval's
    /// ([`bootstrap::INTERVAL_REPLICATES_PER_REFIT`]); below 2, the standard error is the
    /// analytic one alone and there is no interval from refits.
    pub bootstrap_replicates: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            noise_m: 1.0,
            min_turn_deg: 10.0,
            threshold_sigmas: 3.0,
            bootstrap_replicates: bootstrap::REPLICATES,
        }
    }
}

/// What a segment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentKind {
    /// No turning to speak of.
    Straight,
    /// A circular arc.
    Arc,
    /// A clothoid between a straight and an arc: curvature linear from 0 to 1/`radius_m`
    /// (or back).
    Transition,
}

/// Which way a segment turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Counter-clockwise.
    Left,
    /// Clockwise.
    Right,
}

/// One piece of the fitted course.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Position in the lap, from 0.
    pub index: usize,
    /// Straight or arc.
    pub kind: SegmentKind,
    /// Which way it turns (straights take the sign of their turn, mostly small).
    pub direction: Direction,
    /// Fitted radius (arcs; for a transition, the radius it reaches), metres.
    pub radius_m: Option<f64>,
    /// Standard error of the radius (arcs), metres.
    pub radius_se_m: Option<f64>,
    /// Circle centre (arcs), metres in the course frame.
    pub centre: Option<[f64; 2]>,
    /// Length along the course, metres.
    pub length_m: f64,
    /// Signed heading change over the segment, radians (positive: left): an arc's or
    /// transition's as fitted; a straight's from where the curve before it ends to where
    /// the one after it begins, within a half turn either way, so that a lap's segments
    /// turn through its whole turn, less any kink where two curves meet. That is near 0
    /// where the arcs either side meet the straight tangent, and large where they point
    /// apart: arcs that turn further than the trace (or less), a missed turn.
    pub turn_rad: f64,
    /// Start, distance along the lap from its first vertex, metres, in `[0, length)`.
    pub start_m: f64,
    /// End, `start_m + length_m` (may pass the lap length for a segment across the line).
    pub end_m: f64,
    /// RMS distance of the segment's vertices from its line or circle, metres.
    pub rms_m: f64,
}

impl Segment {
    /// Whether its vertices hold its radius: a standard error under the radius (false
    /// for a straight, and for an arc with no standard error).
    pub fn holds_radius(&self) -> bool {
        self.radius_se_m
            .zip(self.radius_m)
            .is_some_and(|(se, r)| se < r)
    }
}

/// A fitted course.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedCourse {
    /// Course length, metres.
    pub length_m: f64,
    /// Whether it is a closed lap.
    pub closed: bool,
    /// The segments in driving order, starting at the lap's first vertex.
    pub segments: Vec<Segment>,
    /// The pooled residual noise of all fits, metres.
    pub noise_m: f64,
    /// The refits behind the mileage interval: of the trace as fitted, with fresh noise
    /// ([`bootstrap::as_fitted`]), or of the trace itself where the fit leaves more than
    /// that noise (a smooth survey; see [`fit`]). Their own `replicates` are empty. Empty
    /// when the trace was not refitted.
    pub replicates: Vec<FittedCourse>,
}

/// The working polyline: open, with cumulative distances and a map back to the
/// original vertices and the lap's distance origin.
struct Work {
    pts: Vec<[f64; 2]>,
    s: Vec<f64>,
    /// Lap distance of `pts[0]`.
    offset_m: f64,
    length_m: f64,
    closed: bool,
}

/// The vertex a closed lap's fit starts from, whichever vertex the trace starts at: the
/// one after its longest edge (0 for an open course).
fn lap_start(course: &Course) -> usize {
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
    fn new(course: &Course) -> Self {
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

    fn heading(&self, k: usize) -> f64 {
        bearing(self.pts[k], self.pts[k + 1])
    }

    /// The vertices `first..=last` of a turn and one more on either side, a dense trace's
    /// thinned to about 24 (what its clothoid and compound curves are fitted to), with
    /// the first and last index taken.
    fn near_points(&self, first: usize, last: usize) -> (usize, usize, Vec<[f64; 2]>) {
        let (lo, hi) = (first.saturating_sub(1), (last + 1).min(self.pts.len() - 1));
        let stride = ((hi - lo + 1) / 24).max(1);
        let pts = self.pts[lo..=hi].iter().step_by(stride).copied().collect();
        (lo, hi, pts)
    }

    /// Mean edge length of vertices `lo..=hi`, metres (`None` for a single vertex).
    fn mean_edge_m(&self, (lo, hi): (usize, usize)) -> Option<f64> {
        (hi > lo).then(|| (self.s[hi] - self.s[lo]) / (hi - lo) as f64)
    }

    /// Distance along the working polyline of the point nearest `q` on edges `lo..hi`.
    fn project(&self, q: [f64; 2], lo: usize, hi: usize) -> f64 {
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

/// The direction from `a` to `b`, radians anticlockwise from +x.
fn bearing(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[1] - a[1]).atan2(b[0] - a[0])
}

/// The way a segment turning `turn_rad` turns (left for none).
fn direction_of(turn_rad: f64) -> Direction {
    if turn_rad >= 0.0 {
        Direction::Left
    } else {
        Direction::Right
    }
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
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
fn working_noise(pts: &[[f64; 2]], user_sigma: f64, as_traced: Option<TraceKind>) -> Working {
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
fn evenly_spaced(sorted_edges: &[f64]) -> bool {
    let n = sorted_edges.len();
    n >= 10 && sorted_edges[n * 9 / 10] < 3.0 * sorted_edges[n / 10]
}

/// How [`working_noise`] takes a trace.
struct Working {
    /// The noise to judge turns by, metres.
    sigma: f64,
    /// The vertices kept for finding turns ([`thin`]).
    keep: Vec<usize>,
    /// The shortest edge [`thin`] kept, metres.
    thin_edge_m: f64,
    /// How the trace was taken.
    kind: TraceKind,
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
    fn logged(self) -> bool {
        self == Self::Logged
    }

    /// Whether its noise was measured from the trace, not taken from the user.
    fn measured(self) -> bool {
        self != Self::Hand
    }
}

/// Indices of a thinned polyline: vertices kept so that no kept edge is shorter than
/// `min_edge_m` (ends always kept).
fn thin(pts: &[[f64; 2]], min_edge_m: f64) -> Vec<usize> {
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
const LOGGED_SIMPLIFY_SIGMAS: f64 = 4.0;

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
fn simplify(pts: &[[f64; 2]], eps_m: f64) -> Vec<(usize, [f64; 2])> {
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
fn smooth_for_turns(pts: &[[f64; 2]], sigma: f64) -> (Vec<[f64; 2]>, f64) {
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

/// A turn found on the working polyline: kept-vertex positions `first..=last`.
#[derive(Clone, Copy, Debug)]
struct Run {
    first: usize,
    last: usize,
    sign: f64,
    turn: f64,
}

impl Run {
    /// The turn as a compound pair to fit to `points` between its `entry` and `exit` lines.
    fn pair<'a>(&self, points: &'a [[f64; 2]], entry: Line, exit: Line) -> twoarc::Pair<'a> {
        twoarc::Pair {
            points,
            entry,
            exit,
            sign: self.sign,
            turn_hint: self.turn,
        }
    }
}

/// Traces with more vertices than this keep the analytic standard error: 32 refits of a
/// 10 000-vertex trace take about 0.2 s, against the 20 ms the whole ingest → fit →
/// weights chain is given for it. On logged synthetic laps (a vertex every 1 or 5 m) the
/// analytic error alone held the true radius 75–88 % of the time, and with the refits
/// 96–100 %.
pub const BOOTSTRAP_MAX_VERTICES: usize = 5000;

/// The refits' noise is the lap's pooled residual, but at most this many times the
/// noise a dense trace shows about its neighbours' chords (`working_noise`). Beyond
/// that the residual is the curve's own departure from circles and clothoids, the same
/// in every tracing, and noise of its size breaks real turns apart: Shell's Silesia
/// survey shows 0.005 m and leaves 0.46 m, and at 0.46 m 7 of its 32 refits cut a
/// turn into a "straight" and a 2–8 m arc, and its mileage interval ran 0.00–13 MPG
/// around 0.26. On logged synthetic laps the pooled residual is 1.1 times the measured
/// noise at the median and 4.6–12 times at the 90th percentile; capping it at 3 or 10
/// times left their coverage within a point, and capping it at 1 cost 3–8 points.
pub const REFIT_NOISE_MAX_RATIO: f64 = 3.0;

/// Fits straights and arcs to a course.
///
/// Each arc's standard error is the larger of the fit's own (analytic) one and the
/// spread of its radius over [`FitOptions::bootstrap_replicates`] refits of the trace
/// with fresh noise of the lap's pooled size, at most [`REFIT_NOISE_MAX_RATIO`] times
/// the noise a dense trace shows ([`bootstrap`]): the analytic error holds
/// the segmentation fixed, and which vertices an arc gets, and whether its turn splits,
/// hang on a vertex or two. Four times as many refits of the trace the fit says was drawn
/// ([`bootstrap::as_fitted`]: each arc's vertices moved onto its circle), with noise of
/// the same size, are kept in [`FittedCourse::replicates`], whose losses the mileage
/// interval reads ([`bootstrap::INTERVAL_REPLICATES_PER_REFIT`]): the loss goes as a
/// high power of the curvature, and fresh noise on a
/// trace that carries its own, √2 times the noise in all, makes kinks the fit of the
/// trace does not (12 of 32 refits of Monaco had an arc of 2–6 m radius; the one with a
/// 2 m arc lost 181 MPG where the fit loses 3.1). The radius's spread still comes from
/// refits of the trace itself: those of the fitted trace lose the trace's departures
/// from the model, and held the true radius 92–95 % of the time where these hold it
/// 94–96 %.
/// Where the fit leaves more than the refits' noise (a smooth survey, whose refits'
/// noise is capped), the fitted circles depart from the trace by many noise deviations
/// and step where they meet: the refits of the trace itself serve for both (projected,
/// Silesia's survey gave one refit in 32 an arc of 14.6 m; its tightest is 22 m).
/// Both sets' noise is seeded from the course and drawn
/// round the lap from the vertex its fit starts at, so a fit is reproducible, and a
/// closed lap traced from another vertex gets the same one, intervals included. A trace of more than [`BOOTSTRAP_MAX_VERTICES`] keeps the analytic
/// error and has no refits.
pub fn fit(course: &Course, options: &FitOptions) -> FittedCourse {
    let (mut fitted, measured_noise_m, kind) = fit_measured(course, options, None);
    if course.points.len() > BOOTSTRAP_MAX_VERTICES || options.bootstrap_replicates < 2 {
        return fitted;
    }
    let (seed, start) = refit_seed(course);
    let noise_m = match measured_noise_m {
        Some(sigma) => fitted.noise_m.min(REFIT_NOISE_MAX_RATIO * sigma),
        None => fitted.noise_m,
    };
    let refit = |trace: &Course, replicates: usize| {
        bootstrap::refits(trace, options, kind, noise_m, replicates, seed, start)
    };
    let of_trace = refit(course, options.bootstrap_replicates);
    let sd = bootstrap::radius_sd(&fitted, &of_trace);
    // The mileage interval's refits start from the trace the fit says was drawn: the
    // loss goes as a high power of the curvature, and noise added to a trace that
    // already carries its own makes kinks of 2–6 m radius the fit never reports. Not
    // where the fit leaves more than the noise refitted with (a smooth survey): there
    // the circles depart from the trace by many noise deviations, and where two of them
    // meet, or meet a straight, the fitted trace steps.
    let drawn = if fitted.noise_m <= noise_m {
        refit(
            &bootstrap::as_fitted(course, &fitted),
            bootstrap::INTERVAL_REPLICATES_PER_REFIT * options.bootstrap_replicates,
        )
    } else {
        of_trace
    };
    for (seg, sd) in fitted.segments.iter_mut().zip(sd) {
        if let Some(sd) = sd {
            seg.radius_se_m = Some(seg.radius_se_m.map_or(sd, |se| se.max(sd)));
        }
    }
    fitted.replicates = drawn;
    fitted
}

/// The refits' seed, and the vertex their noise starts at: the lap's, from its fit's own
/// start, so the same closed lap traced from another vertex gets the same refits.
fn refit_seed(course: &Course) -> (u64, usize) {
    let start = lap_start(course);
    let (before, from) = course.points.split_at(start);
    let seed = from
        .iter()
        .chain(before)
        .fold(course.points.len() as u64, |h, p| {
            (h.rotate_left(5) ^ p[0].to_bits() ^ p[1].to_bits().rotate_left(32))
                .wrapping_mul(0x100_0000_01B3)
        });
    (seed, start)
}

/// One fit, its standard errors the analytic ones; the trace taken as `as_traced`, or
/// as [`working_noise`] judges it.
fn fit_once(course: &Course, options: &FitOptions, as_traced: Option<TraceKind>) -> FittedCourse {
    fit_measured(course, options, as_traced).0
}

/// [`fit_once`], the noise a dense trace showed (`None` for a hand trace, whose noise
/// is the user's, not measurable from vertices metres apart), and how it was taken.
fn fit_measured(
    course: &Course,
    options: &FitOptions,
    as_traced: Option<TraceKind>,
) -> (FittedCourse, Option<f64>, TraceKind) {
    let w = Work::new(course);
    let Working {
        sigma,
        keep,
        thin_edge_m,
        kind,
    } = working_noise(&w.pts, options.noise_m.max(1e-3), as_traced);
    let (logged, measured) = (kind.logged(), kind.measured());
    // A logged trace's vertices a metre or two apart each carry the full noise: find its
    // turns on a moving average. Its straights would still keep a vertex every few
    // metres, each a chance for noise to pass the turn test: simplify it as a person
    // traces a map, keeping a vertex only where the line leaves the chord by more than
    // LOGGED_SIMPLIFY_SIGMAS deviations of the noise left (a curve of radius R keeps one
    // every √(8Rε) metres). A hand trace keeps its own vertices: its turns' vertices are
    // a few metres apart, and simplifying them lost a turn in sixteen.
    let (turn_pts, sigma_turn, keep) = if logged {
        let (smoothed, sigma_left) = smooth_for_turns(&w.pts, sigma);
        let thinned: Vec<[f64; 2]> = keep.iter().map(|&i| smoothed[i]).collect();
        let kept = simplify(&thinned, LOGGED_SIMPLIFY_SIGMAS * sigma_left)
            .into_iter()
            .map(|(i, _)| keep[i])
            .collect();
        (Cow::Owned(smoothed), sigma_left, kept)
    } else {
        (Cow::Borrowed(&w.pts[..]), sigma, keep)
    };
    let kp = |i: usize| turn_pts[keep[i]];
    let m = keep.len();
    let theta = heading_changes(m, &kp);
    let edge_len = |i: usize| dist(kp(i), kp(i + 1));
    // A logged trace's simplified vertices keep its gentle bends' (there the cap raised
    // the mileage error of synthetic logged laps at 0.1 m of noise from 2.4 % to 3.1 %).
    let max_bend_m = if logged {
        f64::INFINITY
    } else {
        MAX_BEND_RADIUS_M
    };
    let mut runs = find_runs(&theta, &edge_len, sigma_turn, max_bend_m, options);
    if !logged {
        // A logged trace's moving average spreads every turn's ends over its neighbours:
        // there a vertex that turns little is still the turn's (trimming them on logged
        // laps at a vertex a metre raised the mileage error from 5.8 % to 6.4 % at 0.5 m
        // of noise).
        trim_flat_ends(&mut runs, &theta, &edge_len, sigma_turn, options);
    }
    if !measured {
        find_chicanes(&mut runs, &theta, &kp, &edge_len, sigma_turn, options);
    }

    // Straights between runs: kept-vertex ranges, then lines through every original
    // vertex between the turns. Each turn's own vertices, `ends[k]`, are those from its
    // first to its last kept vertex, and those of a bunched straight next to it (below).
    let mut ends: Vec<(usize, usize)> =
        runs.iter().map(|r| (keep[r.first], keep[r.last])).collect();
    let mut lines: Vec<Option<StraightFit>> = Vec::with_capacity(runs.len() + 1);
    // Of each line that is a chord through its turns' end vertices, its own vertices (a
    // chicane's inflection lies among them).
    let mut chords: Vec<Option<Vec<usize>>> = Vec::with_capacity(runs.len() + 1);
    for k in 0..=runs.len() {
        if w.closed && k == runs.len() && k > 0 {
            // The straight across the cut of a closed lap was fitted whole at k = 0.
            lines.push(lines[0]);
            chords.push(chords[0].clone());
            break;
        }
        let lo = if k == 0 { 0 } else { ends[k - 1].1 + 1 };
        let hi = if k == runs.len() {
            w.pts.len() - 1
        } else {
            ends[k].0.saturating_sub(1)
        };
        // The straight's vertices in the order of travel.
        let mut idx: Vec<usize> = (lo..=hi).collect();
        let across_cut = w.closed && !runs.is_empty() && k == 0;
        if across_cut {
            // The straight across the cut is one straight: fit it from both sides. The
            // cut's point closes and opens the working polyline: count it once, or a
            // straight drawn as the one cut edge gets a line through a single point.
            let mut tail: Vec<usize> = (ends[runs.len() - 1].1 + 1..w.pts.len()).collect();
            let last = w.pts.len() - 1;
            if !idx.is_empty() && tail.last() == Some(&last) && dist(w.pts[0], w.pts[last]) < 1e-9 {
                tail.pop();
            }
            tail.extend(idx);
            idx = tail;
        }
        // The turns before and after it.
        let before = (k > 0 || across_cut).then(|| (k + runs.len() - 1) % runs.len());
        let after = (k < runs.len()).then_some(k);
        // On a hand trace, a straight's vertices within the thinning edge of a turn's end
        // vertex are that turn's: thinning passed over them, and they lie on the turn.
        // A 15 m corner drawn as five vertices in 10 m kept one of them for its run; the
        // four others were its straights' (two each), which put both lines through the
        // corner, and no circle tangent to them fitted it (the turn came out 103 m,
        // turning 84° for 65°). Taking them from a straight of its own vertices too (not
        // only from one bunched at the corner) lowered the median mileage error over
        // 1 200 synthetic laps from 5.58 / 8.17 / 13.70 % to 5.49 / 7.26 / 13.01 % at
        // 0.5 / 1 / 2 m of noise, and the phantom turns from 63 / 106 / 260 to
        // 57 / 88 / 219.
        if !logged && !runs.is_empty() {
            let near = |i: usize, end: usize| dist(w.pts[i], w.pts[end]) < thin_edge_m;
            if let Some(b) = before {
                while idx
                    .first()
                    .is_some_and(|&i| i == ends[b].1 + 1 && near(i, ends[b].1))
                {
                    ends[b].1 = idx.remove(0);
                }
            }
            if let Some(a) = after {
                while let Some(&i) = idx
                    .last()
                    .filter(|&&i| i + 1 == ends[a].0 && near(i, ends[a].0))
                {
                    ends[a].0 = i;
                    idx.pop();
                }
            }
        }
        // A straight drawn as one edge (or one vertex between two long edges), or whose
        // own vertices lie within the thinning edge of each other, bunched at one end of
        // its chord: its line runs through the turns' end vertices too. Two vertices 5 m
        // apart at 2 m of noise leave its direction ±30° uncertain, where the chord of
        // 120 m to the other turn fixes it. (Vertices farther apart keep their own line: a
        // turn's end vertex, off the line by a clothoid's offset, would tilt it.)
        let span = |p: &[[f64; 2]]| {
            p.iter()
                .flat_map(|a| p.iter().map(move |b| dist(*a, *b)))
                .fold(0.0f64, f64::max)
        };
        let mut pts: Vec<[f64; 2]> = idx.iter().map(|&i| w.pts[i]).collect();
        let bunched = pts.len() < 2 || (!logged && pts.len() <= 8 && span(&pts) < thin_edge_m);
        let chord = bunched && !runs.is_empty();
        chords.push(chord.then(|| idx.clone()));
        if chord {
            if let Some(b) = before {
                pts.push(w.pts[ends[b].1]);
            }
            if let Some(a) = after {
                pts.push(w.pts[ends[a].0]);
            }
        }
        let mut line = fit_line(&pts);
        if chord && !logged {
            if let Some(l) = line.as_mut() {
                l.end_var_m2 = chord_end_var_m2(&w, &runs, &ends, before, after, thin_edge_m);
            }
        }
        lines.push(line);
    }

    // Arcs.
    let mut arcs: Vec<ArcFit> = Vec::new();
    let mut sq = 0.0;
    let mut dof = 0usize;
    for l in lines.iter().flatten() {
        sq += l.rss;
        dof += l.count.saturating_sub(2);
    }
    for (k, run) in runs.iter().enumerate() {
        let range = ends[k].0..=ends[k].1;
        let full_pts: Vec<[f64; 2]> = w.pts[range.clone()].to_vec();
        let mut pts = full_pts.clone();
        let mut lo_idx = *range.start();
        let (p_in, p_out) = (pts[0], pts[pts.len() - 1]);
        let (t_in, t_out) = travel(&w, &keep, run);
        let entry = lines[k].map(|f| {
            f.towards_centre(t_in, run.sign)
                .weighted(f.weight_at(p_in, sigma))
        });
        let exit = lines[k + 1].map(|f| {
            f.towards_centre(t_out, run.sign)
                .weighted(f.weight_at(p_out, sigma))
        });
        let tangents: Vec<Line> = entry.iter().chain(exit.iter()).copied().collect();
        // The fit starts from Taubin's circle, else from the turn's path; should the
        // Taubin start's fit fail, the path's is tried too.
        let taubin_start = taubin(&pts).filter(|g| g.1.is_finite() && g.1 < 1e5);
        let path = || path_guess(&pts, run, &w, &keep);
        let guess = taubin_start.unwrap_or_else(path);
        // Of the fits from three starts (Taubin's, the path's, the circle tangent to both
        // lines through the points' centroid), the one of least misfit: four vertices of
        // a 15 m corner turning 60°, zigzagging by the noise, gave Taubin's circle 3 m,
        // and the fit from there stayed a 3.2 m circle 1.9 m rms off them (at 0.5 m of
        // noise), which turned the lap the wrong way by 66°; the fit from the path found
        // 12.7 m.
        let inside = |c: &circle::Circle| inside_its_lines(c, &tangents, sigma);
        let through_centroid = || match tangents[..] {
            [en, ex] => circle::tangent_through(&en, &ex, circle::centroid(&pts)),
            _ => None,
        };
        let cost = |c: &circle::Circle| circle::misfit(&pts, &tangents, c.centre, c.radius_m);
        let mut circle = [
            Some(guess),
            taubin_start.map(|_| path()),
            through_centroid(),
        ]
        .into_iter()
        .flatten()
        .filter_map(|start| fit_circle(&pts, &tangents, start).filter(inside))
        .min_by(|a, b| cost(a).total_cmp(&cost(b)))
        .or_else(|| {
            // Vertices too close together to show the turn's curvature under the
            // noise (a 12 m corner drawn as three vertices in 3 m, at 1 m of noise,
            // fits a circle under a metre): the circle tangent to both lines through
            // their centroid.
            fit_circle(&[circle::centroid(&pts)], &tangents, through_centroid()?)
        });
        // Drop edge vertices that belong to the straights: every vertex at either end
        // that sits more than 2.5σ off the circle, then refit, until none is left (a
        // dense trace drops many at once, so this stays linear).
        for _ in 0..8 {
            let Some(c) = circle else { break };
            let off = |p: &[f64; 2]| (dist(*p, c.centre) - c.radius_m).abs() > 2.5 * sigma;
            let head = pts.iter().take_while(|p| off(p)).count();
            let tail = pts.iter().rev().take_while(|p| off(p)).count();
            if head + tail == 0 || pts.len() < head + tail + 3 {
                break;
            }
            pts.truncate(pts.len() - tail);
            pts.drain(..head);
            lo_idx += head;
            let refit = taubin(&pts)
                .filter(|g| g.1 < 1e5)
                .unwrap_or((c.centre, c.radius_m));
            circle = fit_circle(&pts, &tangents, refit).or(Some(c));
        }
        // On a hand trace, a circle its vertices do not hold (its standard error at
        // least its radius, or none: a circle through one vertex has no covariance)
        // and tighter than any three consecutive vertices of the turn draw is not the
        // trace's: a bend of one vertex turning 12° between edges of 33 and 209 m lay
        // 4 cm from its lines' corner, and the circle through it tangent to both came
        // out 7.6 m where the vertices draw 614 m (Imola). The stand-in below takes the
        // drawn circle's radius. (A dense trace's consecutive vertices draw its noise,
        // not its turns; a turn without both lines has no stand-in.)
        let looser = circle
            .filter(|c| !measured && tangents.len() == 2 && !c.holds_radius(sigma))
            .and_then(|c| drawn_radius(&w.pts, ends[k]).filter(|&drawn_m| c.radius_m < drawn_m));
        let circle = circle.filter(|_| looser.is_none());
        // No circle fits: a turn drawn as one vertex where both its lines meet (a chord
        // through it on either side), which any radius whose tangent points lie on its
        // edges draws. The start's radius (or the drawn circle's, where a fit was
        // tighter) stands in, at most the largest such radius
        // ([`stand_in_max_radius`]), tangent to both lines so that the arc is centred on
        // their corner, and the segment says that nothing holds it (its standard error
        // is the radius itself).
        let circle = circle.unwrap_or_else(|| match tangents[..] {
            [en, ex] => {
                let r = looser
                    .unwrap_or(guess.1)
                    .min(stand_in_max_radius(&runs, k, &edge_len));
                let centre = circle::tangent_centre(&en, &ex, r);
                circle::Circle::unfitted(centre.unwrap_or(guess.0), r)
            }
            _ => circle::Circle::unfitted(guess.0, guess.1),
        });
        // Extents: tangent points on the lines, else the middle of the edge to the
        // neighbouring turn.
        let (first, last) = ends[k];
        let lo_edge = first.saturating_sub(3);
        let hi_edge = (last + 3).min(w.pts.len() - 1);
        let start_of = |c: &circle::Circle| match &entry {
            Some(l) => w.project(arc_end_at(c, l), lo_edge, last + 1),
            None if first > 0 => 0.5 * (w.s[first - 1] + w.s[first]),
            None => 0.0,
        };
        let end_of = |c: &circle::Circle| match &exit {
            Some(l) => w.project(arc_end_at(c, l), first, hi_edge),
            None if last + 1 < w.pts.len() => 0.5 * (w.s[last] + w.s[last + 1]),
            None => w.length_m,
        };
        let (s_in, s_out) = (start_of(&circle), end_of(&circle));
        // Clothoid transitions, where they explain the turn significantly better.
        let mut transition_fit: Option<(ArcFit, f64)> = None;
        // Whether a turn has clothoid transitions is often undecidable from a hand trace
        // (a 20 m clothoid into a 50 m arc moves the curve 0.3 m). The radius is that of
        // the model chosen, but its variance carries the other model's disagreement,
        // weighted by how plausible the other model is (each model's weight from its
        // BIC, as in Bayesian model averaging).
        let mut model_var_m2 = 0.0;
        // The plain tangent arc between the lines, where the clothoid test fitted it.
        let mut plain_arc = None;
        if let (Some(en), Some(ex)) = (entry, exit) {
            let turn = run.turn.abs();
            let (_, _, near) = w.near_points(first, last);
            // The curve turns as much as its two lines do (the run's own sum of vertex
            // turns misses what lies beyond its end vertices).
            let bend = transition::Bend::between(&near, en, ex, run.sign);
            let lines_turn = bend.turn;
            let plausible = (20f64.to_radians()..170f64.to_radians()).contains(&turn)
                && (lines_turn - turn).abs() < 30f64.to_radians()
                && circle.rms_m.is_finite()
                && near.len() >= 4;
            if let Some((plain, best)) = plausible.then(|| bend.fit(circle.radius_m)).flatten() {
                plain_arc = Some(plain);
                let n = near.len() as f64;
                let gain = (plain.rss - best.rss) / (sigma * sigma);
                let at = |q| w.project(q, lo_edge, hi_edge);
                let [p0, p1, p2, p3] = best.points;
                let (a0, a3) = (at(p0), at(p3));
                let threshold = TRANSITION_GAIN * n.ln().max(1.0);
                let p_transition = plausibility(gain, threshold);
                let disagreement = (best.radius_m - circle.radius_m).powi(2);
                if best.transition_m > 0.0 {
                    model_var_m2 = p_transition * disagreement;
                }
                if best.transition_m > 0.0 && gain > threshold && a0 < a3 {
                    let curv = bend.radius_curvature(best.radius_m, best.transition_m);
                    let (a1, a2) = (at(p1).clamp(a0, a3), at(p2).clamp(a0, a3));
                    let dof_n = (near.len()).saturating_sub(2).max(1);
                    let unit_var_m2 = if curv > 0.0 { 2.0 / curv } else { f64::NAN };
                    transition_fit = Some((
                        ArcFit {
                            circle: circle::Circle::with_radius_variance(
                                best.centre,
                                best.radius_m,
                                (best.rss / dof_n as f64).sqrt(),
                                unit_var_m2,
                            ),
                            run: *run,
                            run_index: k,
                            n_points: near.len(),
                            n_lines: 0,
                            s_in: a0,
                            s_out: a3,
                            transition: Some((a1, a2.max(a1))),
                            model_var_m2: (1.0 - p_transition) * disagreement,
                            touching: false,
                        },
                        best.rss,
                    ));
                }
            }
        }
        // A compound turn (two or more radii, or turns merged across a straight the trace
        // drew as one chord) fits several circles far better than one. The split is tried
        // on every vertex of the turn, before edge vertices were dropped: those that sat
        // far off the single circle are the ones a second circle explains. On a dense
        // trace a clothoid that passed its test and fits within the noise is the better
        // model: there its transitions are measurable, and several circles would only
        // imitate them. One that misses by far more is a turn whose curvature changes
        // otherwise, and the split is tried on it as on any other: Silesia's first
        // corner tightens from 50 to 20 m, and its clothoids missed by 4.6 m rms where
        // the trace's noise is 0.005 m. Over 300 synthetic laps logged every 5 m (seeds
        // 7, 11, 13), with MISFIT_SPLIT_POINTS, recall rose from 94.4 / 92.8 / 84.7 % to
        // 98.7 / 95.8 / 87.4 % at 0.5 / 1 / 2 m of noise, the phantoms went from 67 / 56
        // / 214 to 69 / 58 / 227, and of the nine median mileage errors (three seeds at
        // three noise levels) six fell, by up to 1.0 point, two held and one rose by 0.08.
        let dense_transition = full_pts.len() > SPLIT_POINTS
            && transition_fit.as_ref().is_some_and(|(t, rss)| {
                within_noise(*rss, sigma, t.n_points.saturating_sub(2).max(1))
            });
        // Transitions that passed reach the split only where they missed, or on a turn of
        // at most SPLIT_POINTS points, which either count searches whole.
        let split_points = if transition_fit.is_some() {
            MISFIT_SPLIT_POINTS
        } else {
            SPLIT_POINTS
        };
        let split_on = |p: &[[f64; 2]]| {
            split_sampled(
                p,
                entry,
                exit,
                &circle,
                sigma,
                split_points,
                SPLIT_DEPTH,
                !measured,
            )
        };
        let (split, declined_var_m2) = if dense_transition {
            (None, 0.0)
        } else {
            match split_on(&full_pts) {
                (Some(parts), _) => (Some((parts, *range.start())), 0.0),
                (None, full_declined) if pts.len() < full_pts.len() => {
                    let (parts, declined) = split_on(&pts);
                    (parts.map(|p| (p, lo_idx)), declined.max(full_declined))
                }
                (None, full_declined) => (None, full_declined),
            }
        };
        let split = split.filter(|(parts, _)| {
            // Unless clothoid transitions explain the turn nearly as well.
            let rss: f64 = parts.iter().map(|p| p.rss()).sum();
            transition_fit.as_ref().is_none_or(|t| rss < 0.25 * t.1)
        });
        // Else the turn as one compound curve, against the plain arc between its lines.
        let (split, declined_var_m2) = match (split, entry, exit) {
            (None, Some(en), Some(ex)) if !dense_transition => {
                let tested = plain_arc.map(|p| (p, transition_fit.as_ref().map(|t| t.1)));
                let (parts, declined) =
                    pair_split(&w, ends[k], (en, ex), run, &circle, sigma, tested);
                let lo = *range.start();
                (parts.map(|p| (p, lo)), declined_var_m2.max(declined))
            }
            (split, _, _) => (split, declined_var_m2),
        };
        if let Some((parts, lo)) = split {
            let total: usize = parts.iter().map(|p| p.count).sum();
            let last = parts.len() - 1;
            // The outer ends are where the outer circles meet their lines, not where the
            // single circle the split rejected would (on corners of 20, 50 and 120 m,
            // 24 m off at the median; on a 311° turn merged across a straight, 140 m
            // before its first vertex).
            let mut a = start_of(&parts[0].circle);
            for (i, part) in parts.iter().enumerate() {
                let b = if i == last {
                    end_of(&part.circle)
                } else {
                    let q = lo + part.start + part.count;
                    0.5 * (w.s[q - 1] + w.s[q])
                };
                let n_lines = usize::from(i == 0 && entry.is_some())
                    + usize::from(i == last && exit.is_some());
                arcs.push(ArcFit {
                    circle: part.circle,
                    run: Run {
                        turn: run.turn * part.count as f64 / total as f64,
                        ..*run
                    },
                    run_index: k,
                    n_points: part.count,
                    n_lines,
                    s_in: a,
                    s_out: b,
                    transition: None,
                    model_var_m2: part.model_var_m2,
                    touching: false,
                });
                a = b;
            }
            continue;
        }
        if let Some((t, _)) = transition_fit {
            arcs.push(t);
            continue;
        }
        arcs.push(ArcFit {
            circle,
            run: *run,
            run_index: k,
            n_points: pts.len(),
            n_lines: tangents.len(),
            s_in,
            s_out,
            transition: None,
            model_var_m2: model_var_m2 + declined_var_m2,
            touching: false,
        });
    }
    let turns = Turns {
        w: &w,
        keep: &keep,
        runs: &runs,
        lines: &lines,
        ends: &ends,
    };
    touch_chicane_halves(&mut arcs, &turns, &chords, sigma);
    // The lap's noise from the fits it keeps (a single circle that a split replaced
    // misses by metres, and would make every arc look uncertain).
    for a in arcs.iter().filter(|a| a.circle.rms_m.is_finite()) {
        sq += a.circle.rms_m.powi(2) * a.n_points as f64;
        dof += (a.n_points + a.n_lines).saturating_sub(3);
    }
    let pooled = if dof > 0 {
        (sq / dof as f64).sqrt()
    } else {
        sigma
    };
    join_pairs(&mut arcs, &turns, sigma);
    if !measured {
        clip_to_deflection(&mut arcs, &turns);
    }
    // Neighbouring arcs must not overlap.
    for k in 1..arcs.len() {
        if arcs[k - 1].s_out > arcs[k].s_in {
            let mid = 0.5 * (arcs[k - 1].s_out + arcs[k].s_in);
            arcs[k - 1].s_out = mid;
            arcs[k].s_in = mid;
        }
    }
    // And they must follow one another along the lap.
    let mut reached = 0.0f64;
    for a in &mut arcs {
        a.s_in = a.s_in.clamp(reached, w.length_m);
        a.s_out = a.s_out.clamp(a.s_in, w.length_m);
        reached = a.s_out;
    }

    // Segments on the working polyline, then moved to the lap's own distance origin.
    let mut raw: Vec<Segment> = Vec::new();
    let mut cursor = 0.0;
    let turn_between = |a: f64, b: f64| -> f64 {
        // Net heading change of the working polyline between two distances.
        let edge_at = |s: f64| {
            w.s.partition_point(|&v| v <= s)
                .saturating_sub(1)
                .min(w.pts.len() - 2)
        };
        let (ea, eb) = (edge_at(a), edge_at(b));
        (ea + 1..=eb)
            .map(|k| wrap(w.heading(k) - w.heading(k - 1)))
            .sum()
    };
    let straight = |from: f64, to: f64, line: Option<StraightFit>| {
        let turn = turn_between(from, to);
        Segment {
            index: 0,
            kind: SegmentKind::Straight,
            direction: direction_of(turn),
            radius_m: None,
            radius_se_m: None,
            centre: None,
            length_m: to - from,
            turn_rad: turn,
            start_m: from,
            end_m: to,
            rms_m: line.map_or(0.0, |l| {
                if l.count > 0 {
                    (l.rss / l.count as f64).sqrt()
                } else {
                    0.0
                }
            }),
        }
    };
    for a in &arcs {
        if a.s_in > cursor + 1e-9 {
            raw.push(straight(cursor, a.s_in, lines[a.run_index]));
        }
        let c = &a.circle;
        let ang = |s: f64| {
            let p = point_at(&w, s);
            (p[1] - c.centre[1]).atan2(p[0] - c.centre[0])
        };
        let mut sweep = wrap(ang(a.s_out) - ang(a.s_in));
        // Unwrap to the turn's own heading change (hairpins pass 180°).
        while (sweep - a.run.turn).abs() > PI {
            sweep += 2.0 * PI * (a.run.turn - sweep).signum();
        }
        // The trace's points at the arc's ends, seen from the centre of a circle much
        // smaller than their scatter, can sweep the wrong way (a 3.6 m circle in a 12 m
        // corner drawn by five vertices at 1 m of noise swept −109° of a 63° turn): an arc
        // turns its run's way, by its length over its radius. So does a stand-in, which
        // no vertex lies on (one of 2.7 m and 6.5 m swept −184° at 2 m of noise).
        if sweep * a.run.sign <= 0.0 || c.is_unfitted() {
            sweep = a.run.sign * (a.s_out - a.s_in) / c.radius_m;
        }
        // The noise to scale the covariance by: the arc's own scatter or the lap's pooled
        // noise, whichever is larger. An arc that fits worse than the lap (a transition
        // it does not model, a second radius) is less certain than the pooled noise says;
        // one that fits better by chance is no more certain than the trace it came from
        // (taking its own scatter alone left the 95 % intervals of arcs of 9–11 vertices
        // holding the true radius only 66 % of the time).
        let own_dof = (a.n_points + a.n_lines).saturating_sub(3);
        let own = c.rms_m * (a.n_points as f64 / own_dof.max(1) as f64).sqrt();
        let scale = if own_dof >= 1 && own.is_finite() {
            own.max(pooled)
        } else {
            pooled
        };
        let se = if c.is_unfitted() {
            c.radius_m
        } else {
            (c.unit_covariance[2][2] * scale * scale + a.model_var_m2).sqrt()
        };
        let direction = if a.run.sign > 0.0 {
            Direction::Left
        } else {
            Direction::Right
        };
        // The lap's bookkeeping above may have moved the ends: keep the arc inside them.
        let inner = a.transition.map(|(t_in, t_out)| {
            let t_in = t_in.clamp(a.s_in, a.s_out);
            (t_in, t_out.clamp(t_in, a.s_out))
        });
        let (arc_in, arc_out) = inner.unwrap_or((a.s_in, a.s_out));
        if let Some((t_in, t_out)) = inner {
            // The clothoids: each turns L/(2R), and the arc the rest.
            let l_each = 0.5 * ((t_in - a.s_in) + (a.s_out - t_out));
            let t_turn = a.run.sign * 0.5 * l_each / c.radius_m;
            sweep = a.run.turn - 2.0 * t_turn;
            for (from, to) in [(a.s_in, t_in), (t_out, a.s_out)] {
                raw.push(Segment {
                    index: 0,
                    kind: SegmentKind::Transition,
                    direction,
                    radius_m: Some(c.radius_m),
                    radius_se_m: None,
                    centre: None,
                    length_m: to - from,
                    turn_rad: t_turn,
                    start_m: from,
                    end_m: to,
                    rms_m: c.rms_m,
                });
            }
        }
        raw.push(Segment {
            index: 0,
            kind: SegmentKind::Arc,
            direction,
            radius_m: Some(c.radius_m),
            radius_se_m: se.is_finite().then_some(se),
            centre: Some(c.centre),
            length_m: arc_out - arc_in,
            turn_rad: sweep,
            start_m: arc_in,
            end_m: arc_out,
            rms_m: c.rms_m,
        });
        raw.sort_by(|x, y| x.start_m.total_cmp(&y.start_m));
        cursor = a.s_out;
    }
    if w.length_m > cursor + 1e-9 || raw.is_empty() {
        raw.push(straight(cursor, w.length_m, lines[runs.len()]));
    }
    let mut merged = merge_degenerate(raw, options, !measured);
    turn_straights(&mut merged, &w);
    let mut segments = relabel(merged, &w);
    for (i, s) in segments.iter_mut().enumerate() {
        s.index = i;
    }
    let fitted = FittedCourse {
        length_m: w.length_m,
        closed: w.closed,
        segments,
        noise_m: pooled,
        replicates: Vec::new(),
    };
    (fitted, measured.then_some(sigma), kind)
}

/// The turns of a lap with what was fitted around them: the working polyline, the
/// kept vertices, the runs, the lines between them (line `k` leads into run `k`) and
/// each run's own vertices (`ends`).
struct Turns<'a> {
    w: &'a Work,
    keep: &'a [usize],
    runs: &'a [Run],
    lines: &'a [Option<StraightFit>],
    ends: &'a [(usize, usize)],
}

impl Turns<'_> {
    /// Run `k`'s entry and exit lines, normals towards its centre; `None` without both.
    fn oriented_lines(&self, k: usize) -> Option<(Line, Line)> {
        let run = &self.runs[k];
        let (en, ex) = (self.lines[k]?, self.lines[k + 1]?);
        let (t_in, t_out) = travel(self.w, self.keep, run);
        Some((
            en.towards_centre(t_in, run.sign),
            ex.towards_centre(t_out, run.sign),
        ))
    }
}

/// Shortens the arcs of a turn that turn further than its lines deflect.
///
/// A circle of radius R over a length L turns L/R, and its share of the loss goes as
/// L/R². A turn's arcs are placed between tangent points on its lines, and on a hand
/// trace those can lie far apart along a chord: the fitted circle is then held to a
/// stretch over which it would turn further than the two lines allow (on synthetic
/// laps of four 90° corners, up to 400° a lap). Each such arc keeps its radius and
/// centre of extent and is shortened in proportion, so the turn's arcs together turn
/// as far as its lines deflect; straights take the rest. Hand traces only: a dense
/// trace's polyline is lengthened by its noise everywhere alike (at a vertex a metre
/// with 0.5 m of noise, by about 40 %), and shortening only its arcs would shift the
/// weight to its straights.
fn clip_to_deflection(arcs: &mut [ArcFit], turns: &Turns) {
    let mut i = 0;
    while i < arcs.len() {
        let k = arcs[i].run_index;
        let end = i + arcs[i..].iter().take_while(|a| a.run_index == k).count();
        let group = i..end;
        i = end;
        let run = &turns.runs[k];
        let Some((entry, exit)) = turns.oriented_lines(k) else {
            continue;
        };
        if arcs[group.clone()]
            .iter()
            .any(|a| a.transition.is_some() || a.touching)
        {
            continue;
        }
        let theta = transition::deflection_near(&entry, &exit, run.sign, run.turn.abs());
        let turned: f64 = arcs[group.clone()]
            .iter()
            .map(|a| (a.s_out - a.s_in) / a.circle.radius_m)
            .sum();
        if theta <= 0.0 || turned <= theta {
            continue;
        }
        let keep_share = theta / turned;
        for a in &mut arcs[group] {
            let cut = 0.5 * (a.s_out - a.s_in) * (1.0 - keep_share);
            a.s_in += cut;
            a.s_out -= cut;
        }
    }
}

/// How many of its halves' mean edges the chord between a chicane's facing end vertices
/// may span for [`touch_chicane_halves`] to take the halves as meeting. A person puts a
/// vertex every 6–18° of heading (12° at the median on the F1 traces), so the inflection
/// lies up to 18° of heading past each half's end vertex: for halves of like radius, up
/// to three of their 12° edges apart. At twice the mean edge a chicane half drawn as
/// one vertex was missed whenever the inflection fell mid-edge (a 16 m half 8.8 m from
/// its 13.5 m partner's last vertex, whose edges were 3.9 m, came out a 82 m arc turning
/// 6° of its 43°). Over 1 200 synthetic laps (seeds 7, 11, 13, 17) at 2 → 3 the median
/// mileage error went 4.62 / 7.20 / 12.73 % → 4.54 / 7.09 / 12.73 % at 0.5 / 1 / 2 m of
/// noise, with 43 / 87 / 214 → 44 / 89 / 214 phantom turns (held out, seeds 19, 23, 29,
/// 31: 4.78 / 7.24 / 13.87 % → 4.75 / 7.17 / 13.96 %); at 4, 4.40 / 7.10 / 12.73 % with
/// 46 / 91 / 215 phantoms.
const CHICANE_JUNCTION_EDGES: f64 = 3.0;

/// Vertices a chicane half may have for [`touch_chicane_halves`] to refit it.
const TOUCHING_MAX_POINTS: usize = 3;

/// Refits the poorly drawn half of each chicane as the circle that touches its other
/// half and is tangent to its own straight ([`sbend`]).
///
/// A chicane whose halves meet with no vertex between them is fitted as two turns
/// held tangent to the chord through their end vertices, which is turned from the
/// tangent at the inflection. A half of at most [`TOUCHING_MAX_POINTS`] vertices, next
/// to a half of more, is refitted touching that half's circle; the two meet where the
/// circles touch. Of halves drawn with as many vertices, the one no circle fitted is
/// refitted, else whichever refit leaves the chicane's vertices nearer its circles: a
/// 27 m half of two vertices held to the chord had come out 4.9 m. Over 1 200 synthetic
/// laps (seeds 7, 11, 13, 17) the median mileage error went from 4.50 / 6.94 / 11.47 %
/// to 4.47 / 6.91 / 11.47 % at 0.5 / 1 / 2 m of noise (held out, seeds 19, 23, 29, 31:
/// 4.69 / 6.98 / 12.52 % to 4.65 / 7.07 / 12.51 %), the turns found and the phantoms
/// within two of where they were. `chords[j]` holds the own vertices of line `j` where
/// it is a chord through its turns' end vertices; `sigma` is the vertices' noise.
///
/// Both halves are not refitted at once. Fitting every chicane whose halves meet as two
/// touching circles, each tangent to its own straight, each vertex measured from the
/// nearest point of that path (three parameters, Nelder–Mead from a grid of both radii),
/// and keeping it where it fitted within noise and held both radii, left the turns found
/// over 600 laps (seeds 7 and 11) at 98.57 / 95.55 / 88.59 % against 98.57 / 95.51 /
/// 88.63 % at 0.5 / 1 / 2 m of noise, the phantoms as they were and the p90 radius error
/// at 24.43 / 39.13 / 56.59 % against 24.35 / 38.81 / 56.59 %, in twice the time. On
/// the miss it was aimed at (seed 7, lap 9, 1 m: halves of 27 and 41 m drawn with two
/// vertices and one, between straights of 332 and 101 m) it fitted 288 m and 1.4 m.
fn touch_chicane_halves(arcs: &mut [ArcFit], c: &Turns, chords: &[Option<Vec<usize>>], sigma: f64) {
    let n = c.runs.len();
    if n < 2 {
        return;
    }
    // The one arc of each run, if it has one (a split turn or a transition is left be).
    let mut single: Vec<Option<usize>> = vec![None; n];
    let mut count = vec![0usize; n];
    for (i, a) in arcs.iter().enumerate() {
        count[a.run_index] += 1;
        single[a.run_index] = Some(i);
    }
    for k in 0..n {
        if count[k] != 1 || arcs[single[k].unwrap()].transition.is_some() {
            single[k] = None;
        }
    }
    let v = |i: usize| c.w.pts[i];
    // Line j lies between run j − 1 and run j (a chicane across a closed lap's cut, at
    // j = 0, is left be: its two halves lie at the two ends of the working polyline).
    for (j, between) in chords.iter().enumerate().take(n).skip(1) {
        let Some(between) = between else {
            continue;
        };
        let (a, b) = (j - 1, j);
        let (Some(ia), Some(ib)) = (single[a], single[b]) else {
            continue;
        };
        if c.runs[a].sign == c.runs[b].sign || arcs[ia].touching {
            continue;
        }
        // Halves that meet: the chord between their facing end vertices no longer than
        // CHICANE_JUNCTION_EDGES times the mean edge of either (a straight drawn as one
        // long chord between opposite turns is not a chicane).
        let edge =
            c.w.mean_edge_m(c.ends[a])
                .into_iter()
                .chain(c.w.mean_edge_m(c.ends[b]))
                .fold(0.0f64, f64::max);
        if dist(v(c.ends[a].1), v(c.ends[b].0)) > CHICANE_JUNCTION_EDGES * edge {
            continue;
        }
        // The half to refit: the one of fewer vertices. Of halves of as many, the one
        // no circle fitted (its circle is a stand-in), else whichever refit leaves the
        // chicane's vertices nearer its two circles.
        let (na, nb) = (arcs[ia].n_points, arcs[ib].n_points);
        let candidates: &[bool] = match na.cmp(&nb) {
            std::cmp::Ordering::Greater => &[true],
            std::cmp::Ordering::Less => &[false],
            std::cmp::Ordering::Equal => {
                match (arcs[ia].circle.is_unfitted(), arcs[ib].circle.is_unfitted()) {
                    (true, false) => &[false],
                    (false, true) => &[true],
                    _ => &[false, true],
                }
            }
        };
        let best = candidates
            .iter()
            .filter_map(|&after| {
                // The refitted half's run and arc, then the other's.
                let (p, ip, g, ig) = if after {
                    (b, ib, a, ia)
                } else {
                    (a, ia, b, ib)
                };
                if arcs[ip].n_points > TOUCHING_MAX_POINTS {
                    return None;
                }
                let refit = touching_refit(&arcs[ig], c, p, after, between, sigma)?;
                let (lo, hi) = c.ends[g];
                let total = refit.fit.rss + circle_rss(&c.w.pts[lo..=hi], &arcs[ig].circle);
                Some((after, ip, ig, refit, total))
            })
            .min_by(|x, y| x.4.total_cmp(&y.4));
        let Some((after, ip, ig, refit, _)) = best else {
            continue;
        };
        let t = &mut arcs[ip];
        t.circle = refit.fit.circle;
        t.n_points = refit.n_points;
        // The straight and the other circle each hold it.
        t.n_lines = 2;
        t.model_var_m2 = 0.0;
        t.touching = true;
        if after {
            (t.s_in, t.s_out) = (refit.s_junction, refit.s_tangent);
            arcs[ig].s_out = refit.s_junction;
        } else {
            (t.s_in, t.s_out) = (refit.s_tangent, refit.s_junction);
            arcs[ig].s_in = refit.s_junction;
        }
    }
}

/// A chicane half refitted touching its other half ([`touching_refit`]).
struct TouchingRefit {
    fit: sbend::Touching,
    /// The vertices it is fitted to: its own and those between the halves.
    n_points: usize,
    /// Where, along the working polyline, it meets the other half and its straight.
    s_junction: f64,
    s_tangent: f64,
}

/// Run `p`'s half of a chicane refitted as the circle that touches `other`'s and is
/// tangent to its own straight (`after`: it follows the other half), where that fits as
/// well as the noise allows and its vertices hold its radius to better than its own
/// size. `between` holds the vertices of the chord between the halves.
fn touching_refit(
    other: &ArcFit,
    c: &Turns,
    p: usize,
    after: bool,
    between: &[usize],
    sigma: f64,
) -> Option<TouchingRefit> {
    let last = c.w.pts.len() - 1;
    let v = |i: usize| c.w.pts[i];
    let (a, b) = if after { (p - 1, p) } else { (p, p + 1) };
    let run = &c.runs[p];
    let (t_in, t_out) = travel(c.w, c.keep, run);
    let (outer, travel_dir) = if after {
        (c.lines[p + 1], t_out)
    } else {
        (c.lines[p], t_in)
    };
    let outer = outer?;
    let (lo, hi) = c.ends[p];
    let points: Vec<[f64; 2]> = c.w.pts[lo..=hi].to_vec();
    let shared: Vec<[f64; 2]> = between.iter().map(|&i| v(i)).collect();
    // The tangent point lies between the half's outer end vertex and the next (or,
    // at an open trace's end, anywhere on the straight ahead).
    let far = |from: [f64; 2], dir: [f64; 2]| {
        let k = 1e6 / dir[0].hypot(dir[1]).max(1e-12);
        [from[0] + k * dir[0], from[1] + k * dir[1]]
    };
    let tangent_between = if after {
        let q = if hi < last {
            v(hi + 1)
        } else {
            far(v(hi), travel_dir)
        };
        [v(hi), q]
    } else {
        let back = [-travel_dir[0], -travel_dir[1]];
        let q = if lo > 0 { v(lo - 1) } else { far(v(lo), back) };
        [q, v(lo)]
    };
    let half = sbend::Half {
        points: &points,
        shared: &shared,
        line: outer.towards_centre(travel_dir, run.sign),
        travel: travel_dir,
        other: other.circle,
        after,
        junction_between: [v(c.ends[a].1), v(c.ends[b].0)],
        tangent_between,
        slack_m: 2.5 * sigma,
    };
    let fit = half.fit()?;
    // Kept where it fits as well as the noise allows and the vertices hold its
    // radius to better than its own size (at 2 m of noise, halves of two or three
    // vertices otherwise came out at the search's 3 m floor).
    let n_points = points.len() + shared.len();
    if !within_noise(fit.rss, sigma, n_points.saturating_sub(1).max(1))
        || !fit.circle.holds_radius(sigma)
    {
        return None;
    }
    let span = (c.ends[a].0.saturating_sub(3), (c.ends[b].1 + 3).min(last));
    let at = |q: [f64; 2]| c.w.project(q, span.0, span.1);
    Some(TouchingRefit {
        s_junction: at(fit.junction),
        s_tangent: at(fit.tangent_point),
        fit,
        n_points,
    })
}

/// A fitted arc of a turn, on the working polyline, before it becomes a segment.
struct ArcFit {
    circle: circle::Circle,
    run: Run,
    run_index: usize,
    n_points: usize,
    n_lines: usize,
    s_in: f64,
    s_out: f64,
    /// Where the arc proper starts and ends, when clothoid transitions lead into it.
    transition: Option<(f64, f64)>,
    /// Variance of the radius from the choice of model, m² (see `fit_measured`).
    model_var_m2: f64,
    /// A chicane half fitted touching its other half ([`touch_chicane_halves`]): its
    /// turn is not its lines' (one of them is the chord through the inflection).
    touching: bool,
}

/// Joins the two circles of a turn split in two into one fitted pair ([`twoarc`]) that
/// meets with a common tangent. The split fits each circle to its own side of the
/// vertex it chose, so the two radii trade against each other across a junction that a
/// hand trace marks with a vertex or two (on synthetic laps at 0.5 m of noise the
/// compound turns' share of the loss was 20 % off at the median, and 9 % too high). The
/// pair replaces the circles when it fits the points as well as the noise allows (χ²
/// within three standard deviations of its degrees of freedom). It is started from the
/// split's own circles, and kept only if its tighter circle is at least [`MIN_RADIUS_M`]
/// and held by the points to better than its own radius; failing that, the best such
/// pair from three other guesses ([`SHARE_GUESSES`]) is tried.
fn join_pairs(arcs: &mut [ArcFit], turns: &Turns, sigma: f64) {
    let Turns { w, runs, .. } = *turns;
    let mut parts = vec![0usize; runs.len()];
    for a in arcs.iter() {
        parts[a.run_index] += 1;
    }
    let mut i = 0;
    while i + 1 < arcs.len() {
        let (a, b) = (&arcs[i], &arcs[i + 1]);
        let k = a.run_index;
        if b.run_index != k || parts[k] != 2 {
            i += 1;
            continue;
        }
        let Some((entry, exit)) = turns.oriented_lines(k) else {
            i += 1;
            continue;
        };
        let run = &runs[k];
        // The turn's own vertices, as its arcs were fitted, and one more on each side.
        let (first, last) = turns.ends[k];
        let (lo, hi) = (first.saturating_sub(1), (last + 1).min(w.pts.len() - 1));
        // A dense trace's turn is fitted on about 3 · SPLIT_POINTS of its points: the
        // curve's three parameters show at that spacing (with 24 points the radius errors
        // of logged laps at 0.5 m of noise grew by a tenth; with all of them the fit of a
        // 4 000-vertex trace took three times as long).
        let stride = (hi - lo + 1).div_ceil(3 * SPLIT_POINTS).max(1);
        let pts: Vec<[f64; 2]> = w.pts[lo..=hi].iter().step_by(stride).copied().collect();
        let pair = run.pair(&pts, entry, exit);
        // The guesses: the first circle's extent and turn, and that circle turning the
        // shares of the whole turn `pair_split` tries.
        let u_in = transition::along(&pair.entry, run.sign);
        let p_in = point_at(w, a.s_in);
        let t0 = (p_in[0] - pts[0][0]) * u_in[0] + (p_in[1] - pts[0][1]) * u_in[1];
        let l1 = (a.s_out - a.s_in).max(1.0);
        let r1 = a.circle.radius_m;
        let shared = SHARE_GUESSES.map(|f| (t0, f * r1 * run.turn.abs(), f * run.turn));
        // A pair's tighter arc must be one a road turns and the vertices hold (its
        // standard error under its radius), since the loss goes as a high power of the
        // curvature: the best pair of a Monaco corner put a 7.3 m arc, 6 m long and its
        // error 138 m, ahead of a 190 m one, and the lap's loss rose by half. Its wider
        // arc may be loose: on logged laps it is often a short piece standing in for a
        // clothoid, and asking it to be held as well raised their median mileage error
        // (a vertex every 5 m, 0.5 m of noise, one seed) from 3.8 to 5.4 %.
        //
        // The other guesses are tried only when the pair started from the split's own
        // circles is not held: the residual has flat valleys where the first arc is too
        // short to touch any vertex, and there that start stays at any radius.
        let held = |f: &twoarc::TwoArcs| {
            let [a1, a2] = f.arcs;
            let tighter = if a1.radius_m <= a2.radius_m { a1 } else { a2 };
            tighter.radius_m >= MIN_RADIUS_M
                && sigma * tighter.unit_var_m2.sqrt() < tighter.radius_m
        };
        let fit = pair
            .fit(t0, l1, run.sign * l1 / r1)
            .filter(held)
            .or_else(|| pair.fit_best(shared, held));
        let Some(fit) = fit else {
            i += 1;
            continue;
        };
        if !within_noise(fit.rss, sigma, pts.len().saturating_sub(3).max(1)) {
            i += 1;
            continue;
        }
        let rms = (fit.rss / pts.len() as f64).sqrt();
        let ends = [
            w.project(fit.arcs[0].from, lo, hi),
            w.project(fit.arcs[0].to, lo, hi),
            w.project(fit.arcs[1].to, lo, hi),
        ];
        for (j, arc) in fit.arcs.iter().enumerate() {
            let target = &mut arcs[i + j];
            target.circle = arc.circle(rms);
            // The pair's residual is shared: its scatter is judged over all its points.
            target.n_points = pts.len();
            target.n_lines = 0;
            target.s_in = ends[j];
            target.s_out = ends[j + 1];
            target.model_var_m2 = 0.0;
            target.run.turn = arc.turn_rad;
        }
        i += 2;
    }
}

/// A compound turn that [`split_turn`] cannot see: the turn's vertices `ends` (and one
/// more on either side) fitted as one compound curve ([`twoarc`]: two arcs tangent to
/// each other and each to its own line, three parameters) against the plain arc
/// tangent to both `lines` (one parameter, its radius). [`split_turn`] fits each
/// circle on its own, three parameters each, and from the three and four vertices a
/// hand trace gives a 22 m and 54 m compound it made circles of 18 and 116 m that
/// lowered the residuals by 13 noise variances, short of [`COMPOUND_CHI2`].
///
/// The pair's two arcs are kept when it lowers the residual sum of squares by more than
/// [`PAIR_CHI2`] noise variances and fits as well as the noise allows (χ² within three
/// standard deviations, as `join_pairs` asks: a pair that misses too is no better a
/// model, and it is what a line the trace got wrong leaves), when its radii differ by
/// more than 30 % and at most [`PAIR_MAX_RATIO`] times, each arc holds
/// [`PAIR_MIN_VERTICES`] of the turn's vertices, it fits the turn's own vertices
/// better than `one` does (by [`PAIR_OVER_CIRCLE_CHI2`]) and clothoid transitions that
/// passed their test (by [`PAIR_OVER_TRANSITION_CHI2`]). `tested` is what the clothoid
/// test fitted on the same points, when it ran: the plain arc, and the transitions'
/// residual sum of squares if they passed. Declined on
/// its gain, it returns, as [`split_turn`] does, its plausibility times the two radii's
/// mean squared disagreement with the single circle `one`.
fn pair_split(
    w: &Work,
    (first, last): (usize, usize),
    (entry, exit): (Line, Line),
    run: &Run,
    one: &circle::Circle,
    sigma: f64,
    tested: Option<(transition::TransitionCurve, Option<f64>)>,
) -> (Option<Vec<Part>>, f64) {
    let n = last + 1 - first;
    // A turn of more vertices than the split is searched on gives each of its circles
    // enough; one the single circle fits within the margin asked of the pair has nothing
    // for it to explain. Neither costs a fit.
    let own = &w.pts[first..=last];
    let rss_one = circle_rss(own, one);
    if !(3..=SPLIT_POINTS).contains(&n)
        || !one.rms_m.is_finite()
        || rss_one / (sigma * sigma) <= PAIR_OVER_CIRCLE_CHI2
    {
        return (None, 0.0);
    }
    let (lo, hi, pts) = w.near_points(first, last);
    let bend = transition::Bend::between(&pts, entry, exit, run.sign);
    let turn = bend.turn;
    let (plain, transition_rss) = match tested {
        Some(tested) => tested,
        None => match bend.plain(one.radius_m) {
            Some(plain) => (plain, None),
            None => return (None, 0.0),
        },
    };
    let pair = run.pair(&pts, entry, exit);
    // Guesses: the plain arc, its turn shared at a third, a half and two thirds.
    let u_in = transition::along(&entry, run.sign);
    let (origin, foot) = (entry.foot(pts[0]), entry.foot(plain.centre));
    let t0 = (foot[0] - origin[0]) * u_in[0] + (foot[1] - origin[1]) * u_in[1];
    let Some(fit) = pair.fit_best(
        SHARE_GUESSES.map(|f| (t0, f * plain.radius_m * turn, run.sign * f * turn)),
        |_| true,
    ) else {
        return (None, 0.0);
    };
    let [a1, a2] = fit.arcs;
    let ratio = a1.radius_m.max(a2.radius_m) / a1.radius_m.min(a2.radius_m);
    if ratio <= 1.3 || a1.radius_m.min(a2.radius_m) < MIN_RADIUS_M {
        return (None, 0.0);
    }
    if !within_noise(fit.rss, sigma, pts.len().saturating_sub(3).max(1)) {
        return (None, 0.0);
    }
    let gain = (plain.rss - fit.rss) / (sigma * sigma);
    let p = plausibility(gain, PAIR_CHI2);
    let disagreement = |r: f64| (r - one.radius_m).powi(2);
    let beats_transition = |t: f64| (t - fit.rss) / (sigma * sigma) > PAIR_OVER_TRANSITION_CHI2;
    if gain <= PAIR_CHI2 || !transition_rss.is_none_or(beats_transition) {
        return (
            None,
            p * 0.5 * (disagreement(a1.radius_m) + disagreement(a2.radius_m)),
        );
    }
    // The turn's own vertices, each scored by the nearer of the pair's circles.
    let off_pair: f64 = own
        .iter()
        .map(|p| {
            let d1 = (dist(*p, a1.centre) - a1.radius_m).abs();
            let d2 = (dist(*p, a2.centre) - a2.radius_m).abs();
            d1.min(d2).powi(2)
        })
        .sum();
    if (rss_one - off_pair) / (sigma * sigma) <= PAIR_OVER_CIRCLE_CHI2 {
        return (None, 0.0);
    }
    let s_join = w.project(a1.to, lo, hi);
    let q = (first..=last).filter(|&i| w.s[i] < s_join).count();
    if q < PAIR_MIN_VERTICES || n - q < PAIR_MIN_VERTICES || ratio > PAIR_MAX_RATIO {
        return (None, 0.0);
    }
    let rms_m = (fit.rss / pts.len() as f64).sqrt();
    let part = |start: usize, count: usize, a: &twoarc::Arc| Part {
        start,
        count,
        circle: a.circle(rms_m),
        model_var_m2: (1.0 - p) * disagreement(a.radius_m),
    };
    (Some(vec![part(0, q, &a1), part(q, n - q, &a2)]), 0.0)
}

/// One circle of a turn split in parts: its points are `start..start + count` of the
/// turn's.
#[derive(Clone, Copy, Debug)]
struct Part {
    start: usize,
    count: usize,
    circle: circle::Circle,
    /// Variance of its radius from the choice of split, m².
    model_var_m2: f64,
}

impl Part {
    fn rss(&self) -> f64 {
        self.circle.rms_m.powi(2) * self.count as f64
    }
}

/// Where a fitted pair's guesses put the junction: these shares of the turn go to its
/// first arc.
const SHARE_GUESSES: [f64; 3] = [0.3, 0.5, 0.7];

/// How many times a part may be split again: a turn becomes at most 2^depth circles.
const SPLIT_DEPTH: usize = 2;

/// Points of a turn the split is searched on: a dense trace's turn of hundreds of points
/// is thinned to about this many (the split's position and need show at that spacing).
const SPLIT_POINTS: usize = 16;

/// [`SPLIT_POINTS`] for a dense turn whose clothoid transitions passed their test but
/// missed by more than the noise allows: its curvature changes along it otherwise, and
/// a stretch tighter than the rest can be shorter than 16 samples resolve. Three logged
/// corners tightening from 50 to 20 m (the 20 m arc 7.7 m long) came out 22 % short of
/// their mileage loss at 16, 6 % at 32; on 300 synthetic laps logged every 5 m, whose
/// corners never tighten so, the median mileage error moved by at most 0.5 points.
const MISFIT_SPLIT_POINTS: usize = 32;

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
fn split_sampled(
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

/// Whether a residual sum of squares is what noise of `sigma` leaves over `dof` degrees
/// of freedom: χ² within three of its standard deviations (√(2·dof)) of its mean.
fn within_noise(rss: f64, sigma: f64, dof: usize) -> bool {
    let dof = dof as f64;
    rss / (sigma * sigma) <= dof + 3.0 * (2.0 * dof).sqrt()
}

/// Residual sum of squares of points about a circle.
fn circle_rss(pts: &[[f64; 2]], c: &circle::Circle) -> f64 {
    pts.iter()
        .map(|p| (dist(*p, c.centre) - c.radius_m).powi(2))
        .sum()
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
fn split_turn(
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

/// Where an arc of circle `c` ends at line `l` (normal towards the turn's centre): its
/// tangent point, the foot of the centre on the line, while the centre lies on the
/// turn's side of it; else the point of the circle where a turn along it heads along
/// the line. [`inside_its_lines`] lets a centre lie beyond a line its vertices barely
/// hold, and the centre's foot then lies on the far side of the centre from the arc: a
/// 41 m arc ending there vanished into the straights (the lap of the test
/// `a_circle_beyond_a_line_its_trace_barely_holds_is_kept_…`).
fn arc_end_at(c: &circle::Circle, l: &Line) -> [f64; 2] {
    if l.offset(c.centre) > 0.0 {
        l.foot(c.centre)
    } else {
        [
            c.centre[0] - c.radius_m * l.n[0],
            c.centre[1] - c.radius_m * l.n[1],
        ]
    }
}

/// Whether a circle's centre lies on the turn's side of each line it is held tangent to
/// (the side its normal points to), give or take [`INSIDE_SDS`] deviations of the
/// line's offset where the circle meets it (`σ/√weight`). A fit that converged beyond a
/// line, to a circle that would turn the other way, is no fit of the turn: over 300
/// synthetic laps at 2 m of noise, keeping such fits raised the median mileage error
/// from 11.9 % to 12.3 %. But a line fitted to a few vertices bunched far from the turn
/// is known to tens of metres there: a 41 m circle its eight vertices fitted to 0.86 m
/// had its centre 31 m beyond an exit line held with weight 0.015 (16 m of offset
/// deviation at 2 m of noise), and a 15 m stand-in took the turn. With the allowance
/// (and arcs ending where [`arc_end_at`] says), over 1 200 synthetic laps (seeds 7, 11,
/// 13, 17) the turns missed went from 158 / 473 / 1129 to 158 / 474 / 1119 at
/// 0.5 / 1 / 2 m of noise, the phantoms from 8 / 46 / 114 to 8 / 46 / 110 (on straights
/// 2 / 5 / 19 to 2 / 5 / 15) and the median mileage error from 4.08 / 6.63 / 11.35 % to
/// 4.08 / 6.63 / 10.98 %; held out (seeds 19, 23, 29, 31), 176 / 508 / 1165 to
/// 176 / 506 / 1158 missed, 7 / 35 / 115 to 7 / 34 / 114 phantoms, 4.44 / 6.62 / 12.17 %
/// to 4.44 / 6.62 / 12.27 %. Logged laps (a vertex every 5 m, seeds 7 and 11) are as
/// they were but for a median interval width at 2 m, 183.02 → 183.06 %.
fn inside_its_lines(c: &circle::Circle, lines: &[Line], sigma: f64) -> bool {
    lines
        .iter()
        .all(|l| l.offset(c.centre) > -INSIDE_SDS * sigma / l.weight.sqrt())
}

/// Deviations of a line's offset a fitted circle's centre may lie beyond it
/// ([`inside_its_lines`]).
const INSIDE_SDS: f64 = 3.0;

/// An arc squeezed to almost nothing by its neighbours (under a metre, or turning less
/// than half the minimum turn between its tangent points) is no turn: it becomes part
/// of the straight, and neighbouring straights join. So does one turning less than the
/// minimum turn, both between its tangent points and as length over radius (the two
/// differ where the trace between its ends runs inside its circle), whose radius its
/// vertices do not hold (a standard error of at least the radius: its curvature within
/// one deviation of a straight's) — on a hand trace (`hand`), where such arcs are
/// noise on a few vertices metres apart: over 1 200 synthetic laps at 2 m of noise,
/// dropping them took the phantom arcs from 148 to 106 and those on straights from 35
/// to 20. A dense trace's are mostly parts of a split turn: dropping them there lost up
/// to 0.5 points of recall on logged laps (a vertex every 5 m). One with a straight on
/// either side (`lone`) is no part of a split turn, and joins them on any trace: over
/// 400 laps logged a vertex every 5 m (`fit-accuracy --courses 100 --logged-spacing-m 5`,
/// seeds 7, 11, 13 and 17) the phantoms on straights went from 1 / 6 / 29 to 1 / 4 / 21
/// at 0.5 / 1 / 2 m of noise, and 3 / 3 / 9 true turns went unfound that such an arc,
/// turning under 10° of their 33–85°, had been matched to.
fn merge_degenerate(raw: Vec<Segment>, options: &FitOptions, hand: bool) -> Vec<Segment> {
    let min_turn = options.min_turn_deg.to_radians();
    // Under the minimum turn both ways, its radius not held: on a hand trace, or alone.
    let noise = |s: &Segment, lone: bool| {
        let sweep_or_length = s
            .turn_rad
            .abs()
            .max(s.length_m / s.radius_m.unwrap_or(f64::INFINITY));
        (hand || lone) && sweep_or_length < min_turn && !s.holds_radius()
    };
    let curved = |j: Option<usize>| {
        j.and_then(|j| raw.get(j))
            .is_some_and(|t| t.kind != SegmentKind::Straight)
    };
    let lone: Vec<bool> = (0..raw.len())
        .map(|i| !curved(i.checked_sub(1)) && !curved(Some(i + 1)))
        .collect();
    let mut out: Vec<Segment> = Vec::with_capacity(raw.len());
    for (mut s, lone) in raw.into_iter().zip(lone) {
        if s.kind == SegmentKind::Arc
            && (s.length_m < 1.0 || s.turn_rad.abs() < 0.5 * min_turn || noise(&s, lone))
        {
            s.kind = SegmentKind::Straight;
            s.radius_m = None;
            s.radius_se_m = None;
            s.centre = None;
        }
        match out.last_mut() {
            Some(prev) if prev.kind == SegmentKind::Straight && s.kind == SegmentKind::Straight => {
                prev.end_m = s.end_m;
                prev.length_m += s.length_m;
                prev.turn_rad += s.turn_rad;
                prev.rms_m = prev.rms_m.max(s.rms_m);
            }
            _ => out.push(s),
        }
    }
    out
}

/// The heading at the start and at the end of each curved segment (`None` for a
/// straight): an arc's is its circle's tangent where it begins, turned by its sweep; a
/// transition's is its own arc's (the neighbour of its radius), turned back (or on) by
/// its own turn, or where that arc does not adjoin it, its chord's direction less (or
/// plus) half its turn.
fn curved_headings(segs: &[Segment], w: &Work) -> Vec<Option<(f64, f64)>> {
    let arc = |s: &Segment| {
        let c = s.centre.expect("an arc has a centre");
        let p = point_at(w, s.start_m);
        let side = if s.direction == Direction::Left {
            1.0
        } else {
            -1.0
        };
        let h_in = (p[1] - c[1]).atan2(p[0] - c[0]) + side * 0.5 * PI;
        (h_in, h_in + s.turn_rad)
    };
    // A transition's own arc is the neighbour that reaches its radius (another turn's arc
    // may touch its other end).
    let arc_at = |i: Option<usize>, of: &Segment| {
        i.and_then(|i| segs.get(i))
            .filter(|s| s.kind == SegmentKind::Arc && s.radius_m == of.radius_m)
    };
    (0..segs.len())
        .map(|i| {
            let s = &segs[i];
            match s.kind {
                SegmentKind::Straight => None,
                SegmentKind::Arc => Some(arc(s)),
                SegmentKind::Transition => Some(if let Some(next) = arc_at(Some(i + 1), s) {
                    let h = arc(next).0;
                    (h - s.turn_rad, h)
                } else if let Some(prev) = arc_at(i.checked_sub(1), s) {
                    let h = arc(prev).1;
                    (h, h + s.turn_rad)
                } else {
                    let h = chord_heading(s, w);
                    (h - 0.5 * s.turn_rad, h + 0.5 * s.turn_rad)
                }),
            }
        })
        .collect()
}

/// The direction of a segment's chord on the working polyline, radians.
fn chord_heading(s: &Segment, w: &Work) -> f64 {
    bearing(point_at(w, s.start_m), point_at(w, s.end_m))
}

/// Sets each straight's turn to the change of heading from where the curve before it
/// ends to where the one after it begins (on a closed lap, round the line; at an open
/// course's end, its own chord's direction), wrapped to a half turn either way. The
/// segments' turns then add up to the lap's: a whole turn on a closed lap that does not
/// cross itself. A straight between two arcs tangent to it turns by nothing; where the
/// trace turns but no arc took it, the arcs either side point apart by what was missed.
/// (The sum of the working polyline's heading changes, as it was, wound up whole turns
/// on a dense trace's zigzag: 395° over a 195 m straight of a synthetic lap logged at
/// 2 m of noise.) A lap with no curve keeps its polyline's turn. On a closed lap the two
/// halves of the straight the cut split share one turn: the first takes it.
fn turn_straights(segs: &mut [Segment], w: &Work) {
    let heads = curved_headings(segs, w);
    let curved: Vec<usize> = (0..segs.len()).filter(|&i| heads[i].is_some()).collect();
    let (Some(&first), Some(&last)) = (curved.first(), curved.last()) else {
        return;
    };
    let n = segs.len();
    for i in 0..n {
        if heads[i].is_some() {
            continue;
        }
        // `curved` is in lap order and holds no straight: it splits about `i`.
        let at = curved.partition_point(|&j| j < i);
        let (mut prev, mut next) = (
            at.checked_sub(1).map(|p| curved[p]),
            curved.get(at).copied(),
        );
        if w.closed {
            prev = prev.or(Some(last));
            next = next.or(Some(first));
        }
        // `curved` is not empty, so only an open course's end lacks a neighbour.
        let chord = || chord_heading(&segs[i], w);
        let from = prev.and_then(|j| heads[j]).map_or_else(chord, |h| h.1);
        let to = next.and_then(|j| heads[j]).map_or_else(chord, |h| h.0);
        let split_tail = w.closed && i == n - 1 && heads[0].is_none();
        let turn = if split_tail { 0.0 } else { wrap(to - from) };
        let s = &mut segs[i];
        s.turn_rad = turn;
        s.direction = direction_of(turn);
    }
}

/// Moves segments from the working polyline's distances to the lap's, merging the two
/// halves of the straight that the cut of a closed lap split.
fn relabel(mut raw: Vec<Segment>, w: &Work) -> Vec<Segment> {
    if w.closed && raw.len() >= 2 {
        let last = raw.len() - 1;
        if raw[0].kind == SegmentKind::Straight && raw[last].kind == SegmentKind::Straight {
            let tail = raw.pop().expect("two or more");
            let head = &mut raw[0];
            head.start_m = tail.start_m;
            head.length_m += tail.length_m;
            head.turn_rad += tail.turn_rad;
            head.rms_m = head.rms_m.max(tail.rms_m);
        }
    }
    let l = w.length_m;
    for s in &mut raw {
        let start = if w.closed {
            (s.start_m + w.offset_m).rem_euclid(l)
        } else {
            s.start_m
        };
        s.start_m = if (l - start).abs() < 1e-9 { 0.0 } else { start };
        s.end_m = s.start_m + s.length_m;
    }
    raw.sort_by(|a, b| a.start_m.total_cmp(&b.start_m));
    raw
}

fn point_at(w: &Work, s: f64) -> [f64; 2] {
    let k =
        w.s.partition_point(|&v| v <= s)
            .saturating_sub(1)
            .min(w.pts.len() - 2);
    let len = w.s[k + 1] - w.s[k];
    let t = if len > 0.0 {
        ((s - w.s[k]) / len).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (a, b) = (w.pts[k], w.pts[k + 1]);
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// A hand trace's vertex seeds a turn only where it bends tighter than this: its edges'
/// mean length over its heading change, metres. On edges of 120 m at 0.5 m of noise a
/// heading change of 1° is three deviations, and two such vertices on a 250 m straight
/// of a synthetic hand trace joined a 211 m arc to the 24 m corner beyond it: one run,
/// whose second circle spanned straight and corner at 474 m. A bend of 2 km costs a car
/// a 4 400th of what a 30 m corner does per metre (the loss goes as 1/R²). Measured on
/// 1 200 laps (`fit-accuracy --courses 300`, seeds 7, 11, 13 and 17): phantoms fell from
/// 72, 122 and 276 to 63, 106 and 260 at 0.5, 1 and 2 m of noise, recall rose by up to
/// 0.4 points, and the median mileage error moved by 0.05 points at most (1 000 m cut
/// phantoms more but raised the error at 2 m from 13.7 % to 14.0 %).
const MAX_BEND_RADIUS_M: f64 = 2000.0;

/// How many of its own heading deviations a vertex between two runs of one sign may
/// turn short of their curvature and still be bridged as one turn (see `find_runs`).
/// Measured on 600 synthetic hand-traced laps (`fit-accuracy --courses 300`, seeds 7
/// and 11): at 0.5 m of noise, 8 cut the phantom turns from 71 to 59. 5 did as well,
/// but the refits of a plain 40 m corner then split it more often, and their spread
/// doubled (`the_bootstrap_spread_matches_the_analytic_error_...`); 3 also raised
/// the median mileage error at 2 m of noise from 16 % to 18.5 %.
const BRIDGE_SHORTFALL_SIGMAS: f64 = 8.0;

/// How much longer than the longest edge inside two runs of one sign the edges between
/// them may be, for the runs to be bridged as one turn (see `find_runs`). A person puts
/// a vertex every so many degrees of heading, so the edges of a compound turn's wider
/// radius are longer by the ratio of its radii: the second arc of a 22 m and 54 m
/// compound had edges of 7 and 13 m where the first had 8 m ones, noise flattened the
/// vertex between them to 0.2°, and the turn came apart into a 75° arc, a chord and a
/// one-vertex turn. At 1.5 over 1 200 synthetic laps (seeds 7, 11, 13, 17) the median
/// mileage error was 4.69 / 7.29 / 13.14 % at 0.5 / 1 / 2 m of noise; at 2.5, 4.59 /
/// 7.24 / 12.73 % (over seeds 19, 23, 29, 31: 4.81 / 7.56 / 14.11 → 4.74 / 7.34 /
/// 13.91 %), with the phantom turns at 52 / 92 / 224 → 51 / 92 / 215.
const BRIDGE_EDGE_RATIO: f64 = 2.5;

/// How many fewer noise deviations than `threshold_sigmas` a window of two or three
/// vertices needs to seed a turn (and a seeded vertex to stay one); a vertex's own
/// window, between its two edges, still needs `threshold_sigmas`. A turn's few vertices
/// are often significant only together. Where a lone vertex's neighbours have edges as
/// long as its own, its windows with a neighbour that does not turn carry its change on
/// as long end edges, so the relief reaches it too; it does not reach a vertex whose
/// neighbours' far edges are short (beside a turn), whose own window is the only one
/// its test rests on, and which the relief leaves as it was. Such was one phantom turn
/// on a straight at 2 m of noise followed this way: a vertex 3.0 deviations off its
/// straight between edges of 125 and 33 m, a turn's 9 and 6 m edges beyond them.
/// Measured with `fit-accuracy --courses 300` over seeds 7, 11, 13 and 17: at 0 (fit
/// v49) recall was 98.43 / 95.37 / 88.98 % at 0.5 / 1 / 2 m of noise, phantom turns
/// 8 / 46 / 110 (on straights 2 / 5 / 15); at 0.5, 98.43 / 95.41 / 90.30 %, 8 / 47 /
/// 110 (2 / 5 / 16), the median mileage error unchanged. Held out (seeds 19, 23, 29,
/// 31): 98.30 / 95.08 / 88.63 % → 98.30 / 95.22 / 89.75 %, phantoms 7 / 34 / 114 →
/// 7 / 34 / 118 (on straights 1 / 5 / 18 → 1 / 5 / 21). `threshold_sigmas` at 2.5
/// instead (a vertex's own window lowered too) found 168 more turns at 2 m, against
/// 134, but left 27 phantoms on straights.
pub const WINDOW_RELIEF_SIGMAS: f64 = 0.5;

/// Turns on the thinned polyline. A single vertex's heading change is too noisy to
/// judge when its edges are short (1 m of noise on 6 m edges is ±18°), but the heading
/// change over a window of vertices only carries the noise of the window's two end
/// edges. So:
///
/// 1. a vertex *seeds* a turn when the heading change over some window of up to 13
///    vertices around it exceeds `threshold_sigmas` noise deviations of the window's
///    end edges (a vertex's own window; [`WINDOW_RELIEF_SIGMAS`] fewer for two or
///    three, one more than that for wider windows, of which more overlap each vertex)
///    and
///    its own change has the same sign and at least a third of the window's mean (a
///    window never spans a straight drawn as one chord: the vertex at its far end
///    belongs to another turn);
/// 2. consecutive seeds of one sign form a run (unless the edge between them is a
///    straight drawn as one long chord, or the vertex between two of them turns far
///    short of its neighbours' curvature: a straight drawn as two chords), which
///    grows over neighbours that turn
///    the same way by at least a third of the run's typical vertex (the tangent points
///    and the shallow ends of transitions) and either by more than twice their own
///    noise or across an edge no longer than the run's own;
/// 3. runs of one sign separated by one or two vertices whose edges are no longer than
///    [`BRIDGE_EDGE_RATIO`] times the runs' longest, which undo less than half of
///    their turning, and which each turn no less than the runs' curvature predicts,
///    short of [`BRIDGE_SHORTFALL_SIGMAS`] of their own noise, are one turn (noise
///    flipped those vertices; one that turns less is a vertex on a straight between
///    two turns);
/// 4. a run is split at an edge inside it that is a straight drawn as one edge
///    ([`split_at_one_edge_straights`]);
/// 5. a run is kept when its total change is at least `min_turn_deg`.
fn find_runs(
    theta: &[f64],
    edge_len: &dyn Fn(usize) -> f64,
    sigma: f64,
    max_bend_m: f64,
    options: &FitOptions,
) -> Vec<Run> {
    let m = theta.len();
    // A vertex's own window, then windows of two or three and a seeded vertex (see
    // WINDOW_RELIEF_SIGMAS); never under half the first, however low it is set.
    let k_one = options.threshold_sigmas;
    let k = (k_one - WINDOW_RELIEF_SIGMAS).max(0.5 * k_one);
    let sd_pair = |a: f64, b: f64| heading_sd(sigma, a, b);
    // Edge `j` (from vertex j to j+1) is a straight drawn as one chord when it is much
    // longer than the edges on both sides: inside one arc, spacing varies by 3× at most.
    let straight_between = |j: usize| {
        let before = if j >= 1 {
            edge_len(j - 1)
        } else {
            f64::INFINITY
        };
        let after = if j + 2 < m {
            edge_len(j + 1)
        } else {
            f64::INFINITY
        };
        edge_len(j) > 4.0 * before.min(after)
    };
    // Every window a..=b of up to 2H+1 vertices, entered by edge a-1 and left by edge b:
    // where its heading change is significant, the vertices inside that carry their
    // share of it (same sign, at least a third of the window's mean) are seeds. A turn
    // of many short-edged vertices between long straights is found by the window that
    // spans it, whose end edges are the long, precise ones.
    const H: usize = 6;
    let mut z = vec![0.0f64; m];
    for a in 1..m.saturating_sub(1) {
        let mut sum = 0.0;
        for b in a..(a + 2 * H + 1).min(m - 1) {
            if b > a && straight_between(b - 1) {
                // A window never spans a straight drawn as one chord.
                break;
            }
            sum += theta[b];
            let zab = sum / sd_pair(edge_len(a - 1), edge_len(b));
            // Many overlapping windows are tested per vertex: wider ones need more.
            let needed = match b - a {
                0 => k_one,
                1 | 2 => k,
                _ => k + 1.0,
            };
            if zab.abs() <= needed {
                continue;
            }
            let share = sum.abs() / (b - a + 1) as f64 / 3.0;
            for i in a..=b {
                // A vertex whose own edges bend it gentler than any road is steered is a
                // straight's, however significant its heading change on long edges.
                let bends = 0.5 * (edge_len(i - 1) + edge_len(i)) < max_bend_m * theta[i].abs();
                if theta[i] * sum > 0.0
                    && theta[i].abs() >= share
                    && zab.abs() > z[i].abs()
                    && bends
                {
                    z[i] = zab;
                }
            }
        }
    }
    let mut runs: Vec<Run> = Vec::new();
    let mut i = 1;
    while i + 1 < m {
        if z[i].abs() <= k {
            i += 1;
            continue;
        }
        let sign = z[i].signum();
        let mut j = i;
        while j + 2 < m && z[j + 1].abs() > k && z[j + 1] * sign > 0.0 && !straight_between(j) {
            j += 1;
        }
        runs.push(Run {
            first: i,
            last: j,
            sign,
            turn: 0.0,
        });
        i = j + 1;
    }
    let own_sd = |i: usize| sd_pair(edge_len(i - 1), edge_len(i));
    let share = |i: usize| 0.5 * (edge_len(i - 1) + edge_len(i));
    // A straight drawn as two chords between turns leaves a vertex whose long edges give
    // it a precise heading change, and the chords from the turns' inner vertices meet it
    // at angles that make that change significant: it is seeded, and the two turns
    // become one run. Inside an arc of curvature κ a vertex turns κ times the mean of
    // its edges; one that turns short of its neighbours' curvature by more than
    // BRIDGE_SHORTFALL_SIGMAS of its own heading noise is the straight's. The run is
    // split there, and neither growth nor a bridge takes that vertex back. Over 1 200
    // synthetic laps (seeds 7, 11, 13, 17) this cut the phantom turns from 52 / 92 / 215
    // to 43 / 87 / 214 at 0.5 / 1 / 2 m of noise and raised recall from 97.23 / 93.95 /
    // 86.07 % to 97.46 / 94.04 / 86.10 % (held out, seeds 19, 23, 29, 31: 64 / 85 / 209
    // → 59 / 81 / 208 phantoms), the median mileage error unchanged.
    let mut flat = vec![false; m];
    let mut split: Vec<Run> = Vec::with_capacity(runs.len());
    for r in runs {
        let mut first = r.first;
        for i in r.first + 1..r.last {
            if i == first {
                continue;
            }
            let kappa = (theta[i - 1] + theta[i + 1]) * r.sign / (share(i - 1) + share(i + 1));
            if turns_like_a_straight(kappa * share(i), theta[i] * r.sign, own_sd(i)) {
                flat[i] = true;
                split.push(Run {
                    last: i - 1,
                    first,
                    ..r
                });
                first = i + 1;
            }
        }
        split.push(Run { first, ..r });
    }
    let mut runs = split;
    // Grow each run over neighbours that turn the same way.
    let typical = |r: &Run| {
        let mut v: Vec<f64> = theta[r.first..=r.last].iter().map(|t| t.abs()).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let max_inside = |r: &Run| (r.first..r.last).map(edge_len).fold(0.0f64, f64::max);
    let joins = |g: usize, r: &Run| {
        // The edge from the run to the candidate.
        let link = if g < r.first {
            edge_len(g)
        } else {
            edge_len(g - 1)
        };
        let link_edge = if g < r.first { g } else { g - 1 };
        theta[g] * r.sign > 0.0
            && !flat[g]
            && !straight_between(link_edge)
            && theta[g].abs() >= typical(r) / 3.0
            && (theta[g].abs() > 2.0 * own_sd(g) || link <= 1.5 * max_inside(r))
    };
    for idx in 0..runs.len() {
        let lo_limit = if idx == 0 { 1 } else { runs[idx - 1].last + 1 };
        while runs[idx].first > lo_limit && joins(runs[idx].first - 1, &runs[idx]) {
            runs[idx].first -= 1;
        }
        let hi_limit = if idx + 1 < runs.len() {
            runs[idx + 1].first - 1
        } else {
            m - 2
        };
        while runs[idx].last < hi_limit && joins(runs[idx].last + 1, &runs[idx]) {
            runs[idx].last += 1;
        }
    }
    // Bridge vertices that noise flipped inside one turn: up to two vertices between two
    // runs of one sign, whether or not they formed a (short, opposite) run of their own.
    let bridges = |prev: &Run, r: &Run| {
        let gap = r.first.saturating_sub(prev.last + 1);
        let inside = (prev.first..prev.last)
            .chain(r.first..r.last)
            .map(edge_len)
            .fold(0.0f64, f64::max);
        // Two single-vertex runs have no edge of their own to compare with: then any gap
        // edge that is not a straight drawn as one chord is short.
        let short = (prev.last..r.first).all(|e| {
            (inside == 0.0 || edge_len(e) <= BRIDGE_EDGE_RATIO * inside) && !straight_between(e)
        });
        let gap_turn: f64 = theta[prev.last + 1..r.first].iter().sum();
        let both: f64 = theta[prev.first..=prev.last]
            .iter()
            .chain(&theta[r.first..=r.last])
            .sum();
        // A vertex inside an arc of curvature κ turns κ times the mean of its edges. A gap
        // vertex that turns significantly less (by BRIDGE_SHORTFALL_SIGMAS of its own
        // heading noise) lies on a straight between two turns, not on a turn whose
        // vertex the noise flipped.
        let span: f64 = (prev.first..=prev.last)
            .chain(r.first..=r.last)
            .map(share)
            .sum();
        let kappa = both.abs() / span;
        let on_the_arc = (prev.last + 1..r.first).all(|g| {
            !flat[g] && !turns_like_a_straight(kappa * share(g), theta[g] * prev.sign, own_sd(g))
        });
        prev.sign == r.sign && gap <= 2 && short && gap_turn.abs() < 0.5 * both.abs() && on_the_arc
    };
    let mut merged: Vec<Run> = Vec::new();
    for r in runs {
        let n = merged.len();
        if n >= 1 && bridges(&merged[n - 1], &r) {
            merged[n - 1].last = r.last;
            continue;
        }
        if n >= 2 && merged[n - 1].sign != r.sign && bridges(&merged[n - 2], &r) {
            merged.pop();
            merged[n - 2].last = r.last;
            continue;
        }
        merged.push(r);
    }
    let mut merged = split_at_one_edge_straights(merged, theta, edge_len, sigma);
    settle_runs(&mut merged, theta, options);
    merged
}

/// The heading change at each of a polyline's `m` vertices `kp(0..m)` (none at the two
/// ends), radians.
fn heading_changes(m: usize, kp: &dyn Fn(usize) -> [f64; 2]) -> Vec<f64> {
    let head = |i: usize| bearing(kp(i), kp(i + 1));
    (0..m)
        .map(|i| {
            if i == 0 || i + 1 == m {
                0.0
            } else {
                wrap(head(i) - head(i - 1))
            }
        })
        .collect()
}

/// Chicanes the runs missed, or found one half of: two to six vertices on short edges
/// between two long ones (four times the longest inside), whose lines run parallel but
/// apart. A chicane's halves each turn tens of degrees, but on edges of a few metres each
/// vertex's heading change is mostly noise, and over both halves the changes cancel: the
/// window tests see neither half, or one. What the chicane leaves is an offset between
/// the straights on either side: the exit edge's line lies to one side of the entry
/// edge's, and the entry edge's to the other side of the exit edge's (a single turn puts
/// each on the inside of the other). Where that offset exceeds `threshold_sigmas` of its
/// noise and the vertices' heading change does not exceed one more than that (else they
/// are a turn), they become two runs: split where their heading has turned furthest
/// towards the offset, or, where a run already holds the vertices at one end of them (one
/// run, never two), at that run's end. Each half must turn its own way by
/// `min_turn_deg`. Windows are taken
/// in the order of travel, none overlapping another.
///
/// Over 1 200 synthetic hand-traced laps (seeds 7, 11, 13, 17) this found 28 more turns
/// at 2 m of noise (985 → 957 missed; the mileage error 10.98 → 10.76 %) and 2 more at
/// 1 m, as many at 0.5 m, with one phantom fewer. At 2 m three in five of the turns still
/// missed that the trace resolves are a chicane's halves (seed 7 at fit v51: 73 of 119),
/// half of them drawn with one or two vertices.
fn find_chicanes(
    runs: &mut Vec<Run>,
    theta: &[f64],
    kp: &dyn Fn(usize) -> [f64; 2],
    edge_len: &dyn Fn(usize) -> f64,
    sigma: f64,
    options: &FitOptions,
) {
    let m = theta.len();
    // The run each vertex belongs to.
    let mut owner: Vec<Option<usize>> = vec![None; m];
    for (k, r) in runs.iter().enumerate() {
        owner[r.first..=r.last]
            .iter_mut()
            .for_each(|o| *o = Some(k));
    }
    // Signed distance of q from the line through p0 and p1 (left positive), and its
    // standard deviation: q's own noise and the line's, extrapolated from p1.
    let offset = |p0: [f64; 2], p1: [f64; 2], q: [f64; 2]| {
        let l = dist(p0, p1);
        let u = [(p1[0] - p0[0]) / l, (p1[1] - p0[1]) / l];
        let d = u[0] * (q[1] - p1[1]) - u[1] * (q[0] - p1[0]);
        let t = dist(p1, q) / l;
        (d, sigma * (1.0 + (1.0 + t).powi(2) + t * t).sqrt())
    };
    let needed = options.threshold_sigmas + 1.0;
    // The two halves a window a..=b splits into, if it is a chicane.
    let halves = |a: usize, b: usize| -> Option<[Run; 2]> {
        let inner = (a..b).map(edge_len).fold(0.0f64, f64::max);
        if edge_len(a - 1) < 4.0 * inner || edge_len(b) < 4.0 * inner {
            return None;
        }
        // At most one run inside, holding one end of the window, and none across its ends.
        let held: Vec<usize> = (a..=b).filter_map(|i| owner[i]).collect();
        if held.windows(2).any(|w| w[0] != w[1]) {
            return None;
        }
        let run = held.first().map(|&k| runs[k]);
        if let Some(r) = run {
            let one_end = r.first == a || r.last == b;
            if r.first < a || r.last > b || !one_end || r.last - r.first + 1 == b - a + 1 {
                return None;
            }
        }
        let net: f64 = theta[a..=b].iter().sum();
        if net.abs() > needed * heading_sd(sigma, edge_len(a - 1), edge_len(b)) {
            return None;
        }
        let (d_out, sd_out) = offset(kp(a - 1), kp(a), kp(b));
        let (d_in, sd_in) = offset(kp(b + 1), kp(b), kp(a));
        // Parallel lines apart: the exit's line on one side of the entry's, and the
        // entry's on the same side of the exit's, seen travelling back along it.
        let z = 0.5 * (d_out + d_in) / (0.5 * (sd_out * sd_out + sd_in * sd_in)).sqrt();
        if z.abs() <= options.threshold_sigmas || d_out * d_in <= 0.0 {
            return None;
        }
        // The first half turns towards the offset.
        let sign = z.signum();
        let j = match run {
            Some(r) if r.first == a => r.last,
            Some(r) => r.first - 1,
            None => {
                let mut best = (f64::NEG_INFINITY, a);
                let mut sum = 0.0;
                for (j, t) in theta.iter().enumerate().take(b).skip(a) {
                    sum += t * sign;
                    if sum > best.0 {
                        best = (sum, j);
                    }
                }
                best.1
            }
        };
        let mut two = vec![
            Run {
                first: a,
                last: j,
                sign,
                turn: 0.0,
            },
            Run {
                first: j + 1,
                last: b,
                sign: -sign,
                turn: 0.0,
            },
        ];
        settle_runs(&mut two, theta, options);
        let agrees = run.is_none_or(|r| two.iter().any(|h| h.first == r.first && h.sign == r.sign));
        (two.len() == 2 && agrees).then(|| [two[0], two[1]])
    };
    let mut found: Vec<[Run; 2]> = Vec::new();
    for a in 1..m.saturating_sub(2) {
        for b in a + 1..(a + 6).min(m - 1) {
            let clear = |h: &[Run; 2]| {
                found
                    .iter()
                    .all(|f| h[1].last < f[0].first || h[0].first > f[1].last)
            };
            if let Some(h) = halves(a, b).filter(clear) {
                found.push(h);
            }
        }
    }
    if found.is_empty() {
        return;
    }
    // A half that a run already holds stays that run.
    for h in found.into_iter().flatten() {
        if !runs.iter().any(|r| r.first == h.first && r.last == h.last) {
            runs.push(h);
        }
    }
    runs.sort_by_key(|r| r.first);
}

/// Splits a run at an edge inside it that is a straight drawn as one edge: one more than
/// [`BRIDGE_EDGE_RATIO`] times as long as the edges on either side, across which the
/// heading turns short of what the run's curvature there predicts by more than
/// [`BRIDGE_SHORTFALL_SIGMAS`] of its noise. Inside an arc of curvature κ the two
/// vertices at an edge's ends turn κ times their shares of the edges between them, the
/// long edge's whole length included; on either side of a straight they turn only κ
/// times half their other edges. κ is taken from the vertices beyond them, inside the
/// run: a compound turn's wide arc has longer edges, and they turn it the more.
///
/// Over 1 200 synthetic hand-traced laps (seeds 7, 11, 13, 17) this cut the phantom
/// turns from 9 / 58 / 167 to 9 / 56 / 165 at 0.5 / 1 / 2 m of noise and raised recall
/// from 98.13 / 94.99 / 88.66 % to 98.16 / 95.05 / 88.71 %, the median mileage error
/// 4.50 / 6.99 / 11.46 → 4.50 / 6.94 / 11.47 % (held out, seeds 19, 23, 29, 31: 15 / 44
/// / 167 → 13 / 41 / 164 phantoms, 4.69 / 6.99 / 12.67 → 4.69 / 6.98 / 12.52 %). A lower
/// shortfall (5 deviations) or edge ratio (1.8) cut a few more phantoms but raised the
/// error at 0.5 m by 0.05 points.
fn split_at_one_edge_straights(
    runs: Vec<Run>,
    theta: &[f64],
    edge_len: &dyn Fn(usize) -> f64,
    sigma: f64,
) -> Vec<Run> {
    let share = |i: usize| 0.5 * (edge_len(i - 1) + edge_len(i));
    let mut out = Vec::with_capacity(runs.len());
    for r in runs {
        let mut first = r.first;
        for j in r.first.max(1)..r.last {
            if edge_len(j) <= BRIDGE_EDGE_RATIO * edge_len(j - 1).max(edge_len(j + 1)) {
                continue;
            }
            // The vertices beyond the edge's two, inside the run (each has a positive share).
            let (mut turned_beyond, mut share_beyond) = (0.0, 0.0);
            for i in [j - 1, j + 2] {
                if (first.max(1)..=r.last).contains(&i) {
                    turned_beyond += theta[i];
                    share_beyond += share(i);
                }
            }
            if share_beyond == 0.0 {
                continue;
            }
            let kappa = turned_beyond * r.sign / share_beyond;
            let expected = kappa * (share(j) + share(j + 1));
            let turned = (theta[j] + theta[j + 1]) * r.sign;
            let sd = heading_sd(sigma, edge_len(j - 1), edge_len(j + 1));
            if turns_like_a_straight(expected, turned, sd) {
                out.push(Run {
                    first,
                    last: j,
                    ..r
                });
                first = j + 1;
            }
        }
        out.push(Run { first, ..r });
    }
    out
}

/// Sets each run's turn from its vertices and keeps the runs that turn their own way by
/// at least `min_turn_deg`.
fn settle_runs(runs: &mut Vec<Run>, theta: &[f64], options: &FitOptions) {
    let min_turn = options.min_turn_deg.to_radians();
    for r in runs.iter_mut() {
        r.turn = theta[r.first..=r.last].iter().sum();
    }
    runs.retain(|r| r.sign * r.turn > 0.0 && r.turn.abs() >= min_turn);
}

/// Whether a vertex whose neighbours' curvature predicts a turn of `expected_rad` (signed
/// the run's way), and which turned `turned_rad` that way, falls short by more than
/// [`BRIDGE_SHORTFALL_SIGMAS`] of its heading noise `sd_rad`: a vertex on a straight.
fn turns_like_a_straight(expected_rad: f64, turned_rad: f64, sd_rad: f64) -> bool {
    expected_rad - turned_rad > BRIDGE_SHORTFALL_SIGMAS * sd_rad
}

/// Standard deviation of the heading change at a vertex between edges `a` and `b`
/// metres long, each end of each edge off by `sigma` metres.
fn heading_sd(sigma: f64, a: f64, b: f64) -> f64 {
    sigma * 2f64.sqrt() * (1.0 / (a * a) + 1.0 / (b * b)).sqrt()
}

/// Drops from either end of each run the vertices that turn short of the run's
/// curvature by more than [`BRIDGE_SHORTFALL_SIGMAS`] of their heading noise, then the
/// runs left turning less than `min_turn_deg`. A turn's end vertex, at its tangent
/// point, turns about κ times half its inner edge; one that turns far less lies on the
/// straight. Such vertices become seeds where the chord from a turn's last vertex,
/// which is not at its tangent point, meets the straight at an angle that the
/// long edges' small heading noise makes significant: two vertices of a 317 m straight
/// after a chicane, turning 1.6° and 0.5°, joined the next turn, which the split then
/// gave a 1 035 m circle over the straight.
fn trim_flat_ends(
    runs: &mut Vec<Run>,
    theta: &[f64],
    edge_len: &dyn Fn(usize) -> f64,
    sigma: f64,
    options: &FitOptions,
) {
    for r in runs.iter_mut() {
        while r.last > r.first {
            let inside: f64 = (r.first..r.last).map(edge_len).sum();
            let kappa = theta[r.first..=r.last].iter().sum::<f64>() * r.sign / inside;
            let flat = |i: usize, inner_m: f64| {
                let sd = heading_sd(sigma, edge_len(i - 1), edge_len(i));
                turns_like_a_straight(kappa * 0.5 * inner_m, theta[i] * r.sign, sd)
            };
            if flat(r.first, edge_len(r.first)) {
                r.first += 1;
            } else if flat(r.last, edge_len(r.last - 1)) {
                r.last -= 1;
            } else {
                break;
            }
        }
    }
    settle_runs(runs, theta, options);
}

/// A straight's total-least-squares line and what its uncertainty needs.
#[derive(Clone, Copy, Debug)]
struct StraightFit {
    line: Line,
    /// Residual sum of squares, m².
    rss: f64,
    /// Vertices fitted.
    count: usize,
    centroid: [f64; 2],
    /// Σ t² of the vertices along the line about their centroid, m².
    stt: f64,
    /// Where the line is a chord through its turns' end vertices: how far off the true
    /// straight those vertices lie (their variance, m², on top of the noise); else 0.
    end_var_m2: f64,
}

impl StraightFit {
    /// The line with its normal towards a turn's centre: left of the direction of
    /// `travel` for a left turn (`sign` +1), right for a right one. Judged by the
    /// travel, not by the side of the line the turn's vertices lie on: a tight corner's
    /// few vertices lie within the noise of both lines, and a 12 m corner at 1 m of noise
    /// got an exit line facing away from it, which put every tangent circle outside the
    /// corner.
    fn towards_centre(&self, travel: [f64; 2], sign: f64) -> Line {
        let l = self.line;
        // n is the left normal of the direction (n_y, −n_x).
        let along = l.n[1] * travel[0] - l.n[0] * travel[1];
        if (along >= 0.0) == (sign > 0.0) {
            l
        } else {
            Line {
                n: [-l.n[0], -l.n[1]],
                d: -l.d,
                ..l
            }
        }
    }

    /// Weight of a tangency to this line near `p` (see [`Line::weight`]).
    fn weight_at(&self, p: [f64; 2], sigma: f64) -> f64 {
        let n = self.line.n;
        let u = (p[0] - self.centroid[0]) * n[1] - (p[1] - self.centroid[1]) * n[0];
        let var = 1.0 / self.count as f64
            + if self.stt > 0.0 {
                u * u / self.stt
            } else {
                0.0
            };
        // A line whose vertices scatter more than the noise (a missed chicane, a
        // vertex of the turn taken for the straight) is that much less certain.
        let scatter = if self.count > 2 {
            (self.rss / (self.count - 2) as f64 / (sigma * sigma)).max(1.0)
        } else {
            1.0
        };
        // A chord through its turns' end vertices is that much less certain again.
        1.0 / (var * scatter * (1.0 + self.end_var_m2 / (sigma * sigma)))
    }
}

/// The directions of travel into and out of a turn: along the kept edges before its
/// first vertex and after its last (at least the thinning edge long, so noise cannot
/// reverse them).
fn travel(w: &Work, keep: &[usize], run: &Run) -> ([f64; 2], [f64; 2]) {
    let dir = |a: usize, b: usize| {
        let (p, q) = (w.pts[keep[a]], w.pts[keep[b]]);
        [q[0] - p[0], q[1] - p[1]]
    };
    let m = keep.len();
    (
        dir(run.first.saturating_sub(1), run.first.max(1)),
        dir(run.last.min(m - 2), (run.last + 1).min(m - 1)),
    )
}

/// Total-least-squares line through points.
fn fit_line(pts: &[[f64; 2]]) -> Option<StraightFit> {
    if pts.len() < 2 {
        return None;
    }
    let [mx, my] = circle::centroid(pts);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (x, y) = (p[0] - mx, p[1] - my);
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    // Direction: the principal axis; normal perpendicular to it.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let nrm = [-angle.sin(), angle.cos()];
    let d = nrm[0] * mx + nrm[1] * my;
    let (mut rss, mut stt) = (0.0, 0.0);
    for p in pts {
        rss += (nrm[0] * p[0] + nrm[1] * p[1] - d).powi(2);
        stt += ((p[0] - mx) * nrm[1] - (p[1] - my) * nrm[0]).powi(2);
    }
    Some(StraightFit {
        line: Line {
            n: nrm,
            d,
            weight: 1.0,
        },
        rss,
        count: pts.len(),
        centroid: [mx, my],
        stt,
        end_var_m2: 0.0,
    })
}

/// The largest radius a stand-in for run `k` may take: one whose tangent points lie on
/// the edges beside the run and, on an edge it shares with a neighbouring turn, on its
/// own half of it. A 24° vertex 17 m after a chicane's other half and 250 m before the
/// next turn stood in at 321 m (the path over the turn, 134 m, over its turn), reached
/// 68 m back along the chord, and squeezed the other half to nothing. Over 1 200
/// synthetic hand-traced laps (`fit-accuracy --courses 300`, seeds 7, 11, 13, 17) the
/// bound raised recall from 98.18 / 95.09 / 88.73 % to 98.40 / 95.37 / 89.03 % at 0.5
/// / 1 / 2 m of noise and cut the phantom turns from 9 / 55 / 165 to 8 / 47 / 148
/// (held out, seeds 19, 23, 29, 31: 98.02 / 94.73 / 88.45 → 98.30 / 95.00 / 88.65 %,
/// 13 / 41 / 164 → 8 / 35 / 149 phantoms). The median mileage errors fell at 0.5 and
/// 1 m (their mean over the eight seeds from 4.56 to 4.49 % and from 6.93 to 6.76 %)
/// and rose at 2 m (12.10 to 12.29 %). Bounding it on shared edges only did no better.
fn stand_in_max_radius(runs: &[Run], k: usize, edge_len: &dyn Fn(usize) -> f64) -> f64 {
    let run = &runs[k];
    let half_tan = (0.5 * run.turn.abs()).tan();
    if run.first == 0 || !(half_tan > 0.0 && half_tan.is_finite()) {
        return f64::INFINITY;
    }
    let shared_before = k > 0 && runs[k - 1].last + 1 == run.first;
    let shared_after = runs.get(k + 1).is_some_and(|n| n.first == run.last + 1);
    let reach = |edge: usize, shared: bool| {
        let e = edge_len(edge);
        if shared {
            0.5 * e
        } else {
            e
        }
    };
    let reach_m = reach(run.first - 1, shared_before).min(reach(run.last, shared_after));
    (reach_m / half_tan).max(MIN_RADIUS_M)
}

/// The tightest circle through three consecutive vertices centred on one of
/// `ends`'s (`None` where none has a vertex on either side, or all three lie on a line).
fn drawn_radius(pts: &[[f64; 2]], (first, last): (usize, usize)) -> Option<f64> {
    (first.max(1)..=last.min(pts.len().saturating_sub(2)))
        .map(|i| circle::circumradius(pts[i - 1], pts[i], pts[i + 1]))
        .filter(|r| r.is_finite())
        .min_by(f64::total_cmp)
}

/// A turn's circle from the heading change over its path: r ≈ path length / turn.
fn path_guess(pts: &[[f64; 2]], run: &Run, w: &Work, keep: &[usize]) -> ([f64; 2], f64) {
    let a = keep[run.first.saturating_sub(1)];
    let b = keep[(run.last + 1).min(keep.len() - 1)];
    let path = 0.5 * (w.s[b] - w.s[a]);
    let r = (path / run.turn.abs()).max(1.0);
    let mid = pts[pts.len() / 2];
    let k = keep[run.first].min(w.pts.len() - 2);
    let h = w.heading(k) + 0.5 * run.turn;
    let side = run.sign;
    (
        [mid[0] - side * r * h.sin(), mid[1] + side * r * h.cos()],
        r,
    )
}

/// No road a vehicle drives turns tighter than this; a fit below it is noise.
pub const MIN_RADIUS_M: f64 = 3.0;

/// Clothoid transitions are kept when they lower the turn's residual sum of squares by
/// more than this many times `ln(n)` noise variances (a BIC-like penalty for the extra
/// parameter).
const TRANSITION_GAIN: f64 = 1.0;

/// A turn is split into two circles when that lowers its residual sum of squares by more
/// than this many noise variances: the 99.9th percentile of χ² with four degrees of
/// freedom (the second circle's centre and radius and the split point, less the
/// tangency the first circle gives up), so noise alone splits one turn in a thousand.
const COMPOUND_CHI2: f64 = 18.47;

/// A turn fitted as one compound curve is split when that lowers its residual sum of
/// squares by more than this many noise variances ([`pair_split`]): the 99.9th
/// percentile of χ² with two degrees of freedom (the pair's three parameters less the
/// plain arc's one). Over 1 200 synthetic laps (seeds 7, 11, 13, 17) the turns found
/// rose from 96.49 / 92.97 / 84.99 % to 97.23 / 93.96 / 86.07 % at 0.5 / 1 / 2 m of
/// noise, the median mileage error went from 4.59 / 7.24 / 12.73 % to 4.62 / 7.20 /
/// 12.73 % and the phantom turns from 51 / 92 / 215 to 52 / 92 / 215; over 1 200 others
/// (seeds 19, 23, 29, 31), from 96.72 / 92.49 / 84.99 % to 97.33 / 93.57 / 86.10 %,
/// from 4.74 / 7.34 / 13.91 % to 4.78 / 7.25 / 13.87 %, and from 64 / 85 / 207 to
/// 64 / 85 / 209. (Measured before [`PAIR_OVER_CIRCLE_CHI2`] and the bridge of
/// [`BRIDGE_EDGE_RATIO`] were added: at 9.21, the 99th percentile, 0.1–0.3 points more
/// turns were found and the median error rose by 0.03–0.08 points.)
const PAIR_CHI2: f64 = 13.82;

/// How many noise variances a compound curve must fit the turn's own vertices better by
/// than the single circle does ([`pair_split`]), the 95th percentile of χ² with one
/// degree of freedom. Both lines of a turn may be chords through its end vertices, which
/// lie on the turn, inside its tangent points: the plain arc held to such lines is too
/// wide (47.7 m for a 40 m corner at 0.5 m of noise), and a pair with a wide first arc
/// (97 m, then 41 m) beat it by 24 noise variances, where the circle held softly to the
/// lines fitted the vertices as well as the pair (0.3).
const PAIR_OVER_CIRCLE_CHI2: f64 = 3.84;

/// How many noise variances a compound curve must fit better by than clothoid
/// transitions that passed their test ([`pair_split`]): the 99.9th percentile of χ²
/// with one degree of freedom, the pair's one parameter more.
const PAIR_OVER_TRANSITION_CHI2: f64 = 10.83;

/// The widest ratio of radii a compound curve may be split at ([`pair_split`]): past
/// it, the pair is a kink where a line missed its turn (for a 26 m and 57 m compound
/// between chords, a 3.9 m arc turning 30° into a 50 m one, that put the lap's
/// mileage loss 88 % high).
const PAIR_MAX_RATIO: f64 = 4.0;

/// The turn's own vertices each arc of a compound curve needs to be split off
/// ([`pair_split`]).
const PAIR_MIN_VERTICES: usize = 2;

/// A hand-traced turn's end vertex lies on its arc, some way past the tangent point: a
/// person puts the next vertex where the line has turned visibly (on the real traces
/// every 6–18° of heading in turns), so the vertex can lie up to a vertex spacing in,
/// `φ` of heading and `r·φ` of arc, and off the straight by `r·φ²/2`. The standard
/// deviation a chord through it is given is this fraction of the turn's mean edge times
/// its mean turn per vertex, `edge·φ ≈ r·φ²` (0.5: the offset of a vertex a whole spacing
/// in). Held tangent to a chord as if its end vertices lay on the straight, a turn drawn
/// as a few vertices over its middle came out too tight (a 94 m turn of three vertices
/// at 60 m). Over 1 200 synthetic laps (seeds 7, 11, 13, 17) the median mileage error
/// went from 5.16 / 7.17 / 13.01 % to 4.69 / 7.29 / 13.14 % at 0.5 / 1 / 2 m of noise
/// (the scale was chosen at 0.5 m, alongside a chicane rule since dropped, under which
/// 0.22, 0.35, 0.5, 0.7 and 1.0 gave 4.91, 4.73, 4.62, 4.63 and 4.79 %), and over 1 200
/// others (seeds 19, 23, 29, 31) from 5.40 / 7.34 / 14.25 % to 4.81 / 7.56 / 14.11 %.
const CHORD_END_OFFSET: f64 = 0.5;

/// The variance of the offset from the straight of the end vertices a chord runs
/// through, m² (see [`CHORD_END_OFFSET`]): the mean over the turns on either side.
fn chord_end_var_m2(
    w: &Work,
    runs: &[Run],
    ends: &[(usize, usize)],
    before: Option<usize>,
    after: Option<usize>,
    thin_edge_m: f64,
) -> f64 {
    let offset_var = |k: usize| {
        let (lo, hi) = ends[k];
        let edge_m = w.mean_edge_m(ends[k]).unwrap_or(thin_edge_m);
        let turn_per_vertex = runs[k].turn.abs() / (hi - lo + 1) as f64;
        (CHORD_END_OFFSET * edge_m * turn_per_vertex).powi(2)
    };
    let vars: Vec<f64> = before.into_iter().chain(after).map(offset_var).collect();
    if vars.is_empty() {
        0.0
    } else {
        vars.iter().sum::<f64>() / vars.len() as f64
    }
}

/// How plausible the richer of two models is when it lowers the residual sum of squares
/// by `gain` noise variances and a test keeps it above `threshold`: a logistic in half
/// the margin, as BIC weights `exp(−BIC/2)` compare.
fn plausibility(gain: f64, threshold: f64) -> f64 {
    1.0 / (1.0 + (-0.5 * (gain - threshold)).exp())
}

fn fit_circle(pts: &[[f64; 2]], lines: &[Line], guess: ([f64; 2], f64)) -> Option<circle::Circle> {
    let c = geometric(pts, lines, guess)?;
    // A fit that ran away (a turn of a few vertices that noise made nearly straight) is no fit.
    (c.radius_m < 100.0 * guess.1.max(1.0) && c.radius_m >= MIN_RADIUS_M).then_some(c)
}

#[cfg(test)]
mod tests;
