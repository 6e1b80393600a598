//! The trapezoidal (Ackermann) steering four-bar: kinematics, the ideal
//! Ackermann angle, the paper's error metrics and the design-space search.
//!
//! Conventions (the paper's Fig. 4, seen from above, x to the right, y forward):
//! the kingpins sit at `(±T/2, 0)` and form the ground link `R1 = T`; the steering
//! arms `R2 = R4` point backwards and inwards, each making the Ackermann angle `AA`
//! with its wheel plane; the tie rod `R3` joins their ends and is parallel to the
//! axle when the wheels point straight ahead, which gives Eq. 3,
//! `R2 = (T − R3) / (2 sin AA)`.
//!
//! In a turn the outside wheel drives the mechanism and is assumed to be at its ideal
//! angle; the inside wheel follows the closed chain. The turn radius is the distance from
//! the turn centre to the centre of the rear axle. Angles are radians throughout.

mod ackermann;
mod built;
mod fastmath;
mod fourbar;
mod metrics;
mod optimize;
pub(crate) use metrics::turn_errors;
pub(crate) use optimize::{brent, golden};
mod surface;

pub use ackermann::{ideal_inside_rad, outside_for_radius_rad, radius_for_outside_m};
pub use built::{BuiltLinkage, Pickups, Steering};
pub use fourbar::{Layout, Linkage, LinkageError, Turn, WheelAngles};
pub use metrics::{
    area_total, percentage_error, track_error_total, BeyondLock, Sweep, SweepPoint, TrackError,
};
pub use optimize::{
    optimize, Axis, Constraints, DesignSpace, NearOptimal, OptimizeError, Optimum, Precision,
    AA_RANGE_RAD,
};
pub use surface::{linspace, surface, valley_fit, Objective, Surface, SurfaceCell, ValleyPoint};

/// The fixed geometry the linkage lives in: the track (kingpin to kingpin, the
/// ground link `R1`) and the wheelbase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chassis {
    track_m: f64,
    wheelbase_m: f64,
}

impl Chassis {
    /// A chassis with a positive, finite track and wheelbase.
    pub fn new(track_m: f64, wheelbase_m: f64) -> Result<Self, LinkageError> {
        if !(track_m.is_finite() && track_m > 0.0) {
            return Err(LinkageError::Track { track_m });
        }
        if !(wheelbase_m.is_finite() && wheelbase_m > 0.0) {
            return Err(LinkageError::Wheelbase { wheelbase_m });
        }
        Ok(Self {
            track_m,
            wheelbase_m,
        })
    }

    /// Kingpin-to-kingpin distance `T` (= `R1`), metres.
    pub fn track_m(&self) -> f64 {
        self.track_m
    }

    /// Wheelbase `WB`, metres.
    pub fn wheelbase_m(&self) -> f64 {
        self.wheelbase_m
    }
}
