//! Writes a run's outputs into a folder, each file atomically (a temporary file renamed into place).

use std::io::Write;
use std::path::Path;

use flyover_volume::write_atomically;

use flyover_camera::CameraPath;
use flyover_centerline::Centerline;
use flyover_mesh::SurfaceMesh;
use flyover_rings::Rings;
use flyover_split::Halves;
use flyover_volume::LumenMask;

use crate::{ArcProfile, CoverageOutcome, PipelineError, Rendered, Run, Source};

/// Writes every output of `run` into `dir`, each stage's in turn ([`crate::run_in_folder`] writes the
/// same files stage by stage as it goes): `volume.nii.gz`, `mask.nii.gz` and `truth.json` (phantoms);
/// `centerline.csv` and `centerline.mrk.json`; `colon.obj`/`.stl`; `colon.glb` (rings coloured);
/// `halves.glb`; `cameras.json` (fly-over) and the two fly-through camera files; `frames/*.png` and
/// `flyover.gif` (when rendered); `coverage.glb` (fly-over's unseen patches), `coverage_flythrough.glb`
/// (two-way fly-through's) and `coverage_along.csv` (when coverage was measured); and `report.json`
/// last, so its presence says the rest is complete.
pub fn write_outputs(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    write_segment(dir, &run.source, &run.lumen)?;
    write_centerline(dir, &run.centerline)?;
    write_mesh(dir, &run.mesh)?;
    write_rings(dir, &run.mesh, &run.rings)?;
    write_split(dir, &run.halves)?;
    write_cameras(dir, &run.fly_over, &run.fly_through)?;
    if let Some(rendered) = &run.rendered {
        write_frames(rendered, dir)?;
    }
    if let Some(coverage) = &run.coverage {
        write_coverage(dir, &run.mesh, coverage)?;
    }
    write_report(run, dir)
}

/// `volume.nii.gz`, `mask.nii.gz`, and `truth.json` for a phantom (creating `dir`).
pub(crate) fn write_segment(dir: &Path, source: &Source, lumen: &LumenMask) -> Result<(), PipelineError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
    save(dir, "volume.nii.gz", |p| flyover_volume::write_nifti(source.scan(), p))?;
    save(dir, "mask.nii.gz", |p| flyover_volume::write_nifti(lumen.mask(), p))?;
    if let Some(phantom) = source.phantom() {
        save(dir, "truth.json", |p| write_text(p, &phantom.truth.to_json_string()))?;
    }
    Ok(())
}

/// `centerline.csv` and `centerline.mrk.json`.
pub(crate) fn write_centerline(dir: &Path, centerline: &Centerline) -> Result<(), PipelineError> {
    save(dir, "centerline.csv", |p| flyover_centerline::save_csv(centerline, p))?;
    save(dir, "centerline.mrk.json", |p| flyover_centerline::save_markups(centerline, p))
}

/// `colon.obj` and `colon.stl`.
pub(crate) fn write_mesh(dir: &Path, mesh: &SurfaceMesh) -> Result<(), PipelineError> {
    save(dir, "colon.obj", |p| flyover_mesh::write_obj(mesh, p))?;
    save(dir, "colon.stl", |p| flyover_mesh::write_stl(mesh, p))
}

/// `colon.glb`, coloured by ring.
pub(crate) fn write_rings(dir: &Path, mesh: &SurfaceMesh, rings: &Rings) -> Result<(), PipelineError> {
    save(dir, "colon.glb", |p| flyover_rings::write_rings_glb(mesh, rings, p))
}

/// `halves.glb`.
pub(crate) fn write_split(dir: &Path, halves: &Halves) -> Result<(), PipelineError> {
    save(dir, "halves.glb", |p| flyover_split::write_halves_glb(halves, p))
}

/// `cameras.json` (fly-over) and `cameras_flythrough_{antegrade,retrograde}.json`.
pub(crate) fn write_cameras(
    dir: &Path,
    fly_over: &CameraPath,
    [antegrade, retrograde]: &[CameraPath; 2],
) -> Result<(), PipelineError> {
    save(dir, "cameras.json", |p| flyover_camera::write_cameras_json(fly_over, p))?;
    save(dir, "cameras_flythrough_antegrade.json", |p| flyover_camera::write_cameras_json(antegrade, p))?;
    save(dir, "cameras_flythrough_retrograde.json", |p| flyover_camera::write_cameras_json(retrograde, p))
}

/// `coverage.glb`, `coverage_flythrough.glb` and `coverage_along.csv`.
pub(crate) fn write_coverage(
    dir: &Path,
    mesh: &SurfaceMesh,
    coverage: &CoverageOutcome,
) -> Result<(), PipelineError> {
    let colored = |colors: &[[u8; 4]], p: &Path| {
        flyover_mesh::write_glb(mesh, Some(flyover_mesh::Colors::PerTriangle(colors)), p)
    };
    save(dir, "coverage.glb", |p| colored(&coverage.flyover_colors, p))?;
    save(dir, "coverage_flythrough.glb", |p| colored(&coverage.flythrough_colors, p))?;
    save(dir, "coverage_along.csv", |p| write_text(p, &profiles_csv(&coverage.profiles)))
}

/// `report.json`.
pub(crate) fn write_report(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    let report = serde_json::to_string_pretty(&run.report).expect("the report holds only plain data");
    save(dir, "report.json", |p| write_text(p, &report))
}

/// `frames/{navigation}_{centerline index}.png` for every still, and `flyover.gif` when there is an
/// animation.
pub(crate) fn write_frames(rendered: &Rendered, dir: &Path) -> Result<(), PipelineError> {
    if !rendered.stills.is_empty() {
        let frames = dir.join("frames");
        std::fs::create_dir_all(&frames).map_err(|e| output_error(&frames, &e))?;
        for still in &rendered.stills {
            let name = format!("{}_{:05}.png", still.navigation, still.centerline_index);
            save(&frames, &name, |p| flyover_render::write_png(p, &still.image))?;
        }
    }
    if !rendered.animation.is_empty() {
        let delay = rendered.animation_delay_ms;
        save(dir, "flyover.gif", |p| flyover_render::write_gif(p, &rendered.animation, delay))?;
    }
    Ok(())
}

/// Coverage along the centerline, one row per navigation and bin: `navigation,start_mm,end_mm,area_mm2,
/// seen_area_mm2,percent` (percent empty for a bin without surface).
fn profiles_csv(profiles: &[ArcProfile]) -> String {
    let mut csv = String::from("navigation,start_mm,end_mm,area_mm2,seen_area_mm2,percent\n");
    for profile in profiles {
        for bin in &profile.bins {
            let percent = bin.percent().map_or(String::new(), |p| format!("{p:.3}"));
            csv += &format!(
                "{},{:.1},{:.1},{:.3},{:.3},{percent}\n",
                profile.navigation,
                bin.start_mm(),
                bin.end_mm(),
                bin.area_mm2(),
                bin.seen_area_mm2()
            );
        }
    }
    csv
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

pub(crate) fn output_error(path: &Path, e: &dyn std::fmt::Display) -> PipelineError {
    PipelineError::Output { path: path.to_path_buf(), message: e.to_string() }
}
