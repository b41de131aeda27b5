//! One synthetic scan ([`scan`]): the foot's surface meshed and cleaned, cut where the leg
//! ends, decimated to the face count, given its scanner's noise and holes, placed, with the
//! truth it was made from ([`ScanTruth`]).

use super::anatomy::Foot;
use super::*;
use crate::error::{Error, Result};
use crate::geometry::TriangleBvh;
use crate::mesh::Mesh;
use crate::remesh::{decimate, DecimateOptions};
use crate::slice::{cut::cut_below, Plane};
use glam::{DMat4, DVec3, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How many more faces than asked the fine pass aims at (the decimation's slack).
const OVERSHOOT: f64 = 1.6;

/// Where the leg is cut, and how hard.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Placement {
    /// Foot3D-like loose alignment: yaw N(0, 10°), pitch and roll N(0, 5°), ±50 mm.
    Loose,
    /// Any yaw, ±15° tilt, ±50 mm.
    Random,
    /// The canonical frame itself (identity placement).
    Canonical,
    /// Any orientation at all (a uniformly random rotation), ±50 mm: a scanner's own frame.
    Any,
}

/// How to make one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOptions {
    /// Faces of the output mesh (exact unless holes are cut).
    pub faces: usize,
    /// Texture side in pixels; `None` picks one from the face count (cells ≥ 8 px).
    pub texture_size: Option<u32>,
    /// Cut height range above the floor along the leg, metres.
    pub cut_height: (f64, f64),
    /// Largest extra tilt of the cut plane, degrees.
    pub cut_tilt_deg: f64,
    /// Scanner noise along the normal, σ range in metres.
    pub noise: (f64, f64),
    /// Largest number of small holes per scan.
    pub max_holes: usize,
    /// Rigid placement.
    pub placement: Placement,
    /// The scanner's convention: where the scan is open, closed or flat.
    pub scanner: Scanner,
    /// What else the file holds (a floor fragment, the other foot, a triangle soup).
    pub extras: Extras,
}

impl Default for ScanOptions {
    fn default() -> Self {
        ScanOptions {
            faces: DEFAULT_FACES,
            texture_size: None,
            cut_height: (0.11, 0.15),
            cut_tilt_deg: 10.0,
            noise: (0.00003, 0.0001),
            max_holes: 0,
            placement: Placement::Loose,
            scanner: Scanner::Shin,
            extras: Extras::default(),
        }
    }
}

impl ScanOptions {
    /// Checks the ranges: clear messages for impossible ones.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String, fix: &str| Err(Error::invalid_argument(m).with_fix(fix));
        if self.faces < 1000 || self.faces > 2_000_000 {
            return bad(
                format!("{} faces is outside 1,000–2,000,000", self.faces),
                "ask for --faces between 1000 and 2000000",
            );
        }
        if let Some(s) = self.texture_size {
            if !(16..=8192).contains(&s) {
                return bad(
                    format!("texture size {s} is outside 16–8192"),
                    "give --texture-size between 16 and 8192",
                );
            }
        }
        let (a, b) = self.cut_height;
        if !(a.is_finite() && b.is_finite() && 0.08 <= a && a <= b && b <= 0.25) {
            return bad(
                format!("the cut height range {a}–{b} m is impossible"),
                "give --cut-height LOW,HIGH within 0.08–0.25 m, LOW ≤ HIGH",
            );
        }
        if !(self.cut_tilt_deg.is_finite() && (0.0..=30.0).contains(&self.cut_tilt_deg)) {
            return bad(
                format!("the cut tilt {}° is outside 0–30°", self.cut_tilt_deg),
                "give --cut-tilt between 0 and 30 degrees",
            );
        }
        let (n0, n1) = self.noise;
        if !(n0.is_finite() && n1.is_finite() && 0.0 <= n0 && n0 <= n1 && n1 <= 0.002) {
            return bad(
                format!("the noise range {n0}–{n1} m is impossible"),
                "give --noise-mm LOW,HIGH within 0–2 mm, LOW ≤ HIGH",
            );
        }
        if self.max_holes > 20 {
            return bad(format!("{} holes is too many", self.max_holes), "give --holes 20 or fewer");
        }
        Ok(())
    }
}

/// A keypoint's ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointTruth {
    /// Position on the surface (scan coordinates, metres).
    pub xyz: [f64; 3],
    /// The nearest vertex of the output mesh.
    pub nearest_vertex: u32,
    /// Distance from the nearest vertex to `xyz`, metres.
    pub vertex_distance: f64,
    /// Distance from the anatomical (posed) landmark to the surface, metres.
    pub on_surface_error: f64,
    /// Position in the canonical frame (before the rigid placement), metres.
    pub canonical: [f64; 3],
}

/// A hole cut into the surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Centre (scan coordinates).
    pub centre: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
}

/// Everything known about one generated scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanTruth {
    /// Identity (shape) parameters.
    pub shape_params: Identity,
    /// The identity's dimensions measured on its rest-posture surface (see
    /// [`dimensions`]): what a measuring tool should find, where `shape_params` are the
    /// shape model's scales. Absent in annotations written before it was recorded.
    #[serde(default)]
    pub dimensions: Option<dimensions::Dimensions>,
    /// The same as a packed vector (see [`Identity::to_vector`]).
    pub shape_vector: Vec<f64>,
    /// Pose labels.
    pub pose_labels: Vec<String>,
    /// FIND's 8-entry pose code.
    pub pose_code: [f64; 8],
    /// Joint angles, degrees.
    pub joint_angles_deg: JointAngles,
    /// Texture parameters.
    pub texture_params: TextureParams,
    /// Keypoints, name → truth.
    pub keypoints: BTreeMap<String, KeypointTruth>,
    /// Canonical → scan 4×4 (row-major).
    pub rigid_transform: [[f64; 4]; 4],
    /// The shin cut plane in scan coordinates: point and unit normal (towards the leg).
    pub cut_plane: CutPlane,
    /// Holes.
    pub holes: Vec<Hole>,
    /// Noise along the normal: σ (metres) and the noise seed.
    pub noise: Noise,
    /// Grid spacing of the meshing, metres.
    pub grid_spacing: f64,
    /// Faces the meshing made before decimation to the target.
    pub meshed_faces: usize,
    /// The scan's seed.
    pub seed: u64,
    /// Generator version.
    pub generator_version: String,
    /// The scanner's convention (absent, and so `shin`, in annotations written before it
    /// was recorded).
    #[serde(default)]
    pub scanner: Scanner,
    /// What else the file holds.
    #[serde(default)]
    pub extras: Extras,
}

/// A plane as point and normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CutPlane {
    /// A point on the plane (on the leg axis).
    pub point: [f64; 3],
    /// Unit normal pointing up the leg, away from the foot.
    pub normal: [f64; 3],
    /// Height of `point` above the floor in the canonical frame, metres.
    pub height: f64,
    /// Tilt from the leg's rest cut normal, degrees.
    pub tilt_deg: f64,
}

/// Scanner noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Noise {
    /// σ along the normal, metres.
    pub sigma: f64,
    /// Seed of the noise field.
    pub seed: u32,
}

/// One generated scan: the mesh (UVs, texture, keypoints, `part` attribute) and its truth.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The mesh, in scan coordinates.
    pub mesh: Mesh,
    /// Ground truth.
    pub truth: ScanTruth,
    /// The mesh before the rigid placement (canonical frame), positions only.
    pub canonical_positions: Vec<Vec3>,
    /// Seconds spent in each stage (for benchmarks): coarse, fine meshing, decimation,
    /// noise and holes, texture, keypoints and placement.
    pub timings: Vec<(&'static str, f64)>,
}

impl Pose {
    /// The T-pose at the exact rest posture (all angles 0).
    pub fn t_pose() -> Pose {
        Pose { labels: vec!["T-Pose".into()], angles: JointAngles::default() }
    }

    /// Samples the joint angles for `labels`.
    pub fn sample(labels: Vec<String>, rng: &mut StdRng) -> Pose {
        let angles = pose::sample_angles(&labels, rng);
        Pose { labels, angles }
    }
}

/// The template's shin-cut normal in the canonical frame (the leg leans back and out).
pub fn rest_cut_normal() -> DVec3 {
    DVec3::new(-0.275, 0.154, 0.949).normalize()
}

/// The leg axis point at height `z` above the floor (canonical frame), metres.
pub(crate) fn leg_axis_point(length: f64, z: f64) -> DVec3 {
    let p0 = DVec3::new(0.165, 0.015, 0.20) * length;
    let d = DVec3::new(-0.02, 0.005, 0.2).normalize();
    p0 + d * ((z - p0.z) / d.z)
}

/// Meshes the foot on a grid of spacing `h`, cuts it open at `plane` (canonical; `None`
/// leaves the leg closed as the surface closes it) and keeps the largest piece.
fn mesh_foot(foot: &Foot, plane: Option<&Plane>, h: f32, lo: Vec3, hi: Vec3) -> Result<Mesh> {
    let lo = lo - Vec3::splat(3.0 * h);
    let hi = hi + Vec3::splat(3.0 * h);
    let n = ((hi - lo) / h).ceil();
    let grid = mesher::Grid { origin: lo, h, n: [n.x as usize + 1, n.y as usize + 1, n.z as usize + 1] };
    let values = mesher::sample(&grid, &|p| foot.sdf(p));
    let mesh = mesher::extract(&grid, &values);
    let mut m = match plane {
        Some(plane) => cut_below(&mesh, plane, (h as f64) * 0.02)?.mesh,
        None => mesh,
    };
    keep_largest(&mut m);
    Ok(m)
}

/// Removes the faces around vertices where more than one boundary passes (bow-ties that a
/// ragged hole rim can leave), until none is left: holes stay manifold openings.
fn remove_bowties(m: &mut Mesh) {
    for _ in 0..20 {
        let mut count: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        for f in &m.faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let mut boundary_edges = vec![0u32; m.positions.len()];
        for (&(a, b), &c) in &count {
            if c == 1 {
                boundary_edges[a as usize] += 1;
                boundary_edges[b as usize] += 1;
            }
        }
        let bad: Vec<bool> = boundary_edges.iter().map(|&c| c > 2).collect();
        if !bad.iter().any(|&b| b) {
            return;
        }
        let keep: Vec<bool> = m.faces.iter().map(|f| !f.iter().any(|&v| bad[v as usize])).collect();
        m.retain_faces(&keep);
    }
}

/// Splits the longest boundary edge at its midpoint: its face becomes two.
fn split_longest_boundary_edge(m: &mut Mesh) {
    let mut count: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    for f in &m.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut best: Option<(f32, usize, usize)> = None;
    for (fi, f) in m.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            if count[&(a.min(b), a.max(b))] == 1 {
                let len = (m.positions[a as usize] - m.positions[b as usize]).length();
                if best.is_none_or(|(l, _, _)| len > l) {
                    best = Some((len, fi, k));
                }
            }
        }
    }
    let Some((_, fi, k)) = best else { return };
    let f = m.faces[fi];
    let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
    let mid = (m.positions[a as usize] + m.positions[b as usize]) * 0.5;
    m.positions.push(mid);
    let v = (m.positions.len() - 1) as u32;
    m.faces[fi] = [a, v, c];
    m.faces.push([v, b, c]);
}

fn keep_largest(m: &mut Mesh) {
    let (labels, _) = crate::mesh::face_components(m);
    let keep: Vec<bool> = labels.iter().map(|&l| l == 0).collect();
    if keep.iter().any(|k| !k) {
        m.retain_faces(&keep);
    }
    m.remove_unreferenced_vertices();
}

/// The posed foot's bounding box (canonical frame), from its primitives' extents.
fn bounds(foot: &Foot, top_z: f32) -> (Vec3, Vec3) {
    let l = foot.length;
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for i in 0..8 {
        let c = Vec3::new(
            if i & 1 == 0 { -0.05 } else { 1.08 },
            if i & 2 == 0 { -0.24 } else { 0.24 },
            if i & 4 == 0 { -0.03 } else { 0.62 },
        ) * l;
        let p = foot.foot_tf.transform_point3(c);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    // The leg, up to the top.
    lo = lo.min(Vec3::new(-0.15 * l, -0.22 * l, 0.0));
    hi = hi.max(Vec3::new(0.45 * l, 0.25 * l, top_z));
    hi.z = hi.z.min(top_z);
    (lo, hi)
}

/// Makes one scan of `identity` with `texture` in `pose`, all randomness from `seed`.
pub fn scan(
    identity: &Identity,
    texture: &TextureParams,
    pose: &Pose,
    options: &ScanOptions,
    seed: u64,
) -> Result<Scan> {
    options.check()?;
    let mut timings = Vec::new();
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &'static str, timings: &mut Vec<(&'static str, f64)>| {
        timings.push((name, clock.elapsed().as_secs_f64()));
        clock = std::time::Instant::now();
    };
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5ca7_f007_d00d_0001);
    let l = identity.dims.foot_length;
    // Cut plane (canonical).
    let height = rng.random_range(options.cut_height.0..=options.cut_height.1);
    let tilt = rng.random_range(0.0..=options.cut_tilt_deg.max(0.0));
    let az = rng.random_range(0.0..std::f64::consts::TAU);
    let n0 = rest_cut_normal();
    let axis = DVec3::new(az.cos(), az.sin(), 0.0);
    // A retail scanner cuts across, parallel to its glass.
    let normal = match options.scanner {
        Scanner::FlatCut => DVec3::Z,
        _ => glam::DQuat::from_axis_angle(axis, tilt.to_radians()) * n0,
    };
    let tilt = if options.scanner == Scanner::FlatCut { 0.0 } else { tilt };
    let point = leg_axis_point(l, height);
    let plane = Plane::new(point, normal)?;
    // An open leg is closed a little above the cut, which opens it; a closed one at the
    // cut itself (flat for a retail scanner, rounded as a reconstruction closes it).
    let open_top = matches!(options.scanner, Scanner::Shin | Scanner::Standing);
    let top_pt = if open_top { point + normal * 0.006 } else { point }.as_vec3();
    let mut foot = Foot::new(identity, &pose.angles, (top_pt, normal.as_vec3()));
    if options.scanner == Scanner::StandingClosed {
        foot.top_rounding = 0.03;
    }
    if pose.angles.weight_bearing || options.scanner.weight_bearing() {
        let lowest =
            foot.sole_points().iter().map(|&(b, p)| foot.pose_point(b, p).z).fold(f32::INFINITY, f32::min);
        let flattening = if options.scanner.weight_bearing() { scanner::FLATTENING } else { 0.0025 };
        foot.floor = lowest + flattening;
    }
    let top_z = (point.z + 0.006 + 0.07) as f32;
    let (lo, hi) = bounds(&foot, top_z);
    // Spacing from a coarse pass: aim 30 % above the target, then decimate.
    let h0 = 0.004f32;
    let cut = open_top.then_some(&plane);
    let coarse = mesh_foot(&foot, cut, h0, lo, hi)?;
    let area = coarse.area();
    lap("coarse mesh", &mut timings);
    // Marching tetrahedra's faces per area scale as 1/h²: calibrate on the coarse pass.
    let density = coarse.faces.len() as f64 * (h0 as f64).powi(2) / area;
    let want = options.faces as f64 * OVERSHOOT;
    let mut h = ((density * area / want).sqrt() as f32).min(h0 * 1.5);
    let mut fine = mesh_foot(&foot, cut, h, lo, hi)?;
    while fine.faces.len() < options.faces {
        h *= 0.95 * (fine.faces.len() as f32 / want as f32).sqrt();
        fine = mesh_foot(&foot, cut, h, lo, hi)?;
    }
    lap("fine mesh", &mut timings);
    let fine_faces = fine.faces.len();
    let mut mesh = decimate(&fine, &DecimateOptions::with_target(options.faces))?.mesh;
    if mesh.faces.len() + 1 == options.faces {
        // The last collapse removed two faces: split the longest boundary edge (one face more).
        split_longest_boundary_edge(&mut mesh);
    }
    // Land exactly on the target (a last collapse may remove two faces).
    if mesh.faces.len() != options.faces {
        return Err(Error::new(
            crate::error::ErrorKind::Unreachable,
            format!("decimation reached {} faces, not {}", mesh.faces.len(), options.faces),
        )
        .with_fix("ask for a slightly different --faces"));
    }
    lap("decimate", &mut timings);
    // Parts and canonical normals.
    let normals = mesh.compute_vertex_normals();
    let parts: Vec<u8> = mesh.positions.iter().map(|&p| foot.sdf_parts(p).1).collect();
    // Scanner noise along the normal, spatially correlated (2 mm) plus a little white noise.
    let sigma = rng.random_range(options.noise.0..=options.noise.1);
    let noise_seed: u32 = rng.random();
    for (i, p) in mesh.positions.iter_mut().enumerate() {
        let corr = sdf::value_noise(*p / 0.002, noise_seed) * 1.6;
        let white = sdf::value_noise(*p / 0.0003, noise_seed ^ 0xabcd) * 0.3;
        *p += normals[i] * (sigma as f32 * (corr + white));
    }
    // Holes.
    let mut holes_canon = Vec::new();
    let n_holes = if options.max_holes > 0 { rng.random_range(0..=options.max_holes) } else { 0 };
    for _ in 0..n_holes {
        let v = rng.random_range(0..mesh.positions.len());
        let r = rng.random_range(0.001..0.005f64);
        holes_canon.push((mesh.positions[v], r));
    }
    if !holes_canon.is_empty() {
        let keep: Vec<bool> = (0..mesh.faces.len())
            .map(|f| {
                let c = mesh.triangle(f).iter().sum::<Vec3>() / 3.0;
                holes_canon.iter().all(|(h, r)| (c - *h).length() > *r as f32)
            })
            .collect();
        mesh.retain_faces(&keep);
        remove_bowties(&mut mesh);
        keep_largest(&mut mesh);
    }
    if options.scanner.open_sole() {
        scanner::open_sole(&mut mesh, foot.floor);
        remove_bowties(&mut mesh);
        keep_largest(&mut mesh);
    }
    lap("parts, noise, holes", &mut timings);
    // Texture.
    let parts: Vec<u8> = if mesh.positions.len() == parts.len() {
        parts
    } else {
        mesh.positions.iter().map(|&p| foot.sdf_parts(p).1).collect()
    };
    let normals = mesh.compute_vertex_normals();
    let albedo = texture::vertex_albedo(texture, &mesh.positions, &normals, &parts, l as f32);
    let size = options.texture_size.unwrap_or_else(|| texture::texture_size_for(mesh.faces.len()));
    texture::bake(&mut mesh, &albedo, size, texture.noise_seed ^ (seed as u32), "texture.png");
    mesh.vertex_attributes
        .insert("part".into(), crate::mesh::Attribute::scalar(crate::mesh::AttributeValues::U8(parts)));
    lap("texture", &mut timings);
    // Keypoints on the canonical mesh.
    let bvh = TriangleBvh::new(&mesh);
    let mut kps = BTreeMap::new();
    let mut kp_canon = BTreeMap::new();
    for lm in foot.landmarks(identity) {
        let posed = foot.pose_point(lm.bone, lm.rest);
        let hit = bvh.closest_point(posed).ok_or_else(|| Error::invalid_data("empty mesh"))?;
        let face = mesh.faces[hit.face as usize];
        let (mut best, mut bd) = (face[0], f32::INFINITY);
        for v in face {
            let d = (mesh.positions[v as usize] - hit.point).length();
            if d < bd {
                bd = d;
                best = v;
            }
        }
        kp_canon.insert(lm.name.to_string(), (hit.point, best, bd, hit.distance_sq.sqrt()));
    }
    // What else the file holds, added after the keypoints were found on the foot alone.
    if options.extras.floor_fragment {
        let floor = if foot.floor.is_finite() { foot.floor } else { 0.0 };
        let lowest = mesh.positions.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
        scanner::add_floor_fragment(&mut mesh, floor.min(lowest));
    }
    if options.extras.both_feet {
        scanner::add_mirrored_foot(&mut mesh, 0.04);
    }
    let canonical_positions = mesh.positions.clone();
    // Rigid placement.
    let m = placement(&mut rng, options.placement);
    let mf = m.as_mat4();
    for p in mesh.positions.iter_mut() {
        *p = mf.transform_point3(*p);
    }
    for (name, (p, v, vd, err)) in kp_canon {
        if KEYPOINT_LABELS.contains(&name.as_str()) {
            mesh.keypoints.insert(name.clone(), v);
        }
        kps.insert(
            name,
            KeypointTruth {
                xyz: m.transform_point3(p.as_dvec3()).to_array(),
                nearest_vertex: v,
                vertex_distance: vd as f64,
                on_surface_error: err as f64,
                canonical: p.as_dvec3().to_array(),
            },
        );
    }
    let code = pose_code(&pose.labels).ok_or_else(|| {
        Error::invalid_argument(format!("unknown pose label in {:?}", pose.labels))
            .with_fix("use Foot3D's words: T-Pose, Dorsiflex, Plantarflex, … (optionally 'Strong ')")
    })?;
    let holes = holes_canon
        .iter()
        .map(|(c, r)| Hole { centre: m.transform_point3(c.as_dvec3()).to_array(), radius: *r })
        .collect();
    let truth = ScanTruth {
        shape_vector: identity.to_vector(),
        shape_params: identity.clone(),
        dimensions: Some(dimensions::rest_dimensions(identity)),
        pose_labels: pose.labels.clone(),
        pose_code: code,
        joint_angles_deg: pose.angles.clone(),
        texture_params: texture.clone(),
        keypoints: kps,
        rigid_transform: rows(&m),
        cut_plane: CutPlane {
            point: m.transform_point3(point).to_array(),
            normal: m.transform_vector3(normal).normalize().to_array(),
            height,
            tilt_deg: tilt,
        },
        holes,
        noise: Noise { sigma, seed: noise_seed },
        grid_spacing: h as f64,
        meshed_faces: fine_faces,
        seed,
        generator_version: VERSION.into(),
        scanner: options.scanner,
        extras: options.extras,
    };
    let mut truth = truth;
    let mut canonical_positions = canonical_positions;
    if options.extras.soup {
        let (first, old) = scanner::to_soup(&mut mesh);
        for k in truth.keypoints.values_mut() {
            k.nearest_vertex = first[k.nearest_vertex as usize];
        }
        canonical_positions = old.iter().map(|&v| canonical_positions[v as usize]).collect();
    }
    lap("keypoints, placement", &mut timings);
    Ok(Scan { mesh, truth, canonical_positions, timings })
}

fn rows(m: &DMat4) -> [[f64; 4]; 4] {
    let c = m.to_cols_array_2d();
    let mut r = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            r[i][j] = c[j][i];
        }
    }
    r
}

fn placement(rng: &mut StdRng, mode: Placement) -> DMat4 {
    use identity::std_normal;
    let (yaw, pitch, roll) = match mode {
        Placement::Canonical => return DMat4::IDENTITY,
        Placement::Loose => (
            10f64.to_radians() * std_normal(rng),
            5f64.to_radians() * std_normal(rng),
            5f64.to_radians() * std_normal(rng),
        ),
        Placement::Random => (
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            rng.random_range(-15f64..15.0).to_radians(),
            rng.random_range(-15f64..15.0).to_radians(),
        ),
        Placement::Any => {
            // A uniformly random rotation: a random unit quaternion (Shoemake's method).
            let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
            let tau = std::f64::consts::TAU;
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let q = glam::DQuat::from_xyzw(
                a * (tau * u2).sin(),
                a * (tau * u2).cos(),
                b * (tau * u3).sin(),
                b * (tau * u3).cos(),
            );
            let t = DVec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            return DMat4::from_rotation_translation(q.normalize(), t);
        }
    };
    let t = DVec3::new(
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
    );
    DMat4::from_translation(t) * DMat4::from_euler(glam::EulerRot::ZYX, yaw, pitch, roll)
}
