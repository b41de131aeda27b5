"""NPY cross-check with numpy, for tests/io.rs.

  npy_check.py dump FILE...   print, per file, {"dtype", "shape", "values"} as one JSON list
  npy_check.py write DIR      write numpy arrays of every supported dtype (and big-endian,
                              Fortran-order and version 2.0/3.0 variants) into DIR and print
                              a JSON manifest {name: {"dtype", "shape", "values"}}
"""
import json
import sys

import numpy as np


def describe(a):
    vals = a.ravel(order="C").tolist()
    return {"dtype": a.dtype.name, "shape": list(a.shape), "values": vals}


def main():
    mode = sys.argv[1]
    if mode == "dump":
        out = [describe(np.load(p, allow_pickle=False)) for p in sys.argv[2:]]
        print(json.dumps(out))
    elif mode == "write":
        d = sys.argv[2]
        arrays = {
            "f32": np.array([[1.5, -2.25, 3e-8], [7.0, 0.1, -0.0]], dtype="<f4"),
            "f64": np.array([np.pi, -1e300, 2.5], dtype="<f8"),
            "i32": np.array([[-(2**31), 0], [5, 2**31 - 1]], dtype="<i4"),
            "i64": np.arange(-3, 9, dtype="<i8").reshape(3, 2, 2),
            "u8": np.array([0, 128, 255], dtype="u1"),
            "bool": np.array([True, False, False, True]),
            "f8_big": np.array([1.0, -2.0, 1e-5], dtype=">f8"),
            "i4_big": np.array([[1, -2, 3]], dtype=">i4"),
            "fortran": np.asfortranarray(np.arange(12, dtype="<f4").reshape(3, 4)),
            "scalar": np.array(4.5, dtype="<f8"),
            "empty": np.zeros((0, 3), dtype="<f4"),
        }
        manifest = {}
        for name, a in arrays.items():
            np.save(f"{d}/{name}.npy", a)
            manifest[name] = describe(a.copy(order="C"))
        # Versions 2.0 and 3.0 through numpy's format module.
        from numpy.lib import format as fmt

        a = np.array([[10, 20, 30]], dtype="<i8")
        for ver in [(2, 0), (3, 0)]:
            name = f"v{ver[0]}"
            with open(f"{d}/{name}.npy", "wb") as f:
                fmt.write_array(f, a, version=ver)
            manifest[name] = describe(a)
        print(json.dumps(manifest))
    else:
        raise SystemExit(f"unknown mode {mode}")


main()
