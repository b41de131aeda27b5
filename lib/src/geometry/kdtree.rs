//! Nearest neighbours in a point set: a kiddo KD-tree over f32 points, with parallel
//! all-points queries. The one KD-tree of the library (the chamfer of registration and of
//! the training loss).

use glam::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::error::{Error, Result};

/// A KD-tree over a point set, for nearest-neighbour queries.
pub struct PointTree {
    tree: ImmutableKdTree<f32, 3>,
    len: usize,
}

impl PointTree {
    /// Builds the tree. Fails for an empty set or non-finite points.
    pub fn new(points: &[Vec3]) -> Result<PointTree> {
        if points.is_empty() {
            return Err(Error::invalid_data("no points to build a KD-tree over"));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(
                Error::invalid_data(format!("point {} is not finite", points[i])).at(format!("point {i}"))
            );
        }
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = ImmutableKdTree::new_from_slice(&coords)
            .map_err(|e| Error::invalid_data(format!("cannot build a KD-tree: {e:?}")))?;
        Ok(PointTree { tree, len: points.len() })
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the tree holds no points (never: [`PointTree::new`] refuses empty sets).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The index of the point nearest to `q` and its squared distance.
    #[inline]
    pub fn nearest(&self, q: Vec3) -> (u32, f32) {
        let r = self.tree.query(&q.to_array()).nearest_one::<SquaredEuclidean<f32>>().execute();
        (r.item, r.distance)
    }

    /// Nearest neighbours of all `queries` (in parallel, results in query order).
    pub fn nearest_all(&self, queries: &[Vec3]) -> Nearest {
        let mut index = vec![0u32; queries.len()];
        let mut dist2 = vec![0f32; queries.len()];
        const CHUNK: usize = 1024;
        index.par_chunks_mut(CHUNK).zip(dist2.par_chunks_mut(CHUNK)).enumerate().for_each(
            |(c, (idx, d2))| {
                for (k, q) in queries[c * CHUNK..].iter().take(idx.len()).enumerate() {
                    let (i, d) = self.nearest(*q);
                    idx[k] = i;
                    d2[k] = d;
                }
            },
        );
        Nearest { index, dist2 }
    }
}

/// Which of a set of matches a *trimmed* fit keeps: all but the largest `trim` fraction of
/// the (squared) distances `dist2` (at least one; ties broken by index, so the result does
/// not depend on the selection algorithm). The one home of trimming, for registration,
/// fitting, the non-rigid deformation and the PCA fit.
pub fn kept_by_distance(dist2: &[f32], trim: f32) -> Vec<bool> {
    let n = dist2.len();
    if trim <= 0.0 || n == 0 {
        return vec![true; n];
    }
    let k = (((1.0 - trim as f64) * n as f64).ceil() as usize).clamp(1, n);
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.select_nth_unstable_by(k - 1, |&a, &b| {
        dist2[a as usize].total_cmp(&dist2[b as usize]).then(a.cmp(&b))
    });
    let mut keep = vec![false; n];
    for &i in &order[..k] {
        keep[i as usize] = true;
    }
    keep
}

/// Nearest neighbours of a set of query points: for query `i`, the index of its nearest
/// point and the squared distance to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Nearest {
    /// Index of the nearest point, per query.
    pub index: Vec<u32>,
    /// Squared distance to it, per query.
    pub dist2: Vec<f32>,
}

impl Nearest {
    /// Which queries a *trimmed* chamfer keeps: [`kept_by_distance`] of the distances.
    pub fn kept(&self, trim: f32) -> Vec<bool> {
        kept_by_distance(&self.dist2, trim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Every result of the parallel all-points query is the brute-force nearest point
    /// (index and squared distance), in the queries' own order — for a cloud, for queries
    /// bunched on a line and for one query.
    #[test]
    fn nearest_all_is_brute_force_in_query_order() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut cloud = |n: usize, s: f32| -> Vec<Vec3> {
            (0..n)
                .map(|_| Vec3::new(rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()) * s)
                .collect()
        };
        let points = cloud(3000, 0.2);
        let tree = PointTree::new(&points).unwrap();
        let mut line: Vec<Vec3> = (0..500).map(|i| Vec3::new(i as f32 * 1e-3, 0.05, 0.05)).collect();
        line.reverse();
        for queries in [cloud(2500, 0.3), line, vec![Vec3::splat(0.1)]] {
            let got = tree.nearest_all(&queries);
            for (k, q) in queries.iter().enumerate() {
                let (best, d2) = points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i as u32, (*p - *q).length_squared()))
                    .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
                    .unwrap();
                assert!((got.dist2[k] - d2).abs() <= 1e-7 * d2.max(1e-6), "query {k}");
                assert!(got.index[k] == best || (points[got.index[k] as usize] - *q).length_squared() == d2);
            }
        }
    }
}
