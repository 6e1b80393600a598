//! Finding turns on the working polyline: heading changes, the windows that seed
//! turns and the runs they grow into ([`find_runs`]), chicanes whose halves cancel
//! ([`find_chicanes`]), and runs split at straights drawn as one edge.

use super::*;

/// A turn found on the working polyline: kept-vertex positions `first..=last`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Run {
    pub(super) first: usize,
    pub(super) last: usize,
    pub(super) sign: f64,
    pub(super) turn: f64,
}

impl Run {
    /// The turn as a compound pair to fit to `points` between its `entry` and `exit` lines.
    pub(super) fn pair<'a>(
        &self,
        points: &'a [[f64; 2]],
        entry: Line,
        exit: Line,
    ) -> twoarc::Pair<'a> {
        twoarc::Pair {
            points,
            entry,
            exit,
            sign: self.sign,
            turn_hint: self.turn,
        }
    }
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
pub(super) const MAX_BEND_RADIUS_M: f64 = 2000.0;

/// How many of its own heading deviations a vertex between two runs of one sign may
/// turn short of their curvature and still be bridged as one turn (see `find_runs`).
/// Measured on 600 synthetic hand-traced laps (`fit-accuracy --courses 300`, seeds 7
/// and 11): at 0.5 m of noise, 8 cut the phantom turns from 71 to 59. 5 did as well,
/// but the refits of a plain 40 m corner then split it more often, and their spread
/// doubled (`the_bootstrap_spread_matches_the_analytic_error_...`); 3 also raised
/// the median mileage error at 2 m of noise from 16 % to 18.5 %.
pub(super) const BRIDGE_SHORTFALL_SIGMAS: f64 = 8.0;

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
pub(super) const BRIDGE_EDGE_RATIO: f64 = 2.5;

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
pub(super) fn find_runs(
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
pub(super) fn heading_changes(m: usize, kp: &dyn Fn(usize) -> [f64; 2]) -> Vec<f64> {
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
pub(super) fn find_chicanes(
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
pub(super) fn split_at_one_edge_straights(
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
pub(super) fn settle_runs(runs: &mut Vec<Run>, theta: &[f64], options: &FitOptions) {
    let min_turn = options.min_turn_deg.to_radians();
    for r in runs.iter_mut() {
        r.turn = theta[r.first..=r.last].iter().sum();
    }
    runs.retain(|r| r.sign * r.turn > 0.0 && r.turn.abs() >= min_turn);
}

/// Whether a vertex whose neighbours' curvature predicts a turn of `expected_rad` (signed
/// the run's way), and which turned `turned_rad` that way, falls short by more than
/// [`BRIDGE_SHORTFALL_SIGMAS`] of its heading noise `sd_rad`: a vertex on a straight.
pub(super) fn turns_like_a_straight(expected_rad: f64, turned_rad: f64, sd_rad: f64) -> bool {
    expected_rad - turned_rad > BRIDGE_SHORTFALL_SIGMAS * sd_rad
}

/// Standard deviation of the heading change at a vertex between edges `a` and `b`
/// metres long, each end of each edge off by `sigma` metres.
pub(super) fn heading_sd(sigma: f64, a: f64, b: f64) -> f64 {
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
pub(super) fn trim_flat_ends(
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
