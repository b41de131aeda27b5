"""find-fit scan at the full FIND template (44,395 vertices), before and after the coarse
fit and the detail stage, paired in one run on the same machine: the old way
(`--fit-faces 0 --refine 0`: the codes fitted at all 88,786 faces, the model's foot as the
result) against the defaults (the codes fitted on a 2,000-face decimation, the network
evaluated at every vertex, then the detail stage). Whole processes, wall clock and peak
RSS (/usr/bin/time), alternating old / new per repetition; accuracy as the scanned
surface's mean distance to the fit (find-eval truth→prediction, mm) and the fit's foot
length and ball girth against the scan's own (find-measure).

    python scripts/bench_fit_scan.py --bin target/release [--repeat 2]
"""
import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def run(cmd):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True)


def timed(cmd):
    """Wall seconds and peak RSS (MB) of one whole process."""
    t = time.time()
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    wall = time.time() - t
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    if r.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed: {r.stderr}")
    return wall, rss


def measure(bin_, path):
    r = run([bin_ / "find-measure", path, "--json"])
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.splitlines()[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", type=Path, default=REPO / "target/release")
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("FIND_SHARED_DATA", REPO.parent / "shared/data")))
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    bin_ = a.bin.resolve()
    demo = a.data / "find-demo-model"
    template = a.data / "find-template" / "template.obj"
    work = Path(tempfile.mkdtemp(prefix="bench-fit-scan-"))
    model = work / "model"
    r = run([bin_ / "find-train", "import-onnx", demo / "model.onnx", "-t", demo / "template.obj", "-o", model, "-q"])
    assert r.returncode == 0, r.stderr
    ways = {"old: --fit-faces 0 --refine 0": ["--fit-faces", "0", "--refine", "0"], "new: defaults": []}
    print(f"# find-fit scan at the full FIND template, {time.strftime('%Y-%m-%d')}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.1f} at the start")
    print()
    print("| scan | way | wall (s), each run | peak RSS | scan → fit | length fit − scan | ball girth fit − scan |")
    print("|---|---|---|---:|---:|---:|---:|")
    for name in ["left_foot.stl", "right_foot.stl"]:
        scan = a.data / "real-feet" / name
        truth = measure(bin_, scan)
        walls = {w: [] for w in ways}
        rss = {}
        for k in range(a.repeat):
            for way, extra in ways.items():
                # A fresh process per run: RUSAGE_CHILDREN's peak is the largest child so
                # far, so the peak is read from /usr/bin/time instead when it is there.
                out = work / f"{name}.{k}.{len(extra)}"
                cmd = [bin_ / "find-fit", "scan", "--model", model, "--template", template, "--scan", scan,
                       "-o", out, "-q", *extra]
                if Path("/usr/bin/time").exists():
                    t = time.time()
                    r = subprocess.run(["/usr/bin/time", "-f", "%M", *[str(c) for c in cmd]],
                                       capture_output=True, text=True)
                    assert r.returncode == 0, r.stderr
                    walls[way].append(time.time() - t)
                    rss[way] = int(r.stderr.strip().splitlines()[-1]) / 1024
                else:
                    w, m = timed(cmd)
                    walls[way].append(w)
                    rss[way] = m
        for way, extra in ways.items():
            out = work / f"{name}.0.{len(extra)}"
            ev = run([bin_ / "find-eval", out / "fit.ply", scan, "--json"])
            dist = json.loads(ev.stdout.splitlines()[0])["truth_to_pred_mm"]["mean"]
            m = measure(bin_, out / "fit-canonical.ply")
            print(f"| {name} | {way} | {', '.join(f'{w:.1f}' for w in walls[way])} "
                  f"(median {statistics.median(walls[way]):.1f}) | {rss[way]:.0f} MB | {dist:.2f} mm | "
                  f"{m['foot_length_mm'] - truth['foot_length_mm']:+.1f} mm | "
                  f"{m['ball_girth_mm'] - truth['ball_girth_mm']:+.1f} mm |")
    print()
    print(f"load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
