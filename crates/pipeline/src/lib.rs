//! `flyover-pipeline`: runs the stages in order, writes every output, and builds `report.json`.
//!
//! This is the one crate that does I/O on behalf of the stages: it reads the input (a scan or a
//! built-in phantom), hands typed artifacts from stage to stage, and writes what a user opens afterwards.
//! `cargo xtask pipeline` and the golden-file tests drive it.
//!
//! ```
//! use flyover_pipeline::{run_stages, Input, StageParams};
//! use flyover_phantom::{PhantomParams, Preset};
//!
//! let input = Input::Phantom(PhantomParams::preset(Preset::Small));
//! let run = run_stages(&input, &StageParams::default())?;
//! assert!(run.report.stages.segment.volume_ml > 10.0);
//! # Ok::<(), flyover_pipeline::PipelineError>(())
//! ```

// A run builds one input, one source and at most one error: their size never matters, so the lints that
// ask to box large variants would only add indirection.
#![allow(clippy::large_enum_variant, clippy::result_large_err)]

pub mod cache;
mod coverage;
mod frames;
mod outputs;
mod report;

use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use cache::{Artifact, CacheError, Key, KeyChain, Lookup, MANIFEST_FILE, Manifest, Payload, Store};
use flyover_camera::{CameraPath, Direction, FlyOverParams, FlyThroughParams};
use flyover_centerline::{Centerline, CenterlineParams, DistanceField};
use flyover_mesh::{MeshParams, SurfaceMesh};
use flyover_phantom::{Phantom, PhantomParams};
use flyover_render::{Scene, SceneBuilder};
use flyover_rings::{RingParams, Rings};
use flyover_split::{Halves, SplitParams};
use flyover_volume::{LumenMask, SegmentParams, Volume};

pub use coverage::{ArcProfile, CoverageOutcome, CoverageStageParams};
pub use frames::{FramedNavigations, RenderReport, RenderStageParams, Rendered, Still};
pub use outputs::write_outputs;
use outputs::{Outputs, output_error};
pub use report::{
    CacheNote, CacheReport, CameraReport, CenterlineReport, CoverageStageReport, InputReport, MeshReport,
    Report, RingsReport, SegmentReport, SplitReport, StageReports, TruthError, comparable_report,
};

/// What the pipeline runs on.
#[derive(Clone, Debug)]
pub enum Input {
    /// A built-in synthetic phantom (with ground truth).
    Phantom(PhantomParams),
    /// A scan in HU: a NIfTI, NRRD or MetaImage file, or a DICOM series folder.
    File(PathBuf),
}

/// Every stage's parameters. The render and coverage stages run when their parameters are given (the
/// default); without them a run stops after the cameras, for callers that only need the geometry.
#[derive(Clone, Debug)]
pub struct StageParams {
    /// Lumen segmentation.
    pub segment: SegmentParams,
    /// Centerline extraction.
    pub centerline: CenterlineParams,
    /// Surface extraction.
    pub mesh: MeshParams,
    /// Ring labelling.
    pub rings: RingParams,
    /// The split into two halves.
    pub split: SplitParams,
    /// Fly-over cameras.
    pub fly_over: FlyOverParams,
    /// Fly-through cameras (the direction is set per navigation: both run).
    pub fly_through: FlyThroughParams,
    /// Still frames and the fly-over animation (`None`: none rendered).
    pub render: Option<RenderStageParams>,
    /// Coverage of every navigation (`None`: not measured).
    pub coverage: Option<CoverageStageParams>,
}

impl Default for StageParams {
    fn default() -> Self {
        Self {
            segment: SegmentParams::default(),
            centerline: CenterlineParams::default(),
            mesh: MeshParams::default(),
            rings: RingParams::default(),
            split: SplitParams::default(),
            fly_over: FlyOverParams::default(),
            fly_through: FlyThroughParams::default(),
            render: Some(RenderStageParams::default()),
            coverage: Some(CoverageStageParams::default()),
        }
    }
}

impl StageParams {
    /// The defaults without the render and coverage stages: segmentation to cameras only.
    pub fn geometry_only() -> Self {
        Self { render: None, coverage: None, ..Self::default() }
    }
}

/// Why the pipeline stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The input scan could not be read (the reader's message names the file).
    #[error("cannot read the scan: {source}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: flyover_volume::ReadError,
    },
    /// The phantom parameters are invalid.
    #[error("phantom: {0}")]
    Phantom(#[from] flyover_phantom::PhantomError),
    /// Segmentation failed.
    #[error("segment: {0}")]
    Segment(#[from] flyover_volume::SegmentError),
    /// The distance field or the centerline failed.
    #[error("centerline: {0}")]
    Centerline(#[from] flyover_centerline::CenterlineError),
    /// The surface could not be extracted.
    #[error("mesh: {0}")]
    Mesh(#[from] flyover_mesh::MeshError),
    /// Ring labelling failed.
    #[error("rings: {0}")]
    Rings(#[from] flyover_rings::RingsError),
    /// The split failed.
    #[error("split: {0}")]
    Split(#[from] flyover_split::SplitError),
    /// A camera path could not be built.
    #[error("camera: {0}")]
    Camera(#[from] flyover_camera::CameraError),
    /// A camera could not become a view.
    #[error("render: {0}")]
    View(#[from] flyover_render::ViewError),
    /// Rendering failed.
    #[error("render: {0}")]
    Render(#[from] flyover_render::RenderError),
    /// Coverage could not be measured.
    #[error("coverage: {0}")]
    Coverage(#[from] flyover_coverage::CoverageError),
    /// The cache could not be written.
    #[error("{0}")]
    Cache(#[from] CacheError),
    /// An output could not be written.
    #[error("cannot write {path}: {message}")]
    Output {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Where the scan came from.
pub enum Source {
    /// A generated phantom: scan, ground truth and parameters.
    Phantom(Phantom),
    /// A scan read from a file.
    File {
        /// The file.
        path: PathBuf,
        /// The scan, HU.
        scan: Volume<i16>,
    },
}

impl Source {
    /// The scan, HU.
    pub fn scan(&self) -> &Volume<i16> {
        match self {
            Source::Phantom(p) => &p.scan,
            Source::File { scan, .. } => scan,
        }
    }

    /// The phantom, with its ground truth, when the input was one.
    pub fn phantom(&self) -> Option<&Phantom> {
        match self {
            Source::Phantom(p) => Some(p),
            Source::File { .. } => None,
        }
    }
}

/// Every artifact of one run, and the report describing it.
pub struct Run {
    /// The scan and where it came from.
    pub source: Source,
    /// The segmented lumen.
    pub lumen: LumenMask,
    /// Distance to the wall inside the lumen.
    pub distance: DistanceField,
    /// The centerline, rectum to caecum.
    pub centerline: Centerline,
    /// The lumen surface.
    pub mesh: SurfaceMesh,
    /// A 1 cm segment label per triangle.
    pub rings: Rings,
    /// The two halves.
    pub halves: Halves,
    /// Fly-over cameras (both halves).
    pub fly_over: CameraPath,
    /// Fly-through cameras, antegrade then retrograde.
    pub fly_through: [CameraPath; 2],
    /// Still frames and the fly-over animation, when rendered.
    pub rendered: Option<Rendered>,
    /// What the coverage stage found, when it ran.
    pub coverage: Option<CoverageOutcome>,
    /// Figures and timings.
    pub report: Report,
}

/// What a [`run_stages_observed`] observer is told, e.g. to show progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StageEvent {
    /// A stage starts (the one before it has finished): `load` (the phantom or the scan), `segment`,
    /// `centerline`, `mesh`, `rings`, `split`, `camera`, `scenes` (the BVHs render and coverage share),
    /// `render`, `coverage`; the last three only when they run. The surface is extracted during
    /// `centerline`, beside its path (which keeps only one core busy), so `mesh` may find it made; each
    /// stage's reported seconds are still its own work's.
    Started(&'static str),
    /// The stage that started last came from the cache instead of being computed.
    Loaded(&'static str),
    /// A run in a folder writes the outputs of the stage that finished last.
    Writing(&'static str),
}

/// The stages, in pipeline order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// Lumen segmentation.
    Segment,
    /// Distance field and centerline.
    Centerline,
    /// Surface extraction.
    Mesh,
    /// Ring labels.
    Rings,
    /// The two halves.
    Split,
    /// Camera paths.
    Camera,
    /// Still frames and the animation.
    Render,
    /// Coverage of every navigation.
    Coverage,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 8] = [
        Stage::Segment,
        Stage::Centerline,
        Stage::Mesh,
        Stage::Rings,
        Stage::Split,
        Stage::Camera,
        Stage::Render,
        Stage::Coverage,
    ];

    /// Its name in `report.json`, the cache and the command line.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Segment => "segment",
            Stage::Centerline => "centerline",
            Stage::Mesh => "mesh",
            Stage::Rings => "rings",
            Stage::Split => "split",
            Stage::Camera => "camera",
            Stage::Render => "render",
            Stage::Coverage => "coverage",
        }
    }
}

/// How one stage of a run went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageOutcome {
    /// The stage.
    pub stage: Stage,
    /// Whether its artifact came from the cache.
    pub cached: bool,
    /// Wall time, s: to compute it, or to load it.
    pub seconds: f64,
}

/// A run in an output folder ([`run_in_folder`]).
pub struct FolderRun {
    /// The stages that ran, in order.
    pub stages: Vec<StageOutcome>,
    /// What the cache said: entries that were stale, corrupt or left-over files removed.
    pub cache_notes: Vec<CacheNote>,
    /// The outputs left as they were (relative to the folder, `/`-separated): the manifest showed them
    /// made from the same artifacts, and they still held the bytes written then.
    pub kept_outputs: Vec<String>,
    /// The whole run, once it got as far as the cameras (earlier stops have no report).
    pub run: Option<Run>,
}

/// Runs every stage in memory; nothing is written (see [`write_outputs`]).
pub fn run_stages(input: &Input, params: &StageParams) -> Result<Run, PipelineError> {
    run_stages_observed(input, params, &mut |_| {})
}

/// [`run_stages`], telling `observe` as each stage starts.
pub fn run_stages_observed(
    input: &Input,
    params: &StageParams,
    observe: &mut dyn FnMut(StageEvent),
) -> Result<Run, PipelineError> {
    let mut driver =
        Driver { folder: None, observe, outcomes: Vec::new(), notes: Vec::new(), kept: Vec::new() };
    let run = driver.run(input, params, Stage::Coverage)?;
    Ok(run.expect("a run up to the last stage reaches the cameras"))
}

/// Runs the stages up to and including `until` in the folder `out`: each stage's artifact is taken from
/// `out/cache` when an entry made from the same input and parameters is there and sound, and otherwise
/// computed and stored there as soon as it is done; each stage's outputs are written as it finishes,
/// each followed by the outputs' manifest (`out/cache/outputs.json`), and `report.json` last, once the
/// run has reached the cameras. An output is left as it is when the manifest shows it was made from the same
/// artifacts (by their keys) and the file still holds the bytes written then ([`FolderRun::kept_outputs`]);
/// one deleted or changed since is written anew. A stale or corrupt entry (or manifest) is recomputed and
/// noted (in [`FolderRun::cache_notes`] and `report.json`'s `cache`); temporary files that a killed run
/// left behind are removed first, and so is an earlier `report.json`, whose presence says the outputs
/// beside it are complete.
pub fn run_in_folder(
    input: &Input,
    params: &StageParams,
    out: &Path,
    until: Stage,
    observe: &mut dyn FnMut(StageEvent),
) -> Result<FolderRun, PipelineError> {
    let store = Store::new(out);
    let mut notes = Vec::new();
    for dir in [out, &out.join("frames"), store.dir()] {
        let removed = flyover_volume::remove_stale_temporaries(dir).map_err(|e| output_error(dir, &e))?;
        notes.extend(removed.into_iter().map(|path| CacheNote {
            stage: None,
            file: path.display().to_string(),
            problem: "a temporary file left by an interrupted write: removed".to_owned(),
        }));
    }
    let report = out.join("report.json");
    match std::fs::remove_file(&report) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(output_error(&report, &e)),
        _ => {}
    }
    let manifest_path = store.dir().join(MANIFEST_FILE);
    let manifest = Manifest::load(&manifest_path).unwrap_or_else(|problem| {
        let (file, problem) =
            (manifest_path.display().to_string(), format!("{problem}: every output rewritten"));
        notes.push(CacheNote { stage: None, file, problem });
        Manifest::default()
    });
    let folder = Folder { store, dir: out, manifest, manifest_path };
    let mut driver = Driver { folder: Some(folder), observe, outcomes: Vec::new(), notes, kept: Vec::new() };
    let mut run = driver.run(input, params, until)?;
    let cache_notes = driver.notes;
    if let Some(run) = &mut run {
        run.report.cache = Some(CacheReport { notes: cache_notes.clone() });
        outputs::write_report(run, out)?;
    }
    Ok(FolderRun { stages: driver.outcomes, cache_notes, kept_outputs: driver.kept, run })
}

/// Runs every stage in the folder `out_dir`, reusing and filling its cache ([`run_in_folder`]), and
/// writes every output; returns the run.
pub fn run(input: &Input, params: &StageParams, out_dir: &Path) -> Result<Run, PipelineError> {
    let folder = run_in_folder(input, params, out_dir, Stage::Coverage, &mut |_| {})?;
    Ok(folder.run.expect("a run up to the last stage reaches the cameras"))
}

/// Runs the stages for [`run_stages_observed`] (in memory) and [`run_in_folder`] (with the cache and the
/// outputs).
struct Driver<'a> {
    /// The cache and the output folder, for a run in a folder.
    folder: Option<Folder<'a>>,
    observe: &'a mut dyn FnMut(StageEvent),
    outcomes: Vec<StageOutcome>,
    notes: Vec<CacheNote>,
    /// The outputs left as they were.
    kept: Vec<String>,
}

/// A run's output folder: its cache, and the manifest of the outputs in it.
struct Folder<'a> {
    store: Store,
    dir: &'a Path,
    manifest: Manifest,
    manifest_path: PathBuf,
}

impl Driver<'_> {
    fn run(
        &mut self,
        input: &Input,
        params: &StageParams,
        until: Stage,
    ) -> Result<Option<Run>, PipelineError> {
        (self.observe)(StageEvent::Started("load"));
        let source = load(input)?;
        let keys = self.folder.as_ref().map(|_| KeyChain::new(input, &source, params));
        let key = |pick: fn(&KeyChain) -> &Key| keys.as_ref().map(pick);
        let input_report = InputReport::new(&source);
        let truth = source.phantom().map(|p| &p.truth);

        let (lumen, seconds, cached) = self.stage(
            Stage::Segment,
            key(|k| &k.segment),
            || Ok(flyover_volume::segment(source.scan(), &params.segment)?),
            |payload| match payload {
                Payload::Segment(lumen) if same_grid(lumen.mask(), source.scan()) => Ok(lumen),
                _ => Err("the mask is not on the scan's grid".to_owned()),
            },
            |lumen| Artifact::Segment(lumen),
        )?;
        let segment = SegmentReport::new(&lumen, seconds, cached);
        self.write(Stage::Segment, keys.as_ref(), |out| outputs::write_segment(out, &source, &lumen))?;
        if until == Stage::Segment {
            return Ok(None);
        }

        // The surface needs only the mask: it is extracted beside the centerline's path, whose fast
        // marching keeps one core busy and leaves the other idle. Each stage's time is its own.
        let will_mesh = until >= Stage::Mesh && self.will_compute(Stage::Mesh, true, key(|k| &k.mesh));
        let mut early_mesh = None;
        let ((distance, centerline, distance_s), seconds, cached) = self.stage_timed(
            Stage::Centerline,
            key(|k| &k.centerline),
            || {
                let (distance, distance_s) = timed(|| flyover_centerline::distance_field(&lumen));
                let distance = distance?;
                let ((centerline, path_s), mesh) = rayon::join(
                    || timed(|| flyover_centerline::extract_centerline(&distance, &params.centerline)),
                    || {
                        will_mesh
                            .then(|| timed(|| flyover_mesh::extract(source.scan(), &lumen, &params.mesh)))
                    },
                );
                early_mesh = mesh;
                Ok(((distance, centerline?, distance_s), distance_s + path_s))
            },
            |payload| match payload {
                Payload::Centerline { distance_values, centerline } => {
                    let distance = DistanceField::from_lumen_values(&lumen, distance_values);
                    Ok((distance.map_err(|e| e.to_string())?, centerline, 0.0))
                }
                _ => Err(WRONG_PAYLOAD.to_owned()),
            },
            |(distance, centerline, _)| Artifact::Centerline { distance, centerline },
        )?;
        let centerline_report = CenterlineReport::new(&centerline, truth, distance_s, seconds, cached)?;
        self.write(Stage::Centerline, keys.as_ref(), |out| outputs::write_centerline(out, &centerline))?;
        if until == Stage::Centerline {
            return Ok(None);
        }

        let (extraction, seconds, cached) = self.stage_timed(
            Stage::Mesh,
            key(|k| &k.mesh),
            || {
                let (extraction, seconds) = early_mesh
                    .unwrap_or_else(|| timed(|| flyover_mesh::extract(source.scan(), &lumen, &params.mesh)));
                Ok((extraction?, seconds))
            },
            |payload| match payload {
                Payload::Mesh(extraction) => Ok(extraction),
                _ => Err(WRONG_PAYLOAD.to_owned()),
            },
            |e| Artifact::Mesh { mesh: &e.mesh, dropped: e.dropped },
        )?;
        let mesh_report = MeshReport::new(&extraction, seconds, cached);
        let mesh = extraction.mesh;
        self.write(Stage::Mesh, keys.as_ref(), |out| outputs::write_mesh(out, &mesh))?;
        if until == Stage::Mesh {
            return Ok(None);
        }

        let (rings, seconds, cached) = self.stage(
            Stage::Rings,
            key(|k| &k.rings),
            || Ok(flyover_rings::assign_rings(&mesh, &centerline, &distance, &params.rings)?),
            |payload| match payload {
                Payload::Rings { points, guard } => {
                    Rings::from_points(&mesh, &centerline, points, guard).map_err(|e| e.to_string())
                }
                _ => Err(WRONG_PAYLOAD.to_owned()),
            },
            |rings| Artifact::Rings(rings),
        )?;
        let rings_report = RingsReport { stats: flyover_rings::stats(&rings), seconds, cached };
        self.write(Stage::Rings, keys.as_ref(), |out| outputs::write_rings(out, &mesh, &rings))?;
        if until == Stage::Rings {
            return Ok(None);
        }

        let (halves, seconds, cached) = self.stage(
            Stage::Split,
            key(|k| &k.split),
            || Ok(flyover_split::split(&mesh, &centerline, &rings, &params.split)?),
            |payload| match payload {
                Payload::Split(cut) => Halves::from_parts(&mesh, &centerline, &rings, &params.split, cut)
                    .map_err(|e| e.to_string()),
                _ => Err(WRONG_PAYLOAD.to_owned()),
            },
            |halves| Artifact::Split(halves),
        )?;
        let split_report = SplitReport { stats: flyover_split::stats(&halves), seconds, cached };
        self.write(Stage::Split, keys.as_ref(), |out| outputs::write_split(out, &halves))?;
        if until == Stage::Split {
            return Ok(None);
        }

        let ((fly_over, fly_through), seconds, cached) = self.stage(
            Stage::Camera,
            key(|k| &k.camera),
            || cameras(&centerline, &halves, &rings, params),
            |payload| match payload {
                Payload::Camera { fly_over, fly_through } => Ok((fly_over, fly_through)),
                _ => Err(WRONG_PAYLOAD.to_owned()),
            },
            |(fly_over, fly_through)| Artifact::Camera { fly_over, fly_through },
        )?;
        let camera_report = CameraReport {
            navigations: [&fly_over, &fly_through[0], &fly_through[1]].map(flyover_camera::stats).to_vec(),
            seconds,
            cached,
        };
        self.write(Stage::Camera, keys.as_ref(), |out| outputs::write_cameras(out, &fly_over, &fly_through))?;

        let render = params.render.filter(|_| until >= Stage::Render);
        let coverage_params = params.coverage.filter(|_| until >= Stage::Coverage);
        // The BVHs take seconds on a large surface: built only for a stage that is computed. Whether one
        // will be is known from the entries' headers; an entry that still turns out unusable has its
        // stage build them when it needs them.
        let scenes = OnceCell::new();
        let coverage_computed =
            self.will_compute(Stage::Coverage, coverage_params.is_some(), key(|k| &k.coverage));
        if self.will_compute(Stage::Render, render.is_some(), key(|k| &k.render)) || coverage_computed {
            (self.observe)(StageEvent::Started("scenes"));
            scenes_of(&scenes, &mesh, &halves, coverage_computed)?;
        }
        let bvh_seconds = || scenes.get().map_or(0.0, |s: &Scenes<'_>| s.seconds);

        let rendered = render
            .map(|p| {
                let (mut rendered, seconds, cached) = self.stage(
                    Stage::Render,
                    key(|k| &k.render),
                    || {
                        frames::render_frames(
                            scenes_of(&scenes, &mesh, &halves, false)?,
                            &fly_over,
                            &fly_through,
                            &p,
                        )
                    },
                    |payload| match payload {
                        Payload::Render(rendered) => {
                            fits_centerline(&rendered, &centerline).map(|()| rendered)
                        }
                        _ => Err(WRONG_PAYLOAD.to_owned()),
                    },
                    |rendered| Artifact::Render(rendered),
                )?;
                if cached {
                    rendered.report.seconds = seconds;
                    rendered.report.bvh_seconds = bvh_seconds();
                }
                self.write(Stage::Render, keys.as_ref(), |out| outputs::write_frames(out, &rendered))?;
                Ok::<_, PipelineError>(rendered)
            })
            .transpose()?;

        let coverage = coverage_params
            .map(|p| {
                let (mut coverage, seconds, cached) = self.stage(
                    Stage::Coverage,
                    key(|k| &k.coverage),
                    || {
                        let inputs = coverage::CoverageInputs {
                            scenes: scenes_of(&scenes, &mesh, &halves, true)?,
                            mesh: &mesh,
                            centerline: &centerline,
                            rings: &rings,
                            halves: &halves,
                            fly_over: &fly_over,
                            fly_through: &fly_through,
                            split: &params.split,
                            fly_over_params: &params.fly_over,
                            truth,
                        };
                        coverage::measure(&inputs, &p)
                    },
                    |payload| match payload {
                        Payload::Coverage(outcome) => fits_mesh(&outcome, &mesh).map(|()| outcome),
                        _ => Err(WRONG_PAYLOAD.to_owned()),
                    },
                    |coverage| Artifact::Coverage(coverage),
                )?;
                if cached {
                    coverage.report.seconds = seconds;
                }
                self.write(Stage::Coverage, keys.as_ref(), |out| {
                    outputs::write_coverage(out, &mesh, &coverage)
                })?;
                Ok::<_, PipelineError>((coverage, cached))
            })
            .transpose()?;
        let (coverage, coverage_report) = match coverage {
            Some((c, cached)) => {
                let report = CoverageStageReport { figures: c.report.clone(), cached };
                (Some(c), Some(report))
            }
            None => (None, None),
        };

        let stages = StageReports {
            segment,
            centerline: centerline_report,
            mesh: mesh_report,
            rings: rings_report,
            split: split_report,
            camera: camera_report,
            render: rendered.as_ref().map(|r| r.report),
            coverage: coverage_report,
        };
        let report = Report { input: input_report, stages, cache: None };
        Ok(Some(Run {
            source,
            lumen,
            distance,
            centerline,
            mesh,
            rings,
            halves,
            fly_over,
            fly_through,
            rendered,
            coverage,
            report,
        }))
    }

    /// Announces `stage`, then loads its artifact from the cache when the cache holds a sound entry under
    /// `key` that `rebuild` accepts, and otherwise computes it (and, in a folder, stores it). Returns the
    /// artifact, the stage's wall time and whether it came from the cache.
    fn stage<T>(
        &mut self,
        stage: Stage,
        key: Option<&Key>,
        compute: impl FnOnce() -> Result<T, PipelineError>,
        rebuild: impl FnOnce(Payload) -> Result<T, String>,
        artifact: impl FnOnce(&T) -> Artifact<'_>,
    ) -> Result<(T, f64, bool), PipelineError> {
        let timed_compute = || {
            let (computed, seconds) = timed(compute);
            Ok((computed?, seconds))
        };
        self.stage_timed(stage, key, timed_compute, rebuild, artifact)
    }

    /// [`Driver::stage`] for a stage whose computation times itself: `compute` gives the artifact and the
    /// seconds it took, which is not the wall time of the call when part of it ran beside another
    /// stage.
    fn stage_timed<T>(
        &mut self,
        stage: Stage,
        key: Option<&Key>,
        compute: impl FnOnce() -> Result<(T, f64), PipelineError>,
        rebuild: impl FnOnce(Payload) -> Result<T, String>,
        artifact: impl FnOnce(&T) -> Artifact<'_>,
    ) -> Result<(T, f64, bool), PipelineError> {
        let name = stage.name();
        (self.observe)(StageEvent::Started(name));
        let started = Instant::now();
        let store = self.folder.as_ref().map(|f| &f.store);
        if let (Some(store), Some(key)) = (store, key) {
            let unusable = match store.lookup(name, key) {
                Lookup::Missing => None,
                Lookup::Stale => Some("made from other inputs or parameters: recomputed".to_owned()),
                Lookup::Unusable(e) => Some(format!("{e}: recomputed")),
                Lookup::Found(payload) => match rebuild(payload) {
                    Ok(artifact) => {
                        (self.observe)(StageEvent::Loaded(name));
                        let seconds = started.elapsed().as_secs_f64();
                        self.outcome(stage, seconds, true);
                        return Ok((artifact, seconds, true));
                    }
                    Err(message) => {
                        let path = store.path(name);
                        Some(format!("{}: recomputed", CacheError::Mismatch { path, message }))
                    }
                },
            };
            let file = store.path(name).display().to_string();
            self.notes.extend(unusable.map(|problem| CacheNote { stage: Some(name), file, problem }));
        }
        let (computed, seconds) = compute()?;
        if let (Some(store), Some(key)) = (self.folder.as_ref().map(|f| &f.store), key) {
            store.save(key, &artifact(&computed))?;
        }
        self.outcome(stage, seconds, false);
        Ok((computed, seconds, false))
    }

    fn outcome(&mut self, stage: Stage, seconds: f64, cached: bool) {
        self.outcomes.push(StageOutcome { stage, cached, seconds });
    }

    /// Whether `stage`, when it `runs`, will be computed rather than loaded: always in memory, and in a
    /// folder unless the cache's entry for it was made under `key` (by its header).
    fn will_compute(&self, stage: Stage, runs: bool, key: Option<&Key>) -> bool {
        runs && match (&self.folder, key) {
            (Some(folder), Some(key)) => !folder.store.holds(stage.name(), key),
            _ => true,
        }
    }

    /// In a folder, writes the outputs of `stage`, keeping those the manifest shows current under `keys`,
    /// then saves the manifest if that changed it.
    fn write(
        &mut self,
        stage: Stage,
        keys: Option<&KeyChain>,
        write: impl FnOnce(&mut Outputs<'_>) -> Result<(), PipelineError>,
    ) -> Result<(), PipelineError> {
        match (&mut self.folder, keys) {
            (Some(folder), Some(keys)) => {
                (self.observe)(StageEvent::Writing(stage.name()));
                write(&mut Outputs::keeping(folder.dir, &mut folder.manifest, keys, &mut self.kept))?;
                let path = &folder.manifest_path;
                folder.manifest.save_if_changed(path).map_err(|e| output_error(path, &e))
            }
            _ => Ok(()),
        }
    }
}

/// What a rebuild says when an entry holds another stage's payload (the name in its header is checked
/// first, so only a bug makes this).
const WRONG_PAYLOAD: &str = "the entry holds another stage's artifact";

/// Whether loaded frames belong to this centerline (each is at one of its points).
fn fits_centerline(rendered: &Rendered, centerline: &Centerline) -> Result<(), String> {
    match rendered.stills.iter().find(|s| s.centerline_index >= centerline.len()) {
        Some(s) => {
            Err(format!("a frame at point {} of a {}-point centerline", s.centerline_index, centerline.len()))
        }
        None => Ok(()),
    }
}

/// Whether a loaded coverage colours this surface (one colour per triangle).
fn fits_mesh(outcome: &CoverageOutcome, mesh: &SurfaceMesh) -> Result<(), String> {
    let triangles = mesh.triangle_count();
    match [outcome.flyover_colors.len(), outcome.flythrough_colors.len()]
        .into_iter()
        .find(|&n| n != triangles)
    {
        Some(n) => Err(format!("{n} colours for a surface of {triangles} triangles")),
        None => Ok(()),
    }
}

/// Whether a mask lies on the scan's grid.
fn same_grid(mask: &Volume<u8>, scan: &Volume<i16>) -> bool {
    mask.dims() == scan.dims() && mask.geometry() == scan.geometry()
}

/// The fly-over and both fly-throughs.
fn cameras(
    centerline: &Centerline,
    halves: &Halves,
    rings: &Rings,
    params: &StageParams,
) -> Result<(CameraPath, [CameraPath; 2]), PipelineError> {
    let fly_over = flyover_camera::fly_over(centerline, halves, rings, &params.fly_over)?;
    let through = |direction| {
        flyover_camera::fly_through(centerline, halves, &FlyThroughParams { direction, ..params.fly_through })
    };
    Ok((fly_over, [through(Direction::Antegrade)?, through(Direction::Retrograde)?]))
}

/// The ray-casting scenes (BVHs) of the whole surface and of the two halves, built once for rendering
/// and coverage.
pub(crate) struct Scenes<'m> {
    whole: Scene<'m>,
    halves: [Scene<'m>; 2],
    /// Time to build them, s.
    seconds: f64,
}

/// The scenes in `cell`, built (and timed) there on first use; with `walks` (the coverage stage will walk
/// on the halves) the halves' walk tables made too.
fn scenes_of<'c, 'm>(
    cell: &'c OnceCell<Scenes<'m>>,
    mesh: &'m SurfaceMesh,
    halves: &'m Halves,
    walks: bool,
) -> Result<&'c Scenes<'m>, PipelineError> {
    if let Some(scenes) = cell.get() {
        return Ok(scenes);
    }
    let started = Instant::now();
    let [h1, h2] = halves.halves();
    // The whole surface has as many triangles as both halves: one core builds it while the other builds
    // the halves (obvhs's own threads leave most of each build serial). When the halves are done first
    // (on the clinical phantom in two of three runs, by 0.09-0.23 s of about 0.65), that core makes what
    // the coverage stage's walks on them need (0.025-0.06 s) while the whole is still being built: work
    // the coverage stage would otherwise do in its busiest phase. Whichever core makes them, they are the
    // same.
    let whole_built = AtomicBool::new(false);
    let mut builder = SceneBuilder::new();
    let (whole, halves) = rayon::join(
        || {
            let whole = Scene::new(mesh);
            whole_built.store(true, Ordering::Relaxed);
            whole
        },
        || {
            let halves = [builder.build(h1.mesh())?, builder.build(h2.mesh())?];
            // Only while the other core is still building: once the whole is there, these would delay
            // the next stage instead.
            for half in halves.iter().take_while(|_| walks && !whole_built.load(Ordering::Relaxed)) {
                half.prepare_walks();
            }
            Ok::<_, flyover_render::RenderError>(halves)
        },
    );
    let (whole, halves) = (whole?, halves?);
    let seconds = started.elapsed().as_secs_f64();
    Ok(cell.get_or_init(|| Scenes { whole, halves, seconds }))
}

/// Runs `f`, returning its result and its wall time in seconds.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let started = Instant::now();
    let out = f();
    (out, started.elapsed().as_secs_f64())
}

fn load(input: &Input) -> Result<Source, PipelineError> {
    match input {
        Input::Phantom(p) => Ok(Source::Phantom(flyover_phantom::generate(p)?)),
        Input::File(path) => {
            let scan = flyover_volume::read_volume::<i16>(path)
                .map_err(|source| PipelineError::Input { path: path.clone(), source })?;
            Ok(Source::File { path: path.clone(), scan })
        }
    }
}
