//! DICOM series reading: a folder of single-frame CT images (any transfer syntax dicom-rs decodes,
//! JPEG 2000 lossless included, but not a deflated data set) becomes one [`Volume`] in HU, LPS, mm. The
//! same series handed in as bytes reads through the same code ([`read_dicom_series_from`]).
//!
//! # Hostile files
//! Before dicom-rs parses a file, its element lengths are checked against the bytes there are
//! (`dicom_lengths`), since dicom-rs allocates what a length claims before reading it.
//!
//! # How the volume is assembled
//! - Every regular file in the folder (not its subfolders) that carries the `DICM` marker is read up to
//!   its pixel data; other files, a `DICOMDIR` and objects without an image (no `Rows`) are skipped.
//! - Images are grouped by `SeriesInstanceUID`. A folder with more than one series is refused, naming
//!   each, unless [`DicomOptions::series`] picks one. A modality other than CT is refused unless
//!   [`DicomOptions::allow_non_ct`] is set.
//! - Slices are ordered along the slice normal `n = row × column` of `ImageOrientationPatient`, by the
//!   projection of `ImagePositionPatient` on it (instance numbers and file names are not trusted). The
//!   slice step is the mean distance between consecutive positions, not `SliceThickness` (which
//!   overlapping reconstructions make larger than the step). A gap of about a whole number of steps is
//!   refused as missing slices, any other uneven step as uneven spacing, each naming the two files;
//!   positions that do not line up along `n` (gantry tilt) are refused too.
//! - DICOM patient coordinates are LPS already: origin is the first slice's position, the `i` axis the
//!   row direction (spacing `PixelSpacing[1]`), `j` the column direction (`PixelSpacing[0]`), `k` = `n`.
//! - Voxels are `RescaleSlope · stored + RescaleIntercept` per slice (stored values as `BitsStored` and
//!   `PixelRepresentation` say), converted by [`Voxel::from_f64`].

use std::collections::BTreeMap;
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use dicom_dictionary_std::{tags, uids};
use dicom_object::file::ReadPreamble;
use dicom_object::{DefaultDicomObject, OpenFileOptions};
use dicom_pixeldata::{ConvertOptions, ModalityLutOption, PixelDecoder, Rescale};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

use crate::{Geometry, GeometryError, ReadLimits, Volume, Voxel, dicom_lengths};

/// How far two slices' orientation cosines or pixel spacings may differ and still be one grid.
const SAME_GRID_TOLERANCE: f64 = 1e-4;
/// Relative deviation from the typical slice step that counts as uneven (DS values carry few digits).
const STEP_TOLERANCE: f64 = 0.01;
/// Slices closer than this along the normal (mm) are at the same position.
const SAME_POSITION_MM: f64 = 1e-3;
/// How far (mm) a slice position may lie off the line through the first along the normal.
const OFF_AXIS_TOLERANCE_MM: f64 = 0.02;

/// The most bits a stored pixel value may have: CT stores 12 to 16.
const MAX_BITS_STORED: u32 = 16;

/// What to read from a folder.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DicomOptions {
    /// The `SeriesInstanceUID` to read when the folder holds several series; `None`: it must hold one.
    pub series: Option<String>,
    /// Read a modality other than CT (values are still rescaled, but are not HU).
    pub allow_non_ct: bool,
    /// Caps on what the series may make the reader allocate.
    pub limits: ReadLimits,
}

/// Why a DICOM series could not be read. Every message names the folder or the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DicomError {
    /// Listing the folder or reading a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// What the operating system said.
        source: io::Error,
    },
    /// No DICOM image in the folder.
    #[error("{dir}: no DICOM image files ({skipped} other files skipped)")]
    NoImages {
        /// The folder.
        dir: PathBuf,
        /// Files that were not DICOM images.
        skipped: usize,
    },
    /// A file has the DICOM marker but does not parse or decode.
    #[error("{file}: {message}")]
    Unreadable {
        /// The file.
        file: PathBuf,
        /// What dicom-rs said.
        message: String,
    },
    /// An attribute the volume needs is missing.
    #[error("{file}: missing {attribute}")]
    MissingAttribute {
        /// The file.
        file: PathBuf,
        /// The attribute's keyword.
        attribute: &'static str,
    },
    /// An attribute's value is unusable.
    #[error("{file}: {attribute} is \"{value}\", expected {expected}")]
    BadAttribute {
        /// The file.
        file: PathBuf,
        /// The attribute's keyword.
        attribute: &'static str,
        /// Its value.
        value: String,
        /// What it should be.
        expected: &'static str,
    },
    /// The folder holds several series and none was chosen, or the chosen one is not there.
    #[error("{dir}: {problem}; the series here are: {}", series.join("; "))]
    Series {
        /// The folder.
        dir: PathBuf,
        /// What is wrong.
        problem: String,
        /// Each series: UID, image count, modality, description.
        series: Vec<String>,
    },
    /// The series is not CT.
    #[error("{dir}: modality is {modality}, not CT (set allow_non_ct to read it anyway)")]
    NotCt {
        /// The folder.
        dir: PathBuf,
        /// The modality found.
        modality: String,
    },
    /// Slices of one series do not share a grid.
    #[error("{file}: {attribute} differs from {first}'s: slices of one volume must share one grid")]
    Inconsistent {
        /// The slice that differs.
        file: PathBuf,
        /// The attribute.
        attribute: &'static str,
        /// The first slice.
        first: PathBuf,
    },
    /// Fewer than two slices: no slice step can be measured.
    #[error("{dir}: {found} slice(s): a volume needs at least 2 to measure the slice step")]
    TooFewSlices {
        /// The folder.
        dir: PathBuf,
        /// Slices found.
        found: usize,
    },
    /// Two slices lie at the same position.
    #[error("{first} and {second} lie at the same position along the slice normal ({position_mm:.3} mm)")]
    DuplicatePosition {
        /// One slice.
        first: PathBuf,
        /// The other.
        second: PathBuf,
        /// Their position along the normal, mm.
        position_mm: f64,
    },
    /// A gap of about a whole number of steps: slices are missing.
    #[error(
        "{missing} slice(s) missing between {before} and {after}: they lie {gap_mm:.3} mm apart, the \
         series steps {step_mm:.3} mm"
    )]
    MissingSlices {
        /// The slice before the gap.
        before: PathBuf,
        /// The slice after it.
        after: PathBuf,
        /// Their distance, mm.
        gap_mm: f64,
        /// The typical step, mm.
        step_mm: f64,
        /// How many steps are missing.
        missing: usize,
    },
    /// A step that is not the series' step.
    #[error(
        "uneven slice spacing: {before} and {after} lie {gap_mm:.3} mm apart, the series steps {step_mm:.3} mm"
    )]
    UnevenSpacing {
        /// The slice before the odd step.
        before: PathBuf,
        /// The slice after it.
        after: PathBuf,
        /// Their distance, mm.
        gap_mm: f64,
        /// The typical step, mm.
        step_mm: f64,
    },
    /// A slice's position is off the line along the normal through the first slice (gantry tilt).
    #[error(
        "{file}: position lies {offset_mm:.3} mm off the slice normal through the first slice (gantry \
         tilt?); a sheared grid is not a volume"
    )]
    OffAxis {
        /// The slice.
        file: PathBuf,
        /// Its distance from the line, mm.
        offset_mm: f64,
    },
    /// A DICOM feature this reader does not take.
    #[error("{file}: {what} is not supported")]
    Unsupported {
        /// The file.
        file: PathBuf,
        /// What.
        what: String,
    },
    /// More voxels than [`ReadLimits::max_voxels`].
    #[error("{dir}: {voxels} voxels exceed the limit of {limit} (raise ReadLimits::max_voxels to read it)")]
    TooManyVoxels {
        /// The folder.
        dir: PathBuf,
        /// Voxels of the series.
        voxels: u64,
        /// The limit in force.
        limit: u64,
    },
    /// The series' placement is not a valid geometry.
    #[error("{dir}: the slices do not give a valid geometry: {source}")]
    Geometry {
        /// The folder.
        dir: PathBuf,
        /// What is wrong with it.
        source: GeometryError,
    },
}

/// Reads the one CT series in `dir` (see the module documentation) with default options.
pub fn read_dicom_series<T: Voxel>(dir: &Path) -> Result<Volume<T>, DicomError> {
    read_dicom_series_with(dir, &DicomOptions::default())
}

/// Reads a series from `dir` as `options` say.
pub fn read_dicom_series_with<T: Voxel>(dir: &Path, options: &DicomOptions) -> Result<Volume<T>, DicomError> {
    read_series(dir, &Files::folder(dir)?, options)
}

/// Reads a series handed in as files in memory, each a `(path, bytes)` pair, as
/// [`read_dicom_series_with`] reads a folder holding them: `dir` and the paths only label errors (and the
/// paths order the files as a folder listing would). Fuzz-friendly: any bytes give a volume or a
/// [`DicomError`], never a panic, and the voxel buffer stays within `options.limits`.
pub fn read_dicom_series_from<T: Voxel>(
    dir: &Path,
    files: &[(&Path, &[u8])],
    options: &DicomOptions,
) -> Result<Volume<T>, DicomError> {
    read_series(dir, &Files::memory(files), options)
}

fn read_series<T: Voxel>(
    dir: &Path,
    files: &Files<'_>,
    options: &DicomOptions,
) -> Result<Volume<T>, DicomError> {
    let (slices, skipped) = scan(files)?;
    if slices.is_empty() {
        return Err(DicomError::NoImages { dir: dir.to_owned(), skipped });
    }
    let series = choose_series(dir, slices, options.series.as_deref())?;
    if let Some(other) = series.iter().find(|s| s.modality != "CT").filter(|_| !options.allow_non_ct) {
        return Err(DicomError::NotCt { dir: dir.to_owned(), modality: other.modality.clone() });
    }
    let (series, geometry) = arrange(dir, series)?;
    let first = &series[0];
    let (rows, cols) = (first.rows as usize, first.cols as usize);
    let voxels = (rows as u64) * (cols as u64) * series.len() as u64;
    if voxels > options.limits.max_voxels || usize::try_from(voxels.saturating_mul(8)).is_err() {
        return Err(DicomError::TooManyVoxels {
            dir: dir.to_owned(),
            voxels,
            limit: options.limits.max_voxels,
        });
    }
    let mut data = vec![T::from_f64(0.0); rows * cols * series.len()];
    // Slices decode independently; each writes its own chunk, so the result is the same for any thread
    // count.
    data.par_chunks_mut(rows * cols)
        .zip(&series)
        .try_for_each(|(out, slice)| decode_slice(files, slice, out))?;
    Ok(Volume::from_vec([cols, rows, series.len()], data, geometry)
        .expect("one chunk of rows × cols per slice"))
}

/// The files of a series, in path order: on disk, or in memory.
enum Files<'a> {
    Folder(Vec<PathBuf>),
    Memory(Vec<(&'a Path, &'a [u8])>),
}

impl<'a> Files<'a> {
    /// The regular files of `dir` (not its subfolders).
    fn folder(dir: &Path) -> Result<Self, DicomError> {
        let io = |source| DicomError::Io { path: dir.to_owned(), source };
        let mut paths = Vec::new();
        for entry in fs::read_dir(dir).map_err(io)? {
            let entry = entry.map_err(io)?;
            if entry.file_type().map_err(io)?.is_file() {
                paths.push(entry.path());
            }
        }
        paths.sort();
        Ok(Files::Folder(paths))
    }

    fn memory(files: &[(&'a Path, &'a [u8])]) -> Self {
        let mut files = files.to_vec();
        files.sort_by_key(|(path, _)| *path);
        Files::Memory(files)
    }

    fn len(&self) -> usize {
        match self {
            Files::Folder(paths) => paths.len(),
            Files::Memory(files) => files.len(),
        }
    }

    fn path(&self, at: usize) -> &Path {
        match self {
            Files::Folder(paths) => &paths[at],
            Files::Memory(files) => files[at].0,
        }
    }

    /// The bytes of file `at`, from its start.
    fn open(&self, at: usize) -> Result<Box<dyn Read + '_>, DicomError> {
        match self {
            Files::Folder(paths) => {
                let file = fs::File::open(&paths[at])
                    .map_err(|source| DicomError::Io { path: paths[at].clone(), source })?;
                Ok(Box::new(io::BufReader::new(file)))
            }
            Files::Memory(files) => Ok(Box::new(files[at].1)),
        }
    }

    /// Refuses file `at` if an element claims more bytes than there are (see `dicom_lengths`), before
    /// dicom-rs allocates what it claims.
    fn check_lengths(&self, at: usize) -> Result<(), DicomError> {
        let path = self.path(at);
        let io = |source| DicomError::Io { path: path.to_owned(), source };
        let checked = match self {
            Files::Folder(paths) => {
                let mut file = fs::File::open(&paths[at]).map_err(io)?;
                let length = file.metadata().map_err(io)?.len();
                dicom_lengths::check(&mut io::BufReader::new(&mut file), length)
            }
            Files::Memory(files) => {
                dicom_lengths::check(&mut io::Cursor::new(files[at].1), files[at].1.len() as u64)
            }
        };
        checked.map_err(io)?.map_err(|message| DicomError::Unreadable { file: path.to_owned(), message })
    }

    /// Parses file `at` as a DICOM Part 10 file (preamble, `DICM`, meta group), up to `read_until` when
    /// given.
    fn object(
        &self,
        at: usize,
        read_until: Option<dicom_object::Tag>,
    ) -> Result<DefaultDicomObject, DicomError> {
        let options = OpenFileOptions::new().read_preamble(ReadPreamble::Always);
        let options = match read_until {
            Some(tag) => options.read_until(tag),
            None => options,
        };
        self.check_lengths(at)?;
        options
            .from_reader(self.open(at)?)
            .map_err(|e| DicomError::Unreadable { file: self.path(at).to_owned(), message: e.to_string() })
    }
}

/// The attributes of one image that place it in the volume.
#[derive(Clone, Debug)]
struct Slice {
    /// Which of the series' files.
    file: usize,
    path: PathBuf,
    series: String,
    modality: String,
    description: String,
    rows: u32,
    cols: u32,
    /// `PixelSpacing`: between rows, then between columns, mm.
    pixel_spacing: [f64; 2],
    /// `ImageOrientationPatient`: row direction, then column direction.
    orientation: [f64; 6],
    position: DVec3,
    rescale: Rescale,
}

/// Every image's attributes (files in path order), and how many files were skipped.
fn scan(files: &Files<'_>) -> Result<(Vec<Slice>, usize), DicomError> {
    let mut slices = Vec::new();
    let mut skipped = 0;
    for at in 0..files.len() {
        match read_slice(files, at)? {
            Some(slice) => slices.push(slice),
            None => skipped += 1,
        }
    }
    Ok((slices, skipped))
}

/// Whether the file has the DICOM Part 10 marker after its 128-byte preamble.
fn has_dicom_marker(files: &Files<'_>, at: usize) -> Result<bool, DicomError> {
    let mut head = [0u8; 132];
    match files.open(at)?.read_exact(&mut head) {
        Ok(()) => Ok(&head[128..] == b"DICM"),
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => Ok(false),
        Err(source) => Err(DicomError::Io { path: files.path(at).to_owned(), source }),
    }
}

/// The slice attributes of DICOM image file `at`; `None` for a file that is not one.
fn read_slice(files: &Files<'_>, at: usize) -> Result<Option<Slice>, DicomError> {
    if !has_dicom_marker(files, at)? {
        return Ok(None);
    }
    let path = files.path(at);
    let obj = files.object(at, Some(tags::PIXEL_DATA))?;
    if uid(obj.meta().media_storage_sop_class_uid()) == uids::MEDIA_STORAGE_DIRECTORY_STORAGE
        || element(&obj, tags::ROWS).is_none()
    {
        return Ok(None);
    }
    let a = Attributes { obj: &obj, path };
    if let Some(frames) = a.text(tags::NUMBER_OF_FRAMES).filter(|f| f != "1") {
        return Err(DicomError::Unsupported {
            file: path.to_owned(),
            what: format!("a multi-frame image ({frames} frames)"),
        });
    }
    if let Some(samples) = a.text(tags::SAMPLES_PER_PIXEL).filter(|s| s != "1") {
        return Err(DicomError::Unsupported {
            file: path.to_owned(),
            what: format!("{samples} samples per pixel (colour)"),
        });
    }
    // dicom-pixeldata rescales through a table of 2^BitsStored entries, and asserts (panics) outside
    // 1..=32: more than 16 bits would cost gigabytes, and CT stores 12 to 16 (found by the fuzzer).
    let bits_stored = a.count(tags::BITS_STORED, "BitsStored")?;
    if bits_stored > MAX_BITS_STORED {
        return Err(DicomError::Unsupported {
            file: path.to_owned(),
            what: format!("BitsStored {bits_stored} (at most {MAX_BITS_STORED})"),
        });
    }
    let [row_spacing, col_spacing] = a.numbers::<2>(tags::PIXEL_SPACING, "PixelSpacing")?;
    let orientation = a.numbers::<6>(tags::IMAGE_ORIENTATION_PATIENT, "ImageOrientationPatient")?;
    let position = DVec3::from(a.numbers::<3>(tags::IMAGE_POSITION_PATIENT, "ImagePositionPatient")?);
    let slope = a.optional_number(tags::RESCALE_SLOPE, "RescaleSlope")?.unwrap_or(1.0);
    if slope == 0.0 {
        return Err(a.bad("RescaleSlope", "0".into(), "a finite non-zero number"));
    }
    let intercept = a.optional_number(tags::RESCALE_INTERCEPT, "RescaleIntercept")?.unwrap_or(0.0);
    Ok(Some(Slice {
        file: at,
        path: path.to_owned(),
        series: a.text(tags::SERIES_INSTANCE_UID).map(|s| uid(&s).to_owned()).unwrap_or_default(),
        modality: a.text(tags::MODALITY).unwrap_or_default(),
        description: a.text(tags::SERIES_DESCRIPTION).unwrap_or_default(),
        rows: a.count(tags::ROWS, "Rows")?,
        cols: a.count(tags::COLUMNS, "Columns")?,
        pixel_spacing: [row_spacing, col_spacing],
        orientation,
        position,
        rescale: Rescale::new(slope, intercept),
    }))
}

/// UIDs are padded with NUL to an even length.
fn uid(value: &str) -> &str {
    value.trim_end_matches('\0').trim()
}

fn element(obj: &DefaultDicomObject, tag: dicom_object::Tag) -> Option<&dicom_object::mem::InMemElement> {
    obj.element_opt(tag).ok().flatten()
}

/// Attribute look-ups on one file, with errors that name it.
struct Attributes<'a> {
    obj: &'a DefaultDicomObject,
    path: &'a Path,
}

impl Attributes<'_> {
    fn text(&self, tag: dicom_object::Tag) -> Option<String> {
        let value = element(self.obj, tag)?.to_str().ok()?;
        Some(value.trim().to_owned()).filter(|v| !v.is_empty())
    }

    fn bad(&self, attribute: &'static str, value: String, expected: &'static str) -> DicomError {
        DicomError::BadAttribute { file: self.path.to_owned(), attribute, value, expected }
    }

    /// Exactly `N` finite numbers.
    fn numbers<const N: usize>(
        &self,
        tag: dicom_object::Tag,
        attribute: &'static str,
    ) -> Result<[f64; N], DicomError> {
        let text =
            self.text(tag).ok_or(DicomError::MissingAttribute { file: self.path.to_owned(), attribute })?;
        let parsed: Option<Vec<f64>> =
            text.split('\\').map(|w| w.trim().parse::<f64>().ok().filter(|v| v.is_finite())).collect();
        parsed
            .and_then(|v| <[f64; N]>::try_from(v).ok())
            .ok_or_else(|| self.bad(attribute, text.clone(), "that many finite numbers, separated by \\"))
    }

    fn optional_number(
        &self,
        tag: dicom_object::Tag,
        attribute: &'static str,
    ) -> Result<Option<f64>, DicomError> {
        match self.text(tag) {
            None => Ok(None),
            Some(_) => Ok(Some(self.numbers::<1>(tag, attribute)?[0])),
        }
    }

    /// A positive count (`Rows`, `Columns`).
    fn count(&self, tag: dicom_object::Tag, attribute: &'static str) -> Result<u32, DicomError> {
        let value = element(self.obj, tag)
            .ok_or(DicomError::MissingAttribute { file: self.path.to_owned(), attribute })?
            .to_int::<u32>()
            .ok()
            .filter(|&n| n > 0);
        value.ok_or_else(|| self.bad(attribute, self.text(tag).unwrap_or_default(), "a count ≥ 1"))
    }
}

/// The slices of the one series to read.
fn choose_series(dir: &Path, slices: Vec<Slice>, wanted: Option<&str>) -> Result<Vec<Slice>, DicomError> {
    let mut groups: BTreeMap<String, Vec<Slice>> = BTreeMap::new();
    for slice in slices {
        groups.entry(slice.series.clone()).or_default().push(slice);
    }
    let describe = |groups: &BTreeMap<String, Vec<Slice>>| {
        groups
            .iter()
            .map(|(uid, s)| {
                let uid = if uid.is_empty() { "(no SeriesInstanceUID)" } else { uid };
                format!("{uid}: {} images, {}, \"{}\"", s.len(), s[0].modality, s[0].description)
            })
            .collect()
    };
    match wanted {
        Some(uid) => match groups.remove(uid) {
            Some(series) => Ok(series),
            None => Err(DicomError::Series {
                dir: dir.to_owned(),
                problem: format!("no series {uid}"),
                series: describe(&groups),
            }),
        },
        None if groups.len() > 1 => Err(DicomError::Series {
            dir: dir.to_owned(),
            problem: format!("{} series in one folder; choose one by its SeriesInstanceUID", groups.len()),
            series: describe(&groups),
        }),
        None => Ok(groups.into_values().next().expect("there is at least one slice, so one group")),
    }
}

/// Checks the slices share a grid, sorts them along the normal, checks the steps, and places the grid.
fn arrange(dir: &Path, mut slices: Vec<Slice>) -> Result<(Vec<Slice>, Geometry), DicomError> {
    if slices.len() < 2 {
        return Err(DicomError::TooFewSlices { dir: dir.to_owned(), found: slices.len() });
    }
    check_same_grid(&slices)?;
    let o = slices[0].orientation;
    let row = DVec3::new(o[0], o[1], o[2]);
    let col = DVec3::new(o[3], o[4], o[5]);
    let normal = row.cross(col);
    let [row_spacing, col_spacing] = slices[0].pixel_spacing;
    let placement = |origin, step| {
        Geometry::new(origin, DVec3::new(col_spacing, row_spacing, step), DMat3::from_cols(row, col, normal))
            .map_err(|source| DicomError::Geometry { dir: dir.to_owned(), source })
    };
    // Positions are measured along the normal, which only means something for orthonormal cosines: check
    // them (and the pixel spacing) now, with a stand-in step, before blaming the positions.
    placement(slices[0].position, 1.0)?;
    let along = |s: &Slice| s.position.dot(normal);
    slices.sort_by(|a, b| along(a).total_cmp(&along(b)));
    let positions: Vec<f64> = slices.iter().map(along).collect();
    let step = check_steps(&slices, &positions)?;
    let origin = slices[0].position;
    for s in &slices[1..] {
        let offset = s.position - origin;
        let off_axis = (offset - normal * offset.dot(normal)).length();
        if off_axis > OFF_AXIS_TOLERANCE_MM {
            return Err(DicomError::OffAxis { file: s.path.clone(), offset_mm: off_axis });
        }
    }
    let geometry = placement(origin, step)?;
    Ok((slices, geometry))
}

fn check_same_grid(slices: &[Slice]) -> Result<(), DicomError> {
    let first = &slices[0];
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= SAME_GRID_TOLERANCE);
    for s in &slices[1..] {
        let differs = if (s.rows, s.cols) != (first.rows, first.cols) {
            Some("Rows/Columns")
        } else if !close(&s.pixel_spacing, &first.pixel_spacing) {
            Some("PixelSpacing")
        } else if !close(&s.orientation, &first.orientation) {
            Some("ImageOrientationPatient")
        } else {
            None
        };
        if let Some(attribute) = differs {
            return Err(DicomError::Inconsistent {
                file: s.path.clone(),
                attribute,
                first: first.path.clone(),
            });
        }
    }
    Ok(())
}

/// The mean step, once every step is found to be the typical (median) one. `along`: each slice's
/// position along the normal, sorted.
fn check_steps(slices: &[Slice], along: &[f64]) -> Result<f64, DicomError> {
    let steps: Vec<f64> = along.windows(2).map(|w| w[1] - w[0]).collect();
    let pair = |at: usize| (slices[at].path.clone(), slices[at + 1].path.clone());
    if let Some(at) = steps.iter().position(|&gap| gap < SAME_POSITION_MM) {
        let (first, second) = pair(at);
        return Err(DicomError::DuplicatePosition { first, second, position_mm: along[at] });
    }
    let mut sorted = steps.clone();
    sorted.sort_by(f64::total_cmp);
    let typical = sorted[sorted.len() / 2];
    for (at, &gap) in steps.iter().enumerate() {
        let ratio = gap / typical;
        if (ratio - 1.0).abs() <= STEP_TOLERANCE {
            continue;
        }
        let (before, after) = pair(at);
        let whole = ratio.round();
        if whole >= 2.0 && (ratio - whole).abs() <= STEP_TOLERANCE * whole {
            let missing = whole as usize - 1;
            return Err(DicomError::MissingSlices { before, after, gap_mm: gap, step_mm: typical, missing });
        }
        return Err(DicomError::UnevenSpacing { before, after, gap_mm: gap, step_mm: typical });
    }
    Ok((along[along.len() - 1] - along[0]) / steps.len() as f64)
}

/// Decodes one slice's pixels into `out` (rows × columns voxels), rescaled.
fn decode_slice<T: Voxel>(files: &Files<'_>, slice: &Slice, out: &mut [T]) -> Result<(), DicomError> {
    let file = || slice.path.clone();
    let obj = files.object(slice.file, None)?;
    let decoded = obj
        .decode_pixel_data()
        .map_err(|e| DicomError::Unreadable { file: file(), message: format!("pixel data: {e}") })?;
    let options = ConvertOptions::new().with_modality_lut(ModalityLutOption::Override(slice.rescale));
    let values: Vec<f64> = decoded
        .to_vec_frame_with_options(0, &options)
        .map_err(|e| DicomError::Unreadable { file: file(), message: format!("pixel data: {e}") })?;
    if values.len() != out.len() {
        return Err(DicomError::Unreadable {
            file: file(),
            message: format!("pixel data hold {} values, Rows × Columns is {}", values.len(), out.len()),
        });
    }
    for (o, v) in out.iter_mut().zip(values) {
        *o = T::from_f64(v);
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// An axial slice of series `series` at height `z`, 2 × 3 pixels of 0.5 × 0.75 mm.
    fn slice(series: &str, z: f64) -> Slice {
        Slice {
            file: 0,
            path: PathBuf::from(format!("{series}-{z}.dcm")),
            series: series.to_owned(),
            modality: "CT".to_owned(),
            description: "abdomen".to_owned(),
            rows: 3,
            cols: 2,
            pixel_spacing: [0.75, 0.5],
            orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            position: DVec3::new(-10.0, -20.0, z),
            rescale: Rescale::new(1.0, -1024.0),
        }
    }

    fn stack(zs: &[f64]) -> Vec<Slice> {
        zs.iter().map(|&z| slice("1.2.3", z)).collect()
    }

    #[test]
    fn sorts_along_the_normal_and_steps_from_positions() {
        let (sorted, g) = arrange(Path::new("d"), stack(&[4.0, 0.0, 2.0, 6.0])).unwrap();
        let zs: Vec<f64> = sorted.iter().map(|s| s.position.z).collect();
        assert_eq!(zs, [0.0, 2.0, 4.0, 6.0]);
        assert_eq!(g.spacing(), DVec3::new(0.5, 0.75, 2.0));
        assert_eq!(g.origin(), DVec3::new(-10.0, -20.0, 0.0));
        // Feet-first ordering along a flipped normal: the k axis follows the normal, not the file order.
        let mut flipped = stack(&[0.0, 2.0, 4.0]);
        for s in &mut flipped {
            s.orientation = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0];
        }
        let (sorted, g) = arrange(Path::new("d"), flipped).unwrap();
        assert_eq!(sorted[0].position.z, 4.0);
        assert_eq!(g.direction().z_axis, -DVec3::Z);
    }

    #[test]
    fn refuses_missing_slices_naming_where() {
        let err = arrange(Path::new("d"), stack(&[0.0, 2.0, 4.0, 10.0, 12.0])).unwrap_err();
        match &err {
            DicomError::MissingSlices { before, after, missing: 2, .. } => {
                assert_eq!(before, Path::new("1.2.3-4.dcm"));
                assert_eq!(after, Path::new("1.2.3-10.dcm"));
            }
            other => panic!("{other}"),
        }
        assert!(err.to_string().contains("6.000 mm apart"), "{err}");
    }

    #[test]
    fn refuses_uneven_duplicate_and_off_axis_slices() {
        let err = arrange(Path::new("d"), stack(&[0.0, 2.0, 4.0, 5.0, 7.0])).unwrap_err();
        assert!(matches!(err, DicomError::UnevenSpacing { .. }), "{err}");
        let err = arrange(Path::new("d"), stack(&[0.0, 2.0, 2.0, 4.0])).unwrap_err();
        assert!(matches!(err, DicomError::DuplicatePosition { .. }), "{err}");
        let mut tilted = stack(&[0.0, 2.0, 4.0]);
        tilted[2].position.y += 0.5;
        assert!(matches!(arrange(Path::new("d"), tilted), Err(DicomError::OffAxis { .. })));
        let err = arrange(Path::new("d"), stack(&[0.0])).unwrap_err();
        assert!(matches!(err, DicomError::TooFewSlices { found: 1, .. }), "{err}");
        let mut odd = stack(&[0.0, 2.0, 4.0]);
        odd[1].pixel_spacing = [0.7, 0.5];
        let err = arrange(Path::new("d"), odd).unwrap_err();
        assert!(matches!(err, DicomError::Inconsistent { attribute: "PixelSpacing", .. }), "{err}");
    }

    #[test]
    fn mixed_series_are_refused_unless_one_is_chosen() {
        let mut slices = stack(&[0.0, 2.0]);
        slices.push(slice("9.9", 0.0));
        let err = choose_series(Path::new("d"), slices.clone(), None).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("1.2.3: 2 images, CT") && text.contains("9.9: 1 images"), "{text}");
        assert_eq!(choose_series(Path::new("d"), slices.clone(), Some("9.9")).unwrap().len(), 1);
        let err = choose_series(Path::new("d"), slices, Some("7.7")).unwrap_err();
        assert!(err.to_string().contains("no series 7.7"), "{err}");
    }

    #[test]
    fn an_empty_or_non_dicom_folder_is_named() {
        let dir = std::env::temp_dir().join(format!("flyover-dicom-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("notes.txt"), b"not an image").unwrap();
        let err = read_dicom_series::<i16>(&dir).unwrap_err();
        assert!(matches!(err, DicomError::NoImages { skipped: 1, .. }), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
