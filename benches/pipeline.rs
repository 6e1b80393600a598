//! The pipelines through the real binary (wall time, process start included):
//!
//! * `warm_rerun_bundled`: `ackertrack run` of every bundled pipeline with nothing
//!   changed. Goal: under 0.3 s in total.
//! * `batch_500_venues_2_vehicles`: a cold run (empty cache) of one batch pipeline over
//!   500 generated venues × 2 vehicles, with a season optimum per vehicle. Goal: under
//!   30 s on this machine (2 cores). Its report is off (`[report] enabled = false`): the
//!   figures of 1000 pairs are not what this measures.
//!
//! Run with `cargo bench --bench pipeline`.

use ackertrack::rng::Rng;
use ackertrack::synthetic::{random_pieces, to_geojson, trace};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{data_with_vehicles, psu_toml, root, scratch};

fn main() {
    divan::main();
}

fn run(cache: &Path, extra: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_ackertrack"))
        .arg("run")
        .args(extra)
        .arg("--cache-dir")
        .arg(cache)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn warm_rerun_bundled(bencher: divan::Bencher) {
    let cache = scratch("warm");
    run(&cache, &[]);
    bencher.bench(|| run(&cache, &[]));
}

/// 500 synthetic venues, two vehicles and a batch pipeline over all of them.
fn batch_fixture() -> (PathBuf, PathBuf, PathBuf) {
    let base = scratch("batch");
    let (tracks, pipes) = (base.join("tracks"), base.join("pipelines"));
    let mut rng = Rng::new(2026);
    for i in 0..500 {
        let dir = tracks.join(format!("venue-{i:03}"));
        std::fs::create_dir_all(&dir).unwrap();
        let syn = trace(random_pieces(&mut rng), 1.0, &mut rng);
        std::fs::write(dir.join("trace.geojson"), to_geojson(&syn)).unwrap();
        std::fs::write(
            dir.join("venue.toml"),
            format!(
                "name = \"venue-{i:03}\"\ntrace = \"trace.geojson\"\nsource = \"synthetic\"\nlicence = \"MIT\"\n"
            ),
        )
        .unwrap();
    }
    let psu = psu_toml();
    let wide = psu
        .replace("name = \"Penn State 2010\"", "name = \"Wide variant\"")
        .replace("track_m = 0.6255", "track_m = 0.70")
        .replace("wheelbase_m = 1.6", "wheelbase_m = 1.5");
    let data = data_with_vehicles("batch-data", &[("psu-2010", psu), ("wide", wide)]);
    std::fs::create_dir_all(&pipes).unwrap();
    std::fs::write(
        pipes.join("batch.toml"),
        "venues = [\"*\"]\nvehicles = [\"psu-2010\", \"wide\"]\n[season]\n[report]\nenabled = false\n",
    )
    .unwrap();
    (tracks, data, pipes)
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn batch_500_venues_2_vehicles(bencher: divan::Bencher) {
    let (tracks, data, pipes) = batch_fixture();
    let (t, d, p) = (
        tracks.to_str().unwrap().to_string(),
        data.to_str().unwrap().to_string(),
        pipes.to_str().unwrap().to_string(),
    );
    let mut n = 0;
    bencher.bench_local(|| {
        n += 1;
        let cache = scratch(&format!("batch-cache-{n}"));
        run(
            &cache,
            &["--tracks-dir", &t, "--data-dir", &d, "--pipelines-dir", &p],
        );
    });
}
