//! `cargo xtask fuzz [--target NAME] [--seconds N]`: writes the seed corpora from our own writers, then
//! runs each libFuzzer target of `fuzz/` (cargo-fuzz, nightly) for N seconds and prints, per target,
//! the executions, executions per second and coverage libFuzzer reports. See `fuzz/README.md`.
//!
//! The cache target's seeds are the entries a run of the pipeline writes on a small synthetic scan
//! (`cache_seeds`): each as a whole entry, and its payload alone behind the byte that names its stage.

use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use flate2::Compression;
use flate2::write::{GzEncoder, ZlibEncoder};
use flyover_pipeline::cache::CACHED_STAGES;
use flyover_pipeline::{Input, RenderStageParams, Stage, StageParams, run_in_folder};
use flyover_volume::{Geometry, Volume, write_nifti, write_nifti_to, write_nrrd_to};
use glam::{DMat3, DVec3};

#[path = "../../crates/volume/tests/support/dicom.rs"]
mod dicom;

/// The targets of `fuzz/Cargo.toml`, in the order they run.
const TARGETS: [&str; 5] = ["nifti", "nrrd", "metaimage", "dicom", "cache"];
/// Default run length per target: the ten minutes issue 8 asks for.
const DEFAULT_SECONDS: u64 = 600;
/// libFuzzer's per-input time limit (s): a reader that takes this long on a tiny input is hung.
const INPUT_TIMEOUT_S: u64 = 10;
/// libFuzzer's memory limit (MiB): the targets cap volumes at 2¹⁶ voxels, so anything near this is a
/// reader allocating from a header's word.
const RSS_LIMIT_MB: u64 = 1024;

/// What libFuzzer said about one run.
struct Outcome {
    target: &'static str,
    crashed: bool,
    /// The last status line (`#N DONE cov: … ft: … corp: … exec/s: …`).
    last_status: String,
    /// `stat::` lines from `-print_final_stats`.
    stats: Vec<String>,
}

pub(crate) fn run(target: Option<&str>, seconds: Option<&str>) -> Result<()> {
    let seconds = match seconds {
        Some(s) => s.parse::<u64>().with_context(|| format!("--seconds {s}: not a whole number"))?,
        None => DEFAULT_SECONDS,
    };
    let targets: Vec<&'static str> = match target {
        Some(name) => match TARGETS.iter().find(|t| **t == name) {
            Some(t) => vec![*t],
            None => bail!("unknown fuzz target `{name}` (targets: {})", TARGETS.join(", ")),
        },
        None => TARGETS.to_vec(),
    };
    let root = workspace_root();
    write_seeds(&root.join("fuzz/seeds"))?;
    let mut outcomes = Vec::new();
    for target in targets {
        outcomes.push(run_target(&root, target, seconds)?);
    }
    eprintln!("\ntarget     result   last status / final stats");
    for o in &outcomes {
        let result = if o.crashed { "CRASHED" } else { "ok" };
        eprintln!("{:<10} {result:<8} {}", o.target, o.last_status);
        for stat in &o.stats {
            eprintln!("{:<19} {stat}", "");
        }
    }
    let crashed: Vec<&str> = outcomes.iter().filter(|o| o.crashed).map(|o| o.target).collect();
    if !crashed.is_empty() {
        bail!(
            "fuzz targets failed: {} (inputs under fuzz/artifacts/<target>/; keep each as a regression \
             test under fixtures/fuzz/<target>/)",
            crashed.join(", ")
        );
    }
    Ok(())
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask sits in the workspace").to_owned()
}

/// `cargo +nightly fuzz run TARGET fuzz/corpus/TARGET fuzz/seeds/TARGET`, its output echoed and scanned.
fn run_target(root: &Path, target: &'static str, seconds: u64) -> Result<Outcome> {
    let corpus = root.join("fuzz/corpus").join(target);
    std::fs::create_dir_all(&corpus)?;
    let mut command = Command::new("cargo");
    command.current_dir(root).args(["+nightly", "fuzz", "run", "--fuzz-dir", "fuzz", target]);
    // cargo-fuzz looks for the binary under its own target folder unless told where cargo put it.
    if let Some(dir) = std::env::var_os("CARGO_TARGET_DIR") {
        command.arg("--target-dir").arg(dir);
    }
    command.arg(&corpus).arg(root.join("fuzz/seeds").join(target)).arg("--").args([
        format!("-max_total_time={seconds}"),
        format!("-timeout={INPUT_TIMEOUT_S}"),
        format!("-rss_limit_mb={RSS_LIMIT_MB}"),
        "-print_final_stats=1".to_owned(),
    ]);

    eprintln!("\n=== fuzz {target} for {seconds} s");
    let mut child = command
        .stderr(Stdio::piped())
        .spawn()
        .context("running `cargo +nightly fuzz` (install it with `cargo install cargo-fuzz`)")?;
    let mut last_status = String::new();
    let mut stats = Vec::new();
    let stderr = child.stderr.take().expect("stderr was piped");
    for line in BufReader::new(stderr).lines() {
        let line = line?;
        eprintln!("{line}");
        if line.starts_with('#') && line.contains("cov:") {
            last_status = line;
        } else if let Some(stat) = line.strip_prefix("stat::") {
            stats.push(stat.to_owned());
        }
    }
    let status = child.wait()?;
    Ok(Outcome { target, crashed: !status.success(), last_status, stats })
}

/// Seed files of one target: name and bytes.
type Seeds = Vec<(String, Vec<u8>)>;

/// Rewrites `dir/<target>/` with the seeds: small valid files from our writers (the same bytes every
/// time, so the committed seeds only change when a writer does; except the cache's render seeds, which
/// carry the rays per second of the run that wrote them, as a render entry does).
fn write_seeds(dir: &Path) -> Result<()> {
    let named = |seeds: Vec<(&str, Vec<u8>)>| seeds.into_iter().map(|(n, b)| (n.to_owned(), b)).collect();
    let seeds: [(&str, Seeds); 5] = [
        ("nifti", named(nifti_seeds()?)),
        ("nrrd", named(nrrd_seeds()?)),
        ("metaimage", named(metaimage_seeds()?)),
        ("dicom", named(dicom_seeds())),
        ("cache", cache_seeds()?),
    ];
    for (target, files) in seeds {
        let folder = dir.join(target);
        std::fs::create_dir_all(&folder)?;
        for (name, bytes) in files {
            std::fs::write(folder.join(name), bytes)?;
        }
    }
    Ok(())
}

/// Fuzz inputs that stand for several files: each part a little-endian `u32` length, then its bytes
/// (`flyover_fuzz::parts` splits them).
fn frame(parts: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    for part in parts {
        out.extend((part.len() as u32).to_le_bytes());
        out.extend(*part);
    }
    out
}

/// 5 × 4 × 3 CT-like values on an oblique, anisotropic grid.
fn ct() -> Result<Volume<i16>> {
    let direction = DMat3::from_rotation_z(0.3) * DMat3::from_rotation_x(-0.2);
    let geometry = Geometry::new(DVec3::new(-120.5, 35.25, 905.0), DVec3::new(0.75, 0.8, 2.5), direction)?;
    Ok(Volume::from_fn([5, 4, 3], geometry, |[i, j, k]| {
        (i as i16 * 613 - j as i16 * 97 + k as i16 * 999) - 1000
    })?)
}

fn raw_le(vol: &Volume<i16>) -> Vec<u8> {
    vol.as_slice().iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn gzip(bytes: &[u8]) -> Result<Vec<u8>> {
    let mut e = GzEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes)?;
    Ok(e.finish()?)
}

fn zlib(bytes: &[u8]) -> Result<Vec<u8>> {
    let mut e = ZlibEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes)?;
    Ok(e.finish()?)
}

fn nifti_seeds() -> Result<Vec<(&'static str, Vec<u8>)>> {
    let mut plain = Vec::new();
    write_nifti_to(&ct()?, &mut plain)?;
    let mut mask = Vec::new();
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::splat(0.5))?;
    write_nifti_to(&Volume::from_fn([3, 3, 2], g, |[i, j, k]| u8::from((i + j + k) % 2 == 0))?, &mut mask)?;
    // As `write_nifti` gzips: blocked members, which the reader inflates in parallel.
    let path = std::env::temp_dir().join(format!("flyover-fuzz-nifti-seed-{}.nii.gz", std::process::id()));
    write_nifti(&ct()?, &path)?;
    let blocked = std::fs::read(&path)?;
    std::fs::remove_file(&path)?;
    Ok(vec![
        ("ct.nii", plain.clone()),
        ("ct.nii.gz", gzip(&plain)?),
        ("ct.blocked.nii.gz", blocked),
        ("mask.nii", mask),
    ])
}

fn nrrd_seeds() -> Result<Vec<(&'static str, Vec<u8>)>> {
    let vol = ct()?;
    let mut attached = Vec::new();
    write_nrrd_to(&vol, &mut attached)?;
    let end =
        attached.windows(2).position(|w| w == b"\n\n").context("our NRRD header ends in a blank line")? + 2;
    let header = String::from_utf8(attached[..end].to_vec())?;
    let raw_header = header.replace("encoding: gzip", "encoding: raw");
    let attached_raw = [raw_header.as_bytes(), &raw_le(&vol)].concat();
    let detached = |file: &str, encoding: &str| {
        header.replace("encoding: gzip", &format!("encoding: {encoding}\ndata file: {file}"))
    };
    Ok(vec![
        ("attached-gzip", frame(&[&attached])),
        ("attached-raw", frame(&[&attached_raw])),
        ("detached-raw", frame(&[detached("ct.raw", "raw").as_bytes(), &raw_le(&vol)])),
        ("detached-gzip", frame(&[detached("ct.raw.gz", "gzip").as_bytes(), &gzip(&raw_le(&vol))?])),
    ])
}

/// MetaImage has no writer here, so its seed headers are written out field by field.
fn metaimage_seeds() -> Result<Vec<(&'static str, Vec<u8>)>> {
    let vol = ct()?;
    let g = vol.geometry();
    let numbers = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(" ");
    let header = |compression: &str, data_file: &str| {
        let [ni, nj, nk] = vol.dims();
        format!(
            "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n{compression}\n\
             TransformMatrix = {}\nOffset = {}\nElementSpacing = {}\nDimSize = {ni} {nj} {nk}\n\
             ElementType = MET_SHORT\nElementDataFile = {data_file}\n",
            numbers(&g.direction().to_cols_array()),
            numbers(&g.origin().to_array()),
            numbers(&g.spacing().to_array()),
        )
    };
    let raw = raw_le(&vol);
    let deflated = zlib(&raw)?;
    let sized = format!("CompressedData = True\nCompressedDataSize = {}", deflated.len());
    Ok(vec![
        ("local-raw", frame(&[&[header("CompressedData = False", "LOCAL").as_bytes(), &raw].concat()])),
        ("local-zlib", frame(&[&[header(&sized, "LOCAL").as_bytes(), &deflated].concat()])),
        ("detached-raw", frame(&[header("CompressedData = False", "ct.raw").as_bytes(), &raw])),
        ("detached-zlib", frame(&[header(&sized, "ct.zraw").as_bytes(), &deflated])),
    ])
}

fn dicom_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let slice = |z: f64| {
        let pixels: Vec<i16> = (0..12).map(|p| p * 100 + z as i16).collect();
        dicom::file(&dicom::ct_slice("2.25.1.2.3", z, 4, 3, &pixels))
    };
    let (a, b, c) = (slice(10.0), slice(12.5), slice(15.0));
    vec![("three-slices", frame(&[&a, &b, &c])), ("two-slices-unsorted", frame(&[&c, &b]))]
}

/// The first byte of a cache input that is a whole entry rather than a payload (`fuzz_targets/cache.rs`
/// reads a byte below `CACHED_STAGES.len()` as the index of a stage, any other as a whole entry).
const WHOLE_ENTRY: u8 = 0xFF;

/// The cache entries of a whole run on [`bent_tube`] (frames of 16 pixels, two stills and two animation
/// frames, so the render entry stays small), each as a whole entry and as its payload behind its stage's
/// index. Not the small phantom's: its entries are 29 kB to 2 MB (8.5 MB in all), past libFuzzer's
/// default 1 MiB input limit, and they ran at under 100 executions a second; these are a few kB to some
/// 100 kB, with every section of every stage.
fn cache_seeds() -> Result<Seeds> {
    let out = std::env::temp_dir().join(format!("flyover-fuzz-cache-seeds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out)?;
    let scan = out.join("bent-tube.nii");
    write_nifti(&bent_tube()?, &scan)?;
    let render = RenderStageParams {
        frame_side: 16,
        still_frames: 2,
        animation_frames: 2,
        animation_side: 16,
        ..Default::default()
    };
    let params = StageParams { render: Some(render), ..StageParams::default() };
    run_in_folder(&Input::File(scan), &params, &out, Stage::Coverage, &mut |_| {})?;
    let mut seeds = Vec::new();
    for (index, stage) in CACHED_STAGES.iter().enumerate() {
        let entry = std::fs::read(out.join("cache").join(format!("{stage}.bin")))?;
        let payload = payload_of(&entry, stage)?;
        let selector = u8::try_from(index).expect("a handful of stages");
        seeds.push((format!("payload-{stage}"), [&[selector], payload].concat()));
        seeds.push((format!("entry-{stage}"), [&[WHOLE_ENTRY], entry.as_slice()].concat()));
    }
    std::fs::remove_dir_all(&out)?;
    Ok(seeds)
}

/// A 36 × 36 × 16 scan of 1 mm voxels: air (−1000 HU) in soft tissue (40 HU) along a quarter circle
/// of radius 20 mm, 4 mm in radius: a lumen with a curved centerline and tissue all round it.
fn bent_tube() -> Result<Volume<i16>> {
    let centre = DVec3::new(8.0, 8.0, 8.0);
    let arc: Vec<DVec3> = (0..=16)
        .map(|s| {
            let a = 0.1 + 1.37 * f64::from(s) / 16.0;
            centre + DVec3::new(a.cos(), a.sin(), 0.0) * 20.0
        })
        .collect();
    let near_arc = |p: DVec3| arc.iter().any(|q| q.distance(p) <= 4.0);
    let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?;
    Ok(Volume::from_fn([36, 36, 16], geometry, |[i, j, k]| {
        if near_arc(DVec3::new(i as f64, j as f64, k as f64)) { -1000 } else { 40 }
    })?)
}

/// The payload of an entry: what follows its header (`crates/pipeline/src/cache/mod.rs`: magic 8,
/// version 4, name length 1, the name, key 32, payload length 8, checksum 32).
fn payload_of<'a>(entry: &'a [u8], stage: &str) -> Result<&'a [u8]> {
    let header = 8 + 4 + 1 + stage.len() + 32 + 8 + 32;
    match entry.get(header..) {
        Some(payload) => Ok(payload),
        None => bail!("the {stage} entry is shorter than its header"),
    }
}
