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

/// Both made dicom-rs allocate and zero-fill what an element's length claims (libFuzzer: out-of-memory):
/// `oom-element-length`, an element claiming about 1.3 GB in a 604-byte file; `oom-unknown-vr-as-un`, an
/// invalid VR that dicom-rs reads as UN, so the next four value bytes became a 1.5 GB length;
/// `oom-fl-length-not-multiple-of-4`, a 26-byte FL value of which dicom-rs reads 24 bytes, so the next
/// element started two bytes early with a 775 MB length; `oom-meta-group-length`, a meta group whose
/// group length ends it before a stray non-0002 element (dicom-rs reads by the length, the check read by
/// group and so walked a different data set); `oom-u32-values`, an implicit-VR data set whose element
/// (0000,0000), UL by the dictionary, claims 206 bytes: dicom-rs reads 51 values and leaves two bytes,
/// so the stream shifts into a 1.3 GB length (the check now takes implicit VRs from the standard
/// dictionary); `oom-item-group-element`, an element (FFFE,FFFF) with a 4 GB length, which the check
/// took for a delimiter and so stopped at, while dicom-rs reads it as a value. Each is now refused by
/// the length check.
#[test]
fn dicom_crashes_are_typed_errors() {
    for case in cases("dicom").into_iter().filter(|c| !c.ends_with("panic-bits-stored")) {
        let result: Result<Volume<i16>, DicomError> = read_dicom_series(&case);
        assert!(
            matches!(&result, Err(DicomError::Unreadable { message, .. }) if message.starts_with("element (")),
            "{}: {result:?}",
            case.display()
        );
    }
}

/// `panic-bits-stored`: BitsStored 60432; dicom-pixeldata asserts 1 ≤ BitsStored ≤ 32 for the table it
/// rescales through (a panic, and 2³² entries would be 32 GiB). Now refused before decoding.
#[test]
fn dicom_bits_stored_beyond_16_is_unsupported() {
    let case = cases("dicom").into_iter().find(|c| c.ends_with("panic-bits-stored")).unwrap();
    let result: Result<Volume<i16>, DicomError> = read_dicom_series(&case);
    assert!(
        matches!(&result, Err(DicomError::Unsupported { what, .. }) if what.starts_with("BitsStored")),
        "{result:?}"
    );
}
