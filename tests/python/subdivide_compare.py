"""Reference side of tests/subdivide.rs and tests/distance.rs: pymeshlab on meshes the
Rust tests write as NPY arrays (`NAME_pos.npy`: float32 N×3, `NAME_faces.npy`: int64 F×3),
results printed as one JSON object.

Usage:
  subdivide_compare.py subdivide DIR loop|midpoint ITERATIONS
        subdivide DIR/in with pymeshlab (threshold 0, every parameter passed), match our
        result DIR/out by nearest neighbour and compare positions and faces
  subdivide_compare.py hausdorff DIR
        pymeshlab's get_hausdorff_distance of DIR/a against DIR/b and back, vertex samples
"""
import json
import sys
import time

import numpy as np
import pymeshlab as ml
from scipy.spatial import cKDTree


def read(d, name):
    v = np.load(f"{d}/{name}_pos.npy").astype(np.float64)
    f = np.load(f"{d}/{name}_faces.npy").astype(np.int32)
    return v, f


def canonical(faces):
    """Rotate each triangle to start at its smallest index (orientation kept), sort rows."""
    faces = np.asarray(faces, dtype=np.int64)
    r = np.argmin(faces, axis=1)
    rows = np.arange(len(faces))
    c = np.stack([faces[rows, r], faces[rows, (r + 1) % 3], faces[rows, (r + 2) % 3]], axis=1)
    return c[np.lexsort(c.T[::-1])]


def subdivide(d, scheme, iterations):
    v, f = read(d, "in")
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(v, f))
    t0 = time.perf_counter()
    if scheme == "loop":
        ms.meshing_surface_subdivision_loop(
            loopweight="Loop", iterations=iterations, threshold=ml.PercentageValue(0), selected=False
        )
    else:
        ms.meshing_surface_subdivision_midpoint(
            iterations=iterations, threshold=ml.PercentageValue(0), selected=False
        )
    seconds = time.perf_counter() - t0
    m = ms.current_mesh()
    pv, pf = m.vertex_matrix(), m.face_matrix()
    ov, of = read(d, "out")
    dist, idx = cKDTree(pv).query(ov)
    bijective = len(np.unique(idx)) == len(ov) == len(pv)
    faces_equal = bool(bijective and len(of) == len(pf) and np.array_equal(canonical(idx[of]), canonical(pf)))
    n_old = len(v)
    # pymeshlab splits only edges longer than the threshold, so with threshold 0 it keeps
    # zero-length edges whole; we split every edge. Count those edges and their faces.
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.sort(e, axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    zero = np.linalg.norm(v[uniq[:, 0]] - v[uniq[:, 1]], axis=1) == 0
    back, _ = cKDTree(ov).query(pv)
    print(json.dumps({
        "pm_vertices": int(len(pv)), "pm_faces": int(len(pf)),
        "ours_vertices": int(len(ov)), "ours_faces": int(len(of)),
        "max_position_diff": float(dist.max()), "bijective": bool(bijective),
        "faces_equal": faces_equal,
        "old_vertices_in_place": bool(np.array_equal(idx[:n_old], np.arange(n_old))),
        "pymeshlab_seconds": seconds,
        "zero_length_edges": int(zero.sum()), "zero_length_edge_faces": int(count[zero].sum()),
        "pm_to_ours_max_diff": float(back.max()),
    }))


def hausdorff(d):
    out = {}
    a, b = read(d, "a"), read(d, "b")
    for key, (src, dst) in {"a_to_b": (a, b), "b_to_a": (b, a)}.items():
        ms = ml.MeshSet()
        ms.add_mesh(ml.Mesh(*src))  # id 0: sampled
        ms.add_mesh(ml.Mesh(*dst))  # id 1: target
        r = ms.get_hausdorff_distance(
            sampledmesh=0, targetmesh=1, savesample=False, samplevert=True, sampleedge=False,
            samplefauxedge=False, sampleface=False, samplenum=len(src[0]),
            maxdist=ml.PercentageValue(100),
        )
        out[key] = {"min": r["min"], "max": r["max"], "mean": r["mean"], "rms": r["RMS"],
                    "samples": int(r["n_samples"])}
    print(json.dumps(out))


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "subdivide":
        subdivide(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    elif mode == "hausdorff":
        hausdorff(sys.argv[2])
    else:
        sys.exit(f"unknown mode {mode}")
