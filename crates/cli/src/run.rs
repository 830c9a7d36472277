//! `flyover run` and the stage subcommands: the pipeline up to a stage on one input, in an output folder
//! with its cache, with progress, outputs and the final table.

use std::time::Instant;

use anyhow::{Context, Result};
use flyover_pipeline::{Run, Stage, StageEvent, StageOutcome, run_in_folder};
use flyover_volume::Seed;

use crate::args::RunArgs;
use crate::html::{Page, report_html, write_report_html};
use crate::progress::Progress;
use crate::summary::{self, Timing};

/// Runs the stages up to `until` (`None`: all of them, and report.html) in `--out`, reusing and filling
/// its cache, and (unless `--quiet`) prints the final table.
pub(crate) fn run(args: &RunArgs, until: Option<Stage>) -> Result<()> {
    let started = Instant::now();
    let (input, params) = (args.input(), args.stage_params());
    let mut progress = Progress::new(args.quiet);
    let mut observe = |event| match event {
        StageEvent::Started(stage) => progress.start(stage),
        StageEvent::Loaded(stage) => progress.loaded(stage),
        StageEvent::Writing(_) => progress.start("write"),
        _ => {}
    };
    let last = until.unwrap_or(Stage::Coverage);
    let folder = run_in_folder(&input, &params, &args.out, last, &mut observe);
    // The pipeline's errors name the stage or the file and the problem: the first line says it all.
    let folder = folder.inspect_err(|_| progress.fail())?;
    progress.finish();
    if !args.quiet {
        for note in &folder.cache_notes {
            eprintln!("cache: {}: {}", note.file, note.problem);
        }
        if !folder.kept_outputs.is_empty() {
            let kept = folder.kept_outputs.len();
            eprintln!("{kept} output(s) would come out the same as those in the folder: left as they were");
        }
    }
    let Some(run) = &folder.run else {
        if !args.quiet {
            eprint!("{}", partial_table(&folder.stages, started.elapsed().as_secs_f64()));
            eprintln!("wrote the outputs up to {} into {}", last.name(), args.out.display());
        }
        return Ok(());
    };
    let (timings, peak_bytes) = (timings(run, &progress), summary::peak_memory_bytes());
    let total_seconds = started.elapsed().as_secs_f64();
    let html_path = args.out.join("report.html");
    if until.is_none() {
        let options = args.described();
        let page = Page { run, options: &options, timings: &timings, total_seconds, peak_bytes };
        write_report_html(&html_path, &report_html(&page))
            .with_context(|| format!("cannot write {}", html_path.display()))?;
    }
    if !args.quiet {
        eprint!("{}", final_table(run, &timings, total_seconds, peak_bytes, params.segment.seed));
        match until {
            None => eprintln!("wrote {} and {}", args.out.join("report.json").display(), html_path.display()),
            Some(_) => eprintln!("wrote {}", args.out.join("report.json").display()),
        }
    }
    Ok(())
}

/// The stages a run that stopped before the cameras did: seconds, and which came from the cache.
fn partial_table(stages: &[StageOutcome], total_seconds: f64) -> String {
    let mut s = String::from("\n");
    let rows: Vec<Timing> = stages
        .iter()
        .map(|o| Timing { stage: o.stage.name(), seconds: o.seconds, cached: o.cached })
        .collect();
    s += &summary::timing_table(&rows, total_seconds, summary::peak_memory_bytes());
    s
}

/// Every step's wall time: the CLI's load, the stages from report.json, the CLI's write.
fn timings(run: &Run, progress: &Progress) -> Vec<Timing> {
    let report = serde_json::to_value(&run.report).expect("the report holds only plain data");
    let own =
        |stage: &'static str| progress.seconds(stage).map(|seconds| Timing { stage, seconds, cached: false });
    own("load").into_iter().chain(summary::stage_timings(&report)).chain(own("write")).collect()
}

/// The segmentation line, the timings and peak memory, and the coverage rows.
fn final_table(
    run: &Run,
    timings: &[Timing],
    total_seconds: f64,
    peak_bytes: Option<u64>,
    seed: Seed,
) -> String {
    let seg = &run.report.stages.segment;
    let from = match seed {
        Seed::Auto => "the largest air inside the body".to_owned(),
        other => format!("{other:?}"),
    };
    let mut s = format!(
        "\nsegment: {} voxels, {:.1} mL, air component #{} of {} ({from})\n",
        seg.voxels, seg.volume_ml, seg.chosen, seg.components_total
    );
    s += &summary::timing_table(timings, total_seconds, peak_bytes);
    if let Some(coverage) = &run.report.stages.coverage {
        s += "\n";
        s += &summary::coverage_table(coverage);
    }
    s
}
