//! Writes a run's outputs into a folder, each file atomically (a temporary file renamed into place).

use std::path::Path;

use flyover_volume::write_atomically;

use crate::{PipelineError, Run};

/// Writes `volume.nii.gz`, `mask.nii.gz`, `truth.json` (phantoms) and `report.json` into `dir`.
pub fn write_outputs(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
    let nifti = |name: &str, f: &dyn Fn(&Path) -> Result<(), flyover_volume::NiftiError>| {
        let path = dir.join(name);
        f(&path).map_err(|e| output_error(&path, &e))
    };
    nifti("volume.nii.gz", &|p| flyover_volume::write_nifti(run.source.scan(), p))?;
    nifti("mask.nii.gz", &|p| flyover_volume::write_nifti(run.lumen.mask(), p))?;
    if let Some(phantom) = run.source.phantom() {
        write_text(&dir.join("truth.json"), &phantom.truth.to_json_string())?;
    }
    let report = serde_json::to_string_pretty(&run.report).expect("the report holds only plain data");
    write_text(&dir.join("report.json"), &report)
}

/// Writes `text` to `path` through a temporary sibling, so a crash never leaves half a file.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), PipelineError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, path)).map_err(|e| output_error(path, &e))
}

fn output_error(path: &Path, e: &dyn std::fmt::Display) -> PipelineError {
    PipelineError::Output { path: path.to_path_buf(), message: e.to_string() }
}
