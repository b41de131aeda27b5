"""How find-measure reads a rough surface: Gaussian noise of σ 0.5–3 mm along the normals of
a scan (trimesh writes the noisy copies), then find-measure --json on each, printing the σ
read back (surface_noise_mm), the warning and the ball and instep girths against the clean
scan's; and the real retail scans of ../shared/data/real-feet as they are.

    python scripts/measure_noise.py --bin target/release --scan out/demo/scan.ply
"""
import argparse
import json
import pathlib
import subprocess
import tempfile

import numpy as np
import trimesh


def measure(bin_dir, path):
    o = subprocess.run([str(bin_dir / "find-measure"), "--json", str(path)], capture_output=True, text=True)
    if o.returncode != 0:
        raise SystemExit(f"find-measure {path}: {o.stderr}")
    return json.loads(o.stdout), "rough" in o.stderr


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", type=pathlib.Path, required=True)
    ap.add_argument("--scan", type=pathlib.Path, required=True)
    ap.add_argument("--real", type=pathlib.Path, default=pathlib.Path("../shared/data/real-feet"))
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    scan = trimesh.load(a.scan, process=False)
    rng = np.random.default_rng(a.seed)
    clean, _ = measure(a.bin, a.scan)
    print(f"{'input':<22} {'σ added':>8} {'σ read':>8} {'warned':>7} {'ball +mm':>9} {'instep +mm':>11}")
    with tempfile.TemporaryDirectory() as d:
        for sigma in [0.0, 0.5, 1.0, 2.0, 3.0]:
            m = scan.copy()
            m.vertices = m.vertices + m.vertex_normals * rng.normal(0, sigma * 1e-3, size=(len(m.vertices), 1))
            p = pathlib.Path(d) / f"noise-{sigma}.ply"
            m.export(p)
            r, warned = measure(a.bin, p)
            print(
                f"{a.scan.name:<22} {sigma:>8.1f} {r['surface_noise_mm']:>8.3f} {str(warned):>7} "
                f"{r['ball_girth_mm'] - clean['ball_girth_mm']:>9.1f} "
                f"{r['instep_girth_mm'] - clean['instep_girth_mm']:>11.1f}"
            )
    for f in sorted(a.real.glob("*.stl")):
        r, warned = measure(a.bin, f)
        print(f"{f.name:<22} {'-':>8} {r['surface_noise_mm']:>8.3f} {str(warned):>7} {'-':>9} {'-':>11}")


if __name__ == "__main__":
    main()
