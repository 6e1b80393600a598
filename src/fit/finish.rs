//! From fitted arcs to segments: degenerate arcs join the straights
//! ([`merge_degenerate`]), straights turn from one curve to the next
//! ([`turn_straights`]), and segments are labelled and indexed ([`relabel`]).

use super::*;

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
pub(super) fn merge_degenerate(
    raw: Vec<Segment>,
    options: &FitOptions,
    hand: bool,
) -> Vec<Segment> {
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
pub(super) fn curved_headings(segs: &[Segment], w: &Work) -> Vec<Option<(f64, f64)>> {
    let arc = |s: &Segment| {
        let c = s.centre.expect("an arc has a centre");
        let p = point_at(w, s.start_m);
        let side = if s.direction == Direction::Left {
            1.0
        } else {
            -1.0
        };
        let h_in = bearing(c, p) + side * 0.5 * PI;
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
pub(super) fn chord_heading(s: &Segment, w: &Work) -> f64 {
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
pub(super) fn turn_straights(segs: &mut [Segment], w: &Work) {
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
pub(super) fn relabel(mut raw: Vec<Segment>, w: &Work) -> Vec<Segment> {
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

pub(super) fn point_at(w: &Work, s: f64) -> [f64; 2] {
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
