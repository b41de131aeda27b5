"""findfoot's meshes against trimesh, pymeshlab and numpy, and its errors (tests/package.rs).

usage: package_io.py DIR

Builds meshes in numpy, writes and reads them through findfoot, trimesh and pymeshlab in
every format, and prints JSON: what each reader saw and every error's type and message.
"""

import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pymeshlab
import trimesh

import findfoot as ff


def err(f):
    try:
        f()
    except Exception as e:  # noqa: BLE001 - the test reads the type and message
        return {"type": type(e).__name__, "mro": [c.__name__ for c in type(e).__mro__], "message": str(e)}
    return None


def main(d: Path):
    out = {}
    # A mesh made in numpy: an icosphere from trimesh, colours, normals, a face mask, a
    # label, a float attribute, keypoints.
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    v, f = np.asarray(ico.vertices), np.asarray(ico.faces)
    rng = np.random.default_rng(7)
    colours = rng.integers(0, 256, size=(len(v), 3), dtype=np.uint8)
    m = ff.Mesh(v, f, colors=colours, normals=ico.vertex_normals)
    cap = v[f].mean(axis=1)[:, 2] > 0.05
    m.set_face_mask("cap", cap)
    labels = (np.arange(len(f)) % 5).astype(np.int32)
    m.set_face_attribute("part", labels)
    m.set_vertex_attribute("weight", np.linspace(0, 1, len(v), dtype=np.float32))
    m.keypoints = {"big toe": 3, "heel": 40}
    out["repr"] = repr(m)
    out["area_gap"] = abs(m.area - ico.area)
    out["volume_gap"] = abs(m.volume - ico.volume)
    out["colors_float_gap"] = float(np.abs(m.colors - colours / 255.0).max())
    out["faces_dtype"] = str(m.faces.dtype)
    out["vertices_dtype"] = str(m.vertices.dtype)

    # PLY through findfoot, read by trimesh and pymeshlab.
    ply = d / "ico.ply"
    written = ff.write_mesh(m, ply, sidecars=True)
    out["written"] = sorted(p.name for p in written)
    out["folder"] = sorted(os.listdir(d))
    t = trimesh.load(str(ply), process=False)
    out["ply_trimesh_vertices"] = float(np.abs(np.asarray(t.vertices) - v).max())
    out["ply_trimesh_faces_equal"] = bool(np.array_equal(np.asarray(t.faces), f))
    out["ply_trimesh_colours_equal"] = bool(np.array_equal(np.asarray(t.visual.vertex_colors)[:, :3], colours))
    raw = t.metadata.get("_ply_raw", {}).get("face", {}).get("data", None)
    out["ply_trimesh_cap_equal"] = bool(raw is not None and np.array_equal(np.asarray(raw["cap"]).astype(bool), cap))
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(ply))
    pm = ms.current_mesh()
    out["ply_pymeshlab_vertices"] = float(np.abs(pm.vertex_matrix() - v).max())
    out["ply_pymeshlab_colours"] = float(np.abs(pm.vertex_color_matrix()[:, :3] - colours / 255.0).max())
    out["sidecar_cap_equal"] = bool(np.array_equal(np.load(d / "ico.cap.npy"), np.flatnonzero(cap)))
    back = ff.read_mesh(ply)
    out["ply_back_vertices"] = float(np.abs(back.vertices - v).max())
    out["ply_back_colours_equal"] = bool(np.array_equal(np.round(back.colors * 255).astype(np.uint8), colours))
    out["ply_back_cap_equal"] = bool(np.array_equal(back.face_mask("cap"), cap))
    out["ply_back_part_equal"] = bool(np.array_equal(back.face_attributes["part"], labels))
    out["ply_back_part_dtype"] = str(back.face_attributes["part"].dtype)
    out["ply_back_weight"] = float(np.abs(back.vertex_attributes["weight"] - np.linspace(0, 1, len(v))).max())
    out["ply_back_keypoints"] = back.keypoints
    out["ply_back_normals"] = float(np.abs(back.normals - ico.vertex_normals).max())
    ascii_ply = d / "ico-ascii.ply"
    ff.write_mesh(m, ascii_ply, ascii=True)
    out["ascii_header"] = ascii_ply.read_bytes()[:20].decode("ascii", "replace")
    out["ascii_back_vertices"] = float(np.abs(ff.read_mesh(ascii_ply).vertices - v).max())

    # OBJ and STL through findfoot, read by trimesh; and the other way round.
    obj = d / "ico.obj"
    ff.write_mesh(m, obj)
    t = trimesh.load(str(obj), process=False)
    out["obj_trimesh_vertices"] = float(np.abs(np.asarray(t.vertices) - v).max())
    out["obj_trimesh_faces_equal"] = bool(np.array_equal(np.asarray(t.faces), f))
    stl = d / "ico.stl"
    ff.write_mesh(m, stl)
    t = trimesh.load(str(stl))
    out["stl_trimesh_faces"] = len(t.faces)
    out["stl_trimesh_area_gap"] = abs(t.area - ico.area)
    for ext in ("ply", "obj", "stl"):
        p = d / f"by-trimesh.{ext}"
        ico.export(str(p))
        r = ff.read_mesh(p)
        out[f"trimesh_{ext}_vertices"] = r.vertex_count
        out[f"trimesh_{ext}_area_gap"] = abs(r.area - ico.area)
    p = d / "by-meshlab.ply"
    ms.save_current_mesh(str(p))
    r = ff.read_mesh(p)
    out["meshlab_ply_vertices"] = float(np.abs(r.vertices - v).max())

    # In memory: bytes both ways, and pickling (multiprocessing) keeps everything.
    import io
    import pickle

    t = trimesh.load(io.BytesIO(m.to_bytes("ply")), file_type="ply", process=False)
    out["bytes_trimesh_vertices"] = float(np.abs(np.asarray(t.vertices) - v).max())
    r = ff.read_mesh_bytes(ico.export(file_type="stl"), "stl")
    out["bytes_from_trimesh_area_gap"] = abs(r.area - ico.area)
    textured = ff.procedural_foot(2000)
    textured.texture = np.full((8, 8, 3), 200, np.uint8)
    for name, mesh in (("ico", m), ("foot", textured)):
        p = pickle.loads(pickle.dumps(mesh))
        same = np.array_equal(p.vertices, mesh.vertices) and np.array_equal(p.faces, mesh.faces)
        same = same and np.array_equal(p.colors, mesh.colors) and p.keypoints == mesh.keypoints
        same = same and all(np.array_equal(p.face_attributes[k], a) for k, a in mesh.face_attributes.items())
        same = same and (mesh.uvs is None or all(np.array_equal(a, b) for a, b in zip(p.uvs, mesh.uvs)))
        same = same and (mesh.texture is None or np.array_equal(p.texture, mesh.texture))
        out[f"pickle_{name}_equal"] = bool(same)

    # Long calls release the interpreter: a Python thread noting the time as it goes gets
    # on during the call. (Holding the interpreter, the call would let it run only at the
    # switch before the call starts: the first and last 20 ms are left out.)
    import threading
    import time

    seen, stop = [], threading.Event()

    def counter():
        k = 0
        while not stop.is_set():
            k += 1
            if k % 1000 == 0:
                seen.append(time.perf_counter())

    big = ff.procedural_foot(400_000)
    th = threading.Thread(target=counter)
    th.start()
    t0 = time.perf_counter()
    ff.resample(big, 2000)
    t1 = time.perf_counter()
    stop.set()
    th.join()
    out["resample_seconds"] = t1 - t0
    out["counted_during_resample"] = sum(1 for t in seen if t0 + 0.02 < t < t1 - 0.02)

    # dir(findfoot) lists the API, not json, np, dataclass or typing's names.
    out["dir_beyond_all"] = [n for n in dir(ff) if n not in ff.__all__]

    # trimesh objects both ways.
    t = ff.to_trimesh(m)
    out["to_trimesh_colours_equal"] = bool(np.array_equal(np.asarray(t.visual.vertex_colors)[:, :3], colours))
    out["to_trimesh_volume_gap"] = abs(t.volume - m.volume)
    out["to_trimesh_keypoints"] = t.metadata["keypoints"]
    b = ff.from_trimesh(t)
    out["from_trimesh_vertices"] = float(np.abs(b.vertices - v).max())
    out["from_trimesh_cap_equal"] = bool(np.array_equal(b.face_mask("cap"), cap))
    out["from_trimesh_keypoints"] = b.keypoints
    # An STL trimesh read carries its per-facet attribute word as face_attributes["stl"]:
    # not one of the mesh's attributes.
    from_stl = ff.from_trimesh(trimesh.load(str(stl)))
    out["from_trimesh_stl_attributes"] = sorted(from_stl.face_attributes)

    # Units: a millimetre copy is refused with the fix, read with units="mm", and written
    # files are metres.
    mm = ff.Mesh(v * 1000.0, f)
    mm_file = d / "mm.stl"
    ff.write_mesh(mm, mm_file)
    out["mm_refused"] = err(lambda: ff.read_mesh(mm_file))
    back_mm = ff.read_mesh(mm_file, units="mm")
    out["mm_read_area_gap"] = abs(back_mm.area - m.area)
    out["mm_read_extent_m"] = float(np.ptp(back_mm.vertices, axis=0).max())
    out["mm_slice_refused"] = err(lambda: ff.slice(mm))
    # units= on the functions that take a mesh as the tools take a file (--units): a
    # millimetre foot measured, a millimetre scan sliced, as their metre copies are.
    foot = ff.procedural_foot(4000)
    foot_mm = ff.Mesh(foot.vertices * 1000.0, foot.faces)
    out["units_measure_gap_mm"] = abs(
        ff.measure(foot_mm, units="mm")["foot_length_mm"] - ff.measure(foot)["foot_length_mm"]
    )
    scan, _ = ff.procedural_scan(20000, seed=2)
    scan_mm = ff.Mesh(scan.vertices * 1000.0, scan.faces)
    a, b = ff.slice(scan_mm, units="mm").mesh, ff.slice(ff.Mesh(scan.vertices, scan.faces)).mesh
    out["units_slice_gap_m"] = float(np.abs(a.vertices - b.vertices).max()) if a.vertices.shape == b.vertices.shape else -1.0
    out["units_measure_refused"] = err(lambda: ff.measure(foot_mm))
    # in_metres keeps every attribute (the cap mask, the colours).
    back = ff.Mesh(foot.vertices, foot.faces, colors=foot.colors)
    back.set_face_attribute("cap", foot.face_mask("cap"))
    kept = back.in_metres("m")
    out["in_metres_keeps"] = bool(
        np.array_equal(kept.face_mask("cap"), foot.face_mask("cap")) and np.array_equal(kept.colors, back.colors)
    )

    # Lenient reading: an OBJ whose MTL is missing reads with a UserWarning, strict raises.
    bad_obj = d / "no-mtl.obj"
    bad_obj.write_text("mtllib missing.mtl\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        lenient = ff.read_mesh(bad_obj)
    out["lenient_faces"] = lenient.face_count
    out["lenient_warnings"] = [(x.category.__name__, str(x.message)) for x in w]
    out["strict_error"] = err(lambda: ff.read_mesh(bad_obj, strict=True))

    # Bad input: each a clear error of the right type.
    out["errors"] = {
        "missing_file": err(lambda: ff.read_mesh(d / "nope.ply")),
        "unknown_extension": err(lambda: ff.read_mesh(d / "ico.xyz")),
        "garbage": err(lambda: (d.joinpath("garbage.ply").write_bytes(b"ply\nformat nonsense\n"), ff.read_mesh(d / "garbage.ply"))),
        "face_index": err(lambda: ff.Mesh(v, f + len(v))),
        "float_faces": err(lambda: ff.Mesh(v, f.astype(float))),
        "vertex_shape": err(lambda: ff.Mesh(v[:, :2], f)),
        "nan_vertex": err(lambda: ff.Mesh(np.where(np.arange(len(v))[:, None] == 5, np.nan, v), f)),
        "colour_range": err(lambda: setattr(m, "colors", np.full((len(v), 3), 2.0))),
        "colour_rows": err(lambda: setattr(m, "colors", colours[:10])),
        "mask_length": err(lambda: m.set_face_mask("cap", cap[:-1])),
        "no_mask": err(lambda: m.face_mask("sole")),
        "keypoint_range": err(lambda: setattr(m, "keypoints", {"heel": len(v)})),
        "no_folder": err(lambda: ff.write_mesh(m, d / "missing" / "x.ply")),
        "ascii_obj": err(lambda: ff.write_mesh(m, d / "x.obj", ascii=True)),
        "resample_no_target": err(lambda: ff.resample(m)),
        "resample_method": err(lambda: ff.resample(m, 100, method="magic")),
        "slice_closed": err(lambda: ff.slice(ff.Mesh(v, f))),
        "register_far": err(lambda: ff.register(m, ff.Mesh(v * 30.0, f))),
        "register_warmup": err(lambda: ff.register(m, m, warmup=1.5)),
        "register_candidates": err(lambda: ff.register(m, m, init_candidates=0)),
        "slice_tolerance": err(lambda: ff.slice(m, tolerance=-1.0)),
        "model_missing": err(lambda: ff.Model(d / "no-model")),
    }
    # A keyword's old name is still taken, with a DeprecationWarning naming the new one.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out["errors"]["register_old_name"] = err(lambda: ff.register(m, m, candidates=0))
    out["old_name_warnings"] = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)]
    out["folder_after_errors"] = sorted(p for p in os.listdir(d) if p.startswith(".") or "tmp" in p)
    print(json.dumps(out))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
