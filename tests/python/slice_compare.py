"""Slices a mesh with trimesh `slice_plane(cap=True)` and prints its measures as JSON.

Usage: slice_compare.py MESH ox oy oz nx ny nz
Keeps the part on the side the normal points to (trimesh's convention): pass the plane's
normal pointing into the foot.
"""
import json
import sys

import numpy as np
import trimesh

m = trimesh.load(sys.argv[1], process=False, force="mesh")
m.merge_vertices()
origin = np.array([float(x) for x in sys.argv[2:5]])
normal = np.array([float(x) for x in sys.argv[5:8]])
s = m.slice_plane(origin, normal, cap=True)
s.merge_vertices()
on_plane = np.abs((s.vertices - origin) @ normal) < 1e-7
cap = on_plane[s.faces].all(axis=1)
print(json.dumps({
    "faces": int(len(s.faces)),
    "area": float(s.area),
    "volume": float(s.volume),
    "watertight": bool(s.is_watertight and s.is_winding_consistent),
    "cap_faces": int(cap.sum()),
    "cap_area": float(s.area_faces[cap].sum()),
    "cap_normal_min": float((s.face_normals[cap] @ -normal).min()) if cap.any() else None,
}))
