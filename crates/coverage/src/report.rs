//! The `stages.coverage` section of `report.json` (the paper's Table 1 rows, the split-orientation
//! repeat, the methods' agreement, the flagged patches and the polyps), and the golden-file summary.

use std::fmt::Write;

use flyover_volume::fnv1a64;
use serde::Serialize;

use crate::{Coverage, CoverageError, Patch, PolypSpec};

/// One value per direction of travel, and one for both together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Directions<T> {
    /// Rectum to caecum.
    pub antegrade: T,
    /// Caecum to rectum.
    pub retrograde: T,
    /// Both directions: for coverages, the union of the two.
    pub both: T,
}

/// Coverage of one kind of navigation, percent: each direction alone and both together.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DirectionPercents {
    /// Rectum to caecum, percent.
    pub antegrade: f64,
    /// Caecum to rectum, percent.
    pub retrograde: f64,
    /// Seen in either direction, percent.
    pub both: f64,
}

/// A flagged unseen patch as reported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PatchReport {
    /// Unseen area, mm².
    pub area_mm2: f64,
    /// Centroid, mm, LPS.
    pub centroid: [f64; 3],
    /// Arc position along the centerline, mm.
    pub arc_mm: f64,
}

/// Share of a polyp's surface each navigation saw, 0 to 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PolypFractions {
    /// Fly-over, antegrade (one pass, as the method is meant to be read).
    pub flyover: f64,
    /// Fly-through, antegrade.
    pub flythrough_antegrade: f64,
    /// Fly-through, retrograde.
    pub flythrough_retrograde: f64,
}

/// One polyp as reported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PolypReport {
    /// The polyp's id.
    pub id: u32,
    /// Its radius, mm.
    pub radius_mm: f64,
    /// Share of its surface seen by each navigation.
    pub seen_fraction: PolypFractions,
}

/// `stages.coverage` of `report.json`, with exactly the keys the issue names.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoverageReport {
    /// Fly-over coverage, percent.
    pub flyover: DirectionPercents,
    /// Fly-through coverage, percent.
    pub flythrough: DirectionPercents,
    /// Fly-over at the 0° and the 90° split, both directions each, together, percent.
    pub flyover_union_0_90: f64,
    /// How far the two methods disagree, percentage points.
    pub methods_agree_pp: f64,
    /// The flagged unseen patches of the navigation chosen for them, largest first.
    pub unseen_patches: Vec<PatchReport>,
    /// Every polyp.
    pub polyps: Vec<PolypReport>,
    /// Wall time of the coverage stage, seconds.
    pub seconds: f64,
}

/// What the report is built from: the coverages of every navigation, one surface, one method.
#[derive(Clone, Copy, Debug)]
pub struct ReportInputs<'c, 's> {
    /// Fly-over at the 0° split. The caller has the unions at hand (and a fly-over's two directions
    /// are often one measurement), so they are given rather than recomputed.
    pub flyover: Directions<&'c Coverage<'s>>,
    /// The union of the fly-over's both directions at 0° and at the split plane turned by 90°.
    pub flyover_union_0_90: &'c Coverage<'s>,
    /// Fly-through.
    pub flythrough: Directions<&'c Coverage<'s>>,
    /// The navigation whose flagged unseen patches are listed (e.g. the fly-over's union of directions,
    /// what is left for the reader to review, or a fly-through's, what the fly-over spares).
    pub patches_of: &'c Coverage<'s>,
    /// The ground-truth polyps.
    pub polyps: &'c [PolypSpec],
    /// The methods' disagreement measured by the caller ([`crate::agreement_pp`]), percentage points.
    pub methods_agree_pp: f64,
    /// The stage's wall time, seconds.
    pub seconds: f64,
}

/// Builds `stages.coverage` from every navigation's coverages, which must all be of one surface by one
/// method.
pub fn coverage_report(inputs: &ReportInputs<'_, '_>) -> Result<CoverageReport, CoverageError> {
    for (name, value) in [("methods_agree_pp", inputs.methods_agree_pp), ("seconds", inputs.seconds)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(CoverageError::BadParameter { name, value, reason: "must be finite and >= 0" });
        }
    }
    let (f, t) = (&inputs.flyover, &inputs.flythrough);
    for other in [
        f.retrograde,
        f.both,
        t.antegrade,
        t.retrograde,
        t.both,
        inputs.flyover_union_0_90,
        inputs.patches_of,
    ] {
        f.antegrade.check_compatible(other)?;
        if other.method() != f.antegrade.method() {
            return Err(CoverageError::Incompatible("measured by different methods"));
        }
    }
    let percents = |d: &Directions<&Coverage<'_>>| DirectionPercents {
        antegrade: d.antegrade.percent(),
        retrograde: d.retrograde.percent(),
        both: d.both.percent(),
    };
    let unseen_patches = inputs
        .patches_of
        .flagged_patches()
        .map(|p| PatchReport {
            area_mm2: p.area_mm2(),
            centroid: p.centroid_mm().to_array(),
            arc_mm: p.arc_mm(),
        })
        .collect();
    let fraction = |c: &Coverage<'_>, p: &PolypSpec| c.polyp(p).map(|v| v.seen_fraction());
    let polyps = inputs
        .polyps
        .iter()
        .map(|p| {
            Ok(PolypReport {
                id: p.id,
                radius_mm: p.radius_mm,
                seen_fraction: PolypFractions {
                    flyover: fraction(inputs.flyover.antegrade, p)?,
                    flythrough_antegrade: fraction(inputs.flythrough.antegrade, p)?,
                    flythrough_retrograde: fraction(inputs.flythrough.retrograde, p)?,
                },
            })
        })
        .collect::<Result<_, CoverageError>>()?;
    Ok(CoverageReport {
        flyover: percents(&inputs.flyover),
        flythrough: percents(&inputs.flythrough),
        flyover_union_0_90: inputs.flyover_union_0_90.percent(),
        methods_agree_pp: inputs.methods_agree_pp,
        unseen_patches,
        polyps,
        seconds: inputs.seconds,
    })
}

/// `key = value` lines about a coverage for golden files: method, counts, areas (mm², 3 decimals),
/// coverage (percent, 4 decimals), an FNV-1a hash of the seen-sample bits, and the patches.
pub fn summary(coverage: &Coverage<'_>) -> String {
    let surface = coverage.surface();
    let patches = coverage.patches();
    let flagged: Vec<_> = coverage.flagged_patches().collect();
    let mut s = String::new();
    let _ = writeln!(s, "method = {}", coverage.method().name());
    let _ = writeln!(s, "views = {}", coverage.view_count());
    let _ = writeln!(s, "triangles = {}", surface.mesh().triangle_count());
    let _ = writeln!(s, "samples = {}", surface.sample_count());
    let _ = writeln!(s, "seen_samples = {}", coverage.seen_sample_count());
    let _ = writeln!(s, "area_mm2 = {:.3}", coverage.area_mm2());
    let _ = writeln!(s, "seen_area_mm2 = {:.3}", coverage.seen_area_mm2());
    let _ = writeln!(s, "coverage_percent = {:.4}", coverage.percent());
    let bits = coverage.seen_bits().iter().flat_map(|w| w.to_le_bytes());
    let _ = writeln!(s, "seen_fnv1a64 = {:016x}", fnv1a64(bits));
    let _ = writeln!(s, "patches = {}", patches.len());
    let _ = writeln!(s, "unseen_in_patches_mm2 = {:.3}", total_area(patches.iter()));
    let _ = writeln!(s, "flagged_patches = {}", flagged.len());
    let _ = writeln!(s, "flagged_area_mm2 = {:.3}", total_area(flagged.iter().copied()));
    for p in patches.iter().take(3) {
        let c = p.centroid_mm();
        let _ = writeln!(
            s,
            "patch = {:.3} mm2 at {:.2} {:.2} {:.2} arc {:.1}",
            p.area_mm2(),
            c.x,
            c.y,
            c.z,
            p.arc_mm()
        );
    }
    s
}

/// Summed area of patches, mm²; `0.0` (not `-0.0`, the float sum of nothing) for none.
fn total_area<'p>(patches: impl Iterator<Item = &'p Patch>) -> f64 {
    patches.fold(0.0, |sum, p| sum + p.area_mm2())
}
