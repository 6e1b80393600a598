//! Position analysis of the trapezoidal four-bar (the paper's Eqs. 3–11).
//!
//! The paper solves the chain with the laws of sines and cosines (Eqs. 4–9). `asin`
//! only returns angles up to 90°, so that form silently picks the wrong branch once a
//! triangle turns obtuse. Here the same chain is solved in `atan2` form, valid over the
//! whole motion from straight ahead to lock:
//!
//! * the driven (outside, right in a left turn) arm end sits at `d` from the inside
//!   kingpin, with `|d|² = e² = T² + R2² + 2 T R2 sin(δo − AA)` (Eq. 4 with
//!   `θ2 = 90° + δo − AA`, Eq. 10);
//! * the inside arm makes the angle `ψ` with `d`, from the triangle `(e, R4, R3)`:
//!   `e cos ψ = (R4² + e² − R3²) / (2 R4)`, `e sin ψ = √(e² − (e cos ψ)²)` (Eqs. 6–7);
//! * the inside wheel angle is the arm's rotation from its straight-ahead direction,
//!   `δi = atan2(d) − ψ + 90° − AA` (Eq. 9).
//!
//! Lock (Eq. 11) is reached when the tie rod and the inside arm are collinear,
//! `e = R3 + R4`, i.e. `sin(δlock − AA) = ((R3 + R4)² − T² − R4²) / (2 T R4)`.
//!
//! [`Layout::Ahead`] mirrors the mechanism front to back: the arms point forwards and
//! outwards, the tie rod `R3 = T + 2 R2 sin AA` runs ahead of the axle. The driven arm end
//! then sits at `d = (T − R2 sin(δo − AA), R2 cos(δo − AA))`, `e` shrinks as the wheels
//! turn, the inside arm lies counter-clockwise of `d` (`δi = atan2(d) + ψ − 90° − AA`),
//! and lock comes at `e = R3 − R4`.

use super::Chassis;
use std::f64::consts::FRAC_PI_2;

/// A linkage that cannot be built or does not fit its chassis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkageError {
    /// The track must be positive.
    #[error("track {track_m} m must be positive")]
    Track {
        /// The rejected track.
        track_m: f64,
    },
    /// The wheelbase must be positive.
    #[error("wheelbase {wheelbase_m} m must be positive")]
    Wheelbase {
        /// The rejected wheelbase.
        wheelbase_m: f64,
    },
    /// The Ackermann angle must lie strictly between 0° and 90°.
    #[error("Ackermann angle {aa_deg}° must be between 0° and 90° (exclusive)")]
    AckermannAngle {
        /// The rejected angle, degrees.
        aa_deg: f64,
    },
    /// The tie rod must be shorter than the track and longer than zero.
    #[error(
        "tie rod R3 = {r3_m} m must be longer than 0 and shorter than the track T = {track_m} m"
    )]
    TieRod {
        /// The rejected tie-rod length.
        r3_m: f64,
        /// The track it must be shorter than.
        track_m: f64,
    },
    /// The steering arms are so long that they would meet or cross at straight ahead.
    #[error("steering arms R2 = {r2_m} m at AA = {aa_deg}° cannot assemble on a track of {track_m} m (they would need a tie rod of {r3_m} m)")]
    Arms {
        /// The rejected arm length.
        r2_m: f64,
        /// The Ackermann angle it was combined with, degrees.
        aa_deg: f64,
        /// The track.
        track_m: f64,
        /// The tie-rod length Eq. 3 would need.
        r3_m: f64,
    },
}

/// Where the tie rod runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Layout {
    /// Behind the axle, arms pointing backwards and inwards (`R3 < T`): the paper's Fig. 4.
    Behind,
    /// Ahead of the axle, arms pointing forwards and outwards (`R3 > T`).
    Ahead,
}

impl Layout {
    /// Its name at the edge: `behind` or `ahead`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Behind => "behind",
            Self::Ahead => "ahead",
        }
    }

    /// The layout a name at the edge stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "behind" => Some(Self::Behind),
            "ahead" => Some(Self::Ahead),
            _ => None,
        }
    }

    /// Where the tie rod runs, in words: `behind the axle` or `ahead of the axle`.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Behind => "behind the axle",
            Self::Ahead => "ahead of the axle",
        }
    }

    /// `+1` behind the axle, `−1` ahead: the sign of `T − R3`.
    fn sign(self) -> f64 {
        match self {
            Self::Behind => 1.0,
            Self::Ahead => -1.0,
        }
    }
}

/// Which way the vehicle turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Turn {
    /// Counter-clockwise seen from above; the right wheel is outside.
    Left,
    /// Clockwise seen from above; the left wheel is outside.
    Right,
}

/// Both wheel angles, positive to the left (counter-clockwise seen from above).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelAngles {
    /// Left wheel angle, radians.
    pub left_rad: f64,
    /// Right wheel angle, radians.
    pub right_rad: f64,
}

/// A symmetric trapezoidal steering four-bar that can be built: `0 < AA < 90°`,
/// `R2 = R4`, and `R3 = T ∓ 2 R2 sin AA` (Eq. 3; `0 < R3 < T` behind the axle, `R3 > T`
/// ahead of it). Invalid linkages cannot be constructed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Linkage {
    layout: Layout,
    track_m: f64,
    r2_m: f64,
    r3_m: f64,
    aa_rad: f64,
    sin_aa: f64,
    cos_aa: f64,
    lock_outside_rad: f64,
}

impl Linkage {
    /// A linkage given its tie-rod length `R3` and Ackermann angle; `R2` follows from Eq. 3.
    ///
    /// ```
    /// use ackertrack::linkage::Linkage;
    /// let l = Linkage::from_tie_rod(0.6255, 0.55, 11f64.to_radians()).unwrap();
    /// assert!((l.r2_m() - 0.0755 / 2.0 / 11f64.to_radians().sin()).abs() < 1e-12);
    /// assert!(Linkage::from_tie_rod(0.6255, 0.7, 0.2).is_err()); // R3 >= T
    /// ```
    pub fn from_tie_rod(track_m: f64, r3_m: f64, aa_rad: f64) -> Result<Self, LinkageError> {
        check_track_and_angle(track_m, aa_rad)?;
        if !(r3_m.is_finite() && r3_m > 0.0 && r3_m < track_m) {
            return Err(LinkageError::TieRod { r3_m, track_m });
        }
        let r2_m = (track_m - r3_m) / (2.0 * aa_rad.sin());
        Ok(Self::build(Layout::Behind, track_m, r2_m, r3_m, aa_rad))
    }

    /// A linkage in `layout` given its tie-rod length `R3` (below the track behind the
    /// axle, above it ahead) and Ackermann angle; `R2 = |T − R3| / (2 sin AA)`.
    pub fn from_tie_rod_in(
        layout: Layout,
        track_m: f64,
        r3_m: f64,
        aa_rad: f64,
    ) -> Result<Self, LinkageError> {
        match layout {
            Layout::Behind => Self::from_tie_rod(track_m, r3_m, aa_rad),
            Layout::Ahead => {
                check_track_and_angle(track_m, aa_rad)?;
                if !(r3_m.is_finite() && r3_m > track_m) {
                    return Err(LinkageError::TieRod { r3_m, track_m });
                }
                let r2_m = (r3_m - track_m) / (2.0 * aa_rad.sin());
                Ok(Self::build(Layout::Ahead, track_m, r2_m, r3_m, aa_rad))
            }
        }
    }

    /// A linkage behind the axle given its steering-arm length `R2` and Ackermann angle;
    /// `R3` follows from Eq. 3. Arms so long that `R3 ≤ 0` cannot assemble.
    pub fn from_arm(track_m: f64, r2_m: f64, aa_rad: f64) -> Result<Self, LinkageError> {
        Self::from_arm_in(Layout::Behind, track_m, r2_m, aa_rad)
    }

    /// A linkage in `layout` given its steering-arm length `R2` and Ackermann angle:
    /// `R3 = T − 2 R2 sin AA` behind the axle, `T + 2 R2 sin AA` ahead of it.
    ///
    /// ```
    /// use ackertrack::linkage::{Layout, Linkage};
    /// let l = Linkage::from_arm_in(Layout::Ahead, 0.6255, 0.06, 11f64.to_radians()).unwrap();
    /// assert!(l.r3_m() > 0.6255);
    /// ```
    pub fn from_arm_in(
        layout: Layout,
        track_m: f64,
        r2_m: f64,
        aa_rad: f64,
    ) -> Result<Self, LinkageError> {
        check_track_and_angle(track_m, aa_rad)?;
        let r3_m = track_m - layout.sign() * 2.0 * r2_m * aa_rad.sin();
        if !(r2_m.is_finite() && r2_m > 0.0 && r3_m > 0.0) {
            return Err(LinkageError::Arms {
                r2_m,
                aa_deg: aa_rad.to_degrees(),
                track_m,
                r3_m,
            });
        }
        Ok(Self::build(layout, track_m, r2_m, r3_m, aa_rad))
    }

    fn build(layout: Layout, track_m: f64, r2_m: f64, r3_m: f64, aa_rad: f64) -> Self {
        let (sin_aa, cos_aa) = aa_rad.sin_cos();
        // Lock where `e` reaches R3 + R4 (behind) or R3 − R4 (ahead), with
        // e² = T² + R2² ± 2 T R2 sin(δo − AA).
        let reach = r3_m + layout.sign() * r2_m;
        let s = layout.sign() * (reach * reach - track_m * track_m - r2_m * r2_m)
            / (2.0 * track_m * r2_m);
        // Behind, 0 < R3 < T guarantees -1 <= s < 1; ahead, s > 1 means long arms that
        // never lock before the driven arm is square to the axle. Clamp to that.
        let lock_outside_rad = aa_rad + s.clamp(-1.0, 1.0).asin();
        Self {
            layout,
            track_m,
            r2_m,
            r3_m,
            aa_rad,
            sin_aa,
            cos_aa,
            lock_outside_rad,
        }
    }

    /// Where the tie rod runs.
    pub fn layout(&self) -> Layout {
        self.layout
    }
    /// The track `T = R1` this linkage was built for, metres.
    pub fn track_m(&self) -> f64 {
        self.track_m
    }
    /// Steering-arm length `R2 = R4`, metres.
    pub fn r2_m(&self) -> f64 {
        self.r2_m
    }
    /// Tie-rod length `R3`, metres.
    pub fn r3_m(&self) -> f64 {
        self.r3_m
    }
    /// Ackermann angle `AA`, radians.
    pub fn aa_rad(&self) -> f64 {
        self.aa_rad
    }

    /// Outside-wheel angle at which the mechanism locks (Eq. 11), radians.
    pub fn lock_outside_rad(&self) -> f64 {
        self.lock_outside_rad
    }

    /// Inside-wheel angle for the outside (driving) wheel at `outside_rad`, or `None`
    /// outside `[0, lock]`.
    pub fn inside_rad(&self, outside_rad: f64) -> Option<f64> {
        if !(0.0..=self.lock_outside_rad).contains(&outside_rad) {
            return None;
        }
        let (s, c) = outside_rad.sin_cos();
        let (wx, wy) = self.inside_direction(s, c);
        Some(wy.atan2(wx))
    }

    /// Both wheel angles for a turn in either direction with the outside wheel at
    /// `outside_rad` (≥ 0). The mechanism is symmetric, so a right turn mirrors a left one.
    pub fn wheel_angles(&self, turn: Turn, outside_rad: f64) -> Option<WheelAngles> {
        let inside = self.inside_rad(outside_rad)?;
        Some(match turn {
            Turn::Left => WheelAngles {
                left_rad: inside,
                right_rad: outside_rad,
            },
            Turn::Right => WheelAngles {
                left_rad: -outside_rad,
                right_rad: -inside,
            },
        })
    }

    /// Inside-wheel error `δideal − δinside` for the outside wheel at the angle whose
    /// sine and cosine are `(s, c)`, without the range check. This is the kernel every
    /// metric and the surface share: one square root and one `atan2`.
    #[inline(always)]
    pub(crate) fn error_at(&self, chassis: &Chassis, s: f64, c: f64) -> f64 {
        let (wx, wy) = self.inside_direction(s, c);
        // Ideal inside direction, Eq. 2 without the radius (see `ideal_inside_rad`).
        let wb = chassis.wheelbase_m();
        let vx = wb * c - chassis.track_m() * s;
        let vy = wb * s;
        super::fastmath::atan2(wx * vy - wy * vx, wx * vx + wy * vy)
    }

    /// Direction (unnormalised) of the inside wheel, measured from straight ahead.
    #[inline(always)]
    fn inside_direction(&self, s: f64, c: f64) -> (f64, f64) {
        let (t, r2, r3) = (self.track_m, self.r2_m, self.r3_m);
        // sin and cos of (δo − AA).
        let sd = s * self.cos_aa - c * self.sin_aa;
        let cd = c * self.cos_aa + s * self.sin_aa;
        // Driven arm end, seen from the inside kingpin; ahead of the axle, mirrored.
        let g = self.layout.sign();
        let dx = t + g * r2 * sd;
        let dy = -g * r2 * cd;
        let e2 = dx * dx + dy * dy;
        // e·cos ψ and e·sin ψ; the common factor e does not change any angle below.
        let k = (r2 * r2 + e2 - r3 * r3) / (2.0 * r2);
        // A select, not f64::max, so that the block loop of `area_total` vectorises.
        let m2 = e2 - k * k;
        let m = if m2 > 0.0 { m2 } else { 0.0 }.sqrt();
        // Behind: rotate d by (90° − AA − ψ), cos = sin(AA + ψ), sin = cos(AA + ψ).
        // Ahead: by (ψ − 90° − AA), cos = sin(ψ − AA), sin = −cos(ψ − AA). Times e.
        let cr = g * self.sin_aa * k + self.cos_aa * m;
        let sr = g * self.cos_aa * k - self.sin_aa * m;
        (cr * dx - sr * dy, sr * dx + cr * dy)
    }
}

fn check_track_and_angle(track_m: f64, aa_rad: f64) -> Result<(), LinkageError> {
    if !(track_m.is_finite() && track_m > 0.0) {
        return Err(LinkageError::Track { track_m });
    }
    if !(aa_rad.is_finite() && aa_rad > 0.0 && aa_rad < FRAC_PI_2) {
        return Err(LinkageError::AckermannAngle {
            aa_deg: aa_rad.to_degrees(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const T: f64 = 0.6255;

    /// An independent solution in explicit coordinates: place every joint, intersect
    /// the inside arm's circle with the tie rod's, and read the wheel angles off the arms.
    /// `turn` picks which wheel drives; the result is (left, right), positive to the left.
    fn coordinates(l: &Linkage, turn: Turn, outside: f64) -> (f64, f64) {
        let (t, r2, r3, aa) = (l.track_m(), l.r2_m(), l.r3_m(), l.aa_rad());
        let kl = (-t / 2.0, 0.0);
        let kr = (t / 2.0, 0.0);
        // Straight-ahead arm directions, angles from the +x axis: backwards and inwards
        // behind the axle, forwards and outwards ahead of it.
        let (left0, right0) = match l.layout() {
            Layout::Behind => (-FRAC_PI_2 + aa, -FRAC_PI_2 - aa),
            Layout::Ahead => (FRAC_PI_2 + aa, FRAC_PI_2 - aa),
        };
        let (driver_k, driver0, other_k, other0, rot) = match turn {
            Turn::Left => (kr, right0, kl, left0, outside),
            Turn::Right => (kl, left0, kr, right0, -outside),
        };
        let tip = |k: (f64, f64), angle: f64| (k.0 + r2 * angle.cos(), k.1 + r2 * angle.sin());
        let p = tip(driver_k, driver0 + rot);
        // Circle (other_k, r2) ∩ circle (p, r3).
        let (dx, dy) = (p.0 - other_k.0, p.1 - other_k.1);
        let d = (dx * dx + dy * dy).sqrt();
        let a = (r2 * r2 - r3 * r3 + d * d) / (2.0 * d);
        let h = (r2 * r2 - a * a).max(0.0).sqrt();
        let (mx, my) = (other_k.0 + a * dx / d, other_k.1 + a * dy / d);
        let cands = [
            (mx + h * dy / d, my - h * dx / d),
            (mx - h * dy / d, my + h * dx / d),
        ];
        // The assembly branch: the side of the line from the kingpin to the driven joint
        // that the arm end lies on at straight ahead; the linkage never passes through
        // the collinear pose before lock.
        let p0 = tip(driver_k, driver0);
        let q0 = tip(other_k, other0);
        let side = |p: (f64, f64), q: (f64, f64)| {
            (p.0 - other_k.0) * (q.1 - other_k.1) - (p.1 - other_k.1) * (q.0 - other_k.0)
        };
        let want = side(p0, q0) < 0.0;
        let q = if (side(p, cands[0]) < 0.0) == want {
            cands[0]
        } else {
            cands[1]
        };
        let mut other_angle = (q.1 - other_k.1).atan2(q.0 - other_k.0) - other0;
        // Into (−π, π]: the arm's rotation, not its direction.
        while other_angle > std::f64::consts::PI {
            other_angle -= 2.0 * std::f64::consts::PI;
        }
        while other_angle <= -std::f64::consts::PI {
            other_angle += 2.0 * std::f64::consts::PI;
        }
        match turn {
            Turn::Left => (other_angle, outside),
            Turn::Right => (-outside, other_angle),
        }
    }

    fn psu_like() -> Linkage {
        Linkage::from_tie_rod(T, 0.55, 11f64.to_radians()).unwrap()
    }

    #[test]
    fn eq3_and_parallel_tie_rod_at_straight_ahead() {
        let l = psu_like();
        assert!((l.r3_m() - (T - 2.0 * l.r2_m() * l.aa_rad().sin())).abs() < 1e-15);
        assert!(l.inside_rad(0.0).unwrap().abs() < 1e-14);
    }

    #[test]
    fn impossible_linkages_are_rejected() {
        assert!(matches!(
            Linkage::from_tie_rod(T, T, 0.2),
            Err(LinkageError::TieRod { .. })
        ));
        assert!(matches!(
            Linkage::from_tie_rod(T, 0.5, 0.0),
            Err(LinkageError::AckermannAngle { .. })
        ));
        assert!(matches!(
            Linkage::from_tie_rod(T, 0.5, -0.1),
            Err(LinkageError::AckermannAngle { .. })
        ));
        assert!(matches!(
            Linkage::from_arm(T, 2.0, 0.3),
            Err(LinkageError::Arms { .. })
        ));
        assert!(Linkage::from_tie_rod(T, f64::NAN, 0.2).is_err());
    }

    #[test]
    fn lock_is_where_e_equals_r3_plus_r4() {
        let l = psu_like();
        let lock = l.lock_outside_rad();
        let e2 = T * T + l.r2_m().powi(2) + 2.0 * T * l.r2_m() * (lock - l.aa_rad()).sin();
        assert!((e2.sqrt() - (l.r3_m() + l.r2_m())).abs() < 1e-12);
        assert!(l.inside_rad(lock).is_some());
        assert!(l.inside_rad(lock + 1e-9).is_none());
        assert!(l.inside_rad(-1e-9).is_none());
    }

    #[test]
    fn paper_law_of_sines_form_agrees_where_its_branches_are_valid() {
        // Eqs. 4–9 literally, for a moderate angle where every asin is on its principal branch.
        let l = psu_like();
        let (r1, r2, r3, aa) = (T, l.r2_m(), l.r3_m(), l.aa_rad());
        let outside = 5f64.to_radians();
        let theta2 = outside - aa + FRAC_PI_2; // Eq. 10
        let e = (r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * theta2.cos()).sqrt(); // Eq. 4
        let alpha = (r2 * theta2.sin() / e).asin(); // Eq. 5
        let gamma = ((r3 * r3 + r2 * r2 - e * e) / (2.0 * r3 * r2)).acos(); // Eq. 6
        let beta = (r3 * gamma.sin() / e).asin(); // Eq. 7
        let inside = (alpha + beta + aa - FRAC_PI_2).abs(); // Eq. 9
        assert!((l.inside_rad(outside).unwrap() - inside).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn agrees_with_circle_intersection(
            r3 in 0.05f64..0.62,
            aa_deg in 1.0f64..60.0,
            frac in 0.0f64..=1.0,
        ) {
            let l = Linkage::from_tie_rod(T, r3, aa_deg.to_radians()).unwrap();
            let outside = frac * l.lock_outside_rad();
            let inside = l.inside_rad(outside).unwrap();
            let (left, _) = coordinates(&l, Turn::Left, outside);
            prop_assert!((inside - left).abs() < 1e-9, "{inside} vs {left}");
        }

        #[test]
        fn right_turns_mirror_left_turns(
            r3 in 0.05f64..0.62,
            aa_deg in 1.0f64..60.0,
            frac in 0.0f64..=1.0,
        ) {
            let l = Linkage::from_tie_rod(T, r3, aa_deg.to_radians()).unwrap();
            let outside = frac * l.lock_outside_rad();
            let w = l.wheel_angles(Turn::Right, outside).unwrap();
            let (left, right) = coordinates(&l, Turn::Right, outside);
            prop_assert!((w.left_rad - left).abs() < 1e-9);
            prop_assert!((w.right_rad - right).abs() < 1e-9);
            let wl = l.wheel_angles(Turn::Left, outside).unwrap();
            prop_assert!((wl.left_rad + w.right_rad).abs() < 1e-12);
            prop_assert!((wl.right_rad + w.left_rad).abs() < 1e-12);
        }

        #[test]
        fn ahead_of_the_axle_agrees_with_circle_intersection(
            r2 in 0.02f64..0.2,
            aa_deg in 1.0f64..45.0,
            frac in 0.0f64..=1.0,
        ) {
            let l = Linkage::from_arm_in(Layout::Ahead, T, r2, aa_deg.to_radians()).unwrap();
            prop_assert!((l.r3_m() - (T + 2.0 * r2 * aa_deg.to_radians().sin())).abs() < 1e-15);
            let outside = frac * l.lock_outside_rad();
            let inside = l.inside_rad(outside).unwrap();
            let (left, _) = coordinates(&l, Turn::Left, outside);
            prop_assert!((inside - left).abs() < 1e-9, "{inside} vs {left}");
            let (_, right) = coordinates(&l, Turn::Right, outside);
            prop_assert!((inside + right).abs() < 1e-9, "{inside} vs {right}");
        }

        #[test]
        fn inside_angle_grows_with_outside_angle(
            r3 in 0.05f64..0.62,
            aa_deg in 1.0f64..60.0,
        ) {
            let l = Linkage::from_tie_rod(T, r3, aa_deg.to_radians()).unwrap();
            let n = 200;
            let mut last = -1.0;
            for i in 0..=n {
                let inside = l.inside_rad(l.lock_outside_rad() * (i as f64 / n as f64)).unwrap();
                prop_assert!(inside > last);
                last = inside;
            }
        }
    }
}
