//! xtask: the developer task runner (`cargo xtask <task>`); see `cargo xtask help`.

// A command-line tool: printing its results is its job.
#![allow(clippy::print_stdout)]

mod bench;
mod fetch;
mod fuzz;
mod golden;
mod goldens;
mod table1;

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{Input, StageParams};
use flyover_volume::Seed;

const HELP: &str = "\
cargo xtask <task>

tasks:
  pipeline [--phantom small|clinical] [--seed N] [--input SCAN] [--lumen-seed I,J,K] [--out DIR]
           run every stage that exists and write DIR (default out/) with report.json;
           SCAN: .nii[.gz], .nrrd/.nhdr, .mha/.mhd, or a DICOM series folder, in HU;
           --lumen-seed: grow the lumen from this voxel instead of the largest air inside the body
  golden [--bless]      compare every stage's summary on the phantom presets with fixtures/golden
                        (--bless rewrites them: only for a change you understand)
  golden --without-avx2 the same comparison on an x86-64 CPU without AVX2, emulated by qemu-x86_64
                        (Debian: qemu-user) where this one has it: the hottest loops' portable clones
  fetch-data            download the real test scans (TotalSegmentator 2.18.0 sdist, sha256-checked)
                        into data/totalsegmentator/; does nothing when they are there and intact
  fuzz [--target NAME] [--seconds N]
                        the libFuzzer targets of fuzz/ (nifti, nrrd, metaimage, dicom, cache; needs
                        nightly and cargo-fuzz), each for N s (default 600), after rewriting fuzz/seeds/
  test                  the test suite: cargo test --workspace, then golden, then golden --without-avx2
  table1 [--out DIR]    the paper's Table 1 (coverage of fly-through and fly-over, antegrade /
                        retrograde / both) on three clinical phantoms, seeds 1-3, as Markdown and
                        JSON; also written to DIR/table1.{md,json} (default out/)
  bench [--quick]       per-stage timings on the clinical phantom, side by side with ../shared/peers,
                        then the criterion benches (skipped with --quick)
";

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (task, rest) = args.split_first().map(|(t, r)| (t.as_str(), r)).unwrap_or(("help", &[]));
    if flag(rest, "--help") || flag(rest, "-h") {
        eprint!("{HELP}");
        return Ok(());
    }
    check_args(task, rest)?;
    match task {
        "pipeline" => pipeline(rest),
        "golden" if flag(rest, "--without-avx2") => goldens::check_without_avx2(),
        "golden" => goldens::check(flag(rest, "--bless")),
        "fetch-data" => fetch::run(),
        "fuzz" => fuzz::run(option(rest, "--target")?, option(rest, "--seconds")?),
        "test" => test(),
        "bench" => bench::run(flag(rest, "--quick")),
        "table1" => table1::run(&PathBuf::from(option(rest, "--out")?.unwrap_or("out"))),
        "help" | "--help" | "-h" => {
            eprint!("{HELP}");
            Ok(())
        }
        other => bail!("unknown task `{other}`\n\n{HELP}"),
    }
}

/// The flags and the options (those that take a value) each task accepts; `None` for no task.
fn accepted(task: &str) -> Option<(&'static [&'static str], &'static [&'static str])> {
    Some(match task {
        "pipeline" => (&[], &["--phantom", "--seed", "--input", "--lumen-seed", "--out"]),
        "golden" => (&["--bless", "--without-avx2"], &[]),
        "fuzz" => (&[], &["--target", "--seconds"]),
        "bench" => (&["--quick"], &[]),
        "table1" => (&[], &["--out"]),
        "fetch-data" | "test" | "help" => (&[], &[]),
        _ => return None,
    })
}

/// Refuses an argument the task does not know: a misspelt `--quick` would otherwise start a
/// quarter-hour bench, and a stray `--help` the task itself.
fn check_args(task: &str, args: &[String]) -> Result<()> {
    // An unknown task is refused as such by `main`.
    let Some((flags, options)) = accepted(task) else { return Ok(()) };
    let mut rest = args.iter();
    while let Some(arg) = rest.next() {
        if options.contains(&arg.as_str()) {
            rest.next();
        } else if !flags.contains(&arg.as_str()) {
            bail!("`cargo xtask {task}` takes no argument `{arg}`\n\n{HELP}");
        }
    }
    if task == "golden" && flag(args, "--bless") && flag(args, "--without-avx2") {
        bail!("`cargo xtask golden --without-avx2` only compares: bless on this CPU, without it");
    }
    Ok(())
}

fn flag(args: &[String], name: &str) -> bool {
    args.iter().any(|a| a == name)
}

/// The value after `name`, if given.
fn option<'a>(args: &'a [String], name: &str) -> Result<Option<&'a str>> {
    match args.iter().position(|a| a == name) {
        None => Ok(None),
        Some(at) => match args.get(at + 1) {
            Some(v) => Ok(Some(v.as_str())),
            None => bail!("{name} needs a value"),
        },
    }
}

fn parse_preset(name: &str) -> Result<Preset> {
    match name {
        "small" => Ok(Preset::Small),
        "clinical" => Ok(Preset::Clinical),
        other => bail!("unknown phantom preset `{other}` (small, clinical)"),
    }
}

fn pipeline(args: &[String]) -> Result<()> {
    let input = match option(args, "--input")? {
        Some(path) => Input::File(PathBuf::from(path)),
        None => {
            let preset = parse_preset(option(args, "--phantom")?.unwrap_or("small"))?;
            let mut params = PhantomParams::preset(preset);
            if let Some(seed) = option(args, "--seed")? {
                params = params.with_seed(seed.parse().with_context(|| format!("--seed {seed}"))?);
            }
            Input::Phantom(params)
        }
    };
    let out = PathBuf::from(option(args, "--out")?.unwrap_or("out"));
    let mut params = StageParams::default();
    if let Some(seed) = option(args, "--lumen-seed")? {
        params.segment.seed = Seed::Voxel(parse_voxel(seed).with_context(|| format!("--lumen-seed {seed}"))?);
    }
    let run = flyover_pipeline::run(&input, &params, &out)?;
    let s = &run.report.stages;
    print_segment(&s.segment, params.segment.seed);
    let c = &s.centerline;
    eprintln!("centerline: {} points, {:.1} mm, {:.3} s", c.points, c.length_mm, c.seconds);
    if let Some(e) = &c.error_vs_truth_mm {
        eprintln!(
            "  vs truth: mean {:.2} mm, max {:.2} mm, length ratio {:.4}",
            e.mean, e.max, e.length_ratio
        );
    }
    let m = &s.mesh;
    eprintln!(
        "mesh: {} triangles, {:.0} mm², Euler {}, {} boundary edges, {:.3} s",
        m.triangles, m.area_mm2, m.euler, m.boundary_edges, m.seconds
    );
    if let Some(c) = &s.coverage {
        let row = |d: &flyover_coverage::DirectionPercents| {
            format!("antegrade {:.2} %, retrograde {:.2} %, both {:.2} %", d.antegrade, d.retrograde, d.both)
        };
        eprintln!("coverage: fly-over {}; splits 0° ∪ 90° {:.2} %", row(&c.flyover), c.flyover_union_0_90);
        eprintln!("          fly-through {}", row(&c.flythrough));
        eprintln!(
            "          {} unseen patch(es) ≥ 300 mm² after both splits, methods agree within {:.2} pp, {:.2} s",
            c.unseen_patches.len(),
            c.methods_agree_pp,
            c.seconds
        );
    }
    eprintln!("wrote {}", out.join("report.json").display());
    Ok(())
}

/// `I,J,K`: a voxel index.
fn parse_voxel(text: &str) -> Result<[usize; 3]> {
    let parts: Vec<usize> = text.split(',').map(|p| p.trim().parse()).collect::<Result<_, _>>()?;
    parts.try_into().map_err(|_| anyhow::anyhow!("expected three indices I,J,K"))
}

/// What the segment stage grew the lumen from, and the air it found inside the body.
fn print_segment(seg: &flyover_pipeline::SegmentReport, seed: Seed) {
    let from = match seed {
        Seed::Auto => "automatic seed: the largest air inside the body".to_owned(),
        other => format!("seed {other:?}"),
    };
    eprintln!(
        "segment: {} voxels, {:.1} mL, grown from air component #{} ({from}), {:.3} s",
        seg.voxels, seg.volume_ml, seg.chosen, seg.seconds
    );
    let inside: Vec<String> = (seg.components.iter().enumerate())
        .filter(|(_, c)| c.inside_body)
        .take(8)
        .map(|(n, c)| format!("#{n} {:.1} mL", c.volume_ml))
        .collect();
    eprintln!(
        "  largest air components inside the body (of {} components in all): {} (all in report.json, \
         stages.segment.components)",
        seg.components_total,
        inside.join(", ")
    );
}

fn test() -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(&cargo).args(["test", "--workspace", "--locked"]).status()?;
    if !status.success() {
        bail!("cargo test failed");
    }
    goldens::check(false)?;
    goldens::check_without_avx2()
}

/// Whether this CPU has AVX2, as the dispatch of the hottest loops (render's traversals, coverage's
/// scans) detects it.
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

#[cfg(test)]
mod tests {
    use super::{HELP, accepted, check_args};

    fn args(list: &[&str]) -> Vec<String> {
        list.iter().map(|a| (*a).to_owned()).collect()
    }

    #[test]
    fn known_arguments_pass() -> anyhow::Result<()> {
        check_args("bench", &args(&["--quick"]))?;
        check_args("pipeline", &args(&["--phantom", "clinical", "--out", "/tmp/x"]))?;
        // An option's value is never taken for an argument, even when it looks like one.
        check_args("table1", &args(&["--out", "--quick"]))
    }

    /// What `check_args` accepts and what the help promises are written apart: each name it accepts must
    /// be in the help line of its task.
    #[test]
    fn every_accepted_argument_is_in_the_help() {
        for task in ["pipeline", "golden", "fetch-data", "fuzz", "test", "table1", "bench", "help"] {
            let (flags, options) = accepted(task).unwrap_or_default();
            let lines: Vec<&str> = HELP.lines().filter(|l| l.trim_start().starts_with(task)).collect();
            assert!(!lines.is_empty() || task == "help", "no help line for `{task}`");
            for name in flags.iter().chain(options) {
                assert!(lines.iter().any(|l| l.contains(name)), "`{task} {name}` is not in the help");
            }
        }
    }

    #[test]
    fn unknown_arguments_are_refused_by_name() {
        let error = check_args("bench", &args(&["--quik"])).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(error.contains("`cargo xtask bench` takes no argument `--quik`"), "{error}");
        assert!(check_args("test", &args(&["--bless"])).is_err());
        assert!(check_args("golden", &args(&["--bless", "--without-avx2"])).is_err());
    }
}
