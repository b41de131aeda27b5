//! The soft (differentiable) silhouette of SoftRas / PyTorch3D, with analytic gradients
//! with respect to vertex positions.
//!
//! For pixel centre `p` (NDC) and face `j` with projected corners `P0, P1, P2`:
//! `d_j²` is the squared distance from `p` to the triangle's boundary, `s_j = −d_j²` inside
//! and `+d_j²` outside, `D_j = sigmoid(−s_j/σ)`, and the silhouette is
//! `A = 1 − Π_j (1 − D_j)` over every face within the blur radius (`d² < blur_radius`,
//! default `ln(1/1e-4 − 1)·σ`, so dropped faces have `D < 1e-4`). All distances are in NDC
//! units (one pixel is `2/H`), as in PyTorch3D; FIND uses σ = 1e-4 at 256².
//!
//! Unlike PyTorch3D there is no top-K truncation: every face within the blur radius counts,
//! as in SoftRas. Candidate faces come from a grid of 16×16-pixel tiles: each face is listed
//! in every tile its blur-expanded bounding box touches (CSR), and within a tile each face
//! visits only the pixels of that box (face-major, so no pixel tests faces whose box misses
//! it). Everything runs in f64, so the same path serves fitting and
//! the finite-difference gradient checks.
//!
//! Backward: with `T = 1 − A` and `G = ∂L/∂A`, `∂A/∂s_j = −D_j·T/σ`; `s_j = ±|p − q|²` on the
//! nearest edge `(a, b)` with foot point `q = P_a + t(P_b − P_a)` gives
//! `∂s/∂P_a = ±2(1 − t)(q − p)`, `∂s/∂P_b = ±2t(q − p)` (t and the inside flag are not
//! differentiated); then the perspective Jacobian `∂(f·x/z, f·y/z)/∂(x, y, z)` and the camera
//! rotation. Tiles are split into a fixed number of chunks, each with its own gradient
//! buffer, summed in order, so gradients do not depend on the thread count.
//!
//! The soft attribute blend ([`SoftRasterizer::soft_attributes`]) has its analytic backward in
//! [`SoftRasterizer::soft_attributes_backward`]: into vertex positions through the coverage,
//! the softmax depth weights and the perspective-correct clipped barycentrics, and into the
//! vertex attributes.

use super::camera::{Camera, View};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

const TILE: usize = 16;
const CHUNKS: usize = 16;

/// Settings of the soft silhouette.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftOptions {
    /// Sharpness σ in NDC units squared (FIND: 1e-4).
    pub sigma: f64,
    /// Squared NDC distance beyond which a face outside is ignored; `None` for
    /// `ln(1/1e-4 − 1)·σ` (PyTorch3D's and FIND's choice).
    pub blur_radius: Option<f64>,
}

impl Default for SoftOptions {
    fn default() -> Self {
        SoftOptions { sigma: 1e-4, blur_radius: None }
    }
}

impl SoftOptions {
    /// The blur radius in use (NDC²).
    pub fn blur(&self) -> f64 {
        self.blur_radius.unwrap_or((1.0f64 / 1e-4 - 1.0).ln() * self.sigma)
    }
}

/// A soft silhouette: `alpha = 1 − transmittance` per pixel, row-major from the top left.
#[derive(Debug, Clone)]
pub struct SoftSilhouette {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// `Π_j (1 − D_j)` per pixel (kept rather than `1 − alpha` for precision where A ≈ 1).
    pub transmittance: Vec<f64>,
}

impl SoftSilhouette {
    /// The silhouette values `A` in [0, 1].
    pub fn alpha(&self) -> Vec<f64> {
        self.transmittance.iter().map(|t| 1.0 - t).collect()
    }
}

#[derive(Debug, Clone)]
struct Face {
    v: [u32; 3],
    p: [DVec2; 3],
    /// View depths of the corners.
    z: [f64; 3],
    inv_area: f64,
    /// Pixel columns and rows (inclusive, clipped to the image) of the blur-expanded bounding box.
    cols: (usize, usize),
    rows: (usize, usize),
}

/// One view of a mesh prepared for soft rasterization: projected faces binned into tiles.
/// Build it once per step and camera; [`SoftRasterizer::forward`] and
/// [`SoftRasterizer::backward`] share it.
#[derive(Debug, Clone)]
pub struct SoftRasterizer {
    view: View,
    sigma: f64,
    blur: f64,
    /// View-space vertex positions.
    verts: Vec<DVec3>,
    faces: Vec<Face>,
    tiles_x: usize,
    tiles_y: usize,
    tile_start: Vec<u32>,
    tile_faces: Vec<u32>,
}

/// Where a pixel lies against one face: signed squared distance, nearest edge and foot point.
#[derive(Debug, Clone, Copy)]
struct Hit {
    /// Screen-space barycentrics of the pixel (may be negative outside).
    b: [f64; 3],
    s: f64,
    inside: bool,
    edge: usize,
    t: f64,
    q: DVec2,
}

#[inline]
fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

impl Face {
    #[inline]
    fn hit(&self, p: DVec2, blur: f64) -> Option<Hit> {
        let b0 = (self.p[1] - p).perp_dot(self.p[2] - p) * self.inv_area;
        let b1 = (self.p[2] - p).perp_dot(self.p[0] - p) * self.inv_area;
        let b2 = 1.0 - b0 - b1;
        let inside = b0 > 0.0 && b1 > 0.0 && b2 > 0.0;
        let mut best = (f64::INFINITY, 0usize, 0.0, DVec2::ZERO);
        for e in 0..3 {
            let (a, b) = (self.p[e], self.p[(e + 1) % 3]);
            let ab = b - a;
            let l2 = ab.length_squared();
            let t = if l2 > 0.0 { ((p - a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
            let q = a + ab * t;
            let d2 = (p - q).length_squared();
            if d2 < best.0 {
                best = (d2, e, t, q);
            }
        }
        if !inside && best.0 >= blur {
            return None;
        }
        Some(Hit {
            b: [b0, b1, b2],
            s: if inside { -best.0 } else { best.0 },
            inside,
            edge: best.1,
            t: best.2,
            q: best.3,
        })
    }
}

impl SoftRasterizer {
    /// Projects and bins `faces` of `positions` (world, metres) for `camera`, leaving out faces
    /// where `skip` is true and faces with a vertex nearer than `znear`.
    pub fn new(
        positions: &[DVec3],
        faces: &[[u32; 3]],
        camera: &Camera,
        options: &SoftOptions,
        skip: Option<&[bool]>,
    ) -> Result<SoftRasterizer> {
        let view = camera.view()?;
        if !(options.sigma > 0.0 && options.sigma.is_finite()) {
            return Err(Error::invalid_argument(format!("sigma {} is not positive", options.sigma))
                .with_fix("give a sigma such as 1e-4"));
        }
        let blur = options.blur();
        if !(blur >= 0.0 && blur.is_finite()) {
            return Err(Error::invalid_argument(format!("blur radius {blur} is not a non-negative number")));
        }
        if skip.is_some_and(|s| s.len() != faces.len()) {
            return Err(Error::invalid_argument("the face mask does not have one entry per face"));
        }
        let verts: Vec<DVec3> = positions.iter().map(|&p| view.to_view(p)).collect();
        let (w, h) = (view.width, view.height);
        let r = blur.sqrt();
        let mut out = Vec::with_capacity(faces.len());
        for (f, tri) in faces.iter().enumerate() {
            if skip.is_some_and(|s| s[f]) || tri.iter().any(|&v| v as usize >= verts.len()) {
                continue;
            }
            let c = tri.map(|v| verts[v as usize]);
            if c.iter().any(|v| v.z <= view.znear) {
                continue;
            }
            let p = c.map(|v| view.ndc(v));
            let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
            if area.abs() <= 1e-14 {
                continue;
            }
            let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
            // NDC x falls as the column grows; a small margin keeps the range conservative
            // (pixels just outside it are beyond the blur radius anyway).
            let a = view.ndc_to_pixel(DVec2::new(hi.x + r, hi.y + r));
            let b = view.ndc_to_pixel(DVec2::new(lo.x - r, lo.y - r));
            let (c0, c1) =
                ((a.x - 0.5 - 1e-9).ceil().max(0.0), (b.x - 0.5 + 1e-9).floor().min(w as f64 - 1.0));
            let (r0, r1) =
                ((a.y - 0.5 - 1e-9).ceil().max(0.0), (b.y - 0.5 + 1e-9).floor().min(h as f64 - 1.0));
            if c0 > c1 || r0 > r1 {
                continue;
            }
            out.push(Face {
                v: *tri,
                p,
                z: [c[0].z, c[1].z, c[2].z],
                inv_area: 1.0 / area,
                cols: (c0 as usize, c1 as usize),
                rows: (r0 as usize, r1 as usize),
            });
        }
        let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let mut start = vec![0u32; tiles_x * tiles_y + 1];
        for fc in &out {
            for ty in fc.rows.0 / TILE..=fc.rows.1 / TILE {
                for tx in fc.cols.0 / TILE..=fc.cols.1 / TILE {
                    start[ty * tiles_x + tx + 1] += 1;
                }
            }
        }
        for t in 0..tiles_x * tiles_y {
            start[t + 1] += start[t];
        }
        let mut fill = start.clone();
        let mut list = vec![0u32; start[tiles_x * tiles_y] as usize];
        for (f, fc) in out.iter().enumerate() {
            for ty in fc.rows.0 / TILE..=fc.rows.1 / TILE {
                for tx in fc.cols.0 / TILE..=fc.cols.1 / TILE {
                    let t = ty * tiles_x + tx;
                    list[fill[t] as usize] = f as u32;
                    fill[t] += 1;
                }
            }
        }
        Ok(SoftRasterizer {
            view,
            sigma: options.sigma,
            blur,
            verts,
            faces: out,
            tiles_x,
            tiles_y,
            tile_start: start,
            tile_faces: list,
        })
    }

    fn tile_faces(&self, t: usize) -> &[u32] {
        &self.tile_faces[self.tile_start[t] as usize..self.tile_start[t + 1] as usize]
    }

    /// Columns and rows (half-open) of tile `t`.
    fn tile_rect(&self, t: usize) -> (usize, usize, usize, usize) {
        let (tx, ty) = (t % self.tiles_x, t / self.tiles_x);
        let (w, h) = (self.view.width, self.view.height);
        (tx * TILE, ((tx + 1) * TILE).min(w), ty * TILE, ((ty + 1) * TILE).min(h))
    }

    /// The soft silhouette.
    pub fn forward(&self) -> SoftSilhouette {
        let (w, h) = (self.view.width, self.view.height);
        // Face-major within a tile: each face visits only the pixels of its expanded box.
        let per_tile: Vec<[f64; TILE * TILE]> = (0..self.tiles_x * self.tiles_y)
            .into_par_iter()
            .map(|t| {
                let (x0, x1, y0, y1) = self.tile_rect(t);
                let mut trans = [1.0f64; TILE * TILE];
                for &f in self.tile_faces(t) {
                    let fc = &self.faces[f as usize];
                    for j in fc.rows.0.max(y0)..=fc.rows.1.min(y1 - 1) {
                        for i in fc.cols.0.max(x0)..=fc.cols.1.min(x1 - 1) {
                            if let Some(hit) = fc.hit(self.view.pixel_ndc(i, j), self.blur) {
                                trans[(j - y0) * TILE + (i - x0)] *= sigmoid(hit.s / self.sigma);
                            }
                        }
                    }
                }
                trans
            })
            .collect();
        let mut transmittance = vec![1.0; w * h];
        for (t, trans) in per_tile.iter().enumerate() {
            let (x0, x1, y0, y1) = self.tile_rect(t);
            for j in y0..y1 {
                for i in x0..x1 {
                    transmittance[j * w + i] = trans[(j - y0) * TILE + (i - x0)];
                }
            }
        }
        SoftSilhouette { width: w, height: h, transmittance }
    }

    /// Gradients of a loss with respect to the world vertex positions, given the forward
    /// result `sil` and `grad_alpha = ∂L/∂A` per pixel. One entry per input vertex
    /// (zero for vertices no drawn face uses).
    pub fn backward(&self, sil: &SoftSilhouette, grad_alpha: &[f64]) -> Vec<DVec3> {
        assert_eq!(grad_alpha.len(), sil.transmittance.len(), "one gradient per pixel");
        let n = self.verts.len();
        let tiles = self.tiles_x * self.tiles_y;
        let per = tiles.div_ceil(CHUNKS).max(1);
        let w = self.view.width;
        let chunks: Vec<Vec<DVec2>> = (0..tiles.div_ceil(per))
            .into_par_iter()
            .map(|c| {
                let mut g2 = vec![DVec2::ZERO; n];
                for t in c * per..((c + 1) * per).min(tiles) {
                    let (x0, x1, y0, y1) = self.tile_rect(t);
                    for &f in self.tile_faces(t) {
                        let fc = &self.faces[f as usize];
                        let mut acc = [DVec2::ZERO; 3];
                        for j in fc.rows.0.max(y0)..=fc.rows.1.min(y1 - 1) {
                            for i in fc.cols.0.max(x0)..=fc.cols.1.min(x1 - 1) {
                                let k = j * w + i;
                                let (g, trans) = (grad_alpha[k], sil.transmittance[k]);
                                if g == 0.0 || trans == 0.0 {
                                    continue;
                                }
                                let p = self.view.pixel_ndc(i, j);
                                let Some(hit) = fc.hit(p, self.blur) else { continue };
                                let d = sigmoid(-hit.s / self.sigma);
                                let gs = -g * d * trans / self.sigma;
                                let sign = if hit.inside { -1.0 } else { 1.0 };
                                let base = (hit.q - p) * (2.0 * sign * gs);
                                acc[hit.edge] += base * (1.0 - hit.t);
                                acc[(hit.edge + 1) % 3] += base * hit.t;
                            }
                        }
                        for c in 0..3 {
                            g2[fc.v[c] as usize] += acc[c];
                        }
                    }
                }
                g2
            })
            .collect();
        let mut g2 = vec![DVec2::ZERO; n];
        for c in chunks {
            for (a, b) in g2.iter_mut().zip(c) {
                *a += b;
            }
        }
        let v = &self.view;
        g2.iter()
            .zip(&self.verts)
            .map(|(g, p)| {
                if *g == DVec2::ZERO {
                    return DVec3::ZERO;
                }
                let (f, z) = (v.focal, p.z);
                let gv = DVec3::new(g.x * f / z, g.y * f / z, -(g.x * p.x + g.y * p.y) * f / (z * z));
                v.x * gv.x + v.y * gv.y + v.z * gv.z
            })
            .collect()
    }
}

/// Settings of the soft attribute blend (PyTorch3D's `softmax_rgb_blend`, FIND's feature shader).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendOptions {
    /// Depth temperature γ (FIND: 1e-4).
    pub gamma: f64,
    /// Near and far depths that normalise `z̃ = (zfar − z)/(zfar − znear)`; FIND's feature
    /// shader uses the blend's defaults 1 and 100, not the camera's.
    pub znear: f64,
    /// See `znear`.
    pub zfar: f64,
}

impl Default for BlendOptions {
    fn default() -> Self {
        BlendOptions { gamma: 1e-4, znear: 1.0, zfar: 100.0 }
    }
}

impl SoftRasterizer {
    /// Checks the attribute values, background and blend settings shared by
    /// [`SoftRasterizer::soft_attributes`] and its backward.
    fn check_attribute_args(
        &self,
        values: &[f64],
        dim: usize,
        background: &[f64],
        blend: &BlendOptions,
    ) -> Result<()> {
        if values.len() != self.verts.len() * dim || background.len() != dim || dim == 0 {
            return Err(Error::invalid_argument(format!(
                "{} values and {} background values do not give {} per vertex for {} vertices",
                values.len(),
                background.len(),
                dim,
                self.verts.len()
            )));
        }
        if !(blend.gamma > 0.0 && blend.zfar > blend.znear) {
            return Err(Error::invalid_argument("gamma must be positive and zfar > znear"));
        }
        Ok(())
    }

    /// Soft attribute maps: for `values` of `dim` per vertex (row-major), per pixel
    /// `C = (Σ_j w_j c_j + δ·background) / (Σ_j w_j + δ)` with `w_j = D_j exp((z̃_j − z̃max)/γ)`,
    /// `δ = max(exp((ε − z̃max)/γ), ε)`, ε = 1e-10, `c_j` and `z_j` interpolated with the
    /// perspective-correct barycentrics clipped to the face (negatives set to 0, renormalised),
    /// over every face within the blur radius. Returns the H×W×dim map; the gradients are
    /// [`SoftRasterizer::soft_attributes_backward`].
    pub fn soft_attributes(
        &self,
        values: &[f64],
        dim: usize,
        background: &[f64],
        blend: &BlendOptions,
    ) -> Result<Vec<f64>> {
        self.check_attribute_args(values, dim, background, blend)?;
        const EPS: f64 = 1e-10;
        let (w, h) = (self.view.width, self.view.height);
        let per_tile: Vec<Vec<f64>> = (0..self.tiles_x * self.tiles_y)
            .into_par_iter()
            .map(|t| {
                let (x0, x1, y0, y1) = self.tile_rect(t);
                // Per pixel: running max z̃, Σw, Σw·c (online softmax, rescaled when the max grows).
                let stride = dim + 2;
                let mut acc = vec![0.0; TILE * TILE * stride];
                for k in 0..TILE * TILE {
                    acc[k * stride] = EPS;
                }
                for &f in self.tile_faces(t) {
                    let fc = &self.faces[f as usize];
                    for j in fc.rows.0.max(y0)..=fc.rows.1.min(y1 - 1) {
                        for i in fc.cols.0.max(x0)..=fc.cols.1.min(x1 - 1) {
                            let Some(hit) = fc.hit(self.view.pixel_ndc(i, j), self.blur) else { continue };
                            // Perspective-correct, then clipped, barycentrics.
                            let mut b = [0.0; 3];
                            for c in 0..3 {
                                b[c] = hit.b[c] / fc.z[c];
                            }
                            let sum = (b[0] + b[1] + b[2]).abs().max(1e-8).copysign(b[0] + b[1] + b[2]);
                            for c in &mut b {
                                *c = (*c / sum).max(0.0);
                            }
                            let sum = (b[0] + b[1] + b[2]).max(1e-5);
                            for c in &mut b {
                                *c /= sum;
                            }
                            let z = b[0] * fc.z[0] + b[1] * fc.z[1] + b[2] * fc.z[2];
                            let zt = (blend.zfar - z) / (blend.zfar - blend.znear);
                            let d = sigmoid(-hit.s / self.sigma);
                            let a = &mut acc[((j - y0) * TILE + (i - x0)) * stride..][..stride];
                            if zt > a[0] {
                                let r = ((a[0] - zt) / blend.gamma).exp();
                                for v in &mut a[1..] {
                                    *v *= r;
                                }
                                a[0] = zt;
                            }
                            let wj = d * ((zt - a[0]) / blend.gamma).exp();
                            a[1] += wj;
                            for c in 0..dim {
                                let val: f64 =
                                    (0..3).map(|k| b[k] * values[fc.v[k] as usize * dim + c]).sum();
                                a[2 + c] += wj * val;
                            }
                        }
                    }
                }
                acc
            })
            .collect();
        let mut out = vec![0.0; w * h * dim];
        for (t, acc) in per_tile.iter().enumerate() {
            let (x0, x1, y0, y1) = self.tile_rect(t);
            for j in y0..y1 {
                for i in x0..x1 {
                    let a = &acc[((j - y0) * TILE + (i - x0)) * (dim + 2)..][..dim + 2];
                    let delta = ((EPS - a[0]) / blend.gamma).exp().max(EPS);
                    for c in 0..dim {
                        out[(j * w + i) * dim + c] = (a[2 + c] + delta * background[c]) / (a[1] + delta);
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Gradients of a loss through [`SoftRasterizer::soft_attributes`].
#[derive(Debug, Clone)]
pub struct AttributeGrads {
    /// `∂L/∂x` for every world vertex position (zero for vertices no drawn face uses).
    pub positions: Vec<DVec3>,
    /// `∂L/∂values`, laid out like `values` (`dim` per vertex, row-major).
    pub values: Vec<f64>,
}

/// The perspective-correct, clipped barycentrics of a hit and the intermediates their
/// derivative needs (the same arithmetic as the forward of `soft_attributes`).
#[derive(Debug, Clone, Copy)]
struct Interp {
    /// Perspective-corrected barycentrics before clipping, `(β_k/z_k)/S`.
    bp: [f64; 3],
    /// `S = Σ β_k/z_k`, guarded away from 0 as in the forward.
    s: f64,
    /// Whether the guard on `S` is inactive (so `S` is differentiated).
    s_free: bool,
    /// `U = max(Σ max(bp_k, 0), 1e-5)`.
    u: f64,
    /// Whether the guard on `U` is inactive.
    u_free: bool,
    /// The final barycentrics `max(bp_k, 0)/U`.
    b: [f64; 3],
    /// The interpolated view depth `Σ b_k z_k`.
    z: f64,
}

impl Face {
    #[inline]
    fn interp(&self, hit: &Hit) -> Interp {
        let q = [hit.b[0] / self.z[0], hit.b[1] / self.z[1], hit.b[2] / self.z[2]];
        let raw = q[0] + q[1] + q[2];
        let s = raw.abs().max(1e-8).copysign(raw);
        let bp = q.map(|x| x / s);
        let clipped = bp.map(|x| x.max(0.0));
        let uraw = clipped[0] + clipped[1] + clipped[2];
        let u = uraw.max(1e-5);
        let b = clipped.map(|x| x / u);
        let z = b[0] * self.z[0] + b[1] * self.z[1] + b[2] * self.z[2];
        Interp { bp, s, s_free: raw.abs() > 1e-8, u, u_free: uraw > 1e-5, b, z }
    }
}

impl SoftRasterizer {
    /// Analytic backward of [`SoftRasterizer::soft_attributes`] (same arguments), given
    /// `grad_map = ∂L/∂C` (H×W×dim, like the map). Returns `∂L/∂x` for the world vertex
    /// positions and `∂L/∂values`.
    ///
    /// Per pixel, with `Z = Σ_j w_j + δ`, `C = (Σ_j w_j c_j + δ·bg)/Z` and `G = ∂L/∂C`:
    ///
    /// * `∂L/∂c_j = G·w_j/Z`, and `c_j = Σ_k b_k v_k` gives `∂L/∂v_k += b_k·G·w_j/Z`
    ///   (the attribute gradient) and `∂L/∂b_k += G·v_k·w_j/Z`.
    /// * `g_w = ∂L/∂w_j = G·(c_j − C)/Z`; `w_j = D_j·exp((z̃_j − z̃max)/γ)` gives
    ///   `∂L/∂s_j = −g_w·w_j·(1 − D_j)/σ` (then the silhouette's distance chain:
    ///   `∂s/∂P_a = ±2(1 − t)(q − p)`, `∂s/∂P_b = ±2t(q − p)`, t and the inside flag and
    ///   nearest edge constant) and `∂L/∂z̃_j = g_w·w_j/γ`.
    /// * `z̃max`: when `δ = exp((ε − z̃max)/γ)` (not clamped) `C` does not depend on it at all
    ///   (shift invariance, exact). When `δ` is clamped to ε and a face sets the max, the
    ///   face that holds it (the first in tile order, as in the forward) also gets
    ///   `∂L/∂z̃ += −G·δ(C − bg)/(γZ)`, the full derivative through every `w_j`.
    /// * `z = Σ_k b_k z_k`, `z̃ = (zfar − z)/(zfar − znear)`: `∂L/∂b_k += ∂L/∂z·z_k` and the
    ///   corner depths get `∂L/∂z_k += ∂L/∂z·b_k`.
    /// * Clipped barycentrics `b_k = max(bp_k, 0)/U`: `∂/∂bp_m = [bp_m > 0]·(g_m − Σ_k g_k b_k)/U`
    ///   (U held at 1e-5 where its guard is active; the clip is not differentiable where
    ///   `bp_k = 0`, which has measure zero).
    /// * Perspective correction `bp_k = (β_k/z_k)/S`, `S = Σ β_k/z_k`: into the screen
    ///   barycentrics `β_k` and the corner view depths `z_k` (S held at its ±1e-8 guard where
    ///   active).
    /// * Screen barycentrics `β_k = E_k/A`, `E_k = (P_{k+1} − p)×(P_{k+2} − p)`, `A = Σ E_k`:
    ///   into the projected corners, then the perspective Jacobian plus the direct depth
    ///   gradient into view coordinates and the camera rotation, as in [`Self::backward`].
    ///
    /// Treated as constant: the background colour (no gradient is returned for it), the
    /// candidate set (faces beyond the blur radius, faces culled at znear), the inside flag,
    /// nearest edge and argmax of `z̃max`. The map is continuous but has kinks where a
    /// clipped barycentric crosses 0, at depth ties of `z̃max` and on the triangle medial
    /// axes; the gradient there is one-sided. Deterministic for any thread count.
    pub fn soft_attributes_backward(
        &self,
        values: &[f64],
        dim: usize,
        background: &[f64],
        blend: &BlendOptions,
        grad_map: &[f64],
    ) -> Result<AttributeGrads> {
        self.soft_attributes_with_backward(values, dim, background, blend, true, &mut |_| {
            Ok(grad_map.to_vec())
        })
    }

    /// [`SoftRasterizer::soft_attributes`] and its backward in one pass over the faces
    /// fewer: the map (as the forward computes it, to rounding) goes to `loss`, which
    /// returns `∂L/∂C` for it; the gradients are then those of
    /// [`SoftRasterizer::soft_attributes_backward`]. With `with_values` false the
    /// attribute gradient is not accumulated (returned empty) — for fixed attributes,
    /// such as the part logits while fitting.
    pub fn soft_attributes_with_backward(
        &self,
        values: &[f64],
        dim: usize,
        background: &[f64],
        blend: &BlendOptions,
        with_values: bool,
        loss: &mut dyn FnMut(&[f64]) -> Result<Vec<f64>>,
    ) -> Result<AttributeGrads> {
        const EPS: f64 = 1e-10;
        let (w, h) = (self.view.width, self.view.height);
        self.check_attribute_args(values, dim, background, blend)?;
        let range = blend.zfar - blend.znear;
        let gamma = blend.gamma;
        // Pass 1, per pixel: z̃max, the face holding it, Z and C (the forward, recomputed).
        struct State {
            zmax: Vec<f64>,
            arg: Vec<u32>,
            zinv: Vec<f64>,
            color: Vec<f64>,
            /// `∂L/∂z̃` for the face holding z̃max (0 where δ is not clamped).
            gmax: Vec<f64>,
        }
        let per_tile: Vec<(Vec<f64>, Vec<u32>)> = (0..self.tiles_x * self.tiles_y)
            .into_par_iter()
            .map(|t| {
                let (x0, x1, y0, y1) = self.tile_rect(t);
                let stride = dim + 2;
                let mut acc = vec![0.0; TILE * TILE * stride];
                let mut arg = vec![u32::MAX; TILE * TILE];
                for k in 0..TILE * TILE {
                    acc[k * stride] = EPS;
                }
                for &f in self.tile_faces(t) {
                    let fc = &self.faces[f as usize];
                    for j in fc.rows.0.max(y0)..=fc.rows.1.min(y1 - 1) {
                        for i in fc.cols.0.max(x0)..=fc.cols.1.min(x1 - 1) {
                            let Some(hit) = fc.hit(self.view.pixel_ndc(i, j), self.blur) else { continue };
                            let ip = fc.interp(&hit);
                            let zt = (blend.zfar - ip.z) / range;
                            let d = sigmoid(-hit.s / self.sigma);
                            let px = (j - y0) * TILE + (i - x0);
                            let a = &mut acc[px * stride..][..stride];
                            if zt > a[0] {
                                let r = ((a[0] - zt) / gamma).exp();
                                for v in &mut a[1..] {
                                    *v *= r;
                                }
                                a[0] = zt;
                                arg[px] = f;
                            }
                            let wj = d * ((zt - a[0]) / gamma).exp();
                            a[1] += wj;
                            for c in 0..dim {
                                let val: f64 =
                                    (0..3).map(|k| ip.b[k] * values[fc.v[k] as usize * dim + c]).sum();
                                a[2 + c] += wj * val;
                            }
                        }
                    }
                }
                (acc, arg)
            })
            .collect();
        let mut st = State {
            zmax: vec![EPS; w * h],
            arg: vec![u32::MAX; w * h],
            zinv: vec![0.0; w * h],
            color: vec![0.0; w * h * dim],
            gmax: vec![0.0; w * h],
        };
        for (t, (acc, arg)) in per_tile.iter().enumerate() {
            let (x0, x1, y0, y1) = self.tile_rect(t);
            for j in y0..y1 {
                for i in x0..x1 {
                    let px = (j - y0) * TILE + (i - x0);
                    let a = &acc[px * (dim + 2)..][..dim + 2];
                    let k = j * w + i;
                    let e = ((EPS - a[0]) / gamma).exp();
                    let delta = e.max(EPS);
                    let zinv = 1.0 / (a[1] + delta);
                    st.zmax[k] = a[0];
                    st.arg[k] = arg[px];
                    st.zinv[k] = zinv;
                    for c in 0..dim {
                        st.color[k * dim + c] = (a[2 + c] + delta * background[c]) * zinv;
                    }
                }
            }
        }
        let grad_map = loss(&st.color)?;
        if grad_map.len() != w * h * dim {
            return Err(Error::invalid_argument(format!(
                "{} map gradients for a {w}×{h}×{dim} map",
                grad_map.len()
            )));
        }
        for k in 0..w * h {
            let e = ((EPS - st.zmax[k]) / gamma).exp();
            if e < EPS && st.arg[k] != u32::MAX {
                // δ is clamped to ε here.
                let gm: f64 =
                    (0..dim).map(|c| grad_map[k * dim + c] * (st.color[k * dim + c] - background[c])).sum();
                st.gmax[k] = -gm * EPS * st.zinv[k] / gamma;
            }
        }
        let grad_map = grad_map.as_slice();
        // Pass 2: per face and pixel, the chain into projected corners, corner depths and values.
        let n = self.verts.len();
        let tiles = self.tiles_x * self.tiles_y;
        let per = tiles.div_ceil(CHUNKS).max(1);
        let chunks: Vec<(Vec<DVec2>, Vec<f64>, Vec<f64>)> = (0..tiles.div_ceil(per))
            .into_par_iter()
            .map(|ch| {
                let mut g2 = vec![DVec2::ZERO; n];
                let mut gz = vec![0.0; n];
                let mut gv = vec![0.0; if with_values { n * dim } else { 0 }];
                let mut val = vec![0.0; dim];
                for t in ch * per..((ch + 1) * per).min(tiles) {
                    let (x0, x1, y0, y1) = self.tile_rect(t);
                    for &f in self.tile_faces(t) {
                        let fc = &self.faces[f as usize];
                        let mut acc = [DVec2::ZERO; 3];
                        let mut accz = [0.0; 3];
                        for j in fc.rows.0.max(y0)..=fc.rows.1.min(y1 - 1) {
                            for i in fc.cols.0.max(x0)..=fc.cols.1.min(x1 - 1) {
                                let k = j * w + i;
                                let g = &grad_map[k * dim..][..dim];
                                if g.iter().all(|&x| x == 0.0) {
                                    continue;
                                }
                                let p = self.view.pixel_ndc(i, j);
                                let Some(hit) = fc.hit(p, self.blur) else { continue };
                                let ip = fc.interp(&hit);
                                let zt = (blend.zfar - ip.z) / range;
                                let d = sigmoid(-hit.s / self.sigma);
                                let wj = d * ((zt - st.zmax[k]) / gamma).exp();
                                let zinv = st.zinv[k];
                                let col = &st.color[k * dim..][..dim];
                                // ∂L/∂w_j, ∂L/∂b_k through c_j, and the value gradients.
                                let mut gw = 0.0;
                                let mut gb = [0.0; 3];
                                for c in 0..dim {
                                    let vk = [0, 1, 2].map(|m| values[fc.v[m] as usize * dim + c]);
                                    val[c] = ip.b[0] * vk[0] + ip.b[1] * vk[1] + ip.b[2] * vk[2];
                                    gw += g[c] * (val[c] - col[c]);
                                    let gc = g[c] * wj * zinv;
                                    if with_values {
                                        for m in 0..3 {
                                            gv[fc.v[m] as usize * dim + c] += ip.b[m] * gc;
                                        }
                                    }
                                    for m in 0..3 {
                                        gb[m] += gc * vk[m];
                                    }
                                }
                                gw *= zinv;
                                // Depth: through w_j, and through z̃max for the face holding it.
                                let mut gzt = gw * wj / gamma;
                                if st.arg[k] == f {
                                    gzt += st.gmax[k];
                                }
                                let gzi = -gzt / range;
                                for m in 0..3 {
                                    gb[m] += gzi * fc.z[m];
                                    accz[m] += gzi * ip.b[m];
                                }
                                // Clipping and renormalisation.
                                let dot = gb[0] * ip.b[0] + gb[1] * ip.b[1] + gb[2] * ip.b[2];
                                let gbp = [0, 1, 2].map(|m| {
                                    if ip.bp[m] > 0.0 {
                                        if ip.u_free {
                                            (gb[m] - dot) / ip.u
                                        } else {
                                            gb[m] / ip.u
                                        }
                                    } else {
                                        0.0
                                    }
                                });
                                // Perspective correction bp = (β/z)/S.
                                let dot = gbp[0] * ip.bp[0] + gbp[1] * ip.bp[1] + gbp[2] * ip.bp[2];
                                let gq = gbp.map(|x| if ip.s_free { (x - dot) / ip.s } else { x / ip.s });
                                let mut gbeta = [0.0; 3];
                                for m in 0..3 {
                                    gbeta[m] = gq[m] / fc.z[m];
                                    accz[m] -= gq[m] * hit.b[m] / (fc.z[m] * fc.z[m]);
                                }
                                // Screen barycentrics β_k = E_k/A, A = Σ E_k.
                                let dot = gbeta[0] * hit.b[0] + gbeta[1] * hit.b[1] + gbeta[2] * hit.b[2];
                                for m in 0..3 {
                                    let ge = (gbeta[m] - dot) * fc.inv_area;
                                    let (m1, m2) = ((m + 1) % 3, (m + 2) % 3);
                                    let (a, b) = (fc.p[m1] - p, fc.p[m2] - p);
                                    acc[m1] += DVec2::new(b.y, -b.x) * ge;
                                    acc[m2] += DVec2::new(-a.y, a.x) * ge;
                                }
                                // Coverage D_j through the signed distance.
                                let gs = -gw * wj * sigmoid(hit.s / self.sigma) / self.sigma;
                                let sign = if hit.inside { -1.0 } else { 1.0 };
                                let base = (hit.q - p) * (2.0 * sign * gs);
                                acc[hit.edge] += base * (1.0 - hit.t);
                                acc[(hit.edge + 1) % 3] += base * hit.t;
                            }
                        }
                        for c in 0..3 {
                            g2[fc.v[c] as usize] += acc[c];
                            gz[fc.v[c] as usize] += accz[c];
                        }
                    }
                }
                (g2, gz, gv)
            })
            .collect();
        let mut g2 = vec![DVec2::ZERO; n];
        let mut gz = vec![0.0; n];
        let mut gv = vec![0.0; if with_values { n * dim } else { 0 }];
        for (a2, az, av) in chunks {
            for (a, b) in g2.iter_mut().zip(a2) {
                *a += b;
            }
            for (a, b) in gz.iter_mut().zip(az) {
                *a += b;
            }
            for (a, b) in gv.iter_mut().zip(av) {
                *a += b;
            }
        }
        let v = &self.view;
        let positions = g2
            .iter()
            .zip(&gz)
            .zip(&self.verts)
            .map(|((g, &dz), p)| {
                if *g == DVec2::ZERO && dz == 0.0 {
                    return DVec3::ZERO;
                }
                let (f, z) = (v.focal, p.z);
                let gvw = DVec3::new(g.x * f / z, g.y * f / z, -(g.x * p.x + g.y * p.y) * f / (z * z) + dz);
                v.x * gvw.x + v.y * gvw.y + v.z * gvw.z
            })
            .collect();
        Ok(AttributeGrads { positions, values: gv })
    }
}

/// The soft silhouette of a mesh, leaving out the faces of the face mask `skip_mask`.
pub fn soft_silhouette(
    mesh: &Mesh,
    camera: &Camera,
    options: &SoftOptions,
    skip_mask: Option<&str>,
) -> Result<SoftSilhouette> {
    let skip = skip_mask.and_then(|m| mesh.face_mask(m));
    let pos: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    Ok(SoftRasterizer::new(&pos, &mesh.faces, camera, options, skip.as_deref())?.forward())
}

#[cfg(test)]
mod tests;
