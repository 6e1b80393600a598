//! One robust optimization of the bundled car on a bundled venue: both layouts searched
//! over the arm range for the least expected loss over the build errors, plus the
//! nominal optimum of each (what the `optimize` stage computes); and the assessment the
//! `mileage` stage adds (losses, interval, build-error percentiles, build sheet).
//!
//! Run with `cargo bench --bench design`; divan prints the time of each.

use ackertrack::design::{assess, recommend, DesignQuery};
use ackertrack::fit::{fit, FitOptions};
use ackertrack::pipeline::{load_course, load_vehicle, TraceOptions};
use ackertrack::vehicle::Vehicle;
use ackertrack::weights::Weights;
use std::path::Path;

fn main() {
    divan::main();
}

fn inputs(venue: &str) -> (Vehicle, Vec<(Weights, f64)>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let v = load_vehicle(&root.join("data"), "psu-2010").expect("the bundled vehicle loads");
    let options = TraceOptions {
        feature: None,
        reverse: false,
        format: None,
    };
    let c = load_course(&root.join("tracks"), venue, &options).expect("the bundled venue loads");
    let w = Weights::from_fit(&fit(&c.course, &FitOptions::default())).expect("weights");
    (v, vec![(w, 1.0)])
}

#[divan::bench(args = ["silesia-ring", "monaco"], sample_count = 5, sample_size = 1)]
fn robust_optimization(bencher: divan::Bencher, venue: &str) {
    let (v, events) = inputs(venue);
    let q = DesignQuery::new(&v, &events);
    assert!(q.robust(), "the bundled car has build tolerances");
    bencher.bench(|| recommend(divan::black_box(&q)).expect("a design"));
}

#[divan::bench(args = ["silesia-ring", "monaco"], sample_count = 5, sample_size = 1)]
fn assessment(bencher: divan::Bencher, venue: &str) {
    let (v, events) = inputs(venue);
    let q = DesignQuery::new(&v, &events);
    let r = recommend(&q).expect("a design");
    bencher.bench(|| {
        assess(divan::black_box(&q), &r, 1)
            .expect("courses")
            .expect("steers")
    });
}
