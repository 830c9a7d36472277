//! A bounds check of every data element length of a DICOM Part 10 file, run before dicom-rs parses it.
//!
//! dicom-rs (0.10) allocates and zero-fills a value's stated length before reading it, so a 1 KiB file
//! whose header claims a 4 GiB element costs 4 GiB of memory (found by `cargo xtask fuzz`, target
//! `dicom`). This walk reads only tags and lengths — the file meta group (explicit VR little endian), then
//! the data set in its transfer syntax, into sequences and items — and refuses any length that runs past
//! the end of the file (or of the item holding it). Deflated data sets cannot be bounded without
//! inflating them and are refused.

use std::io::{self, Read, Seek, SeekFrom};

use dicom_core::Tag;
use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry, VirtualVr};
use dicom_dictionary_std::StandardDataDictionary;

/// Undefined length: a sequence or item that ends at a delimiter, or encapsulated pixel data.
const UNDEFINED: u32 = u32::MAX;
const PIXEL_DATA: (u16, u16) = (0x7fe0, 0x0010);
const ITEM_GROUP: u16 = 0xfffe;
const ITEM: u16 = 0xe000;
const ITEM_DELIMITER: u16 = 0xe00d;
const SEQUENCE_DELIMITER: u16 = 0xe0dd;
/// Value representations with a 2-byte length in explicit VR (PS3.5 7.1.2); every other, an unknown or
/// invalid one included, has two reserved bytes and a 4-byte length — as dicom-rs reads it, which takes
/// an unknown VR for UN (the fuzzer found a 12-byte value so read as a 1.5 GB length).
const SHORT_VRS: [&[u8; 2]; 21] = [
    b"AE", b"AS", b"AT", b"CS", b"DA", b"DS", b"DT", b"FL", b"FD", b"IS", b"LO", b"LT", b"PN", b"SH", b"SL",
    b"SS", b"ST", b"TM", b"UI", b"UL", b"US",
];
/// The value sizes of the explicit VRs of fixed-size numbers. dicom-rs reads `length / size` values and
/// leaves the rest unread, so a length that is not a multiple shifts everything after it: the next
/// "element" starts inside this value, with whatever length those bytes make (found by the fuzzer).
const VALUE_SIZES: [(&[u8; 2], u32); 14] = [
    (b"SS", 2),
    (b"US", 2),
    (b"OW", 2),
    (b"AT", 4),
    (b"FL", 4),
    (b"SL", 4),
    (b"UL", 4),
    (b"OF", 4),
    (b"OL", 4),
    (b"FD", 8),
    (b"OD", 8),
    (b"SV", 8),
    (b"UV", 8),
    (b"OV", 8),
];
/// Deeper nesting than any real object has; bounds the recursion a hostile file could ask for.
const MAX_DEPTH: usize = 32;
const IMPLICIT_VR_LITTLE_ENDIAN: &str = "1.2.840.10008.1.2";
const EXPLICIT_VR_BIG_ENDIAN: &str = "1.2.840.10008.1.2.2";
const DEFLATED_EXPLICIT_VR_LITTLE_ENDIAN: &str = "1.2.840.10008.1.2.1.99";

/// The size of one value of the fixed-size VR `vr`; 2 for every other (and an unknown) one, as every
/// DICOM value has an even length.
fn value_size(vr: Option<[u8; 2]>) -> u32 {
    vr.and_then(|vr| VALUE_SIZES.iter().find(|(v, _)| **v == vr)).map_or(2, |(_, size)| *size)
}

/// The value representation the standard dictionary gives `tag`, when it gives exactly one.
fn dictionary_vr((group, element): (u16, u16)) -> Option<[u8; 2]> {
    match StandardDataDictionary.by_tag(Tag(group, element))?.vr() {
        VirtualVr::Exact(vr) => Some(vr.to_bytes()),
        _ => None,
    }
}

/// Why a file's lengths cannot be trusted, for [`crate::DicomError::Unreadable`].
pub(crate) type Problem = String;

/// How the data set after the meta group is encoded.
#[derive(Clone, Copy)]
struct Syntax {
    explicit: bool,
    big_endian: bool,
}

/// Checks the file `reader` (of `length` bytes, positioned anywhere) from its start. A file that ends
/// in the middle of a header passes: reading it then fails in dicom-rs, which says so.
pub(crate) fn check(reader: &mut (impl Read + Seek), length: u64) -> io::Result<Result<(), Problem>> {
    reader.seek(SeekFrom::Start(132))?;
    let mut walk = Walk { reader, position: 132 };
    let meta = Syntax { explicit: true, big_endian: false };
    let mut transfer_syntax = String::new();
    // The meta group as dicom-rs reads it: (0002,0000) with its 4-byte group length first, then elements
    // (whatever their group) until that many bytes are read; the data set starts after the last one.
    let Some(first) = walk.header(meta)? else { return Ok(Ok(())) };
    let mut group_length = [0u8; 4];
    if first.tag != (0x0002, 0x0000) || first.length != 4 || !walk.fill(&mut group_length)? {
        // dicom-rs refuses such a meta group before reading any value.
        return Ok(Ok(()));
    }
    let meta_end = walk.position.saturating_add(u64::from(u32::from_le_bytes(group_length)));
    while walk.position < meta_end {
        let Some(header) = walk.header(meta)? else { return Ok(Ok(())) };
        if header.length == UNDEFINED || walk.position + u64::from(header.length) > length {
            return Ok(Err(too_long(header.tag, header.length, length - walk.position.min(length))));
        }
        if header.tag == (0x0002, 0x0010) {
            transfer_syntax = walk.text(header.length)?;
        } else {
            walk.skip(header.length)?;
        }
    }
    let syntax = match transfer_syntax.trim_end_matches(['\0', ' ']) {
        DEFLATED_EXPLICIT_VR_LITTLE_ENDIAN => {
            return Ok(Err("a deflated data set (its lengths cannot be checked before inflating)".into()));
        }
        IMPLICIT_VR_LITTLE_ENDIAN => Syntax { explicit: false, big_endian: false },
        EXPLICIT_VR_BIG_ENDIAN => Syntax { explicit: true, big_endian: true },
        _ => Syntax { explicit: true, big_endian: false },
    };
    walk.data_set(syntax, length, 0)
}

fn too_long(tag: (u16, u16), length: u32, left: u64) -> Problem {
    format!("element ({:04X},{:04X}) claims {length} bytes, but only {left} follow", tag.0, tag.1)
}

struct Header {
    tag: (u16, u16),
    length: u32,
    /// The size of one value of a fixed-size VR (read in explicit VR, looked up in the standard
    /// dictionary in implicit VR); 2 otherwise, as every DICOM value has an even length.
    value_size: u32,
    /// Explicit VR `SQ`; in implicit VR, unknown (`false`).
    sequence: bool,
}

struct Walk<'r, R> {
    reader: &'r mut R,
    position: u64,
}

impl<R: Read + Seek> Walk<'_, R> {
    /// Reads `buf` whole, or says the file ended (`false`).
    fn fill(&mut self, buf: &mut [u8]) -> io::Result<bool> {
        match self.reader.read_exact(buf) {
            Ok(()) => {
                self.position += buf.len() as u64;
                Ok(true)
            }
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => Ok(false),
            Err(e) => Err(e),
        }
    }

    fn peek_tag(&mut self) -> io::Result<Option<(u16, u16)>> {
        let mut raw = [0u8; 4];
        if !self.fill(&mut raw)? {
            return Ok(None);
        }
        self.reader.seek(SeekFrom::Current(-4))?;
        self.position -= 4;
        Ok(Some((u16::from_le_bytes([raw[0], raw[1]]), u16::from_le_bytes([raw[2], raw[3]]))))
    }

    fn skip(&mut self, length: u32) -> io::Result<()> {
        self.reader.seek(SeekFrom::Current(i64::from(length)))?;
        self.position += u64::from(length);
        Ok(())
    }

    fn text(&mut self, length: u32) -> io::Result<String> {
        let mut raw = vec![0u8; length as usize];
        self.fill(&mut raw)?;
        Ok(String::from_utf8_lossy(&raw).into_owned())
    }

    /// Tag, then (explicit VR) VR and length, or (implicit VR, and items and delimiters always) length.
    fn header(&mut self, syntax: Syntax) -> io::Result<Option<Header>> {
        let mut raw = [0u8; 8];
        if !self.fill(&mut raw)? {
            return Ok(None);
        }
        let u16_at = |at: usize| {
            let b = [raw[at], raw[at + 1]];
            if syntax.big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
        };
        let tag = (u16_at(0), u16_at(2));
        let u32_of =
            |b: [u8; 4]| if syntax.big_endian { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) };
        if !syntax.explicit || tag.0 == ITEM_GROUP {
            // Implicit VR: dicom-rs reads the value as the dictionary's VR says, so the same whole-values
            // rule applies to it (the fuzzer found a UL of 6 bytes shifting the stream into a 1.3 GB
            // "length").
            let value_size = if tag.0 == ITEM_GROUP { 2 } else { value_size(dictionary_vr(tag)) };
            return Ok(Some(Header {
                tag,
                length: u32_of([raw[4], raw[5], raw[6], raw[7]]),
                sequence: false,
                value_size,
            }));
        }
        let vr = [raw[4], raw[5]];
        let value_size = value_size(Some(vr));
        if SHORT_VRS.contains(&&vr) {
            return Ok(Some(Header { tag, length: u32::from(u16_at(6)), sequence: false, value_size }));
        }
        let mut long = [0u8; 4];
        if !self.fill(&mut long)? {
            return Ok(None);
        }
        Ok(Some(Header { tag, length: u32_of(long), sequence: &vr == b"SQ", value_size }))
    }

    /// Elements up to `end` (or up to the delimiter that closes an undefined-length container).
    fn data_set(&mut self, syntax: Syntax, end: u64, depth: usize) -> io::Result<Result<(), Problem>> {
        if depth > MAX_DEPTH {
            return Ok(Err(format!("sequences nested more than {MAX_DEPTH} deep")));
        }
        while self.position < end {
            let Some(header) = self.header(syntax)? else { return Ok(Ok(())) };
            let delimiter =
                header.tag == (ITEM_GROUP, ITEM_DELIMITER) || header.tag == (ITEM_GROUP, SEQUENCE_DELIMITER);
            if delimiter && depth > 0 {
                // The container it closes ends here. Any other (FFFE,xxxx) tag, and a delimiter outside
                // every container, dicom-rs reads as an element like any other (the fuzzer found
                // (FFFE,FFFF) with a 4 GB length taken for a delimiter and left unchecked).
                return Ok(Ok(()));
            }
            if header.length == UNDEFINED {
                let inner = if header.tag == PIXEL_DATA {
                    self.fragments(syntax, end)?
                } else {
                    // A sequence (or an item) of undefined length: walk its items to the delimiter.
                    self.data_set(syntax, end, depth + 1)?
                };
                if inner.is_err() {
                    return Ok(inner);
                }
                continue;
            }
            if header.length % header.value_size != 0 {
                let (g, e) = header.tag;
                return Ok(Err(format!(
                    "element ({g:04X},{e:04X}) has {} bytes, not a whole number of {}-byte values",
                    header.length, header.value_size
                )));
            }
            let value_end = self.position + u64::from(header.length);
            if value_end > end {
                return Ok(Err(too_long(header.tag, header.length, end - self.position.min(end))));
            }
            // Items and sequences hold elements whose lengths must fit inside them; implicit VR does
            // not say which elements are sequences, so any value that starts with an item is walked.
            let nested =
                header.tag == (ITEM_GROUP, ITEM) || header.sequence || self.starts_with_item(syntax)?;
            if nested {
                let inner = self.data_set(syntax, value_end, depth + 1)?;
                if inner.is_err() {
                    return Ok(inner);
                }
            }
            self.reader.seek(SeekFrom::Start(value_end))?;
            self.position = value_end;
        }
        Ok(Ok(()))
    }

    fn starts_with_item(&mut self, syntax: Syntax) -> io::Result<bool> {
        let Some(tag) = self.peek_tag()? else { return Ok(false) };
        let tag = if syntax.big_endian { (tag.0.swap_bytes(), tag.1.swap_bytes()) } else { tag };
        Ok(tag == (ITEM_GROUP, ITEM))
    }

    /// Encapsulated pixel data: items of raw fragment bytes up to the sequence delimiter.
    fn fragments(&mut self, syntax: Syntax, end: u64) -> io::Result<Result<(), Problem>> {
        while self.position < end {
            let Some(header) = self.header(Syntax { explicit: false, ..syntax })? else { return Ok(Ok(())) };
            if header.tag != (ITEM_GROUP, ITEM) {
                return Ok(Ok(()));
            }
            if header.length == UNDEFINED || self.position + u64::from(header.length) > end {
                return Ok(Err(too_long(header.tag, header.length, end - self.position.min(end))));
            }
            self.skip(header.length)?;
        }
        Ok(Ok(()))
    }
}
