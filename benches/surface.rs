//! Design-space surface throughput: the A_total of every cell of a 400 × 400 (R3, AA)
//! grid, each swept over 500 outside-wheel angles — 80 million linkage evaluations.
//! Goal: at least 100 million evaluations per second on 2 cores.
//!
//! Run with `cargo bench --bench surface`; divan prints the time and items/s.

use ackertrack::linkage::{area_total, linspace, surface, Chassis, Linkage, Sweep};
use divan::counter::ItemsCount;

fn main() {
    divan::main();
}

const R3: usize = 400;
const AA: usize = 400;
const POINTS: usize = 500;

#[divan::bench(sample_count = 5, sample_size = 1)]
fn area_surface_400x400x500(bencher: divan::Bencher) {
    let chassis = Chassis::new(0.6255, 1.6).expect("valid chassis");
    let r3 = linspace(0.10, 0.62, R3);
    let aa: Vec<f64> = linspace(1.0, 45.0, AA)
        .into_iter()
        .map(f64::to_radians)
        .collect();
    let sweep = Sweep {
        points: POINTS,
        ..Sweep::default()
    };
    let objective = |l: &Linkage| area_total(&chassis, l, &sweep);
    bencher
        .counter(ItemsCount::new(R3 * AA * POINTS))
        .bench(|| surface(&chassis, &r3, &aa, &objective));
}

#[divan::bench(sample_count = 20, sample_size = 10)]
fn area_one_linkage_500(bencher: divan::Bencher) {
    let chassis = Chassis::new(0.6255, 1.6).expect("valid chassis");
    let l = Linkage::from_tie_rod(0.6255, 0.55, 11f64.to_radians()).expect("valid linkage");
    let sweep = Sweep {
        points: POINTS,
        ..Sweep::default()
    };
    bencher
        .counter(ItemsCount::new(POINTS))
        .bench(|| area_total(&chassis, divan::black_box(&l), &sweep));
}
