"""find-fit images at the defaults against the old defaults, paired in one run on the same
machine. Targets, each rendered by find-render at its default size (256²) from random
cameras: feet the official network can represent (its samples at random shape codes and
training poses, on the full FIND template: what the fit itself gets right, apart from the
model's reach) and the two real retail scans of ../shared/data/real-feet (the right one
fitted with --right). The official network fits them, old way and new alternating per
target. Whole processes: wall clock and peak RSS (/usr/bin/time). Accuracy:
find-eval's mean symmetric surface distance of the fit to the target (mm), and the
paired difference new − old per target with a 95 % interval (t distribution).

    python scripts/bench_fit_images.py --bin target/release [--old-bin OLD/target/release]
        [--targets 3] [--views 5,2] [--template demo|full] [--way NAME=FLAGS ...]

The old way is an older build's find-fit at its defaults (`--old-bin`), or else this
build's with `--coarse 1` (every step at the masks' size, the defaults before 2026-12-25)
and, with the full template, `--fit-faces 0` (the codes fitted at every face).
"""
import argparse
import json
import math
import os
import platform
import random
import shlex
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# Two-sided 95 % t quantiles by degrees of freedom (scipy is not needed for a table).
T95 = {1: 12.71, 2: 4.30, 3: 3.18, 4: 2.78, 5: 2.57, 6: 2.45, 7: 2.36, 8: 2.31, 9: 2.26, 10: 2.23,
       11: 2.20, 12: 2.18, 14: 2.14, 17: 2.11, 19: 2.09, 23: 2.07, 29: 2.05}


def t95(df):
    return T95.get(df) or T95[max(k for k in T95 if k <= df)]


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{r.stderr}")
    return r


def timed(cmd):
    """Wall seconds and peak RSS (MB) of one whole process."""
    t = time.time()
    r = subprocess.run(["/usr/bin/time", "-f", "%M", *map(str, cmd)], capture_output=True, text=True)
    wall = time.time() - t
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{r.stderr}")
    return wall, int(r.stderr.strip().splitlines()[-1]) / 1024


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", type=Path, default=REPO / "target/release")
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("FIND_SHARED_DATA", REPO.parent / "shared/data")))
    ap.add_argument("--targets", type=int, default=3)
    ap.add_argument("--views", default="5,2")
    ap.add_argument("--template", choices=["demo", "full"], default="demo")
    ap.add_argument("--way", action="append", default=[],
                    help="NAME=FLAGS, a way to fit (default: old and new defaults)")
    ap.add_argument("--old-bin", type=Path,
                    help="the old way is this build's find-fit at its defaults (else --coarse 1 here)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--work", type=Path)
    a = ap.parse_args()
    bin_ = a.bin.resolve()
    demo = a.data / "find-demo-model"
    template = demo / "template.obj" if a.template == "demo" else a.data / "find-template" / "template.obj"
    old = ["--coarse", "1"] + (["--fit-faces", "0"] if a.template == "full" else [])
    if a.old_bin:
        old = []
    ways = {"old": old, "new": []}
    fit_bin = {w: bin_ for w in ways}
    if a.old_bin:
        fit_bin["old"] = a.old_bin.resolve()
    if a.way:
        ways = {w.split("=", 1)[0]: shlex.split(w.split("=", 1)[1]) for w in a.way}
    work = a.work or Path(tempfile.mkdtemp(prefix="bench-fit-images-"))
    work.mkdir(parents=True, exist_ok=True)
    model = work / "model"
    if not model.exists():
        run([bin_ / "find-train", "import-onnx", demo / "model.onnx", "-t", demo / "template.obj", "-o", model, "-q"])
    full = a.data / "find-template" / "template.obj"
    rng = random.Random(a.seed)
    targets = []  # (name, mesh, extra fit flags)
    for k in range(a.targets):
        mesh = work / "targets" / f"sample-{k}.ply"
        if not mesh.exists():
            mesh.parent.mkdir(parents=True, exist_ok=True)
            sigmas = ",".join(f"{rng.gauss(0, 1):.3f}" for _ in range(3))
            run([bin_ / "find-train", "sample", "--model", model, "-t", full, "--shape-sigma", sigmas,
                 "--pose-example", rng.randrange(40), "-o", mesh, "-q"])
        targets.append((mesh.stem, mesh, []))
    for side in ["left", "right"]:
        scan = a.data / "real-feet" / f"{side}_foot.stl"
        if scan.exists():
            targets.append((f"real-{side}", scan, ["--right"] if side == "right" else []))
    print(f"# find-fit images, {time.strftime('%Y-%m-%d %H:%M')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} at the start; template {template.name} "
          f"({a.template}); {len(targets)} targets (seed {a.seed}), find-render's default size")
    for w, f in ways.items():
        print(f"#   {w}: {fit_bin.get(w, bin_)}/find-fit images {' '.join(f) or '(defaults)'}")
    print()
    rows = []
    for views in map(int, a.views.split(",")):
        for k, (name, scan, side) in enumerate(targets):
            d = work / f"{views}v" / name
            cams, masks = d / "cams.json", d / "masks"
            if not cams.exists():
                d.mkdir(parents=True, exist_ok=True)
                run([bin_ / "find-render", scan, "--views", views, "--view-set", "random", "--seed", k + 1,
                     "--mode", "silhouette", "--write-cameras", cams, "-o", masks, "-q"])
            for way, extra in ways.items():
                out = d / f"fit-{way}"
                wall, rss = timed([fit_bin.get(way, bin_) / "find-fit", "images", "--model", model, "-t", template, "--cameras", cams,
                                   "--masks", masks, "-o", out, "-q", "--force", *side, *extra])
                ev = json.loads(run([bin_ / "find-eval", out / "fit.ply", scan, "--json", "--samples", 10000]
                                    ).stdout.splitlines()[0])
                rep = json.loads((out / "report.json").read_text())
                rows.append(dict(views=views, target=name, way=way, wall=wall, rss=rss,
                                 mm=ev["chamfer_mm"], iou=rep.get("iou")))
                print(f"{views} views {name} {way}: {wall:.1f} s, {rss:.0f} MB, {ev['chamfer_mm']:.2f} mm",
                      flush=True)
    print()
    print("| views | way | wall (s) median [range] | peak RSS | surface mm (mean over targets) | new − old per target, 95 % interval |")
    print("|---:|---|---|---:|---:|---|")
    names = list(ways)
    for views in sorted({r["views"] for r in rows}, reverse=True):
        for way in names:
            rs = [r for r in rows if r["views"] == views and r["way"] == way]
            walls = [r["wall"] for r in rs]
            diff = ""
            if way != names[0]:
                base = {r["target"]: r["mm"] for r in rows if r["views"] == views and r["way"] == names[0]}
                ds = [r["mm"] - base[r["target"]] for r in rs]
                m = statistics.mean(ds)
                h = t95(len(ds) - 1) * statistics.stdev(ds) / math.sqrt(len(ds)) if len(ds) > 1 else float("nan")
                diff = f"{m:+.3f} mm [{m - h:+.3f}, {m + h:+.3f}] (worst {max(ds):+.2f})"
            print(f"| {views} | {way} | {statistics.median(walls):.1f} [{min(walls):.1f}–{max(walls):.1f}] | "
                  f"{max(r['rss'] for r in rs):.0f} MB | {statistics.mean(r['mm'] for r in rs):.2f} | {diff} |")
    print()
    print(f"load {os.getloadavg()[0]:.2f} at the end; work in {work}")


if __name__ == "__main__":
    main()
