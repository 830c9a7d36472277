//! Coverage of the small phantom's surface with fly-through cameras along its true centerline, one every
//! 5 mm each way: the two methods agree, unions behave, polyps and patches are consistent.
#![allow(clippy::unwrap_used)]

mod common;

use std::time::Instant;

use common::flight::{flythrough, truth_centerline};
use flyover_coverage::{
    CoverageParams, Method, Pass, PolypSpec, Surface, agreement_pp, measure_coverage, summary,
};
use flyover_mesh::{MeshParams, extract_surface};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_render::Scene;
use flyover_volume::{SegmentParams, segment};

#[test]
fn small_phantom_flythrough_methods_agree() {
    let phantom = generate(&PhantomParams::preset(Preset::Small)).unwrap();
    let lumen = segment(&phantom.scan, &SegmentParams::default()).unwrap();
    let mesh = extract_surface(&phantom.scan, &lumen, &MeshParams::default()).unwrap();
    let centerline = truth_centerline(&phantom.truth);
    let start = Instant::now();
    // About one sample per triangle (the small phantom's average triangle is ~0.8 mm²), to keep the ray
    // method's cost down; the agreement is about deciding occlusion, not about the sampling density.
    let params = CoverageParams { sample_area_mm2: 1.0, ..Default::default() };
    let surface = Surface::new(&mesh, &centerline, &params).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    eprintln!(
        "{} triangles, {} samples, {:.0} mm²; surface + scene {:.2} s",
        mesh.triangle_count(),
        surface.sample_count(),
        surface.area_mm2(),
        start.elapsed().as_secs_f64()
    );
    let [ante, retro] = flythrough(&centerline, 5.0, 128);
    let mut coverages = Vec::new();
    for method in [Method::IdBuffer, Method::Rays] {
        let t = Instant::now();
        let a = measure_coverage(&surface, &[Pass::whole(&scene, &ante)], method).unwrap();
        let r = measure_coverage(&surface, &[Pass::whole(&scene, &retro)], method).unwrap();
        let both = a.union(&r).unwrap();
        eprintln!(
            "{method:?}: antegrade {:.3} %, retrograde {:.3} %, both {:.3} % ({} views each way, {:.2} s)",
            a.percent(),
            r.percent(),
            both.percent(),
            ante.len(),
            t.elapsed().as_secs_f64()
        );
        assert!(both.percent() >= a.percent().max(r.percent()));
        coverages.push([a, r, both]);
    }
    for (i, name) in ["antegrade", "retrograde", "both"].iter().enumerate() {
        let pp = agreement_pp(&coverages[0][i], &coverages[1][i]).unwrap();
        eprintln!("{name}: methods {pp:.3} pp apart");
        assert!(pp < 0.5, "{name}: {pp} pp");
    }
    let both = &coverages[0][2];
    eprintln!("{}", summary(both));
    for p in &phantom.truth.polyps {
        let spec = PolypSpec { id: p.id, center_mm: p.center_mm, radius_mm: p.radius_mm };
        let f = [0, 1].map(|d| coverages[0][d].polyp(&spec).unwrap());
        eprintln!(
            "polyp {} ({:?}, r {:.1}): {:.0} mm², antegrade {:.2}, retrograde {:.2}",
            p.id,
            p.site,
            p.radius_mm,
            f[0].surface_mm2(),
            f[0].seen_fraction(),
            f[1].seen_fraction()
        );
        assert!(f[0].surface_mm2() > 0.0, "the mesh has the polyp");
    }
}
