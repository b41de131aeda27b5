//! One view of a mesh in one of the render modes, and its 8-bit preview: the rendering
//! and colouring policy of `find-render` (and of fitting's overlays), in the library.

use glam::{DVec3, Vec3};

use super::camera::Camera;
use super::raster::{self, Fragments};
use super::soft::{BlendOptions, SoftOptions, SoftRasterizer};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// σ of the soft silhouette, NDC units squared (FIND's fitting and PyTorch3D's default).
pub const DEFAULT_SIGMA: f64 = 1e-4;
/// Depth temperature γ of the soft attribute blend (FIND: 1e-4, z̃ normalised over 1..100 m).
pub const DEFAULT_GAMMA: f64 = 1e-4;

/// What to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Shaded colour: the texture through UVs, else vertex colours, else grey (Lambertian).
    Rgb,
    /// Hard binary silhouette.
    Silhouette,
    /// Soft (differentiable) silhouette, SoftRas/PyTorch3D with σ.
    Soft,
    /// View depth in metres (0 is background).
    Depth,
    /// World-space unit normals.
    Normals,
    /// The visible face index per pixel, -1 for background.
    Faces,
    /// A per-vertex attribute as an H×W×C map.
    Attr,
    /// A per-vertex attribute through the soft (softmax) blend, σ and γ.
    SoftAttr,
}

/// What happens to the faces of the mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MaskMode {
    /// Not drawn and not occluding: what lies behind them shows.
    #[default]
    Hide,
    /// FIND's copy_over_masking: drawn, then every pixel they are in front of is background.
    Blank,
}

/// How to render a view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewOptions<'a> {
    /// The mode.
    pub mode: Mode,
    /// What the mask's faces do.
    pub mask_mode: MaskMode,
    /// σ of the soft modes.
    pub sigma: f64,
    /// γ of the soft attribute blend.
    pub gamma: f64,
    /// Light direction of RGB shading (towards the light); `None`: from the camera.
    pub light: Option<DVec3>,
    /// The per-vertex attribute of the attribute modes.
    pub attribute: Option<&'a str>,
}

impl Default for ViewOptions<'_> {
    fn default() -> Self {
        ViewOptions {
            mode: Mode::Rgb,
            mask_mode: MaskMode::Hide,
            sigma: DEFAULT_SIGMA,
            gamma: DEFAULT_GAMMA,
            light: None,
            attribute: None,
        }
    }
}

impl ViewOptions<'_> {
    /// Refuses options no view can be rendered with, as a usage error naming find-render's
    /// flag: γ and (in the soft modes) σ positive, an attribute named exactly for the
    /// attribute modes.
    pub fn check(&self) -> Result<()> {
        let attr_mode = matches!(self.mode, Mode::Attr | Mode::SoftAttr);
        if attr_mode && self.attribute.is_none() {
            return Err(Error::usage(
                "--mode attr and soft-attr need --attr NAME (a per-vertex attribute of the mesh)",
            ));
        }
        if !attr_mode && self.attribute.is_some() {
            return Err(Error::usage("--attr goes with --mode attr or soft-attr"));
        }
        if !(self.gamma > 0.0 && self.gamma.is_finite()) {
            return Err(Error::usage(format!("--gamma {} must be positive", self.gamma)));
        }
        if matches!(self.mode, Mode::Soft | Mode::SoftAttr) && !(self.sigma > 0.0 && self.sigma.is_finite()) {
            return Err(Error::usage(format!("--sigma {} must be positive", self.sigma)));
        }
        Ok(())
    }
}

/// One rendered view: H×W×C values (row-major), and the face ids of [`Mode::Faces`].
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Values per pixel.
    pub channels: usize,
    /// The values.
    pub values: Vec<f32>,
    /// The visible face per pixel (-1 background), for [`Mode::Faces`].
    pub faces: Option<Vec<i32>>,
}

/// Renders `mesh` from `cam` as `options` say, leaving out (or blanking) the faces of
/// `mask`. Fails for an attribute mode whose attribute the mesh lacks.
pub fn render_view(mesh: &Mesh, mask: Option<&[bool]>, cam: &Camera, options: &ViewOptions) -> Result<Image> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let (skip, blank) = match options.mask_mode {
        MaskMode::Hide => (mask, None),
        MaskMode::Blank => (None, mask),
    };
    let frags = || -> Result<Fragments> {
        let mut f = raster::rasterize(&mesh.positions, &mesh.faces, cam, skip)?;
        if let Some(m) = blank {
            raster::blank_faces(&mut f, m);
        }
        Ok(f)
    };
    // Pixels a blanked face is in front of (soft modes zero them, as FIND zeroes its masks).
    let blanked = || -> Result<Option<Vec<bool>>> {
        let Some(m) = blank else { return Ok(None) };
        let f = raster::rasterize(&mesh.positions, &mesh.faces, cam, None)?;
        Ok(Some(f.face.iter().map(|&x| x >= 0 && m[x as usize]).collect()))
    };
    let zero_blanked = |dim: usize, mut v: Vec<f32>| -> Result<Vec<f32>> {
        if let Some(b) = blanked()? {
            for (k, _) in b.iter().enumerate().filter(|(_, &x)| x) {
                v[k * dim..(k + 1) * dim].fill(0.0);
            }
        }
        Ok(v)
    };
    let soft = || -> Result<SoftRasterizer> {
        let pos: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        SoftRasterizer::new(
            &pos,
            &mesh.faces,
            cam,
            &SoftOptions { sigma: options.sigma, blur_radius: None },
            skip,
        )
    };
    let (channels, values, faces) = match options.mode {
        Mode::Rgb => {
            let light = raster::Light { direction: options.light, ..raster::Light::default() };
            let rgb = raster::shade_rgb(mesh, cam, &frags()?, &light, Vec3::ONE)?;
            (3, rgb.iter().flat_map(|c| c.to_array()).collect(), None)
        }
        Mode::Silhouette => (1, frags()?.silhouette(), None),
        Mode::Soft => {
            let s = soft()?.forward();
            (1, zero_blanked(1, s.alpha().iter().map(|&v| v as f32).collect())?, None)
        }
        Mode::Depth => {
            (1, frags()?.depth.iter().map(|&d| if d.is_finite() { d } else { 0.0 }).collect(), None)
        }
        Mode::Normals => {
            (3, raster::normal_map(mesh, &frags()?).iter().flat_map(|n| n.to_array()).collect(), None)
        }
        Mode::Faces => {
            let f = frags()?;
            (1, f.silhouette(), Some(f.face))
        }
        Mode::Attr | Mode::SoftAttr => {
            let name = options.attribute.ok_or_else(|| {
                Error::invalid_argument("an attribute mode needs the name of a per-vertex attribute")
            })?;
            let attr = mesh.vertex_attributes.get(name).ok_or_else(|| {
                let have: Vec<&str> = mesh.vertex_attributes.keys().map(|s| s.as_str()).collect();
                Error::invalid_argument(format!(
                    "the mesh has no per-vertex attribute '{name}' (it has: {})",
                    if have.is_empty() { "none".to_string() } else { have.join(", ") }
                ))
                .with_fix("name one of the mesh's vertex attributes")
            })?;
            if options.mode == Mode::SoftAttr {
                let vals: Vec<f64> = (0..attr.values.len()).map(|i| attr.values.get_f64(i)).collect();
                let blend = BlendOptions { gamma: options.gamma, ..BlendOptions::default() };
                let map = soft()?.soft_attributes(&vals, attr.dim, &vec![0.0; attr.dim], &blend)?;
                (attr.dim, zero_blanked(attr.dim, map.iter().map(|&v| v as f32).collect())?, None)
            } else {
                let vals: Vec<f32> = (0..attr.values.len()).map(|i| attr.values.get_f64(i) as f32).collect();
                (attr.dim, raster::interpolate(&frags()?, &mesh.faces, &vals, attr.dim), None)
            }
        }
    };
    Ok(Image { width: w, height: h, channels, values, faces })
}

/// How a view is written to a file.
#[derive(Debug, Clone, PartialEq)]
pub enum Encoded {
    /// 8-bit PNG: width, height, channels (1 grey, 3 RGB), the bytes.
    Png8(usize, usize, usize, Vec<u8>),
    /// 16-bit grey PNG (depth): width, height, the values.
    Png16(usize, usize, Vec<u16>),
}

/// The points of `mesh` a camera must see: the corners of the faces drawn (those not in
/// `skip`), or every vertex without a mask. Fails for a mesh without faces, or when every
/// face is in the mask (`mask` names it in the message).
pub fn drawn_points(mesh: &Mesh, skip: Option<&[bool]>, mask: &str) -> Result<Vec<DVec3>> {
    if mesh.face_count() == 0 {
        return Err(Error::invalid_data("the mesh has no faces").with_fix("give a mesh with triangles"));
    }
    let drawn: Vec<DVec3> = match skip {
        Some(s) => mesh
            .faces
            .iter()
            .zip(s)
            .filter(|(_, &m)| !m)
            .flat_map(|(f, _)| f.map(|v| mesh.positions[v as usize].as_dvec3()))
            .collect(),
        None => mesh.positions.iter().map(|p| p.as_dvec3()).collect(),
    };
    if drawn.is_empty() {
        return Err(Error::invalid_data(format!("every face is in the mask '{mask}'"))
            .with_fix("use --no-mask or another --mask"));
    }
    Ok(drawn)
}

impl Image {
    /// The view as a PNG holds it: depth as 16-bit metres × `depth_scale` (rounded,
    /// clamped to 0…65535; 0 is background), silhouettes as 8-bit grey, every other mode
    /// as its RGB [`Image::preview`].
    pub fn png(&self, mode: Mode, depth_scale: f64) -> Encoded {
        let (w, h) = (self.width, self.height);
        match mode {
            Mode::Depth => Encoded::Png16(
                w,
                h,
                self.values
                    .iter()
                    .map(|&d| (d as f64 * depth_scale).round().clamp(0.0, 65535.0) as u16)
                    .collect(),
            ),
            Mode::Silhouette | Mode::Soft => Encoded::Png8(
                w,
                h,
                1,
                self.values.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect(),
            ),
            _ => {
                let (pw, ph, px) = self.preview(mode);
                Encoded::Png8(pw, ph, 3, px)
            }
        }
    }

    /// An 8-bit RGB preview of the view as rendered in `mode` (the contact sheet, and the
    /// PNG of 3-channel modes): normals mapped from [-1, 1], depth near-bright over a black
    /// background, face ids hashed to colours, one channel as grey.
    pub fn preview(&self, mode: Mode) -> (usize, usize, Vec<u8>) {
        let (w, h, c) = (self.width, self.height, self.channels);
        let depth_range = if mode == Mode::Depth {
            let fg: Vec<f32> = self.values.iter().copied().filter(|&d| d > 0.0).collect();
            let lo = fg.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = fg.iter().copied().fold(0.0, f32::max);
            Some((lo, (hi - lo).max(1e-9)))
        } else {
            None
        };
        let mut out = Vec::with_capacity(w * h * 3);
        for k in 0..w * h {
            let px = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
            let v = &self.values[k * c..(k + 1) * c];
            let rgb = match mode {
                Mode::Normals => [px(v[0] * 0.5 + 0.5), px(v[1] * 0.5 + 0.5), px(v[2] * 0.5 + 0.5)],
                Mode::Depth => {
                    let (lo, span) = depth_range.unwrap_or((0.0, 1.0));
                    // Near is bright, background black.
                    let g = if v[0] > 0.0 { px(1.0 - 0.8 * (v[0] - lo) / span) } else { 0 };
                    [g, g, g]
                }
                Mode::Faces => {
                    let f = self.faces.as_ref().map_or(-1, |f| f[k]);
                    if f < 0 {
                        [255, 255, 255]
                    } else {
                        let hsh = (f as u32).wrapping_mul(2654435761);
                        [(hsh >> 24) as u8 | 64, (hsh >> 16) as u8 | 64, (hsh >> 8) as u8 | 64]
                    }
                }
                _ if c >= 3 => [px(v[0]), px(v[1]), px(v[2])],
                _ => [px(v[0]), px(v[0]), px(v[0])],
            };
            out.extend_from_slice(&rgb);
        }
        (w, h, out)
    }
}
