//! Compound turns as one curve of two arcs with a common tangent ([`twoarc`]): a split
//! turn joined into a pair ([`join_pairs`]), and a turn left whole tested against one
//! ([`pair_split`]).

use super::*;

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
pub(super) fn join_pairs(arcs: &mut [ArcFit], turns: &Turns, sigma: f64) {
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
pub(super) fn pair_split(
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

/// Where a fitted pair's guesses put the junction: these shares of the turn go to its
/// first arc.
pub(super) const SHARE_GUESSES: [f64; 3] = [0.3, 0.5, 0.7];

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
pub(super) const PAIR_CHI2: f64 = 13.82;

/// How many noise variances a compound curve must fit the turn's own vertices better by
/// than the single circle does ([`pair_split`]), the 95th percentile of χ² with one
/// degree of freedom. Both lines of a turn may be chords through its end vertices, which
/// lie on the turn, inside its tangent points: the plain arc held to such lines is too
/// wide (47.7 m for a 40 m corner at 0.5 m of noise), and a pair with a wide first arc
/// (97 m, then 41 m) beat it by 24 noise variances, where the circle held softly to the
/// lines fitted the vertices as well as the pair (0.3).
pub(super) const PAIR_OVER_CIRCLE_CHI2: f64 = 3.84;

/// How many noise variances a compound curve must fit better by than clothoid
/// transitions that passed their test ([`pair_split`]): the 99.9th percentile of χ²
/// with one degree of freedom, the pair's one parameter more.
pub(super) const PAIR_OVER_TRANSITION_CHI2: f64 = 10.83;

/// The widest ratio of radii a compound curve may be split at ([`pair_split`]): past
/// it, the pair is a kink where a line missed its turn (for a 26 m and 57 m compound
/// between chords, a 3.9 m arc turning 30° into a 50 m one, that put the lap's
/// mileage loss 88 % high).
pub(super) const PAIR_MAX_RATIO: f64 = 4.0;

/// The turn's own vertices each arc of a compound curve needs to be split off
/// ([`pair_split`]).
pub(super) const PAIR_MIN_VERTICES: usize = 2;
