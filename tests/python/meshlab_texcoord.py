"""Convert a textured OBJ to a PLY with MeshLab's per-corner (wedge) texcoord, for tests/io.rs.

  meshlab_texcoord.py IN.obj OUT.ply
"""
import sys

import pymeshlab

ms = pymeshlab.MeshSet()
ms.load_new_mesh(sys.argv[1])
ms.save_current_mesh(sys.argv[2], binary=True, save_wedge_texcoord=True, save_vertex_color=False,
                     save_textures=False)
m = ms.current_mesh()
print(f'{{"vertices": {m.vertex_number()}, "faces": {m.face_number()}}}')
