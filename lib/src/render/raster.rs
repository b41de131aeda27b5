//! The hard (z-buffer) rasterizer and what it shades: silhouettes, depth, normals, face
//! ids, RGB (texture or vertex colours, Lambertian) and any per-vertex attribute.
//!
//! [`rasterize`] finds, for every pixel centre, the nearest face covering it (view depth,
//! perspective-correct barycentrics), over bands of 16 rows in parallel. Faces flagged in
//! the skip mask (the `cap` mask by default in the tools) are not drawn and do not occlude;
//! faces with a vertex nearer than `znear` are dropped, as PyTorch3D drops them. Both front
//! and back faces are drawn (no culling), as in FIND.

use super::camera::{Camera, View};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

/// Rows per parallel band.
const BAND: usize = 16;

/// Per-pixel result of a hard rasterization, row-major from the top-left pixel.
#[derive(Debug, Clone)]
pub struct Fragments {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// The nearest face at each pixel, −1 for background.
    pub face: Vec<i32>,
    /// View depth (distance along the viewing axis) at each pixel, `+∞` for background.
    pub depth: Vec<f32>,
    /// Perspective-correct barycentric coordinates of the pixel in its face.
    pub bary: Vec<[f32; 3]>,
}

impl Fragments {
    /// Number of covered pixels.
    pub fn covered(&self) -> usize {
        self.face.iter().filter(|&&f| f >= 0).count()
    }

    /// The binary silhouette (1 covered, 0 background).
    pub fn silhouette(&self) -> Vec<f32> {
        self.face.iter().map(|&f| (f >= 0) as u8 as f32).collect()
    }
}

/// Projected vertices: continuous pixel coordinates and view depth (`z ≤ znear` marks a
/// vertex that clips its faces).
pub(crate) fn project(positions: impl Iterator<Item = DVec3>, view: &View) -> Vec<(DVec2, f64)> {
    positions
        .map(|p| {
            let v = view.to_view(p);
            if v.z > view.znear {
                (view.ndc_to_pixel(view.ndc(v)), v.z)
            } else {
                (DVec2::ZERO, v.z)
            }
        })
        .collect()
}

/// Rasterizes `positions`/`faces` seen by `camera`, leaving out faces where `skip` is true.
pub fn rasterize(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    camera: &Camera,
    skip: Option<&[bool]>,
) -> Result<Fragments> {
    let view = camera.view()?;
    if let Some(s) = skip {
        if s.len() != faces.len() {
            return Err(Error::invalid_argument(format!(
                "the face mask has {} entries for {} faces",
                s.len(),
                faces.len()
            )));
        }
    }
    let proj = project(positions.iter().map(|p| p.as_dvec3()), &view);
    let (w, h) = (view.width, view.height);
    let bands = h.div_ceil(BAND);
    // Bin faces into row bands (CSR).
    struct Setup {
        p: [DVec2; 3],
        z: [f64; 3],
        inv_area: f64,
        cols: (usize, usize),
        rows: (usize, usize),
    }
    let setups: Vec<Option<Setup>> = faces
        .par_iter()
        .enumerate()
        .map(|(f, tri)| {
            if skip.is_some_and(|s| s[f]) {
                return None;
            }
            let c = tri.map(|v| proj[v as usize]);
            if c.iter().any(|&(_, z)| z <= view.znear) {
                return None;
            }
            let p = [c[0].0, c[1].0, c[2].0];
            let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
            if area.abs() < 1e-12 {
                return None;
            }
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            let c0 = (lo.x - 0.5).ceil().max(0.0);
            let c1 = (hi.x - 0.5).floor().min(w as f64 - 1.0);
            let r0 = (lo.y - 0.5).ceil().max(0.0);
            let r1 = (hi.y - 0.5).floor().min(h as f64 - 1.0);
            if c0 > c1 || r0 > r1 {
                return None;
            }
            Some(Setup {
                p,
                z: [c[0].1, c[1].1, c[2].1],
                inv_area: 1.0 / area,
                cols: (c0 as usize, c1 as usize),
                rows: (r0 as usize, r1 as usize),
            })
        })
        .collect();
    let mut counts = vec![0u32; bands + 1];
    for s in setups.iter().flatten() {
        for b in s.rows.0 / BAND..=s.rows.1 / BAND {
            counts[b + 1] += 1;
        }
    }
    for b in 0..bands {
        counts[b + 1] += counts[b];
    }
    let mut fill = counts.clone();
    let mut list = vec![0u32; counts[bands] as usize];
    for (f, s) in setups.iter().enumerate() {
        if let Some(s) = s {
            for b in s.rows.0 / BAND..=s.rows.1 / BAND {
                list[fill[b] as usize] = f as u32;
                fill[b] += 1;
            }
        }
    }
    let mut face = vec![-1i32; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    let mut bary = vec![[0f32; 3]; w * h];
    face.par_chunks_mut(w * BAND)
        .zip(depth.par_chunks_mut(w * BAND))
        .zip(bary.par_chunks_mut(w * BAND))
        .enumerate()
        .for_each(|(b, ((face, depth), bary))| {
            let mut zbuf = vec![f64::INFINITY; face.len()];
            let row0 = b * BAND;
            for &f in &list[counts[b] as usize..counts[b + 1] as usize] {
                let s = setups[f as usize].as_ref().expect("binned faces have a setup");
                let r0 = s.rows.0.max(row0);
                let r1 = s.rows.1.min(row0 + BAND - 1);
                for j in r0..=r1 {
                    for i in s.cols.0..=s.cols.1 {
                        let q = DVec2::new(i as f64 + 0.5, j as f64 + 0.5);
                        let b0 = (s.p[1] - q).perp_dot(s.p[2] - q) * s.inv_area;
                        let b1 = (s.p[2] - q).perp_dot(s.p[0] - q) * s.inv_area;
                        let b2 = 1.0 - b0 - b1;
                        if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                            continue;
                        }
                        let (w0, w1, w2) = (b0 / s.z[0], b1 / s.z[1], b2 / s.z[2]);
                        let sum = w0 + w1 + w2;
                        let z = 1.0 / sum;
                        let k = (j - row0) * w + i;
                        if z < zbuf[k] {
                            zbuf[k] = z;
                            face[k] = f as i32;
                            depth[k] = z as f32;
                            bary[k] = [(w0 * z) as f32, (w1 * z) as f32, (w2 * z) as f32];
                        }
                    }
                }
            }
        });
    Ok(Fragments { width: w, height: h, face, depth, bary })
}

/// Rasterizes a mesh, leaving out the faces of the face mask `skip_mask` when the mesh has
/// one (e.g. [`crate::mesh::CAP_ATTRIBUTE`]).
pub fn rasterize_mesh(mesh: &Mesh, camera: &Camera, skip_mask: Option<&str>) -> Result<Fragments> {
    let skip = skip_mask.and_then(|m| mesh.face_mask(m));
    rasterize(&mesh.positions, &mesh.faces, camera, skip.as_deref())
}

/// FIND's way with masked faces (`copy_over_masking`): after rasterizing *with* them, every
/// pixel whose front-most face is in `mask` becomes background. Unlike leaving the faces
/// out, this does not show what lies behind them.
pub fn blank_faces(frags: &mut Fragments, mask: &[bool]) {
    for k in 0..frags.face.len() {
        let f = frags.face[k];
        if f >= 0 && mask[f as usize] {
            frags.face[k] = -1;
            frags.depth[k] = f32::INFINITY;
            frags.bary[k] = [0.0; 3];
        }
    }
}

/// Interpolates a per-vertex attribute of `dim` values per vertex (row-major `values`) at
/// every covered pixel: an H×W×dim map, zeros on the background.
pub fn interpolate(frags: &Fragments, faces: &[[u32; 3]], values: &[f32], dim: usize) -> Vec<f32> {
    let mut out = vec![0f32; frags.face.len() * dim];
    out.par_chunks_mut(dim.max(1)).enumerate().for_each(|(k, o)| {
        let f = frags.face[k];
        if f < 0 || dim == 0 {
            return;
        }
        let tri = faces[f as usize];
        let b = frags.bary[k];
        for c in 0..dim {
            o[c] = (0..3).map(|t| b[t] * values[tri[t] as usize * dim + c]).sum();
        }
    });
    out
}

/// World-space unit normals at every covered pixel (H×W×3, zeros on the background):
/// interpolated vertex normals when the mesh has them, face normals otherwise.
pub fn normal_map(mesh: &Mesh, frags: &Fragments) -> Vec<Vec3> {
    frags
        .face
        .par_iter()
        .zip(frags.bary.par_iter())
        .map(|(&f, b)| {
            if f < 0 {
                return Vec3::ZERO;
            }
            let f = f as usize;
            match &mesh.normals {
                Some(n) => {
                    let t = mesh.faces[f];
                    (n[t[0] as usize] * b[0] + n[t[1] as usize] * b[1] + n[t[2] as usize] * b[2])
                        .normalize_or_zero()
                }
                None => mesh.face_normal(f),
            }
        })
        .collect()
}

/// Lambertian lighting: `colour · (ambient + diffuse · |n · l|)` (two-sided, so the inside
/// of the foot seen through an undrawn cap is lit too).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Direction towards the light in world coordinates; `None` lights from the camera.
    pub direction: Option<DVec3>,
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse term.
    pub diffuse: f32,
}

impl Default for Light {
    /// FIND's point light at (0, 0, 100), i.e. from +Z (above the foot), ambient 0.5,
    /// diffuse 0.5.
    fn default() -> Self {
        Light { direction: Some(DVec3::Z), ambient: 0.5, diffuse: 0.5 }
    }
}

/// Samples an RGB texture bilinearly at `uv` (`v` up, first image row at `v = 1`), clamping
/// at the edges.
pub fn sample_bilinear(image: &image::RgbImage, u: f32, v: f32) -> Vec3 {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let x = u * w as f32 - 0.5;
    let y = (1.0 - v) * h as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let px = |xi: i64, yi: i64| {
        let p = image.get_pixel(xi.clamp(0, w - 1) as u32, yi.clamp(0, h - 1) as u32).0;
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0
    };
    let (xi, yi) = (x0 as i64, y0 as i64);
    let top = px(xi, yi) * (1.0 - fx) + px(xi + 1, yi) * fx;
    let bottom = px(xi, yi + 1) * (1.0 - fx) + px(xi + 1, yi + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Shades an RGB image (H×W, values in [0, 1]): the texture through per-corner UVs when the
/// mesh has both, else vertex colours, else light grey; lit by `light`; `background` elsewhere.
pub fn shade_rgb(
    mesh: &Mesh,
    camera: &Camera,
    frags: &Fragments,
    light: &Light,
    background: Vec3,
) -> Result<Vec<Vec3>> {
    let view = camera.view()?;
    let normals = normal_map(mesh, frags);
    let textured = match (&mesh.uvs, &mesh.texture) {
        (Some(uv), Some(t)) if uv.faces.len() == mesh.faces.len() => Some((uv, &t.image)),
        _ => None,
    };
    let out = (0..frags.face.len())
        .into_par_iter()
        .map(|k| {
            let f = frags.face[k];
            if f < 0 {
                return background;
            }
            let f = f as usize;
            let b = frags.bary[k];
            let albedo = if let Some((uv, img)) = textured {
                let t = uv.faces[f];
                let c = t.map(|i| uv.coords[i as usize]);
                let p = c[0] * b[0] + c[1] * b[1] + c[2] * b[2];
                sample_bilinear(img, p.x, p.y)
            } else if let Some(col) = &mesh.colors {
                let t = mesh.faces[f];
                col[t[0] as usize] * b[0] + col[t[1] as usize] * b[1] + col[t[2] as usize] * b[2]
            } else {
                Vec3::splat(0.8)
            };
            let l = light.direction.unwrap_or(-view.z).normalize().as_vec3();
            let shade = light.ambient + light.diffuse * normals[k].dot(l).abs();
            (albedo * shade).clamp(Vec3::ZERO, Vec3::ONE)
        })
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Texture, Uvs};
    use crate::shapes;
    use glam::Vec2;

    /// An ellipsoid tessellation (vertices on the surface) and the analytic ray–ellipsoid hit
    /// at every pixel centre: IoU ≥ 0.997 at 128² (render-parts.md oracle 7).
    #[test]
    fn silhouette_matches_analytic_ellipsoid() {
        let radii = DVec3::new(0.13, 0.05, 0.07);
        let mut m = shapes::cube_sphere(40);
        for p in &mut m.positions {
            *p *= radii.as_vec3();
        }
        for (k, cam) in super::super::camera::random_views(3, 128, 0.3, DVec3::ZERO, 5).iter().enumerate() {
            let frags = rasterize(&m.positions, &m.faces, cam, None).unwrap();
            let view = cam.view().unwrap();
            let (mut inter, mut uni) = (0usize, 0usize);
            for j in 0..128 {
                for i in 0..128 {
                    // Ray eye + t·d against the ellipsoid |x / radii| = 1.
                    let d = view.ray(view.pixel_ndc(i, j)) / radii;
                    let o = view.eye / radii;
                    let (a, b, c) = (d.dot(d), 2.0 * o.dot(d), o.dot(o) - 1.0);
                    let hit = b * b - 4.0 * a * c >= 0.0;
                    let ras = frags.face[j * 128 + i] >= 0;
                    inter += (hit && ras) as usize;
                    uni += (hit || ras) as usize;
                }
            }
            let iou = inter as f64 / uni as f64;
            assert!(uni > 1000, "view {k}: the object covers {uni} px");
            eprintln!("view {k}: hard vs analytic ellipsoid IoU {iou:.5} ({uni} px)");
            assert!(iou >= 0.997, "view {k}: IoU {iou}");
        }
    }

    /// Brute-force nearest ray–triangle hit per pixel (independent of the rasterizer's
    /// projection and binning): the same face, and depth to 1e-5.
    #[test]
    fn face_ids_and_depth_match_a_ray_cast() {
        let m = shapes::foot(4);
        let cam = Camera::look_at(48, 40, DVec3::new(0.15, -0.2, 0.2), DVec3::new(0.0, 0.0, 0.04), DVec3::Z);
        let frags = rasterize(&m.positions, &m.faces, &cam, None).unwrap();
        let view = cam.view().unwrap();
        let mut agree = 0;
        for j in 0..40 {
            for i in 0..48 {
                let d = view.ray(view.pixel_ndc(i, j));
                let mut best = (f64::INFINITY, -1i32);
                for f in 0..m.face_count() {
                    let [a, b, c] = m.triangle(f).map(|p| p.as_dvec3());
                    let (e1, e2) = (b - a, c - a);
                    let pv = d.cross(e2);
                    let det = e1.dot(pv);
                    if det.abs() < 1e-15 {
                        continue;
                    }
                    let tv = view.eye - a;
                    let u = tv.dot(pv) / det;
                    let qv = tv.cross(e1);
                    let v = d.dot(qv) / det;
                    let t = e2.dot(qv) / det;
                    if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < best.0 {
                        best = (t, f as i32);
                    }
                }
                let k = j * 48 + i;
                if best.1 == frags.face[k] {
                    agree += 1;
                    if best.1 >= 0 {
                        let zd = best.0 * d.dot(view.z);
                        assert!((zd - frags.depth[k] as f64).abs() < 1e-5, "pixel {i},{j}");
                    }
                }
            }
        }
        // Pixel centres exactly on shared edges may pick either neighbour.
        assert!(agree as f64 >= 0.995 * (48.0 * 40.0), "{agree} of {} pixels agree", 48 * 40);
    }

    #[test]
    fn masked_faces_are_invisible_and_do_not_occlude() {
        let m = shapes::foot(8);
        let cap = m.face_mask("cap").unwrap();
        assert!(cap.iter().any(|&c| c));
        // From above, the cap would fill the middle of the image.
        let cam =
            Camera::look_at(96, 96, DVec3::new(-0.05, 0.0, 0.45), DVec3::new(-0.05, 0.0, 0.0), DVec3::X);
        let with = rasterize(&m.positions, &m.faces, &cam, None).unwrap();
        assert!(with.face.iter().any(|&f| f >= 0 && cap[f as usize]), "the cap is in view");
        let masked = rasterize_mesh(&m, &cam, Some("cap")).unwrap();
        assert!(masked.face.iter().all(|&f| f < 0 || !cap[f as usize]));
        // Identical to rendering the mesh with the cap faces removed.
        let mut cut = m.clone();
        let keep: Vec<bool> = cap.iter().map(|&c| !c).collect();
        let old: Vec<i32> = (0..m.face_count() as i32).filter(|&f| keep[f as usize]).collect();
        cut.retain_faces(&keep);
        let removed = rasterize(&cut.positions, &cut.faces, &cam, None).unwrap();
        for k in 0..masked.face.len() {
            let r = removed.face[k];
            assert_eq!(masked.face[k], if r < 0 { -1 } else { old[r as usize] });
        }
        // What was the cap now shows the inside of the sole, further away.
        let k = with.face.iter().position(|&f| f >= 0 && cap[f as usize]).unwrap();
        assert!(masked.face[k] >= 0 && masked.depth[k] > with.depth[k] + 0.01);
        // FIND's blanking instead makes those pixels background and keeps the rest.
        let mut blank = with.clone();
        blank_faces(&mut blank, &cap);
        let cap_px = with.face.iter().filter(|&&f| f >= 0 && cap[f as usize]).count();
        assert!(cap_px > 50, "{cap_px} cap pixels");
        assert_eq!(blank.covered(), with.covered() - cap_px);
        for q in 0..with.face.len() {
            let f = with.face[q];
            assert_eq!(blank.face[q], if f >= 0 && cap[f as usize] { -1 } else { f });
        }
    }

    #[test]
    fn checkerboard_texture_is_the_right_way_up() {
        // A quad facing +Z; the texture's four quadrants have different colours.
        let mut m = Mesh::new(
            vec![
                Vec3::new(-0.5, -0.5, 0.0),
                Vec3::new(0.5, -0.5, 0.0),
                Vec3::new(0.5, 0.5, 0.0),
                Vec3::new(-0.5, 0.5, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        m.uvs = Some(Uvs {
            coords: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        });
        let colours = [[255u8, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0]]; // TL, TR, BL, BR
        let img = image::RgbImage::from_fn(8, 8, |x, y| {
            image::Rgb(colours[(x >= 4) as usize + 2 * (y >= 4) as usize])
        });
        m.texture = Some(Texture { path: "checker.png".into(), image: img });
        let cam = Camera::look_at(64, 64, DVec3::new(0.0, 0.0, 1.2), DVec3::ZERO, DVec3::Y);
        let frags = rasterize(&m.positions, &m.faces, &cam, None).unwrap();
        let light = Light { direction: None, ambient: 0.0, diffuse: 1.0 };
        let rgb = shade_rgb(&m, &cam, &frags, &light, Vec3::ZERO).unwrap();
        // Quadrant centres of the quad: (±0.25, ±0.25) at distance 1.2 → ±0.25·√3/1.2 NDC.
        let off = (0.25 * 3f64.sqrt() / 1.2 * 32.0) as usize;
        let at = |i: usize, j: usize| rgb[j * 64 + i];
        for (q, (i, j)) in
            [(32 - off, 32 - off), (32 + off, 32 - off), (32 - off, 32 + off), (32 + off, 32 + off)]
                .into_iter()
                .enumerate()
        {
            let want = Vec3::from(colours[q].map(|c| c as f32 / 255.0));
            assert!((at(i, j) - want).abs().max_element() < 1e-3, "quadrant {q}: {:?} vs {want:?}", at(i, j));
        }
    }

    #[test]
    fn bilinear_sampling_interpolates_texel_centres() {
        let img = image::RgbImage::from_fn(2, 1, |x, _| {
            image::Rgb(if x == 0 { [0, 0, 0] } else { [255, 255, 255] })
        });
        assert!((sample_bilinear(&img, 0.25, 0.5).x - 0.0).abs() < 1e-6);
        assert!((sample_bilinear(&img, 0.5, 0.5).x - 0.5).abs() < 1e-6);
        assert!((sample_bilinear(&img, 0.75, 0.5).x - 1.0).abs() < 1e-6);
    }

    #[test]
    fn attributes_interpolate_exactly_for_linear_fields() {
        // A linear function of position interpolates exactly with perspective-correct weights.
        let m = shapes::cube_sphere(6);
        let vals: Vec<f32> = m.positions.iter().flat_map(|p| [p.x + 2.0 * p.y, 1.0]).collect();
        let cam = Camera::look_at(64, 64, DVec3::new(1.5, 2.0, 2.5), DVec3::ZERO, DVec3::Z);
        let frags = rasterize(&m.positions, &m.faces, &cam, None).unwrap();
        let map = interpolate(&frags, &m.faces, &vals, 2);
        let view = cam.view().unwrap();
        for k in 0..frags.face.len() {
            if frags.face[k] < 0 {
                assert_eq!(&map[2 * k..2 * k + 2], &[0.0, 0.0]);
                continue;
            }
            let (i, j) = (k % 64, k / 64);
            let d = view.ray(view.pixel_ndc(i, j));
            let p = view.eye + d * (frags.depth[k] as f64 / d.dot(view.z));
            assert!((map[2 * k] as f64 - (p.x + 2.0 * p.y)).abs() < 1e-4, "pixel {i},{j}");
            assert!((map[2 * k + 1] - 1.0).abs() < 1e-5);
        }
    }
}
