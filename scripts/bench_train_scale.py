#!/usr/bin/env python3
"""`make bench-train-scale`: find-train's peak memory and time at a dataset's size (issue 22),
so a regression cannot come back unnoticed.

Generates a Foot3D-sized dataset with find-synth (SCANS scans of FACES faces with TEXTURE²
textures), slices it at 8 cm, makes the 20K-face template as `make train-demo` does, then
trains on it twice with the same settings: with the texture pool (the default: 100,000
textured samples drawn per scan at loading, the textures dropped) and with `--texture-pool 0`
(every texture kept and sampled afresh each step, as the official code keeps every mesh and
texture as tensors on the GPU). Prints each stage's time and peak RSS (of the process
itself, from wait4's rusage), and the ratio. The dataset is kept in WORK for reruns.

Usage: scripts/bench_train_scale.py --bin target/release --work out/bench-train
           [--scans 12] [--faces 100000] [--texture 4096] [--full]   (--full: 51 scans)
"""
import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def run(cmd):
    """Runs cmd; returns (seconds, peak RSS in MiB)."""
    t = time.perf_counter()
    p = subprocess.Popen([str(c) for c in cmd])
    _, status, usage = os.wait4(p.pid, 0)
    took = time.perf_counter() - t
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"bench_train_scale: failed: {' '.join(map(str, cmd))}")
    return took, usage.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--work", default="out/bench-train")
    ap.add_argument("--scans", type=int, default=12)
    ap.add_argument("--faces", type=int, default=100000)
    ap.add_argument("--texture", type=int, default=4096)
    ap.add_argument("--full", action="store_true", help="51 scans (17 subjects × 3), as Foot3D's training split")
    a = ap.parse_args()
    scans = 51 if a.full else a.scans
    subjects, per = (17, 3) if a.full else (max(1, scans // 3), 3 if scans >= 3 else scans)
    scans = subjects * per
    b = Path(a.bin)
    w = Path(a.work)
    w.mkdir(parents=True, exist_ok=True)
    tag = f"{scans}x{a.faces}-{a.texture}"
    raw, sliced, template = w / f"raw-{tag}", w / f"sliced-{tag}", w / "template-20k.ply"
    rows = []
    if not (sliced / "annotations.json").exists():
        t, m = run([b / "find-synth", "-o", raw, "--subjects", subjects, "--scans-per-subject", per,
                    "--faces", a.faces, "--texture-size", a.texture, "--seed", 5, "-q", "--force"])
        rows.append(("find-synth (generate)", t, m))
        t, m = run([b / "find-synth", "--slice", raw, "-o", sliced, "--slice-height", 0.08, "-q", "--force"])
        rows.append(("find-synth --slice", t, m))
        shutil.rmtree(raw)
    if not template.exists():
        run([b / "find-synth", "--template", "-o", template, "--faces", 20000, "--slice-height", 0.08, "--force", "-q"])
    train = ["train", "--data", sliced, "--template", template, "--steps", 20, "--refine-steps", 5,
             "--batch", 2, "--register-steps", 50, "--seed", 0, "-q"]
    results = {}
    for name, extra in (("pool", []), ("no pool (official)", ["--texture-pool", 0])):
        out = w / f"model-{tag}-{'pool' if not extra else 'nopool'}"
        shutil.rmtree(out, ignore_errors=True)
        t, m = run([b / "find-train", *train, "-o", out, *extra])
        results[name] = (t, m)
        rows.append((f"find-train train, {name}", t, m))
    print(f"\n{scans} scans of {a.faces} faces, {a.texture}² textures (find-train: 20 + 5 steps, batch 2, "
          f"50 registration steps, 20K-face template)\n")
    print(f"| {'step':<36} | {'time s':>8} | {'peak RSS MiB':>12} |")
    print(f"|{'-' * 38}|{'-' * 10}|{'-' * 14}|")
    for name, t, m in rows:
        print(f"| {name:<36} | {t:>8.1f} | {m:>12.0f} |")
    (tp, mp), (t0, m0) = results["pool"], results["no pool (official)"]
    print(f"\nwith the pool: {m0 / mp:.2f}x less memory, {t0 / tp:.2f}x the speed of keeping every texture")


if __name__ == "__main__":
    main()
