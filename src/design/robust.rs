//! What build errors cost: the expected and 90th-percentile mileage loss of a linkage
//! whose pickup points are placed to a tolerance, and the cost of toe set at alignment.
//!
//! Each pickup point (the two kingpin axes, the two arm tips) lands off its drawing by
//! independent normal errors in x and y, standard deviation `kingpin_sd_m` or
//! `arm_tip_sd_m`; the tie rod is then adjusted until both wheels point straight. Those
//! eight errors `ξ` make the linkage asymmetric ([`crate::linkage::BuiltLinkage`]).
//! Sub-millimetre errors move each turn's inside-wheel error linearly,
//! `e(ξ) = e₀ + g·ξ` (`g` by central differences of the built linkage), so each turn's
//! error is normal, `N(e₀, |g|²)`, and the expected loss has a closed form: under
//! Eq. 17 `E|e| = s·√(2/π)·exp(−e₀²/2s²) + e₀·erf(e₀/(s√2))`; under the induced model
//! the delta method, `E[f(e)] = f(e₀) + ½ f''(e₀) s²`. The expectation is smooth in the
//! design and exact to first order in the errors, which keeps the optimizer's search
//! smooth and repeatable. The 90th percentile needs the turns' joint distribution (one
//! `ξ` moves them all): it is read off [`P90_SAMPLES`] fixed draws of `ξ`, common to
//! every design.
//!
//! Toe is set once at alignment and is the same for every design; it acts mostly on the
//! straights. It is reported on its own ([`alignment_loss`]) and kept out of the
//! comparison between designs.

use crate::fit::Direction;
use crate::linkage::{
    outside_for_radius_rad, BuiltLinkage, Chassis, Linkage, Pickups, Steering, Turn,
};
use crate::mileage::{mileage_loss, Energy, LossModel};
use crate::weights::Weights;

/// How precisely a car is built, each a standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Placement of each kingpin axis, per axis (x and y), metres.
    pub kingpin_sd_m: f64,
    /// Placement of each arm tip on its arm, per axis, metres.
    pub arm_tip_sd_m: f64,
    /// Each front wheel's toe left after alignment, radians.
    pub toe_sd_rad: f64,
}

impl Tolerances {
    /// Every tolerance times `k` (0: an exact build).
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            kingpin_sd_m: k * self.kingpin_sd_m,
            arm_tip_sd_m: k * self.arm_tip_sd_m,
            toe_sd_rad: k * self.toe_sd_rad,
        }
    }

    /// Whether the build is exact (every pickup placed to its drawing).
    pub fn is_exact(&self) -> bool {
        self.kingpin_sd_m == 0.0 && self.arm_tip_sd_m == 0.0
    }

    fn sd_of(&self, j: usize) -> f64 {
        if j < 4 {
            self.kingpin_sd_m
        } else {
            self.arm_tip_sd_m
        }
    }
}

/// Draws of the eight build errors behind the 90th percentile.
pub const P90_SAMPLES: usize = 2000;
/// Their seed: the same draws for every design (common random numbers).
const P90_SEED: u64 = 0x5eed_b17d;
/// Central-difference step of the build errors' gradient, metres.
const GRADIENT_STEP_M: f64 = 1e-6;

/// A design's loss as built exactly and over its build errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildLoss {
    /// MPG lost, built exactly.
    pub nominal_mpg: f64,
    /// Expected MPG lost over the build errors.
    pub expected_mpg: f64,
    /// 90th percentile of the MPG lost over the build errors.
    pub p90_mpg: f64,
}

/// One turn in one direction, linearised: share of the lap, nominal error, gradient
/// over the unit build errors.
struct Linearised {
    weight: f64,
    error_rad: f64,
    gradient: [f64; 8],
}

fn turns_of(direction: Option<Direction>) -> &'static [(Turn, f64)] {
    match direction {
        Some(Direction::Left) => &[(Turn::Left, 1.0)],
        Some(Direction::Right) => &[(Turn::Right, 1.0)],
        None => &[(Turn::Left, 0.5), (Turn::Right, 0.5)],
    }
}

/// Every turn of `weights` linearised about `linkage` as drawn; `None` when a turn is
/// past the lock of the linkage or of a slightly moved build.
fn linearise(
    chassis: &Chassis,
    linkage: &Linkage,
    weights: &Weights,
    tol: &Tolerances,
) -> Option<Vec<Linearised>> {
    let drawn = Pickups::of(linkage);
    let mut moved: Vec<Option<(usize, [BuiltLinkage; 2])>> = Vec::new();
    for j in 0..8 {
        if tol.sd_of(j) == 0.0 {
            moved.push(None);
            continue;
        }
        let mut e = [0.0; 8];
        e[j] = GRADIENT_STEP_M;
        // A micrometre from the drawing: the drawn linkage's lock stands for theirs.
        let plus = BuiltLinkage::unlocked(&drawn.moved(&e)).ok()?;
        e[j] = -GRADIENT_STEP_M;
        let minus = BuiltLinkage::unlocked(&drawn.moved(&e)).ok()?;
        moved.push(Some((j, [plus, minus])));
    }
    let mut out = Vec::new();
    for t in weights.turns() {
        let outside = outside_for_radius_rad(chassis, t.radius_m);
        for &(turn, share) in turns_of(t.direction) {
            let error_rad = linkage.inside_error_rad(chassis, turn, outside)?;
            let mut gradient = [0.0; 8];
            for (j, pm) in moved.iter().flatten() {
                let p = pm[0].inside_error_rad(chassis, turn, outside)?;
                let m = pm[1].inside_error_rad(chassis, turn, outside)?;
                gradient[*j] = (p - m) / (2.0 * GRADIENT_STEP_M) * tol.sd_of(*j);
            }
            out.push(Linearised {
                weight: t.weight * share,
                error_rad,
                gradient,
            });
        }
    }
    Some(out)
}

/// `E[f(X)]` for `X ~ N(mu, s²)`, `f` the drag a slip of `x` charges per unit cornering
/// stiffness under `model`.
fn expected_drag(model: LossModel, mu: f64, s: f64) -> f64 {
    let a = mu.abs();
    if s == 0.0 {
        return model.drag_n(a, mu);
    }
    match model {
        LossModel::Paper => {
            s * (2.0 / std::f64::consts::PI).sqrt() * (-0.5 * (mu / s).powi(2)).exp()
                + mu * libm::erf(mu / (s * std::f64::consts::SQRT_2))
        }
        // f(x) = |x| sin|x|, f'' = 2 cos x − x sin x.
        LossModel::Induced => a * a.sin() + 0.5 * (2.0 * a.cos() - a * a.sin()) * s * s,
    }
}

/// The expected mileage lost by `linkage` built to `tol` (see the module docs); the
/// nominal loss itself when the build is exact. `None` when it cannot steer a turn.
pub fn expected_loss(
    chassis: &Chassis,
    linkage: &Linkage,
    weights: &Weights,
    energy: &Energy,
    model: LossModel,
    tol: &Tolerances,
) -> Option<f64> {
    if tol.is_exact() {
        return mileage_loss(chassis, linkage, weights, energy, model)
            .ok()
            .map(|m| m.mpg_lost);
    }
    let turns = linearise(chassis, linkage, weights, tol)?;
    let scrub: f64 = turns
        .iter()
        .map(|t| {
            let s = t.gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
            t.weight * energy.cornering_stiffness_n_per_rad * expected_drag(model, t.error_rad, s)
        })
        .sum();
    Some(energy.mileage_mpg * scrub / energy.drag_n)
}

/// The nominal, expected and 90th-percentile loss of `linkage` built to `tol`, over
/// `events`: courses and how much each counts (the loss is their weighted mean, and one
/// car's build errors are the same on every course).
pub fn build_loss(
    chassis: &Chassis,
    linkage: &Linkage,
    events: &[(Weights, f64)],
    energy: &Energy,
    model: LossModel,
    tol: &Tolerances,
) -> Option<BuildLoss> {
    let total: f64 = events.iter().map(|e| e.1).sum();
    let mut nominal_mpg = 0.0;
    let mut expected_mpg = 0.0;
    let mut turns = Vec::new();
    for (w, e) in events {
        let share = e / total;
        nominal_mpg += share
            * mileage_loss(chassis, linkage, w, energy, model)
                .ok()?
                .mpg_lost;
        if !tol.is_exact() {
            expected_mpg += share * expected_loss(chassis, linkage, w, energy, model, tol)?;
            turns.extend(
                linearise(chassis, linkage, w, tol)?
                    .into_iter()
                    .map(|mut t| {
                        t.weight *= share;
                        t
                    }),
            );
        }
    }
    if tol.is_exact() {
        return Some(BuildLoss {
            nominal_mpg,
            expected_mpg: nominal_mpg,
            p90_mpg: nominal_mpg,
        });
    }
    let mut rng = crate::rng::Rng::new(P90_SEED);
    let k = energy.cornering_stiffness_n_per_rad * energy.mileage_mpg / energy.drag_n;
    let mut losses: Vec<f64> = (0..P90_SAMPLES)
        .map(|_| {
            let xi: [f64; 8] = std::array::from_fn(|_| rng.normal());
            turns
                .iter()
                .map(|t| {
                    let e =
                        t.error_rad + t.gradient.iter().zip(&xi).map(|(g, x)| g * x).sum::<f64>();
                    t.weight * model.drag_n(e.abs(), e)
                })
                .sum::<f64>()
                * k
        })
        .collect();
    losses.sort_by(f64::total_cmp);
    let p90_mpg = losses[(0.9 * (P90_SAMPLES - 1) as f64).round() as usize];
    Some(BuildLoss {
        nominal_mpg,
        expected_mpg,
        p90_mpg,
    })
}

/// What toe left at alignment costs, per lap, in MPG under each model: both front wheels
/// toed by `ε ~ N(0, toe_sd²)` on the straights, each carrying `Cα·|ε|`, so Eq. 17 gives
/// `M·w_straight·2Cα·σ·√(2/π)/F` and the induced model `M·w_straight·2Cα·σ²/F`.
/// Returns `(paper, induced)`.
pub fn alignment_loss(weights: &Weights, energy: &Energy, toe_sd_rad: f64) -> (f64, f64) {
    let per_n = energy.mileage_mpg * weights.straight_weight() / energy.drag_n;
    let c = 2.0 * energy.cornering_stiffness_n_per_rad;
    let paper = per_n * c * toe_sd_rad * (2.0 / std::f64::consts::PI).sqrt();
    let induced = per_n * c * toe_sd_rad * toe_sd_rad;
    (paper, induced)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linkage::Layout;

    fn course() -> Weights {
        Weights::from_rows([
            (Some(12.0), 30.0),
            (Some(25.0), 60.0),
            (Some(60.0), 80.0),
            (None, 900.0),
        ])
        .unwrap()
        .with_directions([Some(Direction::Left), Some(Direction::Right), None])
    }

    fn tol() -> Tolerances {
        Tolerances {
            kingpin_sd_m: 0.3e-3,
            arm_tip_sd_m: 0.3e-3,
            toe_sd_rad: 0.05f64.to_radians(),
        }
    }

    #[test]
    fn the_closed_form_expectation_matches_monte_carlo_of_real_builds() {
        let (ch, _, e) = crate::synthetic::benchmark_car();
        let w = course();
        for (layout, r2, aa) in [(Layout::Behind, 0.05, 12.0), (Layout::Ahead, 0.08, 10.0)] {
            let l = Linkage::from_arm_in(layout, ch.track_m(), r2, f64::to_radians(aa)).unwrap();
            for model in [LossModel::Paper, LossModel::Induced] {
                let exp = expected_loss(&ch, &l, &w, &e, model, &tol()).unwrap();
                // Monte Carlo over whole built linkages, no linearisation.
                let mut rng = crate::rng::Rng::new(9);
                let n = 4000;
                let drawn = Pickups::of(&l);
                let mut sum = 0.0;
                let mut sum2 = 0.0;
                for _ in 0..n {
                    let xi: [f64; 8] = std::array::from_fn(|j| tol().sd_of(j) * rng.normal());
                    let b = BuiltLinkage::new(&drawn.moved(&xi)).unwrap();
                    let m = mileage_loss(&ch, &b, &w, &e, model).unwrap().mpg_lost;
                    sum += m;
                    sum2 += m * m;
                }
                let mean = sum / n as f64;
                let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
                assert!(
                    (exp - mean).abs() < 4.0 * se + 1e-9 * mean,
                    "{layout:?} {model:?}: {exp} vs {mean} ± {se}"
                );
                let nominal = mileage_loss(&ch, &l, &w, &e, model).unwrap().mpg_lost;
                assert!(exp > nominal, "build errors cost: {exp} vs {nominal}");
            }
        }
    }

    #[test]
    fn an_exact_build_costs_nothing_more() {
        let (ch, l, e) = crate::synthetic::benchmark_car();
        let w = course();
        let one = [(w.clone(), 1.0)];
        let b = build_loss(&ch, &l, &one, &e, LossModel::Paper, &tol().scaled(0.0)).unwrap();
        let m = mileage_loss(&ch, &l, &w, &e, LossModel::Paper)
            .unwrap()
            .mpg_lost;
        assert_eq!((b.nominal_mpg, b.expected_mpg, b.p90_mpg), (m, m, m));
        let b = build_loss(&ch, &l, &one, &e, LossModel::Paper, &tol()).unwrap();
        assert!(
            b.nominal_mpg < b.expected_mpg && b.expected_mpg < b.p90_mpg,
            "{b:?}"
        );
    }

    #[test]
    fn longer_arms_forgive_the_same_hole_errors() {
        // The arm angle a hole error causes scales with 1 / arm length.
        let (ch, _, e) = crate::synthetic::benchmark_car();
        let w = course();
        let cost = |r2: f64| {
            let l = Linkage::from_arm(ch.track_m(), r2, 12f64.to_radians()).unwrap();
            let b = build_loss(&ch, &l, &[(w.clone(), 1.0)], &e, LossModel::Paper, &tol()).unwrap();
            b.expected_mpg - b.nominal_mpg
        };
        assert!(
            cost(0.02) > 1.5 * cost(0.08),
            "{} vs {}",
            cost(0.02),
            cost(0.08)
        );
    }

    #[test]
    fn toe_costs_its_closed_form() {
        let (_, _, e) = crate::synthetic::benchmark_car();
        let w = course();
        let s = 0.05f64.to_radians();
        let (paper, induced) = alignment_loss(&w, &e, s);
        let k =
            e.mileage_mpg * w.straight_weight() / e.drag_n * 2.0 * e.cornering_stiffness_n_per_rad;
        assert!((paper - k * s * 0.797_884_560_802_865_4).abs() < 1e-9 * paper);
        assert!((induced - k * s * s).abs() < 1e-12 * induced.max(1.0));
        assert!(induced < paper / 100.0);
    }
}
