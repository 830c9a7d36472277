//! Cache keys: SHA-256 of the format version, the stage, the keys of the artifacts it reads and its
//! parameters, so an entry is found again exactly when everything it was computed from is the same.
//! Parameters are hashed as their `Debug` text: `f64`'s `Debug` round-trips, and a field added to a
//! parameter struct changes the text, so old entries are recomputed rather than misread.

use sha2::{Digest, Sha256};

use crate::{Input, Source, StageParams};

use super::FORMAT_VERSION;

/// A content hash.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Key([u8; 32]);

impl Key {
    pub(crate) fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// The key as lowercase hex, for text files.
    pub(crate) fn hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// A key of `n` repeated, for tests of what stores keys.
    #[cfg(test)]
    pub(crate) fn for_tests(n: u8) -> Self {
        Self([n; 32])
    }

    /// The key of a stage reading `inputs` with parameters `params`.
    fn derive(stage: &str, inputs: &[&Key], params: &str) -> Self {
        let mut h = Sha256::new();
        h.update(FORMAT_VERSION.to_le_bytes());
        length_prefixed(&mut h, stage.as_bytes());
        for input in inputs {
            h.update(input.0);
        }
        length_prefixed(&mut h, params.as_bytes());
        Self(h.finalize().into())
    }
}

fn length_prefixed(h: &mut Sha256, bytes: &[u8]) {
    h.update((bytes.len() as u64).to_le_bytes());
    h.update(bytes);
}

/// Every cached stage's key for one input and one set of parameters.
pub(crate) struct KeyChain {
    /// The input's identity (the scan, and a phantom's ground truth).
    pub(crate) scan: Key,
    pub(crate) segment: Key,
    pub(crate) centerline: Key,
    pub(crate) mesh: Key,
    pub(crate) rings: Key,
    pub(crate) split: Key,
    pub(crate) camera: Key,
    pub(crate) render: Key,
    pub(crate) coverage: Key,
}

impl KeyChain {
    /// The keys of `source` (made from `input`) with `params`. Each stage's key covers the artifacts it
    /// reads: the mesh reads the scan and the mask, the rings the mesh, the centerline and its distance
    /// field, the split those and the rings, the cameras the centerline, the rings and the halves; the
    /// frames are cast against the surface and the halves from the cameras, and coverage reads all of
    /// those and the ground truth's polyps (part of the input), and splits anew at 90° with the split's
    /// and the fly-over's parameters.
    pub(crate) fn new(input: &Input, source: &Source, params: &StageParams) -> Self {
        let scan = input_key(input, source);
        let segment = Key::derive("segment", &[&scan], &format!("{:?}", params.segment));
        let centerline = Key::derive("centerline", &[&segment], &format!("{:?}", params.centerline));
        let mesh = Key::derive("mesh", &[&scan, &segment], &format!("{:?}", params.mesh));
        let rings = Key::derive("rings", &[&mesh, &centerline], &format!("{:?}", params.rings));
        let split = Key::derive("split", &[&mesh, &centerline, &rings], &format!("{:?}", params.split));
        let cameras = format!("{:?} {:?}", params.fly_over, params.fly_through);
        let camera = Key::derive("camera", &[&centerline, &rings, &split], &cameras);
        let render = Key::derive("render", &[&mesh, &split, &camera], &format!("{:?}", params.render));
        let coverage = Key::derive(
            "coverage",
            &[&scan, &mesh, &centerline, &rings, &split, &camera],
            &format!("{:?} {:?} {:?}", params.coverage, params.split, params.fly_over),
        );
        Self { scan, segment, centerline, mesh, rings, split, camera, render, coverage }
    }
}

/// The input's identity: a phantom by its parameters (it is a pure function of them), a scan by its
/// decoded voxels and grid (whatever file or DICOM folder they came from).
fn input_key(input: &Input, source: &Source) -> Key {
    match input {
        Input::Phantom(params) => Key::derive("phantom", &[], &format!("{params:?}")),
        Input::File(_) => {
            let scan = source.scan();
            let mut h = Sha256::new();
            h.update(format!("{:?} {:?}", scan.dims(), scan.geometry()).as_bytes());
            // In chunks: one byte buffer of a whole scan would double its memory for a moment.
            let mut buffer = Vec::with_capacity(1 << 16);
            for chunk in scan.as_slice().chunks(1 << 15) {
                buffer.clear();
                buffer.extend(chunk.iter().flat_map(|v| v.to_le_bytes()));
                h.update(&buffer);
            }
            Key::derive("scan", &[&Key(h.finalize().into())], "")
        }
    }
}
