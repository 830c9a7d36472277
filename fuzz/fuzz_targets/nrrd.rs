//! Fuzz target: NRRD with attached data (one part), or a detached header and its data file (two
//! parts; see `flyover_fuzz::parts`), into a volume.
#![no_main]

use flyover_fuzz::parts;
use flyover_volume::{ReadLimits, Volume, read_nrrd_detached_from, read_nrrd_from};
use libfuzzer_sys::fuzz_target;

/// Small enough that a lying header cannot make an iteration slow, large enough for every seed.
const LIMITS: ReadLimits = ReadLimits { max_voxels: 1 << 16 };

fuzz_target!(|data: &[u8]| {
    // Any outcome but a panic, an abort or a runaway allocation is fine: errors are the expected answer.
    let _: Result<Volume<i16>, _> = match parts(data)[..] {
        [file] => read_nrrd_from(file, "fuzz.nrrd", &LIMITS),
        [header, data, ..] => read_nrrd_detached_from(header, data, "fuzz.nrrd", &LIMITS),
        [] => return,
    };
});
