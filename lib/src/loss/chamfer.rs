//! Symmetric chamfer distance between two point clouds, differentiable in both.

use super::{check_points, indices, points_of, row_norm2, safe_sqrt};
use crate::error::{Error, Result};
use crate::geometry::PointTree;
use candle_core::Tensor;

pub use crate::geometry::ChamferDistance;

/// Symmetric chamfer between `pred` `[N, 3]` and `target` `[M, 3]` (F32 or F64, same
/// dtype): the mean over `pred` of φ(distance to its nearest `target` point) plus the mean
/// over `target` of φ(distance to its nearest `pred` point), with φ(d) = d² or d.
///
/// Nearest neighbours are found on the values (two kiddo KD-trees, built once per call,
/// queries in parallel); the distances are then computed in candle on the matched pairs,
/// so gradients reach both inputs (PyTorch3D's convention: the argmin is constant).
/// Returns a scalar. Fails for empty clouds, shape or dtype mismatches and non-finite points.
pub fn chamfer(pred: &Tensor, target: &Tensor, distance: ChamferDistance) -> Result<Tensor> {
    let n = check_points(pred, "the predicted points")?;
    let m = check_points(target, "the target points")?;
    if pred.dtype() != target.dtype() {
        return Err(Error::invalid_argument(format!(
            "the predicted points are {:?} and the target points {:?}",
            pred.dtype(),
            target.dtype()
        ))
        .with_fix("pass both clouds in the same dtype"));
    }
    if n == 0 || m == 0 {
        return Err(Error::invalid_argument(format!("chamfer between {n} and {m} points: a cloud is empty"))
            .with_fix("sample at least one point on each mesh"));
    }
    let (p, t) = (points_of(pred)?, points_of(target)?);
    let (tree_p, tree_t) = rayon::join(|| PointTree::new(&p), || PointTree::new(&t));
    let (tree_p, tree_t) =
        (tree_p.map_err(|e| e.at("the predicted points"))?, tree_t.map_err(|e| e.at("the target points"))?);
    let (p_to_t, t_to_p) = rayon::join(|| tree_t.nearest_all(&p), || tree_p.nearest_all(&t));
    let idx_pt = indices(&p_to_t.index, pred)?;
    let idx_tp = indices(&t_to_p.index, pred)?;
    (|| {
        let diff_p = (pred - target.index_select(&idx_pt, 0)?)?;
        let diff_t = (target - pred.index_select(&idx_tp, 0)?)?;
        match distance {
            // Mean of squared norms = sum of all squared coordinates / n.
            ChamferDistance::Squared => {
                diff_p.sqr()?.sum_all()?.affine(1.0 / n as f64, 0.0)?
                    + diff_t.sqr()?.sum_all()?.affine(1.0 / m as f64, 0.0)?
            }
            ChamferDistance::Euclidean => {
                safe_sqrt(&row_norm2(&diff_p)?)?.mean_all()? + safe_sqrt(&row_norm2(&diff_t)?)?.mean_all()?
            }
        }
    })()
    .map_err(Error::from)
}
