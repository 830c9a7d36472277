//! Inputs that crashed a fuzz target (`cargo xtask fuzz`), kept as the files they stand for under
//! `fixtures/fuzz/<target>/`: each must now be a typed error, read through the public path reader.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use flyover_volume::{DicomError, Volume, read_dicom_series};

fn cases(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/fuzz").join(target);
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    cases.sort();
    assert!(!cases.is_empty(), "no regression inputs under {}", dir.display());
    cases
}

/// `oom-element-length`: a slice whose element claims about 1.3 GB in a 604-byte file; dicom-rs
/// allocated and zeroed the claimed length before reading it (libFuzzer: out-of-memory).
#[test]
fn dicom_crashes_are_typed_errors() {
    for case in cases("dicom") {
        let result: Result<Volume<i16>, DicomError> = read_dicom_series(&case);
        assert!(
            matches!(&result, Err(DicomError::Unreadable { message, .. }) if message.contains("claims")),
            "{}: {result:?}",
            case.display()
        );
    }
}
