#!/usr/bin/env python3
"""`make bench-measure`: find-measure against trimesh + scipy doing the same geometric work
on the same mesh: the two girth sections (trimesh `section`, scipy `ConvexHull` of the
projected section) and the band extents behind the breadths, at the planes find-measure
reports. In-process (after loading) and as whole processes (load included), in one run,
alternating; prints a table with ratios (theirs / ours). trimesh finds no landmarks, so
its side is given the planes: it does less than find-measure, not more.

Usage: scripts/bench_measure.py --bin target/release --mesh MESH [--repeats 7]
"""
import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

WORK = r'''
import json, sys, time
import numpy as np, trimesh
from scipy.spatial import ConvexHull
def work(m, report):
    out = {}
    for name, g in report["girths"].items():
        o, n = np.array(g["point"]), np.array(g["normal"])
        pts = np.asarray(m.section(plane_origin=o, plane_normal=n).vertices)
        u = np.cross(n, [0.0, 0.0, 1.0]); u /= np.linalg.norm(u); v = np.cross(n, u)
        out[name] = ConvexHull(np.stack([(pts - o) @ u, (pts - o) @ v], 1)).area
    fr = report["frame"]
    local = (m.vertices - np.array(fr["origin"])) @ np.array([fr["x"], fr["y"], fr["z"]]).T
    l = local[:, 0].max()
    for lo, hi, zmax in ((0.6, 0.8, 0.2), (0.1, 0.25, 0.15)):
        sel = local[(local[:, 0] > lo * l) & (local[:, 0] < hi * l) & (local[:, 2] < zmax * l)]
        out[f"breadth_{lo}"] = float(np.ptp(sel[:, 1]))
    return out
'''


def median(f, n):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        r = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--mesh", required=True)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    mesh = str(Path(args.mesh).resolve())
    report = json.loads(subprocess.run([f"{args.bin}/find-measure", mesh, "--json"], check=True,
                                       capture_output=True, text=True).stdout)
    rfile = Path("/tmp/bench-measure-report.json")
    rfile.write_text(json.dumps(report))
    script = WORK + "m = trimesh.load(sys.argv[1], process=False, force='mesh')\n" \
        "print(json.dumps(work(m, json.load(open(sys.argv[2])))))\n"
    ns = {}
    exec(WORK, ns)
    m = trimesh.load(mesh, process=False, force="mesh")
    rows = []
    for _ in range(2):
        out = subprocess.run(["cargo", "bench", "-q", "-p", "find", "--bench", "measure", "--", mesh,
                              str(args.repeats)], check=True, capture_output=True, text=True)
        ours = json.loads(out.stdout.strip().splitlines()[-1])
        theirs, r = median(lambda: ns["work"](m, report), args.repeats)
        ours_proc, _ = median(lambda: subprocess.run([f"{args.bin}/find-measure", mesh, "--json"], check=True,
                                                     capture_output=True), args.repeats)
        theirs_proc, _ = median(lambda: subprocess.run([sys.executable, "-c", script, mesh, str(rfile)], check=True,
                                                       capture_output=True), args.repeats)
        rows.append((ours, theirs, ours_proc, theirs_proc, r))
    ours, theirs, ours_proc, theirs_proc, r = min(rows, key=lambda x: x[0]["measure"])
    print(f"mesh: {mesh} ({ours['faces']} faces); median of {args.repeats}, best of 2 alternating rounds")
    print(f"{'':<34} {'find':>10} {'trimesh':>10} {'ratio':>7}")
    print(f"{'in-process (after loading)':<34} {ours['measure']*1e3:8.1f}ms {theirs*1e3:8.1f}ms {theirs/ours['measure']:6.1f}x")
    print(f"{'whole process':<34} {ours_proc*1e3:8.1f}ms {theirs_proc*1e3:8.1f}ms {theirs_proc/ours_proc:6.1f}x")
    print(f"ball girth {ours['ball_girth_mm']:.2f} mm (trimesh + scipy {r['ball_girth']*1e3:.2f}), "
          f"instep girth {ours['instep_girth_mm']:.2f} mm (trimesh + scipy {r['instep_girth']*1e3:.2f})")


if __name__ == "__main__":
    main()
