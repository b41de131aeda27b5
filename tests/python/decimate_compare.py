"""Decimates a mesh with pymeshlab's Quadric Edge Collapse Decimation and measures, with
pymeshlab's own Hausdorff filter, how far both that result and ours are from the input.

    decimate_compare.py INPUT OURS TARGET [--preserve-boundary] [--samples N] [--repeat R]

Prints one JSON object:
    {"diag": ..., "input_faces": ...,
     "ours":    {"faces", "mean", "max", "face_mean", "face_max"},
     "meshlab": {"faces", "mean", "max", "face_mean", "face_max", "seconds"}}
`mean`/`max` are two-sided (input→mesh and mesh→input) over vertex and edge samples,
which pymeshlab draws deterministically; `face_*` add random face samples, averaged over
R runs (each run samples both meshes, so the noise is shared). Distances are absolute
(mesh units); every filter parameter is passed explicitly.
"""
import argparse
import json
import time

import pymeshlab


def decimate(ms, target, preserve_boundary):
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=target,
        targetperc=0.0,
        qualitythr=0.3,
        preserveboundary=preserve_boundary,
        boundaryweight=1.0,
        preservenormal=False,
        preservetopology=False,
        optimalplacement=True,
        planarquadric=False,
        planarweight=0.001,
        qualityweight=False,
        autoclean=True,
        selected=False,
    )


def one_way(ms, sampled, target, diag, samples, faces):
    r = ms.get_hausdorff_distance(
        sampledmesh=sampled,
        targetmesh=target,
        savesample=False,
        samplevert=True,
        sampleedge=not faces,
        samplefauxedge=False,
        sampleface=faces,
        samplenum=samples,
        maxdist=pymeshlab.PureValue(diag),
    )
    return r["mean"], r["max"], r["n_samples"]


def two_sided(ms, a, b, diag, samples, faces):
    m1, x1, n1 = one_way(ms, a, b, diag, samples, faces)
    m2, x2, n2 = one_way(ms, b, a, diag, samples, faces)
    return (m1 * n1 + m2 * n2) / max(n1 + n2, 1), max(x1, x2)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("input")
    p.add_argument("ours")
    p.add_argument("target", type=int)
    p.add_argument("--preserve-boundary", action="store_true")
    p.add_argument("--samples", type=int, default=200000)
    p.add_argument("--repeat", type=int, default=0)
    a = p.parse_args()

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(a.input)  # 0
    diag = ms.current_mesh().bounding_box().diagonal()
    nf = ms.current_mesh().face_number()
    ms.load_new_mesh(a.ours)  # 1
    ours_faces = ms.current_mesh().face_number()
    ms.load_new_mesh(a.input)  # 2
    t = time.perf_counter()
    decimate(ms, a.target, a.preserve_boundary)
    seconds = time.perf_counter() - t
    ml_faces = ms.current_mesh().face_number()

    out = {"diag": diag, "input_faces": nf}
    res = {}
    for name, idx, faces in [("ours", 1, ours_faces), ("meshlab", 2, ml_faces)]:
        mean, mx = two_sided(ms, 0, idx, diag, a.samples, False)
        res[name] = {"faces": faces, "mean": mean, "max": mx}
    if a.repeat > 0:
        acc = {"ours": [0.0, 0.0], "meshlab": [0.0, 0.0]}
        for _ in range(a.repeat):
            for name, idx in [("ours", 1), ("meshlab", 2)]:
                mean, mx = two_sided(ms, 0, idx, diag, a.samples, True)
                acc[name][0] += mean / a.repeat
                acc[name][1] += mx / a.repeat
        for name in acc:
            res[name]["face_mean"], res[name]["face_max"] = acc[name]
    res["meshlab"]["seconds"] = seconds
    out.update(res)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
