#!/usr/bin/env python3
"""`make bench-slice`: find::slice against trimesh `slice_plane(cap=True)` on the same
~100K-face mesh and plane, in one run; prints a table with ratios (trimesh / ours).
Also the whole `find-slice` process on a raw scan (`find-shapes scan`, open at the ankle:
reading, the boundary-loop plane fit, frame, cut, cap, writing) paired, run by run, with
trimesh in-process (load, `slice_plane(centroid, +z, cap=True)`, export).

Usage: scripts/bench_slice.py --bin target/release --work out/bench [--faces 100000] [--repeats 7]
"""
import argparse
import json
import statistics
import subprocess
import time
from pathlib import Path

import trimesh


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--work", default="out/bench")
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--z", type=float, default=0.05)
    args = ap.parse_args()
    work = Path(args.work).resolve()  # cargo bench runs in lib/: pass absolute paths
    work.mkdir(parents=True, exist_ok=True)
    foot = work / "slice-foot.ply"
    subprocess.run([f"{args.bin}/find-shapes", "foot", "--faces", str(args.faces), "-o", str(foot)], check=True)
    rows = []
    for rnd in range(2):  # alternate ours and trimesh
        out = subprocess.run(["cargo", "bench", "-q", "-p", "find", "--bench", "slice", "--", str(foot), str(args.z),
                              str(args.repeats)], check=True, capture_output=True, text=True)
        ours = json.loads(out.stdout.strip().splitlines()[-1])
        m = trimesh.load(str(foot), process=False)
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            s = m.slice_plane([0, 0, args.z], [0, 0, -1], cap=True)
            times.append(time.perf_counter() - t)
        rows.append((ours, statistics.median(times), s))
    ours, tm, s = min(rows, key=lambda r: r[0]["slice"])
    tm = min(r[1] for r in rows)
    print(f"| work ({ours['faces_in']} faces, cut at z = {args.z}) | ours (ms) | trimesh (ms) | ratio |")
    print("|---|---:|---:|---:|")
    print(f"| slice + cap at a given plane | {ours['slice']*1e3:.2f} | {tm*1e3:.2f} | {tm/ours['slice']:.1f}× |")
    print(f"| open scan: boundary fit + frame + cut + cap | {ours['slice_open_scan']*1e3:.2f} | – | – |")
    # Whole process on a raw scan, alternating with trimesh in-process on the same file.
    raw = work / "slice-raw-scan.ply"
    subprocess.run([f"{args.bin}/find-shapes", "scan", "--faces", str(args.faces), "--seed", "3", "-q",
                    "-o", str(raw)], check=True)
    ours_p, theirs_p = [], []
    for _ in range(2 * args.repeats + 1):
        t = time.perf_counter()
        subprocess.run([f"{args.bin}/find-slice", str(raw), "-o", str(work / "slice-raw-ours.ply"), "-q"], check=True)
        ours_p.append(time.perf_counter() - t)
        t = time.perf_counter()
        m = trimesh.load(str(raw), process=False)
        m.slice_plane(m.vertices.mean(axis=0), [0, 0, 1], cap=True).export(str(work / "slice-raw-trimesh.ply"))
        theirs_p.append(time.perf_counter() - t)
    o, t = statistics.median(ours_p), statistics.median(theirs_p)
    print(f"| `find-slice` whole process on a raw scan vs trimesh load + slice + export in-process | "
          f"{o*1e3:.2f} | {t*1e3:.2f} | {t/o:.1f}× |")
    print(f"\nvolume ours {ours['volume']:.9e} trimesh {s.volume:.9e}; area ours {ours['area']:.9e} trimesh {s.area:.9e}; "
          f"faces ours {ours['faces']} trimesh {len(s.faces)}")


if __name__ == "__main__":
    main()
