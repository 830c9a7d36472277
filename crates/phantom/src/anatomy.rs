//! The colon's path for each preset: control points from the rectum to the caecum, in LPS millimetres.
//!
//! The body axis frame is LPS: +x the patient's left, +y posterior, +z superior. Each control point carries
//! the lumen radius there and the anatomic segment of the span that starts at it. The shapes follow the
//! textbook layout: the rectum low, midline and posterior along the sacrum; a tortuous sigmoid looping in
//! the pelvis; the descending colon up the left flank; a sharp, high splenic flexure; the transverse colon
//! sagging down and forwards as it crosses to the right; the hepatic flexure high on the right; the
//! ascending colon down the right flank; the caecum, widest, as a blind end in the lower right.
//!
//! `jitter` scales the seeded displacement of a point: 0 pins it, which the small preset uses where two
//! loops are meant to pass a few millimetres apart.

use crate::{AnatomicSegment, Preset};

/// One control point of the path.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ControlPoint {
    /// Position, mm, LPS.
    pub(crate) position: [f64; 3],
    /// Lumen radius, mm.
    pub(crate) radius: f64,
    /// Segment of the span from this point to the next.
    pub(crate) segment: AnatomicSegment,
    /// Multiplier of the seeded jitter (0: pinned).
    pub(crate) jitter: f64,
}

const fn cp(x: f64, y: f64, z: f64, radius: f64, segment: AnatomicSegment, jitter: f64) -> ControlPoint {
    ControlPoint { position: [x, y, z], radius, segment, jitter }
}

use AnatomicSegment::{
    Ascending as A, Caecum as C, Descending as D, HepaticFlexure as H, Rectum as R, Sigmoid as S,
    SplenicFlexure as F, Transverse as T,
};

/// About 1.4 m of colon in a 379 × 379 × 435 mm field of view.
const CLINICAL: [ControlPoint; 33] = [
    cp(0.0, 45.0, -186.0, 18.0, R, 0.5),
    cp(0.0, 72.0, -160.0, 21.0, R, 1.0),
    cp(2.0, 82.0, -125.0, 22.0, R, 1.0),
    cp(4.0, 70.0, -92.0, 18.0, S, 1.0),
    cp(-18.0, 40.0, -75.0, 15.0, S, 1.0),
    cp(-40.0, 8.0, -78.0, 14.0, S, 1.0),
    cp(-46.0, -32.0, -100.0, 14.0, S, 1.0),
    cp(-22.0, -64.0, -110.0, 14.0, S, 1.0),
    cp(15.0, -70.0, -90.0, 14.0, S, 1.0),
    cp(35.0, -45.0, -55.0, 14.0, S, 1.0),
    cp(20.0, -10.0, -35.0, 14.0, S, 1.0),
    cp(45.0, 20.0, -45.0, 15.0, S, 1.0),
    cp(85.0, 35.0, -70.0, 15.0, S, 1.0),
    cp(115.0, 40.0, -50.0, 16.0, D, 1.0),
    cp(118.0, 42.0, 0.0, 16.0, D, 1.0),
    cp(119.0, 44.0, 60.0, 17.0, D, 0.4),
    cp(118.0, 45.0, 115.0, 18.0, F, 0.4),
    cp(110.0, 30.0, 160.0, 19.0, F, 0.4),
    cp(96.0, 0.0, 172.0, 19.0, F, 0.4),
    cp(86.0, -25.0, 150.0, 20.0, T, 0.4),
    cp(60.0, -55.0, 110.0, 22.0, T, 1.0),
    cp(20.0, -80.0, 60.0, 23.0, T, 1.0),
    cp(-25.0, -80.0, 60.0, 23.0, T, 1.0),
    cp(-62.0, -55.0, 110.0, 24.0, T, 0.4),
    cp(-88.0, -25.0, 152.0, 22.0, H, 0.4),
    cp(-100.0, 2.0, 176.0, 21.0, H, 0.4),
    cp(-112.0, 32.0, 162.0, 22.0, A, 0.4),
    cp(-116.0, 38.0, 115.0, 24.0, A, 1.0),
    cp(-114.0, 32.0, 60.0, 26.0, A, 1.0),
    cp(-112.0, 25.0, 0.0, 27.0, A, 1.0),
    cp(-110.0, 18.0, -50.0, 28.0, C, 1.0),
    cp(-106.0, 10.0, -90.0, 30.0, C, 1.0),
    cp(-102.0, 2.0, -114.0, 30.0, C, 0.5),
];

/// About 0.58 m of colon in a 192 × 180 × 204 mm field of view. The sigmoid's anterior loop rises under the
/// sag of the transverse colon (the pinned points) so that the two pass about 5 mm apart.
const SMALL: [ControlPoint; 26] = [
    cp(0.0, 22.0, -76.0, 11.0, R, 0.5),
    cp(0.0, 34.0, -60.0, 12.0, R, 1.0),
    cp(0.0, 32.0, -44.0, 12.0, R, 1.0),
    cp(-8.0, 20.0, -32.0, 10.0, S, 1.0),
    cp(-24.0, 4.0, -30.0, 9.5, S, 1.0),
    cp(-24.0, -16.0, -22.0, 9.5, S, 0.5),
    cp(-8.0, -28.0, -12.0, 9.5, S, 0.0),
    cp(12.0, -26.0, -14.0, 9.5, S, 0.0),
    cp(28.0, -10.0, -26.0, 9.5, S, 0.5),
    cp(44.0, 12.0, -34.0, 10.0, D, 1.0),
    cp(56.0, 20.0, -14.0, 10.5, D, 1.0),
    cp(60.0, 22.0, 18.0, 10.5, D, 0.4),
    cp(56.0, 18.0, 48.0, 10.5, F, 0.4),
    cp(48.0, 6.0, 68.0, 10.5, F, 0.4),
    cp(36.0, -12.0, 64.0, 11.5, T, 0.4),
    cp(24.0, -24.0, 40.0, 12.0, T, 0.5),
    cp(14.0, -30.0, 12.0, 12.0, T, 0.0),
    cp(-14.0, -30.0, 12.0, 12.0, T, 0.0),
    cp(-24.0, -24.0, 40.0, 12.0, T, 0.4),
    cp(-36.0, -12.0, 64.0, 11.5, H, 0.4),
    cp(-48.0, 6.0, 68.0, 11.0, H, 0.4),
    cp(-56.0, 18.0, 48.0, 12.0, A, 0.4),
    cp(-60.0, 22.0, 18.0, 13.0, A, 1.0),
    cp(-60.0, 16.0, -10.0, 14.0, C, 1.0),
    cp(-58.0, 8.0, -28.0, 15.0, C, 1.0),
    cp(-54.0, 2.0, -40.0, 15.0, C, 0.5),
];

/// The preset's control points, rectum first.
pub(crate) fn control_points(preset: Preset) -> &'static [ControlPoint] {
    match preset {
        Preset::Clinical => &CLINICAL,
        Preset::Small => &SMALL,
    }
}
