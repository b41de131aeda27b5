//! The foot's implicit surface: skin-level primitives in canonical units of the foot
//! length L, scaled by the identity, grouped into bones that the joint angles move by
//! forward kinematics, combined by smooth unions.
//!
//! Canonical frame (left foot): metres, x from the pternion (x = 0) towards the toes along
//! the foot axis (heel centre → second toe), y medial (−) to lateral (+), z up with the
//! floor at z = 0 in the rest posture.
//!
//! The mean shape comes from the FIND template (a real Foot3D scan, MIT): its
//! cross-section profile along the foot axis (half-widths medial and lateral, medial and
//! lateral sole heights, dorsum height, in units of L), its heel, toe-tip and ankle
//! positions. The identity scales it: L, ball and heel breadth, instep height, medial
//! arch, ankle width, toe tips, hallux valgus, splay, soft tissue, malleoli, nails.

use super::identity::Identity;
use super::pose::JointAngles;
use super::sdf::{ellipsoid, smax, smin, smoothstep, superellipse, RoundCone};
use glam::{Affine3A, Vec2, Vec3, Vec3A};

/// Part ids, stored per vertex as the `part` attribute.
pub mod part {
    /// The shank (leg above the ankle), with the malleoli.
    pub const SHANK: u8 = 0;
    /// The foot body (heel, midfoot, forefoot), moved by the ankle and subtalar joints.
    pub const FOOT: u8 = 1;
    /// Toe k (0 = hallux) segment s (0 proximal, 1 middle, 2 distal) is `TOE + 3k + s`.
    pub const TOE: u8 = 2;
    /// The toenail of toe k is `NAIL + k`.
    pub const NAIL: u8 = 17;
}

/// The template's cross-section profile along the foot axis, in units of L:
/// (u, medial half-width, lateral half-width, medial sole height, lateral sole height,
/// dorsum height). Measured on the FIND template in its foot-axis frame.
const PROFILE: [[f32; 6]; 15] = [
    [0.10, 0.114, 0.111, 0.012, 0.007, 0.300],
    [0.15, 0.118, 0.121, 0.010, 0.003, 0.330],
    [0.20, 0.117, 0.125, 0.014, 0.007, 0.360],
    [0.25, 0.122, 0.126, 0.026, 0.018, 0.400],
    [0.30, 0.124, 0.133, 0.046, 0.028, 0.440],
    [0.35, 0.124, 0.140, 0.067, 0.034, 0.470],
    [0.40, 0.127, 0.151, 0.081, 0.030, 0.433],
    [0.45, 0.134, 0.155, 0.085, 0.024, 0.386],
    [0.50, 0.139, 0.159, 0.082, 0.018, 0.355],
    [0.55, 0.149, 0.162, 0.074, 0.010, 0.326],
    [0.60, 0.163, 0.165, 0.063, 0.004, 0.295],
    [0.65, 0.174, 0.167, 0.048, 0.001, 0.257],
    [0.70, 0.184, 0.162, 0.041, 0.009, 0.223],
    [0.75, 0.185, 0.155, 0.043, 0.022, 0.192],
    [0.80, 0.182, 0.152, 0.053, 0.044, 0.180],
];

/// Template toe tips (skin, most anterior point) y and z in units of L, hallux first.
const TOE_TIP_YZ: [[f32; 2]; 5] =
    [[-0.094, 0.145], [0.0, 0.119], [0.048, 0.103], [0.087, 0.103], [0.134, 0.083]];
/// MTP joint centres (metatarsal heads) in units of L.
const MTP: [[f32; 3]; 5] = [
    [0.735, -0.115, 0.080],
    [0.760, -0.025, 0.070],
    [0.740, 0.025, 0.062],
    [0.710, 0.072, 0.056],
    [0.665, 0.120, 0.050],
];
/// Nominal toe radii (skin) at the base and the tip, units of L.
const TOE_R: [[f32; 2]; 5] = [[0.050, 0.044], [0.024, 0.021], [0.022, 0.020], [0.021, 0.019], [0.022, 0.020]];
/// Smallest gap kept between neighbouring toes, metres.
pub const TOE_GAP: f32 = 0.0012;

/// One toe segment: a round cone in the segment's rest frame, and its bone.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// The cone in the segment's local frame (x along the toe, z up), z squashed.
    cone: RoundCone,
    /// World → local transform.
    inv: Affine3A,
    /// Height over width of the cross-section.
    squash: f32,
    /// Rest-frame end point, direction and end radius (for landmarks).
    rest_b: Vec3,
    rest_dir: Vec3,
    rb: f32,
}

/// A toe: its segments, nail and a bounding sphere (world) for culling.
#[derive(Debug, Clone)]
struct Toe {
    segments: Vec<Segment>,
    nail_c: Vec3,
    nail_r: Vec3,
    nail_inv: Affine3A,
    bound_c: Vec3,
    bound_r: f32,
}

/// A posed foot: everything needed to evaluate its signed distance anywhere.
#[derive(Debug, Clone)]
pub struct Foot {
    /// Foot length, metres.
    pub length: f32,
    sy_heel: f32,
    sy_ball: f32,
    fz_top: f32,
    fz_arch: f32,
    soft: f32,
    foot_inv: Affine3A,
    /// Rest → posed transform of the foot body.
    pub foot_tf: Affine3A,
    /// Rest → posed transforms of each toe segment (hallux has two).
    pub toe_tf: Vec<Vec<Affine3A>>,
    toes: Vec<Toe>,
    shank_p0: Vec3,
    shank_dir: Vec3,
    shank_e1: Vec3,
    shank_e2: Vec3,
    shank_len: f32,
    shank_r0: Vec2,
    shank_r1: Vec2,
    mall_lat: (Vec3, Vec3),
    mall_med: (Vec3, Vec3),
    /// The floor height below which a weight-bearing foot is flattened (z = −∞ otherwise).
    pub floor: f32,
    /// The leg is closed off by this half-space: points with `dot(p − point, normal) > 0`
    /// are outside (the mesher cuts just below it).
    pub top_point: Vec3,
    /// Normal of the closing half-space.
    pub top_normal: Vec3,
    /// Radius of the fillet where the leg meets the closing half-space (0: a sharp, flat
    /// cut; a few centimetres: the rounded top a surface reconstruction closes a scan with).
    pub top_rounding: f32,
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

fn rot_about(point: Vec3, axis: Vec3, deg: f64) -> Affine3A {
    Affine3A::from_translation(point)
        * Affine3A::from_axis_angle(axis.normalize(), (deg as f32).to_radians())
        * Affine3A::from_translation(-point)
}

/// The profile at `u`: Catmull–Rom between the knots (no creases at the knots), clamped.
fn profile(u: f32) -> [f32; 6] {
    let n = PROFILE.len();
    if u <= PROFILE[0][0] {
        return PROFILE[0];
    }
    if u >= PROFILE[n - 1][0] {
        return PROFILE[n - 1];
    }
    let i = (((u - PROFILE[0][0]) / 0.05) as usize).min(n - 2);
    let t = (u - PROFILE[i][0]) / (PROFILE[i + 1][0] - PROFILE[i][0]);
    let (p0, p1, p2, p3) =
        (PROFILE[i.saturating_sub(1)], PROFILE[i], PROFILE[i + 1], PROFILE[(i + 2).min(n - 1)]);
    let mut out = [0.0; 6];
    out[0] = u;
    let (t2, t3) = (t * t, t * t * t);
    for k in 1..6 {
        out[k] = 0.5
            * (2.0 * p1[k]
                + (p2[k] - p0[k]) * t
                + (2.0 * p0[k] - 5.0 * p1[k] + 4.0 * p2[k] - p3[k]) * t2
                + (3.0 * p1[k] - p0[k] - 3.0 * p2[k] + p3[k]) * t3);
    }
    out
}

/// Where the rest-frame landmarks and anatomical points are (units of L before scaling).
#[derive(Debug, Clone, Copy)]
pub struct Landmark {
    /// Name (one of the 12 FIND keypoints or an anatomical extra).
    pub name: &'static str,
    /// Which bone carries it: `part::FOOT`, `part::SHANK` or a toe segment.
    pub bone: u8,
    /// Rest-frame position in metres (before posing).
    pub rest: Vec3,
}

impl Foot {
    /// Builds the posed foot of `identity` in pose `angles`. `top` is the closing plane of
    /// the leg (point, unit normal), metres.
    pub fn new(id: &Identity, angles: &JointAngles, top: (Vec3, Vec3)) -> Foot {
        let l = id.dims.foot_length as f32;
        let sy_heel = (id.dims.heel_breadth / (0.243 * id.dims.foot_length)) as f32;
        let sy_ball = (id.dims.ball_breadth / (0.352 * id.dims.foot_length)) as f32;
        let fz_top = (id.dims.instep_height / (0.355 * id.dims.foot_length)) as f32;
        let fz_arch = (id.dims.arch_height / (0.083 * id.dims.foot_length)) as f32;
        let soft = id.soft_tissue as f32;
        let sy_ankle = (id.dims.ankle_width / (0.270 * id.dims.foot_length)) as f32;

        // Joints (rest frame, metres).
        let ankle_c = Vec3::new(0.21, 0.0075, 0.25) * l;
        let ankle_axis = Vec3::new(0.04, -0.235, 0.03); // towards medial: + = dorsiflexion
        let sub_c = Vec3::new(0.22, 0.0, 0.16) * l;
        let sub_axis = Vec3::new(0.698, -0.254, 0.669); // forwards: + = eversion
        let shank_dir = Vec3::new(-0.02, 0.005, 0.2).normalize();
        let tib = rot_about(ankle_c, -shank_dir, angles.tibial_rotation);
        let foot_tf =
            tib * rot_about(ankle_c, ankle_axis, angles.ankle) * rot_about(sub_c, sub_axis, angles.subtalar);

        // Toes.
        let ysc = |y: f32| y * sy_ball * id.toe_splay as f32;
        let mut toes = Vec::new();
        let mut toe_tf = Vec::new();
        let mut rest_axes: Vec<(Vec3, Vec3, f32, f32)> = Vec::new();
        for k in 0..5 {
            let h = Vec3::new(MTP[k][0], MTP[k][1] * sy_ball, MTP[k][2]) * l;
            let tip_u = id.toe_tips[k] as f32;
            let [ty, tz] = TOE_TIP_YZ[k];
            let tip = Vec3::new(tip_u, ysc(ty), tz) * l;
            let [r0, r1] = TOE_R[k];
            let (r0, r1) = (r0 * l * sy_ball.sqrt(), r1 * l * sy_ball.sqrt());
            let mut dir = (tip - h).normalize();
            if k == 0 {
                // Hallux valgus: the hallux turns laterally about MTP1 (beyond the template's own).
                let extra = (id.hallux_valgus_deg as f32 - 11.0).to_radians() * 0.5;
                dir = glam::Quat::from_rotation_z(extra) * dir;
            }
            let end = h + dir * ((tip - h).length() - r1);
            rest_axes.push((h, end, r0, r1));
        }
        // Shrink radii so neighbouring toes keep at least TOE_GAP apart (rest pose).
        let mut radii: Vec<(f32, f32)> = rest_axes.iter().map(|a| (a.2, a.3)).collect();
        for k in 0..4 {
            let (a0, a1) = (rest_axes[k].0, rest_axes[k].1);
            let (b0, b1) = (rest_axes[k + 1].0, rest_axes[k + 1].1);
            // Only the distal 70 % of each toe must stay apart (the bases web together).
            let a0 = a0.lerp(a1, 0.3);
            let b0 = b0.lerp(b1, 0.3);
            let d = segment_distance(a0, a1, b0, b1);
            let need = radii[k].0.max(radii[k].1) + radii[k + 1].0.max(radii[k + 1].1) + TOE_GAP * 1.5;
            if d < need {
                let s = (d - TOE_GAP * 1.5) / need.max(1e-6) * 1.0;
                let s = s.max(0.5);
                if k == 0 {
                    // The hallux keeps its size; the second toe gives way.
                    let room = (d - TOE_GAP * 1.5 - radii[0].0.max(radii[0].1)).max(0.004);
                    radii[1].0 = radii[1].0.min(room);
                    radii[1].1 = radii[1].1.min(room);
                } else {
                    radii[k].0 *= s.sqrt();
                    radii[k].1 *= s.sqrt();
                    radii[k + 1].0 *= s.sqrt();
                    radii[k + 1].1 *= s.sqrt();
                }
            }
        }
        for k in 0..5 {
            let (h, end, _, _) = rest_axes[k];
            let (r0, r1) = radii[k];
            let dir = (end - h).normalize();
            let len = (end - h).length();
            let fracs: &[f32] = if k == 0 { &[0.0, 0.55, 1.0] } else { &[0.0, 0.5, 0.72, 1.0] };
            let squash = if k == 0 { 0.92 } else { 1.25 };
            let flex_axis = dir.cross(Vec3::Z).normalize_or(Vec3::NEG_Y); // medial: + = extension
            let t = &angles.toes[k];
            let add_sign = if k == 0 { 1.0 } else { -1.0 };
            let mtp = foot_tf
                * rot_about(h, Vec3::Z * add_sign, t.mtp_adduction)
                * rot_about(h, flex_axis, t.mtp_extension);
            let mut tfs = vec![mtp];
            let mut segs = Vec::new();
            for s in 0..fracs.len() - 1 {
                let a = h + dir * (len * fracs[s]);
                let b = h + dir * (len * fracs[s + 1]);
                let (ra, rb) = (lerp(r0, r1, fracs[s]), lerp(r0, r1, fracs[s + 1]));
                if s > 0 {
                    let ang = if s == 1 { t.pip_extension } else { t.dip_extension };
                    let prev = *tfs.last().unwrap();
                    tfs.push(prev * rot_about(a, flex_axis, ang));
                }
                let tf = *tfs.last().unwrap();
                // Segments reach back past their joint so rotation never opens a gap.
                let back = if s == 0 { 0.0 } else { ra * 0.6 };
                let up0 = flex_axis.cross(dir).normalize();
                let up0 = if up0.z < 0.0 { -up0 } else { up0 };
                let across0 = up0.cross(dir).normalize();
                let local = Affine3A::from_cols(dir.into(), across0.into(), up0.into(), Vec3A::from(a));
                let seg_len = (b - a).length();
                segs.push(Segment {
                    cone: RoundCone {
                        a: Vec3::new(-back, 0.0, 0.0),
                        b: Vec3::new(seg_len, 0.0, 0.0),
                        ra,
                        rb,
                    },
                    inv: (tf * local).inverse(),
                    squash,
                    rest_b: b,
                    rest_dir: dir,
                    rb,
                });
            }
            // Nail: a thin plate on the dorsum of the distal segment, 1.5–2 mm from the tip.
            let up = flex_axis.cross(dir).normalize();
            let up = if up.z < 0.0 { -up } else { up };
            let rt = r1;
            let nail_len = (if k == 0 { 0.060 } else { 0.030 }) * l * id.nail_scale as f32;
            let nail_w = rt * if k == 0 { 0.75 } else { 0.7 };
            let nail_c = end + dir * (rt * 0.55 - nail_len * 0.5) + up * (rt * squash * 0.8);
            let nail_r = Vec3::new(nail_len * 0.5, nail_w, 0.0011);
            // Nail frame: x along the toe, y across, z up.
            let across = up.cross(dir).normalize();
            let frame = Affine3A::from_cols(dir.into(), across.into(), up.into(), Vec3A::from(nail_c));
            let nail_inv = (*tfs.last().unwrap() * frame).inverse();
            let world_mid = tfs[0].transform_point3(h.lerp(end, 0.5));
            toes.push(Toe {
                segments: segs,
                nail_c: Vec3::ZERO,
                nail_r,
                nail_inv,
                bound_c: world_mid,
                bound_r: len * 0.5 + r0.max(r1) + 0.25 * len,
            });
            toe_tf.push(tfs);
        }

        // Shank: an elliptic cone along the leg, with the malleoli.
        let shank_p0 = Vec3::new(0.165, 0.015, 0.20) * l;
        let shank_e2 = Vec3::Y.cross(shank_dir).normalize(); // forwards-ish
        let shank_e1 = shank_dir.cross(shank_e2).normalize(); // sideways
        let top_reach = (top.0 - shank_p0).dot(shank_dir) + 0.06;
        let st = soft.sqrt();
        let shank_r0 = Vec2::new(0.125 * sy_ankle, 0.165 * st) * l;
        let shank_r1 = Vec2::new(0.112 * sy_ankle, 0.145 * st) * l;
        let mp = 0.6 + 0.4 * id.malleolus_prominence as f32 / 0.004;
        let mall_lat = (Vec3::new(0.165, 0.105 * sy_ankle, 0.33) * l, Vec3::new(0.07, 0.045 * mp, 0.085) * l);
        let mall_med = (Vec3::new(0.21, -0.080 * sy_ankle, 0.355) * l, Vec3::new(0.07, 0.042 * mp, 0.08) * l);
        Foot {
            length: l,
            sy_heel,
            sy_ball,
            fz_top,
            fz_arch,
            soft,
            foot_inv: foot_tf.inverse(),
            foot_tf,
            toe_tf,
            toes,
            shank_p0,
            shank_dir,
            shank_e1,
            shank_e2,
            shank_len: top_reach,
            shank_r0,
            shank_r1,
            mall_lat,
            mall_med,
            floor: f32::NEG_INFINITY,
            top_point: top.0,
            top_normal: top.1,
            top_rounding: 0.0,
        }
    }

    /// The width scale at `u`: heel breadth behind, ball breadth in front.
    #[inline]
    fn width_scale(&self, u: f32) -> f32 {
        lerp(self.sy_heel, self.sy_ball, smoothstep(0.25, 0.6, u))
    }

    /// Signed distance of the foot body (heel, sweep along the axis) at a rest-frame point.
    #[inline]
    fn body(&self, q: Vec3) -> f32 {
        let l = self.length;
        let u = q.x / l;
        let y = q.y / l;
        let z = q.z / l;
        // Heel: an ellipsoid, thicker with soft tissue.
        let sh = self.sy_heel;
        let heel = ellipsoid(
            Vec3::new(u, y, z),
            Vec3::new(0.115, 0.0, 0.10),
            Vec3::new(0.115, 0.115 * sh, 0.10 * (0.9 + 0.1 * self.soft)),
        ) * l;
        let pr = profile(u.clamp(0.10, 0.80));
        let ws = self.width_scale(u);
        let (ymed, ylat) = (pr[1] * ws, pr[2] * ws);
        let arch = lerp(1.0, self.fz_arch, smoothstep(0.25, 0.4, u) * (1.0 - smoothstep(0.6, 0.75, u)));
        let zbm = pr[3] * arch;
        let zbl = pr[4];
        let top = pr[5] * lerp(1.0, self.fz_top, smoothstep(0.3, 0.45, u));
        let s = smoothstep(0.0, 0.55, -y / ymed);
        let zb = lerp(zbl, zbm, s);
        let zc = zb + 0.35 * (top - zb);
        let a = if y < 0.0 { ymed } else { ylat };
        let (b, n) = if z >= zc { (top - zc, 2.0) } else { (zc - zb, 3.0) };
        let b = b.max(1e-3);
        // One scale for both halves, so the distance is continuous at z = zc.
        let scale = ymed.min(ylat).min(top - zc).min((zc - zb).max(1e-3));
        let r = superellipse(Vec2::new(y, z - zc), Vec2::new(a, b), n) / Vec2::new(a, b).min_element();
        let mut d = r * scale * l;
        // Heel end (inside the heel and the shank) and the forefoot's oblique front.
        d = smax(d, (0.12 - u) * l, 0.04 * l);
        // The front slopes back towards the top, so the dorsum runs down into the toes.
        let front = ((u - 0.80) * 0.85 + (y + 0.10) * 0.41 + (z - 0.06) * 0.33) * l;
        d = smax(d, front, 0.035 * l);
        smin(heel, d, 0.03 * l)
    }

    #[inline]
    fn shank(&self, p: Vec3) -> f32 {
        let v = p - self.shank_p0;
        let t = v.dot(self.shank_dir);
        let f = (t / self.shank_len).clamp(0.0, 1.0);
        let r = self.shank_r0.lerp(self.shank_r1, f);
        let q = Vec2::new(v.dot(self.shank_e1), v.dot(self.shank_e2));
        let mut d = superellipse(q, r, 2.0);
        d = d.max(-t).max(t - self.shank_len);
        let ml = ellipsoid(p, self.mall_lat.0, self.mall_lat.1);
        let mm = ellipsoid(p, self.mall_med.0, self.mall_med.1);
        smin(smin(d, ml, 0.03 * self.length), mm, 0.03 * self.length)
    }

    /// Signed distance of the posed foot at world point `p` (metres; negative inside).
    pub fn sdf(&self, p: Vec3) -> f32 {
        self.sdf_parts(p).0
    }

    /// Signed distance and the part nearest to `p` (see [`part`]).
    pub fn sdf_parts(&self, p: Vec3) -> (f32, u8) {
        let l = self.length;
        let q = self.foot_inv.transform_point3(p);
        let body = self.body(q);
        let shank = self.shank(p);
        let mut toes = f32::INFINITY;
        let mut toe_part = part::TOE;
        for (k, t) in self.toes.iter().enumerate() {
            let bound = (p - t.bound_c).length() - t.bound_r;
            if bound > toes.min(body) + 0.02 * l {
                continue;
            }
            let mut d = f32::INFINITY;
            let mut best = 0;
            for (s, seg) in t.segments.iter().enumerate() {
                let q = seg.inv.transform_point3(p);
                let ds = seg.cone.distance(Vec3::new(q.x, q.y, q.z / seg.squash));
                if ds < d {
                    best = s;
                }
                d = smin(d, ds, 0.003 * l);
            }
            let nl = t.nail_inv.transform_point3(p);
            let dn = ellipsoid(nl, t.nail_c, t.nail_r);
            let mut part_k = part::TOE + 3 * k as u8 + best as u8;
            if dn < d + 0.0004 {
                part_k = part::NAIL + k as u8;
            }
            d = smin(d, dn, 0.0006);
            if d < toes {
                toes = d;
                toe_part = part_k;
            }
        }
        let foot = smin(body, toes, 0.02 * l);
        let mut d = smin(foot, shank, 0.035 * l);
        let part = if toes <= body.min(shank) + 0.002 {
            toe_part
        } else if body <= shank {
            part::FOOT
        } else {
            part::SHANK
        };
        // Weight-bearing: flattened on the floor.
        d = d.max(self.floor - p.z);
        // The leg is closed a little above the cut.
        d = smax(d, (p - self.top_point).dot(self.top_normal), self.top_rounding);
        (d, part)
    }

    /// Signed distance of toe `k` alone (0 = hallux), nail included, at world point `p`.
    pub fn toe_sdf(&self, k: usize, p: Vec3) -> f32 {
        let t = &self.toes[k];
        let mut d = f32::INFINITY;
        for seg in &t.segments {
            let q = seg.inv.transform_point3(p);
            d = smin(d, seg.cone.distance(Vec3::new(q.x, q.y, q.z / seg.squash)), 0.003 * self.length);
        }
        smin(d, ellipsoid(t.nail_inv.transform_point3(p), t.nail_c, t.nail_r), 0.0006)
    }

    /// The world (posed) position of a rest-frame point carried by `bone`.
    pub fn pose_point(&self, bone: u8, rest: Vec3) -> Vec3 {
        match bone {
            part::SHANK => rest,
            part::FOOT => self.foot_tf.transform_point3(rest),
            b if (part::TOE..part::NAIL).contains(&b) => {
                let k = ((b - part::TOE) / 3) as usize;
                let s = ((b - part::TOE) % 3) as usize;
                let tfs = &self.toe_tf[k];
                tfs[s.min(tfs.len() - 1)].transform_point3(rest)
            }
            _ => rest,
        }
    }

    /// The 12 FIND keypoints and anatomical extras as rest-frame points (metres) on their
    /// bones, before posing; toe tips are the ends of the toe axes pushed out by the tip radius.
    pub fn landmarks(&self, id: &Identity) -> Vec<Landmark> {
        let l = self.length;
        let ws = |u: f32| self.width_scale(u);
        let fp = |name, u: f32, y: f32, z: f32| Landmark {
            name,
            bone: part::FOOT,
            rest: Vec3::new(u, y * ws(u), z) * l,
        };
        let mut out = Vec::new();
        let names = ["big toe", "2nd toe", "3rd toe", "4th toe", "little toe"];
        for k in 0..5 {
            let seg = self.toes[k].segments.last().unwrap();
            let last = if k == 0 { 1 } else { 2 };
            out.push(Landmark {
                name: names[k],
                bone: part::TOE + 3 * k as u8 + last,
                rest: seg.rest_b + seg.rest_dir * seg.rb,
            });
        }
        let _ = id;
        out.push(fp("heel", 0.0, 0.0, 0.116));
        out.push(fp("outer extrema", 0.642, 0.167, 0.051));
        out.push(fp("inner extrema", 0.791, -0.182, 0.13));
        out.push(fp("lower heel", 0.042, -0.006, 0.029));
        out.push(fp("arch1", 0.148, -0.107, 0.055));
        out.push(Landmark {
            name: "arch2",
            bone: part::FOOT,
            rest: Vec3::new(0.358, -0.114 * ws(0.358), 0.164 * lerp(1.0, self.fz_arch, 0.6)) * l,
        });
        out.push(fp("arch3", 0.707, -0.174, 0.09));
        out.push(Landmark {
            name: "lateral malleolus",
            bone: part::SHANK,
            rest: self.mall_lat.0 + Vec3::Y * self.mall_lat.1.y,
        });
        out.push(Landmark {
            name: "medial malleolus",
            bone: part::SHANK,
            rest: self.mall_med.0 - Vec3::Y * self.mall_med.1.y,
        });
        out.push(fp("instep", 0.5, 0.0, 0.40));
        out
    }

    /// Points on the sole (rest frame) whose posed heights set a weight-bearing floor.
    pub fn sole_points(&self) -> Vec<(u8, Vec3)> {
        let l = self.length;
        let mut v = vec![
            (part::FOOT, Vec3::new(0.12, 0.0, 0.0) * l),
            (part::FOOT, Vec3::new(0.65, 0.10, 0.0) * l),
            (part::FOOT, Vec3::new(0.68, -0.05, 0.01) * l),
        ];
        for (k, t) in self.toes.iter().enumerate() {
            let c = t.segments.last().unwrap();
            let bone = part::TOE + 3 * k as u8 + t.segments.len() as u8 - 1;
            v.push((bone, c.rest_b - Vec3::Z * c.rb * c.squash));
        }
        v
    }
}

/// Distance between segments [a0, a1] and [b0, b1].
fn segment_distance(a0: Vec3, a1: Vec3, b0: Vec3, b1: Vec3) -> f32 {
    // Sampled: enough for a radius check between near-parallel toes.
    let mut best = f32::INFINITY;
    for i in 0..=16 {
        let p = a0.lerp(a1, i as f32 / 16.0);
        let ab = b1 - b0;
        let t = ((p - b0).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        best = best.min((p - (b0 + ab * t)).length());
    }
    best
}
