//! The artifact cache in an output folder: what a rerun takes from it, what invalidates it, and that
//! corrupt, truncated or garbled entries are refused (recomputed in a run), never trusted or panicked on.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use flyover_coverage::CoverageReport;
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::cache::{CACHED_STAGES, decode_entry};
use flyover_pipeline::{
    CoverageStageParams, FolderRun, Input, RenderStageParams, Run, Stage, StageParams, run_in_folder,
};
use serde_json::Value;
use sha2::{Digest, Sha256};

fn input() -> Input {
    Input::Phantom(PhantomParams::preset(Preset::Small))
}

/// Quick on the small phantom: cameras every 4 mm, two small stills, no animation, no coverage.
fn params() -> StageParams {
    let mut p = StageParams::default();
    p.fly_over.step = 4;
    p.fly_through.step = 4;
    p.render = Some(RenderStageParams {
        frame_side: 48,
        still_frames: 2,
        animation_frames: 0,
        ..Default::default()
    });
    p.coverage = None;
    p
}

/// [`params`] with a small coverage stage too: every stage runs.
fn every_stage() -> StageParams {
    let coverage = CoverageStageParams { view_side: 24, agreement_stride: 25, ..Default::default() };
    StageParams { coverage: Some(coverage), ..params() }
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flyover-cache-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn run_in(dir: &Path, params: &StageParams) -> FolderRun {
    run_in_folder(&input(), params, dir, Stage::Coverage, &mut |_| {}).unwrap()
}

fn cached(folder: &FolderRun) -> Vec<(&'static str, bool)> {
    folder.stages.iter().map(|o| (o.stage.name(), o.cached)).collect()
}

/// `report.json` without what may differ between equal runs: timings, `cached` flags, the cache notes.
fn comparable_report(dir: &Path) -> Value {
    flyover_pipeline::comparable_report(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

fn assert_same_artifacts(a: &Run, b: &Run) {
    assert!(a.lumen == b.lumen, "lumen masks differ");
    assert!(a.distance == b.distance, "distance fields differ");
    assert!(a.centerline == b.centerline, "centerlines differ");
    assert!(a.mesh == b.mesh, "meshes differ");
    assert!(a.rings == b.rings, "rings differ");
    assert!(a.halves == b.halves, "halves differ");
    assert!(a.fly_over == b.fly_over && a.fly_through == b.fly_through, "camera paths differ");
}

#[test]
fn a_rerun_with_other_camera_options_reuses_the_geometry_and_matches_a_fresh_run() {
    let (dir, fresh) = (fresh_dir("fov"), fresh_dir("fov-fresh"));
    let first = run_in(&dir, &every_stage());
    assert!(first.stages.iter().all(|o| !o.cached), "{:?}", cached(&first));
    for stage in CACHED_STAGES {
        assert!(dir.join("cache").join(format!("{stage}.bin")).is_file(), "{stage}.bin missing");
    }
    let again = run_in(&dir, &every_stage());
    assert_same_artifacts(first.run.as_ref().unwrap(), again.run.as_ref().unwrap());
    assert!(again.cache_notes.is_empty(), "{:?}", again.cache_notes);

    let mut wider = every_stage();
    wider.fly_over.fov_deg = 70.0;
    wider.fly_through.fov_deg = 70.0;
    let rerun = run_in(&dir, &wider);
    let expected = [
        ("segment", true),
        ("centerline", true),
        ("mesh", true),
        ("rings", true),
        ("split", true),
        ("camera", false),
        ("render", false),
        ("coverage", false),
    ];
    assert_eq!(cached(&rerun), expected);
    let stale: Vec<_> = rerun.cache_notes.iter().map(|n| n.stage.unwrap()).collect();
    assert_eq!(stale, ["camera", "render", "coverage"], "{:?}", rerun.cache_notes);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["stages"]["mesh"]["cached"], true);
    assert_eq!(report["stages"]["camera"]["cached"], false);
    assert_eq!(report["cache"]["notes"][0]["stage"], "camera");
    let kept = ["volume.nii.gz", "truth.json", "mask.nii.gz", "colon.stl", "colon.glb", "halves.glb"];
    assert!(kept.iter().all(|k| rerun.kept_outputs.iter().any(|n| n == k)), "{:?}", rerun.kept_outputs);
    assert!(!rerun.kept_outputs.iter().any(|n| n.starts_with("camera") || n.starts_with("frames/")));

    let scratch = run_in(&fresh, &wider);
    assert!(scratch.stages.iter().all(|o| !o.cached));
    assert_same_artifacts(rerun.run.as_ref().unwrap(), scratch.run.as_ref().unwrap());
    assert_eq!(comparable_report(&dir), comparable_report(&fresh));
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&fresh).unwrap();
}

#[test]
fn a_changed_threshold_invalidates_every_entry() {
    let dir = fresh_dir("threshold");
    run_in(&dir, &every_stage());
    let mut other = every_stage();
    other.segment.threshold_hu = -750.0;
    let rerun = run_in(&dir, &other);
    assert!(rerun.stages.iter().all(|o| !o.cached), "{:?}", cached(&rerun));
    assert_eq!(
        rerun.cache_notes.len(),
        CACHED_STAGES.len(),
        "every entry was stale: {:?}",
        rerun.cache_notes
    );
    assert_eq!(rerun.kept_outputs, ["volume.nii.gz", "truth.json"], "only what the scan alone makes is kept");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_corrupted_entry_is_reported_and_recomputed() {
    let dir = fresh_dir("corrupt");
    let geometry = StageParams { render: None, ..params() };
    let first = run_in(&dir, &geometry);
    let entry = dir.join("cache/mesh.bin");
    let mut bytes = std::fs::read(&entry).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x10;
    std::fs::write(&entry, &bytes).unwrap();

    let rerun = run_in(&dir, &geometry);
    let mesh = rerun.stages.iter().find(|o| o.stage == Stage::Mesh).unwrap();
    assert!(!mesh.cached, "a corrupt entry is never trusted");
    let rings = rerun.stages.iter().find(|o| o.stage == Stage::Rings).unwrap();
    assert!(rings.cached, "the stages after it still have sound entries");
    assert_eq!(rerun.cache_notes.len(), 1, "{:?}", rerun.cache_notes);
    let note = &rerun.cache_notes[0];
    assert!(note.file.ends_with("mesh.bin") && note.problem.contains("checksum"), "{note:?}");
    let report = std::fs::read_to_string(dir.join("report.json")).unwrap();
    assert!(report.contains("checksum mismatch"), "the report says so too");
    assert_same_artifacts(first.run.as_ref().unwrap(), rerun.run.as_ref().unwrap());
    assert_eq!(std::fs::read(&entry).unwrap().len(), bytes.len(), "the entry was written anew");
    assert!(decode_entry(&std::fs::read(&entry).unwrap()).is_ok());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn truncated_and_garbled_entries_are_errors_not_panics() {
    let dir = fresh_dir("garbled");
    run_in(&dir, &every_stage());
    for stage in CACHED_STAGES {
        let bytes = std::fs::read(dir.join("cache").join(format!("{stage}.bin"))).unwrap();
        let entry = decode_entry(&bytes).unwrap();
        assert_eq!(entry.stage, stage);
        // Every cut short fails, at each header byte and at 200 places through the payload.
        let cuts = (0..90.min(bytes.len())).chain((0..200).map(|n| n * bytes.len() / 200));
        for len in cuts {
            assert!(decode_entry(&bytes[..len]).is_err(), "{stage}: {len} of {} bytes accepted", bytes.len());
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode_entry(&longer).is_err(), "{stage}: a trailing byte accepted");
        // A flipped byte: refused, or (in the key) read as another key; never the same entry.
        for at in (0..bytes.len()).step_by(bytes.len() / 97 + 1) {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0xA5;
            if let Ok(e) = decode_entry(&flipped) {
                assert!(e.key != entry.key || e.stage != entry.stage, "{stage}: flip at {at} not noticed");
            }
        }
        // Garbled payloads with a matching checksum reach the constructors: errors or entries, no panic.
        let payload_start = bytes.len() - payload_len(&bytes);
        for at in (payload_start..bytes.len()).step_by((bytes.len() - payload_start) / 97 + 1) {
            for garble in [0xFFu8, 0x80, 0x01] {
                let mut garbled = bytes.clone();
                garbled[at] ^= garble;
                let checksum = Sha256::digest(&garbled[payload_start..]);
                garbled[payload_start - 32..payload_start].copy_from_slice(&checksum);
                let _ = decode_entry(&garbled);
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The payload's length, from the header (it ends the entry).
fn payload_len(bytes: &[u8]) -> usize {
    let name_len = bytes[12] as usize;
    let at = 13 + name_len + 32;
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize
}

#[test]
fn subcommand_stops_write_their_entries_and_outputs_only() {
    let dir = fresh_dir("until");
    let mesh = run_in_folder(&input(), &params(), &dir, Stage::Mesh, &mut |_| {}).unwrap();
    assert!(mesh.run.is_none(), "no report before the cameras");
    assert_eq!(cached(&mesh), [("segment", false), ("centerline", false), ("mesh", false)]);
    for name in ["mask.nii.gz", "centerline.csv", "colon.stl", "cache/mesh.bin"] {
        assert!(dir.join(name).is_file(), "{name} missing");
    }
    for name in ["colon.glb", "report.json", "cache/rings.bin"] {
        assert!(!dir.join(name).exists(), "{name} written too early");
    }
    let camera = run_in_folder(&input(), &params(), &dir, Stage::Camera, &mut |_| {}).unwrap();
    let expected = [
        ("segment", true),
        ("centerline", true),
        ("mesh", true),
        ("rings", false),
        ("split", false),
        ("camera", false),
    ];
    assert_eq!(cached(&camera), expected);
    let report = std::fs::read_to_string(dir.join("report.json")).unwrap();
    assert!(!report.contains("\"render\""), "{report}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The surface the pipeline extracts beside the centerline's path is the one it extracts alone, after a
/// stop at the centerline, from the centerline's entry; and the mesh stage reports the extraction's own
/// time, not the moment it takes to pick up a finished surface.
#[test]
fn the_mesh_extracted_beside_the_centerline_is_the_one_extracted_alone() {
    let (beside, alone) = (fresh_dir("beside"), fresh_dir("alone"));
    let together = run_in_folder(&input(), &params(), &beside, Stage::Mesh, &mut |_| {}).unwrap();
    run_in_folder(&input(), &params(), &alone, Stage::Centerline, &mut |_| {}).unwrap();
    let after = run_in_folder(&input(), &params(), &alone, Stage::Mesh, &mut |_| {}).unwrap();
    assert_eq!(cached(&after), [("segment", true), ("centerline", true), ("mesh", false)]);
    for name in ["colon.stl", "cache/mesh.bin"] {
        let read = |dir: &Path| std::fs::read(dir.join(name)).unwrap();
        assert!(read(&beside) == read(&alone), "{name} differs");
    }
    let mesh_s = together.stages.iter().find(|o| o.stage == Stage::Mesh).unwrap().seconds;
    // Marching cubes over the small phantom's grid takes milliseconds on any machine.
    assert!(mesh_s > 1e-3, "the mesh stage took {mesh_s} s");
    for dir in [beside, alone] {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Every output file under `dir` but `report.json` and the cache, with what says whether it was written
/// again (its inode and mtime: an atomic write makes a new file) and its bytes.
fn outputs(dir: &Path) -> BTreeMap<String, (u64, SystemTime, Vec<u8>)> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<String, (u64, SystemTime, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.strip_prefix(root).unwrap().to_str().unwrap().to_owned();
            if path.is_dir() {
                if name != "cache" {
                    walk(&path, root, out);
                }
            } else if name != "report.json" {
                let meta = std::fs::metadata(&path).unwrap();
                out.insert(name, (meta.ino(), meta.modified().unwrap(), std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn sorted(names: &[String]) -> Vec<String> {
    let mut names = names.to_vec();
    names.sort();
    names
}

#[test]
fn an_unchanged_rerun_loads_every_stage_and_leaves_every_output_but_the_report() {
    let dir = fresh_dir("unchanged");
    let first = run_in(&dir, &every_stage());
    assert!(first.kept_outputs.is_empty() && first.stages.iter().all(|o| !o.cached));
    let (first_report, written) = (comparable_report(&dir), outputs(&dir));
    assert!(written.contains_key("coverage.glb") && written.contains_key("volume.nii.gz"));
    assert!(dir.join("cache/outputs.json").is_file());

    let again = run_in(&dir, &every_stage());
    let names: Vec<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
    assert_eq!(cached(&again), names.iter().map(|&n| (n, true)).collect::<Vec<_>>());
    assert!(again.cache_notes.is_empty(), "{:?}", again.cache_notes);
    assert_eq!(outputs(&dir), written, "no output was written again");
    assert_eq!(sorted(&again.kept_outputs), written.keys().cloned().collect::<Vec<_>>());
    assert_eq!(comparable_report(&dir), first_report, "the report of a fully cached run is the same");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["stages"]["render"]["cached"], true);
    assert_eq!(report["stages"]["coverage"]["cached"], true);
    assert_eq!(report["stages"]["render"]["bvh_seconds"], 0.0, "no BVH was built");
    assert_same_artifacts(first.run.as_ref().unwrap(), again.run.as_ref().unwrap());
    let (a, b) = (first.run.as_ref().unwrap(), again.run.as_ref().unwrap());
    let (ra, rb) = (a.rendered.as_ref().unwrap(), b.rendered.as_ref().unwrap());
    assert_eq!(
        (ra.stills.len(), &ra.animation, ra.report.rays),
        (rb.stills.len(), &rb.animation, rb.report.rays)
    );
    assert!(
        ra.stills.iter().zip(&rb.stills).all(|(x, y)| x.image == y.image && x.ids_summary == y.ids_summary)
    );
    let (ca, cb) = (a.coverage.as_ref().unwrap(), b.coverage.as_ref().unwrap());
    assert_eq!(
        (&ca.report, &ca.flyover_colors, &ca.flythrough_colors, &ca.profiles, &ca.summaries),
        (
            &CoverageReport { seconds: ca.report.seconds, ..cb.report.clone() },
            &cb.flyover_colors,
            &cb.flythrough_colors,
            &cb.profiles,
            &cb.summaries
        )
    );

    // One output deleted and one edited: just those two are written again, as they were.
    let still = written.keys().find(|n| n.starts_with("frames/")).unwrap().clone();
    std::fs::remove_file(dir.join("colon.stl")).unwrap();
    std::fs::write(dir.join(&still), b"edited by hand").unwrap();
    let third = run_in(&dir, &every_stage());
    let after = outputs(&dir);
    for (name, (inode, mtime, bytes)) in &written {
        let (new_inode, new_mtime, new_bytes) = &after[name];
        assert_eq!(new_bytes, bytes, "{name} holds what it held");
        let rewritten = name == "colon.stl" || *name == still;
        assert_eq!((new_inode, new_mtime) != (inode, mtime), rewritten, "{name} rewritten: {rewritten}");
        assert_eq!(third.kept_outputs.contains(name), !rewritten, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn changed_coverage_options_recompute_only_coverage_and_rewrite_only_its_outputs() {
    let dir = fresh_dir("coverage-options");
    run_in(&dir, &every_stage());
    let written = outputs(&dir);
    let mut finer = every_stage();
    finer.coverage.as_mut().unwrap().arc_bin_mm = 5.0;
    let rerun = run_in(&dir, &finer);
    let fresh: Vec<_> = rerun.stages.iter().filter(|o| !o.cached).map(|o| o.stage).collect();
    assert_eq!(fresh, [Stage::Coverage]);
    let coverage_outputs = ["coverage.glb", "coverage_flythrough.glb", "coverage_along.csv"];
    let kept: Vec<String> =
        written.keys().filter(|n| !coverage_outputs.contains(&n.as_str())).cloned().collect();
    assert_eq!(sorted(&rerun.kept_outputs), kept, "all but the coverage outputs kept");
    let after = outputs(&dir);
    assert_ne!(after["coverage_along.csv"].2, written["coverage_along.csv"].2, "finer bins");
    assert_eq!(after["coverage.glb"].2, written["coverage.glb"].2, "the same colours, written again");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_garbled_manifest_is_noted_every_output_rewritten_and_the_manifest_made_anew() {
    let dir = fresh_dir("manifest");
    let geometry = StageParams { render: None, ..params() };
    run_in(&dir, &geometry);
    std::fs::write(dir.join("cache/outputs.json"), b"{\"files\": 7").unwrap();
    let rerun = run_in(&dir, &geometry);
    assert!(rerun.stages.iter().all(|o| o.cached), "the entries are sound: {:?}", cached(&rerun));
    assert!(rerun.kept_outputs.is_empty(), "{:?}", rerun.kept_outputs);
    let [note] = &rerun.cache_notes[..] else { panic!("one note: {:?}", rerun.cache_notes) };
    assert!(
        note.file.ends_with("outputs.json") && note.problem.contains("every output rewritten"),
        "{note:?}"
    );
    let third = run_in(&dir, &geometry);
    assert!(third.cache_notes.is_empty() && !third.kept_outputs.is_empty(), "{:?}", third.cache_notes);
    std::fs::remove_dir_all(&dir).unwrap();
}
