//! Cameras from a COLMAP text model (`cameras.txt` + `images.txt`), the structure-from-motion
//! tool most photo sets of feet go through, as our [`Camera`]s.
//!
//! COLMAP's image `i` has a world-to-camera rotation `R` (the unit quaternion
//! `QW QX QY QZ`) and translation `t`: a world point `X` is `x = R X + t` in the camera
//! frame (x right, y down, z forward) and projects to pixel `(fx·x/z + cx, fy·y/z + cy)`,
//! pixel centres at half-integers. Our camera frame has x left and y up with the same z
//! (see [`super::camera`]), so: `eye = −Rᵀ t`, `at = eye + Rᵀ ẑ`, `up = −Rᵀ ŷ`,
//! `fov_y = 2 atan(H / 2fy)`, `principal = (cx, cy)`.
//!
//! Only undistorted pinhole models are taken (`SIMPLE_PINHOLE`, `PINHOLE`, and the radial
//! models with every distortion coefficient exactly 0); a distorting model is refused with
//! the fix (`colmap image_undistorter` writes PINHOLE cameras and undistorted images).
//! Pixels must be square to 1 % (our cameras have one focal length). A reconstruction's
//! world scale is arbitrary: it is fixed by a factor or by a known distance between two
//! camera centres ([`Scale`]).

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DMat3, DQuat, DVec3};

use super::camera::Camera;
use crate::error::{Error, Result};

/// How COLMAP's units become metres.
#[derive(Debug, Clone, PartialEq)]
pub enum Scale {
    /// Multiply every world coordinate by this.
    Factor(f64),
    /// The centres of the two named images are this many metres apart.
    Distance(String, String, f64),
}

impl Scale {
    /// The scale from find-fit colmap's flags: a factor (`--scale`), or a known distance
    /// `NAME_A,NAME_B,METRES` (`--distance`; the names may hold commas, the last two
    /// commas part them). One of the two must be given.
    pub fn from_flags(factor: Option<f64>, distance: Option<&str>) -> Result<Scale> {
        match (factor, distance) {
            (Some(f), _) if f.is_finite() && f > 0.0 => Ok(Scale::Factor(f)),
            (Some(f), _) => Err(Error::usage(format!("--scale must be a positive factor, not {f}"))),
            (None, Some(spec)) => {
                let parts: Vec<&str> = spec.rsplitn(3, ',').collect();
                let metres = parts.first().and_then(|m| m.trim().parse::<f64>().ok());
                match (parts.len(), metres) {
                    (3, Some(m)) if m > 0.0 && m.is_finite() => {
                        Ok(Scale::Distance(parts[2].to_string(), parts[1].to_string(), m))
                    }
                    _ => Err(Error::usage(format!("--distance takes NAME_A,NAME_B,METRES, not '{spec}'"))),
                }
            }
            (None, None) => Err(Error::usage(
                "say how COLMAP's units become metres: --scale FACTOR, or --distance NAME_A,NAME_B,METRES",
            )),
        }
    }
}

/// How to read a COLMAP model.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapOptions {
    /// The world scale.
    pub scale: Scale,
    /// Resize every camera to this image width (the height in proportion, rounded), e.g.
    /// to fit at 512 pixels from 4000-pixel photos.
    pub width: Option<u32>,
    /// Near and far clipping distances, metres.
    pub znear: f64,
    /// Far clipping distance, metres.
    pub zfar: f64,
}

impl Default for ColmapOptions {
    fn default() -> Self {
        ColmapOptions { scale: Scale::Factor(1.0), width: None, znear: 0.02, zfar: 100.0 }
    }
}

/// One registered image: its name in `images.txt`, its COLMAP id, its size as COLMAP saw
/// it, and our camera.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapImage {
    /// `IMAGE_ID`.
    pub id: u32,
    /// `NAME` (a path relative to COLMAP's image folder).
    pub name: String,
    /// The image size in the model (before any resizing).
    pub size: (u32, u32),
    /// The camera, in metres (and resized when asked).
    pub camera: Camera,
}

/// An intrinsic camera of `cameras.txt`.
#[derive(Debug, Clone, PartialEq)]
struct Intrinsics {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

const UNDISTORT: &str =
    "undistort the images first: `colmap image_undistorter --output_type COLMAP` writes PINHOLE cameras and undistorted images";

/// Parses `cameras.txt` (`CAMERA_ID MODEL WIDTH HEIGHT PARAMS…`, `#` comments).
fn parse_cameras(text: &str, path: &Path) -> Result<BTreeMap<u32, Intrinsics>> {
    let mut out = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = |e: Error| e.at(format!("line {}", n + 1)).with_path(path);
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 4 {
            return Err(at(Error::parse("a camera line needs CAMERA_ID MODEL WIDTH HEIGHT PARAMS…")));
        }
        let id: u32 =
            f[0].parse().map_err(|_| at(Error::parse(format!("camera id '{}' is not a number", f[0]))))?;
        let dim = |s: &str| -> Result<u32> {
            s.parse::<u32>()
                .ok()
                .filter(|&v| (1..=65536).contains(&v))
                .ok_or_else(|| at(Error::parse(format!("image size '{s}' is not a positive whole number"))))
        };
        let (width, height) = (dim(f[2])?, dim(f[3])?);
        let p: Vec<f64> = f[4..]
            .iter()
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| at(Error::parse("a camera parameter is not a finite number")))?;
        let model = f[1];
        let need = |k: usize| -> Result<()> {
            if p.len() == k {
                Ok(())
            } else {
                Err(at(Error::parse(format!("a {model} camera has {k} parameters, this one {}", p.len()))))
            }
        };
        let undistorted = |coeffs: &[f64]| -> Result<()> {
            if coeffs.iter().all(|&k| k == 0.0) {
                Ok(())
            } else {
                Err(at(Error::invalid_data(format!(
                    "camera {id} is a {model} camera with lens distortion {coeffs:?}: only undistorted pinhole cameras are taken"
                ))
                .with_fix(UNDISTORT)))
            }
        };
        let (fx, fy, cx, cy) = match model {
            "SIMPLE_PINHOLE" => {
                need(3)?;
                (p[0], p[0], p[1], p[2])
            }
            "PINHOLE" => {
                need(4)?;
                (p[0], p[1], p[2], p[3])
            }
            "SIMPLE_RADIAL" => {
                need(4)?;
                undistorted(&p[3..])?;
                (p[0], p[0], p[1], p[2])
            }
            "RADIAL" => {
                need(5)?;
                undistorted(&p[3..])?;
                (p[0], p[0], p[1], p[2])
            }
            "OPENCV"
            | "FULL_OPENCV"
            | "OPENCV_FISHEYE"
            | "FOV"
            | "SIMPLE_RADIAL_FISHEYE"
            | "RADIAL_FISHEYE"
            | "THIN_PRISM_FISHEYE" => {
                return Err(at(Error::invalid_data(format!(
                    "camera {id} is a {model} camera: only undistorted pinhole cameras are taken"
                ))
                .with_fix(UNDISTORT)))
            }
            _ => {
                return Err(at(Error::parse(format!("unknown camera model '{model}'")).with_fix(
                    "give a COLMAP text model (cameras.txt with SIMPLE_PINHOLE or PINHOLE cameras)",
                )))
            }
        };
        if !(fx > 0.0 && fy > 0.0) {
            return Err(at(Error::invalid_data(format!(
                "camera {id} has a focal length that is not positive"
            ))));
        }
        if out.insert(id, Intrinsics { width, height, fx, fy, cx, cy }).is_some() {
            return Err(at(Error::invalid_data(format!("camera {id} is given twice"))));
        }
    }
    if out.is_empty() {
        return Err(Error::invalid_data("no cameras").with_path(path).with_fix("give COLMAP's cameras.txt"));
    }
    Ok(out)
}

/// An image's pose: (id, name, camera id, R, t).
type Pose = (u32, String, u32, DMat3, DVec3);

/// Parses `images.txt`: per image a line `IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME` and
/// a line of 2D points (skipped; it may be empty). `#` comments.
fn parse_images(text: &str, path: &Path) -> Result<Vec<Pose>> {
    let mut out = Vec::new();
    // The line each IMAGE_ID and NAME was first given on: a repeated one is refused (16,000
    // copies of one image had been taken as 16,000 cameras).
    let mut ids = std::collections::HashMap::new();
    let mut names = std::collections::HashMap::new();
    let mut lines = text.lines().enumerate();
    while let Some((n, line)) = lines.next() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = |e: Error| e.at(format!("line {}", n + 1)).with_path(path);
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 10 {
            return Err(at(Error::parse("an image line needs IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME")));
        }
        let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
        let id: u32 =
            f[0].parse().map_err(|_| at(Error::parse(format!("image id '{}' is not a number", f[0]))))?;
        let v: Vec<f64> = f[1..8]
            .iter()
            .map(|s| num(s))
            .collect::<Option<_>>()
            .ok_or_else(|| at(Error::parse("a pose value is not a finite number")))?;
        let camera: u32 =
            f[8].parse().map_err(|_| at(Error::parse(format!("camera id '{}' is not a number", f[8]))))?;
        let name = f[9..].join(" ");
        // A name from the file: it is looked up in the masks' and photos' folders, so it
        // must stay inside them (COLMAP names images by their path below its image folder).
        crate::io::names::check(&name, crate::io::names::Name::Relative, "the image NAME").map_err(at)?;
        let q = DQuat::from_xyzw(v[1], v[2], v[3], v[0]);
        let len = q.length();
        if !(len > 0.5 && len < 2.0) {
            return Err(at(Error::invalid_data(format!("image {id}'s quaternion has length {len}, not 1"))));
        }
        if let Some(first) = ids.insert(id, n + 1) {
            return Err(at(Error::invalid_data(format!(
                "image id {id} is given twice (first on line {first})"
            ))));
        }
        if let Some(first) = names.insert(name.clone(), n + 1) {
            return Err(at(Error::invalid_data(format!(
                "image {name} is given twice (first on line {first})"
            ))));
        }
        out.push((id, name, camera, DMat3::from_quat(q.normalize()), DVec3::new(v[4], v[5], v[6])));
        lines.next(); // its 2D points
    }
    if out.is_empty() {
        return Err(Error::invalid_data("no registered images").with_path(path));
    }
    Ok(out)
}

/// Reads `dir/cameras.txt` and `dir/images.txt` (a COLMAP text model: `colmap
/// model_converter --output_type TXT` writes one from a binary model) into one camera per
/// registered image, sorted by image name.
pub fn read_colmap(dir: &Path, options: &ColmapOptions) -> Result<Vec<ColmapImage>> {
    let read = |name: &str| -> Result<(String, std::path::PathBuf)> {
        let p = dir.join(name);
        let text = std::fs::read_to_string(&p).map_err(|e| {
            Error::io(e).with_path(&p).with_fix(
                "give the folder of a COLMAP text model (cameras.txt, images.txt; `colmap model_converter --output_type TXT` makes one)",
            )
        })?;
        Ok((text, p))
    };
    let (ct, cp) = read("cameras.txt")?;
    let (it, ip) = read("images.txt")?;
    let intrinsics = parse_cameras(&ct, &cp)?;
    let poses = parse_images(&it, &ip)?;
    let centre = |r: &DMat3, t: DVec3| -(r.transpose() * t);
    let factor = match &options.scale {
        Scale::Factor(f) => *f,
        Scale::Distance(a, b, metres) => {
            let find = |name: &str| {
                poses.iter().find(|p| p.1 == *name).ok_or_else(|| {
                    Error::invalid_argument(format!("no image '{name}' in the model"))
                        .with_path(&ip)
                        .with_fix(format!(
                            "name two images of images.txt (e.g. {})",
                            poses.iter().take(3).map(|p| p.1.as_str()).collect::<Vec<_>>().join(", ")
                        ))
                })
            };
            let (pa, pb) = (find(a)?, find(b)?);
            let d = centre(&pa.3, pa.4).distance(centre(&pb.3, pb.4));
            if !(d > 0.0) {
                return Err(Error::invalid_argument(format!(
                    "images '{a}' and '{b}' were taken from one place"
                ))
                .with_fix("name two images taken from different places"));
            }
            metres / d
        }
    };
    if !(factor > 0.0 && factor.is_finite()) {
        return Err(Error::invalid_argument(format!("the scale must be a positive number, not {factor}")));
    }
    let mut out = Vec::with_capacity(poses.len());
    for (id, name, cam, r, t) in poses {
        let k = intrinsics.get(&cam).ok_or_else(|| {
            Error::invalid_data(format!(
                "image {id} ({name}) uses camera {cam}, which cameras.txt does not have"
            ))
            .with_path(&ip)
        })?;
        let (mut w, mut h, mut fx, mut fy, mut cx, mut cy) = (k.width, k.height, k.fx, k.fy, k.cx, k.cy);
        if let Some(nw) = options.width {
            if nw == 0 {
                return Err(Error::invalid_argument("the image width must be at least 1"));
            }
            let nh = ((h as f64 * nw as f64 / w as f64).round() as u32).max(1);
            let (sx, sy) = (nw as f64 / w as f64, nh as f64 / h as f64);
            (fx, cx, fy, cy) = (fx * sx, cx * sx, fy * sy, cy * sy);
            (w, h) = (nw, nh);
        }
        if (fx / fy - 1.0).abs() > 0.01 {
            return Err(Error::invalid_data(format!(
                "image {id} ({name}): the focal lengths {fx:.2} and {fy:.2} px differ by more than 1 % (non-square pixels)"
            ))
            .with_path(&cp)
            .with_fix("give cameras with one focal length (SIMPLE_PINHOLE, or PINHOLE with fx ≈ fy)"));
        }
        let f = 0.5 * (fx + fy);
        let rt = r.transpose();
        let eye = centre(&r, t) * factor;
        let camera = Camera {
            width: w,
            height: h,
            fov_y_deg: (2.0 * (h as f64 / (2.0 * f)).atan()).to_degrees(),
            eye: eye.to_array(),
            at: (eye + rt * DVec3::Z).to_array(),
            up: (-(rt * DVec3::Y)).to_array(),
            znear: options.znear,
            zfar: options.zfar,
            principal: Some([cx, cy]),
        };
        camera.view().map_err(|e| e.at(format!("image {id} ({name})")).with_path(&ip))?;
        out.push(ColmapImage { id, name, size: (k.width, k.height), camera });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// The COLMAP text model of cameras (one PINHOLE camera and one image per camera, named
/// `names`): the inverse of [`read_colmap`] at scale 1, for tests and for handing our views
/// to COLMAP-reading tools. Returns `(cameras.txt, images.txt)`.
pub fn to_colmap(cameras: &[Camera], names: &[String]) -> Result<(String, String)> {
    let mut ct = String::from(
        "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n",
    );
    let mut it = String::from("# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n");
    for (i, (c, name)) in cameras.iter().zip(names).enumerate() {
        let v = c.view()?;
        let f = v.focal * c.height as f64 / 2.0;
        ct.push_str(&format!(
            "{} PINHOLE {} {} {f:.17} {f:.17} {:.17} {:.17}\n",
            i + 1,
            c.width,
            c.height,
            v.cx,
            v.cy
        ));
        // Rows of R: the camera's x right (−our x), y down (−our y), z forward.
        let r = DMat3::from_cols(-v.x, -v.y, v.z).transpose();
        let q = DQuat::from_mat3(&r);
        let t = -(r * v.eye);
        it.push_str(&format!(
            "{} {:.17} {:.17} {:.17} {:.17} {:.17} {:.17} {:.17} {} {name}\n\n",
            i + 1,
            q.w,
            q.x,
            q.y,
            q.z,
            t.x,
            t.y,
            t.z,
            i + 1
        ));
    }
    Ok((ct, it))
}

/// The file beside image `name` in `dir`: COLMAP's mask convention `dir/NAME.png` first,
/// then `dir/NAME` with its extension replaced by `.png`, then `dir/NAME` itself.
pub fn file_for(dir: &Path, name: &str) -> Result<std::path::PathBuf> {
    use crate::io::names::{join, Name};
    let plain = join(dir, name, Name::Relative, "the image NAME")?;
    let candidates = [
        join(dir, &format!("{name}.png"), Name::Relative, "the image NAME")?,
        plain.with_extension("png"),
        plain,
    ];
    for c in &candidates {
        if c.is_file() {
            return Ok(c.clone());
        }
    }
    Err(Error::invalid_argument(format!("no file for image '{name}'")).with_path(dir).with_fix(format!(
        "give {} or {}",
        candidates[0].display(),
        candidates[1].display()
    )))
}

/// An image file at `camera`'s size: as it is when it has that size, resized (a triangle
/// filter) when it has the model's size `size`; anything else is an error naming both.
fn at_camera_size(file: &Path, size: (u32, u32), camera: &Camera) -> Result<image::DynamicImage> {
    let img =
        image::open(file).map_err(|e| Error::parse(format!("cannot read the image: {e}")).with_path(file))?;
    let (w, h) = (camera.width, camera.height);
    if (img.width(), img.height()) == (w, h) {
        Ok(img)
    } else if (img.width(), img.height()) == size {
        Ok(img.resize_exact(w, h, image::imageops::FilterType::Triangle))
    } else {
        Err(Error::invalid_data(format!(
            "the image is {}×{}; its camera is {w}×{h} (the model's image {}×{})",
            img.width(),
            img.height(),
            size.0,
            size.1
        ))
        .with_path(file)
        .with_fix("give it at the model's size or at the camera's"))
    }
}

/// The mask of `image` from `file` at its camera's size: 255 where the foreground is (alpha
/// above 127 for an image with alpha, else grey above 127), 0 elsewhere, row-major.
pub fn mask_for(image: &ColmapImage, file: &Path) -> Result<Vec<u8>> {
    let img = at_camera_size(file, image.size, &image.camera)?;
    let fg = |v: u8| if v > 127 { 255 } else { 0 };
    Ok(if img.color().has_alpha() {
        img.to_rgba8().pixels().map(|p| fg(p.0[3])).collect()
    } else {
        img.to_luma8().pixels().map(|p| fg(p.0[0])).collect()
    })
}

/// The RGB photo of `image` from `file` at its camera's size, row-major RGB bytes.
pub fn rgb_for(image: &ColmapImage, file: &Path) -> Result<Vec<u8>> {
    Ok(at_camera_size(file, image.size, &image.camera)?.to_rgb8().into_raw())
}

/// An image-fit target read from a COLMAP model: its cameras, their image names, and the
/// masks and photos resized to the cameras (either may be empty), everything in memory
/// before a file is written.
#[derive(Debug, Clone)]
pub struct ColmapTarget {
    /// The images, in the model's order.
    pub images: Vec<ColmapImage>,
    /// One 8-bit mask per image (empty without a masks folder).
    pub masks: Vec<Vec<u8>>,
    /// One RGB photo per image (empty without an images folder).
    pub photos: Vec<Vec<u8>>,
}

impl ColmapTarget {
    /// Reads the model in `dir` and, when given, each image's mask from `masks` and photo
    /// from `images` (found by [`file_for`]). Fails on a mask with no foreground, naming it.
    pub fn read(
        dir: &Path,
        options: &ColmapOptions,
        masks: Option<&Path>,
        images: Option<&Path>,
    ) -> Result<Self> {
        let list = read_colmap(dir, options)?;
        let mut mask_list = Vec::new();
        if let Some(d) = masks {
            for im in &list {
                let file = file_for(d, &im.name)?;
                let m = mask_for(im, &file)?;
                if !m.iter().any(|&v| v > 0) {
                    return Err(Error::invalid_data(format!("the mask of {} is empty", im.name))
                        .with_path(&file)
                        .with_fix("leave the image out of the model, or give its mask"));
                }
                mask_list.push(m);
            }
        }
        let mut photos = Vec::new();
        if let Some(d) = images {
            for im in &list {
                photos.push(rgb_for(im, &file_for(d, &im.name)?)?);
            }
        }
        Ok(ColmapTarget { images: list, masks: mask_list, photos })
    }

    /// The cameras, in the images' order.
    pub fn cameras(&self) -> Vec<Camera> {
        self.images.iter().map(|i| i.camera.clone()).collect()
    }

    /// Stages the target folder's files in `outputs`: `cams.json`, `names.txt` (one image
    /// name a line) and, when read, `masks/NNN.png` and `rgb/NNN.png` (the folders are
    /// created here; the files appear when `outputs` is committed).
    pub fn stage(&self, dir: &Path, outputs: &mut crate::io::Outputs) -> Result<()> {
        let names: String = self.images.iter().map(|i| format!("{}\n", i.name)).collect();
        for (name, body) in
            [("cams.json", super::camera::cameras_to_json(&self.cameras())), ("names.txt", names)]
        {
            let path = dir.join(name);
            outputs
                .stage(&path, |tmp| std::fs::write(tmp, &body).map_err(|e| Error::io(e).with_path(&path)))?;
        }
        for (sub, list, channels) in [("masks", &self.masks, 1usize), ("rgb", &self.photos, 3)] {
            if list.is_empty() {
                continue;
            }
            let d = dir.join(sub);
            std::fs::create_dir_all(&d).map_err(|e| Error::io(e).with_path(&d))?;
            for (k, (px, im)) in list.iter().zip(&self.images).enumerate() {
                let (w, h) = (im.camera.width as usize, im.camera.height as usize);
                outputs.stage(&d.join(format!("{k:03}.png")), |tmp| {
                    super::png::write_png8(tmp, w, h, channels, px)
                })?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, cameras: &str, images: &str) {
        std::fs::write(dir.join("cameras.txt"), cameras).unwrap();
        std::fs::write(dir.join("images.txt"), images).unwrap();
    }

    fn views() -> Vec<Camera> {
        let mut cams = super::super::camera::random_views(5, 96, 0.3, DVec3::new(0.1, 0.0, 0.05), 11);
        for (k, c) in cams.iter_mut().enumerate() {
            c.width = 120 + 8 * k as u32;
            c.principal =
                Some([c.width as f64 / 2.0 + 3.25 * k as f64 - 4.0, c.height as f64 / 2.0 - 2.5 * k as f64]);
            c.fov_y_deg = 40.0 + 5.0 * k as f64;
        }
        cams
    }

    /// COLMAP's projection from the file's numbers alone: `x = R X + t`, pixel
    /// `(fx x/z + cx, fy y/z + cy)`.
    fn colmap_pixel(cameras: &str, images: &str, k: usize, x: DVec3) -> (f64, f64) {
        let cam: Vec<f64> = cameras
            .lines()
            .filter(|l| !l.starts_with('#'))
            .nth(k)
            .unwrap()
            .split_whitespace()
            .skip(4)
            .map(|v| v.parse().unwrap())
            .collect();
        let img: Vec<f64> = images
            .lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty())
            .nth(k)
            .unwrap()
            .split_whitespace()
            .skip(1)
            .take(7)
            .map(|v| v.parse().unwrap())
            .collect();
        let r = DMat3::from_quat(DQuat::from_xyzw(img[1], img[2], img[3], img[0]).normalize());
        let p = r * x + DVec3::new(img[4], img[5], img[6]);
        (cam[0] * p.x / p.z + cam[2], cam[1] * p.y / p.z + cam[3])
    }

    /// Our cameras written as a COLMAP model and read back are the same cameras (eye,
    /// direction, up, field of view, principal point), and every point projects to the
    /// pixel COLMAP's own formula gives from the file's numbers (to 1e-6 px), off-centre
    /// principal points included.
    #[test]
    fn a_model_round_trips_and_projects_as_colmap_does() {
        let dir = tempfile::tempdir().unwrap();
        let cams = views();
        let names: Vec<String> = (0..cams.len()).map(|k| format!("IMG_{k:04}.JPG")).collect();
        let (ct, it) = to_colmap(&cams, &names).unwrap();
        write(dir.path(), &ct, &it);
        let got = read_colmap(dir.path(), &ColmapOptions::default()).unwrap();
        assert_eq!(got.len(), cams.len());
        for (k, (g, c)) in got.iter().zip(&cams).enumerate() {
            assert_eq!(g.name, names[k]);
            let (a, b) = (g.camera.view().unwrap(), c.view().unwrap());
            for (u, v) in [(a.eye, b.eye), (a.x, b.x), (a.y, b.y), (a.z, b.z)] {
                assert!(u.distance(v) < 1e-9, "camera {k}: {u} vs {v}");
            }
            assert!(
                (a.focal - b.focal).abs() < 1e-9 && (a.cx - b.cx).abs() < 1e-9 && (a.cy - b.cy).abs() < 1e-9
            );
            for i in 0..20 {
                let x = DVec3::new(0.1 + 0.01 * i as f64, 0.02 * (i % 3) as f64 - 0.02, 0.003 * i as f64);
                let ours = a.ndc_to_pixel(a.ndc(a.to_view(x)));
                let (u, v) = colmap_pixel(&ct, &it, k, x);
                assert!(
                    (ours.x - u).abs() < 1e-6 && (ours.y - v).abs() < 1e-6,
                    "camera {k}: {ours} vs ({u}, {v})"
                );
            }
        }
    }

    /// A known distance fixes the scale; `width` resizes the cameras (the field of view
    /// kept, the principal point scaled).
    #[test]
    fn scale_from_a_distance_and_resizing() {
        let dir = tempfile::tempdir().unwrap();
        let mut cams = views();
        for c in &mut cams {
            c.eye = (DVec3::from(c.eye) * 3.0).to_array();
            c.at = (DVec3::from(c.at) * 3.0).to_array();
        }
        let names: Vec<String> = (0..cams.len()).map(|k| format!("photo {k}.jpg")).collect();
        let (ct, it) = to_colmap(&cams, &names).unwrap();
        write(dir.path(), &ct, &it);
        let d = DVec3::from(cams[0].eye).distance(DVec3::from(cams[3].eye)) / 3.0;
        let options = ColmapOptions {
            scale: Scale::Distance(names[0].clone(), names[3].clone(), d),
            width: Some(60),
            ..ColmapOptions::default()
        };
        let got = read_colmap(dir.path(), &options).unwrap();
        for (g, c) in got.iter().zip(&cams) {
            assert!(DVec3::from(g.camera.eye).distance(DVec3::from(c.eye) / 3.0) < 1e-9);
            assert_eq!(g.camera.width, 60);
            assert_eq!(g.camera.height, (c.height as f64 * 60.0 / c.width as f64).round() as u32);
            let p = g.camera.principal.unwrap();
            assert!((p[0] - c.principal.unwrap()[0] * 60.0 / c.width as f64).abs() < 1e-9);
            // The height is rounded, so the two axes scale by slightly different factors.
            assert!(
                (g.camera.fov_y_deg - c.fov_y_deg).abs() < 0.5,
                "{} vs {}",
                g.camera.fov_y_deg,
                c.fov_y_deg
            );
        }
        let bad = ColmapOptions {
            scale: Scale::Distance("nope.jpg".into(), names[1].clone(), 1.0),
            ..ColmapOptions::default()
        };
        let e = read_colmap(dir.path(), &bad).unwrap_err().to_string();
        assert!(e.contains("nope.jpg") && e.contains("photo 0.jpg"), "{e}");
    }

    /// What is refused, each with its line and fix: lens distortion (the undistorter named),
    /// a fisheye model, an unknown model, a wrong parameter count, non-square pixels, a
    /// missing camera, a bad quaternion, an image NAME outside its folder, missing files; a
    /// radial model with zero distortion and images with empty point lines are taken.
    #[test]
    fn bad_models_are_refused_with_the_fix() {
        let dir = tempfile::tempdir().unwrap();
        let img = "# c\n1 1 0 0 0 0 0 0.5 1 a.jpg\n\n2 0.7071068 0.7071068 0 0 0 0 0.5 1 b.jpg\n1.0 2.0 -1\n";
        let case = |cameras: &str, images: &str| {
            write(dir.path(), cameras, images);
            read_colmap(dir.path(), &ColmapOptions::default()).map(|v| v.len()).map_err(|e| e.to_string())
        };
        assert_eq!(case("1 SIMPLE_RADIAL 100 80 90 50 40 0\n", img), Ok(2));
        assert_eq!(case("1 PINHOLE 100 80 90 90.5 50 40\n", img), Ok(2));
        for (cameras, images, want) in [
            ("1 SIMPLE_RADIAL 100 80 90 50 40 0.01\n", img, "image_undistorter"),
            ("1 OPENCV 100 80 90 90 50 40 0 0 0 0\n", img, "only undistorted pinhole"),
            ("1 MAGIC 100 80 90 50 40\n", img, "unknown camera model"),
            ("1 PINHOLE 100 80 90 50 40\n", img, "4 parameters"),
            ("1 PINHOLE 100 80 90 99 50 40\n", img, "non-square"),
            ("2 PINHOLE 100 80 90 90 50 40\n", img, "camera 1, which cameras.txt does not have"),
            ("1 PINHOLE 100 80 90 90 50 40\n", "1 0 0 0 0 0 0 0.5 1 a.jpg\n\n", "quaternion"),
            ("1 PINHOLE 0 80 90 90 50 40\n", img, "image size"),
            // Names are looked up in the masks' folder: never outside it.
            ("1 PINHOLE 100 80 90 90 50 40\n", "1 1 0 0 0 0 0 0.5 1 /abs/secret.png\n\n", "absolute path"),
            ("1 PINHOLE 100 80 90 90 50 40\n", "1 1 0 0 0 0 0 0.5 1 ../../../../private/secret\n\n", "'..'"),
            // Each image once.
            (
                "1 PINHOLE 100 80 90 90 50 40\n",
                &img.replace("\n2 ", "\n1 "),
                "id 1 is given twice (first on line 2)",
            ),
            ("1 PINHOLE 100 80 90 90 50 40\n", &img.replace("b.jpg", "a.jpg"), "a.jpg is given twice"),
        ] {
            let e = case(cameras, images).unwrap_err();
            assert!(e.contains(want), "'{want}' not in '{e}'");
            assert!(e.contains("line") || e.contains("image 1 (a.jpg)"), "{e}");
        }
        std::fs::remove_file(dir.path().join("images.txt")).unwrap();
        let e = read_colmap(dir.path(), &ColmapOptions::default()).unwrap_err().to_string();
        assert!(e.contains("images.txt") && e.contains("model_converter"), "{e}");
    }

    #[test]
    fn the_scale_flags_read_a_factor_or_a_distance_between_named_images() {
        assert_eq!(Scale::from_flags(Some(0.5), None).unwrap(), Scale::Factor(0.5));
        // Names may hold commas: the last two commas part them.
        assert_eq!(
            Scale::from_flags(None, Some("a,1.jpg,b.jpg,0.42")).unwrap(),
            Scale::Distance("a,1.jpg".into(), "b.jpg".into(), 0.42)
        );
        for bad in [
            (Some(-1.0), None),
            (Some(f64::NAN), None),
            (None, Some("a.jpg,0.4")),
            (None, Some("a,b,-1")),
            (None, None),
        ] {
            let e = Scale::from_flags(bad.0, bad.1).unwrap_err();
            assert_eq!(e.kind(), crate::error::ErrorKind::Usage, "{bad:?}: {e}");
        }
    }
}
