"""Expected meshes of `find-train sample` on the official network, computed by onnxruntime.

    onnx_sample.py MODEL.onnx LATENTS.json TEMPLATE.obj OUTDIR [--seed S]

For every way of giving codes to `find-train sample` (NPY files near and far from the mean,
--mean, σ offsets, pose examples), writes the code files the command needs and, per output
mesh i of case NAME, OUTDIR/NAME_i_pos.npy (template + disp, float32 [N,3]) and
OUTDIR/NAME_i_col.npy (col, [N,3]); prints a JSON list of cases:
{"name", "args" (the command-line code arguments), "outputs"}.

The codes follow latents.json's meaning, independently of the Rust side: a code s standard
deviations along the principal directions is mean + sum_k s_k * stddev_k * V_k, and pose
example k is the same with its "pca" coordinates.
"""

import argparse
import json
import os
import sys

import numpy as np
import onnxruntime as ort

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from onnx_to_safetensors import read_obj_vertices  # noqa: E402  (the converter's plain OBJ vertex reader)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("onnx")
    ap.add_argument("latents")
    ap.add_argument("template")
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    lat = json.load(open(a.latents))
    pts = read_obj_vertices(a.template)
    n = len(pts)
    sess = ort.InferenceSession(a.onnx, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(a.seed)
    kinds = {"shape": "shape", "pose": "pose", "texture": "tex"}
    mean = {k: np.asarray(lat[v]["mean"], np.float64) for k, v in kinds.items()}

    def at_sigma(kind, s):
        d = lat[kinds[kind]]
        c = mean[kind].copy()
        for sk, sd, v in zip(s, d["stddev"], d["V"]):
            c += sk * sd * np.asarray(v, np.float64)
        return c

    def run(codes):
        feed = {
            "points": pts,
            "shapevec": np.tile(codes["shape"].astype(np.float32), (n, 1)),
            "posevec": np.tile(codes["pose"].astype(np.float32), (n, 1)),
            "texvec": np.tile(codes["texture"].astype(np.float32), (n, 1)),
        }
        disp, col = sess.run(["disp", "col"], feed)
        return pts + disp, col

    cases = []

    def case(name, args, code_sets):
        for i, c in enumerate(code_sets):
            pos, col = run(c)
            np.save(os.path.join(a.out, f"{name}_{i}_pos.npy"), pos.astype(np.float32))
            np.save(os.path.join(a.out, f"{name}_{i}_col.npy"), col.astype(np.float32))
        cases.append({"name": name, "args": args, "outputs": len(code_sets)})

    def save(name, arr):
        p = os.path.join(a.out, name)
        np.save(p, np.asarray(arr, np.float32))
        return p

    # Codes as NPY files: mean + 2.5 sigma N(0,1) along the principal directions (two rows),
    # and codes far from the mean in every one of the 100 dimensions (one row).
    far = {k: [at_sigma(k, 2.5 * rng.standard_normal(3)) for _ in range(2)] for k in kinds}
    args = []
    for k in kinds:
        args += [f"--{k}", save(f"far_{k}.npy", np.stack(far[k]))]
    case("npy-pca", args, [{k: far[k][i].astype(np.float32).astype(np.float64) for k in kinds} for i in range(2)])
    wild = {k: mean[k] + 0.3 * rng.standard_normal(100) for k in kinds}
    args = []
    for k in kinds:
        args += [f"--{k}", save(f"wild_{k}.npy", wild[k])]
    case("npy-wild", args, [{k: wild[k].astype(np.float32).astype(np.float64) for k in kinds}])
    case("mean", ["--mean"], [dict(mean)])
    case(
        "sigma",
        ["--shape-sigma", "2,0,-1", "--pose-sigma=-1.5,1", "--texture-sigma", "0,0,2.5"],
        [{"shape": at_sigma("shape", [2, 0, -1]), "pose": at_sigma("pose", [-1.5, 1]), "texture": at_sigma("texture", [0, 0, 2.5])}],
    )
    case(
        "sweep",
        ["--shape-sigma=-3", "--shape-sigma", "3"],
        [{"shape": at_sigma("shape", [s]), "pose": mean["pose"], "texture": mean["texture"]} for s in (-3, 3)],
    )
    ex = [3, 40]
    case(
        "pose-example",
        ["--pose-example", "3", "--pose-example", "40"],
        [{"shape": mean["shape"], "pose": at_sigma("pose", lat["pose_examples"][k]["pca"]), "texture": mean["texture"]} for k in ex],
    )
    print(json.dumps(cases))


if __name__ == "__main__":
    main()
