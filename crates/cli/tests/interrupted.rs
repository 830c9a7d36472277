//! Issue 8's interrupted run: `flyover run` killed mid-render leaves only complete files (the cache
//! entries of the finished stages among them), and a rerun resumes from the cache and ends with the
//! report of an uninterrupted run.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use flyover_pipeline::cache::decode_entry;
use serde_json::Value;

/// The small phantom without coverage (the slow stage), frames at the default sizes: rendering takes
/// seconds, long enough to be killed in.
const ARGS: [&str; 5] = ["run", "--phantom", "small", "--no-coverage", "--quiet"];

fn flyover(out: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_flyover"));
    command.args(ARGS).arg("--out").arg(out).stdout(Stdio::null()).stderr(Stdio::null());
    command
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flyover-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every file under `dir`, recursively.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() { out.extend(files(&path)) } else { out.push(path) }
    }
    out.sort();
    out
}

/// A temporary file of an atomic write (`.name.<pid>.<n>.tmp`), which may survive a kill.
fn is_temporary(path: &Path) -> bool {
    let name = path.file_name().unwrap().to_str().unwrap();
    name.starts_with('.') && name.ends_with(".tmp")
}

/// Whether a file under its final name is whole: it reads back in its format.
fn assert_complete(path: &Path) {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).unwrap();
    assert!(!bytes.is_empty(), "{name} is empty");
    match path.extension().and_then(|e| e.to_str()).unwrap() {
        "bin" => assert!(decode_entry(&bytes).is_ok(), "{name} is not a whole cache entry"),
        "gz" => assert!(flyover_volume::read_nifti::<i16>(path).is_ok(), "{name} does not read back"),
        "json" => assert!(serde_json::from_slice::<Value>(&bytes).is_ok(), "{name} is not whole JSON"),
        "csv" => assert!(bytes.ends_with(b"\n"), "{name} ends mid-line"),
        "png" | "gif" => assert!(image::load_from_memory(&bytes).is_ok(), "{name} does not decode"),
        "glb" => {
            assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len(), "{name}")
        }
        "stl" => {
            assert_eq!(84 + 50 * u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize, bytes.len())
        }
        "obj" => assert!(bytes.ends_with(b"\n"), "{name} ends mid-line"),
        "html" => assert!(bytes.trim_ascii_end().ends_with(b"</html>"), "{name} ends early"),
        other => panic!("unexpected output {name} ({other})"),
    }
}

/// `report.json` without timings, `cached` flags and cache notes.
fn comparable_report(dir: &Path) -> Value {
    flyover_pipeline::comparable_report(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

#[test]
fn a_run_killed_mid_render_leaves_whole_files_and_a_rerun_resumes() {
    let (out, whole) = (out_dir("killed"), out_dir("uninterrupted"));
    let mut child = flyover(&out).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    // The camera entry is written as the camera stage ends; rendering (seconds) follows.
    while !out.join("cache/camera.bin").exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be interrupted");
        assert!(Instant::now() < deadline, "no camera entry after 300 s");
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(200));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.join("report.json").exists(), "killed mid-render, so no report");
    for path in files(&out).iter().filter(|p| !is_temporary(p)) {
        assert_complete(path);
    }
    for stage in ["segment", "centerline", "mesh", "rings", "split", "camera"] {
        assert!(out.join(format!("cache/{stage}.bin")).is_file(), "{stage}'s entry survives");
    }
    // What a kill during a write leaves: a temporary file under a name no output has.
    let left_over = out.join(".colon.stl.4000000000.0.tmp");
    std::fs::write(&left_over, b"half a mesh").unwrap();

    let rerun = flyover(&out).status().unwrap();
    assert!(rerun.success());
    assert!(!left_over.exists(), "the rerun removes what an interrupted write left");
    assert!(files(&out).iter().all(|p| !is_temporary(p)), "{:?}", files(&out));
    let report: Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    for stage in ["segment", "centerline", "mesh", "rings", "split", "camera"] {
        assert_eq!(report["stages"][stage]["cached"], true, "{stage} resumed from the cache");
    }
    assert_eq!(report["stages"]["render"]["cached"], false);
    assert!(
        report["cache"]["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n["file"].as_str().unwrap().ends_with(".tmp"))
    );

    assert!(flyover(&whole).status().unwrap().success());
    assert_eq!(
        comparable_report(&out),
        comparable_report(&whole),
        "the resumed run's report is the uninterrupted one's"
    );
    for path in files(&out) {
        assert_complete(&path);
    }
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&whole).unwrap();
}
