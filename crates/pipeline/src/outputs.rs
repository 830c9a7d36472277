//! Writes a run's outputs into a folder, each file atomically (a temporary file renamed into place); in a
//! run in a folder, an output the manifest shows would come out the same is left as it is.

use std::io::Write;
use std::path::Path;

use flyover_volume::write_atomically;

use flyover_camera::CameraPath;
use flyover_centerline::Centerline;
use flyover_mesh::SurfaceMesh;
use flyover_rings::Rings;
use flyover_split::Halves;
use flyover_volume::LumenMask;

use crate::cache::{Key, KeyChain, Manifest};
use crate::{ArcProfile, CoverageOutcome, PipelineError, Rendered, Run, Source};

/// Where outputs go: a folder and, for a run in a folder, the manifest of what is already there (with the
/// keys of this run's artifacts), so that a file that would be written with the same bytes is kept.
pub(crate) struct Outputs<'a> {
    dir: &'a Path,
    skip: Option<Skip<'a>>,
}

/// What lets an output be kept.
struct Skip<'a> {
    manifest: &'a mut Manifest,
    keys: &'a KeyChain,
    /// The outputs kept so far, relative to the folder.
    kept: &'a mut Vec<String>,
}

impl<'a> Outputs<'a> {
    /// Every file written, none kept.
    pub(crate) fn always(dir: &'a Path) -> Self {
        Self { dir, skip: None }
    }

    /// Files kept when `manifest` shows them current under `keys`; each kept one's name is added to
    /// `kept`, each written one is recorded in `manifest`.
    pub(crate) fn keeping(
        dir: &'a Path,
        manifest: &'a mut Manifest,
        keys: &'a KeyChain,
        kept: &'a mut Vec<String>,
    ) -> Self {
        Self { dir, skip: Some(Skip { manifest, keys, kept }) }
    }

    /// Runs one writer on `dir/name` (`name` relative, `/`-separated) unless the file is current: made
    /// from the artifacts `made_from` picks and still as written. Errors name the file.
    fn save<E: std::fmt::Display>(
        &mut self,
        name: &str,
        made_from: fn(&KeyChain) -> &Key,
        write: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<(), PipelineError> {
        let path = self.dir.join(name);
        if let Some(skip) = &mut self.skip {
            let key = made_from(skip.keys);
            if skip.manifest.is_current(name, key, &path) {
                skip.kept.push(name.to_owned());
                return Ok(());
            }
            write(&path).map_err(|e| output_error(&path, &e))?;
            return skip.manifest.record(name, key, &path).map_err(|e| output_error(&path, &e));
        }
        write(&path).map_err(|e| output_error(&path, &e))
    }

    /// Creates the folder `name` (relative; `""`: the output folder itself), for outputs to go in.
    fn create_dir(&self, name: &str) -> Result<(), PipelineError> {
        let dir = self.dir.join(name);
        std::fs::create_dir_all(&dir).map_err(|e| output_error(&dir, &e))
    }
}

/// Writes every output of `run` into `dir`, each stage's in turn ([`crate::run_in_folder`] writes the
/// same files stage by stage as it goes): `volume.nii.gz`, `mask.nii.gz` and `truth.json` (phantoms);
/// `centerline.csv` and `centerline.mrk.json`; `colon.obj`/`.stl`; `colon.glb` (rings coloured);
/// `halves.glb`; `cameras.json` (fly-over) and the two fly-through camera files; `frames/*.png` and
/// `flyover.gif` (when rendered); `coverage.glb` (fly-over's unseen patches), `coverage_flythrough.glb`
/// (two-way fly-through's) and `coverage_along.csv` (when coverage was measured); and `report.json`
/// last, so its presence says the rest is complete.
pub fn write_outputs(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    let out = &mut Outputs::always(dir);
    write_segment(out, &run.source, &run.lumen)?;
    write_centerline(out, &run.centerline)?;
    write_mesh(out, &run.mesh)?;
    write_rings(out, &run.mesh, &run.rings)?;
    write_split(out, &run.halves)?;
    write_cameras(out, &run.fly_over, &run.fly_through)?;
    if let Some(rendered) = &run.rendered {
        write_frames(out, rendered)?;
    }
    if let Some(coverage) = &run.coverage {
        write_coverage(out, &run.mesh, coverage)?;
    }
    write_report(run, dir)
}

/// `volume.nii.gz`, `mask.nii.gz`, and `truth.json` for a phantom (creating the folder).
pub(crate) fn write_segment(
    out: &mut Outputs<'_>,
    source: &Source,
    lumen: &LumenMask,
) -> Result<(), PipelineError> {
    out.create_dir("")?;
    out.save("volume.nii.gz", |k| &k.scan, |p| flyover_volume::write_nifti(source.scan(), p))?;
    out.save("mask.nii.gz", |k| &k.segment, |p| flyover_volume::write_nifti(lumen.mask(), p))?;
    if let Some(phantom) = source.phantom() {
        out.save("truth.json", |k| &k.scan, |p| write_text(p, &phantom.truth.to_json_string()))?;
    }
    Ok(())
}

/// `centerline.csv` and `centerline.mrk.json`.
pub(crate) fn write_centerline(out: &mut Outputs<'_>, centerline: &Centerline) -> Result<(), PipelineError> {
    out.save("centerline.csv", |k| &k.centerline, |p| flyover_centerline::save_csv(centerline, p))?;
    out.save("centerline.mrk.json", |k| &k.centerline, |p| flyover_centerline::save_markups(centerline, p))
}

/// `colon.obj` and `colon.stl`.
pub(crate) fn write_mesh(out: &mut Outputs<'_>, mesh: &SurfaceMesh) -> Result<(), PipelineError> {
    out.save("colon.obj", |k| &k.mesh, |p| flyover_mesh::write_obj(mesh, p))?;
    out.save("colon.stl", |k| &k.mesh, |p| flyover_mesh::write_stl(mesh, p))
}

/// `colon.glb`, coloured by ring (the rings' key covers the mesh's).
pub(crate) fn write_rings(
    out: &mut Outputs<'_>,
    mesh: &SurfaceMesh,
    rings: &Rings,
) -> Result<(), PipelineError> {
    out.save("colon.glb", |k| &k.rings, |p| flyover_rings::write_rings_glb(mesh, rings, p))
}

/// `halves.glb`.
pub(crate) fn write_split(out: &mut Outputs<'_>, halves: &Halves) -> Result<(), PipelineError> {
    out.save("halves.glb", |k| &k.split, |p| flyover_split::write_halves_glb(halves, p))
}

/// `cameras.json` (fly-over) and `cameras_flythrough_{antegrade,retrograde}.json`.
pub(crate) fn write_cameras(
    out: &mut Outputs<'_>,
    fly_over: &CameraPath,
    [antegrade, retrograde]: &[CameraPath; 2],
) -> Result<(), PipelineError> {
    let json = |path: &CameraPath, p: &Path| flyover_camera::write_cameras_json(path, p);
    out.save("cameras.json", |k| &k.camera, |p| json(fly_over, p))?;
    out.save("cameras_flythrough_antegrade.json", |k| &k.camera, |p| json(antegrade, p))?;
    out.save("cameras_flythrough_retrograde.json", |k| &k.camera, |p| json(retrograde, p))
}

/// `coverage.glb`, `coverage_flythrough.glb` and `coverage_along.csv` (the coverage key covers the
/// mesh's).
pub(crate) fn write_coverage(
    out: &mut Outputs<'_>,
    mesh: &SurfaceMesh,
    coverage: &CoverageOutcome,
) -> Result<(), PipelineError> {
    let colored = |colors: &[[u8; 4]], p: &Path| {
        flyover_mesh::write_glb(mesh, Some(flyover_mesh::Colors::PerTriangle(colors)), p)
    };
    out.save("coverage.glb", |k| &k.coverage, |p| colored(&coverage.flyover_colors, p))?;
    out.save("coverage_flythrough.glb", |k| &k.coverage, |p| colored(&coverage.flythrough_colors, p))?;
    out.save("coverage_along.csv", |k| &k.coverage, |p| write_text(p, &profiles_csv(&coverage.profiles)))
}

/// `report.json`, always written (it holds this run's timings).
pub(crate) fn write_report(run: &Run, dir: &Path) -> Result<(), PipelineError> {
    let report = serde_json::to_string_pretty(&run.report).expect("the report holds only plain data");
    let path = dir.join("report.json");
    write_text(&path, &report).map_err(|e| output_error(&path, &e))
}

/// `frames/{navigation}_{centerline index}.png` for every still, and `flyover.gif` when there is an
/// animation.
pub(crate) fn write_frames(out: &mut Outputs<'_>, rendered: &Rendered) -> Result<(), PipelineError> {
    if !rendered.stills.is_empty() {
        out.create_dir("frames")?;
        for still in &rendered.stills {
            let name = format!("frames/{}_{:05}.png", still.navigation, still.centerline_index);
            out.save(&name, |k| &k.render, |p| flyover_render::write_png(p, &still.image))?;
        }
    }
    if !rendered.animation.is_empty() {
        let delay = rendered.animation_delay_ms;
        out.save("flyover.gif", |k| &k.render, |p| flyover_render::write_gif(p, &rendered.animation, delay))?;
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

fn write_text(path: &Path, text: &str) -> std::io::Result<()> {
    write_atomically(path, |out| out.write_all(text.as_bytes()))
}

pub(crate) fn output_error(path: &Path, e: &dyn std::fmt::Display) -> PipelineError {
    PipelineError::Output { path: path.to_path_buf(), message: e.to_string() }
}
