//! A steering four-bar as it is built: four pickup points that need not be symmetric.
//!
//! Build errors move each kingpin axis and each arm tip, so the left and right arms
//! differ. At alignment the tie rod is adjusted until both wheels point straight, so
//! its length is the distance between the arm tips at straight ahead. In a turn the
//! outside wheel is at its ideal angle, as everywhere, and the inside arm's tip is where
//! the circle about its kingpin (radius: its arm) meets the circle about the driven tip
//! (radius: the tie rod), on the side the mechanism was assembled on. Lock is where the
//! two circles stop meeting.
//!
//! Coordinates as in [`super::Linkage`]: seen from above, x to the right, y forward,
//! origin at the front axle centre; wheel angles positive to the left.

use super::{Chassis, Layout, Linkage, LinkageError, Turn};

/// A point or vector in the plan view, metres.
type P = [f64; 2];

fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: P, b: P) -> P {
    [a[0] + b[0], a[1] + b[1]]
}
fn cross(a: P, b: P) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn dot(a: P, b: P) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn norm(a: P) -> f64 {
    dot(a, a).sqrt()
}
fn rotate(a: P, angle_rad: f64) -> P {
    let (s, c) = angle_rad.sin_cos();
    [c * a[0] - s * a[1], s * a[0] + c * a[1]]
}

/// Where each pickup point of a built linkage sits, metres, in the car's plan view at
/// straight ahead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pickups {
    /// Left and right kingpin axes.
    pub kingpins_m: [P; 2],
    /// Left and right arm tips (tie-rod ball joints).
    pub tips_m: [P; 2],
}

impl Pickups {
    /// The pickups of a symmetric linkage drawn to its nominal dimensions.
    pub fn of(linkage: &Linkage) -> Self {
        let (t, r2) = (linkage.track_m(), linkage.r2_m());
        let (s, c) = linkage.aa_rad().sin_cos();
        // Behind: arms point back and inwards; ahead: forwards and outwards.
        let (ax, ay) = match linkage.layout() {
            Layout::Behind => (r2 * s, -r2 * c),
            Layout::Ahead => (-r2 * s, r2 * c),
        };
        Self {
            kingpins_m: [[-t / 2.0, 0.0], [t / 2.0, 0.0]],
            tips_m: [[-t / 2.0 + ax, ay], [t / 2.0 - ax, ay]],
        }
    }

    /// The same pickups moved by build errors, metres: `[kingpin L x, y, kingpin R x, y,
    /// tip L x, y, tip R x, y]`. A kingpin's error moves its whole upright (its arm tip
    /// with it); a tip's error is its placement on the arm.
    pub fn moved(&self, errors_m: &[f64; 8]) -> Self {
        let e = errors_m;
        let k = [[e[0], e[1]], [e[2], e[3]]];
        let t = [[e[4], e[5]], [e[6], e[7]]];
        Self {
            kingpins_m: [add(self.kingpins_m[0], k[0]), add(self.kingpins_m[1], k[1])],
            tips_m: [
                add(add(self.tips_m[0], k[0]), t[0]),
                add(add(self.tips_m[1], k[1]), t[1]),
            ],
        }
    }

    /// Tie-rod length between the ball-joint centres, metres.
    pub fn tie_rod_m(&self) -> f64 {
        norm(sub(self.tips_m[1], self.tips_m[0]))
    }
}

/// A four-bar built from [`Pickups`], aligned so both wheels point straight ahead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuiltLinkage {
    kingpins: [P; 2],
    arms: [P; 2],
    tie_rod_m: f64,
    /// Which side of the line from the inside kingpin to the driven tip the inside tip
    /// lies on, when the right (index 0: `Turn::Left`) or the left wheel drives.
    side: [f64; 2],
    /// Lock of the outside wheel, radians, in a left and in a right turn.
    lock_rad: [f64; 2],
}

impl BuiltLinkage {
    /// The linkage these pickups make, with the tie rod set at straight ahead. Fails
    /// when an arm or the tie rod has no length.
    pub fn new(p: &Pickups) -> Result<Self, LinkageError> {
        let mut b = Self::unlocked(p)?;
        for (i, turn) in [Turn::Left, Turn::Right].into_iter().enumerate() {
            b.lock_rad[i] = b.find_lock(turn);
        }
        Ok(b)
    }

    /// [`BuiltLinkage::new`] without finding the lock (taken as 90°): for builds a hair
    /// from a linkage whose lock is known, where a pose past lock simply has no solution.
    pub fn unlocked(p: &Pickups) -> Result<Self, LinkageError> {
        let arms = [
            sub(p.tips_m[0], p.kingpins_m[0]),
            sub(p.tips_m[1], p.kingpins_m[1]),
        ];
        let tie_rod_m = p.tie_rod_m();
        let r2_m = norm(arms[0]).min(norm(arms[1]));
        if !(r2_m > 0.0 && tie_rod_m > 0.0 && r2_m.is_finite() && tie_rod_m.is_finite()) {
            return Err(LinkageError::Arms {
                r2_m,
                aa_deg: f64::NAN,
                track_m: norm(sub(p.kingpins_m[1], p.kingpins_m[0])),
                r3_m: tie_rod_m,
            });
        }
        let mut b = Self {
            kingpins: p.kingpins_m,
            arms,
            tie_rod_m,
            side: [1.0, 1.0],
            lock_rad: [std::f64::consts::FRAC_PI_2; 2],
        };
        for (i, turn) in [Turn::Left, Turn::Right].into_iter().enumerate() {
            let (drv, oth) = b.roles(turn);
            let d = sub(add(b.kingpins[drv], b.arms[drv]), b.kingpins[oth]);
            b.side[i] = cross(d, b.arms[oth]).signum();
        }
        Ok(b)
    }

    /// (driven wheel, following wheel) indices: the outside wheel drives.
    fn roles(&self, turn: Turn) -> (usize, usize) {
        match turn {
            Turn::Left => (1, 0),
            Turn::Right => (0, 1),
        }
    }

    /// The following arm's direction for the outside wheel at `outside_rad` (≥ 0) in
    /// `turn`, or `None` past lock.
    fn follower(&self, turn: Turn, outside_rad: f64) -> Option<(usize, P)> {
        let (drv, oth) = self.roles(turn);
        let sign = if turn == Turn::Left { 1.0 } else { -1.0 };
        let tip = add(
            self.kingpins[drv],
            rotate(self.arms[drv], sign * outside_rad),
        );
        let c1 = self.kingpins[oth];
        let r1 = norm(self.arms[oth]);
        let d = sub(tip, c1);
        let dist = norm(d);
        let a = (r1 * r1 - self.tie_rod_m * self.tie_rod_m + dist * dist) / (2.0 * dist);
        let h2 = r1 * r1 - a * a;
        if !(h2 >= 0.0) {
            return None;
        }
        let h = self.side[if turn == Turn::Left { 0 } else { 1 }] * h2.sqrt();
        // The foot on d plus h along d's left normal, relative to the kingpin.
        let q = [(a * d[0] - h * d[1]) / dist, (a * d[1] + h * d[0]) / dist];
        Some((oth, q))
    }

    /// The inside wheel's angle into the turn (positive) for the outside wheel at
    /// `outside_rad` in `turn`, or `None` outside `[0, lock]`.
    pub fn inside_rad(&self, turn: Turn, outside_rad: f64) -> Option<f64> {
        let i = if turn == Turn::Left { 0 } else { 1 };
        if !(0.0..=self.lock_rad[i]).contains(&outside_rad) {
            return None;
        }
        self.inside_unchecked(turn, outside_rad)
    }

    fn inside_unchecked(&self, turn: Turn, outside_rad: f64) -> Option<f64> {
        let (oth, q) = self.follower(turn, outside_rad)?;
        let a0 = self.arms[oth];
        let angle = cross(a0, q).atan2(dot(a0, q));
        Some(if turn == Turn::Left { angle } else { -angle })
    }

    /// The outside wheel's lock in `turn`, radians: where the tie rod and the following
    /// arm fall in line (bisection to 1e-12 rad, up to 90°).
    fn find_lock(&self, turn: Turn) -> f64 {
        let ok = |x: f64| self.follower(turn, x).is_some();
        let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
        if ok(hi) {
            return hi;
        }
        while hi - lo > 1e-12 {
            let m = 0.5 * (lo + hi);
            if ok(m) {
                lo = m;
            } else {
                hi = m;
            }
        }
        lo
    }

    /// The outside wheel's lock in `turn`, radians.
    pub fn lock_outside_rad(&self, turn: Turn) -> f64 {
        self.lock_rad[if turn == Turn::Left { 0 } else { 1 }]
    }

    /// Tie-rod length as aligned, metres.
    pub fn tie_rod_m(&self) -> f64 {
        self.tie_rod_m
    }
}

/// Anything that steers: the inside wheel's error for an outside wheel at its ideal
/// angle, per turn direction. The symmetric [`Linkage`] answers through the one error
/// kernel; a [`BuiltLinkage`] by its own construction.
pub trait Steering: Sync {
    /// `δideal − δinside` for the outside wheel at `outside_rad` in `turn`, radians, or
    /// `None` past the lock.
    fn inside_error_rad(&self, chassis: &Chassis, turn: Turn, outside_rad: f64) -> Option<f64>;
    /// The outside wheel's lock in `turn`, radians.
    fn lock_rad(&self, turn: Turn) -> f64;
}

impl Steering for Linkage {
    fn inside_error_rad(&self, chassis: &Chassis, _turn: Turn, outside_rad: f64) -> Option<f64> {
        if !(0.0..=self.lock_outside_rad()).contains(&outside_rad) {
            return None;
        }
        let (s, c) = outside_rad.sin_cos();
        Some(self.error_at(chassis, s, c))
    }
    fn lock_rad(&self, _turn: Turn) -> f64 {
        self.lock_outside_rad()
    }
}

impl Steering for BuiltLinkage {
    fn inside_error_rad(&self, chassis: &Chassis, turn: Turn, outside_rad: f64) -> Option<f64> {
        let inside = self.inside_rad(turn, outside_rad)?;
        Some(super::ideal_inside_rad(chassis, outside_rad) - inside)
    }
    fn lock_rad(&self, turn: Turn) -> f64 {
        self.lock_outside_rad(turn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 0.6255;

    /// An independent construction: follow the loop-closure equation
    /// `|K_o + Rot(φ) a_o − tip(δ)| = R3` from straight ahead by Newton steps on φ,
    /// continuing the assembly the mechanism starts in.
    fn by_continuation(p: &Pickups, turn: Turn, outside: f64) -> f64 {
        let (drv, oth) = match turn {
            Turn::Left => (1, 0),
            Turn::Right => (0, 1),
        };
        let sign = if turn == Turn::Left { 1.0 } else { -1.0 };
        let arm = |i: usize| sub(p.tips_m[i], p.kingpins_m[i]);
        let r3 = p.tie_rod_m();
        let mut phi: f64 = 0.0;
        let steps = 400;
        for k in 1..=steps {
            let delta = outside * k as f64 / steps as f64;
            let tip = add(p.kingpins_m[drv], rotate(arm(drv), sign * delta));
            let f = |phi: f64| {
                let q = add(p.kingpins_m[oth], rotate(arm(oth), phi));
                let g = sub(q, tip);
                dot(g, g) - r3 * r3
            };
            for _ in 0..50 {
                let h = 1e-7;
                let df = (f(phi + h) - f(phi - h)) / (2.0 * h);
                let step = f(phi) / df;
                phi -= step;
                if step.abs() < 1e-15 {
                    break;
                }
            }
        }
        sign * phi
    }

    fn designs() -> Vec<Linkage> {
        let mut v = Vec::new();
        for layout in [Layout::Behind, Layout::Ahead] {
            for (r2, aa) in [(0.06, 11.0), (0.04, 20.0), (0.12, 8.0)] {
                v.push(Linkage::from_arm_in(layout, T, r2, f64::to_radians(aa)).unwrap());
            }
        }
        v
    }

    #[test]
    fn a_symmetric_build_equals_the_closed_form() {
        for l in designs() {
            let b = BuiltLinkage::new(&Pickups::of(&l)).unwrap();
            assert!((b.tie_rod_m() - l.r3_m()).abs() < 1e-14);
            for turn in [Turn::Left, Turn::Right] {
                assert!(
                    (b.lock_outside_rad(turn) - l.lock_outside_rad()).abs() < 1e-9,
                    "{:?} lock {} vs {}",
                    l.layout(),
                    b.lock_outside_rad(turn),
                    l.lock_outside_rad()
                );
                for frac in [0.0, 0.1, 0.5, 0.9, 0.999] {
                    let o = frac * l.lock_outside_rad();
                    let closed = l.inside_rad(o).unwrap();
                    let built = b.inside_rad(turn, o).unwrap();
                    assert!((closed - built).abs() < 1e-12, "{closed} vs {built}");
                }
            }
        }
    }

    #[test]
    fn an_asymmetric_build_agrees_with_an_independent_construction() {
        let mut rng = crate::rng::Rng::new(3);
        for l in designs() {
            for _ in 0..8 {
                let e: [f64; 8] = std::array::from_fn(|_| 1e-3 * rng.normal());
                let p = Pickups::of(&l).moved(&e);
                let b = BuiltLinkage::new(&p).unwrap();
                for turn in [Turn::Left, Turn::Right] {
                    for frac in [0.05, 0.3, 0.7, 0.95] {
                        let o = frac * b.lock_outside_rad(turn);
                        let built = b.inside_rad(turn, o).unwrap();
                        let cont = by_continuation(&p, turn, o);
                        assert!((built - cont).abs() < 1e-9, "{built} vs {cont}");
                    }
                }
                // The two sides now differ: left and right turns no longer mirror.
                let o = 0.5 * b.lock_outside_rad(Turn::Left);
                let d =
                    b.inside_rad(Turn::Left, o).unwrap() - b.inside_rad(Turn::Right, o).unwrap();
                assert!(d.abs() > 1e-7, "{d}");
                // Aligned: both wheels straight at straight ahead.
                assert!(b.inside_rad(Turn::Left, 0.0).unwrap().abs() < 1e-12);
            }
        }
    }

    #[test]
    fn past_lock_there_is_no_pose() {
        let l = Linkage::from_arm_in(Layout::Behind, T, 0.06, 0.2).unwrap();
        let b = BuiltLinkage::new(&Pickups::of(&l)).unwrap();
        let lock = b.lock_outside_rad(Turn::Left);
        assert!(b.inside_rad(Turn::Left, lock + 1e-6).is_none());
        assert!(b.inside_rad(Turn::Left, -1e-6).is_none());
    }
}
