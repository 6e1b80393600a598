//! A turn with clothoid transitions: straight → clothoid (curvature 0 → 1/R over a length
//! L) → circular arc of radius R → clothoid back to 0 → straight, the two straights being
//! the fitted lines on either side. Given the lines, the curve has two parameters (R, L);
//! L = 0 is the plain arc tangent to both lines.
//!
//! The curve is built by integrating its curvature from a point on the entry line and
//! sliding it along that line until it ends on the exit line. Points are scored by their
//! distance to the curve (sampled finely, straights extended), and (R, L) found by a
//! Brent search on R for each L of a grid, refined around the best.

use super::circle::Line;

/// A fitted transition curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransitionCurve {
    /// Arc radius, metres.
    pub radius_m: f64,
    /// Length of each clothoid, metres.
    pub transition_m: f64,
    /// Where the entry clothoid starts (on the entry line), the arc starts, the arc ends,
    /// and the exit clothoid ends (on the exit line).
    pub points: [[f64; 2]; 4],
    /// Centre of the arc.
    pub centre: [f64; 2],
    /// Residual sum of squares of the points, m².
    pub rss: f64,
}

/// Direction of travel along a line whose normal points to the turn's centre.
pub(super) fn along(l: &Line, sign: f64) -> [f64; 2] {
    // For a left turn (sign > 0) the centre is on the left: travel is the normal turned
    // clockwise.
    if sign > 0.0 {
        [l.n[1], -l.n[0]]
    } else {
        [-l.n[1], l.n[0]]
    }
}

/// A sampled curve (straights extended), its four key points and its arc's centre.
type Built = (Vec<[f64; 2]>, [[f64; 2]; 4], [f64; 2]);

/// The curve for (R, L), sampled, with its four key points and centre; `None` when the
/// turn cannot hold the transitions (arc turn ≤ 0) or the lines are parallel.
fn build(
    entry: &Line,
    exit: &Line,
    sign: f64,
    turn: f64,
    radius_m: f64,
    transition_m: f64,
) -> Option<Built> {
    let arc_turn = turn - transition_m / radius_m;
    if !(arc_turn > 0.0 && radius_m > 0.0) {
        return None;
    }
    let u_in = along(entry, sign);
    let h0 = u_in[1].atan2(u_in[0]);
    // Start on the entry line: the foot of the origin's projection.
    let start = [entry.d * entry.n[0], entry.d * entry.n[1]];
    let mut pts = Vec::with_capacity(160);
    let (mut p, mut h) = (start, h0);
    let mut keys = [[0.0; 2]; 4];
    keys[0] = p;
    // The first slot becomes the far point of the entry straight below.
    pts.extend([p, p]);
    let k = sign / radius_m;
    // Steps of length ds, each along the heading at its middle. With the curvature
    // changing linearly over a step, from k0 to k1, that heading is h + ds/2 · (3k0 + k1)/4
    // and the heading gains ds · (k0 + k1)/2. Along a clothoid or an arc those middle
    // headings change by amounts that themselves change by a constant, so each step's
    // direction is the last one's rotated, and the rotation is itself rotated: three
    // sines and cosines per piece instead of one per step.
    let mut run =
        |p: &mut [f64; 2], first_mid: f64, first_turn: f64, turn_change: f64, n: usize, ds: f64| {
            let (mut dir_s, mut dir_c) = first_mid.sin_cos();
            let (mut rot_s, mut rot_c) = first_turn.sin_cos();
            let (q_s, q_c) = turn_change.sin_cos();
            for _ in 0..n {
                *p = [p[0] + ds * dir_c, p[1] + ds * dir_s];
                pts.push(*p);
                (dir_c, dir_s) = (dir_c * rot_c - dir_s * rot_s, dir_s * rot_c + dir_c * rot_s);
                (rot_c, rot_s) = (rot_c * q_c - rot_s * q_s, rot_s * q_c + rot_c * q_s);
            }
        };
    // Each clothoid in `steps` steps: the curvature k·i/steps at the i-th step's start
    // (entry) or k·(steps − i)/steps (exit). With n = steps and a = k·ds/n, the entry's
    // middle headings are h + a(i²/2 + i/2 + 1/8), the exit's
    // h + a(n·i − i²/2 − i/2 + n/2 − 1/8).
    let steps = 10;
    if transition_m > 0.0 {
        let ds = transition_m / steps as f64;
        let a = k * ds / steps as f64;
        run(&mut p, h + a / 8.0, a, a, steps, ds);
        h += 0.5 * k * transition_m;
    }
    keys[1] = p;
    let centre = [
        p[0] - sign * radius_m * h.sin(),
        p[1] + sign * radius_m * h.cos(),
    ];
    let arc_steps = ((arc_turn.to_degrees() / 4.0).ceil() as usize).max(4);
    let ds = radius_m * arc_turn / arc_steps as f64;
    run(&mut p, h + 0.5 * k * ds, k * ds, 0.0, arc_steps, ds);
    h += k * ds * arc_steps as f64;
    keys[2] = p;
    if transition_m > 0.0 {
        let ds = transition_m / steps as f64;
        let a = k * ds / steps as f64;
        let n = steps as f64;
        run(
            &mut p,
            h + a * (4.0 * n - 1.0) / 8.0,
            a * (n - 1.0),
            -a,
            steps,
            ds,
        );
    }
    keys[3] = p;
    // Slide along the entry line so that the end lies on the exit line.
    let denom = exit.n[0] * u_in[0] + exit.n[1] * u_in[1];
    if denom.abs() < 1e-6 {
        return None;
    }
    let s = (exit.d - (exit.n[0] * p[0] + exit.n[1] * p[1])) / denom;
    let shift = |q: [f64; 2]| [q[0] + s * u_in[0], q[1] + s * u_in[1]];
    for q in &mut pts[1..] {
        *q = shift(*q);
    }
    let keys = keys.map(shift);
    let centre = shift(centre);
    // The straights on either side.
    let u_out = along(exit, sign);
    let first = pts[1];
    pts[0] = [first[0] - 2000.0 * u_in[0], first[1] - 2000.0 * u_in[1]];
    let last = *pts.last().expect("non-empty");
    pts.push([last[0] + 2000.0 * u_out[0], last[1] + 2000.0 * u_out[1]]);
    Some((pts, keys, centre))
}

/// Squared distance from `q` to the segment `a`–`b`.
fn seg_dist2(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let p = crate::course::nearest_on_segment(q, a, b).0;
    (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)
}

/// Σ squared distances from `points` to the polyline `curve`, both in driving order: each
/// point's nearest segment is found by walking on from the previous point's, so the cost
/// is linear in the two lengths (a point never lies before its predecessor's segment by
/// more than the noise, which the walk's tie-breaking absorbs).
fn rss(points: &[[f64; 2]], curve: &[[f64; 2]]) -> f64 {
    let mut j = 0;
    let mut total = 0.0;
    for &q in points {
        let mut best = seg_dist2(q, curve[j], curve[j + 1]);
        while j + 2 < curve.len() {
            let d = seg_dist2(q, curve[j + 1], curve[j + 2]);
            if d <= best {
                best = d;
                j += 1;
            } else {
                break;
            }
        }
        total += best;
    }
    total
}

/// The turn from `entry` to `exit` (normals towards the centre) for a turn to the side
/// `sign`, radians in (−π, π]: positive when the lines turn the expected way.
pub fn deflection(entry: &Line, exit: &Line, sign: f64) -> f64 {
    let (a, b) = (along(entry, sign), along(exit, sign));
    sign * (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1])
}

/// [`deflection`] on the branch nearest `turn` (radians, positive the expected way): the
/// lines of a hairpin beyond 180° deflect by more than half a revolution.
pub fn deflection_near(entry: &Line, exit: &Line, sign: f64, turn: f64) -> f64 {
    let d = deflection(entry, exit, sign);
    d + 2.0 * std::f64::consts::PI * ((turn - d) / (2.0 * std::f64::consts::PI)).round()
}

/// A traced turn between its two fitted lines: what the transition curve is fitted to.
#[derive(Clone, Copy, Debug)]
pub struct Bend<'a> {
    /// The traced vertices of the turn (and a neighbour on either side), in driving order.
    pub points: &'a [[f64; 2]],
    /// The entry line, normal towards the centre.
    pub entry: Line,
    /// The exit line, normal towards the centre.
    pub exit: Line,
    /// +1 for a left turn, −1 for a right one.
    pub sign: f64,
    /// The turn between the lines, radians (> 0).
    pub turn: f64,
}

impl<'a> Bend<'a> {
    /// The turn traced by `points` between its `entry` and `exit` lines, turning as much
    /// as the lines deflect.
    pub fn between(points: &'a [[f64; 2]], entry: Line, exit: Line, sign: f64) -> Self {
        Self {
            points,
            entry,
            exit,
            sign,
            turn: deflection(&entry, &exit, sign),
        }
    }

    fn curve(&self, radius_m: f64, transition_m: f64) -> Option<Built> {
        build(
            &self.entry,
            &self.exit,
            self.sign,
            self.turn,
            radius_m,
            transition_m,
        )
    }

    /// Σ squared distances of the points to the curve (R, L); `None` if it cannot be built.
    fn rss(&self, radius_m: f64, transition_m: f64) -> Option<f64> {
        self.curve(radius_m, transition_m)
            .map(|(c, _, _)| rss(self.points, &c))
    }

    /// The curve of transition length `l` fitted best over R from half to twice `r0`
    /// (and no tighter than a road turns, [`super::MIN_RADIUS_M`]).
    fn best_radius(&self, r0: f64, l: f64) -> Option<TransitionCurve> {
        let score = |r: f64| self.rss(r, l).unwrap_or(f64::INFINITY);
        let lo = (0.5 * r0).max(super::MIN_RADIUS_M);
        let (r, _) = crate::linkage::brent(score, lo, (2.0 * r0).max(2.0 * lo), 1e-3 * r0);
        let (_, points4, centre) = self.curve(r, l)?;
        let f = score(r);
        f.is_finite().then_some(TransitionCurve {
            radius_m: r,
            transition_m: l,
            points: points4,
            centre,
            rss: f,
        })
    }

    /// The plain tangent arc (L = 0) fitted best over R from half to twice `r0`.
    pub fn plain(&self, r0: f64) -> Option<TransitionCurve> {
        self.best_radius(r0, 0.0)
    }

    /// d²RSS/dR² at (R, L), by central differences: the radius's precision.
    pub fn radius_curvature(&self, radius_m: f64, transition_m: f64) -> f64 {
        let h = 0.005 * radius_m;
        let f = |r: f64| self.rss(r, transition_m).unwrap_or(f64::NAN);
        (f(radius_m + h) - 2.0 * f(radius_m) + f(radius_m - h)) / (h * h)
    }

    /// Fits the plain tangent arc (L = 0) and the best curve with transitions, each with
    /// its radius from half to twice `r0`, the radius of the one circle through the turn.
    /// Returns both.
    ///
    /// Clothoids of length L into an arc of radius R shift it by p = L²/24R, and the one
    /// circle through such a turn has a radius of about R + p·sec(θ/2)/(sec(θ/2) − 1):
    /// 4 % above R at the longest clothoids tried, whatever the turn θ. So every search
    /// brackets the circle's radius, not the last search's result: searches that each
    /// bracketed the one before walked a turn down by halves, to a 3.3 m clothoid turn at
    /// Monza's Roggia chicane that missed its vertices by 3.7 m (RMS) and put Monza's
    /// loss at 15.9 MPG instead of 1.6.
    pub fn fit(&self, r0: f64) -> Option<(TransitionCurve, TransitionCurve)> {
        let plain = self.best_radius(r0, 0.0)?;
        // L up to what leaves the arc a third of the turn: a turn that is all transition
        // (clothoid to clothoid) is beyond what a few traced vertices can tell apart.
        let l_max = self.turn * plain.radius_m / 3.0;
        let mut best = plain;
        for i in 1..=8 {
            let l = l_max * i as f64 / 8.0;
            if let Some(c) = self.best_radius(r0, l) {
                if c.rss < best.rss {
                    best = c;
                }
            }
        }
        // Refine L around the best grid value (Brent, to the bracket that six ternary
        // steps would leave).
        if best.transition_m > 0.0 {
            let (a, b) = (
                (best.transition_m - l_max / 8.0).max(0.0),
                (best.transition_m + l_max / 8.0).min(l_max),
            );
            let f = |l| self.best_radius(r0, l).map_or(f64::INFINITY, |c| c.rss);
            let (l, _) = crate::linkage::brent(f, a, b, (2.0f64 / 3.0).powi(6) * (b - a));
            if let Some(c) = self.best_radius(r0, l) {
                if c.rss < best.rss {
                    best = c;
                }
            }
        }
        Some((plain, best))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_clothoid_curve() {
        // Entry along y = 0 heading east, exit after a 90° left turn: lines y = 0 (centre
        // above: normal +y, d = 0) and x = 100 (centre to the west: normal −x, d = −100).
        let entry = Line {
            n: [0.0, 1.0],
            d: 0.0,
            weight: 1.0,
        };
        let exit = Line {
            n: [-1.0, 0.0],
            d: -100.0,
            weight: 1.0,
        };
        let turn = std::f64::consts::FRAC_PI_2;
        let (curve, _, _) = build(&entry, &exit, 1.0, turn, 40.0, 20.0).unwrap();
        // Sample the true curve as vertices (its own interior).
        let pts: Vec<[f64; 2]> = curve[1..curve.len() - 1]
            .iter()
            .step_by(6)
            .copied()
            .collect();
        let bend = Bend {
            points: &pts,
            entry,
            exit,
            sign: 1.0,
            turn,
        };
        let (plain, best) = bend.fit(45.0).unwrap();
        assert!((best.radius_m - 40.0).abs() < 0.2, "{best:?}");
        assert!((best.transition_m - 20.0).abs() < 1.0, "{best:?}");
        assert!(
            best.rss < 1e-3 && plain.rss > 10.0 * best.rss.max(1e-6),
            "{plain:?} {best:?}"
        );
        // The curve ends on both lines.
        let [s, _, _, e] = best.points;
        assert!(
            s[1].abs() < 1e-6 && (e[0] - 100.0).abs() < 1e-6,
            "{s:?} {e:?}"
        );
    }
}
