//! The one evaluation of a design, shared by the command line and the pipeline:
//! [`recommend`] searches the design space (optimize), [`assess`] prices what it found
//! (loss, interval, sensitivity, build errors, build sheet).
//!
//! A vehicle without a `[build]` is searched as the paper does: tie rod behind the axle,
//! R3 over its box. A vehicle with one is searched over its arm-length range in both
//! layouts, and the recommended design is the one with the least *expected* loss over
//! its build errors; the nominal optimum (built exactly) is reported beside it.

use super::robust::{alignment_loss, build_loss, expected_loss, BuildLoss, Tolerances};
use super::sheet::{build_sheet, BuildSheet};
use super::{common_sweep, objective, season_objective, ObjectiveKind};
use crate::linkage::{
    optimize, Axis, BeyondLock, DesignSpace, Layout, Linkage, Objective, OptimizeError, Optimum,
    Precision, Sweep, AA_RANGE_RAD,
};
use crate::mileage::{loss_interval, mileage_loss, sensitivity_of, LossModel, Sensitivity};
use crate::vehicle::Vehicle;
use crate::weights::Weights;

/// What to design for.
#[derive(Clone, Copy)]
pub struct DesignQuery<'a> {
    /// The car.
    pub vehicle: &'a Vehicle,
    /// The courses and how much each counts: one for a venue, a season's events for a
    /// season (none: the `area` objective only).
    pub events: &'a [(Weights, f64)],
    /// What to minimise.
    pub objective: ObjectiveKind,
    /// How lateral force becomes lost mileage.
    pub model: LossModel,
    /// The sweep of the `area` objective.
    pub sweep: Sweep,
    /// How finely to search.
    pub precision: Precision,
    /// Multiplies every build tolerance of the vehicle (1: as its file says; 0: an exact
    /// build, which gives the nominal optimum).
    pub tolerance_scale: f64,
}

impl<'a> DesignQuery<'a> {
    /// The defaults for `vehicle` on `events`: mileage objective, the paper's model, the
    /// vehicle's common sweep, default precision, tolerances as the vehicle file says.
    pub fn new(vehicle: &'a Vehicle, events: &'a [(Weights, f64)]) -> Self {
        Self {
            vehicle,
            events,
            objective: ObjectiveKind::Mileage,
            model: LossModel::Paper,
            sweep: common_sweep(vehicle),
            precision: Precision::default(),
            tolerance_scale: 1.0,
        }
    }

    /// The build tolerances in force, when the vehicle has a `[build]`.
    pub fn tolerances(&self) -> Option<Tolerances> {
        self.vehicle
            .build
            .map(|b| b.tolerances.scaled(self.tolerance_scale))
    }

    /// Whether the search weighs build errors: the vehicle has tolerances, the scale is
    /// not 0, and the objective depends on the course.
    pub fn robust(&self) -> bool {
        !self.events.is_empty()
            && self.objective != ObjectiveKind::Area
            && self.tolerances().is_some_and(|t| !t.is_exact())
    }

    /// The nominal objective (built exactly).
    fn nominal_objective(&self) -> Box<Objective<'a>> {
        match self.events {
            [] => objective(self.vehicle, self.objective, self.sweep, None, self.model),
            [(w, _)] => objective(
                self.vehicle,
                self.objective,
                self.sweep,
                Some(w),
                self.model,
            ),
            _ => season_objective(
                self.vehicle,
                self.objective,
                self.sweep,
                self.events,
                self.model,
            ),
        }
    }

    /// The event-weighted mean of `f` over the courses; `None` when one fails.
    pub fn mean(&self, f: impl Fn(&Weights) -> Option<f64>) -> Option<f64> {
        let total: f64 = self.events.iter().map(|e| e.1).sum();
        let mut sum = 0.0;
        for (w, e) in self.events {
            sum += e / total * f(w)?;
        }
        Some(sum)
    }

    /// The loss of `l` built exactly, MPG (the event-weighted mean over the courses).
    pub fn nominal_loss(&self, l: &Linkage) -> Option<f64> {
        let v = self.vehicle;
        self.mean(|w| {
            mileage_loss(&v.chassis, l, w, &v.energy(), self.model)
                .ok()
                .map(|m| m.mpg_lost)
        })
    }

    /// The expected loss of `l` built to the vehicle's tolerances times `scale`, MPG;
    /// the nominal loss without tolerances.
    pub fn expected_loss(&self, l: &Linkage, scale: f64) -> Option<f64> {
        let Some(b) = self.vehicle.build else {
            return self.nominal_loss(l);
        };
        let v = self.vehicle;
        let tol = b.tolerances.scaled(scale);
        self.mean(|w| expected_loss(&v.chassis, l, w, &v.energy(), self.model, &tol))
    }

    /// The objective the recommendation minimises: the expected loss over the build
    /// errors when [`DesignQuery::robust`], else the nominal one. E_total's expectation
    /// is the paper model's expected loss, scaled.
    fn recommended_objective(&self) -> Box<Objective<'a>> {
        let (Some(tol), true) = (self.tolerances(), self.robust()) else {
            return self.nominal_objective();
        };
        let (v, model, kind, events) = (self.vehicle, self.model, self.objective, self.events);
        let energy = v.energy();
        let per_rad = energy.mileage_mpg * energy.cornering_stiffness_n_per_rad / energy.drag_n;
        let total: f64 = events.iter().map(|e| e.1).sum();
        Box::new(move |l: &Linkage| {
            let mut sum = 0.0;
            for (w, e) in events {
                let m = match kind {
                    ObjectiveKind::Track => {
                        expected_loss(&v.chassis, l, w, &energy, LossModel::Paper, &tol)? / per_rad
                    }
                    _ => expected_loss(&v.chassis, l, w, &energy, model, &tol)?,
                };
                sum += e / total * m;
            }
            Some(sum)
        })
    }

    /// The design spaces searched: the paper's R3 box without a `[build]`, else the arm
    /// range in each layout.
    pub fn spaces(&self) -> Vec<DesignSpace> {
        match self.vehicle.build {
            None => vec![DesignSpace::for_chassis(&self.vehicle.chassis)],
            Some(b) => [Layout::Behind, Layout::Ahead]
                .into_iter()
                .map(|l| DesignSpace::for_arms(l, b.arm_m))
                .collect(),
        }
    }
}

/// A bound of the design space a design touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Bound {
    /// The shortest steering arm packaging allows.
    ArmMin,
    /// The longest steering arm packaging allows.
    ArmMax,
    /// The shortest tie rod of the paper's box (10 % of the track).
    TieRodMin,
    /// The longest tie rod of the paper's box (99 % of the track): the trapezoid's
    /// limit as a rack, with arms too short to build.
    TieRodMax,
    /// The smallest Ackermann angle searched (1°).
    AaMin,
    /// The largest Ackermann angle searched (45°).
    AaMax,
    /// The lock just reaches the angle the minimum turning radius needs.
    MinTurningRadius,
}

impl Bound {
    /// Its name at the edge.
    pub fn name(self) -> &'static str {
        match self {
            Self::ArmMin => "arm_min",
            Self::ArmMax => "arm_max",
            Self::TieRodMin => "r3_box_min",
            Self::TieRodMax => "r3_box_max",
            Self::AaMin => "aa_min",
            Self::AaMax => "aa_max",
            Self::MinTurningRadius => "min_turning_radius",
        }
    }

    /// The bound a name at the edge stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            Self::ArmMin,
            Self::ArmMax,
            Self::TieRodMin,
            Self::TieRodMax,
            Self::AaMin,
            Self::AaMax,
            Self::MinTurningRadius,
        ]
        .into_iter()
        .find(|b| b.name() == name)
    }

    /// What it means, for a person.
    pub fn describe(self) -> &'static str {
        match self {
            Self::ArmMin => "the shortest arm the packaging allows",
            Self::ArmMax => "the longest arm the packaging allows: longer arms would forgive the build errors more",
            Self::TieRodMin => "the shortest tie rod searched (10 % of the track)",
            Self::TieRodMax => "the longest tie rod searched (99 % of the track): arms too short to build; give the vehicle a [build] arm range",
            Self::AaMin => "the smallest Ackermann angle searched (1°)",
            Self::AaMax => "the largest Ackermann angle searched (45°)",
            Self::MinTurningRadius => "the lock only just reaches the minimum turning radius",
        }
    }
}

/// What [`recommend`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Recommendation {
    /// The design to build: the least expected loss when the search is robust, else the
    /// nominal optimum.
    pub recommended: Optimum,
    /// The optimum built exactly, in the same design space.
    pub nominal: Optimum,
    /// The best design of each layout searched, by the recommended objective.
    pub layouts: Vec<(Layout, Optimum)>,
    /// Whether the recommendation weighs build errors.
    pub robust: bool,
    /// The bounds the recommended design touches.
    pub at_bound: Vec<Bound>,
}

/// Searches `q`'s design spaces: the recommended design, the nominal optimum, and the
/// best of each layout.
pub fn recommend(q: &DesignQuery) -> Result<Recommendation, OptimizeError> {
    let ch = &q.vehicle.chassis;
    let constraints = q.vehicle.constraints();
    let robust = q.robust();
    let nominal_f = q.nominal_objective();
    let recommended_f = q.recommended_objective();
    // The nominal optimum needs no near-optimal region when it is not the one reported.
    let quick = Precision {
        near_region: false,
        ..q.precision
    };
    let mut layouts = Vec::new();
    let mut nominals = Vec::new();
    let mut last_err = OptimizeError::NoFeasibleDesign;
    for space in q.spaces() {
        let layout = match space.axis {
            Axis::TieRod => Layout::Behind,
            Axis::Arm(l) => l,
        };
        let best = if robust {
            optimize(ch, space, constraints, q.precision, &*recommended_f)
        } else {
            optimize(ch, space, constraints, q.precision, &*nominal_f)
        };
        match best {
            Ok(b) => {
                let nominal = if robust {
                    optimize(ch, space, constraints, quick, &*nominal_f)?
                } else {
                    b
                };
                layouts.push((layout, b));
                nominals.push(nominal);
            }
            Err(e) => last_err = e,
        }
    }
    let pick = |v: &[Optimum]| v.iter().copied().min_by(|a, b| a.value.total_cmp(&b.value));
    let recommended =
        pick(&layouts.iter().map(|l| l.1).collect::<Vec<_>>()).ok_or(last_err.clone())?;
    let nominal = pick(&nominals).ok_or(last_err)?;
    let at_bound = bounds_touched(q, &recommended);
    Ok(Recommendation {
        recommended,
        nominal,
        layouts,
        robust,
        at_bound,
    })
}

/// How close to a bound counts as on it: a millionth of the range searched (the
/// search refines to 1 µm and 1e-7 rad).
const ON_BOUND_FRACTION: f64 = 1e-4;
/// How close the lock must come to the required angle to be on that bound, radians.
const ON_LOCK_BOUND_RAD: f64 = 1e-4;

fn bounds_touched(q: &DesignQuery, o: &Optimum) -> Vec<Bound> {
    let l = &o.linkage;
    let mut out = Vec::new();
    let near = |x: f64, lo: f64, hi: f64| {
        let tol = ON_BOUND_FRACTION * (hi - lo);
        ((x - lo).abs() <= tol, (hi - x).abs() <= tol)
    };
    let arm = q.vehicle.constraints().r2_m;
    if q.vehicle.build.is_none() {
        let (lo, hi) = DesignSpace::for_chassis(&q.vehicle.chassis).x_m;
        let (at_lo, at_hi) = near(l.r3_m(), lo, hi);
        if at_lo {
            out.push(Bound::TieRodMin);
        }
        if at_hi {
            out.push(Bound::TieRodMax);
        }
    }
    if let Some((lo, hi)) = arm {
        let span = if hi.is_finite() {
            hi - lo
        } else {
            lo.max(1e-3)
        };
        let tol = ON_BOUND_FRACTION * span;
        if (l.r2_m() - lo).abs() <= tol {
            out.push(Bound::ArmMin);
        }
        if hi.is_finite() && (hi - l.r2_m()).abs() <= tol {
            out.push(Bound::ArmMax);
        }
    }
    let (at_lo, at_hi) = near(l.aa_rad(), AA_RANGE_RAD.0, AA_RANGE_RAD.1);
    if at_lo {
        out.push(Bound::AaMin);
    }
    if at_hi {
        out.push(Bound::AaMax);
    }
    if let Some(need) = q.vehicle.required_outside_rad() {
        if l.lock_outside_rad() - need <= ON_LOCK_BOUND_RAD {
            out.push(Bound::MinTurningRadius);
        }
    }
    out.sort();
    out
}

/// One design, priced.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignRow {
    /// The design.
    pub linkage: Linkage,
    /// MPG lost as built exactly.
    pub mpg_lost: f64,
    /// That as a percentage of the measured mileage.
    pub mpg_lost_pct: f64,
    /// E_total, radians.
    pub e_total_rad: f64,
    /// 95 % interval of `mpg_lost` from the fit's uncertainty.
    pub interval: Option<(f64, f64)>,
    /// Extra MPG per unit of design error.
    pub sensitivity: Option<Sensitivity>,
    /// Nominal, expected and 90th-percentile loss over the build errors (all three the
    /// nominal loss when the vehicle has no tolerances).
    pub build: BuildLoss,
}

/// Everything [`assess`] says of a recommendation.
#[derive(Clone, Debug, PartialEq)]
pub struct Assessment {
    /// The recommended design.
    pub recommended: DesignRow,
    /// The nominal optimum.
    pub nominal: DesignRow,
    /// The vehicle's current linkage, when it has one.
    pub current: Option<DesignRow>,
    /// The best design of each layout.
    pub layouts: Vec<(Layout, DesignRow)>,
    /// What toe at alignment costs, `(paper, induced)` MPG, the same for every design.
    pub alignment_mpg: Option<(f64, f64)>,
    /// The build sheet of the recommended design.
    pub sheet: BuildSheet,
}

/// Prices one design on `q`'s courses (a season: the event-weighted means, and an
/// interval from the venues' interval ends, as if their errors moved together). Fails
/// when it cannot steer a turn.
pub fn price(q: &DesignQuery, l: &Linkage, seed: u64) -> Result<DesignRow, BeyondLock> {
    let v = q.vehicle;
    let energy = v.energy();
    let total: f64 = q.events.iter().map(|e| e.1).sum();
    let (mut mpg_lost, mut mpg_lost_pct, mut e_total_rad) = (0.0, 0.0, 0.0);
    let mut interval = Some((0.0, 0.0));
    for (w, e) in q.events {
        let share = e / total;
        let loss = mileage_loss(&v.chassis, l, w, &energy, q.model)?;
        mpg_lost += share * loss.mpg_lost;
        mpg_lost_pct += share * loss.mpg_lost_pct;
        e_total_rad += share * loss.e_total_rad;
        interval = interval
            .zip(loss_interval(&v.chassis, l, w, &energy, q.model, seed))
            .map(|(a, b)| (a.0 + share * b.0, a.1 + share * b.1));
    }
    if let [(w, _)] = q.events {
        // One course: exactly as the mileage module computes it.
        let loss = mileage_loss(&v.chassis, l, w, &energy, q.model)?;
        (mpg_lost, mpg_lost_pct, e_total_rad) =
            (loss.mpg_lost, loss.mpg_lost_pct, loss.e_total_rad);
    }
    let tol = q.tolerances().unwrap_or(Tolerances {
        kingpin_sd_m: 0.0,
        arm_tip_sd_m: 0.0,
        toe_sd_rad: 0.0,
    });
    let build = build_loss(&v.chassis, l, q.events, &energy, q.model, &tol).unwrap_or(BuildLoss {
        nominal_mpg: mpg_lost,
        expected_mpg: f64::INFINITY,
        p90_mpg: f64::INFINITY,
    });
    Ok(DesignRow {
        linkage: *l,
        mpg_lost,
        mpg_lost_pct,
        e_total_rad,
        interval,
        sensitivity: sensitivity_of(l, |l| q.nominal_loss(l)),
        build,
    })
}

/// Prices a recommendation on `q`'s courses: every design's loss, interval,
/// sensitivity and build-error loss, toe's cost, and the recommended design's build
/// sheet. `None` without courses.
pub fn assess(
    q: &DesignQuery,
    rec: &Recommendation,
    seed: u64,
) -> Option<Result<Assessment, BeyondLock>> {
    if q.events.is_empty() {
        return None;
    }
    Some((|| {
        let recommended = price(q, &rec.recommended.linkage, seed)?;
        let nominal = price(q, &rec.nominal.linkage, seed)?;
        let current = q
            .vehicle
            .current_linkage
            .map(|c| price(q, &c, seed))
            .transpose()?;
        let layouts = rec
            .layouts
            .iter()
            .map(|(layout, o)| Ok((*layout, price(q, &o.linkage, seed)?)))
            .collect::<Result<_, BeyondLock>>()?;
        let alignment_mpg = q.tolerances().and_then(|t| {
            let energy = q.vehicle.energy();
            Some((
                q.mean(|w| Some(alignment_loss(w, &energy, t.toe_sd_rad).0))?,
                q.mean(|w| Some(alignment_loss(w, &energy, t.toe_sd_rad).1))?,
            ))
        });
        Ok(Assessment {
            sheet: build_sheet(q, &rec.recommended.linkage, &recommended),
            recommended,
            nominal,
            current,
            layouts,
            alignment_mpg,
        })
    })())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::Direction;
    use crate::linkage::Chassis;
    use crate::vehicle::Build;

    /// The paper's car, with a packaging range and tolerances when `build`.
    pub(crate) fn car(build: bool) -> Vehicle {
        Vehicle {
            name: "test car".into(),
            chassis: Chassis::new(0.6255, 1.6).unwrap(),
            mass_kg: 117.02,
            wheels: 3,
            pressure_bar: 5.17,
            tire_name: "Michelin".into(),
            tire: crate::tire::michelin(),
            drag_n: 17.15,
            drag_speed_kmh: 24.14,
            mileage_mpg: 4700.0,
            current_linkage: None,
            min_turning_radius_m: Some(8.0),
            r2_bounds_m: None,
            build: build.then_some(Build {
                arm_m: (0.040, 0.090),
                tolerances: Tolerances {
                    kingpin_sd_m: 0.25e-3,
                    arm_tip_sd_m: 0.25e-3,
                    toe_sd_rad: 0.05f64.to_radians(),
                },
            }),
        }
    }

    fn course() -> Vec<(Weights, f64)> {
        let w = Weights::from_rows([
            (Some(10.0), 40.0),
            (Some(18.0), 60.0),
            (Some(35.0), 90.0),
            (Some(80.0), 120.0),
            (None, 1200.0),
        ])
        .unwrap()
        .with_directions([
            Some(Direction::Left),
            Some(Direction::Right),
            Some(Direction::Left),
            Some(Direction::Left),
        ]);
        vec![(w, 1.0)]
    }

    fn coarse(q: DesignQuery) -> DesignQuery {
        DesignQuery {
            precision: Precision {
                grid: 16,
                near_region: false,
                ..Precision::default()
            },
            ..q
        }
    }

    #[test]
    fn the_robust_optimum_is_a_minimum_of_the_expected_loss() {
        let v = car(true);
        let events = course();
        let q = coarse(DesignQuery::new(&v, &events));
        let r = recommend(&q).unwrap();
        assert!(r.robust);
        let best = r.recommended.linkage;
        let at = |dr2: f64, daa: f64| {
            let (lo, hi) = v.build.unwrap().arm_m;
            let r2 = (best.r2_m() + dr2).clamp(lo, hi);
            let l = Linkage::from_arm_in(best.layout(), 0.6255, r2, best.aa_rad() + daa).ok()?;
            v.constraints()
                .admit(&l)
                .then(|| q.expected_loss(&l, 1.0))
                .flatten()
        };
        let e0 = at(0.0, 0.0).unwrap();
        for dr2 in [-1e-3, -1e-4, 0.0, 1e-4, 1e-3] {
            for daa in [-0.05f64, -0.005, 0.0, 0.005, 0.05] {
                if let Some(e) = at(dr2, daa.to_radians()) {
                    assert!(
                        e >= e0 * (1.0 - 1e-9),
                        "a neighbour ({dr2} m, {daa}°) loses {e} < {e0}"
                    );
                }
            }
        }
        // And it is no worse, in expectation, than the nominal optimum.
        assert!(e0 <= q.expected_loss(&r.nominal.linkage, 1.0).unwrap() * (1.0 + 1e-12));
        // Bounds are reported where the design sits on one.
        let (lo, hi) = v.build.unwrap().arm_m;
        if (best.r2_m() - hi).abs() < 1e-6 {
            assert!(r.at_bound.contains(&Bound::ArmMax), "{:?}", r.at_bound);
        } else if (best.r2_m() - lo).abs() < 1e-6 {
            assert!(r.at_bound.contains(&Bound::ArmMin));
        } else {
            assert!(!r
                .at_bound
                .iter()
                .any(|b| matches!(b, Bound::ArmMin | Bound::ArmMax)));
        }
    }

    #[test]
    fn a_zero_tolerance_scale_gives_the_nominal_optimum_exactly() {
        let v = car(true);
        let events = course();
        let q = coarse(DesignQuery::new(&v, &events));
        let robust = recommend(&q).unwrap();
        let exact = recommend(&DesignQuery {
            tolerance_scale: 0.0,
            ..q
        })
        .unwrap();
        assert!(!exact.robust);
        assert_eq!(exact.recommended.linkage, robust.nominal.linkage);
        assert_eq!(exact.recommended.linkage, exact.nominal.linkage);
        // Both layouts were searched, and the best of them was taken.
        assert_eq!(exact.layouts.len(), 2);
        let best = exact
            .layouts
            .iter()
            .map(|l| l.1.value)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(best, exact.recommended.value);
    }

    #[test]
    fn without_a_build_the_search_is_the_papers() {
        let v = car(false);
        let events = course();
        let q = coarse(DesignQuery::new(&v, &events));
        let r = recommend(&q).unwrap();
        assert!(!r.robust);
        assert_eq!(r.layouts.len(), 1);
        assert_eq!(r.recommended.linkage.layout(), Layout::Behind);
        let direct = optimize(
            &v.chassis,
            DesignSpace::for_chassis(&v.chassis),
            v.constraints(),
            q.precision,
            &*objective(
                &v,
                ObjectiveKind::Mileage,
                q.sweep,
                Some(&events[0].0),
                q.model,
            ),
        )
        .unwrap();
        assert_eq!(r.recommended, direct);
        // The paper's box lets the arms shrink to the rack limit, and says so.
        assert!(r.at_bound.contains(&Bound::TieRodMax), "{:?}", r.at_bound);
    }
}
