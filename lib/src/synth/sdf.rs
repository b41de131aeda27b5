//! Signed-distance primitives and their smooth combinations, the building blocks of the
//! synthetic foot's implicit surface. Distances are negative inside, in metres. The
//! ellipsoid and elliptic cone are the usual bounded approximations (their gradient stays
//! close to 1 near the surface), enough for meshing and for projecting points onto the
//! zero set.

use glam::{Vec2, Vec3};

/// Polynomial smooth minimum with blend radius `k` (the union of two solids with a fillet
/// of about `k`); `k <= 0` is the plain minimum.
#[inline]
pub fn smin(a: f32, b: f32, k: f32) -> f32 {
    if k <= 0.0 || (a - b).abs() >= k {
        return a.min(b);
    }
    let h = (0.5 + 0.5 * (b - a) / k).clamp(0.0, 1.0);
    b + (a - b) * h - k * h * (1.0 - h)
}

/// Polynomial smooth maximum (intersection with a fillet).
#[inline]
pub fn smax(a: f32, b: f32, k: f32) -> f32 {
    -smin(-a, -b, k)
}

/// Hermite smoothstep of `x` between `e0` and `e1`.
#[inline]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// An axis-aligned ellipsoid at `c` with radii `r` (bounded approximation).
#[inline]
pub fn ellipsoid(p: Vec3, c: Vec3, r: Vec3) -> f32 {
    let q = (p - c) / r;
    let k0 = q.length();
    if k0 < 1e-9 {
        return -r.min_element();
    }
    (k0 - 1.0) * r.min_element()
}

/// A round cone: a capsule whose radius goes linearly from `ra` at `a` to `rb` at `b`.
#[derive(Debug, Clone, Copy)]
pub struct RoundCone {
    /// Start point.
    pub a: Vec3,
    /// End point.
    pub b: Vec3,
    /// Radius at `a`.
    pub ra: f32,
    /// Radius at `b`.
    pub rb: f32,
}

impl RoundCone {
    /// Signed distance (Inigo Quilez's exact round-cone distance).
    #[inline]
    pub fn distance(&self, p: Vec3) -> f32 {
        let ba = self.b - self.a;
        let l2 = ba.length_squared();
        let rr = self.ra - self.rb;
        let a2 = l2 - rr * rr;
        let il2 = 1.0 / l2;
        let pa = p - self.a;
        let y = pa.dot(ba);
        let z = y - l2;
        let xv = pa * l2 - ba * y;
        let x2 = xv.length_squared();
        let y2 = y * y * l2;
        let z2 = z * z * l2;
        let k = rr.signum() * rr * rr * x2;
        if z.signum() * a2 * z2 > k {
            return (x2 + z2).sqrt() * il2 - self.rb;
        }
        if y.signum() * a2 * y2 < k {
            return (x2 + y2).sqrt() * il2 - self.ra;
        }
        ((x2 * a2 * il2).sqrt() + y * rr) * il2 - self.ra
    }
}

/// Distance in 2-D from `q` to a super-ellipse of half-axes `r` and exponent `n`
/// (bounded approximation, like [`ellipsoid`]).
#[inline]
pub fn superellipse(q: Vec2, r: Vec2, n: f32) -> f32 {
    let a = (q / r).abs();
    let s = (a.x.powf(n) + a.y.powf(n)).powf(1.0 / n);
    (s - 1.0) * r.min_element()
}

/// A cheap, smooth, seeded 3-D value noise in [-1, 1] with unit feature size.
#[inline]
pub fn value_noise(p: Vec3, seed: u32) -> f32 {
    let i = p.floor();
    let f = p - i;
    let u = f * f * (Vec3::splat(3.0) - 2.0 * f);
    let (ix, iy, iz) = (i.x as i32, i.y as i32, i.z as i32);
    let h = |dx: i32, dy: i32, dz: i32| -> f32 {
        let mut x = (ix.wrapping_add(dx) as u32).wrapping_mul(0x8da6_b343)
            ^ (iy.wrapping_add(dy) as u32).wrapping_mul(0xd816_3841)
            ^ (iz.wrapping_add(dz) as u32).wrapping_mul(0xcb1a_b31f)
            ^ seed.wrapping_mul(0x9e37_79b9);
        x ^= x >> 15;
        x = x.wrapping_mul(0x2c1b_3c6d);
        x ^= x >> 12;
        x = x.wrapping_mul(0x297a_2d39);
        x ^= x >> 15;
        (x as f32 / u32::MAX as f32) * 2.0 - 1.0
    };
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let x00 = lerp(h(0, 0, 0), h(1, 0, 0), u.x);
    let x10 = lerp(h(0, 1, 0), h(1, 1, 0), u.x);
    let x01 = lerp(h(0, 0, 1), h(1, 0, 1), u.x);
    let x11 = lerp(h(0, 1, 1), h(1, 1, 1), u.x);
    lerp(lerp(x00, x10, u.y), lerp(x01, x11, u.y), u.z)
}

/// Fractal (fBm) value noise: `octaves` layers, each at twice the frequency and half the
/// amplitude of the last, normalised to about [-1, 1].
pub fn fbm(p: Vec3, seed: u32, octaves: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut q) = (0.0, 1.0, 0.0, p);
    for o in 0..octaves {
        sum += amp * value_noise(q, seed.wrapping_add(o * 1013));
        norm += amp;
        amp *= 0.5;
        q *= 2.0;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_cone_is_a_capsule_when_radii_match() {
        let c = RoundCone { a: Vec3::ZERO, b: Vec3::X, ra: 0.2, rb: 0.2 };
        assert!((c.distance(Vec3::new(0.5, 1.0, 0.0)) - 0.8).abs() < 1e-5);
        assert!((c.distance(Vec3::new(-1.0, 0.0, 0.0)) - 0.8).abs() < 1e-5);
        assert!((c.distance(Vec3::new(0.5, 0.0, 0.0)) + 0.2).abs() < 1e-5);
        let t = RoundCone { a: Vec3::ZERO, b: Vec3::X, ra: 0.3, rb: 0.1 };
        // Near each end the surface is the end sphere.
        assert!((t.distance(Vec3::new(-0.5, 0.0, 0.0)) - 0.2).abs() < 1e-5);
        assert!((t.distance(Vec3::new(1.5, 0.0, 0.0)) - 0.4).abs() < 1e-5);
    }

    #[test]
    fn smooth_min_is_below_both_and_equal_far_apart() {
        assert_eq!(smin(1.0, 5.0, 0.5), 1.0);
        assert!(smin(1.0, 1.0, 0.5) < 1.0);
        assert_eq!(smax(1.0, 5.0, 0.5), 5.0);
    }

    #[test]
    fn ellipsoid_and_superellipse_vanish_on_their_surfaces() {
        let r = Vec3::new(0.3, 0.2, 0.1);
        assert!(ellipsoid(Vec3::new(0.3, 0.0, 0.0), Vec3::ZERO, r).abs() < 1e-6);
        assert!(ellipsoid(Vec3::new(0.0, 0.0, 0.1), Vec3::ZERO, r).abs() < 1e-6);
        assert!(superellipse(Vec2::new(0.0, 2.0), Vec2::new(1.0, 2.0), 3.0).abs() < 1e-6);
        let n = value_noise(Vec3::new(0.3, 1.7, -2.2), 4);
        assert!((-1.0..=1.0).contains(&n));
        assert_eq!(n, value_noise(Vec3::new(0.3, 1.7, -2.2), 4));
    }
}
