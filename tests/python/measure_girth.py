"""Girths computed independently of find-measure, for tests/measure.rs: trimesh cuts the
mesh by each plane find-measure reports, and scipy's convex hull of the section (projected
onto the plane) gives the tape length. Also writes the mesh as trimesh exports it (binary
STL, binary PLY), scaled to millimetres, so find-measure reads files it did not make.

    measure_girth.py MESH REPORT.json   print {"ball_girth": m, "instep_girth": m}
    measure_girth.py export MESH OUTDIR write OUTDIR/{foot.stl, foot.ply, foot-mm.ply}
"""
import json
import os
import sys

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

if sys.argv[1] == "export":
    m = trimesh.load(sys.argv[2], process=False, force="mesh")
    out = sys.argv[3]
    os.makedirs(out, exist_ok=True)
    m.export(os.path.join(out, "foot.stl"))
    m.export(os.path.join(out, "foot.ply"))
    mm = m.copy()
    mm.apply_scale(1000.0)
    mm.export(os.path.join(out, "foot-mm.ply"))
    print(json.dumps({"written": 3}))
    sys.exit(0)

mesh = trimesh.load(sys.argv[1], process=False, force="mesh")
report = json.load(open(sys.argv[2]))
out = {}
for name, g in report["girths"].items():
    origin = np.array(g["point"])
    normal = np.array(g["normal"])
    section = mesh.section(plane_origin=origin, plane_normal=normal)
    pts = np.asarray(section.vertices)
    # An orthonormal basis of the plane; the hull's "area" in 2D is its perimeter.
    u = np.cross(normal, [0.0, 0.0, 1.0] if abs(normal[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    uv = np.stack([(pts - origin) @ u, (pts - origin) @ v], axis=1)
    out[name] = float(ConvexHull(uv).area)
print(json.dumps(out))
