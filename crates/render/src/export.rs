//! File output (explicit I/O): PNG frames, an animated GIF of a frame sequence, and the views as the camera
//! JSON the Embree peer reads. Writes to a path go to a temporary file in the same folder, renamed into
//! place when complete, so a reader never sees half a file.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use image::codecs::gif::{GifEncoder, Repeat};
use image::codecs::png::PngEncoder;
use image::{Delay, DynamicImage, ImageEncoder, ImageError};

use crate::{Image, View};

/// The largest GIF side the format can hold, pixels.
const GIF_MAX_SIDE: u32 = u16::MAX as u32;

/// GIF colour quantisation speed (1 best … 30 fastest); 10 keeps a tube's smooth shading free of visible
/// banding at a fraction of the best setting's time.
const GIF_SPEED: i32 = 10;

/// Why writing frames failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// Creating, writing or renaming the file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// Writing to the stream handed in failed.
    #[error("cannot write frames: {0}")]
    Stream(#[from] io::Error),
    /// The encoder failed.
    #[error("cannot encode image: {0}")]
    Encode(#[from] ImageError),
    /// The views could not be serialised.
    #[error("cannot serialise views: {0}")]
    Json(#[from] serde_json::Error),
    /// An animation without frames.
    #[error("an animation needs at least one frame, got none")]
    NoFrames,
    /// Animation frames of different sizes.
    #[error("animation frame {index} is {got:?} pixels, frame 0 is {expected:?}: all frames must match")]
    FrameSize {
        /// The offending frame.
        index: usize,
        /// Size of frame 0.
        expected: (u32, u32),
        /// Its size.
        got: (u32, u32),
    },
    /// Frames too large for GIF.
    #[error("GIF frames are at most {GIF_MAX_SIDE} pixels a side, got {width} x {height}")]
    GifTooLarge {
        /// Frame width.
        width: u32,
        /// Frame height.
        height: u32,
    },
}

/// Encodes `image` as PNG into `out`.
pub fn write_png_to(out: impl Write, image: &Image) -> Result<(), ExportError> {
    let encoder = PngEncoder::new(out);
    encoder.write_image(image.as_raw(), image.width(), image.height(), image::ExtendedColorType::Rgb8)?;
    Ok(())
}

/// Writes `image` as a PNG file at `path`.
pub fn write_png(path: &Path, image: &Image) -> Result<(), ExportError> {
    write_atomically(path, |out| write_png_to(out, image))
}

/// Writes the frames of the chosen steps as `{stem}_{step:05}.png` into `dir` (which must exist), returning
/// the paths written, in the order given.
pub fn write_png_frames<'a>(
    dir: &Path,
    stem: &str,
    frames: impl IntoIterator<Item = (usize, &'a Image)>,
) -> Result<Vec<PathBuf>, ExportError> {
    frames
        .into_iter()
        .map(|(step, image)| {
            let path = dir.join(format!("{stem}_{step:05}.png"));
            write_png(&path, image).map(|()| path)
        })
        .collect()
}

/// Encodes `frames` (all the same size) as a looping animated GIF into `out`, each shown `delay_ms`.
pub fn write_gif_to(out: impl Write, frames: &[Image], delay_ms: u32) -> Result<(), ExportError> {
    let first = frames.first().ok_or(ExportError::NoFrames)?;
    let expected = first.dimensions();
    if let Some((index, f)) = frames.iter().enumerate().find(|(_, f)| f.dimensions() != expected) {
        return Err(ExportError::FrameSize { index, expected, got: f.dimensions() });
    }
    if expected.0 > GIF_MAX_SIDE || expected.1 > GIF_MAX_SIDE {
        return Err(ExportError::GifTooLarge { width: expected.0, height: expected.1 });
    }
    let mut encoder = GifEncoder::new_with_speed(out, GIF_SPEED);
    encoder.set_repeat(Repeat::Infinite)?;
    let delay = Delay::from_numer_denom_ms(delay_ms, 1);
    for frame in frames {
        let rgba = DynamicImage::ImageRgb8(frame.clone()).into_rgba8();
        encoder.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))?;
    }
    Ok(())
}

/// Writes `frames` as a looping animated GIF file at `path`; see [`write_gif_to`].
pub fn write_gif(path: &Path, frames: &[Image], delay_ms: u32) -> Result<(), ExportError> {
    write_atomically(path, |out| write_gif_to(out, frames, delay_ms))
}

/// Writes `views` as a JSON list of cameras (`position`, `look`, `up`, `fov_deg`, `width`, `height`), the
/// input of `peers.py rays --cameras`, so the Embree peer casts exactly our rays.
pub fn write_views_json(path: &Path, views: &[View]) -> Result<(), ExportError> {
    write_atomically(path, |out| Ok(serde_json::to_writer_pretty(out, views)?))
}

/// Runs `write` on a temporary file beside `path`, then renames it into place; removes it on failure.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<(), ExportError>,
) -> Result<(), ExportError> {
    let io_err = |source| ExportError::Io { path: path.to_path_buf(), source };
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    let tmp = path.with_file_name(name);
    let result = (|| {
        let mut out = BufWriter::new(File::create(&tmp).map_err(io_err)?);
        write(&mut out)?;
        out.into_inner().map_err(|e| io_err(e.into_error()))?.sync_all().map_err(io_err)?;
        fs::rename(&tmp, path).map_err(io_err)
    })();
    if result.is_err() {
        // Best effort: the write already failed, and a leftover temporary is harmless.
        let _ = fs::remove_file(&tmp);
    }
    result
}
