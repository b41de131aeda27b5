"""The official FIND network's shape space as find-measure reads it: the mean foot and ±2σ
along the first three shape directions, sampled with `find-train sample` on the 44K-vertex
FIND template and measured with `find-measure` (the table in docs/find-measure.md).

    python scripts/network_samples.py --bin target/release --model MODEL_DIR --template T --work DIR
"""
import argparse
import json
import subprocess
from pathlib import Path

COLUMNS = [("foot_length_mm", "length", 1), ("ball_length_mm", "ball length", 1),
           ("ball_breadth_mm", "ball breadth", 1), ("heel_breadth_mm", "heel breadth", 1),
           ("ball_girth_mm", "ball girth", 1), ("instep_girth_mm", "instep girth", 1),
           ("instep_height_mm", "instep height", 1), ("arch_height_mm", "arch", 1),
           ("arch_height_index", "AHI", 3), ("ankle_width_mm", "ankle", 1)]


def run(cmd):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    assert r.returncode == 0, f"{cmd[0]}: {r.stderr}"
    return r.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", type=Path, required=True)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--template", type=Path, required=True)
    ap.add_argument("--work", type=Path, required=True)
    a = ap.parse_args()
    a.work.mkdir(parents=True, exist_ok=True)
    samples = [("mean", ["--mean"], a.work / "mean.ply")]
    for k in range(3):
        for s in (-2, 2):
            sigma = ",".join(str(s) if j == k else "0" for j in range(k + 1))
            out = a.work / f"shape{k + 1}{'m' if s < 0 else 'p'}.ply"
            samples.append((f"shape {k + 1} {'−' if s < 0 else '+'}2σ", [f"--shape-sigma={sigma}"], out))
    print("| sample | " + " | ".join(c[1] for c in COLUMNS) + " | toes | Mondopoint |")
    print("|---" * (len(COLUMNS) + 3) + "|")
    for name, flags, out in samples:
        run([a.bin / "find-train", "sample", "--model", a.model, "--template", a.template, *flags, "-o", out, "-q"])
        m = json.loads(run([a.bin / "find-measure", out, "--json"]).splitlines()[0])
        cells = [("-" if m[key] is None else f"{m[key]:.{digits}f}") for key, _, digits in COLUMNS]
        mp = m["sizes"]["mondopoint"]
        print(f"| {name} | " + " | ".join(cells) + f" | {m['toe_shape']} | {mp} |")


if __name__ == "__main__":
    main()
