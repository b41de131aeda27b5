//! Chamfer distance between point sets with kiddo KD-trees, its nearest-neighbour pairs,
//! and its gradient with respect to the points of the first set.
//!
//! For point sets `A` (the moved template's samples) and `B` (the scan's samples),
//! with `nn_B(a)` the point of `B` nearest to `a`:
//!
//! ```text
//! forward  = mean over a ∈ A of φ(|a − nn_B(a)|)
//! backward = mean over b ∈ B of φ(|b − nn_A(b)|)
//! chamfer  = forward + backward
//! ```
//!
//! with `φ(d) = d²` ([`Distance::Squared`], PyTorch3D's `chamfer_distance` and the
//! official FIND loss, in m²) or `φ(d) = d` ([`Distance::Euclidean`], in m). A *trimmed*
//! chamfer ([`ChamferOptions::trim`] = f > 0) keeps in each direction only the
//! `⌈(1 − f)·n⌉` points with the smallest distances, so that template points over a hole
//! in a partial scan (or scan points on clutter) do not pull the fit.
//!
//! The chamfers of the crate, side by side:
//!
//! | what | where | used by |
//! |---|---|---|
//! | point sets, trimmed, with the pairs and `∂/∂A` | [`chamfer`], [`chamfer_pairs`], [`gradient_wrt_a`] | registration |
//! | point sets, squared, distances in f64 | [`chamfer_squared`] | the evaluation (Table 1's chamfer) |
//! | point-set tensors, differentiable in both | [`crate::loss::chamfer()`] (candle) | training, scan fits |
//! | surfaces (point to triangle), both ways | [`crate::geometry::hausdorff`] | every "mean surface distance" |

use crate::error::Result;
use glam::{DVec3, Vec3};

/// What is averaged over the nearest-neighbour distances (the one enum for it, shared
/// with the training loss).
pub use crate::geometry::ChamferDistance as Distance;

/// How a chamfer distance is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChamferOptions {
    /// Squared or plain distances.
    pub distance: Distance,
    /// Fraction in `[0, 1)` of the largest distances dropped in each direction (0: plain chamfer).
    pub trim: f32,
}

impl Default for ChamferOptions {
    fn default() -> Self {
        ChamferOptions { distance: Distance::Squared, trim: 0.0 }
    }
}

pub use crate::geometry::kdtree::{Nearest, PointTree};

/// The nearest-neighbour pairs of a chamfer evaluation, with which points the trim kept.
#[derive(Debug, Clone)]
pub struct ChamferPairs {
    /// For every point of `A`, its nearest point of `B`.
    pub a_to_b: Nearest,
    /// For every point of `B`, its nearest point of `A`.
    pub b_to_a: Nearest,
    /// Points of `A` that count (all of them without trimming).
    pub keep_a: Vec<bool>,
    /// Points of `B` that count.
    pub keep_b: Vec<bool>,
}

/// A chamfer value and its two directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chamfer {
    /// Mean of φ over `A → B`.
    pub forward: f64,
    /// Mean of φ over `B → A`.
    pub backward: f64,
}

impl Chamfer {
    /// `forward + backward` (PyTorch3D's convention: the directions are summed).
    pub fn total(&self) -> f64 {
        self.forward + self.backward
    }
}

fn phi(d2: f32, distance: Distance) -> f64 {
    match distance {
        Distance::Squared => d2 as f64,
        Distance::Euclidean => (d2 as f64).sqrt(),
    }
}

fn mean_phi(n: &Nearest, keep: &[bool], distance: Distance) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (d2, _) in n.dist2.iter().zip(keep).filter(|(_, &k)| k) {
        sum += phi(*d2, distance);
        count += 1;
    }
    sum / count.max(1) as f64
}

/// Nearest-neighbour pairs both ways between `a` and `b` (trees built here).
pub fn chamfer_pairs(a: &[Vec3], b: &[Vec3], trim: f32) -> Result<ChamferPairs> {
    let (ta, tb) = rayon::join(|| PointTree::new(a), || PointTree::new(b));
    Ok(chamfer_pairs_of_trees(a, &ta?, b, &tb?, trim))
}

/// [`chamfer_pairs`] with the trees of `a` and `b` already built.
pub fn chamfer_pairs_of_trees(
    a: &[Vec3],
    ta: &PointTree,
    b: &[Vec3],
    tb: &PointTree,
    trim: f32,
) -> ChamferPairs {
    let (a_to_b, b_to_a) = rayon::join(|| tb.nearest_all(a), || ta.nearest_all(b));
    let keep_a = a_to_b.kept(trim);
    let keep_b = b_to_a.kept(trim);
    ChamferPairs { a_to_b, b_to_a, keep_a, keep_b }
}

/// The chamfer value of given pairs.
pub fn chamfer_of_pairs(pairs: &ChamferPairs, distance: Distance) -> Chamfer {
    Chamfer {
        forward: mean_phi(&pairs.a_to_b, &pairs.keep_a, distance),
        backward: mean_phi(&pairs.b_to_a, &pairs.keep_b, distance),
    }
}

/// The chamfer distance between `a` and `b`. Fails when either set is empty or has a
/// non-finite point.
pub fn chamfer(a: &[Vec3], b: &[Vec3], options: &ChamferOptions) -> Result<Chamfer> {
    let pairs = chamfer_pairs(a, b, options.trim)?;
    Ok(chamfer_of_pairs(&pairs, options.distance))
}

/// `∂ chamfer / ∂ a_i` for every point of `a`, with the pairs (and the trim) held fixed.
pub fn gradient_wrt_a(a: &[Vec3], b: &[Vec3], pairs: &ChamferPairs, distance: Distance) -> Vec<DVec3> {
    let mut g = vec![DVec3::ZERO; a.len()];
    let na = pairs.keep_a.iter().filter(|&&k| k).count().max(1) as f64;
    let nb = pairs.keep_b.iter().filter(|&&k| k).count().max(1) as f64;
    // d φ(|x − y|) / dx: 2 (x − y) for squared, (x − y)/|x − y| for plain distances.
    let dphi = |x: Vec3, y: Vec3| -> DVec3 {
        let d = (x - y).as_dvec3();
        match distance {
            Distance::Squared => 2.0 * d,
            Distance::Euclidean => {
                let l = d.length();
                if l > 1e-12 {
                    d / l
                } else {
                    DVec3::ZERO
                }
            }
        }
    };
    for (i, (&x, &j)) in a.iter().zip(&pairs.a_to_b.index).enumerate() {
        if pairs.keep_a[i] {
            g[i] += dphi(x, b[j as usize]) / na;
        }
    }
    for (j, (&y, &i)) in b.iter().zip(&pairs.b_to_a.index).enumerate() {
        if pairs.keep_b[j] {
            g[i as usize] += dphi(a[i as usize], y) / nb;
        }
    }
    g
}

/// FIND's chamfer of two point clouds as the evaluation reports it: the mean squared
/// distance from each point of `a` to its nearest point of `b`, plus the same from `b` to
/// `a`, m² (PyTorch3D's `chamfer_distance` with its defaults), each distance recomputed in
/// f64 from the matched points ([`chamfer`] with [`Distance::Squared`] sums the KD-tree's f32
/// distances).
pub fn chamfer_squared(a: &[Vec3], b: &[Vec3]) -> Result<f64> {
    let one_way = |from: &[Vec3], to: &[Vec3]| -> Result<f64> {
        let tree = PointTree::new(to)?;
        let near = tree.nearest_all(from);
        // The distance is recomputed in f64 from the matched points (kiddo's is f32).
        let sum: f64 = near
            .index
            .iter()
            .zip(from)
            .map(|(&j, p)| (*p - to[j as usize]).as_dvec3().length_squared())
            .sum();
        Ok(sum / from.len() as f64)
    };
    Ok(one_way(a, b)? + one_way(b, a)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn cloud(n: usize, seed: u64) -> Vec<Vec3> {
        let mut r = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n).map(|_| Vec3::new(r.random(), r.random(), r.random())).collect()
    }

    fn brute(a: &[Vec3], b: &[Vec3]) -> Vec<(u32, f32)> {
        a.iter()
            .map(|&p| {
                b.iter()
                    .enumerate()
                    .map(|(j, &q)| (j as u32, p.distance_squared(q)))
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .unwrap()
            })
            .collect()
    }

    #[test]
    fn nearest_matches_brute_force() {
        let (a, b) = (cloud(700, 1), cloud(500, 2));
        let n = PointTree::new(&b).unwrap().nearest_all(&a);
        for (i, (j, d)) in brute(&a, &b).into_iter().enumerate() {
            assert_eq!(n.dist2[i], d, "query {i}");
            assert_eq!(b[n.index[i] as usize].distance_squared(a[i]), d);
            let _ = j;
        }
    }

    #[test]
    fn chamfer_of_a_shifted_copy_and_of_itself() {
        let a = cloud(400, 3);
        let c = chamfer(&a, &a, &ChamferOptions::default()).unwrap();
        assert_eq!(c.total(), 0.0);
        // A single point against a set: forward is its NN distance, backward the mean.
        let p = [Vec3::new(0.5, 0.5, 0.5)];
        let c = chamfer(&p, &a, &ChamferOptions { distance: Distance::Euclidean, trim: 0.0 }).unwrap();
        let mean: f64 = a.iter().map(|q| q.distance(p[0]) as f64).sum::<f64>() / a.len() as f64;
        assert!((c.backward - mean).abs() < 1e-6);
        let nn = a.iter().map(|q| q.distance(p[0])).fold(f32::INFINITY, f32::min) as f64;
        assert!((c.forward - nn).abs() < 1e-6);
    }

    #[test]
    fn trimming_drops_the_outliers() {
        let mut a = cloud(1000, 4);
        let b = a.clone();
        for p in a.iter_mut().take(50) {
            *p += Vec3::splat(5.0);
        }
        let plain = chamfer(&a, &b, &ChamferOptions::default()).unwrap();
        assert!(plain.forward > 1.0);
        let trimmed = chamfer(&a, &b, &ChamferOptions { trim: 0.05, ..Default::default() }).unwrap();
        assert_eq!(trimmed.forward, 0.0);
        let keep = crate::geometry::Nearest { index: vec![0; 4], dist2: vec![3.0, 1.0, 2.0, 0.5] }.kept(0.5);
        assert_eq!(keep, vec![false, true, false, true]);
        assert!(chamfer(&[], &b, &ChamferOptions::default()).is_err());
        assert!(chamfer(&[Vec3::NAN], &b, &ChamferOptions::default()).is_err());
    }

    #[test]
    fn point_gradient_matches_finite_differences_with_fixed_pairs() {
        let (a, b) = (cloud(60, 5), cloud(80, 6));
        for distance in [Distance::Squared, Distance::Euclidean] {
            for trim in [0.0, 0.2] {
                let pairs = chamfer_pairs(&a, &b, trim).unwrap();
                let g = gradient_wrt_a(&a, &b, &pairs, distance);
                // The chamfer of moved points with the same pairs and kept sets.
                let value = |a: &[Vec3]| -> f64 {
                    let mut p = pairs.clone();
                    for (i, &j) in pairs.a_to_b.index.iter().enumerate() {
                        p.a_to_b.dist2[i] = a[i].distance_squared(b[j as usize]);
                    }
                    for (j, &i) in pairs.b_to_a.index.iter().enumerate() {
                        p.b_to_a.dist2[j] = a[i as usize].distance_squared(b[j]);
                    }
                    chamfer_of_pairs(&p, distance).total()
                };
                for i in [0, 7, 33] {
                    for k in 0..3 {
                        // The chamfer as a function of this one coordinate.
                        let along = |v: &[f64]| {
                            let mut moved = a.clone();
                            moved[i][k] = v[0] as f32;
                            value(&moved)
                        };
                        let fd = crate::testing::central_difference(&along, &[a[i][k] as f64], 0, 1e-3);
                        assert!(
                            (fd - g[i][k]).abs() < 2e-4 * (1.0 + g[i][k].abs()),
                            "{distance:?} {trim} {i} {k}: {fd} vs {}",
                            g[i][k]
                        );
                    }
                }
            }
        }
    }
}
