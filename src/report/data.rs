//! What the figures show, computed from the pipeline's results (pure: no drawing, no disk).

use crate::course::Course;
use crate::design::{common_sweep, objective, ObjectiveKind};
use crate::fit::{FittedCourse, SegmentKind};
use crate::linkage::{linspace, surface, valley_fit, Linkage, Sweep};
use crate::mileage::{mileage_loss, LossModel};
use crate::vehicle::Vehicle;
use crate::weights::Weights;

/// A fitted arc on the map.
#[derive(Clone, Debug)]
pub struct MapArc {
    /// The arc as points, metres.
    pub points: Vec<(f64, f64)>,
    /// Its radius, metres.
    pub radius_m: f64,
    /// `R 25 m · 40 m`.
    pub label: String,
    /// Where the label goes.
    pub label_at: (f64, f64),
}

/// The course map.
#[derive(Clone, Debug)]
pub struct MapData {
    /// Title.
    pub title: String,
    /// Traced vertices, metres.
    pub trace: Vec<(f64, f64)>,
    /// Fitted straights, as polylines.
    pub straights: Vec<Vec<(f64, f64)>>,
    /// Fitted arcs.
    pub arcs: Vec<MapArc>,
    /// (x0, x1, y0, y1), metres.
    pub extent: (f64, f64, f64, f64),
    /// A round length for the scale bar, metres.
    pub scale_bar_m: f64,
}

/// A round number (1, 2 or 5 × 10ⁿ) near `v`.
fn round_length(v: f64) -> f64 {
    let p = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .min_by(|a, b| (a - v).abs().total_cmp(&(b - v).abs()))
        .expect("non-empty")
}

/// The map of a fitted course.
pub fn map_data(title: &str, course: &Course, fitted: &FittedCourse) -> MapData {
    let trace: Vec<(f64, f64)> = course.points.iter().map(|p| (p[0], p[1])).collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in &trace {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let pad = 0.06 * (x1 - x0).max(y1 - y0).max(1.0);
    let extent = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let along = |a: f64, b: f64| -> Vec<(f64, f64)> {
        let n = 24;
        (0..=n)
            .map(|k| {
                let p = course.point_at(a + (b - a) * k as f64 / n as f64);
                (p[0], p[1])
            })
            .collect()
    };
    let mut straights = Vec::new();
    let mut arcs = Vec::new();
    for s in &fitted.segments {
        match (s.kind, s.radius_m, s.centre) {
            (SegmentKind::Arc, Some(r), Some(c)) => {
                let p0 = course.point_at(s.start_m);
                let a0 = (p0[1] - c[1]).atan2(p0[0] - c[0]);
                let n = ((s.turn_rad.abs().to_degrees() / 3.0).ceil() as usize).max(4);
                let points: Vec<(f64, f64)> = (0..=n)
                    .map(|k| {
                        let a = a0 + s.turn_rad * k as f64 / n as f64;
                        (c[0] + r * a.cos(), c[1] + r * a.sin())
                    })
                    .collect();
                let mid = points[n / 2];
                // Labels sit outside the arc, away from its centre.
                let (ux, uy) = (mid.0 - c[0], mid.1 - c[1]);
                let norm = ux.hypot(uy).max(1e-9);
                let off = 0.03 * (extent.1 - extent.0);
                arcs.push(MapArc {
                    points,
                    radius_m: r,
                    label: format!("R{:.0} m · {:.0} m", r, s.length_m),
                    label_at: (mid.0 + off * ux / norm, mid.1 + off * uy / norm),
                });
            }
            _ => straights.push(along(s.start_m, s.end_m)),
        }
    }
    MapData {
        title: title.to_string(),
        trace,
        straights,
        arcs,
        extent,
        scale_bar_m: round_length(0.2 * (extent.1 - extent.0)),
    }
}

/// A surface over (R3, AA) for one figure.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Title.
    pub title: String,
    /// Unit of the values.
    pub unit: String,
    /// Tie-rod lengths, metres.
    pub r3_m: Vec<f64>,
    /// Ackermann angles, degrees.
    pub aa_deg: Vec<f64>,
    /// Values, R3-major (edge units); `None` where the design cannot be built or evaluated.
    pub values: Vec<Option<f64>>,
    /// Best AA per R3, (m, deg).
    pub valley: Vec<(f64, f64)>,
    /// AA = intercept + slope·R3 fitted to the valley, (deg/m, deg).
    pub valley_fit: Option<(f64, f64)>,
}

/// One linkage's Fig. 5 curve.
#[derive(Clone, Debug)]
pub struct AngleSeries {
    /// `optimum` or `current`.
    pub label: String,
    /// (turn radius m, four-bar inside angle deg, ideal inside angle deg).
    pub points: Vec<(f64, f64, f64)>,
}

/// Everything a venue × vehicle's figures show.
#[derive(Clone, Debug)]
pub struct PairData {
    /// Venue.
    pub venue: String,
    /// Vehicle.
    pub vehicle: String,
    /// Histogram bins (label, weight), the straights last.
    pub bins: Vec<(String, f64)>,
    /// Fig. 5.
    pub angles: Vec<AngleSeries>,
    /// The optimum (R3 m, AA deg).
    pub optimum: (f64, f64),
    /// The current linkage, if known.
    pub current: Option<(f64, f64)>,
    /// Near-optimal ranges (R3 m, AA deg), when the search ran along R3.
    pub near: Option<((f64, f64), (f64, f64))>,
    /// Figs. 6/7, 9, 10.
    pub grids: Vec<(String, Grid)>,
    /// (tie-rod error mm, MPG lost).
    pub sens_r3: Vec<(f64, f64)>,
    /// (AA error deg, MPG lost).
    pub sens_aa: Vec<(f64, f64)>,
}

/// Everything the inputs of a pair's figures.
pub struct PairInputs<'a> {
    /// Venue.
    pub venue: &'a str,
    /// Vehicle.
    pub vehicle: &'a Vehicle,
    /// Weights.
    pub weights: &'a Weights,
    /// Bin edges, metres.
    pub bins_m: &'a [f64],
    /// The optimum.
    pub optimum: Linkage,
    /// Near-optimal ranges (R3 m, AA deg), when the search ran along R3.
    pub near: Option<((f64, f64), (f64, f64))>,
    /// Loss model.
    pub model: LossModel,
    /// Grid points per axis of the surfaces.
    pub grid: usize,
}

fn angle_series(v: &Vehicle, l: &Linkage, label: &str) -> AngleSeries {
    let sweep = Sweep {
        start_rad: 0.3f64.to_radians(),
        end_rad: None,
        points: 300,
    };
    let points = sweep
        .poses(&v.chassis, l)
        .unwrap_or_default()
        .into_iter()
        .filter(|p| p.radius_m.is_finite() && p.radius_m >= 4.0 && p.radius_m <= 250.0)
        .map(|p| {
            (
                p.radius_m,
                p.inside_rad.to_degrees(),
                p.ideal_inside_rad.to_degrees(),
            )
        })
        .collect();
    AngleSeries {
        label: format!(
            "{label} (R3 {:.3} m, AA {:.2}°)",
            l.r3_m(),
            l.aa_rad().to_degrees()
        ),
        points,
    }
}

/// The figures' data for one venue × vehicle.
pub fn pair_data(p: &PairInputs) -> PairData {
    let v = p.vehicle;
    let ch = v.chassis;
    let mut bins: Vec<(String, f64)> = p
        .weights
        .histogram(p.bins_m)
        .into_iter()
        .map(|b| (b.label, b.weight))
        .collect();
    bins.push(("straight".into(), p.weights.straight_weight()));
    let mut angles = vec![angle_series(v, &p.optimum, "optimum")];
    if let Some(c) = v.current_linkage {
        angles.push(angle_series(v, &c, "current"));
    }
    let t = ch.track_m();
    let r3 = linspace(0.10 * t, 0.99 * t, p.grid);
    let aa = linspace(1f64.to_radians(), 45f64.to_radians(), p.grid);
    let sweep = common_sweep(v);
    let grid = |kind: ObjectiveKind, title: &str, unit: &str| {
        let f = objective(v, kind, sweep, Some(p.weights), p.model);
        let s = surface(&ch, &r3, &aa, &*f);
        let valley = s.valley();
        Grid {
            title: title.to_string(),
            unit: unit.to_string(),
            r3_m: r3.clone(),
            aa_deg: aa.iter().map(|a| a.to_degrees()).collect(),
            values: s
                .cells
                .iter()
                .map(|c| c.value.map(|x| kind.to_edge(x)))
                .collect(),
            valley: valley
                .iter()
                .map(|q| (q.r3_m, q.aa_rad.to_degrees()))
                .collect(),
            valley_fit: valley_fit(&valley).map(|(s, i)| (s.to_degrees(), i.to_degrees())),
        }
    };
    let grids = vec![
        (
            "area".to_string(),
            grid(
                ObjectiveKind::Area,
                "A_total over the design space (Figs. 6, 7)",
                "deg·m",
            ),
        ),
        (
            "track".to_string(),
            grid(
                ObjectiveKind::Track,
                &format!("Track-weighted error E_total, {} (Fig. 9)", p.venue),
                "deg",
            ),
        ),
        (
            "mileage".to_string(),
            grid(
                ObjectiveKind::Mileage,
                &format!("Mileage lost, {} (Fig. 10)", p.venue),
                "MPG",
            ),
        ),
    ];
    // Sensitivity: R3 ± 5 mm with AA held, AA ± 1° with R3 held.
    let energy = v.energy();
    let loss = |l: Option<Linkage>| {
        l.and_then(|l| mileage_loss(&ch, &l, p.weights, &energy, p.model).ok())
            .map(|m| m.mpg_lost)
    };
    let (r3o, aao, layout) = (p.optimum.r3_m(), p.optimum.aa_rad(), p.optimum.layout());
    let sens_r3 = linspace(-5.0, 5.0, 41)
        .into_iter()
        .filter_map(|mm| {
            loss(Linkage::from_tie_rod_in(layout, t, r3o + mm / 1000.0, aao).ok()).map(|y| (mm, y))
        })
        .collect();
    let sens_aa = linspace(-1.0, 1.0, 41)
        .into_iter()
        .filter_map(|d| {
            loss(Linkage::from_tie_rod_in(layout, t, r3o, aao + d.to_radians()).ok())
                .map(|y| (d, y))
        })
        .collect();
    PairData {
        venue: p.venue.to_string(),
        vehicle: v.name.clone(),
        bins,
        angles,
        optimum: (r3o, aao.to_degrees()),
        current: v
            .current_linkage
            .map(|c| (c.r3_m(), c.aa_rad().to_degrees())),
        near: p.near,
        grids,
        sens_r3,
        sens_aa,
    }
}

/// One pose of the plan view: each front wheel's angle (positive to the left) and where
/// the arm tips are, metres in the car's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanPose {
    /// Left and right wheel angles, radians.
    pub wheel_rad: [f64; 2],
    /// Left and right arm tips.
    pub tips_m: [[f64; 2]; 2],
}

/// The to-scale plan view of a linkage on its car: straight ahead and at lock in a left
/// turn, with where the rear axle centre is.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanData {
    /// Title.
    pub title: String,
    /// One line of dimensions.
    pub dimensions: String,
    /// Track (kingpin to kingpin), metres.
    pub track_m: f64,
    /// Wheelbase, metres (the rear axle centre is at `(0, −WB)`).
    pub wheelbase_m: f64,
    /// Kingpins.
    pub kingpins_m: [[f64; 2]; 2],
    /// Straight ahead.
    pub straight: PlanPose,
    /// At lock, turning left.
    pub lock: PlanPose,
}

/// The plan view of `linkage` on `vehicle`'s chassis.
pub fn plan_data(title: &str, vehicle: &Vehicle, linkage: &Linkage) -> PlanData {
    use crate::linkage::Pickups;
    let p = Pickups::of(linkage);
    let lock = linkage.lock_outside_rad();
    let inside = linkage.inside_rad(lock).unwrap_or(lock);
    let rot = |k: [f64; 2], t: [f64; 2], a: f64| {
        let (s, c) = a.sin_cos();
        let (x, y) = (t[0] - k[0], t[1] - k[1]);
        [k[0] + c * x - s * y, k[1] + s * x + c * y]
    };
    PlanData {
        title: title.to_string(),
        dimensions: format!(
            "tie rod {}: arms {:.1} mm at AA {:.2}°, tie rod {:.1} mm; lock {:.1}° outside, {:.1}° inside",
            linkage.layout().describe(),
            linkage.r2_m() * 1000.0,
            linkage.aa_rad().to_degrees(),
            linkage.r3_m() * 1000.0,
            lock.to_degrees(),
            inside.to_degrees()
        ),
        track_m: vehicle.chassis.track_m(),
        wheelbase_m: vehicle.chassis.wheelbase_m(),
        kingpins_m: p.kingpins_m,
        straight: PlanPose {
            wheel_rad: [0.0, 0.0],
            tips_m: p.tips_m,
        },
        lock: PlanPose {
            wheel_rad: [inside, lock],
            tips_m: [
                rot(p.kingpins_m[0], p.tips_m[0], inside),
                rot(p.kingpins_m[1], p.tips_m[1], lock),
            ],
        },
    }
}
