"""Writes a damaged copy of the official FIND network (tests/model.rs): the robustness
cases a tampered or corrupted download presents to find-train import-onnx.

    onnx_tamper.py IN.onnx OUT.onnx KIND

KIND: `scalar-weight` (the first trunk weight's dims emptied, one value left),
`nan-weight` (one value of the second trunk weight made NaN); `inf-safetensors` copies a
model folder's `weights.safetensors` (IN) to OUT with one trunk bias made infinite.
"""

import sys

import numpy as np
import onnx
from onnx import numpy_helper


def main():
    src, out, kind = sys.argv[1:4]
    if kind == "inf-safetensors":
        from safetensors.numpy import load_file, save_file

        w = load_file(src)
        w["trunk.1.bias"] = w["trunk.1.bias"].copy()
        w["trunk.1.bias"][3] = np.inf
        save_file(w, out)
        return
    m = onnx.load(src)
    for t in m.graph.initializer:
        if kind == "scalar-weight" and t.name == "base.0.weight":
            a = numpy_helper.to_array(t).reshape(-1)[:1].reshape(())
            t.CopyFrom(numpy_helper.from_array(a.astype(np.float32), t.name))
        if kind == "nan-weight" and t.name == "base.2.weight":
            a = numpy_helper.to_array(t).copy()
            a.flat[7] = np.nan
            t.CopyFrom(numpy_helper.from_array(a, t.name))
    onnx.save(m, out)


if __name__ == "__main__":
    main()
