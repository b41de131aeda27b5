"""A PCA model folder (find-train pca) as numpy reads it, as JSON.

Usage: pca_check.py MODEL

- components: B from components.npy [B, V, 3];
- max_offdiag_cosine: the largest |cos| between two different components (they are
  orthogonal directions of R^{3V});
- max_code_mean / max_code_variance_error: the training coefficients (shape.npy [N, B])
  have mean 0 and sample variance 1 per component (unit σ);
- explained_descending / explained_sum: pca.json's variance fractions.
"""
import json
import sys

import numpy as np

d = sys.argv[1]
c = np.load(f"{d}/components.npy").astype(np.float64)
b = c.shape[0]
flat = c.reshape(b, -1)
unit = flat / np.linalg.norm(flat, axis=1, keepdims=True)
cos = unit @ unit.T
off = np.abs(cos - np.eye(b)).max()
z = np.load(f"{d}/shape.npy").astype(np.float64)
info = json.load(open(f"{d}/pca.json"))
ev = np.array(info["explained_variance"])
print(json.dumps({
    "components": int(b),
    "max_offdiag_cosine": float(off),
    "max_code_mean": float(np.abs(z.mean(axis=0)).max()),
    "max_code_variance_error": float(np.abs(z.var(axis=0, ddof=1) - 1.0).max()),
    "explained_descending": bool(np.all(np.diff(ev) <= 1e-12)),
    "explained_sum": float(ev.sum()),
}))
