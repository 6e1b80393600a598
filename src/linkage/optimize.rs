//! Finding the best linkage of an objective within the design space.
//!
//! The surfaces of the paper's Figs. 6 and 9 are long, flat, curved valleys and, since
//! the errors enter as absolute values, not smooth. The search is therefore built from
//! derivative-free one-dimensional steps that follow the valley the way Fig. 7 does:
//!
//! 1. the *valley function* `v(R3) = min over AA of f(R3, AA)` is evaluated by a scan of
//!    the AA range (to find the basin) and a golden-section refinement around the best
//!    scanned angle;
//! 2. `v` is scanned over the R3 range on the same grid, and refined by golden section
//!    around its best grid value.
//!
//! Golden section shrinks its bracket by 0.618 per step and stops at [`Precision`], so
//! the optimum is located to that precision wherever the basin is unimodal at grid scale
//! and the objective changes faster than the inner search's own noise. In a valley as
//! flat as the paper's, where moving R3 by a millimetre changes the value by less than
//! one part in a million, the location is not well defined; the [`NearOptimal`] ranges
//! are the meaningful answer there, and the value itself is accurate.
//! Designs that break a [`Constraints`] bound are treated as infinitely bad.

use super::{Chassis, Layout, Linkage, Objective};
use rayon::prelude::*;

/// The length a design space is searched along, with the Ackermann angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// The tie-rod length `R3`, behind the axle (the paper's Figs. 6, 7, 9).
    TieRod,
    /// The steering-arm length `R2`, in the given layout (where packaging bounds it).
    Arm(Layout),
}

impl Axis {
    /// The linkage at length `x_m` and angle `aa_rad` along this axis.
    pub fn linkage(
        self,
        track_m: f64,
        x_m: f64,
        aa_rad: f64,
    ) -> Result<Linkage, super::LinkageError> {
        match self {
            Self::TieRod => Linkage::from_tie_rod(track_m, x_m, aa_rad),
            Self::Arm(layout) => Linkage::from_arm_in(layout, track_m, x_m, aa_rad),
        }
    }

    /// A linkage's coordinate along this axis, metres.
    pub fn of(self, linkage: &Linkage) -> f64 {
        match self {
            Self::TieRod => linkage.r3_m(),
            Self::Arm(_) => linkage.r2_m(),
        }
    }
}

/// The box the search runs in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesignSpace {
    /// What `x_m` measures.
    pub axis: Axis,
    /// Length range along the axis, metres.
    pub x_m: (f64, f64),
    /// Ackermann-angle range, radians.
    pub aa_rad: (f64, f64),
}

/// The Ackermann angles every design space spans, radians: 1° to 45°.
pub const AA_RANGE_RAD: (f64, f64) = (std::f64::consts::PI / 180.0, std::f64::consts::FRAC_PI_4);

impl DesignSpace {
    /// The default box for a chassis: `R3` from 10 % to 99 % of the track, `AA` from 1° to 45°.
    pub fn for_chassis(chassis: &Chassis) -> Self {
        Self {
            axis: Axis::TieRod,
            x_m: (0.10 * chassis.track_m(), 0.99 * chassis.track_m()),
            aa_rad: AA_RANGE_RAD,
        }
    }

    /// Arm lengths `arm_m` in `layout`, `AA` from 1° to 45°.
    pub fn for_arms(layout: Layout, arm_m: (f64, f64)) -> Self {
        Self {
            axis: Axis::Arm(layout),
            x_m: arm_m,
            aa_rad: AA_RANGE_RAD,
        }
    }
}

/// What a design must satisfy besides being buildable.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Constraints {
    /// The outside wheel must reach at least this angle before lock, radians
    /// (from the rules' minimum turning radius).
    pub min_lock_outside_rad: Option<f64>,
    /// Packaging bounds on the steering-arm length `R2`, metres, inclusive.
    pub r2_m: Option<(f64, f64)>,
}

impl Constraints {
    /// Whether `linkage` satisfies every bound.
    pub fn admit(&self, linkage: &Linkage) -> bool {
        self.min_lock_outside_rad
            .is_none_or(|need| linkage.lock_outside_rad() >= need)
            && self
                .r2_m
                .is_none_or(|(lo, hi)| (lo..=hi).contains(&linkage.r2_m()))
    }
}

/// How finely to search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Precision {
    /// Grid points per axis for the basin scan.
    pub grid: usize,
    /// Stop refining R3 when the bracket is narrower than this, metres.
    pub r3_m: f64,
    /// Stop refining AA when the bracket is narrower than this, radians.
    pub aa_rad: f64,
    /// Designs within this fraction of the best value count as near-optimal.
    pub near_fraction: f64,
    /// Whether to map the near-optimal region (it costs more evaluations than the
    /// search itself); without it the region is the optimum alone.
    pub near_region: bool,
}

impl Default for Precision {
    /// A 48-point grid, R3 to 1 µm, AA to 1e-7 rad (6e-6°), near-optimal within 1 %.
    fn default() -> Self {
        Self {
            grid: 48,
            r3_m: 1e-6,
            aa_rad: 1e-7,
            near_fraction: 0.01,
            near_region: true,
        }
    }
}

/// The designs whose value is within [`Precision::near_fraction`] of the best.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearOptimal {
    /// The value at or below which a design counts.
    pub threshold: f64,
    /// The axis `x_m` runs along.
    pub axis: Axis,
    /// The range they span along the search axis (R3 or R2), metres.
    pub x_m: (f64, f64),
    /// The AA range they span, radians.
    pub aa_rad: (f64, f64),
}

/// The best design found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Optimum {
    /// The linkage.
    pub linkage: Linkage,
    /// Its objective value.
    pub value: f64,
    /// How much freedom the flat valley leaves.
    pub near: NearOptimal,
}

/// Why no optimum could be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimizeError {
    /// The box is empty or inverted.
    #[error("design space R3 {r3_lo_m}..{r3_hi_m} m, AA {aa_lo_deg}..{aa_hi_deg}° is empty")]
    EmptySpace {
        /// Lower R3 bound.
        r3_lo_m: f64,
        /// Upper R3 bound.
        r3_hi_m: f64,
        /// Lower AA bound, degrees.
        aa_lo_deg: f64,
        /// Upper AA bound, degrees.
        aa_hi_deg: f64,
    },
    /// Every grid point breaks a constraint or cannot be evaluated.
    #[error("no linkage in the design space satisfies the constraints (minimum turning radius, arm length) and steers every turn")]
    NoFeasibleDesign,
}

struct Search<'a> {
    chassis: &'a Chassis,
    space: DesignSpace,
    constraints: Constraints,
    precision: Precision,
    objective: &'a Objective<'a>,
}

/// Minimises `objective` over `space` subject to `constraints`.
pub fn optimize(
    chassis: &Chassis,
    space: DesignSpace,
    constraints: Constraints,
    precision: Precision,
    objective: &Objective,
) -> Result<Optimum, OptimizeError> {
    let (r3_lo, r3_hi) = space.x_m;
    let (aa_lo, aa_hi) = space.aa_rad;
    if !(r3_lo < r3_hi && aa_lo < aa_hi && precision.grid >= 3) {
        return Err(OptimizeError::EmptySpace {
            r3_lo_m: r3_lo,
            r3_hi_m: r3_hi,
            aa_lo_deg: aa_lo.to_degrees(),
            aa_hi_deg: aa_hi.to_degrees(),
        });
    }
    let search = Search {
        chassis,
        space,
        constraints,
        precision,
        objective,
    };
    let grid = super::surface::linspace(r3_lo, r3_hi, precision.grid);
    let scanned: Vec<(f64, f64)> = grid.par_iter().map(|&r3| search.valley_at(r3)).collect();
    let (i, _) = scanned
        .iter()
        .enumerate()
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .expect("the grid has at least 3 points");
    if !scanned[i].1.is_finite() {
        return Err(OptimizeError::NoFeasibleDesign);
    }
    let lo = grid[i.saturating_sub(1)];
    let hi = grid[(i + 1).min(grid.len() - 1)];
    let refined = golden(|r3| search.valley_at(r3).1, lo, hi, precision.r3_m);
    let (r3, (aa, value)) = if refined.1 <= scanned[i].1 {
        (refined.0, search.valley_at(refined.0))
    } else {
        (grid[i], scanned[i])
    };
    let linkage = space
        .axis
        .linkage(chassis.track_m(), r3, aa)
        .expect("the search only visits buildable linkages");
    let near = if precision.near_region {
        search.near_optimal(r3, value)
    } else {
        NearOptimal {
            threshold: value,
            axis: space.axis,
            x_m: (r3, r3),
            aa_rad: (aa, aa),
        }
    };
    Ok(Optimum {
        linkage,
        value,
        near,
    })
}

impl Search<'_> {
    fn value(&self, r3: f64, aa: f64) -> f64 {
        self.space
            .axis
            .linkage(self.chassis.track_m(), r3, aa)
            .ok()
            .filter(|l| self.constraints.admit(l))
            .and_then(|l| (self.objective)(&l))
            .unwrap_or(f64::INFINITY)
    }

    /// The valley function: the best AA at this R3 and its value.
    fn valley_at(&self, r3: f64) -> (f64, f64) {
        let (lo, hi) = self.space.aa_rad;
        let grid = super::surface::linspace(lo, hi, self.precision.grid);
        let (j, best) = grid
            .iter()
            .map(|&aa| self.value(r3, aa))
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("the grid has at least 3 points");
        if !best.is_finite() {
            return (grid[j], best);
        }
        let a = grid[j.saturating_sub(1)];
        let b = grid[(j + 1).min(grid.len() - 1)];
        let (aa, v) = golden(|aa| self.value(r3, aa), a, b, self.precision.aa_rad);
        if v <= best {
            (aa, v)
        } else {
            (grid[j], best)
        }
    }

    fn near_optimal(&self, r3_best: f64, best: f64) -> NearOptimal {
        let threshold = best + self.precision.near_fraction * best.abs();
        let within_r3 = |r3: f64| self.valley_at(r3).1 <= threshold;
        let (r3_lo, r3_hi) = self.space.x_m;
        let r3_range = (
            edge(within_r3, r3_best, r3_lo),
            edge(within_r3, r3_best, r3_hi),
        );
        // The AA extent of the region: at sampled R3 across its span, walk out from the
        // valley floor to where the value crosses the threshold on each side.
        let (aa_lo, aa_hi) = self.space.aa_rad;
        let mut aa_range = (f64::INFINITY, f64::NEG_INFINITY);
        for r3 in super::surface::linspace(r3_range.0, r3_range.1, 33) {
            let (aa_best, v) = self.valley_at(r3);
            if v > threshold {
                continue;
            }
            let within = |aa: f64| self.value(r3, aa) <= threshold;
            aa_range.0 = aa_range.0.min(edge(within, aa_best, aa_lo));
            aa_range.1 = aa_range.1.max(edge(within, aa_best, aa_hi));
        }
        NearOptimal {
            threshold,
            axis: self.space.axis,
            x_m: r3_range,
            aa_rad: aa_range,
        }
    }
}

/// From `inside` (which satisfies `pred`) towards `bound`, the last point that still
/// satisfies it, by bisection (to a billionth of the distance).
fn edge(pred: impl Fn(f64) -> bool, inside: f64, bound: f64) -> f64 {
    if pred(bound) {
        return bound;
    }
    let (mut a, mut b) = (inside, bound);
    for _ in 0..30 {
        let m = 0.5 * (a + b);
        if pred(m) {
            a = m;
        } else {
            b = m;
        }
    }
    a
}

/// Golden-section minimisation of `f` on `[a, b]` to a bracket narrower than `tol`;
/// the ends are candidates too, so a minimum on the boundary is found.
pub(crate) fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let ends = [(a, f(a)), (b, f(b))];
    let mut c = b - INV_PHI * (b - a);
    let mut d = a + INV_PHI * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while (b - a).abs() > tol {
        if fc <= fd {
            b = d;
            (d, fd) = (c, fc);
            c = b - INV_PHI * (b - a);
            fc = f(c);
        } else {
            a = c;
            (c, fc) = (d, fd);
            d = a + INV_PHI * (b - a);
            fd = f(d);
        }
    }
    let mid = if fc <= fd { (c, fc) } else { (d, fd) };
    [mid, ends[0], ends[1]]
        .into_iter()
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .expect("three candidates")
}

/// Brent's minimisation of `f` on `[a, b]`: parabolic steps through the three best
/// points where they behave, golden-section steps where not, until the bracket is
/// narrower than `tol`. On a smooth minimum it needs about a third of the evaluations
/// of [`golden`]; it does not try the ends, so a minimum on the boundary is found to
/// within `tol` of it. A value that is not finite (no model there) only forces golden
/// steps.
pub(crate) fn brent(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let tol1 = 0.25 * tol;
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if (x - m).abs() <= 2.0 * tol1 - 0.5 * (b - a) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol1 {
            // The parabola through (v, fv), (w, fw), (x, fx): its vertex is x + p/q.
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let last = e;
            e = d;
            // Taken only if it falls inside the bracket and moves less than half the step
            // before last (else the parabola is not converging).
            if p.abs() < (0.5 * q * last).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < 2.0 * tol1 || b - u < 2.0 * tol1 {
                    d = tol1.copysign(m - x);
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x >= m { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_smooth_and_boundary_minima_in_few_evaluations() {
        use std::cell::Cell;
        let calls = Cell::new(0);
        let f = |x: f64| {
            calls.set(calls.get() + 1);
            (x - 0.3).powi(2) + 0.1 * (x - 0.3).powi(4)
        };
        let (x, _) = brent(f, 0.0, 1.0, 1e-6);
        assert!((x - 0.3).abs() < 1e-6, "{x}");
        assert!(calls.get() < 20, "{} evaluations", calls.get());
        let (x, _) = brent(|x| x, 0.2, 1.0, 1e-6);
        assert!((x - 0.2).abs() < 1e-6, "{x}");
        // Values that cannot be computed push it back to golden steps.
        let (x, _) = brent(
            |x| {
                if x < 0.5 {
                    f64::INFINITY
                } else {
                    (x - 0.7).abs()
                }
            },
            0.0,
            1.0,
            1e-6,
        );
        assert!((x - 0.7).abs() < 1e-5, "{x}");
    }

    #[test]
    fn golden_finds_interior_and_boundary_minima() {
        let (x, _) = golden(|x| (x - 0.3).abs(), 0.0, 1.0, 1e-9);
        assert!((x - 0.3).abs() < 1e-8);
        let (x, _) = golden(|x| x, 0.2, 1.0, 1e-9);
        assert_eq!(x, 0.2);
    }

    #[test]
    fn finds_the_floor_of_a_known_valley() {
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        // A curved valley with its lowest point at R3 = 0.45 m, AA = 12°.
        let target_aa =
            |r3: f64| 12f64.to_radians() + 0.3 * (r3 - 0.45) + 2.0 * (r3 - 0.45).powi(2);
        let f = move |l: &Linkage| {
            Some(10.0 * (l.aa_rad() - target_aa(l.r3_m())).abs() + (l.r3_m() - 0.45).abs())
        };
        let space = DesignSpace::for_chassis(&ch);
        let opt = optimize(&ch, space, Constraints::default(), Precision::default(), &f).unwrap();
        assert!(
            (opt.linkage.r3_m() - 0.45).abs() < 1e-5,
            "{opt:?} {}",
            opt.linkage.aa_rad().to_degrees()
        );
        assert!((opt.linkage.aa_rad() - 12f64.to_radians()).abs() < 1e-6);
        // Near-optimal within 1 % of a positive best: here the best is ~0, so the band is tight.
        assert!(opt.near.x_m.0 <= 0.45 && opt.near.x_m.1 >= 0.45);
    }

    #[test]
    fn constraints_bind() {
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        let f = |l: &Linkage| Some(-l.r2_m());
        let c = Constraints {
            r2_m: Some((0.03, 0.08)),
            ..Constraints::default()
        };
        let opt = optimize(
            &ch,
            DesignSpace::for_chassis(&ch),
            c,
            Precision::default(),
            &f,
        )
        .unwrap();
        assert!(opt.linkage.r2_m() <= 0.08 + 1e-12);
        assert!(opt.linkage.r2_m() > 0.079);
        let none = Constraints {
            r2_m: Some((50.0, 60.0)),
            ..Constraints::default()
        };
        assert_eq!(
            optimize(
                &ch,
                DesignSpace::for_chassis(&ch),
                none,
                Precision::default(),
                &f
            ),
            Err(OptimizeError::NoFeasibleDesign)
        );
    }
}
