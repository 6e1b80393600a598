//! Records of a design evaluation at the edge: what the cache stores as JSON metadata
//! and what `optimize`, `run` and the report show. Converted from the core types of
//! [`crate::design`], which carry no serde.

use crate::design::{Assessment, BuildSheet, DesignRow, Recommendation};
use serde::{Deserialize, Serialize};

/// A design and its losses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DesignRecord {
    /// `behind` or `ahead`.
    pub layout: String,
    /// Tie-rod length, metres.
    pub r3_m: f64,
    /// Ackermann angle, degrees.
    pub aa_deg: f64,
    /// Steering-arm length, metres.
    pub r2_m: f64,
    /// MPG lost, built exactly.
    pub mpg_lost: f64,
    /// Expected MPG lost over the build errors.
    pub expected_mpg_lost: f64,
    /// 90th percentile of it.
    pub p90_mpg_lost: f64,
}

impl From<&DesignRow> for DesignRecord {
    fn from(r: &DesignRow) -> Self {
        Self {
            layout: r.linkage.layout().name().into(),
            r3_m: r.linkage.r3_m(),
            aa_deg: r.linkage.aa_rad().to_degrees(),
            r2_m: r.linkage.r2_m(),
            mpg_lost: r.mpg_lost,
            expected_mpg_lost: r.build.expected_mpg,
            p90_mpg_lost: r.build.p90_mpg,
        }
    }
}

/// What toe at alignment costs, the same for every design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignmentRecord {
    /// Under Eq. 17, MPG.
    pub paper_mpg_lost: f64,
    /// Under the induced-drag model, MPG.
    pub induced_mpg_lost: f64,
}

/// The tolerances to hold (two standard deviations).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ToleranceRecord {
    /// Within this much extra expected loss over the exact build, percent.
    pub within_pct: f64,
    /// Arm-tip holes, ± mm.
    pub arm_tip_mm: f64,
    /// Kingpin axes, ± mm.
    pub kingpin_mm: f64,
    /// Each arm's angle, ± degrees.
    pub aa_deg: f64,
}

/// The rule-of-thumb design at the same arm length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuleOfThumbRecord {
    /// Its Ackermann angle (arms at the rear axle centre), degrees.
    pub aa_deg: f64,
    /// Its loss built exactly, MPG.
    pub mpg_lost: f64,
    /// Its expected loss, MPG.
    pub expected_mpg_lost: f64,
}

/// One arm length of the valley.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValleyRecord {
    /// Arm length, mm.
    pub arm_mm: f64,
    /// Best Ackermann angle there, degrees.
    pub aa_deg: f64,
    /// Its loss built exactly, MPG.
    pub mpg_lost: f64,
    /// Its expected loss, MPG.
    pub expected_mpg_lost: f64,
}

/// The build sheet (mm in the car's frame: origin at the front axle centre, x to the
/// right, y forward).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildSheetRecord {
    /// `behind` or `ahead`.
    pub layout: String,
    /// Left kingpin axis, mm.
    pub kingpin_left_mm: [f64; 2],
    /// Right kingpin axis, mm.
    pub kingpin_right_mm: [f64; 2],
    /// Left arm tip, mm.
    pub arm_tip_left_mm: [f64; 2],
    /// Right arm tip, mm.
    pub arm_tip_right_mm: [f64; 2],
    /// Arm length, kingpin to tip, mm.
    pub arm_mm: f64,
    /// Tie rod between ball-joint centres, mm.
    pub tie_rod_mm: f64,
    /// Ackermann angle, degrees (to 0.01°).
    pub aa_deg: f64,
    /// Outside wheel at lock, degrees.
    pub lock_outside_deg: f64,
    /// Inside wheel at lock, degrees.
    pub lock_inside_deg: f64,
    /// Turning radius at lock, to the outer front wheel, metres.
    pub turning_radius_m: f64,
    /// The rules' largest turning radius, metres.
    pub required_turning_radius_m: Option<f64>,
    /// The tolerances to hold.
    pub tolerances: Option<ToleranceRecord>,
    /// The rule-of-thumb design at this arm length.
    pub rule_of_thumb: Option<RuleOfThumbRecord>,
    /// Best AA per arm length.
    pub valley: Vec<ValleyRecord>,
}

impl From<&BuildSheet> for BuildSheetRecord {
    fn from(s: &BuildSheet) -> Self {
        let r2 = |x: f64| (x * 100.0).round() / 100.0;
        let p = |a: [f64; 2]| [r2(a[0]), r2(a[1])];
        Self {
            layout: s.layout.name().into(),
            kingpin_left_mm: p(s.kingpins_mm[0]),
            kingpin_right_mm: p(s.kingpins_mm[1]),
            arm_tip_left_mm: p(s.tips_mm[0]),
            arm_tip_right_mm: p(s.tips_mm[1]),
            arm_mm: r2(s.arm_mm),
            tie_rod_mm: r2(s.tie_rod_mm),
            aa_deg: r2(s.aa_deg),
            lock_outside_deg: r2(s.lock_outside_deg),
            lock_inside_deg: r2(s.lock_inside_deg),
            turning_radius_m: r2(s.turning_radius_m),
            required_turning_radius_m: s.required_turning_radius_m,
            tolerances: s.tolerances.map(|t| ToleranceRecord {
                within_pct: crate::design::sheet::TOLERANCE_BUDGET * 100.0,
                arm_tip_mm: t.arm_tip_mm,
                kingpin_mm: t.kingpin_mm,
                aa_deg: t.aa_deg,
            }),
            rule_of_thumb: s.rule_of_thumb.map(|r| RuleOfThumbRecord {
                aa_deg: r.aa_deg,
                mpg_lost: r.mpg_lost,
                expected_mpg_lost: r.expected_mpg_lost,
            }),
            valley: s
                .valley
                .iter()
                .map(|v| ValleyRecord {
                    arm_mm: v.arm_mm,
                    aa_deg: v.aa_deg,
                    mpg_lost: v.mpg_lost,
                    expected_mpg_lost: v.expected_mpg_lost,
                })
                .collect(),
        }
    }
}

/// A venue of a season: the season design there beside the venue's own optimum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeasonVenueRecord {
    /// The venue.
    pub venue: String,
    /// How much it counts.
    pub event_weight: f64,
    /// The season design's loss there, MPG.
    pub mpg_lost: f64,
    /// The season design's expected loss there, MPG.
    pub expected_mpg_lost: f64,
    /// The venue's own recommended design's loss, MPG (when the pipeline ran it).
    pub own_mpg_lost: Option<f64>,
    /// Its own recommended design's expected loss, MPG.
    pub own_expected_mpg_lost: Option<f64>,
}

/// Everything an evaluation adds to a row beyond the recommended design's dimensions
/// and loss: stored as one JSON value, shown flattened.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DesignDetail {
    /// `behind` or `ahead`.
    pub layout: String,
    /// Expected MPG lost by the recommended design over its build errors (none without
    /// a course).
    pub expected_mpg_lost: Option<f64>,
    /// 90th percentile of it.
    pub p90_mpg_lost: Option<f64>,
    /// The design that loses least built exactly.
    pub nominal_optimum: Option<DesignRecord>,
    /// The bounds the recommended design touches (empty: interior).
    pub at_bound: Vec<String>,
    /// The best design of each layout searched.
    pub layouts: Vec<DesignRecord>,
    /// What toe at alignment costs.
    pub alignment: Option<AlignmentRecord>,
    /// What to build.
    pub build_sheet: Option<BuildSheetRecord>,
    /// A season's venues (empty for a venue).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub season_venues: Vec<SeasonVenueRecord>,
}

impl DesignDetail {
    /// The detail of an assessed recommendation.
    pub fn of(rec: &Recommendation, a: &Assessment) -> Self {
        Self {
            layout: rec.recommended.linkage.layout().name().into(),
            expected_mpg_lost: Some(a.recommended.build.expected_mpg),
            p90_mpg_lost: Some(a.recommended.build.p90_mpg),
            nominal_optimum: Some((&a.nominal).into()),
            at_bound: rec.at_bound.iter().map(|b| b.name().to_string()).collect(),
            layouts: a.layouts.iter().map(|(_, r)| r.into()).collect(),
            alignment: a.alignment_mpg.map(|(p, i)| AlignmentRecord {
                paper_mpg_lost: p,
                induced_mpg_lost: i,
            }),
            build_sheet: Some((&a.sheet).into()),
            season_venues: Vec::new(),
        }
    }
}
