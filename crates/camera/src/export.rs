//! The camera path as JSON (explicit I/O), for renderers elsewhere (the `embreex` peer among them): an
//! object with `navigation`, `units` ("mm"), `frame` ("LPS") and `frames`, each frame an object with
//! `position`, `look`, `up` (3-element arrays), `fov_deg` (vertical), `view` ("half1", "half2",
//! "antegrade" or "retrograde") and `centerline_index`.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use crate::{CameraError, CameraPath, Direction, Navigation, View};

#[derive(Serialize)]
struct Document<'a> {
    navigation: &'static str,
    units: &'static str,
    frame: &'static str,
    frames: Vec<FrameJson<'a>>,
}

#[derive(Serialize)]
struct FrameJson<'a> {
    position: [f64; 3],
    look: [f64; 3],
    up: [f64; 3],
    fov_deg: f64,
    view: &'a str,
    centerline_index: usize,
}

/// The name of a navigation in the export and the summaries.
pub fn navigation_name(navigation: Navigation) -> &'static str {
    match navigation {
        Navigation::FlyOver => "flyover",
        Navigation::FlyThrough(Direction::Antegrade) => "flythrough_antegrade",
        Navigation::FlyThrough(Direction::Retrograde) => "flythrough_retrograde",
    }
}

fn view_name(view: View) -> &'static str {
    match view {
        View::FlyOver { half: 1 } => "half1",
        View::FlyOver { .. } => "half2",
        View::FlyThrough { direction: Direction::Antegrade } => "antegrade",
        View::FlyThrough { direction: Direction::Retrograde } => "retrograde",
    }
}

/// Writes the path as JSON to a stream.
pub fn write_cameras_json_to(path: &CameraPath, out: impl Write) -> std::io::Result<()> {
    let frames = path
        .frames()
        .iter()
        .map(|f| FrameJson {
            position: f.camera.position().to_array(),
            look: f.camera.look().to_array(),
            up: f.camera.up().to_array(),
            fov_deg: f.camera.fov_deg(),
            view: view_name(f.view),
            centerline_index: f.centerline_index,
        })
        .collect();
    let doc = Document { navigation: navigation_name(path.navigation()), units: "mm", frame: "LPS", frames };
    let mut out = BufWriter::new(out);
    serde_json::to_writer(&mut out, &doc)?;
    out.flush()
}

/// Writes the path as JSON to `file`, through a temporary file beside it renamed into place.
pub fn write_cameras_json(path: &CameraPath, file: &Path) -> Result<(), CameraError> {
    let io = |source| CameraError::Io { path: file.to_path_buf(), source };
    let mut temp_name =
        file.file_name().ok_or_else(|| io(std::io::Error::other("path names no file")))?.to_owned();
    temp_name.push(format!(".tmp-{}", std::process::id()));
    let temp = file.with_file_name(temp_name);
    let written = File::create(&temp).and_then(|f| {
        write_cameras_json_to(path, &f)?;
        f.sync_all()
    });
    match written.and_then(|()| fs::rename(&temp, file)) {
        Ok(()) => Ok(()),
        Err(e) => {
            // Best effort: the write already failed, and a leftover temporary file is only clutter.
            let _ = fs::remove_file(&temp);
            Err(io(e))
        }
    }
}
