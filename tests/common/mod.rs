//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The project root, where `data/` lives.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ackertrack-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// A fresh `data/` folder holding the bundled tire and the given vehicles, each a file
/// stem and the TOML text to write under `vehicles/`.
pub fn data_with_vehicles(name: &str, vehicles: &[(&str, String)]) -> PathBuf {
    let data = scratch(name);
    std::fs::create_dir_all(data.join("vehicles")).expect("vehicles dir");
    std::fs::create_dir_all(data.join("tires")).expect("tires dir");
    std::fs::copy(
        root().join("data/tires/michelin-45-75r16.toml"),
        data.join("tires/michelin-45-75r16.toml"),
    )
    .expect("tire copied");
    for (stem, toml) in vehicles {
        std::fs::write(data.join(format!("vehicles/{stem}.toml")), toml).expect("vehicle");
    }
    data
}

/// The bundled Penn State 2010 vehicle's TOML text.
pub fn psu_toml() -> String {
    std::fs::read_to_string(root().join("data/vehicles/psu-2010.toml")).expect("bundled vehicle")
}

/// Runs the binary from the project root.
pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ackertrack"))
        .args(args)
        .current_dir(root())
        .env_remove("ACKERTRACK_DATA")
        .output()
        .expect("the binary runs")
}

/// Runs the binary, asserts success and parses its JSON output.
pub fn json(args: &[&str]) -> serde_json::Value {
    let mut all = args.to_vec();
    all.extend(["--format", "json"]);
    let out = run(&all);
    assert!(
        out.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON")
}

/// Runs the binary, asserts failure, and returns its stderr, which must be one line.
pub fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), 1, "one-line error expected, got: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    lines[0].to_string()
}

pub fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}
