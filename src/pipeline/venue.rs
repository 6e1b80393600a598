//! Venues (`tracks/NAME/venue.toml` beside the trace) and trace files on disk.

use super::inputs::InputError;
use crate::course::{ingest, Course, IngestOptions, TraceFormat};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A venue's `venue.toml`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VenueFile {
    /// The venue's name (its folder's name).
    pub name: String,
    /// The trace file, relative to the venue's folder.
    pub trace: String,
    /// The feature or placemark of the trace that is the course.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feature: Option<String>,
    /// Whether the course is driven against the trace's direction.
    #[serde(default)]
    pub reverse: bool,
    /// Where the trace comes from.
    pub source: String,
    /// The trace's licence.
    pub licence: String,
    /// Anything a reader should know (for example that the trace is a reconstruction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
}

/// A course read from a venue or a trace file.
#[derive(Clone, Debug)]
pub struct LoadedCourse {
    /// The venue's name, or the trace's path.
    pub label: String,
    /// The trace file it came from.
    pub trace_path: PathBuf,
    /// The venue, when it came from one.
    pub venue: Option<VenueFile>,
    /// The course.
    pub course: Course,
}

/// How to read a trace given on the command line.
#[derive(Clone, Debug, Default)]
pub struct TraceOptions {
    /// `--feature`.
    pub feature: Option<String>,
    /// `--reverse`.
    pub reverse: bool,
    /// `--input-format`, else by extension.
    pub format: Option<TraceFormat>,
}

fn invalid(path: &Path, message: impl Into<String>) -> InputError {
    InputError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The format of `path`: the override, else its extension.
pub fn trace_format(path: &Path, format: Option<TraceFormat>) -> Result<TraceFormat, InputError> {
    format
        .or_else(|| {
            path.extension()
                .and_then(|e| e.to_str())
                .and_then(TraceFormat::from_extension)
        })
        .ok_or_else(|| {
            invalid(
                path,
                "unknown trace format: use .geojson, .kml, .kmz, .gpx or .csv, or --input-format",
            )
        })
}

/// Reads and ingests a trace file.
pub fn load_trace(path: &Path, options: &TraceOptions) -> Result<Course, InputError> {
    let format = trace_format(path, options.format)?;
    let bytes = std::fs::read(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let ingest_options = IngestOptions {
        feature: options.feature.clone(),
        reverse: options.reverse,
    };
    ingest(&bytes, format, &ingest_options).map_err(|e| invalid(path, e.to_string()))
}

/// `ARG` is a venue under `tracks_dir` when `tracks_dir/ARG/venue.toml` exists, else a
/// trace file. Command-line `--feature`/`--reverse` override a venue's own.
pub fn load_course(
    tracks_dir: &Path,
    arg: &str,
    options: &TraceOptions,
) -> Result<LoadedCourse, InputError> {
    let venue_toml = tracks_dir.join(arg).join("venue.toml");
    if venue_toml.is_file() {
        let venue = read_venue(&venue_toml)?;
        let trace_path = tracks_dir.join(arg).join(&venue.trace);
        let merged = TraceOptions {
            feature: options.feature.clone().or_else(|| venue.feature.clone()),
            reverse: options.reverse ^ venue.reverse,
            format: options.format,
        };
        let course = load_trace(&trace_path, &merged)?;
        return Ok(LoadedCourse {
            label: venue.name.clone(),
            trace_path,
            venue: Some(venue),
            course,
        });
    }
    let path = PathBuf::from(arg);
    if !path.is_file() {
        return Err(invalid(
            &path,
            format!(
                "neither a venue (no {}) nor a trace file",
                venue_toml.display()
            ),
        ));
    }
    let course = load_trace(&path, options)?;
    Ok(LoadedCourse {
        label: arg.to_string(),
        trace_path: path,
        venue: None,
        course,
    })
}

/// Reads a `venue.toml`.
pub fn read_venue(path: &Path) -> Result<VenueFile, InputError> {
    let text = std::fs::read_to_string(path).map_err(|source| InputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    super::inputs::parse_toml(path, &text)
}

/// Every venue under `tracks_dir`, by name.
pub fn venue_names(tracks_dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(tracks_dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("venue.toml").is_file())
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect();
    names.sort();
    names
}

/// What `venue add` was asked to do.
#[derive(Clone, Debug)]
pub struct NewVenue<'a> {
    /// Folder name under `tracks/`.
    pub name: &'a str,
    /// The trace to copy in.
    pub trace: &'a Path,
    /// How to read it.
    pub options: TraceOptions,
    /// Provenance.
    pub source: String,
    /// Licence.
    pub licence: String,
    /// Replace an existing venue.
    pub force: bool,
}

/// Checks the trace (nothing is written if it does not ingest), then copies it into
/// `tracks_dir/NAME/` and writes `venue.toml`, each atomically.
pub fn add_venue(tracks_dir: &Path, new: &NewVenue) -> Result<(PathBuf, Course), InputError> {
    let valid_name = !new.name.is_empty()
        && new
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    let dir = tracks_dir.join(new.name);
    if !valid_name {
        return Err(invalid(
            &dir,
            "a venue name uses only letters, digits, '-' and '_'",
        ));
    }
    if dir.join("venue.toml").exists() && !new.force {
        return Err(invalid(
            &dir,
            "the venue exists already (use --force to replace it)",
        ));
    }
    let course = load_trace(new.trace, &new.options)?;
    let file_name = new
        .trace
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| invalid(new.trace, "not a file name"))?
        .to_string();
    let bytes = std::fs::read(new.trace).map_err(|source| InputError::Read {
        path: new.trace.to_path_buf(),
        source,
    })?;
    let venue = VenueFile {
        name: new.name.to_string(),
        trace: file_name.clone(),
        feature: new.options.feature.clone(),
        reverse: new.options.reverse,
        source: new.source.clone(),
        licence: new.licence.clone(),
        notes: None,
    };
    let toml_text = toml::to_string(&venue).map_err(|e| invalid(&dir, e.to_string()))?;
    std::fs::create_dir_all(&dir).map_err(|source| InputError::Read {
        path: dir.clone(),
        source,
    })?;
    let write = |path: PathBuf, data: &[u8]| {
        super::write_atomic(&path, |w| std::io::Write::write_all(w, data))
            .map_err(|source| InputError::Read { path, source })
    };
    write(dir.join(&file_name), &bytes)?;
    write(dir.join("venue.toml"), toml_text.as_bytes())?;
    Ok((dir, course))
}
