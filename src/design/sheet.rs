//! The build sheet: what a team needs to make the recommended linkage, in the car's
//! frame (mm, origin at the front axle centre, x to the right, y forward).

use super::evaluate::{DesignQuery, DesignRow};
use crate::linkage::{golden, linspace, Layout, Linkage, Pickups, AA_RANGE_RAD};

/// The tolerances that keep the expected loss within [`TOLERANCE_BUDGET`] of the loss
/// as built exactly, as ± bands of two standard deviations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToleranceAdvice {
    /// The vehicle's tolerances may be multiplied by this much.
    pub scale: f64,
    /// Hold each arm-tip hole to ± this, mm.
    pub arm_tip_mm: f64,
    /// Hold each kingpin axis to ± this, mm.
    pub kingpin_mm: f64,
    /// Which holds each arm's angle (AA) to ± this, degrees.
    pub aa_deg: f64,
}

/// The extra expected loss the tolerance advice allows: 10 % of the exact build's.
pub const TOLERANCE_BUDGET: f64 = 0.10;
/// Arm lengths of the valley table, mm apart.
pub const VALLEY_STEP_MM: f64 = 10.0;

/// The rule-of-thumb design at the same arm length: arms pointing at the rear axle
/// centre, `tan AA = (T/2) / WB`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuleOfThumb {
    /// Its Ackermann angle, degrees.
    pub aa_deg: f64,
    /// Its loss built exactly, MPG.
    pub mpg_lost: f64,
    /// Its expected loss over the build errors, MPG.
    pub expected_mpg_lost: f64,
}

/// One arm length of the valley: the best AA there and its losses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValleyRow {
    /// Steering-arm length, mm.
    pub arm_mm: f64,
    /// The best Ackermann angle at that length (by the recommended objective), degrees.
    pub aa_deg: f64,
    /// Its loss built exactly, MPG.
    pub mpg_lost: f64,
    /// Its expected loss over the build errors, MPG.
    pub expected_mpg_lost: f64,
}

/// What to build.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildSheet {
    /// Where the tie rod runs.
    pub layout: Layout,
    /// Left and right kingpin axes, mm.
    pub kingpins_mm: [[f64; 2]; 2],
    /// Left and right arm tips (tie-rod ball joints), mm.
    pub tips_mm: [[f64; 2]; 2],
    /// Steering-arm length, kingpin axis to tip, mm.
    pub arm_mm: f64,
    /// Tie-rod length between ball-joint centres, mm.
    pub tie_rod_mm: f64,
    /// Ackermann angle, degrees.
    pub aa_deg: f64,
    /// Outside-wheel angle at lock, degrees.
    pub lock_outside_deg: f64,
    /// Inside-wheel angle at lock, degrees.
    pub lock_inside_deg: f64,
    /// Turning radius at lock, to the outer front wheel (`WB / sin δo`), metres.
    pub turning_radius_m: f64,
    /// What the rules require, metres.
    pub required_turning_radius_m: Option<f64>,
    /// The tolerances to hold, when the vehicle has build tolerances.
    pub tolerances: Option<ToleranceAdvice>,
    /// The rule-of-thumb design at this arm length, when it can steer the course.
    pub rule_of_thumb: Option<RuleOfThumb>,
    /// The best AA per arm length across the packaging range.
    pub valley: Vec<ValleyRow>,
}

/// The build sheet of `linkage` (priced as `row`) for `q`.
pub fn build_sheet(q: &DesignQuery, linkage: &Linkage, row: &DesignRow) -> BuildSheet {
    let v = q.vehicle;
    let ch = v.chassis;
    let p = Pickups::of(linkage);
    let mm = |a: [f64; 2]| [a[0] * 1000.0, a[1] * 1000.0];
    let lock = linkage.lock_outside_rad();
    BuildSheet {
        layout: linkage.layout(),
        kingpins_mm: [mm(p.kingpins_m[0]), mm(p.kingpins_m[1])],
        tips_mm: [mm(p.tips_m[0]), mm(p.tips_m[1])],
        arm_mm: linkage.r2_m() * 1000.0,
        tie_rod_mm: linkage.r3_m() * 1000.0,
        aa_deg: linkage.aa_rad().to_degrees(),
        lock_outside_deg: lock.to_degrees(),
        lock_inside_deg: linkage.inside_rad(lock).map_or(f64::NAN, f64::to_degrees),
        turning_radius_m: ch.wheelbase_m() / lock.sin(),
        required_turning_radius_m: v.min_turning_radius_m,
        tolerances: tolerance_advice(q, linkage, row),
        rule_of_thumb: rule_of_thumb(q, linkage),
        valley: valley(q, linkage.layout()),
    }
}

/// The largest multiple of the vehicle's tolerances whose expected loss stays within
/// the budget, by bisection (the expected loss grows with the tolerances).
fn tolerance_advice(q: &DesignQuery, l: &Linkage, row: &DesignRow) -> Option<ToleranceAdvice> {
    let b = q.vehicle.build?;
    let t = b.tolerances;
    if t.is_exact() {
        return None;
    }
    let budget = (1.0 + TOLERANCE_BUDGET) * row.mpg_lost;
    let within = |k: f64| q.expected_loss(l, k).is_some_and(|e| e <= budget);
    let (mut lo, mut hi) = (0.0, 64.0);
    if within(hi) {
        lo = hi;
    } else {
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            if within(m) {
                lo = m;
            } else {
                hi = m;
            }
        }
    }
    let tip_mm = 2.0 * lo * t.arm_tip_sd_m * 1000.0;
    Some(ToleranceAdvice {
        scale: lo,
        arm_tip_mm: tip_mm,
        kingpin_mm: 2.0 * lo * t.kingpin_sd_m * 1000.0,
        aa_deg: (tip_mm / 1000.0 / l.r2_m()).atan().to_degrees(),
    })
}

fn rule_of_thumb(q: &DesignQuery, l: &Linkage) -> Option<RuleOfThumb> {
    let v = q.vehicle;
    let aa = (0.5 * v.chassis.track_m() / v.chassis.wheelbase_m()).atan();
    let r = Linkage::from_arm_in(l.layout(), v.chassis.track_m(), l.r2_m(), aa).ok()?;
    let mpg_lost = q.nominal_loss(&r)?;
    Some(RuleOfThumb {
        aa_deg: aa.to_degrees(),
        mpg_lost,
        expected_mpg_lost: q.expected_loss(&r, q.tolerance_scale)?,
    })
}

/// The arm lengths of the valley table: the packaging range every [`VALLEY_STEP_MM`]
/// and its ends; 10–100 mm for a vehicle without one.
fn valley_arms_mm(q: &DesignQuery) -> Vec<f64> {
    let (lo, hi) = q
        .vehicle
        .build
        .map_or((10.0, 100.0), |b| (b.arm_m.0 * 1000.0, b.arm_m.1 * 1000.0));
    let mut arms = vec![lo];
    let mut x = (lo / VALLEY_STEP_MM).floor() * VALLEY_STEP_MM + VALLEY_STEP_MM;
    while x < hi - 1e-9 {
        arms.push(x);
        x += VALLEY_STEP_MM;
    }
    arms.push(hi);
    arms
}

fn valley(q: &DesignQuery, layout: Layout) -> Vec<ValleyRow> {
    if q.events.is_empty() {
        return Vec::new();
    }
    let v = q.vehicle;
    let t = v.chassis.track_m();
    let constraints = v.constraints();
    let scale = if q.robust() { q.tolerance_scale } else { 0.0 };
    let cost = |l: &Linkage| {
        if !constraints
            .min_lock_outside_rad
            .is_none_or(|n| l.lock_outside_rad() >= n)
        {
            return f64::INFINITY;
        }
        q.expected_loss(l, scale).unwrap_or(f64::INFINITY)
    };
    valley_arms_mm(q)
        .into_iter()
        .filter_map(|arm_mm| {
            let at = |aa: f64| {
                Linkage::from_arm_in(layout, t, arm_mm / 1000.0, aa)
                    .ok()
                    .map_or(f64::INFINITY, |l| cost(&l))
            };
            let grid = linspace(AA_RANGE_RAD.0, AA_RANGE_RAD.1, 45);
            let (j, _) = grid
                .iter()
                .map(|&a| at(a))
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1))?;
            let (lo, hi) = (grid[j.saturating_sub(1)], grid[(j + 1).min(grid.len() - 1)]);
            let (aa, value) = golden(at, lo, hi, 1e-7);
            if !value.is_finite() {
                return None;
            }
            let l = Linkage::from_arm_in(layout, t, arm_mm / 1000.0, aa).ok()?;
            Some(ValleyRow {
                arm_mm,
                aa_deg: aa.to_degrees(),
                mpg_lost: q.nominal_loss(&l)?,
                expected_mpg_lost: q.expected_loss(&l, q.tolerance_scale)?,
            })
        })
        .collect()
}
