//! A minimal DICOM Part 10 writer — explicit VR little endian, uncompressed signed 16-bit CT slices —
//! for the reader's tests and the DICOM fuzz seeds (`xtask/src/fuzz.rs` includes this file). Kept by
//! hand rather than through dicom-rs's writer so the element list can be bent into hostile shapes
//! (wrong VRs, odd values, missing attributes) that a typed writer would refuse.

/// One data element: tag `(group, element)`, value representation and value bytes (padded on writing).
#[derive(Clone, Debug)]
pub(crate) struct Element {
    pub(crate) tag: (u16, u16),
    pub(crate) vr: [u8; 2],
    pub(crate) value: Vec<u8>,
}

/// The CT Image Storage SOP class.
const CT_IMAGE_STORAGE: &str = "1.2.840.10008.5.1.4.1.1.2";
const EXPLICIT_VR_LITTLE_ENDIAN: &str = "1.2.840.10008.1.2.1";
/// A UUID-derived (2.25) root made up for these files, so they claim no one's implementation.
const IMPLEMENTATION_UID: &str = "2.25.187403365401288624417359466112094830891";

/// Value representations written with a 4-byte length after two reserved bytes.
const LONG_VRS: [&[u8; 2]; 9] = [b"OB", b"OW", b"OF", b"OD", b"OL", b"SQ", b"UT", b"UN", b"UC"];

/// A text element (`DS`, `UI`, `CS`, …).
pub(crate) fn text(tag: (u16, u16), vr: &[u8; 2], value: &str) -> Element {
    Element { tag, vr: *vr, value: value.as_bytes().to_vec() }
}

/// An unsigned short (`US`) element.
pub(crate) fn ushort(tag: (u16, u16), value: u16) -> Element {
    Element { tag, vr: *b"US", value: value.to_le_bytes().to_vec() }
}

/// An axial CT slice of `cols` × `rows` pixels (0.5 mm apart along rows, 0.75 mm down columns) at height
/// `z` mm in series `series`, stored values `pixels` (row by row) rescaled by 1 and -1024.
pub(crate) fn ct_slice(series: &str, z: f64, cols: u16, rows: u16, pixels: &[i16]) -> Vec<Element> {
    let pixel_bytes = pixels.iter().flat_map(|p| p.to_le_bytes()).collect();
    vec![
        text((0x0008, 0x0016), b"UI", CT_IMAGE_STORAGE),
        text((0x0008, 0x0018), b"UI", &format!("{series}.{}", (z * 1000.0).round() as i64 & 0xffff)),
        text((0x0008, 0x0060), b"CS", "CT"),
        text((0x0008, 0x103e), b"LO", "synthetic"),
        text((0x0020, 0x000e), b"UI", series),
        text((0x0020, 0x0032), b"DS", &format!("-10\\-20\\{z}")),
        text((0x0020, 0x0037), b"DS", "1\\0\\0\\0\\1\\0"),
        ushort((0x0028, 0x0002), 1),
        text((0x0028, 0x0004), b"CS", "MONOCHROME2"),
        ushort((0x0028, 0x0010), rows),
        ushort((0x0028, 0x0011), cols),
        text((0x0028, 0x0030), b"DS", "0.75\\0.5"),
        ushort((0x0028, 0x0100), 16),
        ushort((0x0028, 0x0101), 16),
        ushort((0x0028, 0x0102), 15),
        ushort((0x0028, 0x0103), 1),
        text((0x0028, 0x1052), b"DS", "-1024"),
        text((0x0028, 0x1053), b"DS", "1"),
        Element { tag: (0x7fe0, 0x0010), vr: *b"OW", value: pixel_bytes },
    ]
}

/// The Part 10 file: preamble, `DICM`, file meta group, then `elements` (which must be in tag order).
pub(crate) fn file(elements: &[Element]) -> Vec<u8> {
    let find = |tag| elements.iter().find(|e| e.tag == tag).map_or(&[][..], |e| &e.value[..]);
    let sop_class = String::from_utf8_lossy(find((0x0008, 0x0016))).into_owned();
    let sop_instance = String::from_utf8_lossy(find((0x0008, 0x0018))).into_owned();
    let meta = [
        Element { tag: (0x0002, 0x0001), vr: *b"OB", value: vec![0, 1] },
        text((0x0002, 0x0002), b"UI", &sop_class),
        text((0x0002, 0x0003), b"UI", &sop_instance),
        text((0x0002, 0x0010), b"UI", EXPLICIT_VR_LITTLE_ENDIAN),
        text((0x0002, 0x0012), b"UI", IMPLEMENTATION_UID),
    ];
    let mut meta_bytes = Vec::new();
    meta.iter().for_each(|e| write_element(&mut meta_bytes, e));
    let mut out = vec![0u8; 128];
    out.extend(b"DICM");
    let group_length = Element {
        tag: (0x0002, 0x0000),
        vr: *b"UL",
        value: (meta_bytes.len() as u32).to_le_bytes().to_vec(),
    };
    write_element(&mut out, &group_length);
    out.extend(meta_bytes);
    elements.iter().for_each(|e| write_element(&mut out, e));
    out
}

/// Tag, VR, length and value, padded to an even length as DICOM requires (UIDs with NUL, binary
/// values with zero, text with a space).
fn write_element(out: &mut Vec<u8>, element: &Element) {
    let mut value = element.value.clone();
    if value.len() % 2 == 1 {
        value.push(if [b"UI", b"OB", b"OW", b"UN"].contains(&&element.vr) { 0 } else { b' ' });
    }
    out.extend(element.tag.0.to_le_bytes());
    out.extend(element.tag.1.to_le_bytes());
    out.extend(element.vr);
    if LONG_VRS.contains(&&element.vr) {
        out.extend([0, 0]);
        out.extend((value.len() as u32).to_le_bytes());
    } else {
        out.extend((value.len() as u16).to_le_bytes());
    }
    out.extend(value);
}
