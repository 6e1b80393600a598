//! The steering model through the CLI: tire, sweep, surface, optimize, mileage.

use crate::common::*;
use polars::prelude::*;

const WEIGHTS: &str = "tests/fixtures/weights-demo.csv";

#[test]
fn tire_gives_the_papers_cornering_stiffness() {
    let v = json(&["tire", "--vehicle", "psu-2010"]);
    assert!(
        (f(&v, "cornering_stiffness_n_per_rad") - 5696.0).abs() < 1.0,
        "{v}"
    );
    assert!((f(&v, "normal_load_kn") - 117.02 * 9.81 / 3.0 / 1000.0).abs() < 1e-12);
    assert_eq!(f(&v, "pressure_bar"), 5.17);
    assert_eq!(v["in_validity_range"], true);
    let per_deg = f(&v, "cornering_stiffness_n_per_deg");
    assert!((per_deg.to_degrees() - f(&v, "cornering_stiffness_n_per_rad")).abs() < 1e-9);
}

#[test]
fn vehicle_by_path_and_table_and_csv_formats() {
    let out = run(&["tire", "--vehicle", "data/vehicles/psu-2010.toml"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("cornering_stiffness_n_per_rad  5695.7"));
    let out = run(&["tire", "--vehicle", "psu-2010", "--format", "csv"]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        text.starts_with("vehicle,tire,cornering_stiffness_n_per_deg"),
        "{text}"
    );
}

#[test]
fn sweep_runs_from_start_to_lock() {
    let v = json(&[
        "sweep",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.55",
        "--aa",
        "11",
        "--points",
        "50",
    ]);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 50);
    assert!((f(&points[0], "outside_deg") - 1.0).abs() < 1e-12);
    assert!((f(&points[49], "outside_deg") - f(&v, "lock_outside_deg")).abs() < 1e-12);
    // Eq. 3.
    let r2 = (0.6255 - 0.55) / (2.0 * 11f64.to_radians().sin());
    assert!((f(&v, "r2_m") - r2).abs() < 1e-12);
    for p in points {
        let err = f(p, "ideal_inside_deg") - f(p, "inside_deg");
        assert!((f(p, "error_deg") - err).abs() < 1e-9);
        assert!((f(p, "error_pct") - (err / f(p, "ideal_inside_deg")).abs() * 100.0).abs() < 1e-9);
        // Eq. 1: R = WB / tan δo − T/2.
        let r: f64 = 1.6 / f(p, "outside_deg").to_radians().tan() - 0.6255 / 2.0;
        assert!((f(p, "radius_m") - r).abs() < 1e-9 * r.abs().max(1.0));
    }
    // The same linkage given by its arm length.
    let by_r2 = json(&[
        "sweep",
        "--vehicle",
        "psu-2010",
        "--r2",
        &r2.to_string(),
        "--aa",
        "11",
        "--points",
        "50",
    ]);
    assert!((f(&by_r2, "r3_m") - 0.55).abs() < 1e-12);
}

#[test]
fn surface_writes_parquet_that_polars_reads() {
    let dir = scratch("surface");
    let out = dir.join("area.parquet");
    let v = json(&[
        "surface",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.3:0.6:7",
        "--aa",
        "5:25:21",
        "--out",
        out.to_str().unwrap(),
    ]);
    let df = ParquetReader::new(std::fs::File::open(&out).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), 7 * 21);
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(names, ["r3_m", "aa_deg", "r2_m", "value", "lock_radius_m"]);
    // The printed best cell is the minimum of the file's value column.
    let min = df.column("value").unwrap().f64().unwrap().min().unwrap();
    assert!((f(&v["best"], "value") - min).abs() < 1e-12);
    assert_eq!(v["valley"].as_array().unwrap().len(), 7);
    assert!(
        f(&v["fit"], "slope_deg_per_m") > 0.0,
        "the valley rises with R3: {v}"
    );
}

/// The bundled vehicle without its `[build]` table (a path to a copy in `dir`).
fn paper_car(dir: &std::path::Path) -> String {
    let text = std::fs::read_to_string(root().join("data/vehicles/psu-2010.toml")).unwrap();
    let cut = text
        .find("[build]")
        .expect("the bundled car has a [build] table");
    let text = text[..cut].replace(
        "tire = \"michelin-45-75r16\"",
        &format!(
            "tire = \"{}\"",
            root().join("data/tires/michelin-45-75r16.toml").display()
        ),
    );
    let path = dir.join("paper-car.toml");
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn optimize_beats_every_grid_cell_and_keeps_the_constraints() {
    let dir = scratch("optimize");
    let out = dir.join("s.parquet");
    let grid = json(&[
        "surface",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.07:0.61:28",
        "--aa",
        "1:45:45",
        "--out",
        out.to_str().unwrap(),
    ]);
    // The paper's search: the bundled car without its packaging range.
    let vehicle = paper_car(&dir);
    let opt = json(&["optimize", "--vehicle", &vehicle, "--objective", "area"]);
    assert!(
        f(&opt, "value") <= f(&grid["best"], "value") + 1e-12,
        "{opt} vs {grid}"
    );
    // The 8 m rule: the outer front wheel's radius WB / sin δo at lock is at most 8 m.
    assert!(1.6 / f(&opt, "lock_outside_deg").to_radians().sin() <= 8.0 + 1e-9);
    let near = &opt["near_optimal"];
    assert_eq!(near["axis"], "r3_m");
    let r3 = near["length_m"].as_array().unwrap();
    assert!(
        r3[0].as_f64().unwrap() <= f(&opt, "r3_m") && f(&opt, "r3_m") <= r3[1].as_f64().unwrap()
    );
    assert!(opt["mpg_lost"].is_null(), "no weights, no mileage");
}

#[test]
fn track_and_mileage_objectives_agree_under_the_paper_model() {
    // Eq. 17 is Eq. 14 times a constant, so both objectives have the same optimum value.
    let track = json(&[
        "optimize",
        "--vehicle",
        "psu-2010",
        "--objective",
        "track",
        "--weights",
        WEIGHTS,
    ]);
    let mileage = json(&[
        "optimize",
        "--vehicle",
        "psu-2010",
        "--objective",
        "mileage",
        "--weights",
        WEIGHTS,
    ]);
    let scale = 4700.0 * 5695.653502810963 / 17.15;
    let e_track = f(&track, "value").to_radians();
    assert!((f(&mileage, "value") - scale * e_track).abs() < 1e-6 * f(&mileage, "value"));
    // Both minimise the expected loss over the build errors: the same design.
    assert!(
        (f(&track, "expected_mpg_lost") - f(&mileage, "value")).abs() < 1e-6 * f(&mileage, "value")
    );
    assert!(
        (f(&track, "mpg_lost") - f(&mileage, "mpg_lost")).abs() < 1e-6 * f(&mileage, "mpg_lost")
    );
    let s = &mileage["sensitivity"];
    assert!(
        f(s, "mpg_per_mm_r3") >= 0.0 && f(s, "mpg_per_deg_aa") >= 0.0,
        "{s}"
    );
}

#[test]
fn mileage_breaks_down_by_turn_and_induced_is_smaller() {
    let args = [
        "mileage",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.55",
        "--aa",
        "11",
        "--weights",
        WEIGHTS,
    ];
    let paper = json(&args);
    let turns = paper["turns"].as_array().unwrap();
    assert_eq!(turns.len(), 4);
    let total_w: f64 =
        turns.iter().map(|t| f(t, "weight")).sum::<f64>() + f(&paper, "straight_weight");
    assert!((total_w - 1.0).abs() < 1e-12);
    // Eq. 17 by hand from the breakdown.
    let scrub: f64 = turns
        .iter()
        .map(|t| f(t, "weight") * f(t, "lateral_force_n"))
        .sum();
    assert!((f(&paper, "mpg_lost") - 4700.0 * scrub / 17.15).abs() < 1e-9);
    assert!((f(&paper, "mpg_lost_pct") - f(&paper, "mpg_lost") / 47.0).abs() < 1e-12);
    let mut induced_args = args.to_vec();
    induced_args.extend(["--model", "induced"]);
    let induced = json(&induced_args);
    assert!(f(&induced, "mpg_lost") < f(&paper, "mpg_lost"));
    assert!(f(&induced, "mpg_lost") > 0.0);
}

#[test]
fn bad_inputs_fail_with_one_line_naming_the_file() {
    let dir = scratch("bad");
    let missing = dir.join("no-track.toml");
    let text = std::fs::read_to_string(root().join("data/vehicles/psu-2010.toml")).unwrap();
    std::fs::write(&missing, text.replace("track_m = 0.6255", "")).unwrap();
    let e = fails(&["tire", "--vehicle", missing.to_str().unwrap()]);
    assert!(e.contains("no-track.toml") && e.contains("track_m"), "{e}");

    let unknown = dir.join("typo.toml");
    std::fs::write(
        &unknown,
        text.replace("wheels = 3", "wheels = 3\nwheelz = 4"),
    )
    .unwrap();
    let e = fails(&["tire", "--vehicle", unknown.to_str().unwrap()]);
    assert!(
        e.contains("typo.toml") && e.contains("wheelz") && e.contains("line"),
        "{e}"
    );

    let e = fails(&["tire", "--vehicle", "no-such-car"]);
    assert!(e.contains("no-such-car.toml"), "{e}");

    let e = fails(&[
        "sweep",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.7",
        "--aa",
        "11",
    ]);
    assert!(e.contains("tie rod") && e.contains("0.7"), "{e}");
    let e = fails(&[
        "sweep",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.5",
        "--aa",
        "-3",
    ]);
    assert!(e.contains("Ackermann angle"), "{e}");
    let e = fails(&["sweep", "--vehicle", "psu-2010", "--r2", "5", "--aa", "30"]);
    assert!(e.contains("cannot assemble"), "{e}");

    let bad_weights = dir.join("w.csv");
    std::fs::write(&bad_weights, "radius_m,length_m\n10,5\nten,3\n").unwrap();
    let out = dir.join("never.parquet");
    let e = fails(&[
        "surface",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.3:0.6:3",
        "--aa",
        "5:20:3",
        "--objective",
        "track",
        "--weights",
        bad_weights.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(e.contains("w.csv") && e.contains("line 3"), "{e}");
    assert!(!out.exists(), "nothing is written on bad input");

    let e = fails(&["optimize", "--vehicle", "psu-2010", "--objective", "track"]);
    assert!(e.contains("--weights"), "{e}");
}

#[test]
fn a_turn_tighter_than_lock_is_reported() {
    let dir = scratch("tight");
    let w = dir.join("tight.csv");
    std::fs::write(&w, "radius_m,length_m\n0.8,10\n,90\n").unwrap();
    let e = fails(&[
        "mileage",
        "--vehicle",
        "psu-2010",
        "--r3",
        "0.55",
        "--aa",
        "11",
        "--weights",
        w.to_str().unwrap(),
    ]);
    assert!(
        e.contains("tight.csv") && e.contains("beyond the linkage's lock"),
        "{e}"
    );
}
