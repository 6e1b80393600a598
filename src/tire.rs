//! Tire cornering stiffness from Pacejka's magic-formula coefficients (the paper's Eq. 16).
//!
//! `Cα [N/°] = (a30 + a31·P) · sin(2·atan(Fz / (a40 + a41·P)))`, with the normal load
//! `Fz` in kN and the inflation pressure `P` in bar, as the coefficients of the paper's
//! Table 1 are stated.

/// Where a tire's coefficients were measured: the range outside which they should not
/// be trusted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Validity {
    /// Normal load range, kN (exclusive).
    pub load_kn: (f64, f64),
    /// Pressure range, bar (exclusive).
    pub pressure_bar: (f64, f64),
}

/// The cornering-stiffness part of a Pacejka tire model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacejkaCornering {
    /// `a30`, N/°.
    pub a30: f64,
    /// `a31`, N/(°·bar).
    pub a31: f64,
    /// `a40`, kN.
    pub a40: f64,
    /// `a41`, kN/bar.
    pub a41: f64,
    /// Where the coefficients hold.
    pub validity: Validity,
}

/// Cornering stiffness at one operating point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorneringStiffness {
    /// Cα in newtons per radian of slip (what the mileage model uses).
    pub n_per_rad: f64,
    /// The normal load it was evaluated at, kN.
    pub load_kn: f64,
    /// The pressure it was evaluated at, bar.
    pub pressure_bar: f64,
    /// Whether the load and the pressure are inside the coefficients' validity range.
    pub in_validity_range: bool,
}

impl CorneringStiffness {
    /// Cα in newtons per degree (the unit of Eq. 16).
    pub fn n_per_deg(&self) -> f64 {
        self.n_per_rad.to_radians()
    }
}

impl PacejkaCornering {
    /// Eq. 16 at normal load `load_kn` and pressure `pressure_bar`.
    ///
    /// ```
    /// use ackertrack::tire::{PacejkaCornering, Validity};
    /// let michelin = PacejkaCornering { a30: 57.806, a31: 15.101, a40: -0.082, a41: 0.186,
    ///     validity: Validity { load_kn: (0.3, 0.6), pressure_bar: (4.0, 6.0) } };
    /// let c = michelin.cornering_stiffness(0.3826, 5.17);
    /// assert!((c.n_per_rad - 5696.0).abs() < 2.0); // the paper's figure
    /// assert!(c.in_validity_range);
    /// ```
    pub fn cornering_stiffness(&self, load_kn: f64, pressure_bar: f64) -> CorneringStiffness {
        let peak = self.a30 + self.a31 * pressure_bar;
        let n_per_deg =
            peak * (2.0 * (load_kn / (self.a40 + self.a41 * pressure_bar)).atan()).sin();
        let inside = |v: f64, (lo, hi): (f64, f64)| v > lo && v < hi;
        CorneringStiffness {
            n_per_rad: n_per_deg.to_degrees(),
            load_kn,
            pressure_bar,
            in_validity_range: inside(load_kn, self.validity.load_kn)
                && inside(pressure_bar, self.validity.pressure_bar),
        }
    }
}

/// The paper's Michelin 45-75R16 coefficients, for tests across the crate.
#[cfg(test)]
pub(crate) fn michelin() -> PacejkaCornering {
    PacejkaCornering {
        a30: 57.806,
        a31: 15.101,
        a40: -0.082,
        a41: 0.186,
        validity: Validity {
            load_kn: (0.3, 0.6),
            pressure_bar: (4.0, 6.0),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_agree() {
        let c = michelin().cornering_stiffness(0.3826, 5.17);
        assert!((c.n_per_deg() * 180.0 / std::f64::consts::PI - c.n_per_rad).abs() < 1e-9);
    }

    #[test]
    fn stiffness_peaks_where_the_sine_does() {
        // sin(2·atan(x)) is largest at x = 1: Fz = a40 + a41·P.
        let t = michelin();
        let p = 5.0;
        let peak_load = t.a40 + t.a41 * p;
        let at = |fz| t.cornering_stiffness(fz, p).n_per_deg();
        assert!((at(peak_load) - (t.a30 + t.a31 * p)).abs() < 1e-9);
        assert!(at(peak_load * 0.9) < at(peak_load) && at(peak_load * 1.1) < at(peak_load));
    }

    #[test]
    fn flags_the_validity_range() {
        assert!(!michelin().cornering_stiffness(0.7, 5.0).in_validity_range);
        assert!(!michelin().cornering_stiffness(0.4, 3.0).in_validity_range);
    }
}
