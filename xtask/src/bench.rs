//! `cargo xtask bench`: our per-stage times on the clinical phantom beside the peer tools' times on the same
//! inputs, in the same run, then the criterion benches.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use flyover_centerline::CenterlineParams;
use flyover_mesh::MeshParams;
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{Input, StageParams, run_stages};
use flyover_render::{Scene, View, cast_views};
use flyover_volume::SegmentParams;
use glam::DVec3;

/// Repetitions per measurement; the best is kept, as `peers.py` does.
const REPEAT: usize = 3;

/// One row of the table.
struct Row {
    stage: &'static str,
    ours_s: f64,
    throughput: String,
    peers: Vec<(String, f64)>,
}

/// Best wall time of `REPEAT` calls.
fn best_of<T>(f: impl FnMut() -> T) -> (f64, T) {
    best_of_n(REPEAT, f)
}

/// Best wall time of `n` (at least one) calls, and the last call's result. Each result is dropped before
/// the next call, so two never share the memory (a pipeline run holds the scan and every artifact).
fn best_of_n<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n.max(1) {
        drop(out.take());
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best, out.expect("at least one call"))
}

pub(crate) fn run(quick: bool) -> Result<()> {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-data");
    std::fs::create_dir_all(&data)?;
    let (gen_s, phantom) = best_of(|| flyover_phantom::generate(&PhantomParams::preset(Preset::Clinical)));
    let phantom = phantom?;
    let voxels = phantom.scan.len() as f64;
    eprintln!("clinical phantom: {:?} voxels, generated in {gen_s:.3} s", phantom.scan.dims());

    let (seg_s, lumen) = best_of(|| flyover_volume::segment(&phantom.scan, &SegmentParams::default()));
    let lumen = lumen?;
    let volume_path = data.join("volume.nii.gz");
    let mask_path = data.join("mask.nii.gz");
    flyover_volume::write_nifti(&phantom.scan, &volume_path)?;
    flyover_volume::write_nifti(lumen.mask(), &mask_path)?;

    let (edt_s, field) = best_of(|| flyover_centerline::distance_field(&lumen));
    let field = field?;
    let (path_s, centerline) =
        best_of(|| flyover_centerline::extract_centerline(&field, &CenterlineParams::default()));
    let centerline = centerline?;
    let (mesh_s, mesh) =
        best_of(|| flyover_mesh::extract_surface(&phantom.scan, &lumen, &MeshParams::default()));
    let mesh = mesh?;
    let lumen_voxels = lumen.stats().voxels as f64;

    let peers = Peers::find();
    // The secondary peers (scipy, scikit-fmm, scikit-image) take minutes and are never the fastest;
    // --quick compares with the best peer of each stage only.
    let skip = |flag: &'static str| if quick { vec![flag] } else { Vec::new() };
    let (volume, mask) = (path_str(&volume_path)?, path_str(&mask_path)?);
    let rows = vec![
        Row { stage: "phantom", ours_s: gen_s, throughput: String::new(), peers: Vec::new() },
        Row {
            stage: "segment",
            ours_s: seg_s,
            throughput: format!("{:.0} Mvoxel/s", voxels / seg_s / 1e6),
            peers: peers.run(&["segment", "--volume", volume])?,
        },
        Row {
            stage: "distance field",
            ours_s: edt_s,
            throughput: format!("{:.0} Mlumen-voxel/s", lumen_voxels / edt_s / 1e6),
            peers: peers.run(&[&["edt", "--mask", mask][..], &skip("--skip-scipy")[..]].concat())?,
        },
        Row {
            stage: "centerline (EDT + path)",
            ours_s: edt_s + path_s,
            throughput: format!("{} points, {:.0} mm", centerline.len(), centerline.length_mm()),
            peers: peers.run(&[&["centerline", "--mask", mask][..], &skip("--skip-fmm")[..]].concat())?,
        },
        Row {
            stage: "marching cubes",
            ours_s: mesh_s,
            throughput: format!("{:.1} Mtriangle/s", mesh.triangle_count() as f64 / mesh_s / 1e6),
            peers: peers.run(
                &[
                    &["mc", "--volume", volume, "--mask", mask, "--iso", "-500"][..],
                    &skip("--skip-skimage")[..],
                ]
                .concat(),
            )?,
        },
    ];
    let rays = rays_row(&mesh, &centerline, &data, &peers)?;
    // The pipeline below loads its own scan: what the stages above made is not part of its footprint.
    drop((phantom, lumen, field, centerline, mesh));
    let mut rows = rows;
    // The peak so far (the stages above) is read before the count restarts for the pipeline alone.
    let bench_stages_peak = peak_memory_mib();
    reset_peak_memory();
    rows.extend(pipeline_rows(&volume_path)?);
    let pipeline_peak = peak_memory_mib();
    rows.push(rays);
    // Best of two even with --quick, for some 10 s more: the faster of two timings per size can only be
    // nearer the quiet time. The noise stays large either way (the marching cubes' exponent against
    // triangles read 1.10-1.32 with one timing in three quick runs, 0.93-1.28 with two in seven;
    // docs/performance.md).
    let scaling = scaling_study(if quick { 2 } else { REPEAT })?;
    let process_peak = bench_stages_peak.zip(peak_memory_mib()).map(|(a, b)| a.max(b));
    let table = table(&rows, pipeline_peak, process_peak) + &scaling_table(&scaling);
    println!("{table}");
    write_performance_doc(&table)?;

    if !quick {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo).args(["bench", "--workspace"]).status()?;
        if !status.success() {
            bail!("cargo bench failed");
        }
    }
    Ok(())
}

/// The later stages as the pipeline times them, loading the scan from disk and stopping at `report.json`
/// (no frame images): the best of `REPEAT` whole runs, and each stage's best time over those runs (the
/// same rule as every other row, rather than one run's sample of each).
fn pipeline_rows(volume: &Path) -> Result<Vec<Row>> {
    let params = StageParams { render: None, ..StageParams::default() };
    let input = Input::File(volume.to_path_buf());
    // rings, split + cameras, Table 1 rows, cross-check.
    let mut stage_s = [f64::INFINITY; 4];
    let (total_s, run) = best_of(|| {
        let run = run_stages(&input, &params)?;
        let outcome = run.coverage.as_ref().context("the coverage stage ran")?;
        let s = &run.report.stages;
        let times = [
            s.rings.seconds,
            s.split.seconds + s.camera.seconds,
            outcome.table1_rows_seconds(),
            outcome.cross_check_seconds,
        ];
        stage_s.iter_mut().zip(times).for_each(|(best, t)| *best = best.min(t));
        anyhow::Ok(run)
    });
    let run = run?;
    let outcome = run.coverage.as_ref().context("the coverage stage ran")?;
    let coverage = &outcome.report;
    let [rings_s, split_s, rows_s, cross_s] = stage_s;
    let none = String::new;
    Ok(vec![
        Row { stage: "rings", ours_s: rings_s, throughput: none(), peers: Vec::new() },
        Row { stage: "split + cameras", ours_s: split_s, throughput: none(), peers: Vec::new() },
        Row {
            stage: "coverage, all Table 1 rows",
            // The stage also cross-checks its two methods on every 10th antegrade view. Its occlusion
            // rays measure no navigation and get a row of their own; its ID-buffer side is the
            // antegrade fly-through's first views, so it is part of this row.
            ours_s: rows_s,
            throughput: format!(
                "fly-over {:.2} %, fly-through {:.2} / {:.2} / {:.2} %",
                coverage.flyover.both,
                coverage.flythrough.antegrade,
                coverage.flythrough.retrograde,
                coverage.flythrough.both
            ),
            peers: Vec::new(),
        },
        Row {
            stage: "coverage, the methods' cross-check",
            ours_s: cross_s,
            throughput: format!("agree within {:.2} pp", coverage.methods_agree_pp),
            peers: Vec::new(),
        },
        Row {
            stage: "load -> report.json (no frames)",
            ours_s: total_s,
            throughput: none(),
            peers: Vec::new(),
        },
        Row {
            stage: "load -> report.json up to the cameras (no coverage, no frames)",
            ours_s: up_to_cameras_s(&input)?,
            throughput: none(),
            peers: Vec::new(),
        },
    ])
}

/// The best of `REPEAT` runs from the file to the cameras' `report.json`, as `flyover cameras` makes it:
/// every geometric stage, without the scenes, coverage and frames.
fn up_to_cameras_s(input: &Input) -> Result<f64> {
    let params = StageParams { render: None, coverage: None, ..StageParams::default() };
    let (seconds, run) = best_of(|| anyhow::Ok(run_stages(input, &params)?));
    run?;
    Ok(seconds)
}

/// Primary rays: 16 fly-through views at 512² (on the centerline, looking along it), cast on one thread
/// as Embree's peer casts on one, and the same mesh and cameras handed to `peers.py rays`.
fn rays_row(
    mesh: &flyover_mesh::SurfaceMesh,
    centerline: &flyover_centerline::Centerline,
    data: &Path,
    peers: &Peers,
) -> Result<Row> {
    const VIEWS: usize = 16;
    const SIDE: u32 = 512;
    let points = centerline.points();
    let views = (0..VIEWS)
        .map(|k| {
            let p = &points[(k * (points.len() - 1)) / (VIEWS - 1)];
            // Any up hint not along the tangent: superior, or anterior where the colon runs vertically.
            let hint = if p.tangent.z.abs() < 0.9 { DVec3::Z } else { DVec3::NEG_Y };
            View::looking(p.position_mm, p.tangent, hint, 90.0, SIDE, SIDE)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (build_s, scene) = best_of(|| Scene::new(mesh));
    let scene = scene?;
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (cast_s, (_, stats)) = best_of(|| one_thread.install(|| cast_views(&scene, &views)));
    let (mesh_path, cameras_path) = (data.join("colon.obj"), data.join("rays_cameras.json"));
    flyover_mesh::write_obj(mesh, &mesh_path)?;
    flyover_render::write_views_json(&cameras_path, &views)?;
    let side = SIDE.to_string();
    let args = ["rays", "--mesh", path_str(&mesh_path)?, "--cameras", path_str(&cameras_path)?];
    let peers = peers.run(&[&args[..], &["--width", &side, "--height", &side]].concat())?;
    Ok(Row {
        stage: "primary rays (1 thread)",
        ours_s: cast_s,
        throughput: format!(
            "{:.2} Mrays/s, {} rays, BVH build {build_s:.2} s",
            stats.rays as f64 / cast_s / 1e6,
            stats.rays
        ),
        peers,
    })
}

/// Linear scales of the clinical grid in the scaling study: the same anatomy on coarser grids, so voxels
/// grow as scale³ and triangles about as scale².
const SCALES: [f64; 3] = [0.5, 0.75, 1.0];

/// How a stage's work is sized: the whole grid, the grid fast marching runs on (blocks of whole voxels,
/// `flyover_centerline::march_grid_dims`), or the surface.
#[derive(Clone, Copy, PartialEq)]
enum Size {
    Voxels,
    MarchBlocks,
    Triangles,
}

impl Size {
    fn name(self) -> &'static str {
        match self {
            Self::Voxels => "voxels",
            Self::MarchBlocks => "march blocks",
            Self::Triangles => "triangles",
        }
    }
}

/// The stages of the scaling study, each with the size its work should follow.
const SCALED_STAGES: [(&str, Size); 7] = [
    ("segment", Size::Voxels),
    ("distance field", Size::Voxels),
    // Blocks of whole voxels of at least 1.5 mm: every voxel of the ¾ grid (0.99 mm), 2 × 2 × 2 of the full
    // one (0.74 mm), so the path does not follow the voxels.
    ("centerline path", Size::MarchBlocks),
    ("marching cubes", Size::Triangles),
    ("rings", Size::Triangles),
    ("split + cameras", Size::Triangles),
    ("coverage, all Table 1 rows", Size::Triangles),
];

/// One size of the scaling study.
struct ScalePoint {
    scale: f64,
    dims: [usize; 3],
    march_blocks: usize,
    triangles: usize,
    /// Best time of each of [`SCALED_STAGES`], s.
    seconds: Vec<f64>,
}

impl ScalePoint {
    fn size(&self, size: Size) -> f64 {
        match size {
            Size::Voxels => self.dims.iter().product::<usize>() as f64,
            Size::MarchBlocks => self.march_blocks as f64,
            Size::Triangles => self.triangles as f64,
        }
    }
}

/// Every stage (render aside) on the clinical phantom at each of [`SCALES`], best of `repeat` runs each.
fn scaling_study(repeat: usize) -> Result<Vec<ScalePoint>> {
    let params = StageParams { render: None, ..StageParams::default() };
    SCALES
        .iter()
        .map(|&scale| {
            let input = Input::Phantom(PhantomParams::preset(Preset::Clinical).with_grid_scale(scale)?);
            let mut seconds = vec![f64::INFINITY; SCALED_STAGES.len()];
            let (mut dims, mut march_blocks, mut triangles) = ([0; 3], 0, 0);
            for _ in 0..repeat.max(1) {
                let run = run_stages(&input, &params)?;
                let s = &run.report.stages;
                let coverage = run.coverage.as_ref().context("the coverage stage ran")?;
                let path_s = s.centerline.seconds - s.centerline.distance_field_seconds;
                let times = [
                    s.segment.seconds,
                    s.centerline.distance_field_seconds,
                    path_s,
                    s.mesh.seconds,
                    s.rings.seconds,
                    s.split.seconds + s.camera.seconds,
                    coverage.table1_rows_seconds(),
                ];
                seconds.iter_mut().zip(times).for_each(|(best, t)| *best = best.min(t));
                let march = flyover_centerline::march_grid_dims(&run.distance, &params.centerline);
                (dims, march_blocks, triangles) =
                    (run.source.scan().dims(), march.iter().product(), run.mesh.triangle_count());
            }
            eprintln!(
                "scaling: scale {scale}: {dims:?} voxels, {march_blocks} march blocks, {triangles} triangles"
            );
            Ok(ScalePoint { scale, dims, march_blocks, triangles, seconds })
        })
        .collect()
}

/// Least-squares slope of ln y against ln x: the exponent b of y ∝ xᵇ.
fn log_log_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = x.iter().zip(y).map(|(a, b)| (a.ln(), b.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let covariance: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let variance: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    covariance / variance
}

/// Whether an exponent means linear growth, within what three noisy timings can tell apart.
fn growth(exponent: f64) -> &'static str {
    match exponent {
        b if b < 0.85 => "sub-linear",
        b if b <= 1.15 => "linear",
        _ => "super-linear",
    }
}

/// The scaling study as Markdown: times per size, and the fitted exponents.
fn scaling_table(points: &[ScalePoint]) -> String {
    let mut md = String::from(
        "\nScaling (the clinical phantom's anatomy on grids of ½, ¾ and 1 times its resolution \
        per axis; exponent b of time ∝ sizeᵇ, least squares on log-log; a stage is judged by the size its work \
        follows):\n\n| stage |",
    );
    for p in points {
        let [i, j, k] = p.dims;
        md += &format!(
            " {}: {i}×{j}×{k}, {:.1} M march blocks, {:.2} M triangles (s) |",
            p.scale,
            p.march_blocks as f64 / 1e6,
            p.triangles as f64 / 1e6
        );
    }
    md += " b vs voxels | b vs march blocks | b vs triangles | growth |\n|---|";
    md += &"---|".repeat(points.len() + 4);
    md += "\n";
    let sizes = |size| points.iter().map(|p| p.size(size)).collect::<Vec<_>>();
    for (n, &(stage, follows)) in SCALED_STAGES.iter().enumerate() {
        let times: Vec<f64> = points.iter().map(|p| p.seconds[n]).collect();
        let b = |size| log_log_slope(&sizes(size), &times);
        md += &format!("| {stage} |");
        for t in &times {
            md += &format!(" {t:.3} |");
        }
        md += &format!(
            " {:.2} | {:.2} | {:.2} | {} in {} |\n",
            b(Size::Voxels),
            b(Size::MarchBlocks),
            b(Size::Triangles),
            growth(b(follows)),
            follows.name()
        );
    }
    md
}

fn path_str(p: &Path) -> Result<&str> {
    p.to_str().with_context(|| format!("path {} is not UTF-8", p.display()))
}

/// The results as Markdown: the table, peak memory (of load → report.json alone, and of the whole bench
/// process) and the machine.
fn table(rows: &[Row], pipeline_peak_mib: Option<f64>, process_peak_mib: Option<f64>) -> String {
    let mut md = String::from(
        "| stage | ours (s) | throughput | peer | peer (s) | ours / peer |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        if r.peers.is_empty() {
            md += &format!("| {} | {:.3} | {} | | | |\n", r.stage, r.ours_s, r.throughput);
        }
        for (name, s) in &r.peers {
            md += &format!(
                "| {} | {:.3} | {} | {name} | {s:.3} | {:.2} |\n",
                r.stage,
                r.ours_s,
                r.throughput,
                r.ours_s / s
            );
        }
    }
    md += &match (pipeline_peak_mib, process_peak_mib) {
        (Some(p), Some(m)) => format!(
            "\npeak memory, load -> report.json (resident, the pipeline run alone): {p:.0} MiB; \
             the whole bench process (peers aside): {m:.0} MiB\n"
        ),
        _ => "\npeak memory: not available on this platform\n".to_owned(),
    };
    md += &format!("\nmachine: {}\nbuild: {}\n", machine(), build());
    md
}

/// The instruction set this bench (and the stages it links) was compiled for: the portable default, or
/// a build for a newer CPU (`RUSTFLAGS="-C target-cpu=native"`, see the README), which runs the same
/// arithmetic in wider vector registers and gives the same figures; and whether the portable build's
/// AVX2 clones of the ray casting's and coverage's hottest loops ran, which this CPU decides.
fn build() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "compiled for AVX-512 (-C target-cpu)"
    } else if cfg!(target_feature = "avx2") {
        "compiled for AVX2 (-C target-cpu)"
    } else if crate::has_avx2() {
        "portable (the default target CPU), its hottest loops in their AVX2 clones"
    } else {
        "portable (the default target CPU), without the AVX2 clones"
    }
}

/// Cores, CPU model and generation, from the OS, and the day of the run: virtual machines of one name
/// ("AMD EPYC") differ by generation, and the table is only comparable with runs on the same one.
fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        info.lines()
            .filter_map(|l| l.split_once(':'))
            .find(|(key, _)| key.trim() == name)
            .map(|(_, value)| value.trim().to_owned())
    };
    let model = field("model name").unwrap_or_else(|| "unknown CPU".to_owned());
    let generation = match (field("cpu family"), field("model")) {
        (Some(family), Some(number)) => format!(" (family {family}, model {number})"),
        _ => String::new(),
    };
    format!("{cores} cores available, {model}{generation}; run on {}", today())
}

/// Today's date (UTC) as `YYYY-MM-DD`, from the system clock.
fn today() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (year, month, day) = civil_date((secs / 86_400) as i64);
    format!("{year:04}-{month:02}-{day:02}")
}

/// The proleptic Gregorian date `days` days after 1970-01-01, by Howard Hinnant's days-to-civil
/// algorithm: counted in 400-year eras of 146 097 days from 0000-03-01, so that the leap day ends a year.
fn civil_date(days: i64) -> (i64, i64, i64) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z.rem_euclid(146_097);
    let year_of_era = (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let from_march = (5 * day_of_year + 2) / 153;
    let day = day_of_year - (153 * from_march + 2) / 5 + 1;
    let month = if from_march < 10 { from_march + 3 } else { from_march - 9 };
    (year_of_era + era * 400 + i64::from(month <= 2), month, day)
}

/// Writes the results into `docs/performance.md`, between its markers, leaving the prose around them.
fn write_performance_doc(table: &str) -> Result<()> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/performance.md");
    let doc = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let (Some(start), Some(end)) = (doc.find(BEGIN), doc.find(END)) else {
        bail!("{} lacks the markers {BEGIN} / {END}", path.display());
    };
    let updated = format!("{}{BEGIN}\n{table}{}", &doc[..start], &doc[end..]);
    std::fs::write(&path, updated).with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote the results into {}", path.display());
    Ok(())
}

/// Where `cargo xtask bench` puts its table in `docs/performance.md`.
const BEGIN: &str = "<!-- bench results: begin (written by cargo xtask bench) -->";
const END: &str = "<!-- bench results: end -->";

/// Starts the peak-resident-memory count afresh (Linux: `clear_refs` 5 resets `VmHWM`); where that is not
/// possible the later peak covers the whole process, as the table then says nothing else.
fn reset_peak_memory() {
    if std::fs::write("/proc/self/clear_refs", "5").is_err() {
        eprintln!("peak memory: cannot reset it here; the load -> report.json figure is the process's");
    }
}

/// Peak resident memory of this process, from `/proc/self/status` (Linux).
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The peer tools of `../shared/peers`, if their environment can be set up here.
struct Peers {
    python: Option<PathBuf>,
    script: PathBuf,
}

impl Peers {
    fn find() -> Self {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/peers");
        let python = Command::new(root.join("setup"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()));
        if python.is_none() {
            eprintln!("peers: ../shared/peers/setup did not run; comparing nothing");
        }
        Self { python, script: root.join("peers.py") }
    }

    /// Runs one `peers.py` stage; returns `(peer, seconds)` per tool it reports.
    fn run(&self, args: &[&str]) -> Result<Vec<(String, f64)>> {
        let Some(python) = &self.python else { return Ok(Vec::new()) };
        let out = Command::new(python).arg(&self.script).args(args).output()?;
        if !out.status.success() {
            bail!("peers.py {} failed: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
        }
        let mut found = Vec::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let v: serde_json::Value =
                serde_json::from_str(line).with_context(|| format!("peers.py said {line}"))?;
            if let (Some(peer), Some(s)) = (v["peer"].as_str(), v["seconds"].as_f64()) {
                found.push((peer.to_string(), s));
            }
        }
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponents_of_power_laws() {
        let x = [1.0, 3.375, 8.0];
        let square: Vec<f64> = x.iter().map(|v| 0.2 * v * v).collect();
        assert!((log_log_slope(&x, &square) - 2.0).abs() < 1e-12);
        let root: Vec<f64> = x.iter().map(|v: &f64| 5.0 * v.sqrt()).collect();
        assert!((log_log_slope(&x, &root) - 0.5).abs() < 1e-12);
        assert_eq!([0.5, 1.0, 1.3].map(growth), ["sub-linear", "linear", "super-linear"]);
    }

    #[test]
    fn dates_of_day_counts() {
        assert_eq!(civil_date(0), (1970, 1, 1));
        assert_eq!(civil_date(-1), (1969, 12, 31));
        assert_eq!(civil_date(11_016), (2000, 2, 29), "a leap day of a century divisible by 400");
        assert_eq!(civil_date(20_811), (2026, 12, 24));
    }
}
