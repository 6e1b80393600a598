//! A chicane's half drawn with few vertices, fitted as the circle that touches its
//! better-drawn other half and is tangent to its own straight.
//!
//! A chicane (left then right, no straight between) is traced as two turns whose
//! "straight" between them is the chord through their end vertices. Those vertices lie
//! on the arcs, not on the common tangent at the inflection: the chord is turned from
//! that tangent by about half the angle each arc turns between its end vertex and the
//! inflection. A half of two or three vertices held tangent to the chord must turn the
//! rest of its turn in less room, and comes out too tight (on synthetic laps at 0.5 m
//! of noise, halves of two vertices at 0.57 of their true radius at the median).
//!
//! The model the trace holds is two circles that touch at the inflection. With the
//! better-drawn half's circle fixed, the other half's circle of radius `r` tangent to its
//! own straight and touching the first is fixed by `r` alone (of the two places it can
//! touch, the one in the order of travel), so its radius is a one-dimensional fit to its
//! few vertices.

use super::circle::{Circle, Line};
use crate::course::dist;
use crate::linkage::golden;

/// Where the half touches its straight and the other half.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touching {
    /// The half's circle (`unit_covariance` holds only the radius's variance, `[2][2]`,
    /// for unit noise; the other entries are NaN).
    pub circle: Circle,
    /// Where it touches the other half's circle: the inflection.
    pub junction: [f64; 2],
    /// Where it touches its straight.
    pub tangent_point: [f64; 2],
    /// Sum of squared distances of its vertices from it, m².
    pub rss: f64,
}

/// The problem: a half's vertices, its straight (normal towards the half's centre),
/// the direction of travel along that straight, the other half's circle, and whether
/// the half comes after the other in the order of travel.
pub struct Half<'a> {
    /// The half's own vertices.
    pub points: &'a [[f64; 2]],
    /// Vertices between the halves, on one or the other.
    pub shared: &'a [[f64; 2]],
    /// Its straight, the normal pointing to its centre's side.
    pub line: Line,
    /// The direction of travel along the straight.
    pub travel: [f64; 2],
    /// The other half's circle.
    pub other: Circle,
    /// The half follows the other half (else it leads into it).
    pub after: bool,
    /// The vertices the junction lies between (the other half's end vertex and the
    /// half's, in the order of travel), and those the tangent point lies between (the
    /// half's end vertex and the straight's next, in the order of travel): the circle
    /// must not run over a neighbour's vertices, nor stop short of its own.
    pub junction_between: [[f64; 2]; 2],
    /// See `junction_between`.
    pub tangent_between: [[f64; 2]; 2],
    /// How far past those vertices either may lie, metres (the vertices' noise).
    pub slack_m: f64,
}

/// Whether `q` projects onto the segment from `a` to `b`, give or take `slack_m`.
fn between(q: [f64; 2], [a, b]: [[f64; 2]; 2], slack_m: f64) -> bool {
    let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
    let len = ux.hypot(uy);
    if len < 1e-9 {
        return dist(q, a) <= slack_m;
    }
    let t = ((q[0] - a[0]) * ux + (q[1] - a[1]) * uy) / len;
    (-slack_m..=len + slack_m).contains(&t)
}

/// A circle of the half: its centre, where it touches the other half, and where it
/// touches its straight.
#[derive(Clone, Copy)]
struct Place {
    centre: [f64; 2],
    junction: [f64; 2],
    tangent_point: [f64; 2],
}

/// Radii searched, metres.
const R_MIN_M: f64 = 3.0;
const R_MAX_M: f64 = 5000.0;
const GRID: usize = 64;
/// Bracket the golden-section search stops at, in ln r.
const LN_R_TOL: f64 = 1e-12;

impl Half<'_> {
    /// The circle of radius `r` tangent to the straight and touching the other circle
    /// from outside, in the order of travel; `None` where none touches.
    fn at(&self, r: f64) -> Option<Place> {
        let (n, c_o, r_o) = (self.line.n, self.other.centre, self.other.radius_m);
        // Centres at distance r from the straight, on the centre's side: n·c = d + r,
        // c = n(d + r) + t·u; and |c − c_o| = r_o + r.
        let u = [-n[1], n[0]];
        let q0 = [
            n[0] * (self.line.d + r) - c_o[0],
            n[1] * (self.line.d + r) - c_o[1],
        ];
        let b = q0[0] * u[0] + q0[1] * u[1];
        let disc = b * b - (q0[0] * q0[0] + q0[1] * q0[1]) + (r_o + r).powi(2);
        if !(disc >= 0.0) {
            return None;
        }
        let mut best: Option<(Place, f64)> = None;
        for t in [-b - disc.sqrt(), -b + disc.sqrt()] {
            let c = [
                n[0] * (self.line.d + r) + t * u[0],
                n[1] * (self.line.d + r) + t * u[1],
            ];
            let k = r_o / (r_o + r);
            let junction = [c_o[0] + k * (c[0] - c_o[0]), c_o[1] + k * (c[1] - c_o[1])];
            let tangent_point = [c[0] - r * n[0], c[1] - r * n[1]];
            // Travel runs from the junction to the tangent point (after), or the other way.
            let ahead = (tangent_point[0] - junction[0]) * self.travel[0]
                + (tangent_point[1] - junction[1]) * self.travel[1];
            if (ahead > 0.0) != self.after
                || !between(junction, self.junction_between, self.slack_m)
                || !between(tangent_point, self.tangent_between, self.slack_m)
            {
                continue;
            }
            let rss = self.rss(c, r);
            if best.is_none_or(|b| rss < b.1) {
                let place = Place {
                    centre: c,
                    junction,
                    tangent_point,
                };
                best = Some((place, rss));
            }
        }
        best.map(|b| b.0)
    }

    /// The vertices' distances from the S: the half's from its circle, the shared ones'
    /// from the nearer circle.
    fn residuals(&self, c: [f64; 2], r: f64) -> impl Iterator<Item = f64> + '_ {
        let o = self.other;
        let own = self.points.iter().map(move |p| dist(*p, c) - r);
        let shared = self.shared.iter().map(move |p| {
            let (d, e) = (dist(*p, c) - r, dist(*p, o.centre) - o.radius_m);
            if d.abs() <= e.abs() {
                d
            } else {
                e
            }
        });
        own.chain(shared)
    }

    fn rss(&self, c: [f64; 2], r: f64) -> f64 {
        self.residuals(c, r).map(|e| e * e).sum()
    }

    fn cost(&self, ln_r: f64) -> f64 {
        let r = ln_r.exp();
        self.at(r).map_or(f64::INFINITY, |p| self.rss(p.centre, r))
    }

    /// The least-squares radius (a log-spaced grid, then golden-section search about
    /// its best node); `None` with no vertex, or where no radius lets the circles touch.
    pub fn fit(&self) -> Option<Touching> {
        if self.points.is_empty() {
            return None;
        }
        let (lo, hi) = (R_MIN_M.ln(), R_MAX_M.ln());
        let step = (hi - lo) / (GRID - 1) as f64;
        let costs: Vec<f64> = (0..GRID).map(|i| self.cost(lo + step * i as f64)).collect();
        let best = (0..GRID).min_by(|&a, &b| costs[a].total_cmp(&costs[b]))?;
        if !costs[best].is_finite() {
            return None;
        }
        let (x, f) = golden(
            |x| self.cost(x),
            lo + step * best.saturating_sub(1) as f64,
            lo + step * (best + 1).min(GRID - 1) as f64,
            LN_R_TOL,
        );
        let ln_r = if f <= costs[best] {
            x
        } else {
            lo + step * best as f64
        };
        let r = ln_r.exp();
        let Place {
            centre: c,
            junction,
            tangent_point,
        } = self.at(r)?;
        let rss = self.rss(c, r);
        // The radius's variance for unit noise, 1/JᵀJ, from the residuals' slope in r.
        let h = 1e-4 * r;
        let residuals = |r: f64| -> Option<Vec<f64>> {
            let c = self.at(r)?.centre;
            Some(self.residuals(c, r).collect())
        };
        // A central difference, else (where the circle sits at the edge of its window, and
        // one side has no circle) a one-sided one.
        let slope = |a: &[f64], b: &[f64], dr: f64| -> f64 {
            a.iter().zip(b).map(|(u, d)| ((u - d) / dr).powi(2)).sum()
        };
        let jtj = match (residuals(r + h), residuals(r - h)) {
            (Some(up), Some(down)) => slope(&up, &down, 2.0 * h),
            (Some(up), None) => slope(&up, &self.residuals(c, r).collect::<Vec<_>>(), h),
            (None, Some(down)) => slope(&self.residuals(c, r).collect::<Vec<_>>(), &down, h),
            (None, None) => 0.0,
        };
        let unit_var_m2 = if jtj > 0.0 { 1.0 / jtj } else { f64::INFINITY };
        Some(Touching {
            circle: Circle::with_radius_variance(
                c,
                r,
                (rss / (self.points.len() + self.shared.len()) as f64).sqrt(),
                unit_var_m2,
            ),
            junction,
            tangent_point,
            rss,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An S: a right-hand circle of 40 m centred at (0, −40) ending at the origin heading
    /// +x, then a left-hand circle of `r` m turning 40° onto a straight.
    fn s_bend(r: f64) -> (Circle, Line, [f64; 2], Vec<[f64; 2]>) {
        let first = Circle {
            centre: [0.0, -40.0],
            radius_m: 40.0,
            rms_m: 0.0,
            unit_covariance: [[0.0; 3]; 3],
        };
        let c = [0.0, r];
        let turn = 40f64.to_radians();
        let on = |a: f64| [c[0] + r * a.sin(), c[1] - r * a.cos()];
        // The straight leaves the second circle at `turn`, heading (cos, sin)(turn).
        let exit = on(turn);
        let dir = [turn.cos(), turn.sin()];
        // Its normal, towards the centre (left of the heading).
        let n = [-dir[1], dir[0]];
        let line = Line {
            n,
            d: n[0] * exit[0] + n[1] * exit[1],
            weight: 1.0,
        };
        let points = vec![on(0.35 * turn), on(0.8 * turn)];
        (first, line, dir, points)
    }

    #[test]
    fn a_half_of_two_exact_vertices_gets_its_radius() {
        for r in [12.0, 30.0, 90.0] {
            let (other, line, travel, points) = s_bend(r);
            let half = Half {
                points: &points,
                shared: &[],
                line,
                travel,
                other,
                after: true,
                junction_between: [[-5.0, 0.0], points[0]],
                tangent_between: [points[1], [1e3 * travel[0], 1e3 * travel[1]]],
                slack_m: 0.1,
            };
            let t = half.fit().expect("a fit");
            assert!((t.circle.radius_m - r).abs() < 1e-3 * r, "{r}: {t:?}");
            assert!(dist(t.junction, [0.0, 0.0]) < 1e-2 * r, "{r}: {t:?}");
            assert!(t.rss < 1e-6, "{t:?}");
            assert!(t.circle.unit_covariance[2][2].is_finite());
        }
    }

    #[test]
    fn the_half_before_the_other_touches_it_ahead() {
        // The same S driven backwards: the left-hand half leads into the right-hand one.
        let (other, line, travel, points) = s_bend(20.0);
        let half = Half {
            points: &points,
            shared: &[],
            line,
            travel: [-travel[0], -travel[1]],
            other,
            after: false,
            junction_between: [points[0], [-5.0, 0.0]],
            tangent_between: [[1e3 * travel[0], 1e3 * travel[1]], points[1]],
            slack_m: 0.1,
        };
        let t = half.fit().expect("a fit");
        assert!((t.circle.radius_m - 20.0).abs() < 0.02, "{t:?}");
    }

    #[test]
    fn no_vertex_no_fit() {
        let (other, line, travel, _) = s_bend(20.0);
        let half = Half {
            points: &[],
            shared: &[],
            line,
            travel,
            other,
            after: true,
            junction_between: [[-5.0, 0.0], [5.0, 0.0]],
            tangent_between: [[5.0, 0.0], [1e3 * travel[0], 1e3 * travel[1]]],
            slack_m: 0.1,
        };
        assert!(half.fit().is_none());
    }
}
