//! The measures of a fit against its truth ([`evaluate`]): surface distances both ways,
//! FIND's chamfer, keypoint errors, soft IoU over views, per-vertex errors as colours.

use crate::error::{Error, Result};
use crate::geometry::{distance::point_to_surface, TriangleBvh};
use crate::mesh::{Attribute, AttributeValues, Mesh, CAP_ATTRIBUTE};
use crate::render::camera::{arc_views, Camera};
use crate::render::raster::rasterize;
use crate::render::soft::{SoftOptions, SoftRasterizer};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// FIND's evaluation sample count per mesh.
pub const FIND_SAMPLES: usize = 10_000;
/// FIND's z-cutoff height, m (above the truth's vertex mean).
pub const FIND_Z_CUTOFF: f64 = 0.07;
/// The size ratio beyond which two meshes are taken to be in different units.
pub const MAX_SIZE_RATIO: f64 = 3.0;

/// What to measure and how.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// Area-weighted samples per mesh for both chamfers. Default: 10,000 (FIND).
    pub samples: usize,
    /// Seed of the samples.
    pub seed: u64,
    /// FIND's z-cutoff chamfer too, with this height above the truth's vertex mean (m).
    pub z_cutoff: Option<f64>,
    /// Cameras on the evaluation arc; 0 leaves the IoU out. Default: 50.
    pub views: usize,
    /// Image size of the IoU renders, pixels. Default: 128 (FIND's evaluation renderer).
    pub view_size: u32,
    /// Camera distance from the truth's bounding-box centre, m. Default: 0.3.
    pub view_distance: f64,
    /// Sharpness σ of the soft silhouettes. Default: 1e-4 (FIND).
    pub sigma: f64,
    /// The keypoints to compare, by name; `None` for every name both meshes have.
    pub keypoint_names: Option<Vec<String>>,
}

impl EvalOptions {
    /// Refuses options no evaluation can run with, as a usage error naming find-eval's
    /// flag: at least one sample, views of 8–4096 pixels, a finite z cut-off.
    pub fn check(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::usage("--samples must be at least 1: 0 samples measure nothing"));
        }
        if self.views > 0 && !(8..=4096).contains(&self.view_size) {
            return Err(Error::usage(format!("--view-size {} is outside 8–4096 pixels", self.view_size)));
        }
        if self.z_cutoff.is_some_and(|h| !h.is_finite()) {
            return Err(Error::usage("--z-cutoff must be a finite height in metres"));
        }
        Ok(())
    }
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            samples: FIND_SAMPLES,
            seed: 0,
            z_cutoff: None,
            views: 50,
            view_size: 128,
            view_distance: 0.3,
            sigma: 1e-4,
            keypoint_names: None,
        }
    }
}

/// One side of a comparison: a mesh, the faces its renders leave out and its named points.
#[derive(Debug, Clone)]
pub struct Subject<'a> {
    /// The mesh, in metres.
    pub mesh: &'a Mesh,
    /// One flag per face: faces left out of the IoU renders (the cap), or `None` for none.
    pub masked: Option<Vec<bool>>,
    /// Named points in the mesh's frame, metres.
    pub keypoints: BTreeMap<String, Vec3>,
}

impl<'a> Subject<'a> {
    /// The mesh with its own `cap` face mask and its own keypoints (vertex indices).
    pub fn new(mesh: &'a Mesh) -> Result<Subject<'a>> {
        let keypoints = keypoint_positions(mesh, &mesh.keypoints)?;
        Ok(Subject { mesh, masked: mesh.face_mask(CAP_ATTRIBUTE), keypoints })
    }
}

/// The positions of named vertices of `mesh`; an index past the vertices is an error naming it.
pub fn keypoint_positions(mesh: &Mesh, indices: &BTreeMap<String, u32>) -> Result<BTreeMap<String, Vec3>> {
    indices
        .iter()
        .map(|(name, &i)| match mesh.positions.get(i as usize) {
            Some(&p) => Ok((name.clone(), p)),
            None => Err(Error::invalid_data(format!(
                "keypoint '{name}' is vertex {i}, but the mesh has {} vertices",
                mesh.vertex_count()
            ))
            .with_fix("give keypoints that index this mesh (a template's keypoints fit only meshes on its vertices)")),
        })
        .collect()
}

/// Distances from one mesh's samples to the other mesh's surface, mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DirectionStats {
    /// Mean distance.
    pub mean: f64,
    /// Root mean square distance.
    pub rms: f64,
    /// Median distance.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest distance (a one-sided Hausdorff distance over the samples).
    pub max: f64,
}

/// The metrics of one prediction against its truth (units in the names).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean symmetric point-to-surface distance, mm: the average of the two directions' means.
    pub chamfer_mm: f64,
    /// The prediction's samples against the truth's surface (accuracy), mm.
    pub pred_to_truth_mm: DirectionStats,
    /// The truth's samples against the prediction's surface (completeness), mm.
    pub truth_to_pred_mm: DirectionStats,
    /// FIND's chamfer: squared nearest-sample distances, mean per cloud, both summed, mm²
    /// (FIND's "µm").
    pub chamfer_sq_mm2: f64,
    /// The square root of `chamfer_sq_mm2`, mm.
    pub chamfer_rms_mm: f64,
    /// FIND's chamfer over the samples below the z-cutoff, mm² (when asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chamfer_sq_mm2_z_cutoff: Option<f64>,
    /// Mean keypoint distance, mm (`None` when the meshes share no keypoints).
    pub keypoint_mm: Option<f64>,
    /// Each compared keypoint's distance, mm.
    pub keypoints_mm: BTreeMap<String, f64>,
    /// FIND's soft IoU, mean over the views (`None` with no views).
    pub iou_soft: Option<f64>,
    /// Hard silhouette IoU, mean over the views.
    pub iou_hard: Option<f64>,
    /// Samples per mesh.
    pub samples: usize,
    /// Views of the IoU.
    pub views: usize,
}

/// Refuses two meshes that cannot be compared: either without faces or with non-finite
/// positions, sizes (bounding-box diagonals) more than [`MAX_SIZE_RATIO`] apart — other
/// units — or bounding boxes that do not meet — other frames.
pub fn check_comparable(pred: &Mesh, truth: &Mesh) -> Result<()> {
    for (what, m) in [("prediction", pred), ("truth", truth)] {
        if m.faces.is_empty() {
            return Err(Error::invalid_data(format!("the {what} has no faces"))
                .with_fix("evaluate triangle meshes (a point cloud has no surface to measure against)"));
        }
        if let Some(i) = m.positions.iter().position(|p| !p.is_finite()) {
            return Err(
                Error::invalid_data(format!("the {what} has a non-finite vertex")).at(format!("vertex {i}"))
            );
        }
    }
    let (pl, ph) = pred.bounds().expect("faces imply vertices");
    let (tl, th) = truth.bounds().expect("faces imply vertices");
    let (dp, dt) = ((ph - pl).length() as f64, (th - tl).length() as f64);
    let ratio = dp.max(1e-12) / dt.max(1e-12);
    if !(1.0 / MAX_SIZE_RATIO..=MAX_SIZE_RATIO).contains(&ratio) {
        return Err(Error::invalid_data(format!(
            "the prediction ({:.4} m across) is {ratio:.3}× the size of the truth ({:.4} m across): \
             they are not in the same units",
            dp, dt
        ))
        .with_fix(
            "read each in its units (--units for the truth, --pred-units for the prediction: mm, cm or m)",
        ));
    }
    if pl.cmpgt(th).any() || tl.cmpgt(ph).any() {
        return Err(Error::invalid_data(format!(
            "the meshes do not overlap (prediction within {pl}…{ph}, truth within {tl}…{th} m): \
             they are not in one frame"
        ))
        .with_fix(
            "compare meshes in one frame: evaluate a fit against the scan it was fitted to (find-fit \
             writes fit.ply in the scan's or the cameras' frame), or register one to the other first",
        ));
    }
    Ok(())
}

/// The statistics of distances in metres, reported in mm.
fn direction_stats(mut d: Vec<f64>) -> DirectionStats {
    d.sort_by(f64::total_cmp);
    let n = d.len().max(1) as f64;
    let at = |q: f64| d.get(((q * (d.len() as f64 - 1.0)).round()) as usize).copied().unwrap_or(0.0);
    DirectionStats {
        mean: d.iter().sum::<f64>() / n * 1e3,
        rms: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt() * 1e3,
        median: at(0.5) * 1e3,
        p95: at(0.95) * 1e3,
        max: d.last().copied().unwrap_or(0.0) * 1e3,
    }
}

pub use crate::geometry::chamfer::chamfer_squared;

/// The distance of every vertex of `pred` to the surface of `truth`, m.
pub fn vertex_errors(pred: &Mesh, truth: &Mesh) -> Vec<f64> {
    point_to_surface(&TriangleBvh::new(truth), &pred.positions)
}

/// Per-view IoU of `pred` and `truth` seen by `cameras`: `(soft, hard)` for each view.
pub fn view_ious(pred: &Subject, truth: &Subject, cameras: &[Camera], sigma: f64) -> Result<Vec<(f64, f64)>> {
    let opts = SoftOptions { sigma, blur_radius: None };
    let dpos = |m: &Mesh| m.positions.iter().map(|p| p.as_dvec3()).collect::<Vec<DVec3>>();
    let (pp, tp) = (dpos(pred.mesh), dpos(truth.mesh));
    // Views in parallel (each rasterizer splits its own work too; rayon nests them).
    cameras
        .par_iter()
        .map(|cam| {
            let soft = |pos: &[DVec3], s: &Subject| -> Result<Vec<f64>> {
                Ok(SoftRasterizer::new(pos, &s.mesh.faces, cam, &opts, s.masked.as_deref())?
                    .forward()
                    .alpha())
            };
            let (a, b) = (soft(&pp, pred)?, soft(&tp, truth)?);
            let (mut inter, mut union) = (0.0, 0.0);
            for (x, y) in a.iter().zip(&b) {
                inter += x * y;
                union += x.max(*y);
            }
            let hard = |s: &Subject| -> Result<Vec<bool>> {
                Ok(rasterize(&s.mesh.positions, &s.mesh.faces, cam, s.masked.as_deref())?
                    .face
                    .iter()
                    .map(|&f| f >= 0)
                    .collect())
            };
            let (ha, hb) = (hard(pred)?, hard(truth)?);
            let (i, u) = ha
                .iter()
                .zip(&hb)
                .fold((0usize, 0usize), |(i, u), (&x, &y)| (i + (x && y) as usize, u + (x || y) as usize));
            let soft_iou = if union > 0.0 { inter / union } else { 1.0 };
            let hard_iou = if u > 0 { i as f64 / u as f64 } else { 1.0 };
            Ok((soft_iou, hard_iou))
        })
        .collect()
}

/// The cameras of the IoU: FIND's evaluation arc around the truth's bounding-box centre.
pub fn eval_cameras(truth: &Mesh, options: &EvalOptions) -> Vec<Camera> {
    let (lo, hi) = truth.bounds().unwrap_or_default();
    let at = ((lo + hi) * 0.5).as_dvec3();
    arc_views(options.views, options.view_size, options.view_distance, at)
}

/// The area-weighted samples both chamfers measure, `(prediction's, truth's)`: `samples`
/// each, drawn from `seed` (empty for a mesh without area).
pub fn sample_clouds(pred: &Mesh, truth: &Mesh, options: &EvalOptions) -> (Vec<Vec3>, Vec<Vec3>) {
    let seed = crate::seed::mix(options.seed ^ 0xe7a1);
    (
        pred.sample_surface_points(options.samples, seed),
        truth.sample_surface_points(options.samples, crate::seed::mix(seed)),
    )
}

/// Every metric of `pred` against `truth` (both in metres, in one frame: see
/// [`check_comparable`], which this calls first).
pub fn evaluate(pred: &Subject, truth: &Subject, options: &EvalOptions) -> Result<Metrics> {
    for (what, s) in [("prediction", pred), ("truth", truth)] {
        s.mesh.check_usable(crate::mesh::Needs::SURFACE).map_err(|e| e.within(what))?;
    }
    check_comparable(pred.mesh, truth.mesh)?;
    options.check()?;
    for (what, s) in [("prediction", pred), ("truth", truth)] {
        if let Some(m) = &s.masked {
            if m.len() != s.mesh.face_count() {
                return Err(Error::invalid_argument(format!(
                    "the {what}'s face mask has {} entries for {} faces",
                    m.len(),
                    s.mesh.face_count()
                ))
                .with_fix("give the mask of this mesh's faces"));
            }
        }
    }
    let (pa, tb) = sample_clouds(pred.mesh, truth.mesh, options);
    let pt = direction_stats(point_to_surface(&TriangleBvh::new(truth.mesh), &pa));
    let tp = direction_stats(point_to_surface(&TriangleBvh::new(pred.mesh), &tb));
    let sq = chamfer_squared(&pa, &tb)? * 1e6;
    let z_cut = match options.z_cutoff {
        None => None,
        Some(h) => {
            let n = truth.mesh.vertex_count().max(1) as f64;
            let mean_z = truth.mesh.positions.iter().map(|p| p.z as f64).sum::<f64>() / n;
            let below = |pts: &[Vec3]| -> Vec<Vec3> {
                pts.iter().copied().filter(|p| (p.z as f64) <= mean_z + h).collect()
            };
            let (a, b) = (below(&pa), below(&tb));
            if a.is_empty() || b.is_empty() {
                return Err(Error::invalid_argument(format!(
                    "no samples of the {} lie below the z-cutoff ({h} m above the truth's vertex mean)",
                    if a.is_empty() { "prediction" } else { "truth" }
                ))
                .with_fix("give a larger --z-cutoff, or check that both meshes stand in one frame"));
            }
            Some(chamfer_squared(&a, &b)? * 1e6)
        }
    };
    let names: Vec<String> = match &options.keypoint_names {
        Some(list) => {
            for n in list {
                for (what, s) in [("prediction", pred), ("truth", truth)] {
                    if !s.keypoints.contains_key(n) {
                        let have: Vec<&str> = s.keypoints.keys().map(String::as_str).collect();
                        return Err(Error::invalid_argument(format!(
                            "the {what} has no keypoint '{n}' (it has: {})",
                            if have.is_empty() { "none".to_string() } else { have.join(", ") }
                        ))
                        .with_fix("name keypoints both meshes have, or give the keypoints files"));
                    }
                }
            }
            list.clone()
        }
        None => pred.keypoints.keys().filter(|k| truth.keypoints.contains_key(*k)).cloned().collect(),
    };
    if names.is_empty() && !pred.keypoints.is_empty() && !truth.keypoints.is_empty() {
        return Err(Error::invalid_data(format!(
            "the prediction's keypoints ({}) and the truth's ({}) share no name",
            pred.keypoints.keys().cloned().collect::<Vec<_>>().join(", "),
            truth.keypoints.keys().cloned().collect::<Vec<_>>().join(", ")
        ))
        .with_fix("give keypoints with the same names (FIND's: big toe … arch3)"));
    }
    let keypoints_mm: BTreeMap<String, f64> = names
        .iter()
        .map(|n| (n.clone(), (pred.keypoints[n] - truth.keypoints[n]).as_dvec3().length() * 1e3))
        .collect();
    let keypoint_mm =
        (!keypoints_mm.is_empty()).then(|| keypoints_mm.values().sum::<f64>() / keypoints_mm.len() as f64);
    let (iou_soft, iou_hard) = if options.views == 0 {
        (None, None)
    } else {
        let ious = view_ious(pred, truth, &eval_cameras(truth.mesh, options), options.sigma)?;
        let n = ious.len() as f64;
        (Some(ious.iter().map(|v| v.0).sum::<f64>() / n), Some(ious.iter().map(|v| v.1).sum::<f64>() / n))
    };
    Ok(Metrics {
        chamfer_mm: 0.5 * (pt.mean + tp.mean),
        pred_to_truth_mm: pt,
        truth_to_pred_mm: tp,
        chamfer_sq_mm2: sq,
        chamfer_rms_mm: sq.sqrt(),
        chamfer_sq_mm2_z_cutoff: z_cut,
        keypoint_mm,
        keypoints_mm,
        iou_soft,
        iou_hard,
        samples: options.samples,
        views: options.views,
    })
}

/// The colour of an error of `mm` on a scale saturating at `max_mm`: viridis (dark purple at
/// 0 through teal to yellow at `max_mm` and above).
pub fn error_colour(mm: f64, max_mm: f64) -> Vec3 {
    let t = if max_mm > 0.0 { (mm / max_mm).clamp(0.0, 1.0) } else { 1.0 };
    let c = colorous::VIRIDIS.eval_continuous(if t.is_finite() { t } else { 1.0 });
    Vec3::new(c.r as f32, c.g as f32, c.b as f32) / 255.0
}

/// `pred` coloured by each vertex's distance to `truth`'s surface ([`error_colour`], saturating
/// at `max_mm`), with the distances in mm kept as the per-vertex attributes `error_mm` (the
/// name says what it is) and `quality` (the PLY property name MeshLab and pymeshlab read as a
/// vertex's scalar quality, so the error is their colour scale and histogram too).
pub fn errors_mesh(pred: &Mesh, truth: &Mesh, max_mm: f64) -> Mesh {
    let e = vertex_errors(pred, truth);
    let mut out = pred.clone();
    out.colors = Some(e.iter().map(|&d| error_colour(d * 1e3, max_mm)).collect());
    let mm: Vec<f32> = e.iter().map(|d| (d * 1e3) as f32).collect();
    out.vertex_attributes.insert("quality".into(), Attribute::scalar(AttributeValues::F32(mm.clone())));
    out.vertex_attributes.insert("error_mm".into(), Attribute::scalar(AttributeValues::F32(mm)));
    out
}
