"""Writes a mesh as STL with trimesh (binary as OUT/bin.STL, ASCII as OUT/ascii.stl) and
prints, as JSON, what trimesh reads back from each (vertices merged, as trimesh loads STL):
vertex and face counts, area, volume, bounds.

    stl_export.py MESH OUTDIR
"""
import json
import os
import sys

import trimesh

src, out = sys.argv[1], sys.argv[2]
m = trimesh.load(src, process=False, force="mesh")
os.makedirs(out, exist_ok=True)
files = {"bin.STL": trimesh.exchange.stl.export_stl(m), "ascii.stl": trimesh.exchange.stl.export_stl_ascii(m)}
result = {}
for name, data in files.items():
    path = os.path.join(out, name)
    with open(path, "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)
    r = trimesh.load(path, force="mesh")
    result[name] = {
        "vertices": int(len(r.vertices)),
        "faces": int(len(r.faces)),
        "area": float(r.area),
        "volume": float(r.volume),
        "bounds": r.bounds.tolist(),
    }
print(json.dumps(result))
