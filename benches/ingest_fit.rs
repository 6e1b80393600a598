//! Ingest + fit + weights of a dense GeoJSON trace (a logger's vertex every metre), from
//! the file's bytes to the turn weights. Goal: under 20 ms for 10 000 vertices, and time
//! growing linearly with the vertex count up to 1 000 000. At 4 000 vertices the fit
//! still refits the trace 32 times for its standard errors and 128 times as fitted for
//! the mileage interval (`BOOTSTRAP_MAX_VERTICES`), which the larger traces skip: that
//! size shows what the refits cost.
//!
//! Run with `cargo bench --bench ingest_fit`.

use ackertrack::course::{ingest, IngestOptions, TraceFormat};
use ackertrack::fit::{fit, FitOptions};
use ackertrack::rng::Rng;
use ackertrack::synthetic::{dense_trace, random_pieces, to_geojson};
use ackertrack::weights::Weights;
use divan::counter::ItemsCount;

fn main() {
    divan::main();
}

fn trace_bytes(n: usize) -> Vec<u8> {
    let mut rng = Rng::new(42);
    let pieces = random_pieces(&mut rng);
    to_geojson(&dense_trace(&pieces, n, 0.1, &mut rng)).into_bytes()
}

#[divan::bench(args = [4_000, 10_000, 100_000, 1_000_000], sample_count = 20, sample_size = 1)]
fn ingest_fit_weights(bencher: divan::Bencher, n: usize) {
    let bytes = trace_bytes(n);
    bencher.counter(ItemsCount::new(n)).bench(|| {
        let course = ingest(
            divan::black_box(&bytes),
            TraceFormat::GeoJson,
            &IngestOptions::default(),
        )
        .expect("the synthetic trace ingests");
        let fitted = fit(&course, &FitOptions::default());
        Weights::from_fit(&fitted).expect("weights")
    });
}
