//! The straights' total-least-squares lines ([`fit_line`], [`StraightFit`]).

use super::*;

/// A straight's total-least-squares line and what its uncertainty needs.
#[derive(Clone, Copy, Debug)]
pub(super) struct StraightFit {
    pub(super) line: Line,
    /// Residual sum of squares, m².
    pub(super) rss: f64,
    /// Vertices fitted.
    pub(super) count: usize,
    pub(super) centroid: [f64; 2],
    /// Σ t² of the vertices along the line about their centroid, m².
    pub(super) stt: f64,
    /// Where the line is a chord through its turns' end vertices: how far off the true
    /// straight those vertices lie (their variance, m², on top of the noise); else 0.
    pub(super) end_var_m2: f64,
}

impl StraightFit {
    /// The line with its normal towards a turn's centre: left of the direction of
    /// `travel` for a left turn (`sign` +1), right for a right one. Judged by the
    /// travel, not by the side of the line the turn's vertices lie on: a tight corner's
    /// few vertices lie within the noise of both lines, and a 12 m corner at 1 m of noise
    /// got an exit line facing away from it, which put every tangent circle outside the
    /// corner.
    pub(super) fn towards_centre(&self, travel: [f64; 2], sign: f64) -> Line {
        let l = self.line;
        // n is the left normal of the direction (n_y, −n_x).
        let along = l.n[1] * travel[0] - l.n[0] * travel[1];
        if (along >= 0.0) == (sign > 0.0) {
            l
        } else {
            Line {
                n: [-l.n[0], -l.n[1]],
                d: -l.d,
                ..l
            }
        }
    }

    /// Weight of a tangency to this line near `p` (see [`Line::weight`]).
    pub(super) fn weight_at(&self, p: [f64; 2], sigma: f64) -> f64 {
        let n = self.line.n;
        let u = (p[0] - self.centroid[0]) * n[1] - (p[1] - self.centroid[1]) * n[0];
        let var = 1.0 / self.count as f64
            + if self.stt > 0.0 {
                u * u / self.stt
            } else {
                0.0
            };
        // A line whose vertices scatter more than the noise (a missed chicane, a
        // vertex of the turn taken for the straight) is that much less certain.
        let scatter = if self.count > 2 {
            (self.rss / (self.count - 2) as f64 / (sigma * sigma)).max(1.0)
        } else {
            1.0
        };
        // A chord through its turns' end vertices is that much less certain again.
        1.0 / (var * scatter * (1.0 + self.end_var_m2 / (sigma * sigma)))
    }
}

/// The directions of travel into and out of a turn: along the kept edges before its
/// first vertex and after its last (at least the thinning edge long, so noise cannot
/// reverse them).
pub(super) fn travel(w: &Work, keep: &[usize], run: &Run) -> ([f64; 2], [f64; 2]) {
    let dir = |a: usize, b: usize| {
        let (p, q) = (w.pts[keep[a]], w.pts[keep[b]]);
        [q[0] - p[0], q[1] - p[1]]
    };
    let m = keep.len();
    (
        dir(run.first.saturating_sub(1), run.first.max(1)),
        dir(run.last.min(m - 2), (run.last + 1).min(m - 1)),
    )
}

/// Total-least-squares line through points.
pub(super) fn fit_line(pts: &[[f64; 2]]) -> Option<StraightFit> {
    if pts.len() < 2 {
        return None;
    }
    let [mx, my] = circle::centroid(pts);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (x, y) = (p[0] - mx, p[1] - my);
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    // Direction: the principal axis; normal perpendicular to it.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let nrm = [-angle.sin(), angle.cos()];
    let d = nrm[0] * mx + nrm[1] * my;
    let (mut rss, mut stt) = (0.0, 0.0);
    for p in pts {
        rss += (nrm[0] * p[0] + nrm[1] * p[1] - d).powi(2);
        stt += ((p[0] - mx) * nrm[1] - (p[1] - my) * nrm[0]).powi(2);
    }
    Some(StraightFit {
        line: Line {
            n: nrm,
            d,
            weight: 1.0,
        },
        rss,
        count: pts.len(),
        centroid: [mx, my],
        stt,
        end_var_m2: 0.0,
    })
}
