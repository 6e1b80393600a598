//! A competition vehicle: the chassis, the scrubbing tire and the numbers that turn
//! a lateral force into lost mileage.

use crate::design::Tolerances;
use crate::linkage::{Chassis, Constraints, Linkage};
use crate::mileage::Energy;
use crate::tire::{CorneringStiffness, PacejkaCornering};

/// Standard gravity used to turn mass into normal load, m/s² (the paper's value).
pub const GRAVITY_M_PER_S2: f64 = 9.81;

/// Everything the analysis needs to know about a car.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    /// Display name.
    pub name: String,
    /// Track and wheelbase.
    pub chassis: Chassis,
    /// Car plus driver, kg.
    pub mass_kg: f64,
    /// Wheels sharing the weight equally (the paper's assumption).
    pub wheels: u32,
    /// Tire inflation pressure, bar.
    pub pressure_bar: f64,
    /// The tire's name.
    pub tire_name: String,
    /// The tire's cornering-stiffness model.
    pub tire: PacejkaCornering,
    /// Steady drag averaged over a lap, N.
    pub drag_n: f64,
    /// The speed the drag was measured at, km/h.
    pub drag_speed_kmh: f64,
    /// Measured mileage, miles per US gallon.
    pub mileage_mpg: f64,
    /// The linkage the car has now, if known.
    pub current_linkage: Option<Linkage>,
    /// The rules' largest allowed turning radius, to the outer front wheel, metres.
    pub min_turning_radius_m: Option<f64>,
    /// Packaging bounds on the steering-arm length, metres.
    pub r2_bounds_m: Option<(f64, f64)>,
    /// How the linkage can be packaged and built, when known.
    pub build: Option<Build>,
}

/// What packaging and the workshop allow: the arm lengths that fit, and how precisely
/// the pickups and the toe are set. A vehicle with this is designed robustly: in both
/// layouts, over the arm range, for the least expected loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Build {
    /// Steering-arm length range, metres.
    pub arm_m: (f64, f64),
    /// Build tolerances.
    pub tolerances: Tolerances,
}

impl Vehicle {
    /// Normal load on one wheel, kN: the weight shared equally by all wheels.
    pub fn normal_load_kn(&self) -> f64 {
        self.mass_kg * GRAVITY_M_PER_S2 / self.wheels as f64 / 1000.0
    }

    /// Cornering stiffness of one tire at its load and pressure (Eq. 16).
    pub fn cornering_stiffness(&self) -> CorneringStiffness {
        self.tire
            .cornering_stiffness(self.normal_load_kn(), self.pressure_bar)
    }

    /// The inputs of Eq. 17.
    pub fn energy(&self) -> Energy {
        Energy {
            cornering_stiffness_n_per_rad: self.cornering_stiffness().n_per_rad,
            drag_n: self.drag_n,
            mileage_mpg: self.mileage_mpg,
        }
    }

    /// The design constraints this car imposes. The outer front wheel runs on a circle
    /// of radius `WB / sin δo`, so a turning radius of at most `Rmin` needs the linkage to
    /// reach `δo = asin(WB / Rmin)` before lock.
    pub fn constraints(&self) -> Constraints {
        Constraints {
            min_lock_outside_rad: self.required_outside_rad(),
            r2_m: self.build.map(|b| b.arm_m).or(self.r2_bounds_m),
        }
    }

    /// The outside-wheel angle the minimum turning radius needs, radians.
    pub fn required_outside_rad(&self) -> Option<f64> {
        self.min_turning_radius_m
            .map(|r| (self.chassis.wheelbase_m() / r).min(1.0).asin())
    }
}
