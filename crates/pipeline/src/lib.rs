//! `flyover-pipeline`: runs the stages in order, writes every output, and builds `report.json`.
//!
//! This is the one crate that does I/O on behalf of the stages: it reads the input (a NIfTI scan or a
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

mod outputs;
mod report;

use std::path::{Path, PathBuf};
use std::time::Instant;

use flyover_phantom::{Phantom, PhantomParams};
use flyover_volume::{LumenMask, SegmentParams, Volume};

pub use outputs::write_outputs;
pub use report::{InputReport, Report, SegmentReport, StageReports};

/// What the pipeline runs on.
#[derive(Clone, Debug)]
pub enum Input {
    /// A built-in synthetic phantom (with ground truth).
    Phantom(PhantomParams),
    /// A NIfTI scan in HU.
    Nifti(PathBuf),
}

/// Every stage's parameters.
#[derive(Clone, Debug, Default)]
pub struct StageParams {
    /// Lumen segmentation.
    pub segment: SegmentParams,
}

/// Why the pipeline stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The input scan could not be read.
    #[error("cannot read scan {path}: {source}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: flyover_volume::NiftiError,
    },
    /// The phantom parameters are invalid.
    #[error("phantom: {0}")]
    Phantom(#[from] flyover_phantom::PhantomError),
    /// Segmentation failed.
    #[error("segment: {0}")]
    Segment(#[from] flyover_volume::SegmentError),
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
    /// Figures and timings.
    pub report: Report,
}

/// Runs every stage in memory; nothing is written (see [`write_outputs`]).
pub fn run_stages(input: &Input, params: &StageParams) -> Result<Run, PipelineError> {
    let source = load(input)?;
    let input_report = InputReport::new(&source);
    let started = Instant::now();
    let lumen = flyover_volume::segment(source.scan(), &params.segment)?;
    let segment = SegmentReport::new(&lumen, started.elapsed().as_secs_f64());
    let report = Report { input: input_report, stages: StageReports { segment } };
    Ok(Run { source, lumen, report })
}

fn load(input: &Input) -> Result<Source, PipelineError> {
    match input {
        Input::Phantom(p) => Ok(Source::Phantom(flyover_phantom::generate(p)?)),
        Input::Nifti(path) => {
            let scan = flyover_volume::read_nifti::<i16>(path)
                .map_err(|source| PipelineError::Input { path: path.clone(), source })?;
            Ok(Source::File { path: path.clone(), scan })
        }
    }
}

/// Runs the stages and writes every output into `out_dir`, returning the run.
pub fn run(input: &Input, params: &StageParams, out_dir: &Path) -> Result<Run, PipelineError> {
    let run = run_stages(input, params)?;
    write_outputs(&run, out_dir)?;
    Ok(run)
}
