//! Symmetric chamfer distance between two point clouds, differentiable in both.

use super::{check_points, indices, points_of, row_norm2, safe_sqrt};
use crate::error::{Error, Result};
use crate::geometry::overlap::{self, Role};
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
    chamfer_trimmed(pred, target, distance, 0.0)
}

/// [`chamfer`] with the largest `trim` fraction of the nearest distances dropped in each
/// direction (`Nearest::kept`): for partial scans, where part of the model has no scan
/// near it. `trim = 0` is [`chamfer`].
pub fn chamfer_trimmed(
    pred: &Tensor,
    target: &Tensor,
    distance: ChamferDistance,
    trim: f32,
) -> Result<Tensor> {
    chamfer_partial(pred, target, distance, trim, None)
}

/// [`chamfer_trimmed`] restricted to where a partial scan has surface: with `roles` (the
/// [`Role`] of every predicted and every target point, from the faces they were sampled
/// on), each direction keeps only the pairs [`crate::geometry::overlap::restrict`] allows
/// (no cap or fill, no match on the rim of an opening). `None` is [`chamfer_trimmed`].
pub fn chamfer_partial(
    pred: &Tensor,
    target: &Tensor,
    distance: ChamferDistance,
    trim: f32,
    roles: Option<(&[Role], &[Role])>,
) -> Result<Tensor> {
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
    if let Some((a, b)) = roles {
        if a.len() != n || b.len() != m {
            return Err(Error::invalid_argument(format!(
                "{} and {} roles for {n} predicted and {m} target points",
                a.len(),
                b.len()
            )));
        }
    }
    let (p, t) = (points_of(pred)?, points_of(target)?);
    let (tree_p, tree_t) = rayon::join(|| PointTree::new(&p), || PointTree::new(&t));
    let (tree_p, tree_t) =
        (tree_p.map_err(|e| e.at("the predicted points"))?, tree_t.map_err(|e| e.at("the target points"))?);
    let (p_to_t, t_to_p) = rayon::join(|| tree_t.nearest_all(&p), || tree_p.nearest_all(&t));
    // The kept queries and their matches (all of them without trimming).
    let kept = |n: &crate::geometry::Nearest, own: Option<(&[Role], &[Role])>| -> Vec<bool> {
        let mut k = n.kept(trim);
        if let Some((query, matched)) = own {
            overlap::restrict(&mut k, query, n, matched);
        }
        k
    };
    let (keep_p, keep_t) = (kept(&p_to_t, roles), kept(&t_to_p, roles.map(|(a, b)| (b, a))));
    let rows = |n: &crate::geometry::Nearest, keep: &[bool]| -> (Vec<u32>, Vec<u32>) {
        keep.iter().enumerate().filter(|(_, &k)| k).map(|(i, _)| (i as u32, n.index[i])).unzip()
    };
    let trimmed = trim > 0.0 || roles.is_some();
    let (mut n, mut m) = (n, m);
    let (sel_p, sel_t) = if trimmed {
        let ((rows_p, match_p), (rows_t, match_t)) = (rows(&p_to_t, &keep_p), rows(&t_to_p, &keep_t));
        (n, m) = (rows_p.len(), rows_t.len());
        (
            (Some(indices(&rows_p, pred)?), indices(&match_p, pred)?),
            (Some(indices(&rows_t, pred)?), indices(&match_t, pred)?),
        )
    } else {
        ((None, indices(&p_to_t.index, pred)?), (None, indices(&t_to_p.index, pred)?))
    };
    let pick = |t: &Tensor, rows: &Option<Tensor>| match rows {
        Some(r) => t.index_select(r, 0),
        None => Ok(t.clone()),
    };
    (|| {
        let diff_p = (pick(pred, &sel_p.0)? - target.index_select(&sel_p.1, 0)?)?;
        let diff_t = (pick(target, &sel_t.0)? - pred.index_select(&sel_t.1, 0)?)?;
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
