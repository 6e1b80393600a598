//! Self-checks any fitted course must pass, whatever fitter drew it: consecutive
//! segments meet, every traced vertex lies near the fitted course, no straight turns
//! like a corner, no curve turns more than a full circle, and a closed lap's segments
//! turn as far as the trace does (its winding number × 360°).
//!
//! The fitted course is drawn from each segment's own geometry: an arc from its centre,
//! radius and sweep; a clothoid from the arc it leads into or out of; a straight as the
//! total-least-squares line through the trace over its span.

use super::lines::fit_line;
use super::{FittedCourse, Pose, Segment, SegmentKind};
use crate::course::{dist, nearest_on_segment, Course};
use std::f64::consts::PI;

/// Consecutive segments must meet within this, metres.
pub const GAP_MAX_M: f64 = 0.5;
/// A traced vertex may lie this many noise deviations from the fitted course ...
pub const VERTEX_SIGMAS: f64 = 3.0;
/// ... plus this much, metres.
pub const VERTEX_SLACK_M: f64 = 1.0;
/// A straight turning more than this has swallowed a turn, degrees.
pub const STRAIGHT_TURN_MAX_DEG: f64 = 25.0;
/// No arc or transition turns more than a full circle, degrees.
pub const CURVE_TURN_MAX_DEG: f64 = 360.0;
/// A closed lap's segment turns add up to the trace's own within this, degrees.
pub const LAP_TURN_TOLERANCE_DEG: f64 = 45.0;

/// Which check failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CheckKind {
    /// A segment's end and the next one's start lie apart.
    Gap,
    /// A traced vertex lies far from the fitted course.
    VertexOff,
    /// A straight turns like a corner.
    StraightTurns,
    /// An arc or transition turns more than a full circle.
    CurveTurns,
    /// A closed lap's segments do not turn as far as its trace.
    LapTurn,
}

impl CheckKind {
    /// Every check, in the order they are reported.
    pub const ALL: [CheckKind; 5] = [
        Self::Gap,
        Self::VertexOff,
        Self::StraightTurns,
        Self::CurveTurns,
        Self::LapTurn,
    ];

    /// Its name at the edge.
    pub fn name(self) -> &'static str {
        match self {
            Self::Gap => "gap",
            Self::VertexOff => "vertex_off_course",
            Self::StraightTurns => "straight_turns",
            Self::CurveTurns => "curve_turns",
            Self::LapTurn => "lap_turn",
        }
    }
}

/// One failed check: what, where, by how much.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckFailure {
    /// The check.
    pub kind: CheckKind,
    /// The segment it concerns (the first of two for a gap), if one.
    pub segment: Option<usize>,
    /// Where along the lap, metres.
    pub at_m: f64,
    /// The measured value (metres or degrees, as the check's limit).
    pub value: f64,
    /// The limit it broke.
    pub limit: f64,
    /// One line saying it.
    pub message: String,
}

/// One segment's drawn geometry: points along it, in driving order.
struct Piece {
    points: Vec<[f64; 2]>,
}

impl Piece {
    fn start(&self) -> [f64; 2] {
        self.points[0]
    }
    fn end(&self) -> [f64; 2] {
        *self.points.last().expect("a piece has points")
    }
    fn distance(&self, q: [f64; 2]) -> f64 {
        if self.points.len() == 1 {
            return dist(q, self.points[0]);
        }
        self.points
            .windows(2)
            .map(|w| dist(q, nearest_on_segment(q, w[0], w[1]).0))
            .fold(f64::INFINITY, f64::min)
    }
}

fn rotate(p: [f64; 2], about: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    let (x, y) = (p[0] - about[0], p[1] - about[1]);
    [about[0] + c * x - s * y, about[1] + s * x + c * y]
}

/// An arc's points: from where the trace's point at its start lies about its centre,
/// through its sweep.
fn arc_points(course: &Course, s: &Segment, c: [f64; 2], r: f64) -> Vec<[f64; 2]> {
    let p0 = course.point_at(s.start_m);
    let a0 = (p0[1] - c[1]).atan2(p0[0] - c[0]);
    let start = [c[0] + r * a0.cos(), c[1] + r * a0.sin()];
    let n = ((s.turn_rad.abs().to_degrees() / 2.0).ceil() as usize).clamp(2, 4000);
    (0..=n)
        .map(|k| rotate(start, c, s.turn_rad * k as f64 / n as f64))
        .collect()
}

/// A clothoid of `length` whose curvature runs linearly from `k0` to `k1`, from `p`
/// heading `h`; backwards (ending at `p` with heading `h`) when `back`: then drawn from
/// `p` the other way round (heading reversed, curvature negated) and turned about.
fn clothoid_points(
    p: [f64; 2],
    h: f64,
    k0: f64,
    k1: f64,
    length: f64,
    back: bool,
) -> Vec<[f64; 2]> {
    let pose = |heading_rad, curvature_start, curvature_end| Pose {
        start: p,
        heading_rad,
        path_length_m: length,
        curvature_start,
        curvature_end,
    };
    if back {
        let mut pts = super::chain::pose_points(&pose(h + PI, -k1, -k0));
        pts.reverse();
        pts
    } else {
        super::chain::pose_points(&pose(h, k0, k1))
    }
}

/// Heading at the end of an arc drawn by `points` turning `turn_rad` (its tangent).
fn arc_heading(points: &[[f64; 2]], c: [f64; 2], turn_rad: f64, at_end: bool) -> f64 {
    let p = if at_end {
        *points.last().expect("points")
    } else {
        points[0]
    };
    (p[1] - c[1]).atan2(p[0] - c[0]) + turn_rad.signum() * PI / 2.0
}

/// Points along each segment, in order, as the checks draw them.
pub(super) fn drawn(course: &Course, fitted: &FittedCourse) -> Vec<Vec<[f64; 2]>> {
    pieces(course, fitted)
        .into_iter()
        .map(|p| p.points)
        .collect()
}

/// Each segment's drawn geometry, in order: its exact place where the fit gives one.
fn pieces(course: &Course, fitted: &FittedCourse) -> Vec<Piece> {
    let segs = &fitted.segments;
    if segs.iter().all(|s| s.pose.is_some()) {
        return segs
            .iter()
            .map(|s| Piece {
                points: super::chain::pose_points(&s.pose.expect("every pose")),
            })
            .collect();
    }
    let mut out: Vec<Option<Piece>> = segs
        .iter()
        .map(|s| match (s.kind, s.centre, s.radius_m) {
            (SegmentKind::Arc, Some(c), Some(r)) => Some(Piece {
                points: arc_points(course, s, c, r),
            }),
            (SegmentKind::Straight, ..) | (SegmentKind::Arc, ..) => {
                let pts = course.stretch(s.start_m, s.end_m);
                let (a, b) = (pts[0], *pts.last().expect("a stretch has ends"));
                let points = match fit_line(&pts) {
                    Some(f) if pts.len() > 2 => {
                        // The ends projected onto the line.
                        let n = f.line.n;
                        let on = |p: [f64; 2]| {
                            let off = n[0] * p[0] + n[1] * p[1] - f.line.d;
                            [p[0] - off * n[0], p[1] - off * n[1]]
                        };
                        vec![on(a), on(b)]
                    }
                    _ => vec![a, b],
                };
                Some(Piece { points })
            }
            (SegmentKind::Transition, ..) => None,
        })
        .collect();
    // Clothoids: each meets the arc it leads into (or out of) at its end, tangent and
    // at its curvature, and eases to none at its other end.
    let n = segs.len();
    for i in 0..n {
        if segs[i].kind != SegmentKind::Transition {
            continue;
        }
        let s = &segs[i];
        let k = s.turn_rad.signum() / s.radius_m.unwrap_or(f64::INFINITY);
        let next = (i + 1 < n).then(|| i + 1);
        let prev = i.checked_sub(1);
        let arc = |j: Option<usize>| {
            j.filter(|&j| segs[j].kind == SegmentKind::Arc && segs[j].centre.is_some())
        };
        out[i] = Some(Piece {
            points: if let (Some(j), Some(p)) = (arc(next), out[next.unwrap_or(0)].as_ref()) {
                let c = segs[j].centre.expect("an arc's centre");
                let h = arc_heading(&p.points, c, segs[j].turn_rad, false);
                clothoid_points(p.start(), h, 0.0, k, s.length_m, true)
            } else if let (Some(j), Some(p)) = (arc(prev), prev.and_then(|j| out[j].as_ref())) {
                let c = segs[j].centre.expect("an arc's centre");
                let h = arc_heading(&p.points, c, segs[j].turn_rad, true);
                clothoid_points(p.end(), h, k, 0.0, s.length_m, false)
            } else {
                course.stretch(s.start_m, s.end_m)
            },
        });
    }
    out.into_iter()
        .map(|p| p.expect("every segment drawn"))
        .collect()
}

/// The trace's own heading change: its winding number × 2π for a closed lap, radians.
pub fn trace_turn_rad(course: &Course) -> f64 {
    let p = &course.points;
    let n = p.len();
    if n < 3 || !course.closed {
        return 0.0;
    }
    let heading = |k: usize| {
        let (a, b) = (p[k % n], p[(k + 1) % n]);
        (b[1] - a[1]).atan2(b[0] - a[0])
    };
    let total: f64 = (0..n)
        .map(|k| super::wrap(heading(k + 1) - heading(k)))
        .sum();
    (total / (2.0 * PI)).round() * 2.0 * PI
}

/// The checks `fitted` fails, given the trace's noise deviation `noise_m`; empty when
/// it passes them all. A vertex far off the course is reported once per segment, at
/// its farthest.
pub fn check(course: &Course, fitted: &FittedCourse, noise_m: f64) -> Vec<CheckFailure> {
    let segs = &fitted.segments;
    let mut out = Vec::new();
    if segs.is_empty() || course.points.len() < 2 {
        return out;
    }
    let drawn = pieces(course, fitted);
    let n = segs.len();
    // Gaps between consecutive segments (round the line on a closed lap).
    let pairs = if fitted.closed && n > 1 { n } else { n - 1 };
    for i in 0..pairs {
        let j = (i + 1) % n;
        let gap = dist(drawn[i].end(), drawn[j].start());
        if gap > GAP_MAX_M {
            out.push(CheckFailure {
                kind: CheckKind::Gap,
                segment: Some(i),
                at_m: segs[i].end_m.rem_euclid(fitted.length_m.max(1e-9)),
                value: gap,
                limit: GAP_MAX_M,
                message: format!(
                    "segment {i} ({}) ends {gap:.1} m from where segment {j} ({}) starts, at {:.0} m",
                    segs[i].kind.name(),
                    segs[j].kind.name(),
                    segs[i].end_m
                ),
            });
        }
    }
    // Vertices far from the fitted course: each is judged against its own segment and
    // the two beside it.
    let limit_m = VERTEX_SIGMAS * noise_m + VERTEX_SLACK_M;
    let mut worst: Vec<Option<(usize, f64, f64)>> = vec![None; n];
    let mut s_vertex = 0.0;
    for (k, &q) in course.points.iter().enumerate() {
        if k > 0 {
            s_vertex += dist(course.points[k - 1], q);
        }
        let own = segs
            .partition_point(|s| s.start_m <= s_vertex)
            .saturating_sub(1);
        let beside = if fitted.closed {
            [Some((own + n - 1) % n), Some(own), Some((own + 1) % n)]
        } else {
            [
                own.checked_sub(1),
                Some(own),
                (own + 1 < n).then_some(own + 1),
            ]
        };
        let d = beside
            .into_iter()
            .flatten()
            .map(|j| drawn[j].distance(q))
            .fold(f64::INFINITY, f64::min);
        if d > limit_m && worst[own].is_none_or(|w| d > w.1) {
            worst[own] = Some((k, d, s_vertex));
        }
    }
    for (i, w) in worst.iter().enumerate() {
        if let Some((k, d, s)) = *w {
            out.push(CheckFailure {
                kind: CheckKind::VertexOff,
                segment: Some(i),
                at_m: s,
                value: d,
                limit: limit_m,
                message: format!(
                    "trace vertex {k} at {s:.0} m lies {d:.1} m from the fitted course (segment {i}, {}), more than {limit_m:.1} m",
                    segs[i].kind.name()
                ),
            });
        }
    }
    // Turns.
    for (i, s) in segs.iter().enumerate() {
        let deg = s.turn_rad.to_degrees();
        let (kind, limit) = match s.kind {
            SegmentKind::Straight => (CheckKind::StraightTurns, STRAIGHT_TURN_MAX_DEG),
            _ => (CheckKind::CurveTurns, CURVE_TURN_MAX_DEG),
        };
        if deg.abs() > limit {
            out.push(CheckFailure {
                kind,
                segment: Some(i),
                at_m: s.start_m,
                value: deg,
                limit,
                message: format!(
                    "segment {i} ({}) at {:.0}–{:.0} m turns {deg:.0}°, more than {limit:.0}°",
                    s.kind.name(),
                    s.start_m,
                    s.end_m
                ),
            });
        }
    }
    if fitted.closed {
        let total: f64 = segs.iter().map(|s| s.turn_rad).sum::<f64>().to_degrees();
        let own = trace_turn_rad(course).to_degrees();
        if (total - own).abs() > LAP_TURN_TOLERANCE_DEG {
            out.push(CheckFailure {
                kind: CheckKind::LapTurn,
                segment: None,
                at_m: 0.0,
                value: total,
                limit: LAP_TURN_TOLERANCE_DEG,
                message: format!(
                    "the segments turn {total:.0}° in all where the traced lap turns {own:.0}° (more than {LAP_TURN_TOLERANCE_DEG:.0}° apart)"
                ),
            });
        }
    }
    out
}

/// One line per failed check: how often, and its worst case.
pub fn summarise(failed: &[CheckFailure]) -> Vec<String> {
    CheckKind::ALL
        .iter()
        .filter_map(|&k| {
            let of: Vec<&CheckFailure> = failed.iter().filter(|c| c.kind == k).collect();
            let worst = of
                .iter()
                .max_by(|a, b| a.value.abs().total_cmp(&b.value.abs()))?;
            Some(if of.len() == 1 {
                format!("fit check {}: {}", k.name(), worst.message)
            } else {
                format!(
                    "fit check {}: {} failures, the worst: {}",
                    k.name(),
                    of.len(),
                    worst.message
                )
            })
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::fit::tests::course;
    use crate::fit::Direction;

    /// A stadium lap, anticlockwise: 100 m straights, 30 m half circles, a vertex every
    /// few metres; its exact fit; and the lap distance of each segment's start.
    pub(crate) fn stadium() -> (Course, FittedCourse) {
        let r = 30.0;
        let mut pts = Vec::new();
        let mut ends = vec![0];
        for i in 0..20 {
            pts.push([5.0 * i as f64, -r]);
        }
        ends.push(pts.len());
        for i in 0..30 {
            let a = -PI / 2.0 + PI * i as f64 / 30.0;
            pts.push([100.0 + r * a.cos(), r * a.sin()]);
        }
        ends.push(pts.len());
        for i in 0..20 {
            pts.push([100.0 - 5.0 * i as f64, r]);
        }
        ends.push(pts.len());
        for i in 0..30 {
            let a = PI / 2.0 + PI * i as f64 / 30.0;
            pts.push([r * a.cos(), r * a.sin()]);
        }
        let c = course(pts.clone(), true);
        let mut s = vec![0.0];
        for k in 1..=pts.len() {
            s.push(s[k - 1] + dist(pts[k - 1], pts[k % pts.len()]));
        }
        let at = |i: usize| s[ends.get(i).copied().unwrap_or(pts.len())];
        let seg = |i: usize, arc: Option<[f64; 2]>| Segment {
            index: i,
            kind: if arc.is_some() {
                SegmentKind::Arc
            } else {
                SegmentKind::Straight
            },
            direction: Direction::Left,
            radius_m: arc.map(|_| r),
            radius_se_m: arc.map(|_| 0.1),
            centre: arc,
            length_m: at(i + 1) - at(i),
            turn_rad: if arc.is_some() { PI } else { 0.0 },
            start_m: at(i),
            end_m: at(i + 1),
            rms_m: 0.0,
            pose: None,
        };
        let segments = vec![
            seg(0, None),
            seg(1, Some([100.0, 0.0])),
            seg(2, None),
            seg(3, Some([0.0, 0.0])),
        ];
        let fitted = FittedCourse {
            length_m: c.length_m,
            closed: true,
            segments,
            noise_m: 0.0,
            replicates: Vec::new(),
        };
        (c, fitted)
    }

    fn kinds(failed: &[CheckFailure]) -> Vec<CheckKind> {
        let mut k: Vec<CheckKind> = failed.iter().map(|f| f.kind).collect();
        k.dedup();
        k
    }

    #[test]
    fn an_exact_fit_passes_every_check() {
        let (c, f) = stadium();
        assert_eq!(check(&c, &f, 0.5), vec![]);
    }

    #[test]
    fn an_arc_off_its_place_leaves_gaps_and_vertices_behind() {
        let (c, mut f) = stadium();
        f.segments[1].centre = Some([100.0, 3.0]);
        let failed = check(&c, &f, 0.5);
        assert_eq!(
            kinds(&failed),
            vec![CheckKind::Gap, CheckKind::VertexOff],
            "{failed:?}"
        );
        assert!(failed.iter().all(|x| x.segment.is_some()));
    }

    #[test]
    fn turns_past_their_limits_are_named() {
        let (c, mut f) = stadium();
        f.segments[0].turn_rad = 30f64.to_radians();
        assert_eq!(kinds(&check(&c, &f, 0.5)), vec![CheckKind::StraightTurns]);
        let (c, mut f) = stadium();
        // The same circle swept once more round: it still meets its neighbours.
        f.segments[1].turn_rad = 3.0 * PI;
        let failed = check(&c, &f, 0.5);
        assert_eq!(
            kinds(&failed),
            vec![CheckKind::CurveTurns, CheckKind::LapTurn],
            "{failed:?}"
        );
        assert!(failed[0].message.contains("540°"), "{}", failed[0].message);
    }

    #[test]
    fn a_figure_eight_turns_none_and_a_loop_a_full_circle() {
        let circle: Vec<[f64; 2]> = (0..36)
            .map(|i| {
                let a = 2.0 * PI * i as f64 / 36.0;
                [50.0 * a.cos(), 50.0 * a.sin()]
            })
            .collect();
        assert!((trace_turn_rad(&course(circle.clone(), true)) - 2.0 * PI).abs() < 1e-9);
        let rev: Vec<[f64; 2]> = circle.iter().rev().copied().collect();
        assert!((trace_turn_rad(&course(rev, true)) + 2.0 * PI).abs() < 1e-9);
        // A lemniscate: one lobe each way.
        let eight: Vec<[f64; 2]> = (0..72)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / 72.0;
                [100.0 * t.sin(), 50.0 * (2.0 * t).sin()]
            })
            .collect();
        assert_eq!(trace_turn_rad(&course(eight, true)), 0.0);
    }

    #[test]
    fn the_summary_gives_a_line_per_check_with_its_worst() {
        let (c, mut f) = stadium();
        f.segments[0].turn_rad = 30f64.to_radians();
        f.segments[2].turn_rad = -40f64.to_radians();
        let lines = summarise(&check(&c, &f, 0.5));
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(
            lines[0].contains("2 failures") && lines[0].contains("-40°"),
            "{lines:?}"
        );
    }
}
