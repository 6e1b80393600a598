//! Mileage lost to a misaligned inside wheel (the paper's Eqs. 15 and 17).
//!
//! A wheel that rolls at slip angle `α` to its direction of travel carries a lateral
//! force `Fy = Cα·α` (Eq. 15). The paper charges that whole force against the car's
//! steady drag, lap-weighted by the distance driven in each turn (Eq. 17):
//!
//! `M_lost = M · Σ wᵢ·Cα·αᵢ / F_drag`.
//!
//! The stricter [`LossModel::Induced`] charges only the part of the force that acts
//! along the direction of travel, `Fy·sin α`: the work a slipping tire does per metre
//! driven. It gives far smaller losses, second order in the slip angle.

use crate::linkage::{BeyondLock, Chassis, Linkage, Steering};
use crate::weights::Weights;

/// How lateral force becomes lost mileage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LossModel {
    /// Eq. 17: the whole lateral force `Cα·|α|` counts as extra drag (the paper's model).
    #[default]
    Paper,
    /// Only the component along the direction of travel, `Cα·|α|·sin|α|`, costs energy.
    Induced,
}

/// What converts a force into mileage: the car's drag and measured mileage, and the
/// scrubbing tire's cornering stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energy {
    /// Cornering stiffness of the scrubbing (inside) tire, N/rad.
    pub cornering_stiffness_n_per_rad: f64,
    /// Steady drag averaged over a lap, N.
    pub drag_n: f64,
    /// Measured mileage, miles per US gallon.
    pub mileage_mpg: f64,
}

/// One turn's share of the loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurnLoss {
    /// Turn radius, metres.
    pub radius_m: f64,
    /// Its weight in the lap.
    pub weight: f64,
    /// The inside wheel's slip angle `δideal − δactual`, radians.
    pub slip_rad: f64,
    /// `Cα·|α|`, newtons.
    pub lateral_force_n: f64,
    /// The part of it charged as drag under the chosen model, newtons.
    pub drag_force_n: f64,
}

/// The mileage a linkage loses on a course.
#[derive(Clone, Debug, PartialEq)]
pub struct MileageLoss {
    /// Miles per gallon lost.
    pub mpg_lost: f64,
    /// `mpg_lost` as a percentage of the measured mileage.
    pub mpg_lost_pct: f64,
    /// Eq. 14's weighted error, radians.
    pub e_total_rad: f64,
    /// Per-turn breakdown, in the order of the weights.
    pub turns: Vec<TurnLoss>,
}

/// Eq. 17 (or its induced-drag variant) for `linkage` driven over `weights`.
///
/// ```
/// use ackertrack::{linkage::{Chassis, Linkage}, mileage::*, weights::Weights};
/// let chassis = Chassis::new(0.6255, 1.6).unwrap();
/// let linkage = Linkage::from_tie_rod(0.6255, 0.55, 11f64.to_radians()).unwrap();
/// let weights = Weights::from_rows([(Some(20.0), 100.0), (None, 900.0)]).unwrap();
/// let energy = Energy { cornering_stiffness_n_per_rad: 5696.0, drag_n: 17.15, mileage_mpg: 4700.0 };
/// let paper = mileage_loss(&chassis, &linkage, &weights, &energy, LossModel::Paper).unwrap();
/// let induced = mileage_loss(&chassis, &linkage, &weights, &energy, LossModel::Induced).unwrap();
/// assert!(induced.mpg_lost < paper.mpg_lost);
/// ```
pub fn mileage_loss(
    chassis: &Chassis,
    linkage: &dyn Steering,
    weights: &Weights,
    energy: &Energy,
    model: LossModel,
) -> Result<MileageLoss, BeyondLock> {
    let mut e_total_rad = 0.0;
    let mut turns = Vec::with_capacity(weights.turns().len());
    for t in weights.turns() {
        // One turn driven one way, or half each way when its direction is not known.
        let errors = crate::linkage::turn_errors(chassis, linkage, t)?;
        let (mut slip_rad, mut abs_rad, mut lateral_force_n, mut drag_force_n) =
            (0.0, 0.0, 0.0, 0.0);
        for (share, e) in errors {
            let f = energy.cornering_stiffness_n_per_rad * e.abs();
            slip_rad += share * e;
            abs_rad += share * e.abs();
            lateral_force_n += share * f;
            drag_force_n += share * model.drag_n(f, e);
        }
        e_total_rad += t.weight * abs_rad;
        turns.push(TurnLoss {
            radius_m: t.radius_m,
            weight: t.weight,
            slip_rad,
            lateral_force_n,
            drag_force_n,
        });
    }
    let scrub_n: f64 = turns.iter().map(|t| t.weight * t.drag_force_n).sum();
    let mpg_lost = energy.mileage_mpg * scrub_n / energy.drag_n;
    Ok(MileageLoss {
        mpg_lost,
        mpg_lost_pct: 100.0 * mpg_lost / energy.mileage_mpg,
        e_total_rad,
        turns,
    })
}

impl LossModel {
    /// The part of a wheel's lateral force `lateral_n` at slip `slip_rad` charged as drag.
    pub fn drag_n(self, lateral_n: f64, slip_rad: f64) -> f64 {
        match self {
            Self::Paper => lateral_n,
            Self::Induced => lateral_n * slip_rad.abs().sin(),
        }
    }
}

/// How precisely a design must be built: the extra mileage lost per unit of error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensitivity {
    /// MPG lost per millimetre of tie-rod length error (AA held, R2 from Eq. 3).
    pub mpg_per_mm_r3: f64,
    /// MPG lost per degree of Ackermann-angle error (R3 held), measured over ±0.1°.
    pub mpg_per_deg_aa: f64,
}

/// Tie-rod length step of [`sensitivity`], metres.
pub const SENSITIVITY_R3_STEP_M: f64 = 1e-3;
/// Ackermann-angle step of [`sensitivity`], degrees.
pub const SENSITIVITY_AA_STEP_DEG: f64 = 0.1;

/// Mileage lost by building `linkage` off by 1 mm of tie rod or 0.1° of Ackermann angle,
/// per unit of error: the worse of the two directions, `(M(x ± h) − M(x)) / h`. At an
/// optimum both directions lose, so this is the price of the build tolerance. The
/// perturbed design stays a symmetric trapezoid in the same layout (the error is in the
/// design, not a toe misalignment); a direction whose design cannot be built or steered
/// is skipped.
pub fn sensitivity(
    chassis: &Chassis,
    linkage: &Linkage,
    weights: &Weights,
    energy: &Energy,
    model: LossModel,
) -> Result<Sensitivity, BeyondLock> {
    mileage_loss(chassis, linkage, weights, energy, model)?;
    Ok(sensitivity_of(linkage, |l| {
        mileage_loss(chassis, l, weights, energy, model)
            .ok()
            .map(|m| m.mpg_lost)
    })
    .expect("the design itself steers the course"))
}

/// [`sensitivity`] for any loss function of the design (a season's mean, say); `None`
/// when the design itself has no loss.
pub fn sensitivity_of(
    linkage: &Linkage,
    loss: impl Fn(&Linkage) -> Option<f64>,
) -> Option<Sensitivity> {
    let base = loss(linkage)?;
    let t = linkage.track_m();
    let worst = |designs: [Option<Linkage>; 2], step: f64| {
        designs
            .into_iter()
            .flatten()
            .filter_map(|l| loss(&l))
            .map(|m| (m - base) / step)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    // The layout kept, R2 from Eq. 3.
    let at = |r3: f64, aa: f64| Linkage::from_tie_rod_in(linkage.layout(), t, r3, aa).ok();
    let r3 = |d: f64| at(linkage.r3_m() + d, linkage.aa_rad());
    let aa = |d: f64| at(linkage.r3_m(), linkage.aa_rad() + d);
    let h = SENSITIVITY_AA_STEP_DEG.to_radians();
    Some(Sensitivity {
        mpg_per_mm_r3: worst([r3(SENSITIVITY_R3_STEP_M), r3(-SENSITIVITY_R3_STEP_M)], 1.0),
        mpg_per_deg_aa: worst([aa(h), aa(-h)], SENSITIVITY_AA_STEP_DEG),
    })
}

/// Monte Carlo samples behind [`loss_interval`]'s draws.
pub const INTERVAL_SAMPLES: usize = 400;

/// Refits [`loss_interval`] needs before it reads the loss's spread from them.
pub const MIN_REPLICATES: usize = 8;

/// The 95 % interval of the mileage loss, for weights fitted to a traced map (which
/// cannot give more than an interval). `None` when the weights carry no uncertainty
/// (neither refits nor standard errors) or it cannot be evaluated.
///
/// When the weights carry at least [`MIN_REPLICATES`] refits of their trace
/// ([`Weights::replicates`]), the loss is recomputed on each, and the interval is
/// `M·exp(±t·s)`, with `M` the loss, `t` Student's 97.5th percentile for the refits'
/// degrees of freedom (their spread is itself estimated: 2.04 for 32 refits, 1.98 for 128) and `s` the
/// standard deviation of the refits' log losses: a refit's turns are segmented afresh,
/// so the pieces of a turn split in two move together (one tighter, the other wider), as
/// independent draws cannot. `s` is at least what the single-arc turns' own standard
/// errors give (each turn's slope of the log loss times its relative error, the turns
/// taken as independent; the arcs of a split turn left out): an arc of one to three
/// vertices comes out too tight more often than too loose, its refits repeat that, and
/// its analytic error (and the doubt between models, which a refit does not show) can
/// be the larger. The refits are of the trace the fit says was drawn
/// ([`crate::fit::bootstrap::as_fitted`]). On synthetic hand-traced laps at 0.5 m of noise
/// (1 200 laps) the refits' spread alone held the true loss 89.5 % of the time, the
/// propagated errors alone 94.5 %, and the larger of the two 96.3 % (95–97 % a seed).
///
/// Otherwise each turn's radius is drawn independently and log-normally from its
/// standard error ([`draw_interval`]).
pub fn loss_interval(
    chassis: &Chassis,
    linkage: &Linkage,
    weights: &Weights,
    energy: &Energy,
    model: LossModel,
    seed: u64,
) -> Option<(f64, f64)> {
    if weights.replicates().len() < MIN_REPLICATES {
        return draw_interval(chassis, linkage, weights, energy, model, seed);
    }
    let tightest = tightest_m(chassis, linkage);
    let loss = |w: &Weights| {
        let radii: Vec<f64> = w.turns().iter().map(|t| t.radius_m.max(tightest)).collect();
        mileage_loss(chassis, linkage, &w.with_radii(&radii), energy, model)
            .ok()
            .map(|m| m.mpg_lost)
    };
    let m = loss(weights)?;
    let logs: Vec<f64> = weights
        .replicates()
        .iter()
        .filter_map(loss)
        .filter(|&l| l > 0.0)
        .map(f64::ln)
        .collect();
    if !(m > 0.0) || logs.len() < MIN_REPLICATES {
        return draw_interval(chassis, linkage, weights, energy, model, seed);
    }
    let n = logs.len() as f64;
    let mean = logs.iter().sum::<f64>() / n;
    let sd = (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let s = sd.max(propagated_sd(weights, m, loss));
    let t = student_t_975(n - 1.0);
    Some((m * (-t * s).exp(), m * (t * s).exp()))
}

/// The 97.5th percentile of Student's t with `dof` degrees of freedom (the
/// Cornish–Fisher expansion about the normal's 1.96: 2.357 for 2.365 at 7 degrees of
/// freedom, the fewest refits allow; 2.0394 for 2.0395 at 31).
fn student_t_975(dof: f64) -> f64 {
    let z: f64 = 1.959_964;
    z + (z.powi(3) + z) / (4.0 * dof)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * dof * dof)
}

/// Step in ln r of [`propagated_sd`]'s sensitivities.
const LN_R_STEP: f64 = 0.01;

/// The standard deviation of the log loss from each turn's radius standard error alone,
/// the turns taken as independent: `√Σ (∂ln M/∂ln rᵢ · min(seᵢ/rᵢ, 1))²`, each slope
/// measured by moving that radius by 1 %. A relative error is counted at most 1: beyond
/// it the linear propagation means nothing (the loss cannot fall below that of the
/// turn's absence). The arcs of a turn fitted as several are left out: their radii
/// trade against each other, which only the refits show. 0 when no other turn has a
/// standard error.
fn propagated_sd(weights: &Weights, m: f64, loss: impl Fn(&Weights) -> Option<f64>) -> f64 {
    let mut radii: Vec<f64> = weights.turns().iter().map(|t| t.radius_m).collect();
    let mut var = 0.0;
    for (i, t) in weights.turns().iter().enumerate() {
        let Some(se) = t.radius_se_m.filter(|_| !weights.in_split_turn(i)) else {
            continue;
        };
        radii[i] = t.radius_m * LN_R_STEP.exp();
        let moved = loss(&weights.with_radii(&radii));
        radii[i] = t.radius_m;
        let Some(l) = moved.filter(|&l| l > 0.0) else {
            continue;
        };
        let slope = (l / m).ln() / LN_R_STEP;
        var += (slope * (se / t.radius_m).min(1.0)).powi(2);
    }
    var.sqrt()
}

/// The tightest radius the linkage can steer, metres.
fn tightest_m(chassis: &Chassis, linkage: &Linkage) -> f64 {
    crate::linkage::radius_for_outside_m(chassis, linkage.lock_outside_rad()) + 1e-9
}

/// The 95 % interval of the mileage loss when each turn's radius is known only to its
/// standard error. Radii are drawn independently and log-normally, `r·exp(z·se/r)` with
/// `z ~ N(0, 1)` — a radius error is a relative one, and a radius cannot turn negative —
/// the loss is recomputed for each of [`INTERVAL_SAMPLES`] draws, and the 2.5th and
/// 97.5th percentiles are returned. Each turn keeps its heading change (the lines on
/// either side fix it): a tighter draw is a shorter turn, the rest of the lap driven
/// straight ([`Weights::with_radii`]). A draw tighter than the linkage can steer is taken
/// at the tightest radius it can (the driver cannot turn tighter than lock). Turns
/// without a standard error keep their radius. `None` when no turn has a standard error
/// (weights typed in by hand say nothing of their uncertainty) or no draw can be
/// evaluated.
pub fn draw_interval(
    chassis: &Chassis,
    linkage: &Linkage,
    weights: &Weights,
    energy: &Energy,
    model: LossModel,
    seed: u64,
) -> Option<(f64, f64)> {
    if weights.turns().iter().all(|t| t.radius_se_m.is_none()) {
        return None;
    }
    let mut rng = crate::rng::Rng::new(seed);
    let tightest = tightest_m(chassis, linkage);
    let mut losses: Vec<f64> = (0..INTERVAL_SAMPLES)
        .filter_map(|_| {
            let radii: Vec<f64> = weights
                .turns()
                .iter()
                .map(|t| {
                    let rel = t.radius_se_m.unwrap_or(0.0) / t.radius_m;
                    (t.radius_m * (rel * rng.normal()).exp()).max(tightest)
                })
                .collect();
            mileage_loss(chassis, linkage, &weights.with_radii(&radii), energy, model)
                .ok()
                .map(|m| m.mpg_lost)
        })
        .collect();
    if losses.is_empty() {
        return None;
    }
    losses.sort_by(f64::total_cmp);
    let at = |q: f64| losses[((losses.len() - 1) as f64 * q).round() as usize];
    Some((at(0.025), at(0.975)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_model_is_proportional_to_e_total() {
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        let l = Linkage::from_tie_rod(0.6255, 0.5, 14f64.to_radians()).unwrap();
        let w =
            Weights::from_rows([(Some(9.0), 40.0), (Some(60.0), 100.0), (None, 860.0)]).unwrap();
        let e = Energy {
            cornering_stiffness_n_per_rad: 5000.0,
            drag_n: 20.0,
            mileage_mpg: 1000.0,
        };
        let loss = mileage_loss(&ch, &l, &w, &e, LossModel::Paper).unwrap();
        let expected = 1000.0 * 5000.0 * loss.e_total_rad / 20.0;
        assert!((loss.mpg_lost - expected).abs() < 1e-9 * expected);
        assert!((loss.mpg_lost_pct - loss.mpg_lost / 10.0).abs() < 1e-12);
    }

    #[test]
    fn a_course_without_turns_loses_nothing() {
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        let l = Linkage::from_tie_rod(0.6255, 0.5, 14f64.to_radians()).unwrap();
        let w = Weights::from_rows([(None, 1000.0)]).unwrap();
        let e = Energy {
            cornering_stiffness_n_per_rad: 5000.0,
            drag_n: 20.0,
            mileage_mpg: 1000.0,
        };
        assert_eq!(
            mileage_loss(&ch, &l, &w, &e, LossModel::Induced)
                .unwrap()
                .mpg_lost,
            0.0
        );
    }

    #[test]
    fn refits_that_agree_on_the_loss_give_a_narrow_interval_where_draws_cannot() {
        // One 90° turn traced as two pieces whose split is uncertain (large SEs), and
        // refits that split it elsewhere but always drive the same two radii' worth.
        let (ch, l, e) = crate::synthetic::benchmark_car();
        let rows = [(Some(20.0), 15.0), (Some(20.0), 16.4), (None, 900.0)];
        let fitted = Weights::from_rows(rows)
            .unwrap()
            .with_radius_se([Some(12.0), Some(12.0)])
            .with_split(vec![true, true]);
        let refits: Vec<Weights> = (0..16)
            .map(|k| {
                let cut = 10.0 + k as f64;
                Weights::from_rows([(Some(20.0), cut), (Some(20.0), 31.4 - cut), (None, 900.0)])
                    .unwrap()
            })
            .collect();
        let m = mileage_loss(&ch, &l, &fitted, &e, LossModel::Paper)
            .unwrap()
            .mpg_lost;
        let draws = draw_interval(&ch, &l, &fitted, &e, LossModel::Paper, 1).unwrap();
        assert!(draws.1 / draws.0 > 2.0, "draws {draws:?}");
        let with = fitted.clone().with_replicates(refits);
        let (lo, hi) = loss_interval(&ch, &l, &with, &e, LossModel::Paper, 1).unwrap();
        assert!(
            (lo - m).abs() < 1e-9 * m && (hi - m).abs() < 1e-9 * m,
            "{lo} {hi} {m}"
        );
    }

    #[test]
    fn the_refit_interval_is_the_loss_times_the_spread_of_the_refits_log_losses() {
        let (ch, l, e) = crate::synthetic::benchmark_car();
        let at = |r: f64| Weights::from_rows([(Some(r), 40.0), (None, 960.0)]).unwrap();
        let refits: Vec<Weights> = [18.0, 20.0, 22.0, 25.0, 30.0, 19.0, 21.0, 24.0]
            .iter()
            .map(|&r| at(r))
            .collect();
        let loss = |w: &Weights| {
            mileage_loss(&ch, &l, w, &e, LossModel::Paper)
                .unwrap()
                .mpg_lost
        };
        let logs: Vec<f64> = refits.iter().map(|w| loss(w).ln()).collect();
        let mean = logs.iter().sum::<f64>() / 8.0;
        let sd = (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 7.0).sqrt();
        let m = loss(&at(21.0));
        let (lo, hi) = loss_interval(
            &ch,
            &l,
            &at(21.0).with_replicates(refits.clone()),
            &e,
            LossModel::Paper,
            1,
        )
        .unwrap();
        // Student's t for 7 degrees of freedom (the weights carry no standard error).
        let t = student_t_975(7.0);
        assert!((t - 2.365).abs() < 0.01, "{t}");
        assert!((lo / m - (-t * sd).exp()).abs() < 1e-12);
        assert!((hi / m - (t * sd).exp()).abs() < 1e-12);
        // A standard error wider than the refits' spread widens it.
        let wide = at(21.0)
            .with_replicates(refits.clone())
            .with_radius_se([Some(10.0)]);
        let (lo_w, hi_w) = loss_interval(&ch, &l, &wide, &e, LossModel::Paper, 1).unwrap();
        assert!(lo_w < lo && hi_w > hi, "{lo_w} {hi_w} against {lo} {hi}");
        // Unless it is one of the arcs of a turn fitted as several.
        let split = wide.with_split(vec![true]);
        assert_eq!(
            loss_interval(&ch, &l, &split, &e, LossModel::Paper, 1),
            Some((lo, hi))
        );
        // Too few refits: the independent draws decide, and without standard errors
        // there is nothing to draw.
        let few = at(21.0).with_replicates(refits[..MIN_REPLICATES - 1].to_vec());
        assert_eq!(loss_interval(&ch, &l, &few, &e, LossModel::Paper, 1), None);
        let drawn = few.with_radius_se([Some(3.0)]);
        let (lo, hi) = loss_interval(&ch, &l, &drawn, &e, LossModel::Paper, 1).unwrap();
        assert!(lo < m && m < hi, "{lo} {m} {hi}");
    }

    #[test]
    fn a_symmetric_linkage_loses_the_same_whichever_way_the_turns_go() {
        use crate::fit::Direction;
        use crate::linkage::{BuiltLinkage, Layout, Pickups};
        let (ch, _, e) = crate::synthetic::benchmark_car();
        let rows = [
            (Some(9.0), 40.0),
            (Some(25.0), 70.0),
            (Some(60.0), 100.0),
            (None, 800.0),
        ];
        let plain = Weights::from_rows(rows).unwrap();
        let directed =
            plain
                .clone()
                .with_directions([Some(Direction::Left), Some(Direction::Right), None]);
        for layout in [Layout::Behind, Layout::Ahead] {
            let l = Linkage::from_arm_in(layout, ch.track_m(), 0.06, 14f64.to_radians()).unwrap();
            for model in [LossModel::Paper, LossModel::Induced] {
                // Bit for bit: the direction of a turn is nothing to a symmetric linkage.
                let a = mileage_loss(&ch, &l, &plain, &e, model).unwrap();
                let b = mileage_loss(&ch, &l, &directed, &e, model).unwrap();
                assert_eq!(a, b);
                // Its pickups built exactly make the same linkage, to round-off.
                let built = BuiltLinkage::new(&Pickups::of(&l)).unwrap();
                let c = mileage_loss(&ch, &built, &directed, &e, model).unwrap();
                assert!(
                    (a.mpg_lost - c.mpg_lost).abs() < 1e-9 * a.mpg_lost,
                    "{} vs {}",
                    a.mpg_lost,
                    c.mpg_lost
                );
            }
        }
    }
}
