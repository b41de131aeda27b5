//! Skin texture: a per-subject tone from the Monk Skin Tone scale, regional variation
//! (paler plantar skin, pinker toe pulps, darker knuckles and malleoli, nails), blotchy 3-D
//! noise, then a per-triangle "lightmap" UV atlas (two triangles per square cell, like the
//! fragmented atlases of Artec's texture fusion) filled by interpolating the surface colour
//! with a fine pore noise per texel.

use super::anatomy::part;
use super::identity::std_normal;
use super::sdf::{fbm, value_noise};
use crate::mesh::{Mesh, Texture, Uvs};
use glam::{Vec2, Vec3};
use rand::rngs::StdRng;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Monk Skin Tone scale (Google, CC BY 4.0), sRGB, lightest first.
pub const MONK: [[u8; 3]; 10] = [
    [0xf6, 0xed, 0xe4],
    [0xf3, 0xe7, 0xdb],
    [0xf7, 0xea, 0xd0],
    [0xea, 0xda, 0xba],
    [0xd7, 0xbd, 0x96],
    [0xa0, 0x7e, 0x56],
    [0x82, 0x5c, 0x43],
    [0x60, 0x41, 0x34],
    [0x3a, 0x31, 0x2a],
    [0x29, 0x24, 0x20],
];

/// The texture parameters of one subject (shared by all its scans).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextureParams {
    /// Position on the Monk scale, 1–10 (fractional: between two tones).
    pub skin_tone_index: f64,
    /// Base albedo, sRGB in [0, 1], after the scanner-like darkening and warm shift.
    pub base_rgb: [f64; 3],
    /// How far plantar skin is pulled towards pale pink-beige (0–1).
    pub sole_pallor: f64,
    /// Amplitude of the large blotches (relative luminance).
    pub blotch: f64,
    /// Nail polish colour, if any (sRGB).
    pub polish: Option<[f64; 3]>,
    /// Seed of the noise fields.
    pub noise_seed: u32,
}

/// Samples texture parameters, weighting Monk tones 3–7 (Foot3D's textures average about
/// sRGB (163, 107, 87)).
pub fn sample_texture(rng: &mut StdRng) -> TextureParams {
    let idx = (4.8 + 1.6 * std_normal(rng)).clamp(1.0, 10.0);
    let lo = (idx.floor() as usize).clamp(1, 10) - 1;
    let hi = (lo + 1).min(9);
    let t = idx - idx.floor();
    let mut rgb = [0.0; 3];
    for c in 0..3 {
        rgb[c] = (MONK[lo][c] as f64 * (1.0 - t) + MONK[hi][c] as f64 * t) / 255.0;
    }
    // Scanner textures are darker and warmer than the reference swatches.
    let gain = rng.random_range(0.72..0.9);
    let warm = [1.04, 0.97, 0.92];
    for c in 0..3 {
        rgb[c] = (rgb[c] * gain * warm[c] * (1.0 + 0.03 * std_normal(rng))).clamp(0.02, 1.0);
    }
    let polish = if rng.random_bool(0.12) {
        let h = rng.random::<f64>();
        Some([
            0.5 + 0.4 * (h * std::f64::consts::TAU).cos(),
            0.2 + 0.2 * (h * 9.0).sin().abs(),
            0.3 + 0.3 * (h * 4.0).sin().abs(),
        ])
    } else {
        None
    };
    TextureParams {
        skin_tone_index: idx,
        base_rgb: rgb,
        sole_pallor: if idx >= 6.0 { rng.random_range(0.5..0.7) } else { rng.random_range(0.15..0.3) },
        blotch: rng.random_range(0.03..0.05),
        polish,
        noise_seed: rng.random(),
    }
}

fn mix(a: Vec3, b: Vec3, t: f32) -> Vec3 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

/// Per-vertex albedo (sRGB, [0, 1]) from canonical positions and normals, parts and the
/// foot length.
pub fn vertex_albedo(
    params: &TextureParams,
    canonical: &[Vec3],
    normals: &[Vec3],
    parts: &[u8],
    length: f32,
) -> Vec<Vec3> {
    let base = Vec3::new(params.base_rgb[0] as f32, params.base_rgb[1] as f32, params.base_rgb[2] as f32);
    let sole = Vec3::new(225.0, 180.0, 160.0) / 255.0 * 0.85;
    let nail_col = mix(base, Vec3::new(232.0, 190.0, 180.0) / 255.0, 0.6);
    let seed = params.noise_seed;
    (0..canonical.len())
        .into_par_iter()
        .map(|i| {
            let p = canonical[i];
            let n = normals[i];
            let u = p.x / length;
            let mut c = base;
            // Plantar skin: paler and pinker.
            let plantar =
                super::sdf::smoothstep(-0.2, -0.6, n.z) * (1.0 - super::sdf::smoothstep(0.03, 0.06, p.z));
            c = mix(c, sole, plantar * params.sole_pallor as f32);
            // Toes: pinker pulps and tips.
            if parts[i] >= part::TOE {
                c *= Vec3::new(1.03, 0.97, 0.97);
            }
            // Knuckles over the MTP joints and the malleoli: a little darker.
            let knuckle = (1.0 - ((u - 0.74).abs() / 0.05).min(1.0)) * super::sdf::smoothstep(0.3, 0.8, n.z);
            c *= 1.0 - 0.06 * knuckle;
            if parts[i] == part::SHANK && p.z > 0.06 && p.z < 0.1 {
                c *= 0.97;
            }
            // Nails.
            if parts[i] >= part::NAIL {
                c = match params.polish {
                    Some(pc) => Vec3::new(pc[0] as f32, pc[1] as f32, pc[2] as f32),
                    None => nail_col,
                };
            }
            // Blotches (20–40 mm) and mottling (3–6 mm).
            let big = fbm(p / 0.03, seed, 2) * params.blotch as f32;
            let small = value_noise(p / 0.0045, seed ^ 0x5bd1) * 0.03;
            (c * (1.0 + big + small)).clamp(Vec3::ZERO, Vec3::ONE)
        })
        .collect()
}

/// The texture side for a face count: cells of at least 8 pixels, 512–4096.
pub fn texture_size_for(faces: usize) -> u32 {
    let cells = ((faces as f64 / 2.0).sqrt().ceil() as u32).max(1);
    (cells * 8).next_power_of_two().clamp(512, 4096)
}

/// Gives `mesh` a per-triangle UV atlas and a `size`² texture filled from per-vertex
/// `albedo`, with per-texel pore noise (seeded). `name` is the texture's file name.
pub fn bake(mesh: &mut Mesh, albedo: &[Vec3], size: u32, seed: u32, name: &str) {
    let nf = mesh.faces.len();
    let cells = ((nf as f64 / 2.0).sqrt().ceil() as usize).max(1);
    let cell = size as f32 / cells as f32; // pixels per cell
    let inset = 1.0; // pixels between a triangle's UVs and its cell's edges or diagonal
    let mut coords = Vec::with_capacity(3 * nf);
    let mut uv_faces = Vec::with_capacity(nf);
    // Corner positions in pixels (x right, y down from the top row) for face f.
    let corners = |f: usize| -> [Vec2; 3] {
        let c = f / 2;
        let (cx, cy) = ((c % cells) as f32 * cell, (c / cells) as f32 * cell);
        let (a, b) = (inset, cell - inset - 0.7);
        if f.is_multiple_of(2) {
            [Vec2::new(cx + a, cy + a), Vec2::new(cx + b, cy + a), Vec2::new(cx + a, cy + b)]
        } else {
            let (a2, b2) = (cell - inset, inset + 0.7);
            [Vec2::new(cx + a2, cy + a2), Vec2::new(cx + b2, cy + a2), Vec2::new(cx + a2, cy + b2)]
        }
    };
    for f in 0..nf {
        let base = coords.len() as u32;
        for p in corners(f) {
            coords.push(Vec2::new(p.x / size as f32, 1.0 - p.y / size as f32));
        }
        uv_faces.push([base, base + 1, base + 2]);
    }
    let s = size as usize;
    let mut img = vec![0u8; s * s * 3];
    let faces = &mesh.faces;
    img.par_chunks_mut(s * 3).enumerate().for_each(|(y, row)| {
        let cy = (y as f32 / cell) as usize;
        for x in 0..s {
            let cx = (x as f32 / cell) as usize;
            let c = cy * cells + cx;
            let px = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let local = px - Vec2::new(cx as f32 * cell, cy as f32 * cell);
            let f = if local.x + local.y <= cell { 2 * c } else { 2 * c + 1 };
            let col = if f < faces.len() {
                let [a, b, cc] = corners(f);
                let w = barycentric(px, a, b, cc);
                let [ia, ib, ic] = faces[f];
                let v = albedo[ia as usize] * w.x + albedo[ib as usize] * w.y + albedo[ic as usize] * w.z;
                let pore = hash01(x as u32, y as u32, seed) * 0.04 - 0.02;
                v * (1.0 + pore)
            } else {
                Vec3::splat(0.5)
            };
            for k in 0..3 {
                row[3 * x + k] = (col[k].clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            }
        }
    });
    mesh.uvs = Some(Uvs { coords, faces: uv_faces });
    let image = image::RgbImage::from_raw(size, size, img).expect("texture buffer size");
    mesh.texture = Some(Texture { path: name.into(), image });
}

fn barycentric(p: Vec2, a: Vec2, b: Vec2, c: Vec2) -> Vec3 {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let d = v0.x * v1.y - v1.x * v0.y;
    let wb = ((v2.x * v1.y - v1.x * v2.y) / d).clamp(0.0, 1.0);
    let wc = ((v0.x * v2.y - v2.x * v0.y) / d).clamp(0.0, 1.0);
    let s = wb + wc;
    let (wb, wc) = if s > 1.0 { (wb / s, wc / s) } else { (wb, wc) };
    Vec3::new(1.0 - wb - wc, wb, wc)
}

fn hash01(x: u32, y: u32, seed: u32) -> f32 {
    let mut h = x.wrapping_mul(0x8da6_b343) ^ y.wrapping_mul(0xd816_3841) ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    (h as f32) / (u32::MAX as f32)
}
