"""Chamfer distances between two point sets with scipy's cKDTree, as JSON.

Usage: chamfer.py A.txt B.txt [TRIM]   (points as text, one `x y z` per line)

For each of `squared` and `euclidean`: `forward` (mean over A of the distance to the
nearest point of B, squared or not) and `backward` (B to A). With TRIM = f > 0, each
direction keeps only the ceil((1 - f) n) smallest distances.
"""
import json
import math
import sys

import numpy as np
from scipy.spatial import cKDTree

a = np.loadtxt(sys.argv[1], dtype=np.float64, ndmin=2)
b = np.loadtxt(sys.argv[2], dtype=np.float64, ndmin=2)
trim = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
d_ab, _ = cKDTree(b).query(a, k=1)
d_ba, _ = cKDTree(a).query(b, k=1)


def kept(d):
    k = max(1, min(len(d), math.ceil((1.0 - trim) * len(d)))) if trim > 0 else len(d)
    return np.sort(d)[:k]


out = {}
for name, f in (("squared", np.square), ("euclidean", lambda d: d)):
    out[name] = {"forward": float(f(kept(d_ab)).mean()), "backward": float(f(kept(d_ba)).mean())}
print(json.dumps(out))
