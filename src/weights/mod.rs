//! Turn weights: the share of a lap driven at each turn radius (the paper's Fig. 8).
//!
//! A weight is a turn's length over the lap's length; straights carry weight but no
//! steering error. Rows arrive as `(radius_m, length_m)` with `None` for a straight.

use crate::fit::{Direction, FittedCourse, SegmentKind};

/// One turn (or class of turns) and its share of the lap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurnWeight {
    /// Turn radius, turn centre to rear-axle centre, metres.
    pub radius_m: f64,
    /// Standard error of the radius when it was fitted to a trace, metres.
    pub radius_se_m: Option<f64>,
    /// Distance driven at this radius per lap, metres.
    pub length_m: f64,
    /// `length_m / total length`.
    pub weight: f64,
    /// Which way the course turns there, when known; a turn of unknown direction is
    /// driven half left, half right (it matters only to a linkage built asymmetric).
    pub direction: Option<Direction>,
}

/// Distance-by-radius weights of a course. Weights of turns and straights sum to 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    turns: Vec<TurnWeight>,
    straight_length_m: f64,
    total_length_m: f64,
    /// The same course's weights from each refit of its trace, when it was refitted
    /// (their own `replicates` are empty).
    replicates: Vec<Weights>,
    /// Per turn, whether it is one of the arcs of a turn fitted as several (their radii
    /// trade against each other); empty when not known.
    split: Vec<bool>,
}

/// Pieces a clothoid transition is weighted as (see [`Weights::from_fit`]).
pub const TRANSITION_PIECES: usize = 4;

/// Default histogram edges for Eco-marathon courses, metres: tight street corners to
/// sweeping bends, the rest open-ended.
pub const DEFAULT_BIN_EDGES_M: [f64; 10] = [
    0.0,
    10.0,
    15.0,
    20.0,
    30.0,
    45.0,
    70.0,
    100.0,
    150.0,
    f64::INFINITY,
];

/// One bar of the histogram.
#[derive(Clone, Debug, PartialEq)]
pub struct Bin {
    /// `lo-hi m`.
    pub label: String,
    /// Lower edge, inclusive.
    pub radius_lo_m: f64,
    /// Upper edge, exclusive.
    pub radius_hi_m: f64,
    /// Distance driven at radii in the bin per lap, metres.
    pub length_m: f64,
    /// Its share of the lap.
    pub weight: f64,
}

/// A weights table that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WeightsError {
    /// A row's length is negative, zero-total or not a number.
    #[error("row {row}: length_m {length_m} must be a finite number >= 0")]
    Length {
        /// 1-based row number (data rows, after any header).
        row: usize,
        /// The rejected length.
        length_m: f64,
    },
    /// A row's radius is not a positive number.
    #[error("row {row}: radius_m {radius_m} must be a finite number > 0 (leave it empty for a straight)")]
    Radius {
        /// 1-based row number.
        row: usize,
        /// The rejected radius.
        radius_m: f64,
    },
    /// A row's radius standard error is negative or not a number.
    #[error("row {row}: radius_se_m {radius_se_m} must be a finite number >= 0 (or empty)")]
    RadiusSe {
        /// 1-based row number.
        row: usize,
        /// The rejected standard error.
        radius_se_m: f64,
    },
    /// Nothing to weight.
    #[error("the rows add up to no distance at all")]
    Empty,
    /// A CSV row could not be read.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number in the file.
        line: u64,
        /// What went wrong.
        message: String,
    },
}

impl Weights {
    /// Weights from `(radius_m, length_m)` rows, `None` radius for a straight.
    pub fn from_rows(
        rows: impl IntoIterator<Item = (Option<f64>, f64)>,
    ) -> Result<Self, WeightsError> {
        let mut turns = Vec::new();
        let mut straight_length_m = 0.0;
        for (i, (radius, length_m)) in rows.into_iter().enumerate() {
            let row = i + 1;
            if !(length_m.is_finite() && length_m >= 0.0) {
                return Err(WeightsError::Length { row, length_m });
            }
            match radius {
                None => straight_length_m += length_m,
                Some(radius_m) if radius_m.is_finite() && radius_m > 0.0 => {
                    turns.push(TurnWeight {
                        radius_m,
                        radius_se_m: None,
                        length_m,
                        weight: 0.0,
                        direction: None,
                    })
                }
                Some(radius_m) => return Err(WeightsError::Radius { row, radius_m }),
            }
        }
        let total_length_m = straight_length_m + turns.iter().map(|t| t.length_m).sum::<f64>();
        if !(total_length_m > 0.0) {
            return Err(WeightsError::Empty);
        }
        for t in &mut turns {
            t.weight = t.length_m / total_length_m;
        }
        Ok(Self {
            turns,
            straight_length_m,
            total_length_m,
            replicates: Vec::new(),
            split: Vec::new(),
        })
    }

    /// Parses the CSV layout `radius_m,length_m` (header required; an empty
    /// `radius_m` is a straight), with an optional `radius_se_m` column (what
    /// `weights --out FILE.csv` writes).
    pub fn from_csv(text: &str) -> Result<Self, WeightsError> {
        #[derive(serde::Deserialize)]
        struct Row {
            radius_m: Option<f64>,
            length_m: f64,
            #[serde(default)]
            radius_se_m: Option<f64>,
        }
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let csv_error = |e: csv::Error| WeightsError::Csv {
            line: e.position().map_or(1, |p| p.line()),
            message: match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err.to_string(),
                _ => e.to_string(),
            },
        };
        let headers = reader.headers().map_err(csv_error)?.clone();
        for needed in ["radius_m", "length_m"] {
            if !headers.iter().any(|h| h == needed) {
                return Err(WeightsError::Csv {
                    line: 1,
                    message: format!(
                        "header must name the columns radius_m,length_m (no `{needed}` in `{}`)",
                        headers.iter().collect::<Vec<_>>().join(",")
                    ),
                });
            }
        }
        let rows = reader
            .deserialize::<Row>()
            .collect::<Result<Vec<_>, _>>()
            .map_err(csv_error)?;
        let w = Self::from_rows(rows.iter().map(|r| (r.radius_m, r.length_m)))?;
        w.with_row_radius_se(rows.iter().map(|r| (r.radius_m, r.radius_se_m)))
    }

    /// The same weights with the standard errors of `rows` (`(radius_m, radius_se_m)` in
    /// the order [`Weights::from_rows`] took them, straights included), each checked.
    pub fn with_row_radius_se(
        self,
        rows: impl IntoIterator<Item = (Option<f64>, Option<f64>)>,
    ) -> Result<Self, WeightsError> {
        let mut ses = Vec::new();
        for (i, (radius, se)) in rows.into_iter().enumerate() {
            if let Some(radius_se_m) = se.filter(|s| !(s.is_finite() && *s >= 0.0)) {
                return Err(WeightsError::RadiusSe {
                    row: i + 1,
                    radius_se_m,
                });
            }
            if radius.is_some() {
                ses.push(se);
            }
        }
        Ok(self.with_radius_se(ses))
    }

    /// Weights of a fitted course: one turn per arc, with its radius's standard error;
    /// a clothoid transition (curvature going linearly from 0 to 1/R) as
    /// [`TRANSITION_PIECES`] equal pieces at the curvature of their middles; straights as
    /// straight distance. The course's refits give the replicates, weighted alike (without
    /// standard errors).
    pub fn from_fit(course: &FittedCourse) -> Result<Self, WeightsError> {
        let mut rows = Vec::new();
        let mut ses = Vec::new();
        let mut split = Vec::new();
        let mut directions = Vec::new();
        // Arcs that meet another arc of the same direction, with nothing but zero-length
        // segments between (round the lap's cut too): the arcs of one turn fitted as
        // several.
        let segs = &course.segments;
        let kept: Vec<usize> = (0..segs.len())
            .filter(|&i| segs[i].length_m > 1e-9)
            .collect();
        let mut in_split = vec![false; segs.len()];
        let wrap = course.closed && kept.len() > 2;
        for (j, &a) in kept.iter().enumerate() {
            let Some(&b) = kept.get(j + 1).or(wrap.then_some(&kept[0])) else {
                continue;
            };
            let (x, y) = (&segs[a], &segs[b]);
            if (x.kind, y.kind) == (SegmentKind::Arc, SegmentKind::Arc)
                && x.direction == y.direction
            {
                (in_split[a], in_split[b]) = (true, true);
            }
        }
        for (s, &in_split) in segs.iter().zip(&in_split) {
            match (s.kind, s.radius_m) {
                (SegmentKind::Arc, Some(r)) => {
                    rows.push((Some(r), s.length_m));
                    ses.push(s.radius_se_m);
                    split.push(in_split);
                    directions.push(Some(s.direction));
                }
                (SegmentKind::Transition, Some(r)) => {
                    let n = TRANSITION_PIECES as f64;
                    for i in 0..TRANSITION_PIECES {
                        rows.push((Some(r * n / (i as f64 + 0.5)), s.length_m / n));
                        ses.push(None);
                        split.push(false);
                        directions.push(Some(s.direction));
                    }
                }
                _ => rows.push((None, s.length_m)),
            }
        }
        // Only their radii and lengths are used (and stored).
        let replicates = course
            .replicates
            .iter()
            .map(|r| {
                Ok(Self::from_fit(r)?
                    .with_radius_se(std::iter::repeat(None))
                    .with_directions(std::iter::repeat(None))
                    .with_split(Vec::new()))
            })
            .collect::<Result<_, WeightsError>>()?;
        Ok(Self::from_rows(rows)?
            .with_radius_se(ses)
            .with_directions(directions)
            .with_replicates(replicates)
            .with_split(split))
    }

    /// The same weights with each turn's direction (in turn order).
    pub fn with_directions(
        mut self,
        directions: impl IntoIterator<Item = Option<Direction>>,
    ) -> Self {
        for (t, d) in self.turns.iter_mut().zip(directions) {
            t.direction = d;
        }
        self
    }

    /// The same weights with each turn marked as one of the arcs of a turn fitted as
    /// several, or not (in turn order).
    pub fn with_split(mut self, split: Vec<bool>) -> Self {
        self.split = split;
        self
    }

    /// Whether turn `i` is one of the arcs of a turn fitted as several (false when not
    /// known).
    pub fn in_split_turn(&self, i: usize) -> bool {
        self.split.get(i).copied().unwrap_or(false)
    }

    /// [`Weights::in_split_turn`] for every turn, when known (empty otherwise).
    pub fn split_turns(&self) -> &[bool] {
        &self.split
    }

    /// The same weights with `replicates` as their refits' weights.
    pub fn with_replicates(mut self, replicates: Vec<Weights>) -> Self {
        self.replicates = replicates;
        self
    }

    /// The weights of the refits behind the mileage interval
    /// ([`crate::fit::FittedCourse::replicates`]); empty when the trace was not refitted,
    /// or the weights were not fitted.
    pub fn replicates(&self) -> &[Weights] {
        &self.replicates
    }

    /// Rows as [`Weights::from_rows`] takes them: the turns in order, then one for the
    /// straights.
    pub fn rows(&self) -> Vec<(Option<f64>, f64)> {
        self.turns
            .iter()
            .map(|t| (Some(t.radius_m), t.length_m))
            .chain([(None, self.straight_length_m)])
            .collect()
    }

    /// The same weights with the turns' radius standard errors, in turn order.
    pub fn with_radius_se(mut self, ses: impl IntoIterator<Item = Option<f64>>) -> Self {
        for (t, se) in self.turns.iter_mut().zip(ses) {
            t.radius_se_m = se;
        }
        self
    }

    /// The same course with every turn's radius replaced, each turn keeping its heading
    /// change (for propagating uncertainty): a turn's length scales with its radius, and
    /// the distance it gains or loses is driven straight. Should the turns outgrow the
    /// lap, the lap grows with them.
    pub fn with_radii(&self, radii_m: &[f64]) -> Self {
        let mut w = Self {
            turns: self.turns.clone(),
            replicates: Vec::new(),
            split: self.split.clone(),
            ..*self
        };
        for (t, &r) in w.turns.iter_mut().zip(radii_m) {
            t.length_m *= r / t.radius_m;
            t.radius_m = r;
        }
        let turns_m: f64 = w.turns.iter().map(|t| t.length_m).sum();
        w.straight_length_m = (self.total_length_m - turns_m).max(0.0);
        w.total_length_m = turns_m + w.straight_length_m;
        for t in &mut w.turns {
            t.weight = t.length_m / w.total_length_m;
        }
        w
    }

    /// The distance-by-radius histogram over `edges_m` (ascending; the last bin is open
    /// above when the last edge is infinite).
    pub fn histogram(&self, edges_m: &[f64]) -> Vec<Bin> {
        edges_m
            .windows(2)
            .map(|e| {
                let (lo, hi) = (e[0], e[1]);
                // Folded from +0 (an empty `sum` of f64 is -0, which prints "-0.0").
                let length_m = self
                    .turns
                    .iter()
                    .filter(|t| t.radius_m >= lo && t.radius_m < hi)
                    .fold(0.0, |acc, t| acc + t.length_m);
                Bin {
                    label: if hi.is_finite() {
                        format!("{lo}-{hi} m")
                    } else {
                        format!(">= {lo} m")
                    },
                    radius_lo_m: lo,
                    radius_hi_m: hi,
                    length_m,
                    weight: length_m / self.total_length_m,
                }
            })
            .collect()
    }

    /// The turns, in input order.
    pub fn turns(&self) -> &[TurnWeight] {
        &self.turns
    }
    /// Share of the lap driven straight.
    pub fn straight_weight(&self) -> f64 {
        self.straight_length_m / self.total_length_m
    }
    /// Distance driven straight in one lap, metres.
    pub fn straight_length_m(&self) -> f64 {
        self.straight_length_m
    }
    /// Length of one lap, metres.
    pub fn total_length_m(&self) -> f64 {
        self.total_length_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csvs_standard_errors_are_read_and_checked() {
        let w =
            Weights::from_csv("radius_m,length_m,radius_se_m\n10,30,1.5\n,60,\n50,10,\n").unwrap();
        let ses: Vec<Option<f64>> = w.turns().iter().map(|t| t.radius_se_m).collect();
        assert_eq!(ses, [Some(1.5), None]);
        for bad in ["-1", "NaN", "inf"] {
            let text = format!("radius_m,length_m,radius_se_m\n10,30,\n,60,\n50,10,{bad}\n");
            let e = Weights::from_csv(&text).unwrap_err().to_string();
            assert!(e.starts_with("row 3: radius_se_m"), "{e}");
        }
    }

    #[test]
    fn weights_sum_to_one() {
        let w = Weights::from_csv("radius_m,length_m\n10,30\n,60\n50, 10\n").unwrap();
        let sum: f64 = w.turns().iter().map(|t| t.weight).sum::<f64>() + w.straight_weight();
        assert!((sum - 1.0).abs() < 1e-15);
        assert_eq!(w.turns().len(), 2);
        assert!((w.straight_weight() - 0.6).abs() < 1e-15);
        assert_eq!(w.total_length_m(), 100.0);
    }

    #[test]
    fn an_empty_bin_holds_plus_zero() {
        let w = Weights::from_csv("radius_m,length_m\n10,30\n,60\n50,10\n").unwrap();
        let bins = w.histogram(&[0.0, 5.0, 20.0, f64::INFINITY]);
        let lengths: Vec<f64> = bins.iter().map(|b| b.length_m).collect();
        assert_eq!(lengths, [0.0, 30.0, 10.0]);
        assert!(bins[0].length_m.is_sign_positive() && bins[0].weight.is_sign_positive());
        assert_eq!(format!("{:.1}", bins[0].length_m), "0.0");
    }

    #[test]
    fn a_redrawn_radius_keeps_its_turn() {
        // 30 m at 10 m (3 rad) and 10 m at 50 m in a 100 m lap.
        let w = Weights::from_csv("radius_m,length_m\n10,30\n,60\n50,10\n").unwrap();
        let v = w.with_radii(&[5.0, 100.0]);
        let t = v.turns();
        assert_eq!((t[0].radius_m, t[0].length_m), (5.0, 15.0));
        assert_eq!((t[1].radius_m, t[1].length_m), (100.0, 20.0));
        // The lap keeps its length; the straights take up the difference.
        assert_eq!(v.total_length_m(), 100.0);
        assert!((v.straight_weight() - 0.65).abs() < 1e-15);
        let sum: f64 = t.iter().map(|t| t.weight).sum::<f64>() + v.straight_weight();
        assert!((sum - 1.0).abs() < 1e-15);
        // Turns that outgrow the lap make it longer, with no straight left.
        let v = w.with_radii(&[40.0, 50.0]);
        assert_eq!(v.total_length_m(), 130.0);
        assert_eq!(v.straight_weight(), 0.0);
    }

    #[test]
    fn bad_rows_name_their_line() {
        let e = Weights::from_csv("radius_m,length_m\n10,30\nabc,4\n").unwrap_err();
        assert!(matches!(e, WeightsError::Csv { line: 3, .. }), "{e}");
        let e = Weights::from_csv("radius,length\n10,30\n").unwrap_err();
        assert!(e.to_string().contains("radius_m"), "{e}");
        let e = Weights::from_csv("radius_m,length_m\n-3,30\n").unwrap_err();
        assert_eq!(
            e,
            WeightsError::Radius {
                row: 1,
                radius_m: -3.0
            }
        );
        assert_eq!(
            Weights::from_csv("radius_m,length_m\n").unwrap_err(),
            WeightsError::Empty
        );
    }
}
