//! k-means: k-means++ seeding, then Lloyd's iterations, on rows of `dim` f32 values.
//!
//! Written here rather than taken from a crate: `linfa-clustering` pulls in ndarray and
//! its own RNG stack for what is forty lines over the flat rows the rest of the pipeline
//! already holds; the seeding is our seeded `StdRng`, so a seed gives the same clusters.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

/// The nearest centre of `row` and its squared distance.
pub fn nearest(row: &[f32], centres: &[f32], dim: usize) -> (usize, f32) {
    let mut best = (0, f32::INFINITY);
    for (k, c) in centres.chunks_exact(dim).enumerate() {
        let d: f32 = row.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum();
        if d < best.1 {
            best = (k, d);
        }
    }
    best
}

/// `k` centres of `rows` (flat, `dim` per row): k-means++ seeding from `seed`, then at
/// most `iterations` Lloyd steps (stopping when no assignment changes). An empty cluster
/// takes the row farthest from its centre. Returns the centres (flat) and the inertia.
pub fn kmeans(rows: &[f32], dim: usize, k: usize, iterations: usize, seed: u64) -> (Vec<f32>, f64) {
    let n = rows.len() / dim;
    assert!(n >= k && k > 0, "k-means needs at least k rows");
    let row = |i: usize| &rows[i * dim..(i + 1) * dim];
    let mut rng = StdRng::seed_from_u64(seed);
    let mut centres: Vec<f32> = row(rng.random_range(0..n)).to_vec();
    let mut d2: Vec<f32> = (0..n).into_par_iter().map(|i| nearest(row(i), &centres, dim).1).collect();
    while centres.len() < k * dim {
        let total: f64 = d2.iter().map(|&d| d as f64).sum();
        let pick = if total > 0.0 {
            let mut r = rng.random_range(0.0..total);
            let mut i = 0;
            while i + 1 < n && r >= d2[i] as f64 {
                r -= d2[i] as f64;
                i += 1;
            }
            i
        } else {
            rng.random_range(0..n)
        };
        let c = row(pick).to_vec();
        d2.par_iter_mut().enumerate().for_each(|(i, d)| {
            let e: f32 = row(i).iter().zip(&c).map(|(a, b)| (a - b) * (a - b)).sum();
            *d = d.min(e);
        });
        centres.extend(c);
    }
    let mut assign = vec![usize::MAX; n];
    let mut inertia = 0.0;
    for _ in 0..iterations.max(1) {
        let near: Vec<(usize, f32)> =
            (0..n).into_par_iter().map(|i| nearest(row(i), &centres, dim)).collect();
        inertia = near.iter().map(|p| p.1 as f64).sum();
        let changed = near.iter().zip(&assign).filter(|(a, b)| a.0 != **b).count();
        for (a, p) in assign.iter_mut().zip(&near) {
            *a = p.0;
        }
        if changed == 0 {
            break;
        }
        let mut sum = vec![0f64; k * dim];
        let mut count = vec![0usize; k];
        for (i, &a) in assign.iter().enumerate() {
            count[a] += 1;
            for (s, v) in sum[a * dim..(a + 1) * dim].iter_mut().zip(row(i)) {
                *s += *v as f64;
            }
        }
        for c in 0..k {
            if count[c] == 0 {
                let far = (0..n).max_by(|&a, &b| near[a].1.total_cmp(&near[b].1)).unwrap_or(0);
                centres[c * dim..(c + 1) * dim].copy_from_slice(row(far));
            } else {
                for j in 0..dim {
                    centres[c * dim + j] = (sum[c * dim + j] / count[c] as f64) as f32;
                }
            }
        }
    }
    (centres, inertia)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separated_blobs_are_found() {
        // Three tight blobs far apart: every row goes to its blob's centre.
        let mut rng = StdRng::seed_from_u64(3);
        let truth = [[0.0f32, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let mut rows = Vec::new();
        for i in 0..300 {
            let c = truth[i % 3];
            rows.push(c[0] + rng.random_range(-0.5..0.5));
            rows.push(c[1] + rng.random_range(-0.5..0.5));
        }
        let (centres, inertia) = kmeans(&rows, 2, 3, 50, 1);
        for t in truth {
            let (_, d) = nearest(&t, &centres, 2);
            assert!(d < 0.05, "a centre within 0.22 of {t:?} (squared distance {d})");
        }
        // Inertia: 300 rows with a variance of 1/12 per axis, 2 axes → about 50.
        assert!((inertia - 50.0).abs() < 10.0, "inertia {inertia}");
        // Same seed, same answer.
        assert_eq!(kmeans(&rows, 2, 3, 50, 1).0, centres);
    }
}
