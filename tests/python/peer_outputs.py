"""What trimesh and pymeshlab read from one of our output files, for tests/io.rs.

  peer_outputs.py MESH OUTDIR [SIDECAR …]   print {"trimesh": {...}, "pymeshlab": {...}} as JSON and
                                save the arrays each read in OUTDIR:
    tm_v.npy, tm_f.npy   trimesh's vertices and faces (process=False)
    tm_c.npy             its vertex colours (RGBA uint8), when it shows the mesh by colour
    tm_uv.npy            its per-vertex UVs, when it shows the mesh by texture
    ml_c.npy             pymeshlab's vertex colours (RGBA in 0-1), when it has them
    ml_wuv.npy           pymeshlab's per-corner (wedge) UVs, F*3 x 2, when it has them
    ml_q.npy             pymeshlab's per-vertex scalar (PLY `quality`), when it has one
  trimesh also reports the mesh loaded with merge_tex=True (what its users do with a
  per-triangle texture atlas), the PLY face properties it keeps in metadata['_ply_raw'],
  and the texture image's size; pymeshlab its texture names. Each SIDECAR is read as a
  user would: an .npy with numpy (its list of values), a .csv with the csv module (the
  rows as {column: cell}).
"""
import csv
import json
import sys

import numpy as np
import pymeshlab
import trimesh


def load(path, **kw):
    # process=False keeps the per-corner UVs right (maintain_order=True would not).
    m = trimesh.load(path, process=False, **kw)
    if isinstance(m, trimesh.Scene):
        (m,) = m.geometry.values()
    return m


def main():
    path, out = sys.argv[1], sys.argv[2]
    m = load(path)
    tm = {"vertices": len(m.vertices), "faces": len(m.faces), "kind": m.visual.kind}
    np.save(f"{out}/tm_v.npy", np.asarray(m.vertices, dtype=np.float64))
    np.save(f"{out}/tm_f.npy", np.asarray(m.faces, dtype=np.int64))
    if m.visual.kind == "vertex":
        np.save(f"{out}/tm_c.npy", np.asarray(m.visual.vertex_colors, dtype=np.uint8))
    if m.visual.kind == "texture":
        np.save(f"{out}/tm_uv.npy", np.asarray(m.visual.uv, dtype=np.float64))
        image = getattr(m.visual.material, "image", None)
        if image is None:
            image = getattr(m.visual.material, "baseColorTexture", None)
        tm["image"] = list(image.size) if image is not None else None
    raw = m.metadata.get("_ply_raw", {}).get("face", {}).get("data")
    if raw is not None:
        names = raw.dtype.names if hasattr(raw, "dtype") else list(raw.keys())
        tm["ply_face_properties"] = [n for n in names if n != "vertex_indices"]
        if "cap" in names:
            tm["ply_cap"] = np.flatnonzero(np.asarray(raw["cap"]).ravel()).tolist()
    merged = trimesh.load(path, merge_tex=True, merge_norm=True)
    if isinstance(merged, trimesh.Scene):
        (merged,) = merged.geometry.values()
    tm["merged_vertices"] = len(merged.vertices)
    tm["merged_bodies"] = int(merged.body_count)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    ml = ms.current_mesh()
    info = {
        "vertices": ml.vertex_number(),
        "faces": ml.face_number(),
        "vertex_color": bool(ml.has_vertex_color()),
        "wedge_uv": bool(ml.has_wedge_tex_coord()),
        "vertex_uv": bool(ml.has_vertex_tex_coord()),
        "textures": sorted(ml.textures().keys()),
    }
    if info["vertex_color"]:
        np.save(f"{out}/ml_c.npy", ml.vertex_color_matrix())
    if info["wedge_uv"]:
        np.save(f"{out}/ml_wuv.npy", ml.wedge_tex_coord_matrix())
    info["vertex_scalar"] = bool(ml.has_vertex_scalar())
    if info["vertex_scalar"]:
        np.save(f"{out}/ml_q.npy", ml.vertex_scalar_array())
    sidecars = {}
    for side in sys.argv[3:]:
        if side.endswith(".npy"):
            sidecars[side] = np.load(side).tolist()
        else:
            with open(side, newline="") as f:
                sidecars[side] = list(csv.DictReader(f))
    print(json.dumps({"trimesh": tm, "pymeshlab": info, "sidecars": sidecars}))


if __name__ == "__main__":
    main()
