"""Prints trimesh's measures of one mesh as JSON: counts, area, volume, topology, normals."""
import json
import sys

import numpy as np
import trimesh

m = trimesh.load(sys.argv[1], process=False, force="mesh")
edges = m.edges_sorted
unique, counts = np.unique(edges, axis=0, return_counts=True)
components = trimesh.graph.connected_components(m.face_adjacency, nodes=np.arange(len(m.faces)), min_len=1)
print(json.dumps({
    "vertices": int(len(m.vertices)),
    "faces": int(len(m.faces)),
    "area": float(m.area),
    "volume": float(m.volume),
    "watertight": bool(m.is_watertight and m.is_winding_consistent),
    "euler": int(m.euler_number),
    "components": int(len(components)),
    "edges": int(len(unique)),
    "boundary_edges": int((counts == 1).sum()),
    "normals": m.vertex_normals.ravel().tolist(),
}))
