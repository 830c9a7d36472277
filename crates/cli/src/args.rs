//! The command line: `flyover run`'s options, and how they become the pipeline's input and stage
//! parameters. Defaults are the stage crates' own (`StageParams::default()`), shown in `--help`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use flyover_centerline::Endpoints;
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{FramedNavigations, Input, RenderStageParams, Stage, StageParams};
use flyover_volume::Seed;
use glam::DVec3;

/// Virtual fly-over for CT colonography: segment the colon, find its centerline, split its surface into
/// two halves, fly a camera over each, and measure how much of the surface each navigation shows.
#[derive(Debug, Parser)]
#[command(name = "flyover", version)]
pub(crate) struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub(crate) command: Command,
}

/// The subcommands. Each stage's subcommand runs the pipeline up to and including that stage in `--out`,
/// taking every earlier stage that `--out`'s cache holds for the same input and options from there.
#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Run every stage on a scan or a built-in phantom and write the outputs, report.json and report.html.
    Run(RunArgs),
    /// Segment the lumen: writes volume.nii.gz and mask.nii.gz (and truth.json for a phantom).
    Segment(RunArgs),
    /// Run up to the centerline: also writes centerline.csv and centerline.mrk.json.
    Centerline(RunArgs),
    /// Run up to the surface: also writes colon.obj and colon.stl.
    Mesh(RunArgs),
    /// Run up to the ring labels: also writes colon.glb.
    Rings(RunArgs),
    /// Run up to the split into two halves: also writes halves.glb.
    Split(RunArgs),
    /// Run up to the camera paths: also writes cameras*.json and report.json.
    Camera(RunArgs),
    /// Run up to the frames: also writes frames/*.png and flyover.gif.
    Render(RunArgs),
    /// Run up to coverage: also writes coverage*.glb and coverage_along.csv (all but report.html).
    Coverage(RunArgs),
}

impl Command {
    /// The options, and the last stage to run (`None`: the whole run, with report.html).
    pub(crate) fn split(&self) -> (&RunArgs, Option<Stage>) {
        match self {
            Command::Run(args) => (args, None),
            Command::Segment(args) => (args, Some(Stage::Segment)),
            Command::Centerline(args) => (args, Some(Stage::Centerline)),
            Command::Mesh(args) => (args, Some(Stage::Mesh)),
            Command::Rings(args) => (args, Some(Stage::Rings)),
            Command::Split(args) => (args, Some(Stage::Split)),
            Command::Camera(args) => (args, Some(Stage::Camera)),
            Command::Render(args) => (args, Some(Stage::Render)),
            Command::Coverage(args) => (args, Some(Stage::Coverage)),
        }
    }
}

/// A built-in phantom preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum PresetArg {
    /// A coarse colon on a small grid, for tests and a first look.
    Small,
    /// The paper's geometry: 512 × 512 × 580 voxels at 0.74 × 0.74 × 0.75 mm.
    Clinical,
}

/// A navigation whose frames to render.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum NavigationArg {
    /// The fly-over: stills of both halves side by side, and the animation.
    Flyover,
    /// The fly-through in both directions.
    Flythrough,
    /// The fly-through from the rectum to the caecum.
    FlythroughAntegrade,
    /// The fly-through from the caecum to the rectum.
    FlythroughRetrograde,
}

/// The input and stage options of `flyover run` and of every stage's subcommand.
#[derive(Debug, Args)]
pub(crate) struct RunArgs {
    /// The scan, in HU: .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, or a folder holding one DICOM CT series.
    #[arg(long, value_name = "SCAN", conflicts_with_all = ["phantom", "seed"])]
    pub(crate) input: Option<PathBuf>,
    /// Run on a built-in synthetic phantom instead of a scan (the default, `small`, without --input).
    #[arg(long, value_enum, value_name = "PRESET")]
    pub(crate) phantom: Option<PresetArg>,
    /// The phantom's random seed (the same seed gives the same bytes).
    #[arg(long, value_name = "N")]
    pub(crate) seed: Option<u64>,
    /// Grow the lumen from this voxel (i, j, k, 0-based) instead of the largest air inside the body.
    #[arg(long, value_name = "I,J,K", value_parser = parse_voxel, conflicts_with = "lumen_seed_mm")]
    pub(crate) lumen_seed: Option<[usize; 3]>,
    /// Grow the lumen from the voxel nearest this point, mm, in the scan's LPS patient frame.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true)]
    pub(crate) lumen_seed_mm: Option<[f64; 3]>,
    /// The centerline's rectum end, mm in the scan's LPS frame, instead of the lumen's farthest extreme
    /// (give --caecum-mm too).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true,
          requires = "caecum_mm")]
    pub(crate) rectum_mm: Option<[f64; 3]>,
    /// The centerline's caecum end, mm in the scan's LPS frame (give --rectum-mm too).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true,
          requires = "rectum_mm")]
    pub(crate) caecum_mm: Option<[f64; 3]>,
    /// Air is below this, HU (segmentation).
    #[arg(long, value_name = "HU", default_value_t = StageParams::default().segment.threshold_hu,
          allow_negative_numbers = true)]
    pub(crate) threshold_hu: f64,
    /// The surface's iso level, HU (marching cubes).
    #[arg(long, value_name = "HU", default_value_t = StageParams::default().mesh.iso_hu,
          allow_negative_numbers = true)]
    pub(crate) iso_hu: f64,
    /// Field of view of every camera (fly-over and fly-through), degrees.
    #[arg(long, value_name = "DEG", default_value_t = StageParams::default().fly_over.fov_deg)]
    pub(crate) fov_deg: f64,
    /// Orientation of the split: the first cutting plane turned by this angle about the centerline, degrees.
    #[arg(long, value_name = "DEG", default_value_t = StageParams::default().split.angle_deg,
          allow_negative_numbers = true)]
    pub(crate) split_angle_deg: f64,
    /// A camera (fly-over: a pair, one per half) every this many centerline points (1 mm apart).
    #[arg(long, value_name = "N", default_value_t = StageParams::default().fly_over.step,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub(crate) frame_step: usize,
    /// Side of each view of a still frame, pixels (a fly-over frame shows its two halves side by side).
    #[arg(long, value_name = "PX", default_value_t = default_image_size(),
          value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) image_size: u32,
    /// Render frames only of these navigations (repeat the option or separate by commas; all when not
    /// given). Coverage always measures every one: its table compares them.
    #[arg(long = "navigation", value_enum, value_delimiter = ',', value_name = "NAV")]
    pub(crate) navigations: Vec<NavigationArg>,
    /// Render no still frames and no animation (coverage is still measured).
    #[arg(long, conflicts_with = "navigations")]
    pub(crate) no_frames: bool,
    /// Do not measure coverage.
    #[arg(long)]
    pub(crate) no_coverage: bool,
    /// The output folder (created if missing; files in it are replaced, except those that would come out
    /// the same). Its `cache` folder keeps every stage's artifact, reused by the next run with the same
    /// input and options up to that stage.
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub(crate) out: PathBuf,
    /// No progress and no final table: only errors.
    #[arg(long, short)]
    pub(crate) quiet: bool,
}

fn default_image_size() -> u32 {
    StageParams::default().render.map_or(320, |r| r.frame_side)
}

impl RunArgs {
    /// What the pipeline runs on: the scan, or the phantom (small unless told).
    pub(crate) fn input(&self) -> Input {
        match &self.input {
            Some(path) => Input::File(path.clone()),
            None => {
                let preset = match self.phantom.unwrap_or(PresetArg::Small) {
                    PresetArg::Small => Preset::Small,
                    PresetArg::Clinical => Preset::Clinical,
                };
                let params = PhantomParams::preset(preset);
                Input::Phantom(match self.seed {
                    Some(seed) => params.with_seed(seed),
                    None => params,
                })
            }
        }
    }

    /// The defaults with every option applied.
    pub(crate) fn stage_params(&self) -> StageParams {
        let mut p = StageParams::default();
        p.segment.threshold_hu = self.threshold_hu;
        p.segment.seed = self.lumen_seed().unwrap_or(p.segment.seed);
        p.mesh.iso_hu = self.iso_hu;
        p.split.angle_deg = self.split_angle_deg;
        p.fly_over.fov_deg = self.fov_deg;
        p.fly_through.fov_deg = self.fov_deg;
        p.fly_over.step = self.frame_step;
        p.fly_through.step = self.frame_step;
        if let (Some(rectum), Some(caecum)) = (self.rectum_mm, self.caecum_mm) {
            let [rectum, caecum] = [rectum, caecum].map(DVec3::from_array);
            p.centerline.endpoints = Endpoints::Given { rectum, caecum };
        }
        let navigations = self.framed_navigations();
        p.render = p.render.filter(|_| !self.no_frames).map(|r| RenderStageParams {
            frame_side: self.image_size,
            navigations,
            ..r
        });
        if self.no_coverage {
            p.coverage = None;
        }
        p
    }

    /// The navigations to render frames of: those named, or all.
    fn framed_navigations(&self) -> FramedNavigations {
        if self.navigations.is_empty() {
            return FramedNavigations::default();
        }
        let named = |wanted: &[NavigationArg]| self.navigations.iter().any(|n| wanted.contains(n));
        use NavigationArg::{Flyover, Flythrough, FlythroughAntegrade, FlythroughRetrograde};
        FramedNavigations {
            flyover: named(&[Flyover]),
            flythrough_antegrade: named(&[Flythrough, FlythroughAntegrade]),
            flythrough_retrograde: named(&[Flythrough, FlythroughRetrograde]),
        }
    }

    /// The lumen seed given, if any.
    pub(crate) fn lumen_seed(&self) -> Option<Seed> {
        match (self.lumen_seed, self.lumen_seed_mm) {
            (Some(voxel), _) => Some(Seed::Voxel(voxel)),
            (None, Some(point)) => Some(Seed::Physical(DVec3::from_array(point))),
            (None, None) => None,
        }
    }

    /// The options as `name = value` pairs, in `--help` order, for report.html.
    pub(crate) fn described(&self) -> Vec<(&'static str, String)> {
        let input = match &self.input {
            Some(path) => path.display().to_string(),
            None => "none (a phantom)".to_owned(),
        };
        let seed = match self.lumen_seed() {
            None => "automatic: the largest air inside the body".to_owned(),
            Some(Seed::Voxel([i, j, k])) => format!("voxel {i},{j},{k}"),
            Some(Seed::Physical(p)) => format!("point {:.2},{:.2},{:.2} mm (LPS)", p.x, p.y, p.z),
            Some(other) => format!("{other:?}"),
        };
        let phantom = match (&self.input, self.phantom) {
            (Some(_), _) => "none (a scan)".to_owned(),
            (None, preset) => format!("{:?}", preset.unwrap_or(PresetArg::Small)).to_lowercase(),
        };
        let endpoints = match (self.rectum_mm, self.caecum_mm) {
            (Some([a, b, c]), Some([x, y, z])) => {
                format!("rectum {a:.2},{b:.2},{c:.2} mm, caecum {x:.2},{y:.2},{z:.2} mm (LPS)")
            }
            _ => "automatic: the lumen's farthest extremes".to_owned(),
        };
        let navigations = match self.navigations.as_slice() {
            [] => "all".to_owned(),
            named => named.iter().map(|n| format!("{n:?}").to_lowercase()).collect::<Vec<_>>().join(", "),
        };
        vec![
            ("--input", input),
            ("--phantom", phantom),
            ("--seed", self.seed.map_or("preset default".to_owned(), |s| s.to_string())),
            ("--lumen-seed", seed),
            ("--rectum-mm, --caecum-mm", endpoints),
            ("--threshold-hu", format!("{}", self.threshold_hu)),
            ("--iso-hu", format!("{}", self.iso_hu)),
            ("--fov-deg", format!("{}", self.fov_deg)),
            ("--split-angle-deg", format!("{}", self.split_angle_deg)),
            ("--frame-step", self.frame_step.to_string()),
            ("--image-size", self.image_size.to_string()),
            ("--navigation", navigations),
            ("--no-frames", self.no_frames.to_string()),
            ("--no-coverage", self.no_coverage.to_string()),
            ("--out", self.out.display().to_string()),
        ]
    }
}

/// `I,J,K`: a voxel index.
fn parse_voxel(text: &str) -> Result<[usize; 3], String> {
    parse_triple(text, "I,J,K (three voxel indices, e.g. 250,180,40)")
}

/// `X,Y,Z`: a point, mm.
fn parse_point(text: &str) -> Result<[f64; 3], String> {
    let point: [f64; 3] = parse_triple(text, "X,Y,Z (three coordinates in mm, e.g. -12.5,80,310)")?;
    match point.iter().all(|c| c.is_finite()) {
        true => Ok(point),
        false => Err(format!("`{text}`: coordinates must be finite")),
    }
}

/// Three comma-separated values.
fn parse_triple<T: std::str::FromStr>(text: &str, expected: &str) -> Result<[T; 3], String> {
    let parts: Vec<T> = text
        .split(',')
        .map(|p| p.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{text}`: expected {expected}"))?;
    parts.try_into().map_err(|_| format!("`{text}`: expected {expected}"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn run_args(args: &[&str]) -> Result<RunArgs, clap::Error> {
        let cli = Cli::try_parse_from(["flyover", "run"].iter().chain(args))?;
        match cli.command {
            Command::Run(run) => Ok(run),
            other => panic!("parsed `run` as {other:?}"),
        }
    }

    #[test]
    fn every_stage_has_its_subcommand_with_the_run_options() {
        for stage in Stage::ALL {
            let cli = Cli::try_parse_from(["flyover", stage.name(), "--fov-deg", "70"]).unwrap();
            let (args, until) = cli.command.split();
            assert_eq!(until, Some(stage));
            assert_eq!(args.stage_params().fly_over.fov_deg, 70.0);
        }
    }

    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn defaults_are_the_stage_defaults_on_the_small_phantom() {
        let args = run_args(&[]).unwrap();
        let (p, d) = (args.stage_params(), StageParams::default());
        assert_eq!(format!("{p:?}"), format!("{d:?}"));
        match args.input() {
            Input::Phantom(ph) => assert_eq!(ph, PhantomParams::preset(Preset::Small)),
            Input::File(f) => panic!("expected the phantom, got {f:?}"),
        }
        assert_eq!(args.out, PathBuf::from("out"));
    }

    #[test]
    fn every_option_reaches_its_field() {
        let args = run_args(&[
            "--phantom=clinical",
            "--seed=7",
            "--lumen-seed-mm=-1.5,2,300",
            "--threshold-hu=-700",
            "--iso-hu=-450",
            "--fov-deg=100",
            "--split-angle-deg=-30",
            "--frame-step=3",
            "--image-size=64",
            "--rectum-mm=-10,20.5,30",
            "--caecum-mm=40,-50,60",
            "--navigation=flyover,flythrough-retrograde",
            "--no-coverage",
        ])
        .unwrap();
        let p = args.stage_params();
        let (rectum, caecum) = (DVec3::new(-10.0, 20.5, 30.0), DVec3::new(40.0, -50.0, 60.0));
        assert_eq!(p.centerline.endpoints, Endpoints::Given { rectum, caecum });
        let framed = p.render.unwrap().navigations;
        let expected =
            FramedNavigations { flyover: true, flythrough_antegrade: false, flythrough_retrograde: true };
        assert_eq!(framed, expected);
        let both_ways = run_args(&["--navigation", "flythrough"]).unwrap().stage_params().render.unwrap();
        let expected =
            FramedNavigations { flyover: false, flythrough_antegrade: true, flythrough_retrograde: true };
        assert_eq!(both_ways.navigations, expected);
        assert_eq!(p.segment.threshold_hu, -700.0);
        assert_eq!(p.segment.seed, Seed::Physical(DVec3::new(-1.5, 2.0, 300.0)));
        assert_eq!(p.mesh.iso_hu, -450.0);
        assert_eq!((p.fly_over.fov_deg, p.fly_through.fov_deg), (100.0, 100.0));
        assert_eq!(p.split.angle_deg, -30.0);
        assert_eq!((p.fly_over.step, p.fly_through.step), (3, 3));
        assert_eq!(p.render.unwrap().frame_side, 64);
        assert!(p.coverage.is_none());
        match args.input() {
            Input::Phantom(ph) => assert_eq!(ph, PhantomParams::preset(Preset::Clinical).with_seed(7)),
            Input::File(f) => panic!("expected the phantom, got {f:?}"),
        }
        let spaced = run_args(&["--lumen-seed-mm", "-1.5,2,300", "--threshold-hu", "-700"]).unwrap();
        assert_eq!(spaced.stage_params().segment, p.segment, "negative values need no `=`");
        let voxel = run_args(&["--lumen-seed", "1,2,3", "--no-frames"]).unwrap();
        assert_eq!(voxel.stage_params().segment.seed, Seed::Voxel([1, 2, 3]));
        assert!(voxel.stage_params().render.is_none());
    }

    #[test]
    fn contradictions_and_malformed_values_are_refused() {
        for bad in [
            &["--input", "a.nii", "--phantom", "small"][..],
            &["--input", "a.nii", "--seed", "3"],
            &["--lumen-seed", "1,2,3", "--lumen-seed-mm", "1,2,3"],
            &["--lumen-seed", "1,2"],
            &["--lumen-seed", "1,-2,3"],
            &["--lumen-seed-mm", "1,nan,3"],
            &["--frame-step", "0"],
            &["--image-size", "0"],
            &["--phantom", "huge"],
            &["--rectum-mm", "1,2,3"],
            &["--caecum-mm", "1,2,3"],
            &["--navigation", "sideways"],
            &["--navigation", "flyover", "--no-frames"],
        ] {
            assert!(run_args(bad).is_err(), "{bad:?} should be refused");
        }
    }
}
