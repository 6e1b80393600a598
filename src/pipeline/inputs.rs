//! Reading the user's input files: vehicles and tires (TOML), turn weights (CSV or
//! Parquet). The on-disk records are private to this module and converted explicitly
//! into the core types; every error names the file and, where known, the line and field.

use crate::design::Tolerances;
use crate::linkage::{Chassis, Linkage};
use crate::tire::{PacejkaCornering, Validity};
use crate::vehicle::{Build, Vehicle};
use crate::weights::Weights;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// An input file that cannot be used, with the file's path in the message.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file was read but its content is wrong.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, in one line.
        message: String,
    },
}

fn invalid(path: &Path, message: impl Into<String>) -> InputError {
    InputError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_text(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses TOML into `T`, turning serde's message into one line with the line number.
pub(super) fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| {
        let message = e.message().trim().replace('\n', " ");
        // A missing field belongs to no line; its span only points at the table.
        let mut line = e
            .span()
            .filter(|_| !message.starts_with("missing field"))
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
        // An unknown key's span covers its whole table: point at the key itself.
        if let (Some(at), Some(key)) = (
            line,
            message
                .strip_prefix("unknown field `")
                .and_then(|m| m.split('`').next()),
        ) {
            line = text
                .lines()
                .enumerate()
                .skip(at - 1)
                .find(|(_, l)| l.split('=').next().is_some_and(|k| k.trim() == key))
                .map(|(i, _)| i + 1)
                .or(line);
        }
        // Name the key of the line when the message does not.
        let key = line
            .and_then(|l| text.lines().nth(l - 1))
            .and_then(|l| l.split_once('='))
            .map(|(k, _)| k.trim())
            .filter(|k| !k.is_empty() && !k.starts_with('[') && !message.contains('`'));
        let message = match key {
            Some(k) => format!("`{k}`: {message}"),
            None => message,
        };
        match line {
            Some(line) => invalid(path, format!("line {line}: {message}")),
            None => invalid(path, message),
        }
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TireFile {
    name: String,
    #[allow(dead_code)] // provenance, kept in the file for people
    source: String,
    a30: f64,
    a31: f64,
    a40: f64,
    a41: f64,
    load_kn_range: [f64; 2],
    pressure_bar_range: [f64; 2],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkageRecord {
    r3_m: Option<f64>,
    r2_m: Option<f64>,
    aa_deg: f64,
}

/// `[build]`: packaging and build tolerances.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BuildRecord {
    arm_min_mm: f64,
    arm_max_mm: f64,
    kingpin_sd_mm: f64,
    arm_tip_sd_mm: f64,
    toe_sd_deg: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleFile {
    name: String,
    #[allow(dead_code)] // provenance, kept in the file for people
    source: String,
    track_m: f64,
    wheelbase_m: f64,
    mass_kg: f64,
    wheels: u32,
    pressure_bar: f64,
    tire: String,
    drag_n: f64,
    drag_speed_kmh: f64,
    mileage_mpg: f64,
    min_turning_radius_m: Option<f64>,
    r2_min_m: Option<f64>,
    r2_max_m: Option<f64>,
    current_linkage: Option<LinkageRecord>,
    build: Option<BuildRecord>,
}

/// Where `--vehicle` points: a path to a `.toml` file, or a name under `data/vehicles/`.
pub fn vehicle_path(data_dir: &Path, vehicle: &str) -> PathBuf {
    let as_path = Path::new(vehicle);
    if vehicle.ends_with(".toml") || as_path.components().count() > 1 {
        as_path.to_path_buf()
    } else {
        data_dir.join("vehicles").join(format!("{vehicle}.toml"))
    }
}

/// Loads a vehicle and its tire. The tire is a name under `data/tires/`, or a path
/// ending in `.toml`, relative to the vehicle file.
pub fn load_vehicle(data_dir: &Path, vehicle: &str) -> Result<Vehicle, InputError> {
    let path = vehicle_path(data_dir, vehicle);
    let text = read_text(&path)?;
    let f: VehicleFile = parse_toml(&path, &text)?;
    let positive = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(invalid(
                &path,
                format!("`{field}` = {v} must be a positive number"),
            ))
        }
    };
    for (field, v) in [
        ("mass_kg", f.mass_kg),
        ("pressure_bar", f.pressure_bar),
        ("drag_n", f.drag_n),
        ("drag_speed_kmh", f.drag_speed_kmh),
        ("mileage_mpg", f.mileage_mpg),
    ] {
        positive(field, v)?;
    }
    if f.wheels == 0 {
        return Err(invalid(&path, "`wheels` must be at least 1"));
    }
    let chassis = Chassis::new(
        positive("track_m", f.track_m)?,
        positive("wheelbase_m", f.wheelbase_m)?,
    )
    .map_err(|e| invalid(&path, e.to_string()))?;
    if let Some(r) = f.min_turning_radius_m {
        if !(r > f.wheelbase_m) {
            return Err(invalid(
                &path,
                format!(
                    "`min_turning_radius_m` = {r} must exceed the wheelbase ({} m)",
                    f.wheelbase_m
                ),
            ));
        }
    }
    let r2_bounds_m = match (f.r2_min_m, f.r2_max_m) {
        (None, None) => None,
        (lo, hi) => {
            let (lo, hi) = (lo.unwrap_or(0.0), hi.unwrap_or(f64::INFINITY));
            if !(lo >= 0.0 && lo < hi) {
                return Err(invalid(
                    &path,
                    format!("`r2_min_m` = {lo} must be below `r2_max_m` = {hi}"),
                ));
            }
            Some((lo, hi))
        }
    };
    let build = f
        .build
        .as_ref()
        .map(build_from_record)
        .transpose()
        .map_err(|m| invalid(&path, format!("[build]: {m}")))?;
    if build.is_some() && r2_bounds_m.is_some() {
        return Err(invalid(
            &path,
            "give the arm range once: [build] arm_min_mm/arm_max_mm, or r2_min_m/r2_max_m",
        ));
    }
    let current_linkage = f
        .current_linkage
        .map(|l| linkage_from_record(&l, f.track_m))
        .transpose()
        .map_err(|m| invalid(&path, format!("[current_linkage]: {m}")))?;
    let tire_path = if f.tire.ends_with(".toml") {
        path.parent().unwrap_or(Path::new(".")).join(&f.tire)
    } else {
        data_dir.join("tires").join(format!("{}.toml", f.tire))
    };
    let tire = load_tire(&tire_path)?;
    Ok(Vehicle {
        name: f.name,
        chassis,
        mass_kg: f.mass_kg,
        wheels: f.wheels,
        pressure_bar: f.pressure_bar,
        tire_name: tire.0,
        tire: tire.1,
        drag_n: f.drag_n,
        drag_speed_kmh: f.drag_speed_kmh,
        mileage_mpg: f.mileage_mpg,
        current_linkage,
        min_turning_radius_m: f.min_turning_radius_m,
        r2_bounds_m,
        build,
    })
}

fn build_from_record(b: &BuildRecord) -> Result<Build, String> {
    for (field, v) in [
        ("kingpin_sd_mm", b.kingpin_sd_mm),
        ("arm_tip_sd_mm", b.arm_tip_sd_mm),
        ("toe_sd_deg", b.toe_sd_deg),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("`{field}` = {v} must be a number >= 0"));
        }
    }
    if !(b.arm_min_mm.is_finite()
        && b.arm_min_mm > 0.0
        && b.arm_min_mm < b.arm_max_mm
        && b.arm_max_mm.is_finite())
    {
        return Err(format!(
            "`arm_min_mm` = {} must be positive and below `arm_max_mm` = {}",
            b.arm_min_mm, b.arm_max_mm
        ));
    }
    Ok(Build {
        arm_m: (b.arm_min_mm / 1000.0, b.arm_max_mm / 1000.0),
        tolerances: Tolerances {
            kingpin_sd_m: b.kingpin_sd_mm / 1000.0,
            arm_tip_sd_m: b.arm_tip_sd_mm / 1000.0,
            toe_sd_rad: b.toe_sd_deg.to_radians(),
        },
    })
}

fn linkage_from_record(l: &LinkageRecord, track_m: f64) -> Result<Linkage, String> {
    let aa = l.aa_deg.to_radians();
    match (l.r3_m, l.r2_m) {
        (Some(r3), None) => Linkage::from_tie_rod(track_m, r3, aa).map_err(|e| e.to_string()),
        (None, Some(r2)) => Linkage::from_arm(track_m, r2, aa).map_err(|e| e.to_string()),
        _ => Err("give exactly one of `r3_m` and `r2_m`, with `aa_deg`".into()),
    }
}

fn load_tire(path: &Path) -> Result<(String, PacejkaCornering), InputError> {
    let text = read_text(path)?;
    let f: TireFile = parse_toml(path, &text)?;
    for (field, [lo, hi]) in [
        ("load_kn_range", f.load_kn_range),
        ("pressure_bar_range", f.pressure_bar_range),
    ] {
        if !(lo < hi) {
            return Err(invalid(
                path,
                format!("`{field}` = [{lo}, {hi}] must be [low, high]"),
            ));
        }
    }
    Ok((
        f.name,
        PacejkaCornering {
            a30: f.a30,
            a31: f.a31,
            a40: f.a40,
            a41: f.a41,
            validity: Validity {
                load_kn: (f.load_kn_range[0], f.load_kn_range[1]),
                pressure_bar: (f.pressure_bar_range[0], f.pressure_bar_range[1]),
            },
        },
    ))
}

/// Loads turn weights from CSV (`radius_m,length_m`, optionally `radius_se_m`) or
/// Parquet (the same columns, and the refits' weights a fitted course's file carries),
/// chosen by the file's extension.
pub fn load_weights(path: &Path) -> Result<Weights, InputError> {
    let is_parquet = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    if is_parquet {
        super::parquet::read_weights_parquet(path)
    } else {
        Weights::from_csv(&read_text(path)?).map_err(|e| invalid(path, e.to_string()))
    }
}
