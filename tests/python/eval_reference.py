"""The metrics of find-eval computed independently, as JSON.

Usage: eval_reference.py DIR   (DIR holds pred_pos.npy, pred_faces.npy, truth_pos.npy,
truth_faces.npy and the samples pred_samples.npy, truth_samples.npy, float32 N×3)

- chamfer_sq_mm2: FIND's chamfer (PyTorch3D's chamfer_distance): squared distances from each
  sample to the nearest sample of the other cloud (scipy cKDTree), mean per cloud, both summed,
  ×1e6.
- pred_to_truth_mm / truth_to_pred_mm: mean, max and RMS distance from each cloud's samples to
  the other mesh's surface, mm; chamfer_mm their mean. Exact: trimesh's per-triangle
  closest point (trimesh.triangles.closest_point) against every triangle, the minimum taken.
  trimesh.proximity.closest_point is not used: its candidate search (trimesh 5.2.5) returned a
  farther triangle for 186 of 4,000 points on a 3K-face foot (by up to 0.03 mm).
"""
import json
import sys

import numpy as np
import trimesh
from scipy.spatial import cKDTree

d = sys.argv[1]
load = lambda n: np.load(f"{d}/{n}.npy").astype(np.float64)
pred = trimesh.Trimesh(load("pred_pos"), np.load(f"{d}/pred_faces.npy"), process=False)
truth = trimesh.Trimesh(load("truth_pos"), np.load(f"{d}/truth_faces.npy"), process=False)
a, b = load("pred_samples"), load("truth_samples")
sq = (np.square(cKDTree(b).query(a)[0]).mean() + np.square(cKDTree(a).query(b)[0]).mean()) * 1e6


def to_surface(points, mesh, chunk=32):
    tri = mesh.triangles
    dist = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        q = np.repeat(p, len(tri), axis=0)
        c = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)), q)
        dist[s:s + chunk] = np.linalg.norm(c - q, axis=1).reshape(len(p), len(tri)).min(axis=1)
    dist = dist * 1e3
    return {"mean": float(dist.mean()), "max": float(dist.max()), "rms": float(np.sqrt(np.square(dist).mean()))}


pt, tp = to_surface(a, truth), to_surface(b, pred)
print(json.dumps({"chamfer_sq_mm2": float(sq), "pred_to_truth_mm": pt, "truth_to_pred_mm": tp,
                  "chamfer_mm": 0.5 * (pt["mean"] + tp["mean"])}))
