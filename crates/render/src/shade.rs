//! Shading: an [`IdBuffer`] of a view turned into a colour image lit by a headlight (Phong with the
//! light at the camera, as an endoscope's), and `render`, which casts and shades in one call.

use std::time::Instant;

use flyover_mesh::SurfaceMesh;
use glam::DVec3;
use rayon::prelude::*;

use crate::view::PixelRays;
use crate::{IdBuffer, Image, NO_HIT, RenderError, RenderStats, Scene, View, cast};

/// How a hit is lit and coloured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeParams {
    /// Colour of the lumen side of the wall where no per-triangle colours are given (sRGB).
    pub albedo: [u8; 3],
    /// Colour of back faces (the outside of the wall, seen through an opening or a hole); it replaces any
    /// per-triangle colour, so surface seen from behind stands out.
    pub back_albedo: [u8; 3],
    /// Colour of pixels whose ray hits nothing.
    pub background: [u8; 3],
    /// Light reaching every hit regardless of orientation, as a fraction of the albedo (≥ 0).
    pub ambient: f64,
    /// Weight of the Lambert term (≥ 0).
    pub diffuse: f64,
    /// Weight of the white specular highlight (≥ 0).
    pub specular: f64,
    /// Phong exponent of the highlight (≥ 1).
    pub shininess: f64,
    /// Distance at which the headlight has fallen to half its brightness, mm (> 0; infinity for no
    /// fall-off). The fall-off makes depth readable down a tube, as in optical colonoscopy.
    pub light_range_mm: f64,
}

impl Default for ShadeParams {
    fn default() -> Self {
        Self {
            albedo: [226, 150, 132],
            back_albedo: [70, 110, 200],
            background: [0, 0, 0],
            ambient: 0.12,
            diffuse: 0.88,
            specular: 0.25,
            shininess: 24.0,
            light_range_mm: 120.0,
        }
    }
}

impl ShadeParams {
    fn validate(&self) -> Result<(), RenderError> {
        let bad = |name: &'static str, value: f64| Err(RenderError::ShadeParam { name, value });
        for (name, value) in
            [("ambient", self.ambient), ("diffuse", self.diffuse), ("specular", self.specular)]
        {
            if !(value.is_finite() && value >= 0.0) {
                return bad(name, value);
            }
        }
        if !(self.shininess.is_finite() && self.shininess >= 1.0) {
            return bad("shininess", self.shininess);
        }
        // Infinity is allowed (no fall-off); NaN, zero and negatives are not.
        if self.light_range_mm.is_nan() || self.light_range_mm <= 0.0 {
            return bad("light_range_mm", self.light_range_mm);
        }
        Ok(())
    }
}

/// One view rendered: what each pixel sees, the shaded image, and the casting throughput.
#[derive(Clone, Debug)]
pub struct Rendering {
    /// Triangle id, depth and facing per pixel.
    pub ids: IdBuffer,
    /// The shaded colour image.
    pub image: Image,
    /// Rays cast and seconds spent casting (shading excluded).
    pub stats: RenderStats,
}

/// Casts `view` against `scene` and shades the result; see [`cast`] and [`shade`].
pub fn render(
    scene: &Scene<'_>,
    view: &View,
    params: &ShadeParams,
    colors: Option<&[[u8; 3]]>,
) -> Result<Rendering, RenderError> {
    let start = Instant::now();
    let ids = cast(scene, view);
    let stats = RenderStats::new(view.pixel_count() as u64, start.elapsed().as_secs_f64());
    let image = shade(scene.mesh(), view, &ids, params, colors)?;
    Ok(Rendering { ids, image, stats })
}

/// Shades the ID buffer `ids` of `view` on `mesh`: headlight Phong with smooth (interpolated vertex)
/// normals and distance fall-off; front faces in `colors[triangle]` (one sRGB colour per mesh triangle:
/// rings, halves, coverage…) or `params.albedo`, back faces in `params.back_albedo`, misses in
/// `params.background`. Parallel over rows, deterministic.
pub fn shade(
    mesh: &SurfaceMesh,
    view: &View,
    ids: &IdBuffer,
    params: &ShadeParams,
    colors: Option<&[[u8; 3]]>,
) -> Result<Image, RenderError> {
    params.validate()?;
    if (ids.width(), ids.height()) != (view.width(), view.height()) {
        return Err(RenderError::ViewMismatch {
            view: (view.width(), view.height()),
            buffer: (ids.width(), ids.height()),
        });
    }
    let triangles = mesh.triangle_count();
    if let Some(colors) = colors
        && colors.len() != triangles
    {
        return Err(RenderError::ColorCount { expected: triangles, given: colors.len() });
    }
    let out_of_range = |&t: &u32| t != NO_HIT && t as usize >= triangles;
    if let Some(pixel) = ids.triangles().iter().position(out_of_range) {
        let triangle = ids.triangles()[pixel];
        return Err(RenderError::TriangleOutOfRange { pixel, triangle, triangles });
    }
    let shader = Shader { mesh, rays: view.rays(), ids, params, colors };
    let width = view.width() as usize;
    let mut rgb = vec![0u8; 3 * view.pixel_count()];
    rgb.par_chunks_mut(3 * width).enumerate().for_each(|(y, row)| {
        for (x, pixel) in row.chunks_exact_mut(3).enumerate() {
            pixel.copy_from_slice(&shader.pixel(x as u32, y as u32));
        }
    });
    Ok(Image::from_raw(view.width(), view.height(), rgb).expect("the buffer holds 3 bytes per pixel"))
}

/// Everything one pixel's colour depends on.
struct Shader<'a> {
    mesh: &'a SurfaceMesh,
    rays: PixelRays,
    ids: &'a IdBuffer,
    params: &'a ShadeParams,
    colors: Option<&'a [[u8; 3]]>,
}

impl Shader<'_> {
    fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let Some(hit) = self.ids.hit(x, y) else { return self.params.background };
        let p = self.params;
        let direction = self.rays.direction(x, y);
        let toward_camera = -direction;
        let t = hit.triangle as usize;
        let albedo = match (hit.front_facing, self.colors) {
            (false, _) => p.back_albedo,
            (true, Some(colors)) => colors[t],
            (true, None) => p.albedo,
        };
        // Vertex normals point into the lumen; seen from behind, the lit side is the other one.
        let normal = self.smooth_normal(t, direction) * if hit.front_facing { 1.0 } else { -1.0 };
        let lambert = normal.dot(toward_camera).max(0.0);
        // Light and eye coincide, so the reflected light meets the eye at cos = 2 (n·l)² − 1.
        let highlight = (2.0 * lambert * lambert - 1.0).max(0.0).powf(p.shininess);
        let falloff = 1.0 / (1.0 + (f64::from(hit.depth_mm) / p.light_range_mm).powi(2));
        let light = p.ambient + p.diffuse * lambert * falloff;
        let white = 255.0 * p.specular * highlight * falloff;
        albedo.map(|c| (f64::from(c) * light + white).round().clamp(0.0, 255.0) as u8)
    }

    /// The vertex normals of triangle `t` interpolated where a ray along `direction` from the camera meets
    /// it, or its face normal where the ray grazes it too closely to place the hit.
    fn smooth_normal(&self, t: usize, direction: DVec3) -> DVec3 {
        let [a, b, c] = self.mesh.corners(t);
        let face = (b - a).cross(c - a).normalize_or_zero();
        let Some([wa, wb, wc]) = barycentric(self.rays.origin(), direction, [a, b, c]) else { return face };
        let [na, nb, nc] =
            self.mesh.triangles()[t].map(|v| DVec3::from(self.mesh.normals()[v as usize].map(f64::from)));
        (na * wa + nb * wb + nc * wc).try_normalize().unwrap_or(face)
    }
}

/// Barycentric weights (clamped into the triangle) of where the line `origin + s·direction` crosses the
/// plane of `corners`; `None` when it runs parallel to it.
fn barycentric(origin: DVec3, direction: DVec3, [a, b, c]: [DVec3; 3]) -> Option<[f64; 3]> {
    let (e1, e2) = (b - a, c - a);
    let p = direction.cross(e2);
    let det = e1.dot(p);
    if det.abs() <= f64::EPSILON * e1.length_squared().max(e2.length_squared()) {
        return None;
    }
    let s = origin - a;
    let u = (s.dot(p) / det).clamp(0.0, 1.0);
    let v = (direction.dot(s.cross(e1)) / det).clamp(0.0, 1.0 - u);
    Some([1.0 - u - v, u, v])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentric_weights_locate_the_crossing() {
        let corners = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let w = barycentric(DVec3::new(0.25, 0.5, 3.0), DVec3::NEG_Z, corners).expect("crosses");
        assert!((DVec3::from(w) - DVec3::new(0.25, 0.25, 0.5)).length() < 1e-12, "{w:?}");
        assert_eq!(barycentric(DVec3::Z, DVec3::X, corners), None);
    }

    #[test]
    fn rejects_bad_parameters() {
        let bad = [
            ShadeParams { ambient: -0.1, ..ShadeParams::default() },
            ShadeParams { specular: f64::NAN, ..ShadeParams::default() },
            ShadeParams { shininess: 0.5, ..ShadeParams::default() },
            ShadeParams { light_range_mm: 0.0, ..ShadeParams::default() },
        ];
        for p in bad {
            assert!(matches!(p.validate(), Err(RenderError::ShadeParam { .. })), "{p:?}");
        }
        let no_falloff = ShadeParams { light_range_mm: f64::INFINITY, ..ShadeParams::default() };
        assert!(no_falloff.validate().is_ok());
    }
}
