//! The stage cache: one Parquet file per stage output, keyed by content.
//!
//! An entry lives under `ROOT/STAGE/` as three files named by its key:
//! `KEY.parquet` (the table, the key also in its metadata), `KEY.json` (the manifest:
//! stage, version, the parameters and inputs the key was made of, the file's size and
//! BLAKE3 hash) and `KEY.lock` (an OS lock held while the entry is computed).
//!
//! * **Keys** hash the stage name, its version, its canonical parameters (sorted by
//!   name; floats by bit pattern) and its inputs' content hashes (a trace file's bytes,
//!   an upstream entry's key). Modification times are never consulted.
//! * **Writes** are atomic (temp file in the same directory, then rename), the manifest
//!   last: an entry without a manifest was never finished and does not exist.
//! * **Reads** check the file against the manifest's size and hash and the key in its
//!   metadata; a mismatch is reported as corrupt and the entry recomputed.
//! * **Two runs at once**: the first to lock an entry computes it; the second waits on
//!   the lock, then finds the finished entry and uses it. The OS drops the lock of a
//!   killed process, so a `kill -9` never leaves an entry locked.

use super::parquet::{table_from_parquet, table_to_parquet, Table};
use super::write_atomic;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What a key is made of, in canonical form.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyParts {
    /// Stage name.
    pub stage: String,
    /// Stage version (bumped when the stage's code changes meaning).
    pub version: u32,
    /// Canonical parameters: name → value (`f64:` + bit pattern in hex, `str:`, `bool:`,
    /// `u64:`).
    pub params: BTreeMap<String, String>,
    /// Inputs: name → content hash or upstream key.
    pub inputs: BTreeMap<String, String>,
}

impl KeyParts {
    /// Starts a key for `stage` at `version`.
    pub fn new(stage: &str, version: u32) -> Self {
        Self {
            stage: stage.to_string(),
            version,
            ..Self::default()
        }
    }

    /// A float parameter, by bit pattern (`0.1` and `0.1000000001` differ; `-0.0` and
    /// `0.0` differ too).
    pub fn f64(mut self, name: &str, v: f64) -> Self {
        self.params
            .insert(name.to_string(), format!("f64:{:016x}", v.to_bits()));
        self
    }

    /// An optional float parameter.
    pub fn opt_f64(self, name: &str, v: Option<f64>) -> Self {
        match v {
            Some(v) => self.f64(name, v),
            None => self.str(name, "none"),
        }
    }

    /// A list of floats.
    pub fn f64s(mut self, name: &str, v: &[f64]) -> Self {
        let bits: Vec<String> = v.iter().map(|x| format!("{:016x}", x.to_bits())).collect();
        self.params
            .insert(name.to_string(), format!("f64s:{}", bits.join(",")));
        self
    }

    /// A string parameter.
    pub fn str(mut self, name: &str, v: &str) -> Self {
        self.params.insert(name.to_string(), format!("str:{v}"));
        self
    }

    /// A boolean parameter.
    pub fn bool(mut self, name: &str, v: bool) -> Self {
        self.params.insert(name.to_string(), format!("bool:{v}"));
        self
    }

    /// An integer parameter.
    pub fn u64(mut self, name: &str, v: u64) -> Self {
        self.params.insert(name.to_string(), format!("u64:{v}"));
        self
    }

    /// An input, by its content hash or key.
    pub fn input(mut self, name: &str, hash: &str) -> Self {
        self.inputs.insert(name.to_string(), hash.to_string());
        self
    }

    /// The key: BLAKE3 of the canonical text, in hex.
    pub fn key(&self) -> String {
        let mut h = blake3::Hasher::new();
        h.update(canonical(self).as_bytes());
        h.finalize().to_hex().to_string()
    }
}

/// The text a key hashes: one `kind name=value` line per part, in sorted order.
fn canonical(k: &KeyParts) -> String {
    let mut s = format!("stage={}\nversion={}\n", k.stage, k.version);
    for (n, v) in &k.params {
        s.push_str(&format!("param {n}={v}\n"));
    }
    for (n, v) in &k.inputs {
        s.push_str(&format!("input {n}={v}\n"));
    }
    s
}

/// BLAKE3 of bytes, in hex.
pub fn content_hash(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// An entry's manifest, written after its Parquet file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The entry's key.
    pub key: String,
    /// What it was made of.
    pub parts: KeyParts,
    /// What it is for, for people: pipeline, venue, vehicle.
    pub label: String,
    /// Size of the Parquet file, bytes.
    pub bytes: u64,
    /// BLAKE3 of the Parquet file.
    pub blake3: String,
}

/// How an entry was obtained.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// Read from the cache.
    Cached,
    /// Computed now (it was not in the cache).
    Computed,
    /// In the cache but corrupt or unreadable: computed again.
    Recomputed(String),
    /// Another run was computing it; waited and used its result.
    Shared,
}

impl Status {
    /// A word for the report.
    pub fn word(&self) -> &'static str {
        match self {
            Self::Cached => "cached",
            Self::Computed => "computed",
            Self::Recomputed(_) => "recomputed",
            Self::Shared => "shared",
        }
    }
}

/// A problem with one entry (never with the whole cache).
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct CacheError {
    /// The file.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

fn cache_error(path: &Path, message: impl std::fmt::Display) -> CacheError {
    CacheError {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

/// The cache directory.
#[derive(Clone, Debug)]
pub struct Cache {
    root: PathBuf,
}

/// The three files of an entry.
#[derive(Clone, Debug)]
pub struct EntryPaths {
    /// The Parquet file.
    pub parquet: PathBuf,
    /// The manifest.
    pub manifest: PathBuf,
    /// The lock file.
    pub lock: PathBuf,
}

impl Cache {
    /// The cache at `root` (created on first write).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// Its directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Where the entry `key` of `stage` lives.
    pub fn paths(&self, stage: &str, key: &str) -> EntryPaths {
        let dir = self.root.join(stage);
        EntryPaths {
            parquet: dir.join(format!("{key}.parquet")),
            manifest: dir.join(format!("{key}.json")),
            lock: dir.join(format!("{key}.lock")),
        }
    }

    /// Whether a finished entry exists (its manifest does); contents not checked.
    pub fn has(&self, parts: &KeyParts) -> bool {
        self.paths(&parts.stage, &parts.key()).manifest.is_file()
    }

    /// Reads and checks an entry: `Ok(None)` when it does not exist, `Err` when it exists
    /// but is corrupt.
    pub fn read(&self, parts: &KeyParts) -> Result<Option<Table>, CacheError> {
        let key = parts.key();
        let p = self.paths(&parts.stage, &key);
        let manifest_text = match std::fs::read_to_string(&p.manifest) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(cache_error(&p.manifest, e)),
        };
        let m: Manifest = serde_json::from_str(&manifest_text)
            .map_err(|e| cache_error(&p.manifest, format!("unreadable manifest ({e})")))?;
        if m.key != key {
            return Err(cache_error(&p.manifest, "manifest of another key"));
        }
        self.load(&m).map(Some)
    }

    /// An entry's table, checked against its manifest: size, BLAKE3, the key in the
    /// file's metadata.
    fn load(&self, m: &Manifest) -> Result<Table, CacheError> {
        let p = self.paths(&m.parts.stage, &m.key);
        let bytes = std::fs::read(&p.parquet).map_err(|e| cache_error(&p.parquet, e))?;
        verify_bytes(&p.parquet, &bytes, m)?;
        let table = table_from_parquet(&bytes).map_err(|e| cache_error(&p.parquet, e))?;
        if table.meta_value("ackertrack.key") != Some(m.key.as_str()) {
            return Err(cache_error(&p.parquet, "its metadata holds another key"));
        }
        Ok(table)
    }

    /// The entry for `parts`, read from the cache or computed by `compute` (and then
    /// stored); with `force`, computed whatever the cache holds. `label` says what it is
    /// for in the manifest and in messages.
    pub fn get_or_compute<E: From<CacheError>>(
        &self,
        parts: &KeyParts,
        label: &str,
        force: bool,
        warn: &dyn Fn(String),
        compute: impl FnOnce() -> Result<Table, E>,
    ) -> Result<(Table, Status), E> {
        let mut corrupt = None;
        match if force { Ok(None) } else { self.read(parts) } {
            Ok(Some(t)) => return Ok((t, Status::Cached)),
            Ok(None) => {}
            Err(e) => {
                warn(format!(
                    "warning: {e}; recomputing {} of {label}",
                    parts.stage
                ));
                corrupt = Some(e.message);
            }
        }
        let key = parts.key();
        let p = self.paths(&parts.stage, &key);
        let dir = p.parquet.parent().expect("entries live in a stage folder");
        let new_root = !self.root.exists();
        std::fs::create_dir_all(dir).map_err(|e| cache_error(dir, e))?;
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&p.lock)
            .map_err(|e| cache_error(&p.lock, e))?;
        let waited = match lock.try_lock() {
            Ok(()) => false,
            Err(std::fs::TryLockError::WouldBlock) => {
                warn(format!(
                    "{} of {label}: another run is computing it; waiting",
                    parts.stage
                ));
                lock.lock().map_err(|e| cache_error(&p.lock, e))?;
                true
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(cache_error(&p.lock, e).into()),
        };
        // Whoever held the lock may have finished the entry.
        if !force && (waited || corrupt.is_none()) {
            if let Ok(Some(t)) = self.read(parts) {
                return Ok((t, Status::Shared));
            }
        }
        let table = match compute() {
            Ok(t) => t,
            Err(e) => {
                // Bad input leaves nothing behind: not the lock, not an empty folder.
                let _ = std::fs::remove_file(&p.lock);
                drop(lock);
                let _ = std::fs::remove_dir(dir);
                if new_root {
                    let _ = std::fs::remove_dir(&self.root);
                }
                return Err(e);
            }
        };
        let table = table.meta("ackertrack.key", key.clone()).meta(
            "ackertrack.stage",
            format!("{} v{}", parts.stage, parts.version),
        );
        let bytes = table_to_parquet(&table).map_err(|e| cache_error(&p.parquet, e))?;
        write_atomic(&p.parquet, |w| w.write_all(&bytes))
            .map_err(|e| cache_error(&p.parquet, e))?;
        let manifest = Manifest {
            key: key.clone(),
            parts: parts.clone(),
            label: label.to_string(),
            bytes: bytes.len() as u64,
            blake3: content_hash(&bytes),
        };
        let text = serde_json::to_string_pretty(&manifest).expect("manifests serialise");
        write_atomic(&p.manifest, |w| w.write_all(text.as_bytes()))
            .map_err(|e| cache_error(&p.manifest, e))?;
        drop(lock);
        Ok((
            table,
            match corrupt {
                Some(why) => Status::Recomputed(why),
                None => Status::Computed,
            },
        ))
    }

    /// Every manifest in the cache, with its path (unreadable ones as errors).
    pub fn manifests(&self) -> Vec<(PathBuf, Result<Manifest, String>)> {
        let mut out = Vec::new();
        for stage in read_dir_sorted(&self.root) {
            if !stage.is_dir() {
                continue;
            }
            for f in read_dir_sorted(&stage) {
                if f.extension().is_some_and(|e| e == "json") {
                    let m = std::fs::read_to_string(&f)
                        .map_err(|e| e.to_string())
                        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()));
                    out.push((f, m));
                }
            }
        }
        out
    }

    /// Every file in the stage folders.
    pub fn files(&self) -> Vec<PathBuf> {
        read_dir_sorted(&self.root)
            .into_iter()
            .filter(|d| d.is_dir())
            .flat_map(|d| read_dir_sorted(&d))
            .collect()
    }

    /// Checks one entry's Parquet file against its manifest.
    pub fn verify(&self, m: &Manifest) -> Result<(), CacheError> {
        self.load(m)?;
        if m.parts.key() != m.key {
            let p = self.paths(&m.parts.stage, &m.key);
            return Err(cache_error(&p.manifest, "its parts do not hash to its key"));
        }
        Ok(())
    }
}

fn verify_bytes(path: &Path, bytes: &[u8], m: &Manifest) -> Result<(), CacheError> {
    if bytes.len() as u64 != m.bytes {
        return Err(cache_error(
            path,
            format!(
                "truncated or overwritten ({} bytes, its manifest says {})",
                bytes.len(),
                m.bytes
            ),
        ));
    }
    if content_hash(bytes) != m.blake3 {
        return Err(cache_error(
            path,
            "corrupted (its content hash differs from its manifest's)",
        ));
    }
    Ok(())
}

fn read_dir_sorted(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::parquet::ColumnData;

    fn parts() -> KeyParts {
        KeyParts::new("fit", 1)
            .f64("noise_m", 1.0)
            .str("x", "y")
            .input("course", "abc")
    }

    #[test]
    fn keys_are_canonical_and_sensitive() {
        let a = parts();
        let b = KeyParts::new("fit", 1)
            .input("course", "abc")
            .str("x", "y")
            .f64("noise_m", 1.0);
        assert_eq!(a.key(), b.key(), "order of insertion does not matter");
        assert_ne!(a.key(), parts().f64("noise_m", 1.0 + 1e-15).key());
        assert_ne!(
            a.key(),
            KeyParts {
                version: 2,
                ..parts()
            }
            .key()
        );
        assert_ne!(a.key(), parts().input("course", "abd").key());
        assert_ne!(
            KeyParts::new("s", 1).f64("v", 0.0).key(),
            KeyParts::new("s", 1).f64("v", -0.0).key()
        );
    }

    #[test]
    fn store_read_and_detect_corruption() {
        let dir = std::env::temp_dir().join(format!("ackertrack-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cache = Cache::new(&dir);
        let table =
            || Ok::<_, CacheError>(Table::default().with("v_m", ColumnData::F64(vec![1.0, 2.5])));
        let warn = |_: String| {};
        let (t, s) = cache
            .get_or_compute(&parts(), "test", false, &warn, table)
            .unwrap();
        assert_eq!(s, Status::Computed);
        assert_eq!(t.f64s("v_m").unwrap(), vec![1.0, 2.5]);
        let (_, s) = cache
            .get_or_compute(&parts(), "test", false, &warn, table)
            .unwrap();
        assert_eq!(s, Status::Cached);
        // Truncate the file: detected, recomputed, and fine afterwards.
        let p = cache.paths("fit", &parts().key());
        let bytes = std::fs::read(&p.parquet).unwrap();
        std::fs::write(&p.parquet, &bytes[..bytes.len() / 2]).unwrap();
        assert!(cache.read(&parts()).is_err());
        let (t, s) = cache
            .get_or_compute(&parts(), "test", false, &warn, table)
            .unwrap();
        assert!(matches!(s, Status::Recomputed(_)), "{s:?}");
        assert_eq!(t.f64s("v_m").unwrap(), vec![1.0, 2.5]);
        assert_eq!(cache.read(&parts()).unwrap().unwrap().rows(), 2);
        // A Parquet file without its manifest was never finished.
        std::fs::remove_file(&p.manifest).unwrap();
        assert!(cache.read(&parts()).unwrap().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
