//! Synthetic scenes with known visibility: tubes, fold-like rings, planes, occluders and specks, built
//! triangle by triangle with the lumen side chosen explicitly.
#![allow(dead_code, unreachable_pub)]

pub mod flight;

use std::collections::HashMap;

use flyover_centerline::{Centerline, CenterlinePoint};
use flyover_mesh::SurfaceMesh;
use glam::DVec3;

/// Triangles under construction; vertices at the same position are welded, as the pipeline's meshes are.
#[derive(Default)]
pub struct Builder {
    positions: Vec<[f32; 3]>,
    normal_sums: Vec<DVec3>,
    index: HashMap<[u32; 3], u32>,
    triangles: Vec<[u32; 3]>,
}

impl Builder {
    fn vertex(&mut self, p: DVec3) -> u32 {
        let p = p.as_vec3().to_array();
        let next = self.positions.len() as u32;
        let v = *self.index.entry(p.map(f32::to_bits)).or_insert(next);
        if v == next {
            self.positions.push(p);
            self.normal_sums.push(DVec3::ZERO);
        }
        v
    }

    /// Adds triangle `abc`, wound so that its right-hand normal points along `lumen` (the side it is seen from).
    pub fn triangle(&mut self, a: DVec3, b: DVec3, c: DVec3, lumen: DVec3) {
        let normal = (b - a).cross(c - a);
        let [a, b, c] = if normal.dot(lumen) >= 0.0 { [a, b, c] } else { [a, c, b] };
        let face = (b - a).cross(c - a);
        let t = [a, b, c].map(|p| self.vertex(p));
        for v in t {
            self.normal_sums[v as usize] += face;
        }
        self.triangles.push(t);
    }

    /// Adds quad `abcd` (in order around it) as two triangles facing `lumen`.
    pub fn quad(&mut self, [a, b, c, d]: [DVec3; 4], lumen: DVec3) {
        self.triangle(a, b, c, lumen);
        self.triangle(a, c, d, lumen);
    }

    /// The mesh, vertex normals the (area-weighted) mean of their faces'.
    pub fn build(self) -> SurfaceMesh {
        let normals = self
            .normal_sums
            .iter()
            .map(|n| n.try_normalize().unwrap_or(DVec3::Z).as_vec3().to_array())
            .collect();
        SurfaceMesh::new(self.positions, normals, self.triangles).expect("builder meshes are valid")
    }
}

/// A point at radius `r`, angle `a` around the z axis, height `z`.
pub fn polar(r: f64, a: f64, z: f64) -> DVec3 {
    DVec3::new(r * a.cos(), r * a.sin(), z)
}

/// The inner wall of a tube of `radius` along z from 0 to `length`, `around` facets round and rings
/// `step` mm apart, seen from its axis; with `caps`, closed by discs at both ends facing inwards.
pub fn tube(b: &mut Builder, radius: f64, length: f64, around: usize, step: f64, caps: bool) {
    let rings = (length / step).round() as usize;
    let angle = |i: usize| std::f64::consts::TAU * i as f64 / around as f64;
    for k in 0..rings {
        let (z0, z1) = (length * k as f64 / rings as f64, length * (k + 1) as f64 / rings as f64);
        for i in 0..around {
            let (a0, a1) = (angle(i), angle(i + 1));
            let inwards = -polar(1.0, 0.5 * (a0 + a1), 0.0);
            b.quad(
                [polar(radius, a0, z0), polar(radius, a1, z0), polar(radius, a1, z1), polar(radius, a0, z1)],
                inwards,
            );
        }
    }
    if caps {
        for (z, inwards) in [(0.0, DVec3::Z), (length, -DVec3::Z)] {
            disc(b, DVec3::new(0.0, 0.0, z), 0.0, radius, around, inwards);
        }
    }
}

/// An annulus in the plane z = `center.z` between radii `inner` and `outer`, facing `lumen` (±z).
pub fn disc(b: &mut Builder, center: DVec3, inner: f64, outer: f64, around: usize, lumen: DVec3) {
    let bands = (((outer - inner) / 1.0).ceil() as usize).max(1);
    let radius = |j: usize| inner + (outer - inner) * j as f64 / bands as f64;
    for j in 0..bands {
        for i in 0..around {
            let (a0, a1) = (
                std::f64::consts::TAU * i as f64 / around as f64,
                std::f64::consts::TAU * (i + 1) as f64 / around as f64,
            );
            let (r0, r1) = (radius(j), radius(j + 1));
            let at = |r: f64, a: f64| center + polar(r, a, 0.0);
            if r0 == 0.0 {
                b.triangle(center, at(r1, a0), at(r1, a1), lumen);
            } else {
                b.quad([at(r0, a0), at(r0, a1), at(r1, a1), at(r1, a0)], lumen);
            }
        }
    }
}

/// A fold-like ring across the tube at `z`, `thickness` thick along z, from radius `inner` to `outer`:
/// a front face looking towards −z, a back face towards +z and an inner band facing the axis.
pub fn ring(b: &mut Builder, z: f64, thickness: f64, inner: f64, outer: f64, around: usize) {
    disc(b, DVec3::new(0.0, 0.0, z), inner, outer, around, -DVec3::Z);
    disc(b, DVec3::new(0.0, 0.0, z + thickness), inner, outer, around, DVec3::Z);
    let angle = |i: usize| std::f64::consts::TAU * i as f64 / around as f64;
    for i in 0..around {
        let (a0, a1) = (angle(i), angle(i + 1));
        let inwards = -polar(1.0, 0.5 * (a0 + a1), 0.0);
        b.quad(
            [
                polar(inner, a0, z),
                polar(inner, a1, z),
                polar(inner, a1, z + thickness),
                polar(inner, a0, z + thickness),
            ],
            inwards,
        );
    }
}

/// A square of side `side` in the plane z = `center.z`, split into `cells × cells` quads, facing `lumen`.
pub fn square(b: &mut Builder, center: DVec3, side: f64, cells: usize, lumen: DVec3) {
    let at = |i: usize, j: usize| {
        center
            + DVec3::new(side * (i as f64 / cells as f64 - 0.5), side * (j as f64 / cells as f64 - 0.5), 0.0)
    };
    for i in 0..cells {
        for j in 0..cells {
            b.quad([at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)], lumen);
        }
    }
}

/// A straight centerline from `from` to `to` in 1 mm steps, arc from 0.
pub fn straight_centerline(from: DVec3, to: DVec3) -> Centerline {
    let length = from.distance(to);
    let steps = length.ceil() as usize;
    let tangent = (to - from).normalize();
    let points = (0..=steps)
        .map(|i| {
            let arc = length * i as f64 / steps as f64;
            CenterlinePoint {
                position_mm: from + tangent * arc,
                tangent,
                arc_mm: arc,
                radius_mm: 10.0,
                segment: (arc / 10.0).floor() as u32,
            }
        })
        .collect();
    Centerline::new(points, 10.0).expect("a straight line is a valid centerline")
}
