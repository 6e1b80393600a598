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

fn main() {
    divan::main();
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ackertrack-bench-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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
    let (tracks, data, pipes) = (
        base.join("tracks"),
        base.join("data"),
        base.join("pipelines"),
    );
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
    std::fs::create_dir_all(data.join("vehicles")).unwrap();
    std::fs::create_dir_all(data.join("tires")).unwrap();
    std::fs::copy(
        root().join("data/tires/michelin-45-75r16.toml"),
        data.join("tires/michelin-45-75r16.toml"),
    )
    .unwrap();
    let psu = std::fs::read_to_string(root().join("data/vehicles/psu-2010.toml")).unwrap();
    std::fs::write(data.join("vehicles/psu-2010.toml"), &psu).unwrap();
    let wide = psu
        .replace("name = \"Penn State 2010\"", "name = \"Wide variant\"")
        .replace("track_m = 0.6255", "track_m = 0.70")
        .replace("wheelbase_m = 1.6", "wheelbase_m = 1.5");
    std::fs::write(data.join("vehicles/wide.toml"), wide).unwrap();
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
