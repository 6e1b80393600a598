//! What the optimizer minimises for a car: A_total, E_total or the mileage lost on a
//! course, and the event-weighted mileage over a season of courses; what build errors
//! cost ([`robust`]); and the one evaluation of a design that the command line and the
//! pipeline share ([`evaluate`]).

pub mod evaluate;
pub mod robust;
pub mod sheet;

pub use evaluate::{
    assess, price, recommend, Assessment, Bound, DesignQuery, DesignRow, Recommendation,
};
pub use robust::{alignment_loss, build_loss, expected_loss, BuildLoss, Tolerances};
pub use sheet::{build_sheet, BuildSheet};

use crate::linkage::{area_total, track_error_total, Linkage, Objective, Sweep};
use crate::mileage::{mileage_loss, LossModel};
use crate::vehicle::Vehicle;
use crate::weights::Weights;

/// The design objectives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectiveKind {
    /// A_total, Eq. 13 (radians·metres inside, deg·m at the edge); ignores the course.
    Area,
    /// E_total, Eq. 14 (radians inside, degrees at the edge).
    Track,
    /// Mileage lost, Eq. 17 (MPG).
    Mileage,
}

impl ObjectiveKind {
    /// Its name at the edge.
    pub fn name(self) -> &'static str {
        match self {
            Self::Area => "area",
            Self::Track => "track",
            Self::Mileage => "mileage",
        }
    }

    /// Converts an objective value from core units to the edge's.
    pub fn to_edge(self, v: f64) -> f64 {
        match self {
            Self::Area | Self::Track => v.to_degrees(),
            Self::Mileage => v,
        }
    }

    /// Converts an objective value from the edge's units to core units.
    pub fn from_edge(self, v: f64) -> f64 {
        match self {
            Self::Area | Self::Track => v.to_radians(),
            Self::Mileage => v,
        }
    }
}

/// The sweep every design is judged over for `vehicle`: from 1° to the angle its minimum
/// turning radius needs (to lock when it has none), so all designs cover the same radii.
pub fn common_sweep(vehicle: &Vehicle) -> Sweep {
    Sweep {
        end_rad: vehicle.required_outside_rad(),
        ..Sweep::default()
    }
}

/// The objective for `vehicle` on `weights` (unused by `Area`; a weighted objective
/// without weights falls back to `Area`).
pub fn objective<'a>(
    vehicle: &'a Vehicle,
    kind: ObjectiveKind,
    sweep: Sweep,
    weights: Option<&'a Weights>,
    model: LossModel,
) -> Box<Objective<'a>> {
    let ch = vehicle.chassis;
    let energy = vehicle.energy();
    match (kind, weights) {
        (ObjectiveKind::Track, Some(w)) => {
            Box::new(move |l: &Linkage| track_error_total(&ch, l, w).ok().map(|t| t.e_total_rad))
        }
        (ObjectiveKind::Mileage, Some(w)) => Box::new(move |l: &Linkage| {
            mileage_loss(&ch, l, w, &energy, model)
                .ok()
                .map(|m| m.mpg_lost)
        }),
        _ => Box::new(move |l: &Linkage| area_total(&ch, l, &sweep)),
    }
}

/// The event-weighted mean of the objective over several courses: the design a team
/// builds once for a season. A design that cannot steer one of the courses has no value.
pub fn season_objective<'a>(
    vehicle: &'a Vehicle,
    kind: ObjectiveKind,
    sweep: Sweep,
    events: &'a [(Weights, f64)],
    model: LossModel,
) -> Box<Objective<'a>> {
    let parts: Vec<(Box<Objective<'a>>, f64)> = events
        .iter()
        .map(|(w, e)| (objective(vehicle, kind, sweep, Some(w), model), *e))
        .collect();
    let total: f64 = events.iter().map(|e| e.1).sum();
    Box::new(move |l: &Linkage| {
        let mut sum = 0.0;
        for (f, e) in &parts {
            if *e > 0.0 {
                sum += e * f(l)?;
            }
        }
        Some(sum / total)
    })
}
