//! Writes a run's outputs into a folder, each file atomically (a temporary file renamed into place).

use std::io::Write;
use std::path::Path;

use flyover_volume::write_atomically;

use crate::{PipelineError, Run};

/// Writes `volume.nii.gz`, `mask.nii.gz`, `centerline.csv`, `centerline.mrk.json`, `colon.glb` (rings
/// coloured), `colon.obj`/`.stl`, `halves.glb`, `cameras.json` (fly-over) and the two fly-through camera files,
/// `truth.json` (phantoms) and `report.json` into `dir`.
pub fn write_outputs(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
    let scan = run.source.scan();
    save(dir, "volume.nii.gz", |p| flyover_volume::write_nifti(scan, p))?;
    save(dir, "mask.nii.gz", |p| flyover_volume::write_nifti(run.lumen.mask(), p))?;
    save(dir, "centerline.csv", |p| flyover_centerline::save_csv(&run.centerline, p))?;
    save(dir, "centerline.mrk.json", |p| flyover_centerline::save_markups(&run.centerline, p))?;
    save(dir, "colon.glb", |p| flyover_rings::write_rings_glb(&run.mesh, &run.rings, p))?;
    save(dir, "halves.glb", |p| flyover_split::write_halves_glb(&run.halves, p))?;
    save(dir, "cameras.json", |p| flyover_camera::write_cameras_json(&run.fly_over, p))?;
    let [antegrade, retrograde] = &run.fly_through;
    save(dir, "cameras_flythrough_antegrade.json", |p| flyover_camera::write_cameras_json(antegrade, p))?;
    save(dir, "cameras_flythrough_retrograde.json", |p| flyover_camera::write_cameras_json(retrograde, p))?;
    save(dir, "colon.obj", |p| flyover_mesh::write_obj(&run.mesh, p))?;
    save(dir, "colon.stl", |p| flyover_mesh::write_stl(&run.mesh, p))?;
    if let Some(phantom) = run.source.phantom() {
        save(dir, "truth.json", |p| write_text(p, &phantom.truth.to_json_string()))?;
    }
    let report = serde_json::to_string_pretty(&run.report).expect("the report holds only plain data");
    save(dir, "report.json", |p| write_text(p, &report))
}

/// Runs one writer on `dir/name`, naming the file in its error.
fn save<E: std::fmt::Display>(
    dir: &Path,
    name: &str,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), PipelineError> {
    let path = dir.join(name);
    write(&path).map_err(|e| output_error(&path, &e))
}

fn write_text(path: &Path, text: &str) -> std::io::Result<()> {
    write_atomically(path, |out| out.write_all(text.as_bytes()))
}

fn output_error(path: &Path, e: &dyn std::fmt::Display) -> PipelineError {
    PipelineError::Output { path: path.to_path_buf(), message: e.to_string() }
}
