"""PyTorch3D's mesh Laplacian smoothing and edge losses, in numpy, as JSON.

Usage: cot_laplacian.py POS.npy FACES.npy

A numpy transcription of pytorch3d.loss.mesh_laplacian_smoothing (methods "cot" and
"uniform", pytorch3d.ops.cot_laplacian with eps = 1e-12) and mesh_edge_loss
(target_length = 0) for one mesh, in float64. Prints {"cot": loss, "uniform": loss,
"edge": loss, "delta_cot": [[x, y, z], ...]}.
"""
import json
import sys

import numpy as np

v = np.load(sys.argv[1]).astype(np.float64)
f = np.load(sys.argv[2]).astype(np.int64)
n = len(v)

# cot_laplacian: side lengths, Heron area with the clamp, cotangents / 4.
v0, v1, v2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
A = np.linalg.norm(v1 - v2, axis=1)
B = np.linalg.norm(v0 - v2, axis=1)
C = np.linalg.norm(v0 - v1, axis=1)
s = 0.5 * (A + B + C)
area = np.sqrt(np.clip(s * (s - A) * (s - B) * (s - C), 1e-12, None))
A2, B2, C2 = A * A, B * B, C * C
cot = np.stack([(B2 + C2 - A2) / area, (A2 + C2 - B2) / area, (A2 + B2 - C2) / area], axis=1) / 4.0
ii = f[:, [1, 2, 0]].reshape(-1)
jj = f[:, [2, 0, 1]].reshape(-1)
L = np.zeros((n, n))
np.add.at(L, (ii, jj), cot.reshape(-1))
L = L + L.T

# "cot": row-normalise, rows with sum <= 0 keep the raw sum.
norm_w = L.sum(axis=1)
pos = norm_w > 0
norm_w[pos] = 1.0 / norm_w[pos]
delta = L @ v * norm_w[:, None] - v
cot_loss = np.linalg.norm(delta, axis=1).mean()

# Unique edges, for "uniform" (laplacian_packed) and the edge loss.
e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
e = np.unique(np.sort(e, axis=1), axis=0)
deg = np.zeros(n)
np.add.at(deg, e[:, 0], 1)
np.add.at(deg, e[:, 1], 1)
inv = np.where(deg > 0, 1.0 / np.maximum(deg, 1), 0.0)
Lu = -np.eye(n)
Lu[e[:, 0], e[:, 1]] = inv[e[:, 0]]
Lu[e[:, 1], e[:, 0]] = inv[e[:, 1]]
uniform_loss = np.linalg.norm(Lu @ v, axis=1).mean()
edge_loss = (np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) ** 2).mean()

print(json.dumps({"cot": cot_loss, "uniform": uniform_loss, "edge": edge_loss, "delta_cot": delta.tolist()}))
