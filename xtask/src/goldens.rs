//! The golden-file suite: every stage's summary on every phantom preset, against `fixtures/golden/`.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{Input, Run, StageParams, run_stages};

use crate::golden;

const PRESETS: [(&str, Preset); 2] = [("small", Preset::Small), ("clinical", Preset::Clinical)];

fn fixtures_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/golden")
}

/// `(stage, summary)` for every stage that ran.
fn summaries(run: &Run) -> Vec<(&'static str, String)> {
    let mut out = Vec::new();
    if let Some(phantom) = run.source.phantom() {
        out.push(("phantom", flyover_phantom::summary(phantom)));
    }
    out.push(("segment", flyover_volume::summary(&run.lumen)));
    out.push(("distance", flyover_centerline::distance_summary(&run.distance)));
    out.push(("centerline", flyover_centerline::summary(&run.centerline)));
    out.push(("mesh", flyover_mesh::summary(&run.mesh)));
    out.push(("rings", flyover_rings::summary(&run.rings)));
    out.push(("split", flyover_split::summary(&run.halves)));
    out.push(("camera_flyover", flyover_camera::summary(&run.fly_over)));
    out.push(("camera_flythrough_antegrade", flyover_camera::summary(&run.fly_through[0])));
    out.push(("camera_flythrough_retrograde", flyover_camera::summary(&run.fly_through[1])));
    if let Some(rendered) = &run.rendered {
        let frames = rendered
            .stills
            .iter()
            .map(|s| format!("[{} {}]\n{}", s.navigation, s.centerline_index, s.ids_summary));
        out.push(("render", frames.collect()));
    }
    if let Some(coverage) = &run.coverage {
        let [flyover, flythrough] = &coverage.summaries;
        out.push(("coverage_flyover", flyover.clone()));
        out.push(("coverage_flythrough_both", flythrough.clone()));
        out.push(("coverage_report", without_seconds(&coverage.report)));
    }
    out
}

/// `report` as pretty JSON without its `seconds`, the one figure that changes from run to run.
fn without_seconds(report: &flyover_coverage::CoverageReport) -> String {
    let mut value = serde_json::to_value(report).expect("the report holds only plain data");
    if let Some(map) = value.as_object_mut() {
        map.remove("seconds");
    }
    serde_json::to_string_pretty(&value).expect("plain data") + "\n"
}

/// Compares (or with `bless`, rewrites) every golden file; fails listing each difference.
pub(crate) fn check(bless: bool) -> Result<()> {
    let (mut passed, mut failed) = (0, Vec::new());
    for (name, preset) in PRESETS {
        let run = run_stages(&Input::Phantom(PhantomParams::preset(preset)), &StageParams::default())
            .with_context(|| format!("running the {name} phantom"))?;
        let dir = fixtures_dir().join(name);
        for (stage, text) in summaries(&run) {
            let path = dir.join(format!("{stage}.txt"));
            if bless {
                std::fs::create_dir_all(&dir)?;
                std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
                eprintln!("blessed {}", path.display());
                passed += 1;
                continue;
            }
            let outcome = match std::fs::read_to_string(&path) {
                Ok(expected) => golden::compare(&expected, &text),
                Err(e) => Err(format!("  cannot read it ({e}); bless with `cargo xtask golden --bless`\n")),
            };
            match outcome {
                Ok(()) => passed += 1,
                Err(diff) => failed.push(format!("{name}/{stage} ({}):\n{diff}", path.display())),
            }
        }
    }
    for f in &failed {
        eprintln!("golden mismatch {f}");
    }
    println!("golden: {passed} passed, {} failed", failed.len());
    if !failed.is_empty() {
        bail!("{} golden file(s) differ", failed.len());
    }
    Ok(())
}

/// The CPU [`check_without_avx2`] emulates: x86-64 with SSE4.2 and no AVX (Intel's of 2010). Its CPUID
/// reports no AVX2, so every function compiled twice (`#[multiversion]`) picks its portable clone.
const CPU_WITHOUT_AVX2: &str = "Westmere";

/// Set for the emulated run, which must then find no AVX2: were it found, the run would emulate again.
const EMULATED: &str = "FLYOVER_XTASK_EMULATED_CPU";

/// [`check`] on an x86-64 CPU without AVX2, where the hottest loops run their portable (SSE2) clones:
/// the code such a CPU runs, which no test on a CPU with AVX2 reaches. The clones do the same IEEE
/// operations in the same order, so the summaries must be the blessed ones, whose hashes of the seen
/// samples and of the ID buffers' triangles catch one differing bit. On a CPU without AVX2 this is
/// [`check`] itself; on one with it, this binary runs again under qemu's user mode emulating
/// [`CPU_WITHOUT_AVX2`] (about 2.5 minutes on 2 cores here).
pub(crate) fn check_without_avx2() -> Result<()> {
    if !cfg!(target_arch = "x86_64") {
        println!("golden without AVX2: not an x86-64 build, so there are no AVX2 clones");
        return Ok(());
    }
    if cfg!(target_feature = "avx2") {
        // Compiled for AVX2 throughout (-C target-cpu), so the default clones use it too and the build
        // runs on no CPU without it.
        println!("golden without AVX2: this build needs AVX2, so it has no portable clones");
        return Ok(());
    }
    if !crate::has_avx2() {
        println!("golden without AVX2: on this CPU, which has none");
        return check(false);
    }
    if std::env::var_os(EMULATED).is_some() {
        bail!("the emulated {CPU_WITHOUT_AVX2} CPU reports AVX2, so the portable clones would not run");
    }
    let exe = std::env::current_exe().context("finding this xtask binary")?;
    println!("golden without AVX2: this xtask again, on an emulated {CPU_WITHOUT_AVX2} CPU (qemu-x86_64)");
    let status = Command::new("qemu-x86_64")
        .args(["-cpu", CPU_WITHOUT_AVX2])
        .arg(&exe)
        .args(["golden", "--without-avx2"])
        .env(EMULATED, "1")
        .status();
    match status {
        Ok(status) if status.success() => Ok(()),
        Ok(status) => bail!("the golden files differ on a CPU without AVX2 (qemu-x86_64: {status})"),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => bail!(
            "qemu-x86_64 not found: the golden check without AVX2 emulates such a CPU with it \
             (Debian: apt-get install qemu-user)"
        ),
        Err(e) => Err(e).context("starting qemu-x86_64"),
    }
}
