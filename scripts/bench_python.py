#!/usr/bin/env python3
"""`make bench-python`: the Python package findfoot (release build) against trimesh and
pymeshlab in one Python process, on the same mesh: reading and writing a binary PLY,
quadric decimation to a face count, surface area, and point-to-surface distances (the
first half of find-eval's chamfer) — plus whole processes (`python -c`), since a user
waits for the import too. Prints medians and ratios (anchor / findfoot: above 1 means
findfoot is faster) and writes them as JSON.

Usage: scripts/bench_python.py --work out/bench-python [--faces 400000] [--repeats 5]
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pymeshlab
import trimesh

import findfoot as ff


def median(repeats, fn):
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def process(code, repeats):
    """Median wall time of `python -c code` (import included)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--faces", type=int, default=400_000)
    ap.add_argument("--target", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    src = a.work / "foot.ply"
    ff.write_mesh(ff.procedural_foot(a.faces), src)
    plain = a.work / "plain.ply"  # positions and faces only: what all three read alike
    foot = ff.read_mesh(src)
    ff.write_mesh(ff.Mesh(foot.vertices, foot.faces), plain)
    rows = []

    def row(name, ours, anchors):
        rows.append({"work": name, "findfoot_s": ours, **{f"{k}_s": v for k, v in anchors.items()}})

    t_ff, m = median(a.repeats, lambda: ff.read_mesh(plain))
    t_tm, tm = median(a.repeats, lambda: trimesh.load(str(plain), process=False))

    def ml_read():
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(plain))
        return ms

    t_ml, ms = median(a.repeats, ml_read)
    row("read binary PLY", t_ff, {"trimesh": t_tm, "pymeshlab": t_ml})

    t_ff, _ = median(a.repeats, lambda: ff.write_mesh(m, a.work / "ff.ply"))
    t_tm, _ = median(a.repeats, lambda: tm.export(str(a.work / "tm.ply")))
    t_ml, _ = median(a.repeats, lambda: ms.save_current_mesh(str(a.work / "ml.ply")))
    row("write binary PLY", t_ff, {"trimesh": t_tm, "pymeshlab": t_ml})

    t_ff, r = median(a.repeats, lambda: ff.resample(m, a.target, method="qem"))

    def ml_qem():
        s = pymeshlab.MeshSet()
        s.add_mesh(pymeshlab.Mesh(m.vertices, m.faces))
        t = time.perf_counter()
        s.meshing_decimation_quadric_edge_collapse(targetfacenum=a.target, qualitythr=0.3, optimalplacement=True)
        return time.perf_counter() - t, s.current_mesh().face_number()

    ml = [ml_qem() for _ in range(a.repeats)]
    row(f"QEM decimation to {a.target} faces", t_ff, {"pymeshlab": statistics.median(x[0] for x in ml)})

    t_ff, area = median(a.repeats, lambda: m.area)
    held = trimesh.Trimesh(tm.vertices, tm.faces, process=False)

    def tm_area():
        held._cache.clear()  # trimesh caches the area: time computing it
        return held.area

    t_tm, _ = median(a.repeats, tm_area)
    row("surface area (mesh in hand)", t_ff, {"trimesh": t_tm})

    small = r.mesh
    t_ff, e = median(
        a.repeats, lambda: ff.evaluate(small, m, samples=10_000, views=0)
    )
    tm_small = trimesh.Trimesh(small.vertices, small.faces, process=False)
    big = trimesh.Trimesh(m.vertices, m.faces, process=False)

    def tm_dist():
        # The same work as find-eval's distances: 10K samples of each mesh, each to the other's surface.
        ps = trimesh.sample.sample_surface(tm_small, 10_000, seed=0)[0]
        pb = trimesh.sample.sample_surface(big, 10_000, seed=1)[0]
        return trimesh.proximity.closest_point(big, ps)[1].mean(), trimesh.proximity.closest_point(tm_small, pb)[1]

    t_tm, (d_tm, _) = median(1, tm_dist)
    row("point-to-surface distances, 10K samples each way (no IoU)", t_ff, {"trimesh": t_tm})

    code_ff = f"import findfoot as ff; m = ff.read_mesh({str(plain)!r}); ff.resample(m, {a.target}, method='qem')"
    code_ml = (
        f"import pymeshlab; s = pymeshlab.MeshSet(); s.load_new_mesh({str(plain)!r}); "
        f"s.meshing_decimation_quadric_edge_collapse(targetfacenum={a.target})"
    )
    row(
        "whole process: import, read, decimate",
        process(code_ff, a.repeats),
        {"pymeshlab": process(code_ml, a.repeats)},
    )

    print(f"findfoot {ff.__version__}, {a.faces} faces, median of {a.repeats}; ratio = anchor / findfoot")
    for x in rows:
        anchors = {k[:-2]: v for k, v in x.items() if k.endswith("_s") and k != "findfoot_s"}
        ratios = ", ".join(f"{k} {v:.3f} s ({v / x['findfoot_s']:.1f}×)" for k, v in anchors.items())
        print(f"  {x['work']}: findfoot {x['findfoot_s']:.3f} s; {ratios}")
    print(f"  (decimated faces: findfoot {r.mesh.face_count}, pymeshlab {ml[0][1]}; mean distance findfoot "
          f"{e['pred_to_truth_mm']['mean']:.4f} mm, trimesh {d_tm * 1e3:.4f} mm)")
    info = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "rows": rows}
    (a.work / "bench-python.json").write_text(json.dumps(info, indent=1))


if __name__ == "__main__":
    main()
