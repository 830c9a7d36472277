//! The cache folder: `<out>/cache/<stage>.bin`, looked up by stage and key, written atomically.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::{Artifact, CacheError, Key, MAX_HEADER_TO_KEY, Payload, decode_entry, encode_entry, header_is};

/// The cache of one output folder.
pub(crate) struct Store {
    dir: PathBuf,
}

/// What the cache holds for a stage.
pub(crate) enum Lookup {
    /// No entry.
    Missing,
    /// An entry for other inputs or parameters.
    Stale,
    /// An entry that could not be read or decoded.
    Unusable(CacheError),
    /// The stage's artifact.
    Found(Payload),
}

impl Store {
    /// The cache in `out/cache`.
    pub(crate) fn new(out: &Path) -> Self {
        Self { dir: out.join("cache") }
    }

    /// The folder.
    pub(crate) fn dir(&self) -> &Path {
        &self.dir
    }

    /// The entry file of `stage`.
    pub(crate) fn path(&self, stage: &str) -> PathBuf {
        self.dir.join(format!("{stage}.bin"))
    }

    /// The entry of `stage`, if it was made under `key`.
    pub(crate) fn lookup(&self, stage: &str, key: &Key) -> Lookup {
        let path = self.path(stage);
        let bytes = match std::fs::read(&path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Lookup::Missing,
            Err(source) => return Lookup::Unusable(CacheError::Read { path, source }),
        };
        match decode_entry(&bytes) {
            Err(source) => Lookup::Unusable(CacheError::Corrupt { path, source }),
            Ok(entry) if entry.stage != stage || entry.key != *key.as_bytes() => Lookup::Stale,
            Ok(entry) => Lookup::Found(entry.payload),
        }
    }

    /// Whether the entry of `stage` was made under `key`, by its header alone (the entry may still turn
    /// out corrupt when it is read).
    pub(crate) fn holds(&self, stage: &str, key: &Key) -> bool {
        let mut prefix = Vec::with_capacity(MAX_HEADER_TO_KEY);
        let read = std::fs::File::open(self.path(stage))
            .and_then(|file| file.take(MAX_HEADER_TO_KEY as u64).read_to_end(&mut prefix));
        read.is_ok() && header_is(&prefix, stage, key)
    }

    /// Stores `artifact` under `key`, atomically.
    pub(crate) fn save(&self, key: &Key, artifact: &Artifact<'_>) -> Result<(), CacheError> {
        let path = self.path(artifact.stage());
        let bytes = encode_entry(key, artifact);
        std::fs::create_dir_all(&self.dir)
            .and_then(|()| flyover_volume::write_atomically(&path, |out| out.write_all(&bytes)))
            .map_err(|source| CacheError::Write { path, source })
    }
}
