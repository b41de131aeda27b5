#!/usr/bin/env python3
"""Converts the official FIND demo network (model.onnx) into our model: config JSON + safetensors.

Usage:
    onnx_to_safetensors.py MODEL.onnx -o OUTDIR [--reference TEMPLATE.obj LATENTS.json]

Writes OUTDIR/config.json and OUTDIR/weights.safetensors (names in lib/src/model/network.rs).
With --reference, also runs onnxruntime on the template's vertices with a few code vectors
(the latents.json means, and mean + stddev_i * V_i for i = 0, 1, 2 of all three codes at once)
and writes OUTDIR/reference/points.npy [N,3] and, per case k, shape_k / pose_k / tex_k [100],
disp_k / col_k [N,3] (float32), with OUTDIR/reference/cases.txt holding the number of cases.

The graph is checked, not assumed: input and output names, the Fourier matrix constant, the
order of the concatenations and the layer sizes (see docs/find-model.md).
"""

import argparse
import json
import os
import sys

import numpy as np
import onnx
from onnx import numpy_helper
from safetensors.numpy import save_file


def fail(msg):
    sys.exit(f"onnx_to_safetensors: {msg}")


def convert(path):
    model = onnx.load(path)
    g = model.graph
    inputs = [i.name for i in g.input]
    outputs = [o.name for o in g.output]
    if inputs != ["points", "shapevec", "texvec", "posevec"] or outputs != ["disp", "col"]:
        fail(f"unexpected graph interface: inputs {inputs}, outputs {outputs}")
    init = {t.name: numpy_helper.to_array(t) for t in g.initializer}
    consts = {n.output[0]: numpy_helper.to_array(n.attribute[0].t) for n in g.node if n.op_type == "Constant"}
    ops = [n.op_type for n in g.node]
    # The Fourier matrix: the constant the reshaped points are multiplied by, then 2*pi.
    mm = [n for n in g.node if n.op_type == "MatMul"]
    if len(mm) != 1:
        fail("expected one MatMul (the Fourier features)")
    b = consts[mm[0].input[1]].astype(np.float32)
    two_pi = [consts[n.input[1]] for n in g.node if n.op_type == "Mul" and n.input[0] == mm[0].output[0]]
    if b.shape[0] != 3 or len(two_pi) != 1 or abs(float(two_pi[0]) - 2 * np.pi) > 1e-5:
        fail("the Fourier features are not x·B·2π")
    enc_cat = [n for n in g.node if n.op_type == "Concat" and n.input[0] == mm[0].input[0]]
    include_input = len(enc_cat) == 1 and len(enc_cat[0].input) == 3
    # The heads' input order: [g, shape, pose] and [g, tex].
    cats = [list(n.input)[1:] for n in g.node if n.op_type == "Concat" and n is not (enc_cat[0] if enc_cat else None)]
    if cats != [["shapevec"], ["posevec"], ["texvec"]]:
        fail(f"unexpected head concatenations {cats}")
    if "Relu" not in ops or ops.count("Tanh") != 2:
        fail("expected a ReLU network with two tanh outputs")
    out_consts = sorted(float(v) for k, v in consts.items() if v.size == 1 and k != mm[0].input[1])
    if not np.allclose(out_consts, sorted([2 * np.pi, 0.1, 1.0, 0.5])):
        fail(f"unexpected output scaling constants {out_consts}")

    def layers(prefix):
        idx = sorted(int(k.split(".")[1]) for k in init if k.startswith(prefix + ".") and k.endswith(".weight"))
        return idx

    tensors = {"encoding.b": np.ascontiguousarray(b)}
    for ours, theirs in [("trunk", "base"), ("displacement", "mlp_disp"), ("colour", "mlp_col")]:
        for i, j in enumerate(layers(theirs)):
            tensors[f"{ours}.{i}.weight"] = np.ascontiguousarray(init[f"{theirs}.{j}.weight"].astype(np.float32))
            tensors[f"{ours}.{i}.bias"] = np.ascontiguousarray(init[f"{theirs}.{j}.bias"].astype(np.float32))
    width = tensors["trunk.0.weight"].shape[0]
    code = {n: [d.dim_value for d in i.type.tensor_type.shape.dim][1] for n, i in ((i.name, i) for i in g.input)}
    config = {
        "encoding": {
            "kind": "gaussian_fourier",
            "features": int(b.shape[1]),
            "sigma": 10.0,
            "include_input": bool(include_input),
        },
        "activation": "relu",
        "trunk_layers": len(layers("base")),
        "width": int(width),
        "head_layers": len(layers("mlp_disp")) - 1,
        "shape_code": int(code["shapevec"]),
        "pose_code": int(code["posevec"]),
        "texture_code": int(code["texvec"]),
        "displacement_scale": 0.1,
    }
    if len(layers("mlp_col")) != len(layers("mlp_disp")):
        fail("the two heads differ in depth")
    return config, tensors


def read_obj_vertices(path):
    vs = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vs.append([float(t) for t in line.split()[1:4]])
    return np.asarray(vs, dtype=np.float32)


def reference(onnx_path, template, latents_path, out):
    import onnxruntime as ort

    os.makedirs(out, exist_ok=True)
    pts = read_obj_vertices(template)
    lat = json.load(open(latents_path))
    cases = []
    base = {k: np.asarray(lat[k]["mean"], np.float32) for k in ("shape", "pose", "tex")}
    cases.append(base)
    for i in range(3):
        cases.append(
            {
                k: (np.asarray(lat[k]["mean"]) + lat[k]["stddev"][i] * np.asarray(lat[k]["V"][i])).astype(np.float32)
                for k in ("shape", "pose", "tex")
            }
        )
    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    np.save(os.path.join(out, "points.npy"), pts)
    n = len(pts)
    for k, c in enumerate(cases):
        feed = {
            "points": pts,
            "shapevec": np.tile(c["shape"], (n, 1)),
            "texvec": np.tile(c["tex"], (n, 1)),
            "posevec": np.tile(c["pose"], (n, 1)),
        }
        disp, col = sess.run(["disp", "col"], feed)
        for name, v in [("shape", c["shape"]), ("pose", c["pose"]), ("tex", c["tex"]), ("disp", disp), ("col", col)]:
            np.save(os.path.join(out, f"{name}_{k}.npy"), np.asarray(v, np.float32))
    with open(os.path.join(out, "cases.txt"), "w") as f:
        f.write(f"{len(cases)}\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("onnx")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--reference", nargs=2, metavar=("TEMPLATE_OBJ", "LATENTS_JSON"))
    a = ap.parse_args()
    config, tensors = convert(a.onnx)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump(config, f, indent=2)
        f.write("\n")
    save_file(tensors, os.path.join(a.out, "weights.safetensors"))
    if a.reference:
        reference(a.onnx, a.reference[0], a.reference[1], os.path.join(a.out, "reference"))


if __name__ == "__main__":
    main()
