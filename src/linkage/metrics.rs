//! How far a linkage is from ideal Ackermann: the paper's Eqs. 12–14.

use super::{
    ideal_inside_rad, outside_for_radius_rad, radius_for_outside_m, Chassis, Linkage, Steering,
    Turn,
};
use crate::fit::Direction;
use crate::weights::{TurnWeight, Weights};

/// A sweep of the outside-wheel angle from `start_rad` to `end_rad` (or, without an
/// end, to the linkage's lock), in `points` equal steps of angle, both ends included.
///
/// Defaults: start at 1° (a turn radius of about 91 m for the Penn State car; straight
/// ahead itself has an infinite radius and no error), end at lock, 200 points (A_total
/// within 0.2 % of its converged value for the Penn State car; 800 points: 0.02 %).
///
/// Sweeping each linkage to its own lock, as the paper does, makes A_total reward
/// linkages that lock early: they are integrated over fewer radii. To compare designs
/// fairly, give every design the same end — the angle the rules' minimum turning radius
/// needs — and a linkage that locks before it has no value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// First outside-wheel angle, radians (> 0).
    pub start_rad: f64,
    /// Last outside-wheel angle, radians; `None` for the linkage's lock.
    pub end_rad: Option<f64>,
    /// Number of angles, at least 2.
    pub points: usize,
}

impl Default for Sweep {
    fn default() -> Self {
        Self {
            start_rad: 1f64.to_radians(),
            end_rad: None,
            points: 200,
        }
    }
}

/// One pose of the linkage in a sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    /// Outside (driving) wheel angle, radians.
    pub outside_rad: f64,
    /// Inside wheel angle the four-bar gives, radians.
    pub inside_rad: f64,
    /// Ideal inside angle (Eq. 2), radians.
    pub ideal_inside_rad: f64,
    /// Turn radius, turn centre to rear-axle centre (Eq. 1), metres.
    pub radius_m: f64,
    /// `ideal − inside`, radians (positive: the inside wheel steers too little).
    pub error_rad: f64,
    /// Percentage error, Eq. 12.
    pub error_pct: f64,
}

impl Sweep {
    /// The outside angles of this sweep for `linkage`, or `None` when the linkage locks
    /// before the sweep's start or the sweep has fewer than 2 points.
    pub fn angles(&self, linkage: &Linkage) -> Option<impl Iterator<Item = f64>> {
        let end = self.end(linkage)?;
        let step = (end - self.start_rad) / (self.points - 1) as f64;
        let (start, last) = (self.start_rad, self.points - 1);
        // The last angle is the end itself, not a sum that may round past the lock.
        Some((0..self.points).map(move |i| {
            if i == last {
                end
            } else {
                start + step * i as f64
            }
        }))
    }

    /// The sweep's last angle for `linkage`, or `None` when the linkage cannot reach
    /// it, the sweep is empty, or it has fewer than 2 points.
    pub fn end(&self, linkage: &Linkage) -> Option<f64> {
        let lock = linkage.lock_outside_rad();
        let end = self.end_rad.unwrap_or(lock);
        (self.points >= 2 && end > self.start_rad && end <= lock).then_some(end)
    }

    /// Every pose of the sweep (see [`Sweep::angles`]).
    pub fn poses(&self, chassis: &Chassis, linkage: &Linkage) -> Option<Vec<SweepPoint>> {
        Some(
            self.angles(linkage)?
                .map(|outside_rad| {
                    let inside_rad = linkage
                        .inside_rad(outside_rad)
                        .expect("sweep angles lie between 0 and lock");
                    let ideal = ideal_inside_rad(chassis, outside_rad);
                    SweepPoint {
                        outside_rad,
                        inside_rad,
                        ideal_inside_rad: ideal,
                        radius_m: radius_for_outside_m(chassis, outside_rad),
                        error_rad: ideal - inside_rad,
                        error_pct: percentage_error(ideal, inside_rad),
                    }
                })
                .collect(),
        )
    }
}

/// Eq. 12: `|(δideal − δactual) / δideal| × 100`.
pub fn percentage_error(ideal_rad: f64, actual_rad: f64) -> f64 {
    ((ideal_rad - actual_rad) / ideal_rad).abs() * 100.0
}

/// Eq. 13: the area between the ideal and the four-bar inside-angle curves against
/// turn radius, by the trapezoidal rule over the sweep, in radian·metres.
/// `None` when the linkage locks before the sweep ends (see [`Sweep::end`]).
///
/// This is the hot loop of the design-space surface. Consecutive angles differ by a
/// fixed step, so their sines and cosines come from a rotation recurrence instead of
/// calls to `sin_cos`, and a pose costs one square root, one `atan2` and one division.
pub fn area_total(chassis: &Chassis, linkage: &Linkage, sweep: &Sweep) -> Option<f64> {
    let end = sweep.end(linkage)?;
    let n = sweep.points;
    let step = (end - sweep.start_rad) / (n - 1) as f64;
    let (sh, ch) = step.sin_cos();
    // Poses are evaluated in blocks: the sine/cosine recurrence runs first, sequentially,
    // and then the errors of a whole block are computed by straight-line code the
    // compiler vectorises.
    const BLOCK: usize = 64;
    let mut s_buf = [0.0f64; BLOCK];
    let mut c_buf = [0.0f64; BLOCK];
    let mut err_buf = [0.0f64; BLOCK];
    let mut cot_buf = [0.0f64; BLOCK];
    let (mut s, mut c) = sweep.start_rad.sin_cos();
    let (mut prev_err, mut prev_cot) = (f64::NAN, f64::NAN);
    let mut sum = 0.0;
    let mut done = 0;
    while done < n {
        let len = BLOCK.min(n - done);
        for k in 0..len {
            s_buf[k] = s;
            c_buf[k] = c;
            (s, c) = (s * ch + c * sh, c * ch - s * sh);
        }
        if done + len == n {
            // Near lock the inside angle moves as the square root of the distance to
            // it, so the last pose is placed exactly rather than by the recurrence.
            (s_buf[len - 1], c_buf[len - 1]) = end.sin_cos();
        }
        for k in 0..len {
            err_buf[k] = linkage.error_at(chassis, s_buf[k], c_buf[k]).abs();
            cot_buf[k] = c_buf[k] / s_buf[k];
        }
        for k in 0..len {
            if done + k > 0 {
                // |ΔR| = WB·|Δcot δo|; cot falls as the angle grows.
                sum += (prev_err + err_buf[k]) * (prev_cot - cot_buf[k]);
            }
            prev_err = err_buf[k];
            prev_cot = cot_buf[k];
        }
        done += len;
    }
    Some(0.5 * chassis.wheelbase_m() * sum)
}

/// A turn the linkage cannot steer through: it would need an outside angle past lock.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("a turn of radius {radius_m:.2} m needs an outside-wheel angle of {:.2}°, beyond the linkage's lock at {:.2}°", needed_outside_rad.to_degrees(), lock_outside_rad.to_degrees())]
pub struct BeyondLock {
    /// The turn's radius, metres.
    pub radius_m: f64,
    /// The outside angle it needs, radians.
    pub needed_outside_rad: f64,
    /// The linkage's lock angle, radians.
    pub lock_outside_rad: f64,
}

/// Per-turn inside-wheel error and Eq. 14's weighted total.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackError {
    /// `Σ wᵢ |δideal − δactual|ᵢ` over the turns (straights contribute zero), radians.
    pub e_total_rad: f64,
    /// `(radius_m, weight, error_rad)` per turn, in the order of the weights.
    pub turns: Vec<(f64, f64, f64)>,
}

/// The directions a turn is driven in and their shares: its own, or half left and half
/// right when the weights do not say.
fn shares(direction: Option<Direction>) -> &'static [(Turn, f64)] {
    match direction {
        Some(Direction::Left) => &[(Turn::Left, 1.0)],
        Some(Direction::Right) => &[(Turn::Right, 1.0)],
        None => &[(Turn::Left, 0.5), (Turn::Right, 0.5)],
    }
}

/// The inside-wheel error of one turn in each direction it is driven, with the share
/// of its distance driven that way.
pub(crate) fn turn_errors(
    chassis: &Chassis,
    linkage: &dyn Steering,
    turn: &TurnWeight,
) -> Result<Vec<(f64, f64)>, BeyondLock> {
    let outside = outside_for_radius_rad(chassis, turn.radius_m);
    shares(turn.direction)
        .iter()
        .map(|&(dir, share)| {
            linkage
                .inside_error_rad(chassis, dir, outside)
                .map(|e| (share, e))
                .ok_or(BeyondLock {
                    radius_m: turn.radius_m,
                    needed_outside_rad: outside,
                    lock_outside_rad: linkage.lock_rad(dir),
                })
        })
        .collect()
}

/// Eq. 14 for a course's weights: each turn's inside-wheel error at its radius, weighted
/// by the share of the lap driven at it. Each turn is driven in its own direction (a
/// built linkage need not be symmetric); one of unknown direction half each way, and
/// its error is then the mean of the two.
pub fn track_error_total(
    chassis: &Chassis,
    linkage: &dyn Steering,
    weights: &Weights,
) -> Result<TrackError, BeyondLock> {
    let mut e_total_rad = 0.0;
    let mut turns = Vec::with_capacity(weights.turns().len());
    for turn in weights.turns() {
        let errors = turn_errors(chassis, linkage, turn)?;
        let abs: f64 = errors.iter().map(|(share, e)| share * e.abs()).sum();
        let mean: f64 = errors.iter().map(|(share, e)| share * e).sum();
        e_total_rad += turn.weight * abs;
        turns.push((turn.radius_m, turn.weight, mean));
    }
    Ok(TrackError { e_total_rad, turns })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn chassis() -> Chassis {
        Chassis::new(0.6255, 1.6).unwrap()
    }

    /// Eq. 13 evaluated literally on the poses, as a check of the fast recurrence.
    fn area_from_poses(ch: &Chassis, l: &Linkage, sweep: &Sweep) -> f64 {
        let p = sweep.poses(ch, l).unwrap();
        p.windows(2)
            .map(|w| {
                0.5 * (w[0].error_rad.abs() + w[1].error_rad.abs())
                    * (w[0].radius_m - w[1].radius_m).abs()
            })
            .sum()
    }

    proptest! {
        #[test]
        fn fast_area_matches_eq13(r3 in 0.1f64..0.62, aa_deg in 2.0f64..40.0, points in 2usize..600) {
            let ch = chassis();
            let l = Linkage::from_tie_rod(ch.track_m(), r3, aa_deg.to_radians()).unwrap();
            let sweep = Sweep { points, ..Sweep::default() };
            if let Some(fast) = area_total(&ch, &l, &sweep) {
                let slow = area_from_poses(&ch, &l, &sweep);
                prop_assert!((fast - slow).abs() <= 1e-9 * slow.max(1e-12), "{fast} vs {slow}");
            }
        }

        #[test]
        fn error_vanishes_as_the_radius_grows(r3 in 0.1f64..0.62, aa_deg in 2.0f64..40.0) {
            let ch = chassis();
            let l = Linkage::from_tie_rod(ch.track_m(), r3, aa_deg.to_radians()).unwrap();
            let err = |r: f64| {
                let o = outside_for_radius_rad(&ch, r);
                (ideal_inside_rad(&ch, o) - l.inside_rad(o).unwrap()).abs()
            };
            // The trapezoid is exact to first order, so the error falls at least as 1/R²,
            // down to the kernel's round-off: over a 200 × 200 grid of this box the error at
            // R = 10⁷ m (pure round-off) never exceeds 1.3e-13 rad. Linkages whose second-order
            // term nearly vanishes (r3 = 0.19 m, AA = 6.77°: 8e-13 rad at 1 km) reach it early.
            const ROUND_OFF_RAD: f64 = 1e-12;
            let (e1, e2) = (err(1000.0), err(10_000.0));
            prop_assert!(e2 <= e1 / 50.0 + ROUND_OFF_RAD, "{e1} -> {e2}");
            prop_assert!(err(1e7) < 1e-9);
        }
    }

    #[test]
    fn track_error_weights_each_turn() {
        let ch = chassis();
        let l = Linkage::from_tie_rod(ch.track_m(), 0.55, 11f64.to_radians()).unwrap();
        let w = Weights::from_rows([(Some(10.0), 30.0), (Some(50.0), 10.0), (None, 60.0)]).unwrap();
        let te = track_error_total(&ch, &l, &w).unwrap();
        let expected: f64 = [(10.0, 0.3), (50.0, 0.1)]
            .iter()
            .map(|&(r, wt)| {
                let o = outside_for_radius_rad(&ch, r);
                wt * (ideal_inside_rad(&ch, o) - l.inside_rad(o).unwrap()).abs()
            })
            .sum();
        assert!((te.e_total_rad - expected).abs() < 1e-15);
        // A turn tighter than the lock allows is an error, not a silent number.
        let tight = Weights::from_rows([(Some(0.5), 1.0)]).unwrap();
        assert!(track_error_total(&ch, &l, &tight).is_err());
    }

    #[test]
    fn a_common_end_needs_the_linkage_to_reach_it() {
        let ch = chassis();
        let l = Linkage::from_tie_rod(ch.track_m(), 0.55, 11f64.to_radians()).unwrap();
        let to = |end: f64| Sweep {
            end_rad: Some(end),
            ..Sweep::default()
        };
        assert!(area_total(&ch, &l, &to(l.lock_outside_rad() + 1e-6)).is_none());
        let half = area_total(&ch, &l, &to(0.5 * l.lock_outside_rad())).unwrap();
        let full = area_total(&ch, &l, &Sweep::default()).unwrap();
        assert!(half < full);
    }

    #[test]
    fn area_converges_with_resolution() {
        let ch = chassis();
        let l = Linkage::from_tie_rod(ch.track_m(), 0.55, 11f64.to_radians()).unwrap();
        let at = |points| {
            area_total(
                &ch,
                &l,
                &Sweep {
                    points,
                    ..Sweep::default()
                },
            )
            .unwrap()
        };
        let reference = at(20_000);
        // The inside angle has a square-root singularity at lock, so the trapezoidal rule
        // converges as about h^1.5 there: 200 points are within 0.2 %, 800 within 0.02 %.
        assert!(((at(200) - reference) / reference).abs() < 2e-3);
        assert!(((at(800) - reference) / reference).abs() < 2e-4);
    }
}
