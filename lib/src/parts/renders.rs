//! Renders of random feet from a model: what the feature network learns from, and what the
//! lift and the consistency measures look at.
//!
//! Each foot has codes drawn from the model's code distribution (every principal
//! coordinate N(0, 1) in σ, clamped to ±2.5σ); it is seen from FIND's fitting view
//! distribution (elevation and azimuth uniform in ±90° at 0.3 m around the foot's centre,
//! up +X: [`random_views`]), shaded with the network's colours (find-render's Lambertian
//! model, lit from the camera or from above, chosen per picture), the cap left out.
//! Alongside each picture the renderer gives, for free, each pixel's point on the
//! template (normalised to the template's bounding box) and the visible face with its
//! barycentrics.

use glam::{DVec3, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::error::Result;
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::model::latents::Distribution;
use crate::model::{CodeSet, Placement, TrainedModel};
use crate::render::camera::{random_views, Camera, FIND_DISTANCE};
use crate::render::raster::{self, Fragments, Light};

/// One picture: planar RGB (3×S×S, background 0), mask (S×S) and template coordinates
/// (3×S×S in [0, 1]), with its fragments.
#[derive(Debug, Clone)]
pub struct Picture {
    /// Planar RGB.
    pub rgb: Vec<f32>,
    /// 1 on the foot, 0 elsewhere.
    pub mask: Vec<f32>,
    /// Planar template coordinates.
    pub coords: Vec<f32>,
    /// The hard fragments (visible face and barycentrics).
    pub frags: Fragments,
    /// The camera (`None` for an image from elsewhere).
    pub camera: Option<Camera>,
}

/// Many pictures of one size, stored planar one after another.
#[derive(Debug, Clone, Default)]
pub struct Renders {
    /// Side in pixels.
    pub size: usize,
    /// The pictures.
    pub pictures: Vec<Picture>,
}

/// A random code of one kind: N(0, 1) per principal direction, clamped to ±2.5σ.
fn random_code(d: &Distribution, rng: &mut StdRng) -> Result<Vec<f32>> {
    let s: Vec<f32> =
        (0..d.directions.len()).map(|_| (crate::seed::normal(rng) as f32).clamp(-2.5, 2.5)).collect();
    d.at_sigma(&s)
}

/// Random codes from the model's distribution (`mean` only: the mean codes).
pub fn random_codes(model: &TrainedModel, rng: &mut StdRng, mean: bool) -> Result<CodeSet> {
    if mean {
        return model.mean_codes();
    }
    let l = model.latents()?;
    Ok(CodeSet {
        shape: random_code(&l.shape, rng)?,
        pose: match &l.pose {
            Some(p) => random_code(p, rng)?,
            None => Vec::new(),
        },
        texture: random_code(&l.tex, rng)?,
    })
}

/// Template coordinates normalised to the template's bounding box, 3 per vertex.
pub fn template_coords(template: &Mesh) -> Vec<f32> {
    let (lo, hi) = template.bounds().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let ext = (hi - lo).max(Vec3::splat(1e-9));
    template.positions.iter().flat_map(|p| ((*p - lo) / ext).to_array()).collect()
}

/// Renders `mesh` (vertex colours) from `cam`, lit by `light`, the cap left out.
pub fn picture(mesh: &Mesh, coords: &[f32], cam: &Camera, light: &Light) -> Result<Picture> {
    let frags = raster::rasterize_mesh(mesh, cam, Some(CAP_ATTRIBUTE))?;
    let rgb = raster::shade_rgb(mesh, cam, &frags, light, Vec3::ZERO)?;
    let co = raster::interpolate(&frags, &mesh.faces, coords, 3);
    let n = frags.face.len();
    let mut planar = vec![0f32; 3 * n];
    let mut pc = vec![0f32; 3 * n];
    for k in 0..n {
        for c in 0..3 {
            planar[c * n + k] = rgb[k][c];
            pc[c * n + k] = co[3 * k + c];
        }
    }
    let mask = frags.silhouette();
    Ok(Picture { rgb: planar, mask, coords: pc, frags, camera: Some(cam.clone()) })
}

/// The centre of a mesh's bounding box.
pub fn centre(mesh: &Mesh) -> DVec3 {
    let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
    ((lo + hi) * 0.5).as_dvec3()
}

/// `feet` random feet (or the mean foot `feet` times with `mean`), each from `views`
/// random views at `size`², seeded. `progress` is called after each foot.
#[allow(clippy::too_many_arguments)]
pub fn render_feet(
    model: &TrainedModel,
    template: &Mesh,
    feet: usize,
    views: usize,
    size: usize,
    seed: u64,
    mean: bool,
    progress: &mut dyn FnMut(usize),
) -> Result<(Renders, Vec<Mesh>)> {
    let coords = template_coords(template);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Renders { size, pictures: Vec::with_capacity(feet * views) };
    let mut meshes = Vec::with_capacity(feet);
    for k in 0..feet {
        let codes = random_codes(model, &mut rng, mean)?;
        let mesh = model.sample(template, &codes, &Placement::Template)?;
        let cams =
            random_views(views, size as u32, FIND_DISTANCE, centre(&mesh), crate::seed::mix(seed ^ k as u64));
        let lights: Vec<Light> = (0..views)
            .map(|_| {
                let mut l = Light::default();
                if rng.random_bool(0.5) {
                    l.direction = None;
                }
                l
            })
            .collect();
        let pics: Vec<Picture> = cams
            .par_iter()
            .zip(&lights)
            .map(|(c, l)| picture(&mesh, &coords, c, l))
            .collect::<Result<_>>()?;
        out.pictures.extend(pics);
        meshes.push(mesh);
        progress(k + 1);
    }
    Ok((out, meshes))
}
