//! The whole lap refined jointly as one G1-continuous chain of straights, arcs and
//! clothoids, by least squares over every traced vertex (Levenberg–Marquardt).
//!
//! Each piece has its own start pose, its length and, for an arc, its curvature; a
//! clothoid runs linearly between the curvatures of the pieces beside it. Stiff
//! residuals join each piece's end to the next one's start, position and heading (a
//! closed lap's last to its first), so the chain is continuous and tangent to a
//! hundredth of the noise, and each piece's parameters touch only its neighbours' rows:
//! the normal equations are banded (multiple shooting). Each vertex's residual is its
//! signed distance from the chain along the normal at its foot, found again after every
//! step.

use super::{FittedCourse, Pose, Segment, SegmentKind};
use crate::course::{dist, Course};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Vertices the refinement weighs at most: beyond, an even subset (its cost goes as
/// vertices × parameters, and a dense trace's vertices add no information past this).
const MAX_VERTICES: usize = 3000;
/// The joins' weight against a vertex's (per noise deviation), raised in these steps so
/// the vertices shape the pieces before the joins pull them shut (to a hundredth of the
/// noise at the last): stiff joins from the start twist pieces to meet.
const JOIN_WEIGHTS: [f64; 3] = [1.0, 10.0, 100.0];
/// Length scale turning the heading closure into metres.
const HEADING_SCALE_M: f64 = 10.0;
/// How stiffly a kept curvature is held, per unit of relative change.
const HELD_WEIGHT: f64 = 1e3;
/// Levenberg–Marquardt iterations at most.
const MAX_ITERATIONS: usize = 40;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Straight,
    Arc,
    Clothoid,
}

/// Where each piece starts, and its curvature at both ends.
#[derive(Clone, Copy, Debug)]
struct Placed {
    start: [f64; 2],
    heading: f64,
    length: f64,
    k0: f64,
    k1: f64,
}

/// `sin(x)/x`, stable at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1], four points.
const GL: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

impl Placed {
    /// Point and heading `s` metres into the piece.
    fn at(&self, s: f64) -> ([f64; 2], f64) {
        let c = (self.k1 - self.k0) / self.length.max(1e-12);
        let heading = self.heading + self.k0 * s + 0.5 * c * s * s;
        if c.abs() * s < 1e-12 {
            // Straight or arc: the chord, exactly.
            let half = 0.5 * self.k0 * s;
            let chord = s * sinc(half);
            let dir = self.heading + half;
            return (
                [
                    self.start[0] + chord * dir.cos(),
                    self.start[1] + chord * dir.sin(),
                ],
                heading,
            );
        }
        // A clothoid: the heading's integral by Gauss–Legendre on pieces turning at
        // most 0.2 rad each.
        let turn = (self.k0 * s).abs() + (0.5 * c * s * s).abs();
        let parts = ((turn / 0.2).ceil() as usize).clamp(1, 64);
        let h = s / parts as f64;
        let (mut x, mut y) = (self.start[0], self.start[1]);
        for p in 0..parts {
            let mid = (p as f64 + 0.5) * h;
            for (u, w) in GL {
                let t = mid + 0.5 * h * u;
                let th = self.heading + self.k0 * t + 0.5 * c * t * t;
                x += 0.5 * h * w * th.cos();
                y += 0.5 * h * w * th.sin();
            }
        }
        ([x, y], heading)
    }

    fn end(&self) -> ([f64; 2], f64) {
        self.at(self.length)
    }

    /// Points along it at most half a metre or 2° apart (at most `max` + 1), each with
    /// its fraction of the length.
    fn samples(&self, max: usize) -> Vec<(f64, [f64; 2])> {
        let turn = self.k0.abs().max(self.k1.abs()) * self.length;
        let n = ((self.length / 0.5).max(turn / 0.035).ceil() as usize).clamp(1, max);
        (0..=n)
            .map(|k| {
                let f = k as f64 / n as f64;
                (f, self.at(f * self.length).0)
            })
            .collect()
    }
}

/// Points along a segment's exact place, at most half a metre or 2° apart.
pub(super) fn pose_points(p: &Pose) -> Vec<[f64; 2]> {
    let placed = Placed {
        start: p.start,
        heading: p.heading_rad,
        length: p.path_length_m,
        k0: p.curvature_start,
        k1: p.curvature_end,
    };
    placed.samples(20_000).into_iter().map(|s| s.1).collect()
}

/// The parameters: piece `i`'s from `offset[i]`, its start `x`, `y`, heading `θ`, then
/// `ln L` and, for an arc, its curvature.
#[derive(Clone)]
struct Model {
    kinds: Vec<Kind>,
    offset: Vec<usize>,
    closed: bool,
    params: usize,
    /// The joins' weight now (one of [`JOIN_WEIGHTS`]).
    join_weight: f64,
    /// Each arc's curvature as its circle fit found it, and how far the chain may move
    /// it (a standard deviation): the fit's own standard error, doubled in variance
    /// since the chain weighs the same vertices again; an arc whose radius its vertices
    /// do not hold (a corner of a vertex or two) keeps the rules' stand-in, else the
    /// chain would pull it through its vertices' noise.
    held: Vec<Option<(f64, f64)>>,
    /// The log of the longest a piece may grow (the lap's own length).
    max_ln_length: f64,
}

impl Model {
    fn new(kinds: Vec<Kind>, closed: bool) -> Self {
        let n = kinds.len();
        let mut offset = Vec::with_capacity(kinds.len());
        let mut next = 0;
        for k in &kinds {
            offset.push(next);
            next += if *k == Kind::Arc { 5 } else { 4 };
        }
        Self {
            kinds,
            offset,
            closed,
            params: next,
            join_weight: JOIN_WEIGHTS[0],
            held: vec![None; n],
            max_ln_length: f64::INFINITY,
        }
    }

    fn len(&self) -> usize {
        self.kinds.len()
    }

    fn prev(&self, i: usize) -> Option<usize> {
        match i {
            0 if self.closed => Some(self.len() - 1),
            0 => None,
            _ => Some(i - 1),
        }
    }

    fn next(&self, i: usize) -> Option<usize> {
        if i + 1 < self.len() {
            Some(i + 1)
        } else {
            self.closed.then_some(0)
        }
    }

    /// The parameters of piece `i`.
    fn columns(&self, i: usize) -> std::ops::Range<usize> {
        self.offset[i]..self.offset.get(i + 1).copied().unwrap_or(self.params)
    }

    fn kappa(&self, x: &DVector<f64>, i: usize) -> f64 {
        if self.kinds[i] == Kind::Arc {
            x[self.offset[i] + 4]
        } else {
            0.0
        }
    }

    fn piece(&self, x: &DVector<f64>, i: usize) -> Placed {
        let o = self.offset[i];
        // A clothoid eases between its neighbours' curvatures (an arc's, or none).
        let side = |j: Option<usize>| {
            j.filter(|&j| self.kinds[j] == Kind::Arc)
                .map_or(0.0, |j| self.kappa(x, j))
        };
        let (k0, k1) = match self.kinds[i] {
            Kind::Straight => (0.0, 0.0),
            Kind::Arc => (self.kappa(x, i), self.kappa(x, i)),
            Kind::Clothoid => (side(self.prev(i)), side(self.next(i))),
        };
        Placed {
            start: [x[o], x[o + 1]],
            heading: x[o + 2],
            length: x[o + 3].exp(),
            k0,
            k1,
        }
    }

    /// Whether every piece is one a course can have: no tighter than
    /// [`super::MIN_RADIUS_M`], no longer than the whole lap it came from, and no arc
    /// round more than once.
    fn plausible(&self, x: &DVector<f64>) -> bool {
        (0..self.len()).all(|i| {
            let o = self.offset[i];
            let k = self.kappa(x, i).abs();
            x[o + 3] <= self.max_ln_length
                && k <= 1.0 / super::MIN_RADIUS_M
                && k * x[o + 3].exp() <= 2.0 * PI
        })
    }

    /// The pieces whose parameters a block of piece `i` reads: itself and its
    /// neighbours.
    fn around(&self, i: usize) -> Vec<usize> {
        let mut v = vec![i];
        v.extend(self.prev(i));
        v.extend(self.next(i));
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// The vertices each piece answers for: (vertex, fraction of the piece's length).
type Feet = Vec<Vec<(usize, f64)>>;

/// Each vertex's foot on the chain: the nearest point of its piece or the two beside.
fn feet(model: &Model, x: &DVector<f64>, pts: &[[f64; 2]], own: &[usize]) -> Feet {
    let n = model.len();
    let samples: Vec<Vec<(f64, [f64; 2])>> =
        (0..n).map(|i| model.piece(x, i).samples(4000)).collect();
    let mut out: Feet = vec![Vec::new(); n];
    for (j, &q) in pts.iter().enumerate() {
        let o = own[j];
        let mut best = (f64::INFINITY, o, 0.0);
        for i in [model.prev(o), Some(o), model.next(o)]
            .into_iter()
            .flatten()
        {
            let s = &samples[i];
            for k in 0..s.len().saturating_sub(1) {
                let (a, b) = (s[k].1, s[k + 1].1);
                let (foot, t) = crate::course::nearest_on_segment(q, a, b);
                let d = dist(q, foot);
                if d < best.0 {
                    best = (d, i, s[k].0 + t * (s[k + 1].0 - s[k].0));
                }
            }
        }
        out[best.1].push((j, best.2));
    }
    out
}

/// Piece `i`'s rows: its vertices' normal distances in noise deviations, then (where a
/// piece follows) how far its end lies from the next one's start, stiffly weighted.
fn block(
    model: &Model,
    x: &DVector<f64>,
    i: usize,
    pts: &[[f64; 2]],
    feet: &Feet,
    noise_m: f64,
    out: &mut Vec<f64>,
) {
    out.clear();
    let p = model.piece(x, i);
    for &(j, f) in &feet[i] {
        let (c, h) = p.at(f * p.length);
        let q = pts[j];
        // The whole distance, signed by the side: at an interior foot it is the normal
        // one; at a piece's end it also counts how far the vertex lies past it (else
        // a piece could shrink from under its vertices).
        let normal = -h.sin() * (q[0] - c[0]) + h.cos() * (q[1] - c[1]);
        out.push(normal.signum() * dist(q, c) / noise_m);
    }
    if let Some((k0, sd)) = model.held[i] {
        out.push((model.kappa(x, i) - k0) / sd);
    }
    if let Some(k) = model.next(i) {
        let (end, h) = p.end();
        let o = model.offset[k];
        let w = model.join_weight / noise_m;
        out.push(w * (end[0] - x[o]));
        out.push(w * (end[1] - x[o + 1]));
        out.push(w * HEADING_SCALE_M * super::wrap(h - x[o + 2]));
    }
}

fn cost(model: &Model, x: &DVector<f64>, pts: &[[f64; 2]], feet: &Feet, noise_m: f64) -> f64 {
    let mut rows = Vec::new();
    (0..model.len())
        .map(|i| {
            block(model, x, i, pts, feet, noise_m, &mut rows);
            rows.iter().map(|r| r * r).sum::<f64>()
        })
        .sum()
}

/// The normal equations `JᵀJ`, `Jᵀr`, block by block (forward differences, the feet
/// held).
fn normal_equations(
    model: &Model,
    x: &DVector<f64>,
    pts: &[[f64; 2]],
    feet: &Feet,
    noise_m: f64,
) -> (DMatrix<f64>, DVector<f64>) {
    let p = model.params;
    let mut jtj = DMatrix::zeros(p, p);
    let mut jtr = DVector::zeros(p);
    let (mut r0, mut rh) = (Vec::new(), Vec::new());
    for i in 0..model.len() {
        block(model, x, i, pts, feet, noise_m, &mut r0);
        if r0.is_empty() {
            continue;
        }
        let cols: Vec<usize> = model
            .around(i)
            .into_iter()
            .flat_map(|k| model.columns(k))
            .collect();
        let mut jb = DMatrix::zeros(r0.len(), cols.len());
        let mut xh = x.clone();
        for (ci, &c) in cols.iter().enumerate() {
            let h = 1e-7 * x[c].abs().max(1.0);
            xh[c] = x[c] + h;
            block(model, &xh, i, pts, feet, noise_m, &mut rh);
            xh[c] = x[c];
            for (row, (a, b)) in rh.iter().zip(&r0).enumerate() {
                jb[(row, ci)] = (a - b) / h;
            }
        }
        let r = DVector::from_column_slice(&r0);
        let g = jb.transpose() * &r;
        let h = jb.transpose() * &jb;
        for (a, &ca) in cols.iter().enumerate() {
            jtr[ca] += g[a];
            for (b, &cb) in cols.iter().enumerate() {
                jtj[(ca, cb)] += h[(a, b)];
            }
        }
    }
    (jtj, jtr)
}

/// Refines `fitted` (its segments in lap order, covering it) into one G1 chain through
/// `course`'s vertices, noise `noise_m`. `None` where the chain cannot be set up or
/// does not fit better than where it started.
pub(super) fn refine(course: &Course, fitted: &FittedCourse, noise_m: f64) -> Option<Vec<Segment>> {
    let segs = &fitted.segments;
    if segs.len() < 2 || course.points.len() < 4 {
        return None;
    }
    let kinds: Vec<Kind> = segs
        .iter()
        .map(|s| match (s.kind, s.radius_m) {
            (SegmentKind::Arc, Some(_)) if s.centre.is_some() => Kind::Arc,
            (SegmentKind::Transition, Some(_)) => Kind::Clothoid,
            _ => Kind::Straight,
        })
        .collect();
    let mut model = Model::new(kinds, fitted.closed);
    model.max_ln_length = course.length_m.max(1.0).ln();
    // Each piece starts where the checks draw its segment.
    let drawn = super::checks::drawn(course, fitted);
    let mut x = DVector::zeros(model.params);
    for (i, s) in segs.iter().enumerate() {
        let o = model.offset[i];
        let pts = &drawn[i];
        let (a, b) = (pts[0], *pts.last()?);
        x[o] = a[0];
        x[o + 1] = a[1];
        let (heading, length) = match (model.kinds[i], s.centre, s.radius_m) {
            (Kind::Arc, Some(c), Some(r)) => {
                let sign = s.turn_rad.signum();
                let turn = s.turn_rad.abs().clamp(1e-3, PI);
                x[o + 4] = sign / r;
                let kappa = sign / r;
                model.held[i] = Some(match s.radius_se_m.filter(|_| s.holds_radius()) {
                    Some(se) => (kappa, (2f64.sqrt() * se / (r * r)).max(1e-9)),
                    None => (kappa, (kappa.abs() / HELD_WEIGHT).max(1e-9)),
                });
                ((a[1] - c[1]).atan2(a[0] - c[0]) + sign * PI / 2.0, r * turn)
            }
            (Kind::Straight, ..) => ((b[1] - a[1]).atan2(b[0] - a[0]), dist(a, b)),
            _ => {
                let c = pts.get(1).copied().unwrap_or(b);
                ((c[1] - a[1]).atan2(c[0] - a[0]), s.length_m)
            }
        };
        x[o + 2] = heading;
        x[o + 3] = length.max(0.1).ln();
    }
    // The vertices, each first owned by the segment whose stretch holds it.
    let Weighed { s_of, picked, pts } = weighed(course);
    let own: Vec<usize> = picked
        .iter()
        .map(|&k| {
            segs.partition_point(|sg| sg.start_m <= s_of[k])
                .saturating_sub(1)
        })
        .map(|i| {
            // Before the first segment's start, a closed lap's last segment holds it.
            if fitted.closed && i == 0 && s_of[picked[0]] < segs[0].start_m {
                segs.len() - 1
            } else {
                i
            }
        })
        .collect();
    let mut foot = feet(&model, &x, &pts, &own);
    model.join_weight = *JOIN_WEIGHTS.last().expect("weights");
    let start_cost = cost(&model, &x, &pts, &foot, noise_m);
    (x, foot) = solve(&mut model, x, foot, &pts, noise_m);
    if cost(&model, &x, &pts, &foot, noise_m) >= start_cost {
        return None;
    }
    let mut se: Vec<Option<f64>> = segs.iter().map(|s| s.radius_se_m).collect();
    let mut rms: Vec<f64> = segs.iter().map(|s| s.rms_m).collect();
    // Where a vertex still lies past the checks' limit, the segmentation missed
    // something there: let in an arc at it (a straight split about it, an arc split in
    // two) and keep it when it lowers the cost by more than its parameters' BIC penalty.
    let limit = (super::checks::VERTEX_SIGMAS * noise_m + super::checks::VERTEX_SLACK_M) / noise_m;
    let penalty = 3.0 * (pts.len() as f64).max(2.0).ln();
    for _ in 0..MAX_INSERTIONS {
        let Some((i, f)) = worst_vertex(&model, &x, &pts, &foot, noise_m, limit) else {
            break;
        };
        let before = cost(&model, &x, &pts, &foot, noise_m);
        let (m2, x2, added) = split(&model, &x, i, f);
        let owners = owners_after(&foot, pts.len(), i, added);
        let mut m2 = m2;
        let mut f2 = feet(&m2, &x2, &pts, &owners);
        let mut x2 = x2;
        (x2, f2) = solve(&mut m2, x2, f2, &pts, noise_m);
        if cost(&m2, &x2, &pts, &f2, noise_m) + penalty >= before {
            break;
        }
        (model, x, foot) = (m2, x2, f2);
        for _ in 0..added {
            se.insert(i + 1, None);
            rms.insert(i + 1, 0.0);
        }
    }
    let frame = Frame {
        se,
        rms,
        closed: fitted.closed,
        start_lap: segs[0].start_m,
        total_lap: if fitted.closed {
            course.length_m
        } else {
            segs.last().map_or(course.length_m, |s| s.end_m) - segs[0].start_m
        },
    };
    Some(segments_of(
        &model, &x, course, &frame, &foot, &s_of, &picked,
    ))
}

/// Arcs let in where vertices lie off the chain, at most.
const MAX_INSERTIONS: usize = 12;

/// The vertex farthest from the chain, if past `limit` noise deviations: its piece and
/// where along it.
fn worst_vertex(
    model: &Model,
    x: &DVector<f64>,
    pts: &[[f64; 2]],
    feet: &Feet,
    noise_m: f64,
    limit: f64,
) -> Option<(usize, f64)> {
    let mut rows = Vec::new();
    let mut worst: Option<(f64, usize, f64)> = None;
    for i in 0..model.len() {
        block(model, x, i, pts, feet, noise_m, &mut rows);
        for (k, &(_, f)) in feet[i].iter().enumerate() {
            let r = rows[k].abs();
            if r > limit && worst.is_none_or(|w| r > w.0) {
                worst = Some((r, i, f));
            }
        }
    }
    worst.map(|w| (w.1, w.2))
}

/// Piece `i` split at fraction `f`: a straight into straight, arc, straight (the arc a
/// few metres long, turning nothing yet), an arc into two. The new model, its
/// parameters, and how many pieces were added after `i`.
fn split(model: &Model, x: &DVector<f64>, i: usize, f: f64) -> (Model, DVector<f64>, usize) {
    let p = model.piece(x, i);
    let f = f.clamp(0.05, 0.95);
    // (kind, start, heading, length, curvature) of the pieces replacing `i`.
    let new: Vec<(Kind, [f64; 2], f64, f64, f64)> = match model.kinds[i] {
        Kind::Straight => {
            let d = (0.5 * f * p.length)
                .min(0.5 * (1.0 - f) * p.length)
                .min(3.0);
            let (a, _) = p.at(f * p.length - d);
            let (b, _) = p.at(f * p.length + d);
            vec![
                (Kind::Straight, p.start, p.heading, f * p.length - d, 0.0),
                (Kind::Arc, a, p.heading, 2.0 * d, 1e-4),
                (Kind::Straight, b, p.heading, (1.0 - f) * p.length - d, 0.0),
            ]
        }
        Kind::Arc => {
            let (a, h) = p.at(f * p.length);
            vec![
                (Kind::Arc, p.start, p.heading, f * p.length, p.k0),
                (Kind::Arc, a, h, (1.0 - f) * p.length, p.k0),
            ]
        }
        Kind::Clothoid => return (model.clone(), x.clone(), 0),
    };
    let added = new.len() - 1;
    let mut kinds = model.kinds.clone();
    kinds.splice(i..=i, new.iter().map(|n| n.0));
    let mut m2 = Model::new(kinds, model.closed);
    m2.max_ln_length = model.max_ln_length;
    m2.held = model.held.clone();
    m2.held.splice(i..=i, std::iter::repeat_n(None, new.len()));
    let mut x2 = DVector::zeros(m2.params);
    for k in 0..m2.len() {
        let o2 = m2.offset[k];
        if k >= i && k <= i + added {
            let (kind, a, h, l, kappa) = new[k - i];
            x2[o2] = a[0];
            x2[o2 + 1] = a[1];
            x2[o2 + 2] = h;
            x2[o2 + 3] = l.max(0.1).ln();
            if kind == Kind::Arc {
                x2[o2 + 4] = kappa;
            }
        } else {
            let old = if k < i { k } else { k - added };
            for (c, v) in model.columns(old).zip(m2.columns(k)) {
                x2[v] = x[c];
            }
        }
    }
    (m2, x2, added)
}

/// Each vertex's piece after piece `i` was split into `added + 1`: those of `i` go to
/// the middle one, later ones shift.
fn owners_after(feet: &Feet, vertices: usize, i: usize, added: usize) -> Vec<usize> {
    owners(feet, vertices)
        .into_iter()
        .map(|k| match k.cmp(&i) {
            std::cmp::Ordering::Less => k,
            std::cmp::Ordering::Equal => k + added.div_ceil(2),
            std::cmp::Ordering::Greater => k + added,
        })
        .collect()
}

/// Each vertex's piece, as the feet have it.
fn owners(feet: &Feet, vertices: usize) -> Vec<usize> {
    let mut o = vec![0; vertices];
    for (i, f) in feet.iter().enumerate() {
        for &(j, _) in f {
            o[j] = i;
        }
    }
    o
}

/// A lap fitted afresh: partitioned by its heading profile ([`super::partition`]), a
/// short arc let in wherever two straights meet (a corner the trace draws as one
/// vertex), then refined as one chain. Radius standard errors from the chain's own
/// covariance.
pub(super) fn fit_partitioned(course: &Course, noise_m: f64) -> Option<FittedCourse> {
    let (parts, start_lap) = super::partition::partition(course, noise_m);
    if parts.is_empty() || course.points.len() < 4 {
        return None;
    }
    // (kind, from, to, heading, curvature), lap distances from `start_lap`.
    let mut pieces: Vec<(Kind, f64, f64, f64, f64)> = Vec::new();
    let closed = course.closed;
    for (i, p) in parts.iter().enumerate() {
        let kind = if p.arc { Kind::Arc } else { Kind::Straight };
        pieces.push((kind, p.from_m, p.to_m, p.heading_rad, p.kappa));
        // (A closed lap is cut in the middle of a straight edge: its two ends are one
        // straight, with no corner between.)
        let next = parts.get(i + 1).copied();
        if let Some(q) = next.filter(|q| !p.arc && !q.arc) {
            let turn = super::wrap(q.heading_rad - p.heading_rad);
            let l = (0.25 * (p.to_m - p.from_m).min(q.to_m - q.from_m)).clamp(0.2, 3.0);
            let last = pieces.last_mut().expect("a piece");
            last.2 -= 0.5 * l;
            pieces.push((
                Kind::Arc,
                p.to_m - 0.5 * l,
                p.to_m + 0.5 * l,
                p.heading_rad,
                turn / l,
            ));
        }
    }
    // Pieces after an inserted arc start where it ends.
    for i in 1..pieces.len() {
        if pieces[i - 1].0 == Kind::Arc && pieces[i].1 < pieces[i - 1].2 {
            pieces[i].1 = pieces[i - 1].2;
        }
    }
    let kinds: Vec<Kind> = pieces.iter().map(|p| p.0).collect();
    let mut model = Model::new(kinds, closed);
    model.max_ln_length = course.length_m.max(1.0).ln();
    let mut x = DVector::zeros(model.params);
    for (i, &(kind, from, to, heading, kappa)) in pieces.iter().enumerate() {
        let o = model.offset[i];
        let a = course.point_at(start_lap + from);
        x[o] = a[0];
        x[o + 1] = a[1];
        x[o + 2] = heading;
        x[o + 3] = (to - from).max(0.1).ln();
        if kind == Kind::Arc {
            x[o + 4] = kappa;
        }
    }
    let Weighed { s_of, picked, pts } = weighed(course);
    let own: Vec<usize> = picked
        .iter()
        .map(|&k| {
            let mut s = s_of[k] - start_lap;
            if closed {
                s = s.rem_euclid(course.length_m);
            }
            pieces.partition_point(|p| p.1 <= s).saturating_sub(1)
        })
        .collect();
    let mut foot = feet(&model, &x, &pts, &own);
    (x, foot) = solve(&mut model, x, foot, &pts, noise_m);
    // The curvatures' standard errors: the normal equations' inverse, the residuals
    // being in noise deviations already.
    let (jtj, _) = normal_equations(&model, &x, &pts, &foot, noise_m);
    let inv = jtj.cholesky().map(|c| c.inverse());
    let se: Vec<Option<f64>> = (0..model.len())
        .map(|i| {
            let k = model.kappa(&x, i);
            (model.kinds[i] == Kind::Arc)
                .then(|| {
                    inv.as_ref()
                        .map(|m| m[(model.offset[i] + 4, model.offset[i] + 4)])
                })
                .flatten()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .map(|v| v.sqrt() / (k * k).max(1e-12))
        })
        .collect();
    let frame = Frame {
        closed,
        start_lap,
        total_lap: course.length_m,
        se,
        rms: vec![0.0; model.len()],
    };
    let mut segments = segments_of(&model, &x, course, &frame, &foot, &s_of, &picked);
    // In lap order from the lap's first vertex: the segment across the line last.
    if closed {
        let first = (0..segments.len())
            .min_by(|&a, &b| segments[a].start_m.total_cmp(&segments[b].start_m))
            .unwrap_or(0);
        segments.rotate_left(first);
        for (i, s) in segments.iter_mut().enumerate() {
            s.index = i;
        }
    }
    Some(FittedCourse {
        length_m: course.length_m,
        closed,
        segments,
        noise_m,
        replicates: Vec::new(),
    })
}

/// The vertices the chain weighs: every one up to [`MAX_VERTICES`], else an even
/// subset; with every vertex's lap distance.
struct Weighed {
    s_of: Vec<f64>,
    picked: Vec<usize>,
    pts: Vec<[f64; 2]>,
}

fn weighed(course: &Course) -> Weighed {
    let n = course.points.len();
    let step = n.div_ceil(MAX_VERTICES).max(1);
    let mut s_of = vec![0.0; n];
    for k in 1..n {
        s_of[k] = s_of[k - 1] + dist(course.points[k - 1], course.points[k]);
    }
    let picked: Vec<usize> = (0..n).step_by(step).collect();
    let pts = picked.iter().map(|&k| course.points[k]).collect();
    Weighed { s_of, picked, pts }
}

/// The chain's least squares with the joins stiffened in [`JOIN_WEIGHTS`]' steps.
fn solve(
    model: &mut Model,
    mut x: DVector<f64>,
    mut foot: Feet,
    pts: &[[f64; 2]],
    noise_m: f64,
) -> (DVector<f64>, Feet) {
    for w in JOIN_WEIGHTS {
        model.join_weight = w;
        (x, foot) = least_squares(model, x, foot, pts, noise_m);
    }
    (x, foot)
}

/// Levenberg–Marquardt from `x`, the feet found again after every step.
fn least_squares(
    model: &Model,
    mut x: DVector<f64>,
    mut foot: Feet,
    pts: &[[f64; 2]],
    noise_m: f64,
) -> (DVector<f64>, Feet) {
    let mut current = cost(model, &x, pts, &foot, noise_m);
    let mut mu = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let (jtj, jtr) = normal_equations(model, &x, pts, &foot, noise_m);
        // The feet follow the chain, each among its own piece's neighbours.
        let own = owners(&foot, pts.len());
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for d in 0..model.params {
                a[(d, d)] += mu * jtj[(d, d)].max(1e-9);
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                mu *= 10.0;
                continue;
            };
            let xn = &x + &delta;
            if xn.iter().any(|v| !v.is_finite()) || !model.plausible(&xn) {
                mu *= 10.0;
                continue;
            }
            let fn_ = feet(model, &xn, pts, &own);
            let cn = cost(model, &xn, pts, &fn_, noise_m);
            if cn < current {
                improved = current - cn > 1e-9 * current.max(1e-12);
                (x, foot, current) = (xn, fn_, cn);
                mu = (mu / 3.0).max(1e-12);
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (x, foot)
}

/// The refined chain as segments: geometry from the chain, positions along the lap
/// from where the vertices' feet fall.
/// Where a chain lies along the lap, and what each piece keeps from its start.
struct Frame {
    closed: bool,
    /// Lap distance of the chain's start, and the distance it spans.
    start_lap: f64,
    total_lap: f64,
    /// Each piece's radius standard error and RMS, where known.
    se: Vec<Option<f64>>,
    rms: Vec<f64>,
}

fn segments_of(
    model: &Model,
    x: &DVector<f64>,
    course: &Course,
    frame: &Frame,
    feet: &Feet,
    s_of: &[f64],
    picked: &[usize],
) -> Vec<Segment> {
    let placed: Vec<Placed> = (0..model.len()).map(|i| model.piece(x, i)).collect();
    let lap = course.length_m;
    let mut chain_s = vec![0.0];
    for p in &placed {
        chain_s.push(chain_s.last().expect("a start") + p.length);
    }
    let (start_lap, total_lap) = (frame.start_lap, frame.total_lap);
    let total_chain = *chain_s.last().expect("an end");
    // (chain distance, lap distance from the chain's start) at each weighed vertex.
    let mut pairs: Vec<(f64, f64)> = feet
        .iter()
        .enumerate()
        .flat_map(|(i, f)| {
            let (cs, len) = (chain_s[i], placed[i].length);
            f.iter().map(move |&(j, t)| (cs + t * len, j))
        })
        .map(|(c, j)| {
            let mut s = s_of[picked[j]] - start_lap;
            if frame.closed {
                // The turn of the lap nearest where the chain has got to: a vertex just
                // before the chain's start on a closed lap lies at a lap distance
                // just below 0, not just below the lap's length.
                let expected = c * total_lap / total_chain;
                s = s.rem_euclid(lap);
                s = [s - lap, s, s + lap]
                    .into_iter()
                    .min_by(|a, b| (a - expected).abs().total_cmp(&(b - expected).abs()))
                    .expect("three");
            }
            (c, s)
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut knots = vec![(0.0, 0.0)];
    for &(c, s) in &pairs {
        let last = *knots.last().expect("a knot");
        if c > last.0 + 1e-9 && s >= last.1 && c < total_chain && s <= total_lap {
            knots.push((c, s));
        }
    }
    knots.push((total_chain, total_lap));
    let to_lap = |c: f64| -> f64 {
        let i = knots
            .partition_point(|k| k.0 <= c)
            .clamp(1, knots.len() - 1);
        let (a, b) = (knots[i - 1], knots[i]);
        let t = if b.0 > a.0 {
            (c - a.0) / (b.0 - a.0)
        } else {
            0.0
        };
        (a.1 + t * (b.1 - a.1)).clamp(0.0, total_lap)
    };
    placed
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let from = to_lap(chain_s[i]);
            let to = if i + 1 == placed.len() {
                total_lap
            } else {
                to_lap(chain_s[i + 1])
            };
            let turn = 0.5 * (p.k0 + p.k1) * p.length;
            let curved = model.kinds[i] != Kind::Straight;
            let centre = (model.kinds[i] == Kind::Arc).then(|| {
                [
                    p.start[0] - p.heading.sin() / p.k0,
                    p.start[1] + p.heading.cos() / p.k0,
                ]
            });
            let mut start_m = start_lap + from;
            if frame.closed {
                start_m = start_m.rem_euclid(lap);
            }
            Segment {
                index: i,
                kind: match model.kinds[i] {
                    Kind::Straight => SegmentKind::Straight,
                    Kind::Arc => SegmentKind::Arc,
                    Kind::Clothoid => SegmentKind::Transition,
                },
                direction: super::direction_of(turn),
                radius_m: curved.then(|| 1.0 / p.k0.abs().max(p.k1.abs()).max(1e-9)),
                radius_se_m: frame.se[i],
                centre,
                // The distance driven on it: its path length, scaled so the lap's
                // segments add up to the trace's length.
                length_m: p.length * total_lap / total_chain.max(1e-9),
                turn_rad: turn,
                start_m,
                end_m: start_m + (to - from),
                rms_m: frame.rms[i],
                pose: Some(Pose {
                    start: p.start,
                    heading_rad: p.heading,
                    path_length_m: p.length,
                    curvature_start: p.k0,
                    curvature_end: p.k1,
                }),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::checks::{check, tests::stadium};

    #[test]
    fn a_pose_draws_its_arc_and_its_clothoid_eases_in() {
        let arc = Pose {
            start: [0.0, -10.0],
            heading_rad: 0.0,
            path_length_m: 10.0 * PI,
            curvature_start: 0.1,
            curvature_end: 0.1,
        };
        let pts = pose_points(&arc);
        assert!(pts.iter().all(|p| (p[0].hypot(p[1]) - 10.0).abs() < 1e-9));
        let end = pts.last().unwrap();
        assert!(
            (end[0]).abs() < 1e-9 && (end[1] - 10.0).abs() < 1e-9,
            "{end:?}"
        );
        // A clothoid from straight to 1/20 m over 20 m turns half of 20/20 rad.
        let c = Placed {
            start: [0.0, 0.0],
            heading: 0.0,
            length: 20.0,
            k0: 0.0,
            k1: 0.05,
        };
        let (p, h) = c.end();
        assert!((h - 0.5).abs() < 1e-12);
        // Its end lies where the Fresnel integrals put it: x = ∫cos(s²/800), y = ∫sin.
        let n = 200_000;
        let (mut x, mut y) = (0.0, 0.0);
        for k in 0..n {
            let s = 20.0 * (k as f64 + 0.5) / n as f64;
            x += (s * s / 800.0).cos() * 20.0 / n as f64;
            y += (s * s / 800.0).sin() * 20.0 / n as f64;
        }
        assert!(
            (p[0] - x).abs() < 1e-6 && (p[1] - y).abs() < 1e-6,
            "{p:?} vs {x} {y}"
        );
    }

    #[test]
    fn a_lap_drawn_apart_is_joined_into_one_chain_through_its_vertices() {
        let (c, mut f) = stadium();
        // The fit as a rule-based fitter leaves it: an arc 2 m off and 10 % too wide,
        // the other arc turning 20° short.
        f.segments[1].centre = Some([101.0, 1.5]);
        f.segments[1].radius_m = Some(33.0);
        // A circle fit that far off knows it: its standard error says so.
        f.segments[1].radius_se_m = Some(3.0);
        f.segments[3].turn_rad = PI - 20f64.to_radians();
        assert!(!check(&c, &f, 0.5).is_empty());
        let segs = refine(&c, &f, 0.5).expect("a better chain");
        let joined = FittedCourse {
            segments: segs,
            ..f.clone()
        };
        assert_eq!(check(&c, &joined, 0.5), vec![], "{:?}", joined.segments);
        for i in [1, 3] {
            let r = joined.segments[i].radius_m.unwrap();
            assert!((r - 30.0).abs() < 0.05, "arc {i}: {r}");
        }
        // The chain is shut, and its lengths add up to the lap.
        let total: f64 = joined.segments.iter().map(|s| s.length_m).sum();
        assert!(
            (total - c.length_m).abs() < 1e-6,
            "{total} vs {}",
            c.length_m
        );
    }
}

#[cfg(test)]
mod partitioned {
    use super::*;
    use crate::fit::checks::{check, tests::stadium};

    #[test]
    fn a_stadium_fitted_afresh_passes_every_check() {
        let (c, _) = stadium();
        let f = fit_partitioned(&c, 0.5).expect("a fit");
        let radii: Vec<f64> = f.segments.iter().filter_map(|s| s.radius_m).collect();
        assert_eq!(radii.len(), 2, "{:?}", f.segments);
        assert!(radii.iter().all(|r| (r - 30.0).abs() < 1e-3), "{radii:?}");
        assert_eq!(check(&c, &f, 0.5), vec![]);
    }
}
