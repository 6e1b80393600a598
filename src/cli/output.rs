//! Output records: what each command prints, with units in the field names.

use super::format::{num, Render};
use ackertrack::fit::Segment;
use ackertrack::linkage::SweepPoint;
use ackertrack::pipeline::records::DesignDetail;
use serde::Serialize;

#[derive(Serialize)]
pub struct TireOut {
    pub vehicle: String,
    pub tire: String,
    pub cornering_stiffness_n_per_deg: f64,
    pub cornering_stiffness_n_per_rad: f64,
    pub normal_load_kn: f64,
    pub pressure_bar: f64,
    pub in_validity_range: bool,
}

impl Render for TireOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![
            ("vehicle", self.vehicle.clone()),
            ("tire", self.tire.clone()),
            (
                "cornering_stiffness_n_per_deg",
                format!("{:.3}", self.cornering_stiffness_n_per_deg),
            ),
            (
                "cornering_stiffness_n_per_rad",
                format!("{:.1}", self.cornering_stiffness_n_per_rad),
            ),
            ("normal_load_kn", format!("{:.4}", self.normal_load_kn)),
            ("pressure_bar", format!("{:.2}", self.pressure_bar)),
            ("in_validity_range", self.in_validity_range.to_string()),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (vec![], vec![])
    }
}

#[derive(Serialize)]
pub struct PointOut {
    pub outside_deg: f64,
    pub inside_deg: f64,
    pub ideal_inside_deg: f64,
    pub radius_m: f64,
    pub error_deg: f64,
    pub error_pct: f64,
}

impl From<&SweepPoint> for PointOut {
    fn from(p: &SweepPoint) -> Self {
        Self {
            outside_deg: p.outside_rad.to_degrees(),
            inside_deg: p.inside_rad.to_degrees(),
            ideal_inside_deg: p.ideal_inside_rad.to_degrees(),
            radius_m: p.radius_m,
            error_deg: p.error_rad.to_degrees(),
            error_pct: p.error_pct,
        }
    }
}

#[derive(Serialize)]
pub struct SweepOut {
    pub r2_m: f64,
    pub r3_m: f64,
    pub aa_deg: f64,
    pub lock_outside_deg: f64,
    pub lock_radius_m: f64,
    pub area_total_deg_m: Option<f64>,
    pub points: Vec<PointOut>,
}

impl Render for SweepOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![
            ("r2_m", format!("{:.5}", self.r2_m)),
            ("r3_m", format!("{:.5}", self.r3_m)),
            ("aa_deg", format!("{:.4}", self.aa_deg)),
            ("lock_outside_deg", format!("{:.3}", self.lock_outside_deg)),
            ("lock_radius_m", format!("{:.3}", self.lock_radius_m)),
            ("area_total_deg_m", num(self.area_total_deg_m, 4)),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec![
                "outside_deg",
                "inside_deg",
                "ideal_inside_deg",
                "radius_m",
                "error_deg",
                "error_pct",
            ],
            self.points
                .iter()
                .map(|p| {
                    vec![
                        format!("{:.4}", p.outside_deg),
                        format!("{:.4}", p.inside_deg),
                        format!("{:.4}", p.ideal_inside_deg),
                        format!("{:.3}", p.radius_m),
                        format!("{:.5}", p.error_deg),
                        format!("{:.4}", p.error_pct),
                    ]
                })
                .collect(),
        )
    }
}

#[derive(Serialize)]
pub struct CellOut {
    pub r3_m: f64,
    pub aa_deg: f64,
    pub value: f64,
}

#[derive(Serialize)]
pub struct LineFitOut {
    pub slope_deg_per_m: f64,
    pub intercept_deg: f64,
}

#[derive(Serialize)]
pub struct SurfaceOut {
    pub objective: String,
    pub out: String,
    pub cells: usize,
    pub best: CellOut,
    pub valley: Vec<CellOut>,
    pub fit: Option<LineFitOut>,
}

impl Render for SurfaceOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![
            ("objective", self.objective.clone()),
            ("written", format!("{} ({} cells)", self.out, self.cells)),
            (
                "best",
                format!(
                    "r3 {:.4} m, aa {:.3}°, value {:.6}",
                    self.best.r3_m, self.best.aa_deg, self.best.value
                ),
            ),
            (
                "valley fit",
                self.fit.as_ref().map_or("-".into(), |f| {
                    format!(
                        "aa = {:.4}°/m × r3 + {:.4}°",
                        f.slope_deg_per_m, f.intercept_deg
                    )
                }),
            ),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec!["r3_m", "aa_deg", "value"],
            self.valley
                .iter()
                .map(|c| {
                    vec![
                        format!("{:.5}", c.r3_m),
                        format!("{:.4}", c.aa_deg),
                        format!("{:.6}", c.value),
                    ]
                })
                .collect(),
        )
    }
}

#[derive(Serialize)]
pub struct NearOut {
    pub within_pct: f64,
    /// What `length_m` measures: `r3_m` (tie rod) or `r2_m` (arm).
    pub axis: String,
    pub length_m: [f64; 2],
    pub aa_deg: [f64; 2],
}

#[derive(Serialize)]
pub struct SensOut {
    pub mpg_per_mm_r3: f64,
    pub mpg_per_deg_aa: f64,
}

#[derive(Serialize)]
pub struct CurrentOut {
    pub r3_m: f64,
    pub aa_deg: f64,
    pub r2_m: f64,
    pub mpg_lost: f64,
    pub mpg_lost_pct: f64,
}

#[derive(Serialize)]
pub struct OptimizeOut {
    pub vehicle: String,
    pub objective: String,
    pub r3_m: f64,
    pub aa_deg: f64,
    pub r2_m: f64,
    pub value: f64,
    pub e_total_deg: Option<f64>,
    pub mpg_lost: Option<f64>,
    pub mpg_lost_pct: Option<f64>,
    pub mpg_lost_interval: Option<[f64; 2]>,
    pub lock_outside_deg: f64,
    pub lock_radius_m: f64,
    pub near_optimal: NearOut,
    pub sensitivity: Option<SensOut>,
    pub current: Option<CurrentOut>,
    #[serde(flatten)]
    pub detail: DesignDetail,
}

impl Render for OptimizeOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        let mut s = vec![
            ("vehicle", self.vehicle.clone()),
            ("objective", self.objective.clone()),
            ("r3_m", format!("{:.5}", self.r3_m)),
            ("aa_deg", format!("{:.4}", self.aa_deg)),
            ("r2_m", format!("{:.5}", self.r2_m)),
            ("value", format!("{:.6}", self.value)),
            ("e_total_deg", num(self.e_total_deg, 6)),
            ("mpg_lost", num(self.mpg_lost, 4)),
            ("mpg_lost_pct", num(self.mpg_lost_pct, 5)),
            (
                "mpg_lost_95pct",
                self.mpg_lost_interval
                    .map_or("-".into(), |[lo, hi]| format!("{lo:.4} .. {hi:.4}")),
            ),
            ("lock_outside_deg", format!("{:.3}", self.lock_outside_deg)),
            ("lock_radius_m", format!("{:.3}", self.lock_radius_m)),
            (
                "near_optimal",
                format!(
                    "within {}%: {} {:.4}..{:.4} m, aa {:.3}..{:.3}°",
                    self.near_optimal.within_pct,
                    self.near_optimal.axis,
                    self.near_optimal.length_m[0],
                    self.near_optimal.length_m[1],
                    self.near_optimal.aa_deg[0],
                    self.near_optimal.aa_deg[1]
                ),
            ),
        ];
        s.extend(detail_lines(&self.detail));
        if let Some(x) = &self.sensitivity {
            s.push(("mpg_per_mm_r3", format!("{:.5}", x.mpg_per_mm_r3)));
            s.push((
                "mpg_per_0.1deg_aa",
                format!("{:.5}", x.mpg_per_deg_aa / 10.0),
            ));
        }
        if let Some(c) = &self.current {
            s.push((
                "current",
                format!(
                    "r3 {:.4} m, aa {:.3}°: {:.4} MPG lost ({:.4}%)",
                    c.r3_m, c.aa_deg, c.mpg_lost, c.mpg_lost_pct
                ),
            ));
        }
        s
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        build_sheet_rows(&self.detail)
    }
}

/// The lines an evaluation adds to a summary: layout, build-error losses, bounds, the
/// nominal optimum, toe's cost and the build sheet's dimensions.
pub fn detail_lines(d: &DesignDetail) -> Vec<(&'static str, String)> {
    let mut s = vec![
        ("layout", d.layout.clone()),
        ("expected_mpg_lost", num(d.expected_mpg_lost, 4)),
        ("p90_mpg_lost", num(d.p90_mpg_lost, 4)),
        (
            "at_bound",
            if d.at_bound.is_empty() {
                "none (interior)".into()
            } else {
                d.at_bound.join(", ")
            },
        ),
    ];
    if let Some(n) = &d.nominal_optimum {
        s.push((
            "nominal_optimum",
            format!(
                "{} r2 {:.1} mm, aa {:.2}°, r3 {:.1} mm: {:.4} MPG built exactly, {:.4} expected",
                n.layout,
                n.r2_m * 1000.0,
                n.aa_deg,
                n.r3_m * 1000.0,
                n.mpg_lost,
                n.expected_mpg_lost
            ),
        ));
    }
    for l in &d.layouts {
        s.push((
            "best_of_layout",
            format!(
                "{}: r2 {:.1} mm, aa {:.2}°: {:.4} MPG, {:.4} expected",
                l.layout,
                l.r2_m * 1000.0,
                l.aa_deg,
                l.mpg_lost,
                l.expected_mpg_lost
            ),
        ));
    }
    if let Some(a) = &d.alignment {
        s.push((
            "toe_alignment_mpg_lost",
            format!(
                "{:.2} (paper) / {:.4} (induced), the same for every design",
                a.paper_mpg_lost, a.induced_mpg_lost
            ),
        ));
    }
    if let Some(b) = &d.build_sheet {
        s.push((
            "build_sheet",
            format!(
                "arms {:.2} mm, AA {:.2}°, tie rod {:.2} mm between centres, lock {:.2}°/{:.2}° (turning radius {:.2} m)",
                b.arm_mm, b.aa_deg, b.tie_rod_mm, b.lock_outside_deg, b.lock_inside_deg, b.turning_radius_m
            ),
        ));
        if let Some(t) = &b.tolerances {
            s.push((
                "hold",
                format!(
                    "arm-tip holes ±{:.2} mm, kingpins ±{:.2} mm (AA ±{:.2}°) for at most {}% more loss",
                    t.arm_tip_mm, t.kingpin_mm, t.aa_deg, t.within_pct
                ),
            ));
        }
        if let Some(r) = &b.rule_of_thumb {
            s.push((
                "rule_of_thumb",
                format!(
                    "AA {:.2}° (arms at the rear axle centre): {:.4} MPG, {:.4} expected",
                    r.aa_deg, r.mpg_lost, r.expected_mpg_lost
                ),
            ));
        }
    }
    s
}

/// The build sheet as rows: each pickup point, then the valley (best AA per arm length).
pub fn build_sheet_rows(d: &DesignDetail) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let Some(b) = &d.build_sheet else {
        return (vec![], vec![]);
    };
    let mut rows = Vec::new();
    for (name, p) in [
        ("kingpin_left", b.kingpin_left_mm),
        ("kingpin_right", b.kingpin_right_mm),
        ("arm_tip_left", b.arm_tip_left_mm),
        ("arm_tip_right", b.arm_tip_right_mm),
    ] {
        rows.push(vec![
            name.to_string(),
            format!("{:.2}", p[0]),
            format!("{:.2}", p[1]),
            String::new(),
            String::new(),
            String::new(),
        ]);
    }
    for v in &b.valley {
        rows.push(vec![
            format!("valley_arm_{:.0}mm", v.arm_mm),
            String::new(),
            String::new(),
            format!("{:.2}", v.aa_deg),
            format!("{:.4}", v.mpg_lost),
            format!("{:.4}", v.expected_mpg_lost),
        ]);
    }
    (
        vec![
            "item",
            "x_mm",
            "y_mm",
            "aa_deg",
            "mpg_lost",
            "expected_mpg_lost",
        ],
        rows,
    )
}

#[derive(Serialize)]
pub struct TurnOut {
    pub radius_m: f64,
    pub weight: f64,
    pub slip_deg: f64,
    pub lateral_force_n: f64,
}

#[derive(Serialize)]
pub struct MileageOut {
    pub model: String,
    pub layout: String,
    pub mpg_lost: f64,
    pub mpg_lost_pct: f64,
    pub e_total_deg: f64,
    pub mpg_lost_interval: Option<[f64; 2]>,
    pub expected_mpg_lost: f64,
    pub p90_mpg_lost: f64,
    pub straight_weight: f64,
    pub turns: Vec<TurnOut>,
}

impl Render for MileageOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![
            ("model", self.model.clone()),
            ("mpg_lost", format!("{:.4}", self.mpg_lost)),
            ("mpg_lost_pct", format!("{:.5}", self.mpg_lost_pct)),
            ("e_total_deg", format!("{:.6}", self.e_total_deg)),
            (
                "mpg_lost_95pct",
                self.mpg_lost_interval
                    .map_or("-".into(), |[lo, hi]| format!("{lo:.4} .. {hi:.4}")),
            ),
            ("layout", self.layout.clone()),
            (
                "expected_mpg_lost",
                format!("{:.4}", self.expected_mpg_lost),
            ),
            ("p90_mpg_lost", format!("{:.4}", self.p90_mpg_lost)),
            ("straight_weight", format!("{:.4}", self.straight_weight)),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec!["radius_m", "weight", "slip_deg", "lateral_force_n"],
            self.turns
                .iter()
                .map(|t| {
                    vec![
                        format!("{:.2}", t.radius_m),
                        format!("{:.4}", t.weight),
                        format!("{:.5}", t.slip_deg),
                        format!("{:.3}", t.lateral_force_n),
                    ]
                })
                .collect(),
        )
    }
}

#[derive(Serialize)]
pub struct SegmentOut {
    pub index: usize,
    pub kind: String,
    pub direction: String,
    pub radius_m: Option<f64>,
    pub length_m: f64,
    pub turn_deg: f64,
    pub start_m: f64,
    pub end_m: f64,
    pub rms_m: f64,
    pub radius_se_m: Option<f64>,
}

impl From<&Segment> for SegmentOut {
    fn from(s: &Segment) -> Self {
        Self {
            index: s.index,
            kind: format!("{:?}", s.kind).to_lowercase(),
            direction: format!("{:?}", s.direction).to_lowercase(),
            radius_m: s.radius_m,
            length_m: s.length_m,
            turn_deg: s.turn_rad.to_degrees(),
            start_m: s.start_m,
            end_m: s.end_m,
            rms_m: s.rms_m,
            radius_se_m: s.radius_se_m,
        }
    }
}

#[derive(Serialize)]
pub struct FitOut {
    pub course: String,
    pub length_m: f64,
    pub closed: bool,
    pub noise_m: f64,
    pub warnings: Vec<String>,
    /// The fit's failed self-checks, a line each.
    pub fit_checks: Vec<String>,
    pub segments: Vec<SegmentOut>,
}

impl Render for FitOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        let arcs = self.segments.iter().filter(|s| s.kind == "arc").count();
        vec![
            ("course", self.course.clone()),
            ("length_m", format!("{:.1}", self.length_m)),
            ("closed", self.closed.to_string()),
            ("arcs", arcs.to_string()),
            ("fit_noise_m", format!("{:.3}", self.noise_m)),
            ("fit_checks_failed", self.fit_checks.len().to_string()),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec![
                "index",
                "kind",
                "direction",
                "radius_m",
                "radius_se_m",
                "length_m",
                "turn_deg",
                "start_m",
                "end_m",
                "rms_m",
            ],
            self.segments
                .iter()
                .map(|s| {
                    vec![
                        s.index.to_string(),
                        s.kind.clone(),
                        if s.kind == "arc" {
                            s.direction.clone()
                        } else {
                            String::new()
                        },
                        num(s.radius_m, 2),
                        num(s.radius_se_m, 2),
                        format!("{:.2}", s.length_m),
                        format!("{:.2}", s.turn_deg),
                        format!("{:.2}", s.start_m),
                        format!("{:.2}", s.end_m),
                        format!("{:.3}", s.rms_m),
                    ]
                })
                .collect(),
        )
    }
}

#[derive(Serialize)]
pub struct WeightTurnOut {
    pub radius_m: f64,
    pub radius_se_m: Option<f64>,
    pub length_m: f64,
    pub weight: f64,
}

#[derive(Serialize)]
pub struct BinOut {
    pub label: String,
    pub radius_lo_m: f64,
    pub radius_hi_m: Option<f64>,
    pub length_m: f64,
    pub weight: f64,
}

#[derive(Serialize)]
pub struct WeightsOut {
    pub course: String,
    pub length_m: f64,
    pub turns: Vec<WeightTurnOut>,
    pub bins: Vec<BinOut>,
    pub straight_weight: f64,
}

impl Render for WeightsOut {
    fn summary(&self) -> Vec<(&'static str, String)> {
        vec![
            ("course", self.course.clone()),
            ("length_m", format!("{:.1}", self.length_m)),
            ("turns", self.turns.len().to_string()),
            ("straight_weight", format!("{:.4}", self.straight_weight)),
        ]
    }
    fn rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        (
            vec!["bin", "length_m", "weight"],
            self.bins
                .iter()
                .map(|b| {
                    vec![
                        b.label.clone(),
                        format!("{:.1}", b.length_m),
                        format!("{:.4}", b.weight),
                    ]
                })
                .collect(),
        )
    }
}
