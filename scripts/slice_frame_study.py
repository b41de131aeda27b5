#!/usr/bin/env python3
"""How far find-slice's +X turns from the true heel -> toe, seen along its +Z (the yaw), on
find-synth scans placed at random: 25 of each convention, 20,000 faces, seed 7 (the batch of
scripts/bench_batch.sh). Prints per convention the mean and worst |yaw| in degrees and the
scans refused. `make slice-frame-study`; `--slice` names another find-slice binary (an older
build, to compare).

Usage: slice_frame_study.py --bin target/release --work out/slice-frame [--slice PATH]
"""
import argparse
import json
import pathlib
import shutil
import subprocess

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True, help="folder of the release tools")
    ap.add_argument("--work", required=True)
    ap.add_argument("--slice", help="the find-slice binary to judge (default: --bin's)")
    ap.add_argument("--subjects", type=int, default=25)
    a = ap.parse_args()
    tools = pathlib.Path(a.bin)
    slicer = a.slice or str(tools / "find-slice")
    work = pathlib.Path(a.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    print(f"find-slice: {slicer}")
    print("| convention | scans | sliced | mean yaw | worst yaw | over 8° |")
    print("|---|---:|---:|---:|---:|---:|")
    every = []
    for conv in ["shin", "standing", "standing-closed", "flat-cut"]:
        out = work / conv
        subprocess.run([str(tools / "find-synth"), "-o", str(out), "--subjects", str(a.subjects),
                        "--scans-per-subject", "1", "--faces", "20000", "--scanner", conv,
                        "--placement", "any", "--seed", "7", "-q"], check=True)
        yaws, refused = [], 0
        for e in json.loads((out / "annotations.json").read_text())["data"]:
            obj = out / e["Foot ID"] / e["Scan ID"] / e["OBJ file"]
            t = work / "t.npy"
            r = subprocess.run([slicer, str(obj), "-o", str(work / "s.ply"), "--transform", str(t), "-q"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                refused += 1
                continue
            m = np.load(t)
            x, z = m[0, :3], m[2, :3]
            truth = np.array(e["synth"]["rigid_transform"])[:3, 0]
            tp = truth - truth.dot(z) * z
            tp /= np.linalg.norm(tp)
            yaws.append(abs(np.degrees(np.arctan2(np.cross(x, tp) @ z, x @ tp))))
        every += yaws
        n = len(yaws) + refused
        print(f"| {conv} | {n} | {len(yaws)} | {np.mean(yaws):.1f}° | {np.max(yaws):.1f}° | "
              f"{sum(y > 8 for y in yaws)} |")
    print(f"| all | | {len(every)} | {np.mean(every):.1f}° | {np.max(every):.1f}° | {sum(y > 8 for y in every)} |")


if __name__ == "__main__":
    main()
