//! `run`, `cache`, `explain`: the pipelines and their cache, on scratch cache folders.

use crate::common::{data_with_vehicles, f, psu_toml, root, scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn cmd(cache: &Path, pipelines: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ackertrack"));
    c.args(args)
        .arg("--cache-dir")
        .arg(cache)
        .arg("--pipelines-dir")
        .arg(pipelines)
        .arg("--reports-dir")
        .arg(reports_of(cache))
        .current_dir(root())
        .env_remove("ACKERTRACK_DATA")
        .env_remove("ACKERTRACK_CACHE");
    c
}

/// Each test's reports, beside its cache.
fn reports_of(cache: &Path) -> PathBuf {
    cache.with_extension("reports")
}

fn out(cache: &Path, pipelines: &Path, args: &[&str]) -> Output {
    cmd(cache, pipelines, args)
        .output()
        .expect("the binary runs")
}

/// `run --format json` in the scratch cache: (summary rows, stage records, stderr).
fn run_json(cache: &Path, pipelines: &Path, extra: &[&str]) -> (serde_json::Value, String) {
    let mut args = vec!["run", "--format", "json"];
    args.extend(extra);
    let o = out(cache, pipelines, &args);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "run failed: {err}");
    (serde_json::from_slice(&o.stdout).expect("JSON"), err)
}

fn bundled() -> PathBuf {
    root().join("pipelines")
}

fn statuses(v: &serde_json::Value) -> Vec<(String, String)> {
    v["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["stage"].as_str().unwrap().to_string(),
                s["status"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn the_main_job_runs_every_pipeline_and_a_rerun_computes_nothing() {
    let cache = scratch("main-job");
    let (cold, _) = run_json(&cache, &bundled(), &[]);
    let rows = cold["rows"].as_array().unwrap();
    let venues = ackertrack::pipeline::venue_names(&root().join("tracks")).len();
    // One row per single-venue pipeline, and the batch: every venue plus its season row.
    let pipelines = std::fs::read_dir(bundled()).unwrap().count();
    assert_eq!(rows.len(), (pipelines - 1) + venues + 1, "{cold}");
    for r in rows {
        let (r3, aa, r2) = (f(r, "r3_m"), f(r, "aa_deg"), f(r, "r2_m"));
        assert!(r3 > 0.0 && aa > 0.0 && aa < 90.0, "{r}");
        // Eq. 3 in the layout the design has: the tie rod behind the axle is shorter
        // than the track, ahead of it longer.
        let sign = match r["layout"].as_str().unwrap() {
            "behind" => 1.0,
            "ahead" => -1.0,
            other => panic!("layout {other}"),
        };
        assert!(
            (r2 - sign * (0.6255 - r3) / (2.0 * aa.to_radians().sin())).abs() < 1e-9,
            "{r}"
        );
        assert!(f(r, "mpg_lost") >= 0.0);
        // The bundled car has a packaging range: arms a team can build, off the R3 box edge.
        assert!((0.040 - 1e-12..=0.090 + 1e-12).contains(&r2), "{r}");
        let bounds: Vec<&str> = r["at_bound"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_str().unwrap())
            .collect();
        assert!(!bounds.contains(&"r3_box_max"), "{r}");
        if (r2 - 0.090).abs() < 1e-9 {
            assert!(bounds.contains(&"arm_max"), "{r}");
        }
        // Build errors cost: the expectation is above the exact build, the 90th
        // percentile above that.
        assert!(f(r, "expected_mpg_lost") > f(r, "mpg_lost"), "{r}");
        assert!(f(r, "p90_mpg_lost") > f(r, "expected_mpg_lost"), "{r}");
        assert!(
            f(&r["nominal_optimum"], "mpg_lost") <= f(r, "mpg_lost") + 1e-9,
            "{r}"
        );
        assert!(
            f(r, "expected_mpg_lost") <= f(&r["nominal_optimum"], "expected_mpg_lost") + 1e-9,
            "{r}"
        );
        let x = if r["near_axis"] == "r2_m" { r2 } else { r3 };
        let near = r["near_x_m"].as_array().unwrap();
        assert!(near[0].as_f64().unwrap() <= x + 1e-12 && x <= near[1].as_f64().unwrap() + 1e-12);
        let sheet = &r["build_sheet"];
        assert!((f(sheet, "arm_mm") - r2 * 1000.0).abs() < 0.01, "{sheet}");
        assert!(!sheet["valley"].as_array().unwrap().is_empty(), "{sheet}");
    }
    // The season design loses, on average, at least as much as each venue's own design
    // (both chosen by the expected loss).
    let season = rows
        .iter()
        .find(|r| r["pipeline"] == "season" && r["venue"] == "season")
        .expect("a season row");
    let own: Vec<f64> = rows
        .iter()
        .filter(|r| r["pipeline"] == "season" && r["venue"] != "season")
        .map(|r| f(r, "expected_mpg_lost"))
        .collect();
    assert_eq!(own.len(), venues);
    let mean = own.iter().sum::<f64>() / own.len() as f64;
    assert!(
        f(season, "expected_mpg_lost") >= mean - 1e-9,
        "{season} vs {mean}"
    );
    // The season row names every venue it took, with that venue's own design beside it,
    // and has its interval and sensitivity.
    let sv = season["season_venues"].as_array().unwrap();
    assert_eq!(sv.len(), venues, "{season}");
    for v in sv {
        assert!(
            f(v, "mpg_lost") >= 0.0 && f(v, "own_mpg_lost") >= 0.0,
            "{v}"
        );
    }
    assert!(season["mpg_lost_interval"].is_array(), "{season}");
    assert!(f(season, "mpg_per_deg_aa") >= 0.0, "{season}");
    assert!(statuses(&cold).iter().any(|s| s.1 == "computed"));
    // Nothing changed: nothing is computed, and the answer is the same.
    let (warm, _) = run_json(&cache, &bundled(), &[]);
    assert_eq!(warm["rows"], cold["rows"]);
    let st = statuses(&warm);
    assert!(st.iter().all(|s| s.1 == "cached"), "{st:?}");
    assert!(
        st.iter().all(|s| s.0 == "summary" || s.0 == "report"),
        "{st:?}"
    );
    // --force computes everything again, to the same bits.
    let (forced, _) = run_json(&cache, &bundled(), &["--force"]);
    assert_eq!(forced["rows"], cold["rows"]);
    assert!(statuses(&forced).iter().all(|s| s.1 == "computed"));
}

/// A scratch pipelines folder with one pipeline of the given text.
fn one_pipeline(tag: &str, name: &str, text: &str) -> PathBuf {
    let dir = scratch(&format!("pipes-{tag}"));
    std::fs::write(dir.join(format!("{name}.toml")), text).unwrap();
    dir
}

#[test]
fn a_changed_parameter_reruns_its_stage_and_downstream_only() {
    let cache = scratch("explain");
    let pipes = one_pipeline(
        "explain",
        "p",
        "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n",
    );
    run_json(&cache, &pipes, &[]);
    std::fs::write(
        pipes.join("p.toml"),
        "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n[fit]\nnoise_m = 2.0\n",
    )
    .unwrap();
    let o = out(&cache, &pipes, &["explain", "p", "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let entry = |stage: &str| {
        v["entries"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["stage"] == stage)
            .unwrap()
            .clone()
    };
    assert_eq!(entry("ingest")["reruns"], false, "{v}");
    assert_eq!(entry("fit")["reruns"], true);
    assert_eq!(entry("fit")["why"], "noise_m 1.0 → 2.0", "{v}");
    assert_eq!(entry("weights")["why"], "input fit changed");
    assert_eq!(entry("summary")["reruns"], true);
    let (after, _) = run_json(&cache, &pipes, &[]);
    let st = statuses(&after);
    assert!(st.contains(&("ingest".into(), "cached".into())), "{st:?}");
    assert!(st.contains(&("fit".into(), "computed".into())), "{st:?}");
}

#[test]
fn a_corrupt_entry_is_reported_and_recomputed() {
    let cache = scratch("corrupt");
    let pipes = one_pipeline(
        "corrupt",
        "p",
        "venues = [\"silesia-ring\"]\nvehicles = [\"psu-2010\"]\n",
    );
    let (clean, _) = run_json(&cache, &pipes, &[]);
    // Truncate the fit entry and remove the summary so that the run needs the fit again.
    let entries = |stage: &str| -> Vec<PathBuf> {
        std::fs::read_dir(cache.join(stage))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect()
    };
    let fit = entries("fit")
        .into_iter()
        .find(|p| p.extension().unwrap() == "parquet")
        .unwrap();
    let bytes = std::fs::read(&fit).unwrap();
    std::fs::write(&fit, &bytes[..bytes.len() / 3]).unwrap();
    for p in entries("summary")
        .into_iter()
        .chain(entries("mileage"))
        .chain(entries("weights"))
    {
        std::fs::remove_file(p).unwrap();
    }
    let v = out(&cache, &pipes, &["cache", "verify"]);
    assert!(!v.status.success(), "verify must fail on a corrupt entry");
    let (again, err) = run_json(&cache, &pipes, &[]);
    assert!(
        err.contains("truncated") && err.contains("recomputing"),
        "{err}"
    );
    assert_eq!(again["rows"], clean["rows"]);
    assert!(statuses(&again)
        .iter()
        .any(|s| s.0 == "fit" && s.1.starts_with("recomputed")));
    let v = out(&cache, &pipes, &["cache", "verify"]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
}

#[test]
fn a_killed_run_leaves_a_cache_the_next_run_completes_identically() {
    let pipes = bundled();
    let reference = scratch("kill-ref");
    let (want, _) = run_json(&reference, &pipes, &[]);
    let cache = scratch("kill");
    // Kill runs at different moments of their work, then finish once.
    for delay_ms in [5u64, 20, 40, 70, 110, 160] {
        let mut child = cmd(&cache, &pipes, &["run", "--force"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL on Unix
        child.wait().unwrap();
    }
    let (got, _) = run_json(&cache, &pipes, &[]);
    assert_eq!(got["rows"], want["rows"]);
    let v = out(&cache, &pipes, &["cache", "verify"]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
}

#[test]
fn two_runs_at_once_both_finish_with_the_same_answer() {
    let cache = scratch("concurrent");
    let pipes = bundled();
    let spawn = || {
        cmd(&cache, &pipes, &["run", "--format", "json"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let (va, vb): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&a.stdout).unwrap(),
        serde_json::from_slice(&b.stdout).unwrap(),
    );
    assert_eq!(va["rows"], vb["rows"]);
}

#[test]
fn cache_files_open_in_polars_and_carry_their_key() {
    use polars::prelude::*;
    let cache = scratch("polars");
    let pipes = one_pipeline(
        "polars",
        "p",
        "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n",
    );
    run_json(&cache, &pipes, &[]);
    for (stage, columns) in [
        ("ingest", vec!["lon_deg", "lat_deg", "x_m", "y_m", "s_m"]),
        (
            "fit",
            vec!["kind", "radius_m", "radius_se_m", "length_m", "turn_deg"],
        ),
        ("weights", vec!["radius_m", "length_m", "weight", "bin"]),
        (
            "optimize",
            vec!["r3_m", "aa_deg", "r2_m", "objective_value"],
        ),
        (
            "mileage",
            vec!["linkage", "mpg_lost", "mpg_lost_lo", "mpg_per_mm_r3"],
        ),
        (
            "summary",
            vec!["venue", "vehicle", "r3_m", "aa_deg", "mpg_lost"],
        ),
    ] {
        let file = std::fs::read_dir(cache.join(stage))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().unwrap() == "parquet")
            .unwrap();
        let mut reader = ParquetReader::new(std::fs::File::open(&file).unwrap());
        let key = reader
            .get_metadata()
            .unwrap()
            .key_value_metadata()
            .iter()
            .flatten()
            .find(|kv| kv.key == "ackertrack.key")
            .and_then(|kv| kv.value.clone())
            .unwrap();
        assert_eq!(file.file_stem().unwrap().to_str().unwrap(), key);
        let df = reader.finish().unwrap();
        assert!(df.height() > 0, "{stage}");
        for c in columns {
            assert!(df.column(c).is_ok(), "{stage} lacks {c}");
        }
    }
}

#[test]
fn pipeline_errors_name_the_file_the_line_and_the_key() {
    let cache = scratch("bad-pipes");
    for (text, want) in [
        (
            "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n[fit]\nnoise = 1\n",
            "line 4",
        ),
        (
            "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n[fit]\nnoise_m = -1\n",
            "line 4: `fit.noise_m` must be a positive number",
        ),
        (
            "venues = [\"monza\"]\nvehicles = [\"psu-2010\"]\n[optimize]\nobjective = \"speed\"\n",
            "line 4",
        ),
        (
            "venues = [\"nowhere\"]\nvehicles = [\"psu-2010\"]\n",
            "nowhere",
        ),
        ("vehicles = [\"psu-2010\"]\n", "venues"),
    ] {
        let pipes = one_pipeline("bad", "bad", text);
        let o = out(&cache, &pipes, &["run"]);
        assert!(!o.status.success(), "{text}");
        let err = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning")).collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(lines[0].contains("bad.toml"), "{err}");
        assert!(lines[0].contains(want), "{want} not in {err}");
        // Nothing was written.
        assert!(
            std::fs::read_dir(&cache).unwrap().next().is_none(),
            "{text}"
        );
    }
}

/// Every `src`/`href` of a page.
fn links(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let end = rest.find('"').unwrap();
            out.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    out
}

/// Text of every `<text>` element of an SVG, and the number of drawn shapes; fails
/// unless the SVG parses as XML.
fn svg_contents(svg: &str) -> (String, usize) {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(svg);
    let (mut text, mut shapes, mut in_text) = (String::new(), 0, false);
    loop {
        match reader.read_event().expect("the SVG is well-formed XML") {
            Event::Start(e) | Event::Empty(e) => {
                let n = e.local_name().as_ref().to_string();
                if n == "text" {
                    in_text = true;
                }
                if matches!(
                    n.as_str(),
                    "polyline" | "path" | "rect" | "circle" | "polygon" | "line"
                ) {
                    shapes += 1;
                }
            }
            Event::Text(t) if in_text => text.push_str(&t.xml10_content()),
            // quick-xml hands `&apos;` and the like over on their own.
            Event::GeneralRef(r) if in_text => text.push(match &r[..] {
                "apos" => '\'',
                "quot" => '"',
                "amp" => '&',
                "lt" => '<',
                "gt" => '>',
                other => panic!("an unexpected entity &{other};"),
            }),
            Event::End(e) if e.local_name().as_ref() == "text" => {
                in_text = false;
                text.push('\n');
            }
            Event::Eof => break,
            _ => {}
        }
    }
    (text, shapes)
}

#[test]
fn every_figure_renders_for_every_bundled_venue_and_the_page_links_only_real_files() {
    let cache = scratch("report");
    let (v, _) = run_json(&cache, &bundled(), &[]);
    let reports = reports_of(&cache);
    let venues = ackertrack::pipeline::venue_names(&root().join("tracks"));
    let figures = [
        (
            "map",
            vec![
                "east (m)",
                "north (m)",
                "N",
                "arc radius (m)",
                "traced vertices",
            ],
        ),
        (
            "weights",
            vec!["share of the lap (%)", "turn radius bin", "straight"],
        ),
        (
            "angles",
            vec![
                "turn radius (m, log scale)",
                "inside-wheel angle (deg)",
                "ideal (Ackermann)",
                "four-bar: optimum",
            ],
        ),
        (
            "area",
            vec![
                "tie-rod length R3 (m)",
                "Ackermann angle AA (deg)",
                "deg·m",
                "valley: best AA per R3",
                "linear fit",
            ],
        ),
        (
            "valley",
            vec![
                "tie-rod length R3 (m)",
                "best Ackermann angle AA (deg)",
                "best AA for each R3 (grid)",
                "AA = ",
            ],
        ),
        (
            "track",
            vec![
                "tie-rod length R3 (m)",
                "Ackermann angle AA (deg)",
                "optimum (pipeline objective)",
            ],
        ),
        ("mileage", vec!["MPG", "optimum (pipeline objective)"]),
        (
            "build",
            vec![
                "straight ahead",
                "at lock, turning left",
                "rear axle centre",
                "arm lines, to the rear axle",
                "front wheels' axes",
            ],
        ),
        (
            "sensitivity",
            vec![
                "tie-rod length error (mm)",
                "Ackermann-angle error (deg)",
                "mileage lost (MPG)",
            ],
        ),
    ];
    for venue in &venues {
        let dir = reports.join(venue);
        let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
        let refs = links(&html);
        assert!(!refs.is_empty());
        for r in &refs {
            assert!(!r.contains("://"), "{venue}: a network link {r}");
            assert!(dir.join(r).is_file(), "{venue}: {r} does not exist");
        }
        for (fig, labels) in &figures {
            let stem = format!("{venue}-penn-state-2010-{fig}");
            assert!(
                refs.contains(&format!("{stem}.svg")),
                "{venue}: page lacks {fig}"
            );
            let (text, shapes) =
                svg_contents(&std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap());
            for l in labels {
                assert!(text.contains(l), "{venue} {fig}: no `{l}` in {text}");
            }
            assert!(shapes > 20, "{venue} {fig}: only {shapes} shapes");
            let png = std::fs::File::open(dir.join(format!("{stem}.png"))).unwrap();
            let info = png::Decoder::new(std::io::BufReader::new(png))
                .read_info()
                .unwrap();
            assert_eq!(
                (info.info().width, info.info().height),
                ackertrack::report::SIZE
            );
        }
        // The summary table holds the run's numbers.
        let row = v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["pipeline"] == venue.as_str())
            .unwrap();
        assert!(html.contains(&format!("{:.4}", f(row, "r3_m"))), "{venue}");
    }
    // The season report has every venue's figures.
    let season = std::fs::read_to_string(reports.join("season/index.html")).unwrap();
    for venue in &venues {
        assert!(season.contains(&format!("{venue}-penn-state-2010-map.svg")));
    }
    // A deleted figure is noticed and the report written again.
    let gone = reports.join("monza/monza-penn-state-2010-map.png");
    std::fs::remove_file(&gone).unwrap();
    let (again, _) = run_json(&cache, &bundled(), &[]);
    assert!(gone.is_file());
    assert!(statuses(&again).contains(&("report".into(), "computed".into())));
}

#[test]
fn a_vehicle_with_a_current_linkage_shows_it_in_the_summary_and_the_figures() {
    let cache = scratch("current");
    let data = data_with_vehicles(
        "current-data",
        &[(
            "with-current",
            psu_toml().replace("Penn State 2010", "With current")
                + "\n[current_linkage]\nr3_m = 0.50\naa_deg = 14.0\n",
        )],
    );
    let pipes = one_pipeline(
        "current",
        "p",
        "venues = [\"silesia-ring\"]\nvehicles = [\"with-current\"]\n",
    );
    let (v, _) = run_json(&cache, &pipes, &["--data-dir", data.to_str().unwrap()]);
    let row = &v["rows"][0];
    // The current linkage loses more than the optimum.
    assert!(f(row, "current_mpg_lost") > f(row, "mpg_lost"), "{row}");
    let dir = reports_of(&cache).join("p");
    let text = |fig: &str| {
        svg_contents(
            &std::fs::read_to_string(dir.join(format!("silesia-ring-with-current-{fig}.svg")))
                .unwrap(),
        )
        .0
    };
    assert!(text("angles").contains("four-bar: current (R3 0.500 m, AA 14.00°)"));
    for fig in ["area", "track", "mileage"] {
        assert!(text(fig).contains("current R3 0.500 m, AA 14.00°"), "{fig}");
    }
}

#[test]
fn a_trace_that_does_not_ingest_fails_in_one_line_and_leaves_the_cache_untouched() {
    let tracks = scratch("bad-trace-tracks");
    std::fs::create_dir_all(tracks.join("bad")).unwrap();
    std::fs::write(tracks.join("bad/t.geojson"), "{\"type\":\"Point\"}").unwrap();
    std::fs::write(
        tracks.join("bad/venue.toml"),
        "name = \"bad\"\ntrace = \"t.geojson\"\nsource = \"x\"\nlicence = \"y\"\n",
    )
    .unwrap();
    let pipes = one_pipeline(
        "bad-trace",
        "p",
        "venues = [\"bad\"]\nvehicles = [\"psu-2010\"]\n",
    );
    let cache = scratch("bad-trace-cache");
    let o = out(
        &cache,
        &pipes,
        &["run", "--tracks-dir", tracks.to_str().unwrap()],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("bad/t.geojson") && lines[0].contains("GeoJSON"),
        "{err}"
    );
    assert!(
        std::fs::read_dir(&cache).unwrap().next().is_none(),
        "the cache was written"
    );
    assert!(!reports_of(&cache).exists());
}
