//! Fuzz target: DICOM series assembly from up to eight files in memory (the parts of the input; see
//! `flyover_fuzz::parts`) into a volume.
#![no_main]

use std::path::{Path, PathBuf};

use flyover_fuzz::parts;
use flyover_volume::{DicomOptions, ReadLimits, Volume, read_dicom_series_from};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let files = parts(data);
    let names: Vec<PathBuf> = (0..files.len()).map(|at| PathBuf::from(format!("{at}.dcm"))).collect();
    let files: Vec<(&Path, &[u8])> = names.iter().map(PathBuf::as_path).zip(files).collect();
    // Small enough that a lying header cannot make an iteration slow, large enough for every seed.
    let options = DicomOptions { limits: ReadLimits { max_voxels: 1 << 16 }, ..DicomOptions::default() };
    // Any outcome but a panic, an abort or a runaway allocation is fine: errors are the expected answer.
    let _: Result<Volume<i16>, _> = read_dicom_series_from(Path::new("fuzz"), &files, &options);
});
