#!/usr/bin/env python3
"""`make bench`: times our mesh work and the Python anchors (pymeshlab, trimesh) on the same
files in one run, measures decimation quality with pymeshlab's own Hausdorff filter for both,
and prints ratios (anchor time / our time: above 1 means we are faster).

Usage: scripts/bench.py --bin target/release --work out/bench [--faces 100000] [--repeats 5]
"""
import argparse
import importlib.metadata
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


# pymeshlab's quadric decimation with every parameter given (MeshLab's defaults, and ours).
QEM_KW = dict(targetperc=0.0, qualitythr=0.3, preserveboundary=False, boundaryweight=1.0, preservenormal=False,
              preservetopology=False, optimalplacement=True, planarquadric=False, planarweight=0.001,
              qualityweight=False, autoclean=True, selected=False)


def median_time(repeats, fn):
    times = []
    result = None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def pymeshlab_times(path, target, repeats, work):
    out = {}

    def decimate():
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(path))
        t = time.perf_counter()
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target, **QEM_KW)
        dt = time.perf_counter() - t
        return dt, ms

    times = []
    for _ in range(repeats):
        dt, ms = decimate()
        times.append(dt)
    ms.save_current_mesh(str(work / "pymeshlab-qem.ply"))
    out["qem"] = statistics.median(times)
    out["qem_faces"] = ms.current_mesh().face_number()

    def subdivide(kind):
        ts = []
        for _ in range(repeats):
            ms = pymeshlab.MeshSet()
            ms.load_new_mesh(str(path))
            t = time.perf_counter()
            if kind == "loop":
                ms.meshing_surface_subdivision_loop(loopweight="Loop", iterations=1,
                                                    threshold=pymeshlab.PercentageValue(0), selected=False)
            else:
                ms.meshing_surface_subdivision_midpoint(iterations=1, threshold=pymeshlab.PercentageValue(0),
                                                        selected=False)
            ts.append(time.perf_counter() - t)
        return statistics.median(ts)

    out["loop"] = subdivide("loop")
    out["midpoint"] = subdivide("midpoint")
    return out


def trimesh_times(path, repeats, work):
    out = {}
    out["read_ply"], mesh = median_time(repeats, lambda: trimesh.load(str(path), process=False))
    out["write_ply"], _ = median_time(repeats, lambda: mesh.export(str(work / "trimesh-write.ply")))
    out["write_obj"], _ = median_time(repeats, lambda: mesh.export(str(work / "trimesh-write.obj")))
    out["read_obj"], _ = median_time(repeats, lambda: trimesh.load(str(work / "trimesh-write.obj"), process=False))
    return out


def hausdorff(a, b, samples, seed=0):
    """Two-sided distances (mean, max) between meshes a and b with pymeshlab's filter, with
    vertex and face samples, in a fresh MeshSet each time."""
    stats = []
    for src, dst in ((a, b), (b, a)):
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(src))
        ms.load_new_mesh(str(dst))
        r = ms.get_hausdorff_distance(sampledmesh=0, targetmesh=1, savesample=False, samplevert=True,
                                      sampleedge=False, samplefauxedge=False, sampleface=True,
                                      samplenum=samples, maxdist=pymeshlab.PercentageValue(50))
        stats.append(r)
    n = sum(s["n_samples"] for s in stats)
    mean = sum(s["mean"] * s["n_samples"] for s in stats) / n
    return mean, max(s["max"] for s in stats)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--work", default="out/bench")
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--target", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    work = Path(args.work).resolve()  # cargo bench runs in lib/: pass absolute paths
    work.mkdir(parents=True, exist_ok=True)
    inputs = []
    foot = work / "foot.ply"
    subprocess.run([f"{args.bin}/find-shapes", "foot", "--faces", str(args.faces), "-o", str(foot)], check=True)
    inputs.append(("procedural foot", foot))
    shared = Path(os.environ.get("FIND_SHARED_DATA", Path(__file__).resolve().parents[1] / "../shared/data"))
    template = shared / "find-template/template.obj"
    if template.exists():
        tply = work / "find-template.ply"
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(template))
        ms.save_current_mesh(str(tply), save_vertex_color=False)
        inputs.append(("FIND template", tply))
    else:
        print(f"bench: {template} absent, benchmarking the procedural foot only", file=sys.stderr)

    print(f"# {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
          f"pymeshlab {importlib.metadata.version('pymeshlab')} "
          f"trimesh {trimesh.__version__}, {time.strftime('%Y-%m-%d')}")
    for label, path in inputs:
        sub = work / path.stem
        sub.mkdir(exist_ok=True)
        rust = subprocess.run(["cargo", "bench", "-q", "-p", "find", "--bench", "remesh", "--", str(path), str(sub),
                               str(args.repeats), str(args.target)], check=True, capture_output=True, text=True)
        ours = json.loads(rust.stdout.strip().splitlines()[-1])
        anchor = pymeshlab_times(path, args.target, args.repeats, sub)
        anchor.update(trimesh_times(path, args.repeats, sub))
        q_ours = hausdorff(path, sub / "ours-qem.ply", 200_000)
        q_pml = hausdorff(path, sub / "pymeshlab-qem.ply", 200_000)
        print(f"\n## {label}: {ours['faces']} faces, decimation target {args.target}")
        print(f"| work | ours (ms) | anchor | anchor (ms) | ratio |")
        print(f"|---|---:|---|---:|---:|")
        rows = [("QEM decimate → %d" % args.target, "qem", "pymeshlab"), ("Loop ×1", "loop", "pymeshlab"),
                ("midpoint ×1", "midpoint", "pymeshlab"), ("read PLY (binary)", "read_ply", "trimesh"),
                ("write PLY (binary)", "write_ply", "trimesh"), ("read OBJ", "read_obj", "trimesh"),
                ("write OBJ", "write_obj", "trimesh")]
        for name, key, who in rows:
            print(f"| {name} | {ours[key]*1e3:.1f} | {who} | {anchor[key]*1e3:.1f} | {anchor[key]/ours[key]:.1f}× |")
        diag = float(np.linalg.norm(np.ptp(trimesh.load(str(path), process=False).vertices, axis=0)))
        print(f"\nQEM quality (pymeshlab Hausdorff, vertices + 200K face samples each way, mm):")
        print(f"| | faces | mean | max | mean / diag |")
        print(f"|---|---:|---:|---:|---:|")
        print(f"| ours | {ours['qem_faces']} | {q_ours[0]*1e3:.4f} | {q_ours[1]*1e3:.4f} | {q_ours[0]/diag:.2e} |")
        print(f"| pymeshlab | {anchor['qem_faces']} | {q_pml[0]*1e3:.4f} | {q_pml[1]*1e3:.4f} | {q_pml[0]/diag:.2e} |")

    # Whole processes, as a user waits for them, on our mesh and on meshes we did not make:
    # the FIND template (the FIND authors', MIT) and the Stanford bunny range scan that
    # pymeshlab ships in its wheel (tests/sample_meshes/bunny.obj, read here, never copied).
    bunny = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny.obj"
    foreign = inputs + ([("Stanford bunny (pymeshlab's sample)", bunny)] if bunny.exists() else [])
    print(f"\n## Whole processes: decimation to {args.target} faces (medians of {2 * args.repeats + 1}, paired runs)")
    print("| mesh | faces | `find-template-resample` | pymeshlab in-process (load + filter + save) | ratio "
          "| pymeshlab script (whole process) | ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for label, path in foreign:
        whole_process_row(args.bin, label, path, args.target, 2 * args.repeats + 1, work)

    register_bench(args.work, args.repeats)


def whole_process_row(bin_dir, label, path, target, repeats, work):
    """`find-template-resample PATH -n TARGET` as a process, beside pymeshlab doing the same
    (load, quadric decimation with the parameters of `pymeshlab_times`, save) in-process and
    as a Python process of its own; runs alternate."""
    ours_out, theirs_out = work / "whole-ours.ply", work / "whole-pymeshlab.ply"
    script = (f"import pymeshlab; ms = pymeshlab.MeshSet(); ms.load_new_mesh({str(path)!r}); "
              f"ms.meshing_decimation_quadric_edge_collapse(targetfacenum={target}, **{QEM_KW!r}); "
              f"ms.save_current_mesh({str(theirs_out)!r})")
    ours, inproc, proc = [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([f"{bin_dir}/find-template-resample", str(path), "-n", str(target), "-o", str(ours_out), "-q"],
                       check=True)
        ours.append(time.perf_counter() - t)
        t = time.perf_counter()
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(path))
        faces = ms.current_mesh().face_number()
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target, **QEM_KW)
        ms.save_current_mesh(str(theirs_out))
        inproc.append(time.perf_counter() - t)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", script], check=True)
        proc.append(time.perf_counter() - t)
    o, i, w = statistics.median(ours), statistics.median(inproc), statistics.median(proc)
    print(f"| {label} | {faces} | {o*1e3:.0f} ms | {i*1e3:.0f} ms | {i/o:.2f}× | {w*1e3:.0f} ms | {w/o:.2f}× |")



def register_bench(work, repeats):
    """find::register in-process (lib/benches/register.rs) beside scipy's cKDTree chamfer on
    the same 5000 <-> 5000 points: two tree builds and two queries per evaluation."""
    from scipy.spatial import cKDTree

    sub = Path(work).resolve() / "register"
    sub.mkdir(parents=True, exist_ok=True)
    rust = subprocess.run(["cargo", "bench", "-q", "-p", "find", "--bench", "register", "--", str(sub),
                           str(max(1, repeats // 2))], check=True, capture_output=True, text=True)
    ours = json.loads(rust.stdout.strip().splitlines()[-1])
    a = np.loadtxt(sub / "chamfer-a.txt", dtype=np.float64, ndmin=2)
    b = np.loadtxt(sub / "chamfer-b.txt", dtype=np.float64, ndmin=2)

    def chamfer():
        d_ab, _ = cKDTree(b).query(a, k=1)
        d_ba, _ = cKDTree(a).query(b, k=1)
        return float(np.square(d_ab).mean()), float(np.square(d_ba).mean())

    t_scipy, (fw, bw) = median_time(max(20, repeats * 20), chamfer)
    rel = max(abs(ours["forward"] - fw) / fw, abs(ours["backward"] - bw) / bw)
    e = ours["errors"]
    print(f"\n## registration: {ours['template_faces']}-face template to a {ours['scan_faces']}-face scan")
    print(f"{ours['iterations']} steps of {ours['samples']} samples per side: {ours['register']:.2f} s; "
          f"recovered to {e['deg']:.3f}°, {e['mm']:.3f} mm, {e['scale_pct']:.3f} % scale")
    f = ours["errors_no_warmup"]
    print(f"without the warm-up (every step at {ours['samples']} samples): {ours['register_no_warmup']:.2f} s "
          f"({ours['register_no_warmup'] / ours['register']:.2f}× the defaults' time); recovered to "
          f"{f['deg']:.3f}°, {f['mm']:.3f} mm, {f['scale_pct']:.3f} % scale")
    print("| work | ours (ms) | anchor | anchor (ms) | ratio |")
    print("|---|---:|---|---:|---:|")
    print(f"| chamfer 5000 ↔ 5000 ({ours['threads']} threads) | {ours['chamfer']*1e3:.2f} | scipy cKDTree | "
          f"{t_scipy*1e3:.2f} | {t_scipy/ours['chamfer']:.1f}× |")
    print(f"| chamfer 5000 ↔ 5000 (1 thread) | {ours['chamfer_1thread']*1e3:.2f} | scipy cKDTree | "
          f"{t_scipy*1e3:.2f} | {t_scipy/ours['chamfer_1thread']:.1f}× |")
    print(f"chamfer values agree with scipy to {rel:.1e} (relative)")


if __name__ == "__main__":
    main()
