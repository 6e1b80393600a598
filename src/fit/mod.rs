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
//!    rest, so the segments' lengths add up to the course length exactly. Where two
//!    turns' arcs overlap, neither reaches over the other turn's end vertex, and they
//!    meet halfway across what overlap is left. On a hand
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
pub mod chain;
pub mod checks;
pub mod circle;
pub mod partition;
pub mod sbend;
pub mod transition;
pub mod twoarc;

mod chicane;
mod finish;
mod lines;
mod pairs;
mod runs;
mod split;
mod work;

use chicane::*;
use finish::*;
use lines::*;
use pairs::*;
pub use runs::WINDOW_RELIEF_SIGMAS;
use runs::*;
use split::*;
pub use work::LOGGED_SMOOTH_RADIUS_M;
use work::*;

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
    /// How to fit: the rule-based fitter, by default; the experiments of issue 35
    /// (see the README, *Fitting*) otherwise.
    pub method: FitMethod,
}

/// Which fitter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FitMethod {
    /// The rule-based fitter this module describes.
    #[default]
    Rules,
    /// Experimental: its segments then refined as one G1 chain over the whole lap
    /// ([`chain`]): joins them, but cannot mend a wrong segmentation.
    RulesChain,
    /// Experimental: a fresh fit, the heading profile optimally partitioned
    /// ([`partition`]) and then refined as one chain; far behind the rules on
    /// synthetic laps so far.
    Partition,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            noise_m: 1.0,
            min_turn_deg: 10.0,
            threshold_sigmas: 3.0,
            bootstrap_replicates: bootstrap::REPLICATES,
            method: FitMethod::Rules,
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

impl SegmentKind {
    /// Its name at the edge: `straight`, `arc` or `transition`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Straight => "straight",
            Self::Arc => "arc",
            Self::Transition => "transition",
        }
    }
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
    /// Where the segment lies exactly, when the fit drew the lap as one chain.
    pub pose: Option<Pose>,
}

/// A segment's exact place: its start, heading and path length, and its curvature at
/// both ends (equal on an arc, none on a straight, linear between on a clothoid).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Start point, metres in the course frame.
    pub start: [f64; 2],
    /// Heading at the start, radians anticlockwise from +x.
    pub heading_rad: f64,
    /// Length along the fitted path, metres.
    pub path_length_m: f64,
    /// Signed curvature at the start (positive: left), 1/m.
    pub curvature_start: f64,
    /// Signed curvature at the end, 1/m.
    pub curvature_end: f64,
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
    match options.method {
        FitMethod::Rules => {}
        FitMethod::RulesChain => {
            if let Some(segs) = chain::refine(course, &fitted, options.noise_m) {
                fitted.segments = segs;
            }
        }
        FitMethod::Partition => {
            if let Some(f) = chain::fit_partitioned(course, options.noise_m) {
                fitted = f;
            }
        }
    }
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
    // Neighbouring arcs must not overlap. Where two turns' arcs do, neither reaches over
    // the other's end vertex, which is that turn's: held tangent to a chord through the
    // vertices where a chicane's halves meet, one half's arc can end past the other's
    // vertex, and halving the overlap then left the other half a metre or so.
    for k in 1..arcs.len() {
        if arcs[k - 1].s_out > arcs[k].s_in && arcs[k - 1].run_index != arcs[k].run_index {
            let next_first = w.s[keep[arcs[k].run.first]];
            let prev_last = w.s[keep[arcs[k - 1].run.last]];
            // Runs follow one another: `prev_last < next_first`.
            arcs[k - 1].s_out = arcs[k - 1].s_out.min(next_first);
            arcs[k].s_in = arcs[k].s_in.max(prev_last);
        }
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
            pose: None,
        }
    };
    for a in &arcs {
        if a.s_in > cursor + 1e-9 {
            raw.push(straight(cursor, a.s_in, lines[a.run_index]));
        }
        let c = &a.circle;
        let ang = |s: f64| bearing(c.centre, point_at(&w, s));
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
        let direction = direction_of(a.run.sign);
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
                    pose: None,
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
            pose: None,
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
