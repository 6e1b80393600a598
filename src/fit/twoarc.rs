//! A compound turn: two circular arcs driven back to back, turning the same way, each
//! tangent to the other where they meet and to the fitted line on its own side.
//!
//! Given the lines, the curve has three parameters: where it leaves the entry line, the
//! first arc's length and its turn. The second arc turns the rest of the lines'
//! deflection, and its length is what puts its end on the exit line (a linear equation).
//! Points are scored by their distance to the whole path (entry ray, the two arcs, exit
//! ray), and the parameters found by a Nelder–Mead search from the caller's guess.
//!
//! Fitting the two circles of a split turn separately leaves their radii free to trade
//! against each other across a junction a hand trace marks with a vertex or two; joined
//! with a common tangent, the junction is where the geometry says it is.

use super::circle::{invert3, Line};
use super::transition::{along, deflection_near};
use std::f64::consts::PI;

/// One arc of a fitted pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arc {
    /// Centre, metres.
    pub centre: [f64; 2],
    /// Radius, metres.
    pub radius_m: f64,
    /// Where it starts, metres.
    pub from: [f64; 2],
    /// Where it ends, metres.
    pub to: [f64; 2],
    /// Signed turn, radians (positive: left).
    pub turn_rad: f64,
    /// Variance of the radius for unit vertex noise, m² (scale by σ²).
    pub unit_var_m2: f64,
}

impl Arc {
    /// The arc as a circle whose points miss it by `rms_m`, its radius's unit variance
    /// the only entry of the covariance known.
    pub fn circle(&self, rms_m: f64) -> super::circle::Circle {
        super::circle::Circle::with_radius_variance(
            self.centre,
            self.radius_m,
            rms_m,
            self.unit_var_m2,
        )
    }
}

/// A fitted pair of arcs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoArcs {
    /// The first and second arc, in driving order.
    pub arcs: [Arc; 2],
    /// Residual sum of squares of the points, m².
    pub rss: f64,
}

/// What the pair is fitted to.
#[derive(Clone, Copy, Debug)]
pub struct Pair<'a> {
    /// The traced vertices, in driving order (a neighbour on either side is welcome: the
    /// path runs on along both lines).
    pub points: &'a [[f64; 2]],
    /// The entry line, oriented with its normal towards the turn's centres.
    pub entry: Line,
    /// The exit line, oriented likewise.
    pub exit: Line,
    /// +1 for a left turn, −1 for a right one.
    pub sign: f64,
    /// The turn's signed total, roughly (it picks the lines' deflection modulo 2π).
    pub turn_hint: f64,
}

/// The path for parameters `x = (t, ln L1, φ1)`.
#[derive(Clone, Copy, Debug)]
struct Path {
    p0: [f64; 2],
    u_in: [f64; 2],
    u_out: [f64; 2],
    /// The arcs, their variances not yet known.
    arcs: [Arc; 2],
}

fn dir(h: f64) -> [f64; 2] {
    [h.cos(), h.sin()]
}

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0
    } else {
        x.sin() / x
    }
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

impl Pair<'_> {
    /// The lines' signed deflection, unwrapped to the branch nearest the hint.
    fn deflection(&self) -> f64 {
        let turn = self.sign * self.turn_hint;
        self.sign * deflection_near(&self.entry, &self.exit, self.sign, turn)
    }

    /// The foot of the first point on the entry line: where `t` is measured from.
    fn origin(&self) -> [f64; 2] {
        self.entry.foot(self.points[0])
    }

    fn path(&self, x: [f64; 3]) -> Option<Path> {
        let [t, ln_l1, phi1] = x;
        let total = self.deflection();
        let phi2 = total - phi1;
        if phi1 * self.sign <= 1e-4 || phi2 * self.sign <= 1e-4 {
            return None;
        }
        let u_in = along(&self.entry, self.sign);
        let u_out = along(&self.exit, self.sign);
        let o = self.origin();
        let p0 = [o[0] + t * u_in[0], o[1] + t * u_in[1]];
        let h0 = u_in[1].atan2(u_in[0]);
        let l1 = ln_l1.exp();
        let c1 = dir(h0 + 0.5 * phi1);
        let p1 = [
            p0[0] + l1 * sinc(0.5 * phi1) * c1[0],
            p0[1] + l1 * sinc(0.5 * phi1) * c1[1],
        ];
        let h1 = h0 + phi1;
        let c2 = dir(h1 + 0.5 * phi2);
        let denom = sinc(0.5 * phi2) * dot(self.exit.n, c2);
        let l2 = (self.exit.d - dot(self.exit.n, p1)) / denom;
        if !(l2 > 1e-3 && l2.is_finite() && l1 > 1e-3) {
            return None;
        }
        let p2 = [
            p1[0] + l2 * sinc(0.5 * phi2) * c2[0],
            p1[1] + l2 * sinc(0.5 * phi2) * c2[1],
        ];
        let arc = |from: [f64; 2], to: [f64; 2], h: f64, turn_rad: f64, l: f64| {
            let k = turn_rad / l;
            Arc {
                centre: [from[0] - h.sin() / k, from[1] + h.cos() / k],
                radius_m: 1.0 / k.abs(),
                from,
                to,
                turn_rad,
                unit_var_m2: f64::NAN,
            }
        };
        Some(Path {
            p0,
            u_in,
            u_out,
            arcs: [arc(p0, p1, h0, phi1, l1), arc(p1, p2, h1, phi2, l2)],
        })
    }

    /// Signed distance of `q` from the path's nearest piece.
    fn residual(path: &Path, q: [f64; 2]) -> f64 {
        let mut best = f64::INFINITY;
        let mut keep = |d: f64| {
            if d.abs() < best.abs() {
                best = d;
            }
        };
        // The rays: beyond the ends, the distance to the line; elsewhere to the end.
        let ray = |p: [f64; 2], u: [f64; 2], behind: bool| {
            let v = [q[0] - p[0], q[1] - p[1]];
            let a = dot(v, u);
            let side = v[0] * u[1] - v[1] * u[0];
            if (a <= 0.0) == behind {
                side
            } else {
                dot(v, v).sqrt()
            }
        };
        keep(ray(path.p0, path.u_in, true));
        keep(ray(path.arcs[1].to, path.u_out, false));
        for &Arc {
            centre: c,
            radius_m: r,
            from,
            to,
            turn_rad: turn,
            ..
        } in &path.arcs
        {
            let (v0, vq) = ([from[0] - c[0], from[1] - c[1]], [q[0] - c[0], q[1] - c[1]]);
            let mut a = (v0[0] * vq[1] - v0[1] * vq[0]).atan2(dot(v0, vq));
            if a * turn < 0.0 {
                a += 2.0 * PI * turn.signum();
            }
            if a / turn <= 1.0 {
                keep(dot(vq, vq).sqrt() - r);
            } else {
                let e = [q[0] - to[0], q[1] - to[1]];
                keep(dot(e, e).sqrt());
            }
        }
        best
    }

    /// Each point's signed distance from `path`.
    fn residuals(&self, path: &Path) -> Vec<f64> {
        self.points
            .iter()
            .map(|&q| Self::residual(path, q))
            .collect()
    }

    fn rss(&self, x: [f64; 3]) -> f64 {
        self.path(x).map_or(f64::INFINITY, |p| {
            self.residuals(&p).iter().map(|r| r.powi(2)).sum()
        })
    }

    /// The best of the fits from several guesses `(t0, l1, phi1)` ([`Pair::fit`]) that
    /// `keep` accepts: the residual has flat valleys where the first arc is too short to
    /// touch any point, and a start that falls into one stays there at any radius (a
    /// 13 m corner's pair started from its split's own first arc came out 4.5 m, its
    /// residual seven times the 13 m one's).
    pub fn fit_best(
        &self,
        guesses: impl IntoIterator<Item = (f64, f64, f64)>,
        keep: impl Fn(&TwoArcs) -> bool,
    ) -> Option<TwoArcs> {
        guesses
            .into_iter()
            .filter_map(|(t0, l1, phi1)| self.fit(t0, l1, phi1))
            .filter(|f| keep(f))
            .min_by(|a, b| a.rss.total_cmp(&b.rss))
    }

    /// Fits the pair from a guess: the first arc starting `t0` metres along the entry line
    /// from the first point's foot, `l1` metres long, turning `phi1` (signed). `None` when
    /// no valid pair is found near it.
    pub fn fit(&self, t0: f64, l1: f64, phi1: f64) -> Option<TwoArcs> {
        let x0 = [t0, l1.max(0.5).ln(), phi1];
        let steps = [0.1 * l1.abs() + 1.0, 0.2, 0.15 * phi1.abs() + 0.02];
        let x = nelder_mead(|x| self.rss(x), x0, steps, 1000)?;
        let path = self.path(x)?;
        let r0 = self.residuals(&path);
        let rss = r0.iter().map(|r| r.powi(2)).sum();
        // Unit covariance of (t, ln L1, φ1) from the residuals' Jacobian, and the radii's
        // variances through their own gradients.
        let h = [1e-4 * (1.0 + l1), 1e-5, 1e-6];
        let at = |x: [f64; 3]| -> Option<(Vec<f64>, [f64; 2])> {
            let p = self.path(x)?;
            Some((self.residuals(&p), [p.arcs[0].radius_m, p.arcs[1].radius_m]))
        };
        let mut jac = vec![[0.0; 3]; r0.len()];
        let mut grad = [[0.0; 3]; 2];
        for j in 0..3 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += h[j];
            xm[j] -= h[j];
            let ((rp, gp), (rm, gm)) = (at(xp)?, at(xm)?);
            for i in 0..r0.len() {
                jac[i][j] = (rp[i] - rm[i]) / (2.0 * h[j]);
            }
            for a in 0..2 {
                grad[a][j] = (gp[a] - gm[a]) / (2.0 * h[j]);
            }
        }
        let mut jtj = [[0.0; 3]; 3];
        for row in &jac {
            for a in 0..3 {
                for b in 0..3 {
                    jtj[a][b] += row[a] * row[b];
                }
            }
        }
        let cov = invert3(jtj);
        let var = |g: [f64; 3]| {
            cov.map_or(f64::NAN, |c| {
                (0..3)
                    .map(|a| (0..3).map(|b| g[a] * c[a][b] * g[b]).sum::<f64>())
                    .sum()
            })
        };
        let arc = |i: usize| Arc {
            unit_var_m2: var(grad[i]),
            ..path.arcs[i]
        };
        Some(TwoArcs {
            arcs: [arc(0), arc(1)],
            rss,
        })
    }
}

/// Nelder–Mead minimisation of `f` from `x0` with initial steps `steps`, until the
/// simplex has shrunk to 10⁻⁴ of them (or after `iters` steps); `None` when `f` is
/// infinite at every vertex of the starting simplex or at the end.
fn nelder_mead(
    f: impl Fn([f64; 3]) -> f64,
    x0: [f64; 3],
    steps: [f64; 3],
    iters: usize,
) -> Option<[f64; 3]> {
    let mut simplex: Vec<([f64; 3], f64)> = (0..4)
        .map(|i| {
            let mut x = x0;
            if i > 0 {
                x[i - 1] += steps[i - 1];
            }
            (x, f(x))
        })
        .collect();
    if simplex.iter().all(|v| !v.1.is_finite()) {
        return None;
    }
    let lerp = |a: [f64; 3], b: [f64; 3], t: f64| [0, 1, 2].map(|k| a[k] + t * (b[k] - a[k]));
    for _ in 0..iters {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let worst = simplex[3].1;
        let x_best = simplex[0].0;
        let size = simplex[1..]
            .iter()
            .flat_map(|v| (0..3).map(move |k| (v.0[k] - x_best[k]).abs() / steps[k]))
            .fold(0.0, f64::max);
        if worst.is_finite() && size < 1e-4 {
            break;
        }
        let centroid = [0, 1, 2].map(|k| simplex[..3].iter().map(|v| v.0[k]).sum::<f64>() / 3.0);
        let xw = simplex[3].0;
        let xr = lerp(centroid, xw, -1.0);
        let fr = f(xr);
        if fr < simplex[0].1 {
            let xe = lerp(centroid, xw, -2.0);
            let fe = f(xe);
            simplex[3] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[2].1 {
            simplex[3] = (xr, fr);
        } else {
            let xc = lerp(centroid, xw, 0.5);
            let fc = f(xc);
            if fc < worst {
                simplex[3] = (xc, fc);
            } else {
                let x_best = simplex[0].0;
                for v in &mut simplex[1..] {
                    v.0 = lerp(x_best, v.0, 0.5);
                    v.1 = f(v.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex[0].1.is_finite().then_some(simplex[0].0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_through(p: [f64; 2], u: [f64; 2], centre_side: f64) -> Line {
        // Normal: u turned left (centre_side > 0) or right.
        let n = if centre_side > 0.0 {
            [-u[1], u[0]]
        } else {
            [u[1], -u[0]]
        };
        Line {
            n,
            d: dot(n, p),
            weight: 1.0,
        }
    }

    /// Samples a path of two arcs from the origin heading east.
    fn sample(
        k1: f64,
        phi1: f64,
        k2: f64,
        phi2: f64,
        every_rad: f64,
    ) -> (Vec<[f64; 2]>, [f64; 2], f64) {
        let mut pts = vec![[-30.0, 0.0], [-10.0, 0.0]];
        let (mut p, mut h) = ([0.0, 0.0], 0.0f64);
        for (k, phi) in [(k1, phi1), (k2, phi2)] {
            let n = (phi.abs() / every_rad).ceil() as usize;
            let ds = phi / k / n as f64;
            for _ in 0..n {
                // The chord of the step, along its middle heading.
                let (hm, chord) = (h + 0.5 * k * ds, ds * sinc(0.5 * k * ds));
                p = [p[0] + chord * hm.cos(), p[1] + chord * hm.sin()];
                h += k * ds;
                pts.push(p);
            }
        }
        let u = dir(h);
        pts.push([p[0] + 10.0 * u[0], p[1] + 10.0 * u[1]]);
        pts.push([p[0] + 30.0 * u[0], p[1] + 30.0 * u[1]]);
        (pts, p, h)
    }

    #[test]
    fn recovers_a_compound_turn_either_way() {
        for (k1, phi1, k2, phi2) in [
            (1.0 / 15.0, 1.2, 1.0 / 35.0, 1.1),
            (-1.0 / 40.0, -0.7, -1.0 / 20.0, -1.9),
        ] {
            let (pts, end, h) = sample(k1, phi1, k2, phi2, 0.2);
            let entry = line_through([0.0, 0.0], [1.0, 0.0], k1.signum());
            let exit = line_through(end, dir(h), k2.signum());
            let pair = Pair {
                points: &pts,
                entry,
                exit,
                sign: k1.signum(),
                turn_hint: phi1 + phi2,
            };
            // A guess 20 % off in every parameter.
            let fit = pair.fit(35.0, 1.2 * phi1 / k1, 0.8 * phi1).expect("fits");
            assert!(fit.rss < 1e-6, "{fit:?}");
            assert!(
                (fit.arcs[0].radius_m - 1.0 / k1.abs()).abs() < 1e-3,
                "{fit:?}"
            );
            assert!(
                (fit.arcs[1].radius_m - 1.0 / k2.abs()).abs() < 1e-3,
                "{fit:?}"
            );
            assert!((fit.arcs[0].turn_rad - phi1).abs() < 1e-4, "{fit:?}");
            assert!(fit.arcs.iter().all(|a| a.unit_var_m2 > 0.0), "{fit:?}");
        }
    }
}
