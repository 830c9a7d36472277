//! The outputs' manifest, `<out>/cache/outputs.json`: for every output file a run in a folder wrote, the
//! key of the artifacts it was made from and the SHA-256 of the bytes written. A rerun leaves a file as it
//! is when it would be made from the same artifacts and still holds those bytes, so a cached rerun does
//! not rewrite (or re-encode) what would come out the same; an output edited or deleted since is written
//! anew. It is saved after each stage's outputs, so a killed run loses no record of what it wrote.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::Key;

/// The manifest's file name in the cache folder.
pub(crate) const MANIFEST_FILE: &str = "outputs.json";

/// What is known of each output, by its path relative to the output folder (`/`-separated).
#[derive(Debug, Default, Serialize, Deserialize)]
pub(crate) struct Manifest {
    files: BTreeMap<String, Record>,
    /// Whether a record changed since the manifest was loaded or saved.
    #[serde(skip)]
    changed: bool,
}

/// One output file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Record {
    /// The key of the stage artifacts it was made from, hex.
    made_from: String,
    /// SHA-256 of its bytes as written, hex.
    sha256: String,
}

impl Manifest {
    /// The manifest at `path`: empty when there is none; an unreadable or malformed one is an error (the
    /// caller notes it and starts afresh, which only costs rewriting the outputs).
    pub(crate) fn load(path: &Path) -> Result<Self, String> {
        match std::fs::read(path) {
            Ok(bytes) => serde_json::from_slice(&bytes).map_err(|e| e.to_string()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Whether `file` (at `name` in the folder) was written from artifacts of key `made_from` and still
    /// holds the bytes written then.
    pub(crate) fn is_current(&self, name: &str, made_from: &Key, file: &Path) -> bool {
        let Some(record) = self.files.get(name) else { return false };
        record.made_from == made_from.hex() && file_sha256(file).is_ok_and(|digest| record.sha256 == digest)
    }

    /// Records that `file` (at `name`) was just written from artifacts of key `made_from`.
    pub(crate) fn record(&mut self, name: &str, made_from: &Key, file: &Path) -> std::io::Result<()> {
        let record = Record { made_from: made_from.hex(), sha256: file_sha256(file)? };
        let previous = self.files.insert(name.to_owned(), record.clone());
        self.changed |= previous != Some(record);
        Ok(())
    }

    /// Writes the manifest to `path` (creating its folder), atomically, if a record changed since it was
    /// loaded or last saved.
    pub(crate) fn save_if_changed(&mut self, path: &Path) -> std::io::Result<()> {
        if !self.changed {
            return Ok(());
        }
        let text = serde_json::to_string_pretty(self).expect("the manifest holds only strings");
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        flyover_volume::write_atomically(path, |out| out.write_all(text.as_bytes()))?;
        self.changed = false;
        Ok(())
    }
}

/// SHA-256 of a file, read in pieces, hex.
fn file_sha256(path: &Path) -> std::io::Result<String> {
    let mut hasher = Sha256::new();
    std::io::copy(&mut std::fs::File::open(path)?, &mut hasher)?;
    Ok(format!("{:x}", hasher.finalize()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_current_only_under_its_key_and_with_its_bytes() {
        let dir = std::env::temp_dir().join(format!("flyover-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (file, path) = (dir.join("a.txt"), dir.join(MANIFEST_FILE));
        let (key, other) = (Key::for_tests(1), Key::for_tests(2));
        std::fs::write(&file, b"made").unwrap();
        let mut manifest = Manifest::load(&path).unwrap();
        assert!(!manifest.is_current("a.txt", &key, &file), "nothing recorded yet");
        manifest.record("a.txt", &key, &file).unwrap();
        manifest.save_if_changed(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        manifest.save_if_changed(&path).unwrap();
        assert!(!path.exists(), "saved only when a record changed");
        manifest.record("a.txt", &key, &file).unwrap();
        manifest.save_if_changed(&path).unwrap();
        assert!(!path.exists(), "the same record again changes nothing");
        manifest.record("a.txt", &other, &file).unwrap();
        manifest.record("a.txt", &key, &file).unwrap();
        manifest.save_if_changed(&path).unwrap();

        let manifest = Manifest::load(&path).unwrap();
        assert!(manifest.is_current("a.txt", &key, &file));
        assert!(!manifest.is_current("a.txt", &other, &file), "made from other artifacts");
        assert!(!manifest.is_current("b.txt", &key, &file), "another output");
        std::fs::write(&file, b"edited").unwrap();
        assert!(!manifest.is_current("a.txt", &key, &file), "edited since");
        std::fs::remove_file(&file).unwrap();
        assert!(!manifest.is_current("a.txt", &key, &file), "deleted since");

        std::fs::write(&path, b"{ not json").unwrap();
        assert!(Manifest::load(&path).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
