"""Mesh I/O cross-check with trimesh, for tests/io.rs.

  trimesh_io.py load MESH OUTDIR   load MESH with trimesh (process=False) and save what it
                                   read as OUTDIR/{v,f,c,corners}.npy (c: uint8 RGBA vertex
                                   colours, when present); print {"vertices", "faces", "colors"}
  trimesh_io.py export OUTDIR      build a coloured icosphere, export it with trimesh as
                                   binary PLY, ascii PLY and OBJ into OUTDIR, save its arrays
                                   as {v,f,c}.npy and print the file names
  trimesh_io.py scale MESH F OUT   load MESH, scale it by F and export it as OUT (the format
                                   from OUT's extension): a scan in other units that trimesh wrote
  trimesh_io.py time MESH N        seconds per load and per export of MESH (best of N)
"""
import json
import sys
import time

import numpy as np
import trimesh


def load(path):
    m = trimesh.load(path, process=False, maintain_order=True)
    if isinstance(m, trimesh.Scene):
        # One geometry per file here; to_mesh() would copy the visuals, which fails for
        # some texture-less materials.
        (m,) = m.geometry.values()
    return m


def main():
    mode = sys.argv[1]
    if mode == "load":
        m = load(sys.argv[2])
        d = sys.argv[3]
        np.save(f"{d}/v.npy", np.asarray(m.vertices, dtype=np.float64))
        np.save(f"{d}/f.npy", np.asarray(m.faces, dtype=np.int64))
        np.save(f"{d}/corners.npy", np.asarray(m.vertices[m.faces], dtype=np.float64).reshape(-1, 3))
        colors = False
        if m.visual.kind == "vertex":
            np.save(f"{d}/c.npy", np.asarray(m.visual.vertex_colors, dtype=np.uint8))
            colors = True
        print(json.dumps({"vertices": len(m.vertices), "faces": len(m.faces), "colors": colors}))
    elif mode == "export":
        d = sys.argv[2]
        m = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
        rng = np.random.default_rng(7)
        rgba = rng.integers(0, 256, size=(len(m.vertices), 4), dtype=np.uint8)
        rgba[:, 3] = 255
        m.visual.vertex_colors = rgba
        m.export(f"{d}/tm_bin.ply", encoding="binary")
        m.export(f"{d}/tm_ascii.ply", encoding="ascii")
        m.export(f"{d}/tm.obj")
        np.save(f"{d}/v.npy", np.asarray(m.vertices, dtype=np.float64))
        np.save(f"{d}/f.npy", np.asarray(m.faces, dtype=np.int64))
        np.save(f"{d}/c.npy", rgba)
        print(json.dumps({"files": ["tm_bin.ply", "tm_ascii.ply", "tm.obj"], "vertices": len(m.vertices)}))
    elif mode == "scale":
        m = load(sys.argv[2])
        m.apply_scale(float(sys.argv[3]))
        m.export(sys.argv[4])
        print(json.dumps({"faces": len(m.faces)}))
    elif mode == "time":
        path, n = sys.argv[2], int(sys.argv[3])
        ext = path.rsplit(".", 1)[1]
        best_load = best_export = float("inf")
        for _ in range(n):
            t = time.perf_counter()
            m = load(path)
            best_load = min(best_load, time.perf_counter() - t)
            t = time.perf_counter()
            if ext == "ply":
                trimesh.exchange.ply.export_ply(m, encoding="binary")
            else:
                trimesh.exchange.obj.export_obj(m)
            best_export = min(best_export, time.perf_counter() - t)
        print(json.dumps({"load_s": best_load, "export_s": best_export, "faces": len(m.faces)}))
    else:
        raise SystemExit(f"unknown mode {mode}")


main()
