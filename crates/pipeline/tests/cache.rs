//! The artifact cache in an output folder: what a rerun takes from it, what invalidates it, and that
//! corrupt, truncated or garbled entries are refused (recomputed in a run), never trusted or panicked on.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::cache::{CACHED_STAGES, decode_entry};
use flyover_pipeline::{FolderRun, Input, RenderStageParams, Run, Stage, StageParams, run_in_folder};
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
    fn strip(v: &mut Value) {
        if let Some(map) = v.as_object_mut() {
            map.retain(|k, _| !(k.ends_with("seconds") || k == "cached" || k == "rays_per_second"));
            map.values_mut().for_each(strip);
        } else if let Some(list) = v.as_array_mut() {
            list.iter_mut().for_each(strip);
        }
    }
    let mut report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    report.as_object_mut().unwrap().remove("cache");
    strip(&mut report);
    report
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
    let first = run_in(&dir, &params());
    assert!(first.stages.iter().all(|o| !o.cached), "{:?}", cached(&first));
    for stage in CACHED_STAGES {
        assert!(dir.join("cache").join(format!("{stage}.bin")).is_file(), "{stage}.bin missing");
    }
    let again = run_in(&dir, &params());
    assert_same_artifacts(first.run.as_ref().unwrap(), again.run.as_ref().unwrap());
    assert!(again.cache_notes.is_empty(), "{:?}", again.cache_notes);

    let mut wider = params();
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
    ];
    assert_eq!(cached(&rerun), expected);
    assert_eq!(rerun.cache_notes.len(), 1, "the camera entry was stale: {:?}", rerun.cache_notes);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["stages"]["mesh"]["cached"], true);
    assert_eq!(report["stages"]["camera"]["cached"], false);
    assert_eq!(report["cache"]["notes"][0]["stage"], "camera");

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
    let geometry = StageParams { render: None, ..params() };
    run_in(&dir, &geometry);
    let mut other = geometry.clone();
    other.segment.threshold_hu = -750.0;
    let rerun = run_in(&dir, &other);
    assert!(rerun.stages.iter().all(|o| !o.cached), "{:?}", cached(&rerun));
    assert_eq!(
        rerun.cache_notes.len(),
        CACHED_STAGES.len(),
        "every entry was stale: {:?}",
        rerun.cache_notes
    );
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
    run_in_folder(&input(), &StageParams::geometry_only(), &dir, Stage::Camera, &mut |_| {}).unwrap();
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
