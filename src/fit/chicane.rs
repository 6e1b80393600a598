//! A chicane's poorly drawn half refitted touching its other half
//! ([`touch_chicane_halves`]).

use super::*;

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
pub(super) const CHICANE_JUNCTION_EDGES: f64 = 3.0;

/// Vertices a chicane half may have for [`touch_chicane_halves`] to refit it.
pub(super) const TOUCHING_MAX_POINTS: usize = 3;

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
pub(super) fn touch_chicane_halves(
    arcs: &mut [ArcFit],
    c: &Turns,
    chords: &[Option<Vec<usize>>],
    sigma: f64,
) {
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
pub(super) struct TouchingRefit {
    pub(super) fit: sbend::Touching,
    /// The vertices it is fitted to: its own and those between the halves.
    pub(super) n_points: usize,
    /// Where, along the working polyline, it meets the other half and its straight.
    pub(super) s_junction: f64,
    pub(super) s_tangent: f64,
}

/// Run `p`'s half of a chicane refitted as the circle that touches `other`'s and is
/// tangent to its own straight (`after`: it follows the other half), where that fits as
/// well as the noise allows and its vertices hold its radius to better than its own
/// size. `between` holds the vertices of the chord between the halves.
pub(super) fn touching_refit(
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
