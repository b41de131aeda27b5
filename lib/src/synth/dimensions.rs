//! A synthetic foot's dimensions measured on its implicit surface, so the ground truth a
//! foot-measuring tool is checked against is what the surface really is, not the shape
//! model's parameters (which scale a profile: a 21 mm arch parameter gives about 15 mm of
//! medial clearance once the profile is blended into the heel and the forefoot).
//!
//! The foot is built in the rest posture (every joint angle zero) in the canonical frame
//! (foot axis along +X, medial −Y, floor at the lowest point) and measured by the
//! definitions of `docs/find-measure.md`, on lines marched through the signed distance
//! field: no mesh, no sampling, no landmark search, so it is independent of
//! `find::measure`. Lengths in metres.

use glam::Vec3;

use super::anatomy::Foot;
use super::identity::Identity;
use super::pose::JointAngles;

pub use super::identity::Dimensions;

/// Marches from `origin` along the unit `dir` to the first point inside the surface, at
/// most `max` metres; returns the distance to it (bisected to 1 µm), or `None`.
fn hit(sdf: &dyn Fn(Vec3) -> f32, origin: Vec3, dir: Vec3, max: f32) -> Option<f32> {
    let mut t = 0.0f32;
    let mut prev = 0.0f32;
    loop {
        let d = sdf(origin + dir * t);
        if d <= 0.0 {
            // Bisect between the last outside point and this inside one.
            let (mut a, mut b) = (prev, t);
            while b - a > 1e-6 {
                let m = 0.5 * (a + b);
                if sdf(origin + dir * m) <= 0.0 {
                    b = m;
                } else {
                    a = m;
                }
            }
            return Some(b);
        }
        prev = t;
        // The field is close to a distance, not exactly one: step a little short of it.
        t += (0.7 * d).max(2e-4);
        if t > max {
            return None;
        }
    }
}

/// Steps `n + 1` values evenly over `[a, b]`.
fn steps(a: f32, b: f32, step: f32) -> impl Iterator<Item = f32> {
    let n = ((b - a) / step).ceil().max(1.0) as usize;
    (0..=n).map(move |i| a + (b - a) * i as f32 / n as f32)
}

/// The dimensions of `identity`'s foot in the rest posture.
pub fn rest_dimensions(identity: &Identity) -> Dimensions {
    let l = identity.dims.foot_length as f32;
    // The leg closed high above the ankle, so nothing below 0.5 L is cut.
    let normal = super::rest_cut_normal().as_vec3();
    let top = super::leg_axis_point(identity.dims.foot_length, 0.7 * identity.dims.foot_length).as_vec3();
    let foot = Foot::new(identity, &JointAngles::default(), (top, normal));
    let sdf = |p: Vec3| foot.sdf(p);
    let far = 2.0 * l;
    let mm = 0.001f32;
    // Floor: the lowest point of the sole.
    let mut floor = f32::MAX;
    for x in steps(-0.05 * l, 1.05 * l, 3.0 * mm) {
        for y in steps(-0.25 * l, 0.25 * l, 3.0 * mm) {
            if let Some(t) = hit(&sdf, Vec3::new(x, y, -0.2 * l), Vec3::Z, 0.5 * l) {
                floor = floor.min(-0.2 * l + t);
            }
        }
    }
    // Pternion and the most anterior point.
    let mut back = f32::MAX;
    for y in steps(-0.15 * l, 0.15 * l, mm) {
        for z in steps(floor, floor + 0.15 * l, mm) {
            if let Some(t) = hit(&sdf, Vec3::new(-0.3 * l, y, z), Vec3::X, far) {
                back = back.min(-0.3 * l + t);
            }
        }
    }
    let mut front = f32::MIN;
    for y in steps(-0.3 * l, 0.3 * l, mm) {
        for z in steps(floor, floor + 0.3 * l, mm) {
            if let Some(t) = hit(&sdf, Vec3::new(1.5 * l, y, z), Vec3::NEG_X, far) {
                front = front.max(1.5 * l - t);
            }
        }
    }
    let length = front - back;
    let x_at = |f: f32| back + f * length;
    // Breadth across the axis of the surface within x-range (fractions) and z-range (above the floor).
    let breadth = |x: (f32, f32), z: (f32, f32)| {
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for xx in steps(x_at(x.0), x_at(x.1), mm) {
            for zz in steps(floor + z.0 * length, floor + z.1 * length, mm) {
                if let Some(t) = hit(&sdf, Vec3::new(xx, 0.4 * l, zz), Vec3::NEG_Y, far) {
                    hi = hi.max(0.4 * l - t);
                }
                if let Some(t) = hit(&sdf, Vec3::new(xx, -0.4 * l, zz), Vec3::Y, far) {
                    lo = lo.min(-0.4 * l + t);
                }
            }
        }
        hi - lo
    };
    let ball_breadth = breadth((0.6, 0.8), (0.0, 0.2));
    let heel_breadth = breadth((0.1, 0.25), (0.0, 0.15));
    let ankle_width = breadth((0.05, 0.45), (0.2, 0.45));
    // Instep: the top of the section at 0.5 L.
    let mut instep = f32::MIN;
    for y in steps(-0.25 * l, 0.25 * l, 0.25 * mm) {
        if let Some(t) = hit(&sdf, Vec3::new(x_at(0.5), y, floor + 0.5 * length), Vec3::NEG_Z, far) {
            instep = instep.max(floor + 0.5 * length - t - floor);
        }
    }
    // Arch: the medial extent of the section at 0.45 L (below 0.1 L), then the lowest point
    // of the sole medial of half of it.
    let xa = x_at(0.45);
    let mut ymin = f32::MAX;
    for z in steps(floor, floor + 0.1 * length, 0.25 * mm) {
        if let Some(t) = hit(&sdf, Vec3::new(xa, -0.4 * l, z), Vec3::Y, far) {
            ymin = ymin.min(-0.4 * l + t);
        }
    }
    let mut arch = f32::MAX;
    for y in steps(ymin, 0.5 * ymin, 0.1 * mm) {
        if let Some(t) = hit(&sdf, Vec3::new(xa, y, floor - 0.05 * l), Vec3::Z, 0.2 * l) {
            arch = arch.min(floor - 0.05 * l + t - floor);
        }
    }
    Dimensions {
        foot_length: length as f64,
        ball_breadth: ball_breadth as f64,
        heel_breadth: heel_breadth as f64,
        instep_height: instep as f64,
        arch_height: arch as f64,
        ankle_width: ankle_width as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The template identity's surface measures close to the FIND template's documented
    /// dimensions (the generator was built to them): length and breadths within a few mm.
    #[test]
    fn the_template_identity_measures_near_its_parameters() {
        let id = super::super::template_identity();
        let d = rest_dimensions(&id);
        eprintln!("{d:?}");
        assert!((d.foot_length - id.dims.foot_length).abs() < 0.003, "length {}", d.foot_length);
        assert!((d.ball_breadth - id.dims.ball_breadth).abs() < 0.004, "ball {}", d.ball_breadth);
        assert!((d.heel_breadth - id.dims.heel_breadth).abs() < 0.004, "heel {}", d.heel_breadth);
        assert!(d.arch_height > 0.005 && d.arch_height < id.dims.arch_height, "arch {}", d.arch_height);
        assert!(d.instep_height > 0.05 && d.instep_height < 0.12, "instep {}", d.instep_height);
        assert!(d.ankle_width > 0.05 && d.ankle_width < 0.1, "ankle {}", d.ankle_width);
    }
}
