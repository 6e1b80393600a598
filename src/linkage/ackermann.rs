//! The ideal Ackermann geometry (the paper's Eqs. 1–2).
//!
//! With the turn centre on the rear-axle line at distance `R` from the rear-axle
//! centre, the outside wheel is ideal when `tan δo = WB / (R + T/2)` (Eq. 1) and the
//! inside wheel when `tan δi = WB / (R − T/2)` (Eq. 2). Eq. 2 is evaluated in its
//! `atan2` form so that a turn centre inside the track (`R < T/2`) gives an inside angle
//! beyond 90° instead of a sign error.

use super::Chassis;

/// Turn radius (turn centre to rear-axle centre) at which `outside_rad` is the ideal
/// outside-wheel angle: Eq. 1, `R = WB / tan δo − T/2`. Infinite for `δo = 0`.
pub fn radius_for_outside_m(chassis: &Chassis, outside_rad: f64) -> f64 {
    chassis.wheelbase_m() / outside_rad.tan() - chassis.track_m() / 2.0
}

/// Ideal outside-wheel angle for a turn of radius `radius_m`: Eq. 1 solved for δo.
pub fn outside_for_radius_rad(chassis: &Chassis, radius_m: f64) -> f64 {
    chassis
        .wheelbase_m()
        .atan2(radius_m + chassis.track_m() / 2.0)
}

/// Ideal inside-wheel angle when the outside wheel is at `outside_rad` (Eqs. 1–2).
///
/// Written without the radius, `δi = atan2(WB sin δo, WB cos δo − T sin δo)`, which is
/// exact for every outside angle in `[0, π/2]`, including turn centres inside the track.
///
/// ```
/// use ackertrack::linkage::{ideal_inside_rad, Chassis};
/// let chassis = Chassis::new(0.6255, 1.6).unwrap();
/// let inside = ideal_inside_rad(&chassis, 10f64.to_radians());
/// assert!(inside > 10f64.to_radians()); // the inside wheel always steers more
/// ```
pub fn ideal_inside_rad(chassis: &Chassis, outside_rad: f64) -> f64 {
    let (s, c) = outside_rad.sin_cos();
    let wb = chassis.wheelbase_m();
    (wb * s).atan2(wb * c - chassis.track_m() * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn psu() -> Chassis {
        Chassis::new(0.6255, 1.6).unwrap()
    }

    #[test]
    fn eq2_matches_the_radius_form() {
        let ch = psu();
        for r in [2.0, 8.0, 45.0, 300.0] {
            let o = outside_for_radius_rad(&ch, r);
            assert!((radius_for_outside_m(&ch, o) - r).abs() < 1e-9 * r);
            let via_radius = (ch.wheelbase_m() / (r - ch.track_m() / 2.0)).atan();
            assert!((ideal_inside_rad(&ch, o) - via_radius).abs() < 1e-12);
        }
    }

    #[test]
    fn turn_centre_inside_the_track_gives_more_than_90_degrees() {
        let ch = psu();
        // R = 0.1 m < T/2: the inside wheel's perpendicular points behind the axle line.
        let o = outside_for_radius_rad(&ch, 0.1);
        let inside = ideal_inside_rad(&ch, o);
        let expected =
            std::f64::consts::PI - (ch.wheelbase_m() / (ch.track_m() / 2.0 - 0.1)).atan();
        assert!(inside > std::f64::consts::FRAC_PI_2);
        assert!((inside - expected).abs() < 1e-12);
        // Exactly at R = T/2 the inside wheel is at 90°.
        let o = outside_for_radius_rad(&ch, ch.track_m() / 2.0);
        assert!((ideal_inside_rad(&ch, o) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn straight_ahead_is_zero() {
        assert_eq!(ideal_inside_rad(&psu(), 0.0), 0.0);
    }
}
