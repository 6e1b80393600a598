//! A lap's segmentation by optimal partitioning of its heading profile: each edge's
//! heading against the lap distance of its middle is constant along a straight and
//! linear along an arc. Dynamic programming over where pieces end finds the partition
//! of least weighted residual plus a BIC penalty per parameter, each edge weighed by
//! the inverse of its heading's noise variance (`ℓ² / 2σ²`).

use crate::course::{dist, Course};
use std::f64::consts::PI;

/// One piece of the partition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Piece {
    /// An arc (else a straight).
    pub arc: bool,
    /// Lap distances of its ends, metres from the partition's start.
    pub from_m: f64,
    pub to_m: f64,
    /// Heading at its start, radians, and its curvature, 1/m (0 on a straight).
    pub heading_rad: f64,
    pub kappa: f64,
}

/// The penalty per parameter, in units of `ln n`: BIC's 1, raised because neighbouring
/// edges share a vertex, so their headings' errors are not independent.
const PENALTY_PER_PARAMETER: f64 = 2.0;

/// Weighted sums over a range of edges, for least-squares fits in O(1).
#[derive(Clone, Copy, Default)]
struct Sums {
    w: f64,
    wm: f64,
    wmm: f64,
    wh: f64,
    whm: f64,
    whh: f64,
}

impl Sums {
    fn add(self, w: f64, m: f64, h: f64) -> Self {
        Self {
            w: self.w + w,
            wm: self.wm + w * m,
            wmm: self.wmm + w * m * m,
            wh: self.wh + w * h,
            whm: self.whm + w * h * m,
            whh: self.whh + w * h * h,
        }
    }
    fn minus(self, o: Self) -> Self {
        Self {
            w: self.w - o.w,
            wm: self.wm - o.wm,
            wmm: self.wmm - o.wmm,
            wh: self.wh - o.wh,
            whm: self.whm - o.whm,
            whh: self.whh - o.whh,
        }
    }
    /// Residual of the best constant, and that constant.
    fn constant(&self) -> (f64, f64) {
        let c = self.wh / self.w;
        ((self.whh - c * self.wh).max(0.0), c)
    }
    /// Residual of the best line `h = a + k m`, and (a, k).
    fn line(&self) -> (f64, f64, f64) {
        let det = self.w * self.wmm - self.wm * self.wm;
        if det <= 1e-12 * self.w * self.wmm.max(1e-12) {
            let (r, c) = self.constant();
            return (r, c, 0.0);
        }
        let k = (self.w * self.whm - self.wm * self.wh) / det;
        let a = (self.wh - k * self.wm) / self.w;
        let r = self.whh - 2.0 * a * self.wh - 2.0 * k * self.whm
            + a * a * self.w
            + 2.0 * a * k * self.wm
            + k * k * self.wmm;
        (r.max(0.0), a, k)
    }
}

/// The partition of `course` (noise deviation `noise_m`), and the lap distance it
/// starts from (a closed lap is cut in the middle of its longest edge).
pub(super) fn partition(course: &Course, noise_m: f64) -> (Vec<Piece>, f64) {
    let p = &course.points;
    let n = p.len();
    let edges = if course.closed { n } else { n - 1 };
    let len = |k: usize| dist(p[k % n], p[(k + 1) % n]);
    let mut s_at = vec![0.0; edges + 1];
    for k in 0..edges {
        s_at[k + 1] = s_at[k] + len(k);
    }
    // Where to start: a closed lap in the middle of its longest edge.
    let first = if course.closed {
        (0..edges)
            .max_by(|&a, &b| len(a).total_cmp(&len(b)))
            .unwrap_or(0)
    } else {
        0
    };
    let start_m = if course.closed {
        s_at[first] + 0.5 * len(first)
    } else {
        0.0
    };
    // The edges in order from the start: (length, middle's distance, heading).
    let mut e: Vec<(f64, f64, f64)> = Vec::with_capacity(edges + 1);
    let mut pos = 0.0;
    let mut last_h: Option<f64> = None;
    let order: Vec<(usize, f64)> = if course.closed {
        // The longest edge's second half, every other edge, then its first half.
        std::iter::once((first, 0.5 * len(first)))
            .chain((1..edges).map(|d| ((first + d) % edges, len((first + d) % edges))))
            .chain(std::iter::once((first, 0.5 * len(first))))
            .collect()
    } else {
        (0..edges).map(|k| (k, len(k))).collect()
    };
    for (k, l) in order {
        let (a, b) = (p[k % n], p[(k + 1) % n]);
        let mut h = (b[1] - a[1]).atan2(b[0] - a[0]);
        if let Some(prev) = last_h {
            h = prev + ((h - prev + PI).rem_euclid(2.0 * PI) - PI);
        }
        last_h = Some(h);
        e.push((l, pos + 0.5 * l, h));
        pos += l;
    }
    let m = e.len();
    let var = |l: f64| 2.0 * noise_m * noise_m / (l * l).max(1e-6);
    let mut prefix = vec![Sums::default(); m + 1];
    for (i, &(l, mid, h)) in e.iter().enumerate() {
        prefix[i + 1] = prefix[i].add(1.0 / var(l), mid, h);
    }
    let penalty = PENALTY_PER_PARAMETER * (m as f64).max(2.0).ln();
    // best[b]: least cost of edges 0..b; from[b]: where its last piece starts, and kind.
    let mut best = vec![f64::INFINITY; m + 1];
    let mut from = vec![(0usize, false); m + 1];
    best[0] = 0.0;
    for b in 1..=m {
        for a in 0..b {
            let s = prefix[b].minus(prefix[a]);
            let (rs, _) = s.constant();
            let straight = best[a] + rs + penalty;
            if straight < best[b] {
                best[b] = straight;
                from[b] = (a, false);
            }
            // An arc needs two edges to show its curvature.
            if b - a >= 2 {
                let (ra, _, _) = s.line();
                let arc = best[a] + ra + 2.0 * penalty;
                if arc < best[b] {
                    best[b] = arc;
                    from[b] = (a, true);
                }
            }
        }
    }
    let mut cuts = Vec::new();
    let mut b = m;
    while b > 0 {
        let (a, arc) = from[b];
        cuts.push((a, b, arc));
        b = a;
    }
    cuts.reverse();
    let edge_start = |i: usize| e[i].1 - 0.5 * e[i].0;
    let mut out: Vec<Piece> = Vec::with_capacity(cuts.len());
    for (a, b, arc) in cuts {
        let s = prefix[b].minus(prefix[a]);
        let (from_m, to_m) = (edge_start(a), edge_start(b - 1) + e[b - 1].0);
        let (heading_rad, kappa) = if arc {
            let (_, a0, k) = s.line();
            (a0 + k * from_m, k)
        } else {
            (s.constant().1, 0.0)
        };
        out.push(Piece {
            arc,
            from_m,
            to_m,
            heading_rad,
            kappa,
        });
    }
    (out, start_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::checks::tests::stadium;

    #[test]
    fn a_stadium_is_two_straights_and_two_half_circles() {
        let (c, _) = stadium();
        let (parts, start) = partition(&c, 0.5);
        assert!(start > 0.0 && start < c.length_m);
        let arcs: Vec<&Piece> = parts.iter().filter(|p| p.arc).collect();
        assert_eq!(arcs.len(), 2, "{parts:?}");
        for a in arcs {
            assert!((1.0 / a.kappa - 30.0).abs() < 1.0, "{a:?}");
        }
    }
}
