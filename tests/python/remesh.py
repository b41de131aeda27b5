"""Remeshes a mesh with pymeshlab, so find-measure is tried on other meshes of the same
surface than the ones find made: isotropic explicit remeshing (edges of TARGET_MM) and
quadric edge collapse decimation (to FACES faces), each filter's parameters passed explicitly.

    remesh.py MESH OUTDIR TARGET_MM FACES   write OUTDIR/isotropic.ply, OUTDIR/decimated.ply
"""
import json
import os
import sys

import pymeshlab

src, out, target_mm, faces = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
os.makedirs(out, exist_ok=True)
written = {}

ms = pymeshlab.MeshSet()
ms.load_new_mesh(src)
ms.meshing_isotropic_explicit_remeshing(
    iterations=3, adaptive=False, targetlen=pymeshlab.PureValue(target_mm * 1e-3), featuredeg=30.0
)
path = os.path.join(out, "isotropic.ply")
ms.save_current_mesh(path, save_vertex_color=False, save_face_color=False)
written["isotropic"] = ms.current_mesh().face_number()

ms = pymeshlab.MeshSet()
ms.load_new_mesh(src)
ms.meshing_decimation_quadric_edge_collapse(
    targetfacenum=faces,
    targetperc=0.0,
    qualitythr=0.3,
    preserveboundary=True,
    boundaryweight=1.0,
    preservenormal=False,
    preservetopology=True,
    optimalplacement=True,
    planarquadric=False,
)
path = os.path.join(out, "decimated.ply")
ms.save_current_mesh(path, save_vertex_color=False, save_face_color=False)
written["decimated"] = ms.current_mesh().face_number()
print(json.dumps(written))
