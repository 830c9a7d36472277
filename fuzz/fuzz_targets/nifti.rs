//! Fuzz target: NIfTI-1 bytes, plain or gzip (the reader tells them apart by content), into a volume.
#![no_main]

use flyover_volume::{ReadLimits, Volume, read_nifti_from};
use libfuzzer_sys::fuzz_target;

/// Small enough that a lying header cannot make an iteration slow, large enough for every seed.
const LIMITS: ReadLimits = ReadLimits { max_voxels: 1 << 16 };

fuzz_target!(|data: &[u8]| {
    // Any outcome but a panic, an abort or a runaway allocation is fine: errors are the expected answer.
    let _: Result<Volume<i16>, _> = read_nifti_from(data, "fuzz.nii", &LIMITS);
});
