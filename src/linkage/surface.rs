//! The design space: an objective over a grid of (R3, AA) (the paper's Figs. 6 and 9)
//! and its valley, the best AA for each R3 with a linear fit (Fig. 7).

use super::{radius_for_outside_m, Chassis, Linkage};
use rayon::prelude::*;

/// An objective over linkages: lower is better, `None` for a design that does not qualify.
pub type Objective<'a> = dyn Fn(&Linkage) -> Option<f64> + Sync + 'a;

/// One grid cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceCell {
    /// Tie-rod length, metres.
    pub r3_m: f64,
    /// Ackermann angle, radians.
    pub aa_rad: f64,
    /// Arm length from Eq. 3; `None` when the cell is not a buildable linkage.
    pub r2_m: Option<f64>,
    /// The objective; `None` when the linkage cannot be built or does not qualify.
    pub value: Option<f64>,
    /// Turn radius at lock, turn centre to rear-axle centre, metres.
    pub lock_radius_m: Option<f64>,
}

/// One point of the valley: the best cell of a row of equal R3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValleyPoint {
    /// Tie-rod length, metres.
    pub r3_m: f64,
    /// Best Ackermann angle at that R3, radians.
    pub aa_rad: f64,
    /// The objective there.
    pub value: f64,
}

/// An objective evaluated on every (R3, AA) of a grid, rows of equal R3.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// The cells, `r3` major: cell `(i, j)` is at `i * aa_count + j`.
    pub cells: Vec<SurfaceCell>,
    /// Number of AA values per row.
    pub aa_count: usize,
}

/// Evaluates `objective` on the grid `r3_values × aa_values`, rows in parallel.
pub fn surface(
    chassis: &Chassis,
    r3_values: &[f64],
    aa_values: &[f64],
    objective: &Objective,
) -> Surface {
    let cells = r3_values
        .par_iter()
        .flat_map_iter(|&r3_m| {
            aa_values.iter().map(move |&aa_rad| {
                match Linkage::from_tie_rod(chassis.track_m(), r3_m, aa_rad) {
                    Ok(l) => SurfaceCell {
                        r3_m,
                        aa_rad,
                        r2_m: Some(l.r2_m()),
                        value: objective(&l),
                        lock_radius_m: Some(radius_for_outside_m(chassis, l.lock_outside_rad())),
                    },
                    Err(_) => SurfaceCell {
                        r3_m,
                        aa_rad,
                        r2_m: None,
                        value: None,
                        lock_radius_m: None,
                    },
                }
            })
        })
        .collect();
    Surface {
        cells,
        aa_count: aa_values.len(),
    }
}

impl Surface {
    /// The cell with the lowest value.
    pub fn best(&self) -> Option<&SurfaceCell> {
        self.cells
            .iter()
            .filter(|c| c.value.is_some())
            .min_by(|a, b| {
                a.value
                    .partial_cmp(&b.value)
                    .expect("objective values are not NaN")
            })
    }

    /// For each row of equal R3 with any valued cell, its best cell (Fig. 7).
    pub fn valley(&self) -> Vec<ValleyPoint> {
        self.cells
            .chunks(self.aa_count.max(1))
            .filter_map(|row| {
                let best = row.iter().filter(|c| c.value.is_some()).min_by(|a, b| {
                    a.value
                        .partial_cmp(&b.value)
                        .expect("objective values are not NaN")
                })?;
                Some(ValleyPoint {
                    r3_m: best.r3_m,
                    aa_rad: best.aa_rad,
                    value: best.value?,
                })
            })
            .collect()
    }
}

/// Least-squares line `AA = slope·R3 + intercept` through the valley (Fig. 7), in
/// radians per metre and radians. `None` with fewer than two distinct R3 values.
pub fn valley_fit(valley: &[ValleyPoint]) -> Option<(f64, f64)> {
    let n = valley.len() as f64;
    let mx = valley.iter().map(|p| p.r3_m).sum::<f64>() / n;
    let my = valley.iter().map(|p| p.aa_rad).sum::<f64>() / n;
    let sxx: f64 = valley.iter().map(|p| (p.r3_m - mx).powi(2)).sum();
    let sxy: f64 = valley.iter().map(|p| (p.r3_m - mx) * (p.aa_rad - my)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

/// `n` evenly spaced values from `lo` to `hi` inclusive (`lo` alone when `n == 1`).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valley_and_fit_of_a_known_bowl() {
        // A bowl whose floor is the line AA = 0.1·R3 + 0.05.
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        let f = |l: &Linkage| Some((l.aa_rad() - (0.1 * l.r3_m() + 0.05)).powi(2));
        let r3 = linspace(0.2, 0.6, 5);
        let aa = linspace(0.01, 0.2, 1901);
        let s = surface(&ch, &r3, &aa, &f);
        let v = s.valley();
        assert_eq!(v.len(), 5);
        let (slope, intercept) = valley_fit(&v).unwrap();
        assert!((slope - 0.1).abs() < 1e-3 && (intercept - 0.05).abs() < 1e-3);
    }

    #[test]
    fn unbuildable_cells_have_no_value() {
        let ch = Chassis::new(0.6255, 1.6).unwrap();
        let s = surface(&ch, &[0.7], &[0.2], &|_| Some(1.0));
        assert_eq!(s.cells[0].value, None);
        assert!(s.best().is_none());
    }
}
