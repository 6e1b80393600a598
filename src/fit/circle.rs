//! Circle fits: Taubin's algebraic fit for a start, then a geometric (orthogonal
//! distance) Gauss–Newton fit that can also hold the circle tangent to fixed lines.
//!
//! A 3-point circumradius is exact on exact points and ruined by noise; the geometric
//! fit minimises `Σ (|pᵢ − c| − r)²`, the squared distances of the points from the
//! circle, which is the maximum-likelihood fit under isotropic Gaussian noise. A
//! tangency to a neighbouring straight adds the residual `(n·c − d) − r`, the gap
//! between the circle and the line, which is what lets an arc with two or three traced
//! vertices borrow precision from the long straights beside it.

use crate::course::dist;

/// A line `n·x = d` with unit normal `n` pointing to the side the circle's centre is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    /// Unit normal.
    pub n: [f64; 2],
    /// Offset.
    pub d: f64,
    /// Weight of the tangency residual against a traced vertex's: the inverse of the
    /// line's offset variance where the circle touches it, in units of the vertex noise
    /// (a line of `n` vertices, extrapolated a distance `u` from their centroid, has
    /// variance `1/n + u²/Σt²`).
    pub weight: f64,
}

impl Line {
    /// The same line with its tangency weighted by `weight`.
    pub fn weighted(self, weight: f64) -> Self {
        Self { weight, ..self }
    }

    /// Signed distance of `q` from the line, positive on its normal's side.
    pub fn offset(&self, q: [f64; 2]) -> f64 {
        self.n[0] * q[0] + self.n[1] * q[1] - self.d
    }

    /// The foot of `q` on the line: its nearest point.
    pub fn foot(&self, q: [f64; 2]) -> [f64; 2] {
        let e = self.offset(q);
        [q[0] - e * self.n[0], q[1] - e * self.n[1]]
    }
}

/// The circle tangent to two lines (normals towards its centre) through `p`, with `p` on
/// the arc between the tangent points, the side facing the lines' corner: `(centre,
/// radius)`. Of the two circles tangent to both lines through a point, the other has
/// the point on its far side, away from the corner, where no turn drives. `None` for
/// parallel lines, or a point outside the corner.
pub fn tangent_through(a: &Line, b: &Line, p: [f64; 2]) -> Option<([f64; 2], f64)> {
    let (corner, u) = corner_and_step(a, b)?;
    // |p − corner − r·u|² = r²: (u·u − 1) r² − 2 (q·u) r + q·q = 0.
    let q = [p[0] - corner[0], p[1] - corner[1]];
    let (qa, qb, qq) = (
        u[0] * u[0] + u[1] * u[1] - 1.0,
        q[0] * u[0] + q[1] * u[1],
        q[0] * q[0] + q[1] * q[1],
    );
    let disc = qb * qb - qa * qq;
    if disc < 0.0 || qa.abs() < 1e-12 {
        return None;
    }
    [(qb + disc.sqrt()) / qa, (qb - disc.sqrt()) / qa]
        .into_iter()
        .filter(|r| *r > 0.0)
        .map(|r| ([corner[0] + r * u[0], corner[1] + r * u[1]], r))
        .find(|(c, _)| {
            // p faces the corner from the centre.
            (p[0] - c[0]) * (corner[0] - c[0]) + (p[1] - c[1]) * (corner[1] - c[1]) > 0.0
        })
}

/// Where two lines meet, and how far the centre of a circle tangent to both (normals
/// towards it) lies from there per metre of radius: the circle of radius r has its
/// centre at `corner + r·u`, solving n_a·c = d_a + r and n_b·c = d_b + r. `None` for
/// parallel lines.
fn corner_and_step(a: &Line, b: &Line) -> Option<([f64; 2], [f64; 2])> {
    let det = a.n[0] * b.n[1] - a.n[1] * b.n[0];
    if det.abs() < 1e-9 {
        return None;
    }
    let solve = |ra: f64, rb: f64| {
        [
            (ra * b.n[1] - rb * a.n[1]) / det,
            (a.n[0] * rb - b.n[0] * ra) / det,
        ]
    };
    Some((solve(a.d, b.d), solve(1.0, 1.0)))
}

/// The centre of the circle of radius `r` tangent to two lines (normals towards it).
/// `None` for parallel lines.
pub fn tangent_centre(a: &Line, b: &Line, r: f64) -> Option<[f64; 2]> {
    let (corner, u) = corner_and_step(a, b)?;
    Some([corner[0] + r * u[0], corner[1] + r * u[1]])
}

/// A fitted circle and its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre, metres.
    pub centre: [f64; 2],
    /// Radius, metres.
    pub radius_m: f64,
    /// Root-mean-square distance of the points from the circle, metres.
    pub rms_m: f64,
    /// `(JᵀJ)⁻¹` in the parameter order (cx, cy, r), for unit noise; scale by σ².
    pub unit_covariance: [[f64; 3]; 3],
}

impl Circle {
    /// A circle from a fit that measured only its radius's unit variance: the rest of
    /// its covariance is unknown (NaN).
    pub fn with_radius_variance(
        centre: [f64; 2],
        radius_m: f64,
        rms_m: f64,
        unit_var_m2: f64,
    ) -> Self {
        let mut unit_covariance = [[f64::NAN; 3]; 3];
        unit_covariance[2][2] = unit_var_m2;
        Self {
            centre,
            radius_m,
            rms_m,
            unit_covariance,
        }
    }

    /// A circle no fit determined, standing in for a turn's curve: no scatter and no
    /// covariance (both NaN).
    pub fn unfitted(centre: [f64; 2], radius_m: f64) -> Self {
        Self::with_radius_variance(centre, radius_m, f64::NAN, f64::NAN)
    }

    /// Whether this is an [`unfitted`](Self::unfitted) circle.
    pub fn is_unfitted(&self) -> bool {
        self.rms_m.is_nan()
    }

    /// Whether its points hold its radius at `noise_m` of noise: the radius's standard
    /// error is under the radius itself (false without a covariance).
    pub fn holds_radius(&self, noise_m: f64) -> bool {
        noise_m * self.unit_covariance[2][2].sqrt() < self.radius_m
    }
}

/// The mean of some points (NaN for none).
pub fn centroid(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len() as f64;
    [
        points.iter().map(|p| p[0]).sum::<f64>() / n,
        points.iter().map(|p| p[1]).sum::<f64>() / n,
    ]
}

/// The radius of the circle through three points (infinite on a line). Noise ruins it
/// as a fit; it serves as a bound: what a trace's vertices draw.
pub fn circumradius(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    dist(a, b) * dist(b, c) * dist(c, a) / (2.0 * cross.abs())
}

/// Taubin's algebraic circle fit (Chernov's formulation). `None` with fewer than three
/// points or points on a line.
pub fn taubin(points: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let [mx, my] = centroid(points);
    let (mut mxx, mut myy, mut mxy, mut mxz, mut myz, mut mzz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p[0] - mx, p[1] - my);
        let z = x * x + y * y;
        mxx += x * x;
        myy += y * y;
        mxy += x * y;
        mxz += x * z;
        myz += y * z;
        mzz += z * z;
    }
    let (mxx, myy, mxy, mxz, myz, mzz) =
        (mxx / nf, myy / nf, mxy / nf, mxz / nf, myz / nf, mzz / nf);
    let mz = mxx + myy;
    let cov_xy = mxx * myy - mxy * mxy;
    let var_z = mzz - mz * mz;
    let a3 = 4.0 * mz;
    let a2 = -3.0 * mz * mz - mzz;
    let a1 = var_z * mz + 4.0 * cov_xy * mz - mxz * mxz - myz * myz;
    let a0 = mxz * (mxz * myy - myz * mxy) + myz * (myz * mxx - mxz * mxy) - var_z * cov_xy;
    let (mut x, mut y) = (0.0f64, a0);
    for _ in 0..100 {
        let dy = a1 + x * (2.0 * a2 + 3.0 * a3 * x);
        let x_new = x - y / dy;
        if x_new == x || !x_new.is_finite() {
            break;
        }
        let y_new = a0 + x_new * (a1 + x_new * (a2 + x_new * a3));
        if y_new.abs() >= y.abs() {
            break;
        }
        (x, y) = (x_new, y_new);
    }
    let det = x * x - x * mz + cov_xy;
    let cx = (mxz * (myy - x) - myz * mxy) / det / 2.0;
    let cy = (myz * (mxx - x) - mxz * mxy) / det / 2.0;
    let r = (cx * cx + cy * cy + mz).sqrt();
    (r.is_finite() && det.abs() > 0.0).then_some(([cx + mx, cy + my], r))
}

/// What [`geometric`] minimises for a circle of `centre` and `radius_m`: the squared
/// distances of the points from it, and each line's weighted squared gap to it.
pub fn misfit(points: &[[f64; 2]], lines: &[Line], centre: [f64; 2], radius_m: f64) -> f64 {
    let gap = |l: &Line| l.offset(centre) - radius_m;
    points
        .iter()
        .map(|q| (dist(*q, centre) - radius_m).powi(2))
        .chain(lines.iter().map(|l| l.weight * gap(l).powi(2)))
        .sum()
}

/// Geometric fit from `start`, optionally tangent to `lines` (each weighted as a point
/// residual of the same noise). `None` if it does not converge to a finite circle.
pub fn geometric(points: &[[f64; 2]], lines: &[Line], start: ([f64; 2], f64)) -> Option<Circle> {
    let m = points.len() + lines.len();
    if m < 3 {
        return None;
    }
    let mut p = [start.0[0], start.0[1], start.1];
    let mut lambda = 1e-3;
    let cost = |p: &[f64; 3]| misfit(points, lines, [p[0], p[1]], p[2]);
    let mut c0 = cost(&p);
    let mut jtj = [[0.0; 3]; 3];
    for _ in 0..100 {
        // Normal equations JᵀJ δ = −Jᵀr.
        jtj = [[0.0; 3]; 3];
        let mut jtr = [0.0; 3];
        let mut add = |j: [f64; 3], r: f64| {
            for a in 0..3 {
                jtr[a] += j[a] * r;
                for b in 0..3 {
                    jtj[a][b] += j[a] * j[b];
                }
            }
        };
        for q in points {
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let d = (dx * dx + dy * dy).sqrt().max(1e-12);
            add([-dx / d, -dy / d, -1.0], d - p[2]);
        }
        for l in lines {
            let w = l.weight.sqrt();
            add(
                [w * l.n[0], w * l.n[1], -w],
                w * (l.offset([p[0], p[1]]) - p[2]),
            );
        }
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj;
            for (k, row) in a.iter_mut().enumerate() {
                row[k] *= 1.0 + lambda;
            }
            let Some(delta) = solve3(a, [-jtr[0], -jtr[1], -jtr[2]]) else {
                lambda *= 10.0;
                continue;
            };
            let trial = [p[0] + delta[0], p[1] + delta[1], p[2] + delta[2]];
            let c1 = cost(&trial);
            if c1.is_finite() && c1 <= c0 {
                let small =
                    delta.iter().map(|d| d.abs()).fold(0.0, f64::max) < 1e-10 * (1.0 + p[2].abs());
                p = trial;
                c0 = c1;
                lambda = (lambda * 0.3).max(1e-12);
                improved = !small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    if !(p[2].is_finite() && p[2] > 0.0) {
        return None;
    }
    let unit_covariance = invert3(jtj)?;
    let rms_m = if points.is_empty() {
        0.0
    } else {
        (points
            .iter()
            .map(|q| (dist(*q, [p[0], p[1]]) - p[2]).powi(2))
            .sum::<f64>()
            / points.len() as f64)
            .sqrt()
    };
    Some(Circle {
        centre: [p[0], p[1]],
        radius_m: p[2],
        rms_m,
        unit_covariance,
    })
}

fn det3(a: &[[f64; 3]; 3]) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

pub(super) fn invert3(a: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = det3(&a);
    if !(det.abs() > 1e-300) || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            // Cofactor of a[j][i]: the minor of the rows other than j and the columns
            // other than i.
            let others = |k: usize| match k {
                0 => [1, 2],
                1 => [0, 2],
                _ => [0, 1],
            };
            let (r0, r1) = (others(j), others(i));
            let minor = a[r0[0]][r1[0]] * a[r0[1]][r1[1]] - a[r0[0]][r1[1]] * a[r0[1]][r1[0]];
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            *v = sign * minor / det;
        }
    }
    Some(inv)
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let inv = invert3(a)?;
    Some([0, 1, 2].map(|i| inv[i][0] * b[0] + inv[i][1] * b[1] + inv[i][2] * b[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_1_SQRT_2, PI};

    fn arc(c: [f64; 2], r: f64, a0: f64, a1: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let a = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn exact_points_give_the_exact_circle() {
        let pts = arc([10.0, -5.0], 37.0, 0.2, 1.4, 5);
        let (c, r) = taubin(&pts).unwrap();
        assert!((r - 37.0).abs() < 1e-9 && (c[0] - 10.0).abs() < 1e-9);
        let g = geometric(&pts, &[], ([c[0] + 1.0, c[1] - 2.0], r + 3.0)).unwrap();
        assert!((g.radius_m - 37.0).abs() < 1e-9 && g.rms_m < 1e-9);
    }

    #[test]
    fn tangency_pins_a_two_point_arc() {
        // A 90° turn of radius 20 about the origin between the lines x = 20 (entry) and
        // y = 20 (exit); centre on the inside of both.
        let pts = arc([0.0, 0.0], 20.0, 0.5, 1.0, 2);
        let lines = [
            Line {
                n: [-1.0, 0.0],
                d: -20.0,
                weight: 1.0,
            },
            Line {
                n: [0.0, -1.0],
                d: -20.0,
                weight: 1.0,
            },
        ];
        let g = geometric(&pts, &lines, ([2.0, 1.0], 15.0)).unwrap();
        assert!((g.radius_m - 20.0).abs() < 1e-8, "{g:?}");
    }

    #[test]
    fn the_tangent_circle_through_a_point_has_it_facing_the_corner() {
        // Lines y = 0 (centre above) and x = 100 (centre to the west) meet at (100, 0).
        let (a, b) = (
            Line {
                n: [0.0, 1.0],
                d: 0.0,
                weight: 1.0,
            },
            Line {
                n: [-1.0, 0.0],
                d: -100.0,
                weight: 1.0,
            },
        );
        for r in [3.0, 12.0, 30.0, 90.0] {
            let c = [100.0 - r, r];
            // A point of the arc between the tangent points, and its mirror on the far
            // side of the same circle, away from the corner.
            for angle in [-0.3, -PI / 4.0, -1.2] {
                let p = [c[0] + r * f64::cos(angle), c[1] + r * f64::sin(angle)];
                let (centre, radius) = tangent_through(&a, &b, p).unwrap();
                assert!((radius - r).abs() < 1e-9 * r, "{r} at {angle}: {radius}");
                assert!(dist(centre, c) < 1e-9 * r);
            }
            let far = [c[0] - r * FRAC_1_SQRT_2, c[1] + r * FRAC_1_SQRT_2];
            let (centre, radius) = tangent_through(&a, &b, far).unwrap();
            assert!(radius > r, "the far side of {r} m gives {radius}");
            assert!((centre[1] - radius).abs() < 1e-9 * radius);
            assert!((100.0 - centre[0] - radius).abs() < 1e-9 * radius);
        }
        // Parallel lines have no corner.
        assert!(tangent_through(
            &a,
            &Line {
                d: -50.0,
                n: [0.0, -1.0],
                ..a
            },
            [0.0, 10.0]
        )
        .is_none());
    }
}
