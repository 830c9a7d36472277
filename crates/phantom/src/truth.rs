//! The ground truth a phantom is built from: the true centerline with its radii, the folds and the polyps,
//! plus what can be measured from them without voxels (length, closest approach, analytic lumen volume).

use std::f64::consts::PI;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::PhantomError;
use crate::detmath::cos_deg;

/// The anatomic parts of the colon, in order from the rectum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum AnatomicSegment {
    /// Low, midline, posterior along the sacrum.
    Rectum,
    /// The tortuous loop in the pelvis.
    Sigmoid,
    /// Up the patient's left flank.
    Descending,
    /// The sharp, high turn on the left.
    SplenicFlexure,
    /// Across to the patient's right, sagging down and forwards.
    Transverse,
    /// The turn high on the right.
    HepaticFlexure,
    /// Down the patient's right flank.
    Ascending,
    /// The widest part, a blind end in the lower right.
    Caecum,
}

impl AnatomicSegment {
    /// Every segment, rectum first.
    pub const ALL: [AnatomicSegment; 8] = [
        Self::Rectum,
        Self::Sigmoid,
        Self::Descending,
        Self::SplenicFlexure,
        Self::Transverse,
        Self::HepaticFlexure,
        Self::Ascending,
        Self::Caecum,
    ];

    /// A snake_case name, for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rectum => "rectum",
            Self::Sigmoid => "sigmoid",
            Self::Descending => "descending",
            Self::SplenicFlexure => "splenic_flexure",
            Self::Transverse => "transverse",
            Self::HepaticFlexure => "hepatic_flexure",
            Self::Ascending => "ascending",
            Self::Caecum => "caecum",
        }
    }
}

/// One point of the true centerline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthPoint {
    /// Position, mm, LPS.
    pub position_mm: DVec3,
    /// Lumen radius of the tube here (folds and polyps not subtracted), mm.
    pub radius_mm: f64,
    /// Arc length from the rectal end, mm.
    pub arc_mm: f64,
    /// Which part of the colon this is.
    pub segment: AnatomicSegment,
}

/// One of a fold's three crescents, between two neighbouring taeniae.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Crescent {
    /// Unit vector from the fold's centre (on the centerline) towards the crescent's deepest point.
    pub direction: DVec3,
    /// Half the crescent's angular extent around the tube, degrees.
    pub half_angle_deg: f64,
}

/// A haustral fold: a thin slab across the tube, protruding inwards in three crescents.
///
/// At angle `Δ` from a crescent's direction the fold protrudes `depth_mm · √q` from the wall, with
/// `q = (cos Δ − cos h) / (1 − cos h)` (h the half angle), so it thins to nothing at the crescent's ends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fold {
    /// Arc position of the fold's mid-plane, mm from the rectal end.
    pub arc_mm: f64,
    /// The centerline point the fold's mid-plane passes through, mm.
    pub center_mm: DVec3,
    /// Unit normal of the mid-plane: the centerline tangent, towards the caecum.
    pub axis: DVec3,
    /// Tube radius at the fold, mm.
    pub tube_radius_mm: f64,
    /// Thickness along the axis, mm.
    pub thickness_mm: f64,
    /// Largest protrusion from the wall into the lumen, mm.
    pub depth_mm: f64,
    /// Which part of the colon it is in.
    pub segment: AnatomicSegment,
    /// The crescents, one per sector between two of the three taeniae.
    pub crescents: Vec<Crescent>,
}

/// Where a polyp sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PolypSite {
    /// On the tube wall between folds.
    Wall,
    /// On the fold face that looks towards the caecum (the proximal colon): hidden from a camera flying
    /// from the rectum towards the caecum.
    FoldProximal,
    /// On the fold face that looks towards the rectum: hidden from a camera flying from the caecum back.
    FoldDistal,
}

/// A sessile polyp: a sphere of soft tissue centred near the surface so that it bulges into the lumen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Polyp {
    /// Index in [`GroundTruth::polyps`].
    pub id: u32,
    /// Centre of the sphere, mm.
    pub center_mm: DVec3,
    /// Sphere radius, mm (the diameter, 2 × this, is what the presets draw in 3–10 mm).
    pub radius_mm: f64,
    /// Arc position of the centerline point it sits beside, mm.
    pub arc_mm: f64,
    /// Wall or which fold face.
    pub site: PolypSite,
    /// Which part of the colon it is in.
    pub segment: AnatomicSegment,
    /// Unit direction it bulges towards (into the lumen).
    pub towards_lumen: DVec3,
    /// How far it rises above the surface it sits on, mm.
    pub protrusion_mm: f64,
}

/// The abdomen outline: an elliptic cylinder along z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyOutline {
    /// Centre in the x-y plane, mm.
    pub center_mm: [f64; 2],
    /// Semi-axes along x and y, mm.
    pub semi_axes_mm: [f64; 2],
}

impl BodyOutline {
    /// Whether a point (any z) is inside the outline.
    pub fn contains(&self, p: DVec3) -> bool {
        let x = (p.x - self.center_mm[0]) / self.semi_axes_mm[0];
        let y = (p.y - self.center_mm[1]) / self.semi_axes_mm[1];
        x * x + y * y < 1.0
    }
}

/// The nearest point of the true centerline to some point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearestPoint {
    /// Arc position of the nearest point, mm.
    pub arc_mm: f64,
    /// Distance to it, mm.
    pub distance_mm: f64,
    /// Tube radius there, mm.
    pub radius_mm: f64,
    /// Index of the centerline point starting the nearest segment.
    pub index: usize,
}

/// Everything the phantom was built from, in millimetres, LPS.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The true centerline, rectum to caecum, in steps of about 1 mm.
    pub centerline: Vec<TruthPoint>,
    /// Haustral folds, by arc.
    pub folds: Vec<Fold>,
    /// Polyps, by id.
    pub polyps: Vec<Polyp>,
    /// The abdomen outline.
    pub body: BodyOutline,
    /// Colon wall thickness, mm.
    pub wall_mm: f64,
}

impl GroundTruth {
    /// The ground truth as JSON.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain structs of numbers and enums always serialise")
    }

    /// Reads a ground truth written by [`Self::to_json_string`], checking that it describes a colon.
    pub fn from_json_str(text: &str) -> Result<Self, PhantomError> {
        let truth: Self = serde_json::from_str(text).map_err(|e| PhantomError::TruthJson(e.to_string()))?;
        truth.check()?;
        Ok(truth)
    }

    fn check(&self) -> Result<(), PhantomError> {
        let invalid = |why: String| Err(PhantomError::InvalidTruth(why));
        if self.centerline.len() < 2 {
            return invalid(format!("centerline has {} points, needs at least 2", self.centerline.len()));
        }
        for (i, p) in self.centerline.iter().enumerate() {
            if !(p.position_mm.is_finite() && positive(p.radius_mm)) {
                return invalid(format!("centerline point {i} has a bad position or radius"));
            }
            let increasing = i == 0 || p.arc_mm > self.centerline[i - 1].arc_mm;
            if !increasing {
                return invalid(format!("centerline arc does not increase at point {i}"));
            }
        }
        for (i, f) in self.folds.iter().enumerate() {
            let sizes = [f.thickness_mm, f.depth_mm, f.tube_radius_mm];
            if !(sizes.into_iter().all(positive) && f.center_mm.is_finite()) {
                return invalid(format!("fold {i} has a bad size or centre"));
            }
        }
        for (i, p) in self.polyps.iter().enumerate() {
            if !(positive(p.radius_mm) && p.center_mm.is_finite()) {
                return invalid(format!("polyp {i} has a bad radius or centre"));
            }
        }
        if !(positive(self.wall_mm) && self.body.semi_axes_mm.into_iter().all(positive)) {
            return invalid("wall thickness and body semi-axes must be positive".to_owned());
        }
        Ok(())
    }

    /// Length of the centerline, mm.
    pub fn length_mm(&self) -> f64 {
        self.centerline.last().map_or(0.0, |p| p.arc_mm)
    }

    /// Arc ranges (mm along the true centerline) within `margin_mm` of a fold or a polyp, beyond their own
    /// half-thickness or radius: where the lumen's inscribed radius departs from the tube's radius, so a
    /// radius comparison against [`TruthPoint::radius_mm`] should skip them.
    pub fn arcs_near_features(&self, margin_mm: f64) -> Vec<std::ops::RangeInclusive<f64>> {
        let folds = self.folds.iter().map(|f| (f.arc_mm, f.thickness_mm / 2.0 + margin_mm));
        let polyps = self.polyps.iter().map(|p| (p.arc_mm, p.radius_mm + margin_mm));
        folds.chain(polyps).map(|(arc, half)| arc - half..=arc + half).collect()
    }

    /// Length of the centerline inside one anatomic segment, mm.
    pub fn segment_length_mm(&self, segment: AnatomicSegment) -> f64 {
        self.centerline
            .windows(2)
            .filter(|w| w[0].segment == segment)
            .map(|w| w[1].arc_mm - w[0].arc_mm)
            .sum()
    }

    /// The nearest point of the centerline polyline to `p` (brute force over its segments).
    pub fn nearest_point(&self, p: DVec3) -> NearestPoint {
        let mut best = NearestPoint { arc_mm: 0.0, distance_mm: f64::INFINITY, radius_mm: 0.0, index: 0 };
        for (index, w) in self.centerline.windows(2).enumerate() {
            let (a, b) = (w[0].position_mm, w[1].position_mm);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let distance_mm = (p - (a + t * ab)).length();
            if distance_mm < best.distance_mm {
                best = NearestPoint {
                    arc_mm: w[0].arc_mm + t * (w[1].arc_mm - w[0].arc_mm),
                    distance_mm,
                    radius_mm: w[0].radius_mm + t * (w[1].radius_mm - w[0].radius_mm),
                    index,
                };
            }
        }
        best
    }

    /// The smallest lumen-to-lumen distance between two distinct parts of the colon, mm: the minimum of
    /// `|pᵢ − pⱼ| − rᵢ − rⱼ` over centerline points further apart along the colon than `π (rᵢ + rⱼ)` (more
    /// than a hairpin turn, so neighbouring cross-sections of one tube do not count). The tissue between the
    /// two lumens is this thick; negative values mean the tube runs into itself.
    pub fn closest_approach(&self) -> ClosestApproach {
        closest_approach(&self.centerline)
    }

    /// Analytic volume of the lumen with its surface moved `inset_mm` inwards (0: the true lumen; use
    /// [`crate::PhantomParams::threshold_inset_mm`] to compare with a threshold segmentation), millilitres.
    ///
    /// The tube's swept volume `Σ π r² ds` plus its two hemispherical end caps, less the folds' crescents
    /// and the polyps' caps. Good to a few per cent (it ignores the tube's curvature and overlaps).
    pub fn lumen_volume_ml(&self, inset_mm: f64) -> f64 {
        let r = |p: &TruthPoint| (p.radius_mm - inset_mm).max(0.0);
        let disc = |p: &TruthPoint| PI * r(p) * r(p);
        let tube: f64 = self
            .centerline
            .windows(2)
            .map(|w| 0.5 * (disc(&w[0]) + disc(&w[1])) * (w[1].arc_mm - w[0].arc_mm))
            .sum();
        let cap = |p: Option<&TruthPoint>| p.map_or(0.0, |p| 2.0 / 3.0 * disc(p) * r(p));
        let caps = cap(self.centerline.first()) + cap(self.centerline.last());
        let folds: f64 = self.folds.iter().map(|f| fold_volume_mm3(f, inset_mm)).sum();
        let polyps: f64 = self
            .polyps
            .iter()
            .map(|p| {
                let radius = p.radius_mm + inset_mm;
                let height = p.protrusion_mm.min(2.0 * radius);
                PI * height * height * (3.0 * radius - height) / 3.0
            })
            .sum();
        (tube + caps - folds - polyps) / 1000.0
    }
}

/// Where [`GroundTruth::closest_approach`] found the two parts of the colon nearest each other.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestApproach {
    /// Lumen-to-lumen distance, mm.
    pub gap_mm: f64,
    /// Arc positions of the two centerline points, mm.
    pub arc_mm: [f64; 2],
}

/// Finite and greater than zero.
fn positive(x: f64) -> bool {
    x > 0.0 && x.is_finite()
}

/// [`GroundTruth::closest_approach`] of a bare centerline.
pub(crate) fn closest_approach(c: &[TruthPoint]) -> ClosestApproach {
    let mut best = ClosestApproach { gap_mm: f64::INFINITY, arc_mm: [0.0, 0.0] };
    for a in c {
        // Every qualifying partner lies beyond π·rᵢ along the colon; the exact bound is checked per pair.
        let first = c.partition_point(|b| b.arc_mm <= a.arc_mm + PI * a.radius_mm);
        for b in &c[first..] {
            if b.arc_mm - a.arc_mm <= PI * (a.radius_mm + b.radius_mm) {
                continue;
            }
            let gap = (a.position_mm - b.position_mm).length() - a.radius_mm - b.radius_mm;
            if gap < best.gap_mm {
                best = ClosestApproach { gap_mm: gap, arc_mm: [a.arc_mm, b.arc_mm] };
            }
        }
    }
    best
}

/// How far a crescent protrudes, as a fraction of its depth, at `cos_delta` (cosine of the angle from its
/// deepest direction) given the cosine of its half angle.
pub(crate) fn crescent_profile(cos_delta: f64, cos_half: f64) -> f64 {
    let q = (cos_delta - cos_half) / (1.0 - cos_half);
    if q > 0.0 { q.min(1.0).sqrt() } else { 0.0 }
}

/// Volume a fold takes out of the (inset) lumen: its crescents' annular area times its thickness.
fn fold_volume_mm3(fold: &Fold, inset_mm: f64) -> f64 {
    const STEPS: usize = 64;
    let outer = fold.tube_radius_mm - inset_mm;
    let thickness = fold.thickness_mm + 2.0 * inset_mm;
    fold.crescents
        .iter()
        .map(|c| {
            let h = c.half_angle_deg;
            let cos_half = cos_deg(h);
            let dtheta = (2.0 * h / STEPS as f64).to_radians();
            let area: f64 = (0..STEPS)
                .map(|s| {
                    let delta = -h + (s as f64 + 0.5) * 2.0 * h / STEPS as f64;
                    let depth = fold.depth_mm * crescent_profile(cos_deg(delta), cos_half);
                    let inner = (outer - depth).max(0.0);
                    0.5 * (outer * outer - inner * inner) * dtheta
                })
                .sum();
            area * thickness
        })
        .sum()
}
