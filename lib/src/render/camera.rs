//! Perspective cameras, camera files and view sets.
//!
//! A [`Camera`] looks from `eye` at `at` with an `up` vector, PyTorch3D's
//! `look_at_rotation` convention (which FIND inherits): the view axes are
//! `z = normalise(at − eye)`, `x = normalise(up × z)`, `y = z × x`, a point goes to view
//! space as `X_view = Rᵀ (X − eye)` with `R = [x y z]`, and projects to normalised device
//! coordinates (NDC) as `(f·x/z, f·y/z)` with `f = 1 / tan(fov_y / 2)`. NDC `+X` points
//! **left** in the image and `+Y` up, so pixel column `i`, row `j` (from the top) of a
//! `W × H` image has its centre at `((W/H)(1 − (2i+1)/W), 1 − (2j+1)/H)`: the vertical
//! field of view spans the image height and one pixel is `2/H` NDC units in both directions
//! (for square images exactly PyTorch3D's `FoVPerspectiveCameras`).
//!
//! A camera may put its principal point (where the optical axis meets the image) off the
//! image centre: `principal = [cx, cy]` in pixels from the top-left corner, pixel centres
//! at half-integers (COLMAP's and OpenCV's convention); NDC `(0, 0)` is then pixel
//! `(cx, cy)` and pixel `(i, j)` is at `((2/H)(cx − i − ½), (2/H)(cy − j − ½))`.
//!
//! Camera files are JSON: one object
//! `{"width","height","fov_y_deg","eye","at","up","znear","zfar"}` (and `principal`) or a
//! list of them (`fov_y_deg`, `znear`, `zfar` and `up` may be left out: 60°, 0.02, 100 and
//! +X, FIND's settings; `principal`: the image centre). [`read_cameras`] and
//! [`write_cameras`] round-trip exactly.

use crate::error::{Error, Result};
use glam::{DVec2, DVec3};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// FIND's camera distance from the foot's origin (metres).
pub const FIND_DISTANCE: f64 = 0.3;

fn default_fov() -> f64 {
    60.0
}
fn default_znear() -> f64 {
    0.02
}
fn default_zfar() -> f64 {
    100.0
}
fn default_up() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}

/// A pinhole camera with a vertical field of view, looking from `eye` at `at`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Vertical field of view in degrees (0 < fov < 180).
    #[serde(default = "default_fov")]
    pub fov_y_deg: f64,
    /// Camera centre (world, metres).
    pub eye: [f64; 3],
    /// The point the camera looks at.
    pub at: [f64; 3],
    /// The world direction that appears up in the image (need not be orthogonal to the
    /// view direction, only not parallel to it).
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    /// Near clipping distance: faces with a vertex nearer than this are not drawn.
    #[serde(default = "default_znear")]
    pub znear: f64,
    /// Far clipping distance (used to normalise depth).
    #[serde(default = "default_zfar")]
    pub zfar: f64,
    /// The principal point `[cx, cy]` in pixels from the top-left corner (pixel centres at
    /// half-integers); `None`: the image centre `[W/2, H/2]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal: Option<[f64; 2]>,
}

/// A camera's view frame and projection, precomputed for rendering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Camera centre.
    pub eye: DVec3,
    /// View x axis in world coordinates (image left).
    pub x: DVec3,
    /// View y axis in world coordinates (image up).
    pub y: DVec3,
    /// View z axis in world coordinates (the viewing direction).
    pub z: DVec3,
    /// Focal length in NDC units, `1 / tan(fov_y / 2)`.
    pub focal: f64,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Near clipping distance.
    pub znear: f64,
    /// Far clipping distance.
    pub zfar: f64,
    /// The principal point's column, pixels from the left edge (`W/2` when centred).
    pub cx: f64,
    /// The principal point's row, pixels from the top edge (`H/2` when centred).
    pub cy: f64,
}

impl View {
    /// `X_view = Rᵀ (X − eye)`.
    #[inline]
    pub fn to_view(&self, p: DVec3) -> DVec3 {
        let d = p - self.eye;
        DVec3::new(self.x.dot(d), self.y.dot(d), self.z.dot(d))
    }

    /// The NDC point of a view-space point (z must be positive).
    #[inline]
    pub fn ndc(&self, v: DVec3) -> DVec2 {
        DVec2::new(self.focal * v.x / v.z, self.focal * v.y / v.z)
    }

    /// Half the NDC width, `W / H` (the NDC height runs from −1 to 1 with the principal
    /// point at the centre).
    #[inline]
    pub fn aspect(&self) -> f64 {
        self.width as f64 / self.height as f64
    }

    /// The NDC centre of pixel column `i`, row `j` (from the top).
    #[inline]
    pub fn pixel_ndc(&self, i: usize, j: usize) -> DVec2 {
        let k = 2.0 / self.height as f64;
        DVec2::new(k * (self.cx - i as f64 - 0.5), k * (self.cy - j as f64 - 0.5))
    }

    /// Continuous pixel coordinates (column, row; pixel centres at half-integers) of an NDC point.
    #[inline]
    pub fn ndc_to_pixel(&self, p: DVec2) -> DVec2 {
        let h2 = self.height as f64 / 2.0;
        DVec2::new(self.cx - p.x * h2, self.cy - p.y * h2)
    }

    /// True when an NDC point falls inside the image.
    #[inline]
    pub fn in_image(&self, p: DVec2) -> bool {
        let q = self.ndc_to_pixel(p);
        (0.0..=self.width as f64).contains(&q.x) && (0.0..=self.height as f64).contains(&q.y)
    }

    /// Size of one pixel in NDC units.
    #[inline]
    pub fn pixel_size(&self) -> f64 {
        2.0 / self.height as f64
    }

    /// The world direction (unit) of the ray through an NDC point.
    pub fn ray(&self, p: DVec2) -> DVec3 {
        (self.x * (p.x / self.focal) + self.y * (p.y / self.focal) + self.z).normalize()
    }
}

impl Camera {
    /// A camera of FIND's settings (fov 60°, znear 0.02, zfar 100) looking from `eye` at `at`.
    pub fn look_at(width: u32, height: u32, eye: DVec3, at: DVec3, up: DVec3) -> Camera {
        Camera {
            width,
            height,
            fov_y_deg: default_fov(),
            eye: eye.to_array(),
            at: at.to_array(),
            up: up.to_array(),
            znear: default_znear(),
            zfar: default_zfar(),
            principal: None,
        }
    }

    /// PyTorch3D's `look_at_view_transform(dist, elev, azim, up, at)` position: the eye at
    /// `at + dist·(cos e·sin a, sin e, cos e·cos a)` (degrees).
    pub fn orbit(size: u32, dist: f64, elev_deg: f64, azim_deg: f64, at: DVec3, up: DVec3) -> Camera {
        let (e, a) = (elev_deg.to_radians(), azim_deg.to_radians());
        let eye = at + dist * DVec3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos());
        Camera::look_at(size, size, eye, at, up)
    }

    /// The same camera at `1/factor` the resolution: `⌊W/f⌋ × ⌊H/f⌋` pixels, pixel `(i, j)`
    /// covering the `f × f` block of pixels from `(f·i, f·j)` (a remainder past the last whole
    /// block is cropped), so a world point lands at `1/f` of its pixel coordinates. The focal
    /// length in pixels and the principal point scale by `1/f`; the field of view follows the
    /// cropped height. `factor` 1 gives the camera back.
    pub fn downsampled(&self, factor: u32) -> Camera {
        let f = factor.max(1);
        if f == 1 {
            return self.clone();
        }
        let (w, h) = ((self.width / f).max(1), (self.height / f).max(1));
        let [cx, cy] = self.principal.unwrap_or([self.width as f64 / 2.0, self.height as f64 / 2.0]);
        // Focal in pixels F = (H/2)/tan(fov/2) becomes F/f, over the new height h.
        let half = (self.fov_y_deg.to_radians() / 2.0).tan() * (h * f) as f64 / self.height as f64;
        let principal = if self.principal.is_none() && w * f == self.width && h * f == self.height {
            None
        } else {
            Some([cx / f as f64, cy / f as f64])
        };
        Camera { width: w, height: h, fov_y_deg: 2.0 * half.atan().to_degrees(), principal, ..self.clone() }
    }

    /// Checks the camera and computes its view frame.
    pub fn view(&self) -> Result<View> {
        let fix = "give width and height ≥ 1, 0 < fov_y_deg < 180, 0 < znear < zfar, eye ≠ at, and up not along the view direction";
        let bad = |m: String| Err(Error::invalid_argument(m).with_fix(fix));
        if self.width == 0 || self.height == 0 {
            return bad(format!("image size {}×{} is empty", self.width, self.height));
        }
        if self.width > 16384 || self.height > 16384 {
            return bad(format!(
                "image size {}×{} is larger than 16384 pixels a side",
                self.width, self.height
            ));
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return bad(format!("fov_y_deg {} is not between 0 and 180", self.fov_y_deg));
        }
        if !(self.znear > 0.0 && self.zfar > self.znear && self.zfar.is_finite()) {
            return bad(format!(
                "znear {} and zfar {} do not satisfy 0 < znear < zfar",
                self.znear, self.zfar
            ));
        }
        let (eye, at, up) = (DVec3::from(self.eye), DVec3::from(self.at), DVec3::from(self.up));
        if !(eye.is_finite() && at.is_finite() && up.is_finite()) {
            return bad("eye, at or up is not finite".into());
        }
        let z = at - eye;
        if z.length() < 1e-12 {
            return bad(format!("eye and at are the same point {eye:?}"));
        }
        let z = z.normalize();
        let x = up.cross(z);
        if x.length() < 1e-9 * up.length().max(1e-300) || up.length() < 1e-12 {
            return bad(format!("up {up:?} is zero or parallel to the view direction {z:?}"));
        }
        let x = x.normalize();
        let y = z.cross(x);
        let (cx, cy) = match self.principal {
            None => (self.width as f64 / 2.0, self.height as f64 / 2.0),
            Some([cx, cy]) => {
                if !(cx.is_finite() && cy.is_finite()) {
                    return bad(format!("the principal point {cx}, {cy} is not finite"));
                }
                (cx, cy)
            }
        };
        Ok(View {
            eye,
            x,
            y,
            z,
            focal: 1.0 / (self.fov_y_deg.to_radians() / 2.0).tan(),
            width: self.width as usize,
            height: self.height as usize,
            znear: self.znear,
            zfar: self.zfar,
            cx,
            cy,
        })
    }

    /// Where the camera looks from about `centre`: azimuth (degrees from +X towards +Y)
    /// and elevation (degrees above the XY plane).
    pub fn azimuth_elevation(&self, centre: DVec3) -> (f64, f64) {
        let d = DVec3::from_array(self.eye) - centre;
        let azimuth = d.y.atan2(d.x).to_degrees();
        let elevation = (d.z / d.length().max(1e-12)).clamp(-1.0, 1.0).asin().to_degrees();
        (azimuth, elevation)
    }

    /// Checks that the camera sees `positions` from outside: the eye must not lie inside
    /// their bounding box, and some point must be in front of the near plane and inside the
    /// image.
    pub fn check_sees(&self, positions: &[DVec3]) -> Result<()> {
        let view = self.view()?;
        if positions.is_empty() {
            return Err(Error::invalid_data("the mesh has no vertices").with_fix("give a mesh with faces"));
        }
        let (lo, hi) = positions.iter().fold((positions[0], positions[0]), |(l, h), &p| (l.min(p), h.max(p)));
        if view.eye.cmpgt(lo).all() && view.eye.cmplt(hi).all() {
            return Err(Error::invalid_argument(format!(
                "the camera at {} is inside the mesh's bounding box {}..{}",
                fmt3(view.eye),
                fmt3(lo),
                fmt3(hi)
            ))
            .with_fix("move the camera out (e.g. a larger --distance)"));
        }
        let seen = positions.iter().any(|&p| {
            let v = view.to_view(p);
            v.z > view.znear && view.in_image(view.ndc(v))
        });
        if !seen {
            return Err(Error::invalid_argument(format!(
                "the camera at {} looking at {} sees none of the mesh (looking away, or it is out of frame)",
                fmt3(view.eye),
                fmt3(DVec3::from(self.at))
            ))
            .with_fix("point the camera at the mesh"));
        }
        Ok(())
    }
}

fn fmt3(v: DVec3) -> String {
    format!("({:.4}, {:.4}, {:.4})", v.x, v.y, v.z)
}

/// Parses a camera file's text (one JSON camera object or a list of them); `name` is used in errors.
pub fn parse_cameras(text: &str, name: &Path) -> Result<Vec<Camera>> {
    let fix = "write a JSON object {\"width\",\"height\",\"fov_y_deg\",\"eye\",\"at\",\"up\",\"znear\",\"zfar\"} or a list of them";
    // Try the list first for a precise message on lists, the object otherwise.
    let trimmed = text.trim_start();
    let cams = if trimmed.starts_with('[') {
        serde_json::from_str::<Vec<Camera>>(text)
    } else {
        serde_json::from_str::<Camera>(text).map(|c| vec![c])
    }
    .map_err(|e| {
        Error::parse(format!("not a camera file: {e}"))
            .at(format!("line {}", e.line()))
            .with_path(name)
            .with_fix(fix)
    })?;
    if cams.is_empty() {
        return Err(Error::invalid_data("the camera list is empty").with_path(name).with_fix(fix));
    }
    for (i, c) in cams.iter().enumerate() {
        c.view().map_err(|e| e.at(format!("camera {i}")).with_path(name))?;
    }
    Ok(cams)
}

/// Reads a camera file (see [`parse_cameras`]).
pub fn read_cameras(path: &Path) -> Result<Vec<Camera>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
    parse_cameras(&text, path)
}

/// The JSON text of a camera list (a single object when there is one camera).
pub fn cameras_to_json(cameras: &[Camera]) -> String {
    let mut s = if cameras.len() == 1 {
        serde_json::to_string_pretty(&cameras[0])
    } else {
        serde_json::to_string_pretty(cameras)
    }
    .expect("cameras serialise");
    s.push('\n');
    s
}

/// Writes a camera file.
pub fn write_cameras(path: &Path, cameras: &[Camera]) -> Result<()> {
    std::fs::write(path, cameras_to_json(cameras)).map_err(|e| Error::io(e).with_path(path))
}

/// `n` views uniformly in FIND's evaluation arc around `at`: azimuth 0, elevation from −90°
/// to 90° (the camera sweeps the y–z plane from −Y over the top to +Y), distance `dist`,
/// up = +X (toes up in the image).
pub fn arc_views(n: usize, size: u32, dist: f64, at: DVec3) -> Vec<Camera> {
    (0..n)
        .map(|k| {
            let e = if n == 1 { 0.0 } else { -90.0 + 180.0 * k as f64 / (n - 1) as f64 };
            Camera::orbit(size, dist, e, 0.0, at, DVec3::X)
        })
        .collect()
}

/// `n` seeded random views over the upper hemisphere (`z ≥ 0` about `at`), as FIND's
/// `sample_views`: elevation and azimuth uniform in (−90°, 90°), distance `dist`, up = +X.
/// Views within 1° of the ±X axis (where up is parallel to the view) are drawn again.
pub fn random_views(n: usize, size: u32, dist: f64, at: DVec3, seed: u64) -> Vec<Camera> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let e: f64 = rng.random_range(-90.0..90.0);
        let a: f64 = rng.random_range(-90.0..90.0);
        let c = Camera::orbit(size, dist, e, a, at, DVec3::X);
        let dir = (DVec3::from(c.at) - DVec3::from(c.eye)).normalize();
        if dir.x.abs() < 1f64.to_radians().cos() {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_round_trips_one_and_many() {
        let many = random_views(3, 64, FIND_DISTANCE, DVec3::ZERO, 7);
        for cams in [&many[..1], &many[..]] {
            let text = cameras_to_json(cams);
            let back = parse_cameras(&text, Path::new("c.json")).unwrap();
            assert_eq!(back, cams);
        }
        // Defaults fill in FIND's settings.
        let c = parse_cameras(r#"{"width":8,"height":4,"eye":[0,0,1],"at":[0,0,0]}"#, Path::new("c.json"))
            .unwrap();
        assert_eq!((c[0].fov_y_deg, c[0].znear, c[0].zfar, c[0].up), (60.0, 0.02, 100.0, [1.0, 0.0, 0.0]));
    }

    #[test]
    fn bad_files_say_where() {
        let p = Path::new("cams.json");
        let e = parse_cameras("{\"width\": 3", p).unwrap_err().to_string();
        assert!(e.starts_with("cams.json: line 1: not a camera file"), "{e}");
        let e =
            parse_cameras(r#"{"width":0,"height":4,"eye":[0,0,1],"at":[0,0,0]}"#, p).unwrap_err().to_string();
        assert!(e.contains("camera 0") && e.contains("empty"), "{e}");
        let e = parse_cameras(r#"[{"width":4,"height":4,"eye":[0,0,1],"at":[0,0,1]}]"#, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("same point"), "{e}");
        let e = parse_cameras("[]", p).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        let e =
            parse_cameras(r#"{"width":4,"height":4,"eye":[1,0,0],"at":[0,0,0]}"#, p).unwrap_err().to_string();
        assert!(e.contains("parallel"), "{e}");
    }

    #[test]
    fn frame_matches_pytorch3d() {
        // Camera on +Z looking down with up +Y: view x is world −X (NDC +X is image left),
        // so world +X appears on the right of the image.
        let c = Camera::look_at(64, 64, DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, DVec3::Y);
        let v = c.view().unwrap();
        assert!((v.x - DVec3::NEG_X).length() < 1e-12 && (v.y - DVec3::Y).length() < 1e-12);
        let p = v.ndc_to_pixel(v.ndc(v.to_view(DVec3::new(0.1, 0.0, 0.0))));
        assert!(p.x > 32.0 && (p.y - 32.0).abs() < 1e-9);
        // Pixel centres and their inverse agree.
        let q = v.ndc_to_pixel(v.pixel_ndc(3, 5));
        assert!((q - DVec2::new(3.5, 5.5)).length() < 1e-12);
        assert!((v.focal - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn view_sets_follow_find() {
        let arc = arc_views(50, 32, 0.3, DVec3::ZERO);
        assert_eq!(arc.len(), 50);
        assert!((DVec3::from(arc[0].eye) - DVec3::new(0.0, -0.3, 0.0)).length() < 1e-12);
        assert!((DVec3::from(arc[49].eye) - DVec3::new(0.0, 0.3, 0.0)).length() < 1e-12);
        let r = random_views(200, 32, 0.3, DVec3::ZERO, 1);
        assert_eq!(r, random_views(200, 32, 0.3, DVec3::ZERO, 1));
        for c in &r {
            let e = DVec3::from(c.eye);
            assert!(e.z >= 0.0 && (e.length() - 0.3).abs() < 1e-12 && c.up == [1.0, 0.0, 0.0]);
            c.view().unwrap();
        }
    }

    #[test]
    fn a_downsampled_camera_sees_points_at_a_fraction_of_their_pixels() {
        let at = DVec3::new(0.1, 0.0, 0.05);
        let base = Camera::look_at(130, 97, DVec3::new(0.3, -0.2, 0.25), at, DVec3::Z);
        let offset = Camera { principal: Some([61.3, 50.2]), ..base.clone() };
        for cam in [base, offset] {
            let v = cam.view().unwrap();
            for f in [1, 2, 3, 4] {
                let c = cam.downsampled(f);
                assert_eq!((c.width, c.height), (130 / f, 97 / f));
                let d = c.view().unwrap();
                for p in [at, DVec3::new(0.15, 0.02, 0.0), DVec3::new(0.02, -0.03, 0.1)] {
                    let full = v.ndc_to_pixel(v.ndc(v.to_view(p)));
                    let coarse = d.ndc_to_pixel(d.ndc(d.to_view(p)));
                    let e = (coarse - full / f as f64).length();
                    assert!(e < 1e-9, "factor {f}: {coarse:?} against {:?}", full / f as f64);
                }
                // Pixel centres: a coarse pixel's centre is its block's centre.
                let (i, j) = (7usize, 11usize);
                let ff = f as f64;
                let (u, w) = (ff * i as f64 + ff / 2.0, ff * j as f64 + ff / 2.0);
                let h2 = v.height as f64 / 2.0;
                let ray_f = v.ray(DVec2::new((v.cx - u) / h2, (v.cy - w) / h2));
                let ray_c = d.ray(d.pixel_ndc(i, j));
                assert!((ray_c - ray_f).length() < 1e-9, "factor {f}: {ray_c:?} {ray_f:?}");
            }
        }
    }

    #[test]
    fn sees_checks_inside_and_away() {
        let pts = [DVec3::splat(-0.1), DVec3::splat(0.1)];
        let c = Camera::look_at(8, 8, DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, DVec3::Y);
        c.check_sees(&pts).unwrap();
        let inside = Camera::look_at(8, 8, DVec3::ZERO, DVec3::Z, DVec3::Y);
        assert!(inside.check_sees(&pts).unwrap_err().to_string().contains("inside"));
        let away = Camera::look_at(8, 8, DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, 0.0, 2.0), DVec3::Y);
        assert!(away.check_sees(&pts).unwrap_err().to_string().contains("sees none"));
    }
}
