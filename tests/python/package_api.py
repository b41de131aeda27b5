"""The findfoot package against the tools, on the same inputs (tests/package.rs).

usage: package_api.py tools DIR      (resample, slice, register, evaluate, measure)
       package_api.py model DIR      (sample, fit_scan, fit_images with the demo network)

DIR holds the inputs and the tools' outputs the Rust side made; this script runs the same
work through findfoot and prints, as JSON, how far apart the two are. The tools' meshes
are read with trimesh (an independent reader), their arrays with numpy.
"""

import json
import sys
from pathlib import Path

import numpy as np
import trimesh

import findfoot as ff


def tm(path):
    m = trimesh.load(str(path), process=False, force="mesh")
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def mesh_gap(ours, path):
    """Largest vertex difference (m) between a findfoot mesh and a tool's file; -1 when
    the topology differs."""
    v, f = tm(path)
    if v.shape != ours.vertices.shape or not np.array_equal(f, ours.faces):
        return -1.0
    return float(np.abs(v - ours.vertices).max())


def numbers(a, b, path=""):
    """Largest difference between two JSON documents' numbers, and keys that differ."""
    worst, missing = 0.0, []
    if isinstance(a, dict):
        for k in set(a) | set(b):
            if k not in a or k not in b:
                missing.append(path + "/" + k)
                continue
            w, m = numbers(a[k], b[k], path + "/" + k)
            worst, missing = max(worst, w), missing + m
    elif isinstance(a, list):
        if len(a) != len(b):
            return 1e9, [path]
        for i, (x, y) in enumerate(zip(a, b)):
            w, m = numbers(x, y, f"{path}/{i}")
            worst, missing = max(worst, w), missing + m
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and a is not None:
        if b is None:
            return 1e9, [path]
        worst = abs(float(a) - float(b))
    elif a != b:
        missing.append(path)
    return worst, missing


def tools(d: Path):
    out = {}
    foot = ff.read_mesh(d / "foot.ply")
    r = ff.resample(foot, 3000)
    out["resample_vertices_m"] = mesh_gap(r.mesh, d / "resampled.ply")
    cli_map = np.load(d / "map.npy")
    out["resample_map_faces_equal"] = bool(np.array_equal(cli_map[:, 0].astype(np.int64), r.map_faces))
    out["resample_map_bary"] = float(np.abs(cli_map[:, 1:] - r.map_barycentric).max())
    # The map names, for every new vertex, its closest point on the input surface: as far
    # from it as trimesh's closest point is.
    fv = foot.vertices[foot.faces[r.map_faces]]
    on = np.einsum("nk,nkd->nd", r.map_barycentric, fv)
    _, closest, _ = trimesh.proximity.closest_point(trimesh.Trimesh(foot.vertices, foot.faces, process=False), r.mesh.vertices)
    out["resample_map_closest_gap_m"] = float(np.abs(np.linalg.norm(on - r.mesh.vertices, axis=1) - closest).max())
    out["resample_map_distance_m"] = float(closest.max())
    out["resample_cap_faces"] = int(r.mesh.face_mask("cap").sum())

    scan = ff.read_mesh(d / "scan.ply")
    s = ff.slice(scan)
    out["slice_vertices_m"] = mesh_gap(s.mesh, d / "sliced.ply")
    cli_cap = np.load(d / "sliced.cap.npy")
    out["slice_cap_equal"] = bool(np.array_equal(np.flatnonzero(s.mesh.face_mask("cap")), cli_cap))
    # The matrix takes the scan into the canonical frame: the sliced mesh's vertices that
    # were not cut lie where the matrix puts scan vertices (nearest scan vertex moved).
    moved = scan.vertices @ s.matrix[:3, :3].T + s.matrix[:3, 3]
    tree = trimesh.proximity.ProximityQuery(trimesh.Trimesh(moved, scan.faces, process=False))
    out["slice_matrix_m"] = float(np.median(np.abs(tree.signed_distance(s.mesh.vertices[:500]))))
    out["slice_ankle_length"] = s.ankle_length
    # One schema: Sliced.info is find-slice's --transform sidecar less `input`, key for key,
    # numbers equal to 1e-9.
    cli = json.loads((d / "sliced-T.json").read_text())
    cli.pop("input")

    def gap(a, b):
        if isinstance(a, dict) and isinstance(b, dict):
            if a.keys() != b.keys():
                return 1e9
            return max([gap(a[k], b[k]) for k in a] or [0.0])
        if isinstance(a, list) and isinstance(b, list):
            return 1e9 if len(a) != len(b) else max([gap(x, y) for x, y in zip(a, b)] or [0.0])
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            return abs(a - b)
        return 0.0 if a == b else 1e9

    out["slice_info_gap"] = gap(s.info, cli)
    out["slice_info_keys"] = sorted(s.info)

    template = ff.read_mesh(d / "template.ply")
    target = ff.read_mesh(d / "target.ply")
    reg = ff.register(template, target, seed=3)
    out["register_params"] = float(np.abs(reg.params - np.load(d / "params.npy")).max())
    sgd = ff.register(template, target, seed=3, optimiser="sgd", steps=60, max_distance_mm=1000.0)
    out["register_sgd_params"] = float(np.abs(sgd.params - np.load(d / "params-sgd.npy")).max())
    out["register_mesh_m"] = mesh_gap(reg.registered, d / "registered.ply")
    out["register_chamfer_mm"] = reg.chamfer_mm
    again = ff.apply_registration(template, reg.params)
    out["apply_registration_m"] = float(np.abs(again.vertices - reg.registered.vertices).max())

    e = ff.evaluate(reg.registered, target, views=4)
    cli = json.loads((d / "eval.json").read_text())
    for k in ("name", "pred", "truth"):
        cli.pop(k, None)
    out["evaluate_gap"], out["evaluate_keys"] = numbers(e, cli)
    out["evaluate_chamfer_mm"] = e["chamfer_mm"]

    m = ff.measure(s.mesh)
    cli = json.loads((d / "measure.json").read_text())
    if isinstance(cli, list):
        cli = cli[0]
    for k in ("file", "input", "name"):
        cli.pop(k, None)
    gap, keys = numbers(m, cli)
    out["measure_gap"], out["measure_keys"] = gap, keys
    out["measure_foot_length_mm"] = m["foot_length_mm"]

    # A mesh in unknown units (× 3.7) scaled back to the foot's length.
    unknown = ff.Mesh(s.mesh.vertices * 3.7, s.mesh.faces)
    scaled, factor = ff.scale_to_foot_length(unknown, m["foot_length_mm"])
    again = ff.measure(scaled)
    out["scaled_length_gap_mm"] = abs(again["foot_length_mm"] - m["foot_length_mm"])
    out["scaled_breadth_gap_mm"] = abs(again["ball_breadth_mm"] - m["ball_breadth_mm"])
    out["scaled_factor"] = factor * 3.7
    print(json.dumps(out))


def model(d: Path):
    out = {}
    net = ff.Model(d / "demo")
    template = ff.read_mesh(d / "template.obj")
    out["code_sizes"] = net.code_sizes
    mean = net.mean_codes()
    sampled = net.sample(template)
    out["sample_mean_m"] = mesh_gap(sampled, d / "mean.ply")
    same = net.sample(template, mean["shape"], mean["pose"], mean["texture"])
    out["sample_explicit_m"] = float(np.abs(same.vertices - sampled.vertices).max())
    dist = net.code_distribution()["shape"]
    shape = dist["mean"] + np.array([1.5, -1.0, 0.5]) @ (dist["stddev"][:3, None] * dist["directions"][:3])
    out["sample_sigma_m"] = mesh_gap(net.sample(template, shape=shape), d / "sigma.ply")

    scan = ff.read_mesh(d / "scan.ply")
    calls = []
    fit = net.fit_scan(
        template, scan, steps=30, samples=1000, register_steps=60, progress=lambda *a: calls.append(list(a))
    )
    out["fit_scan_progress"] = calls
    cli = d / "fit-scan"
    out["fit_scan_shape"] = float(np.abs(fit.shape - np.load(cli / "shape.npy")).max())
    out["fit_scan_registration"] = float(np.abs(fit.registration - np.load(cli / "registration.npy")).max())
    out["fit_scan_mesh_m"] = mesh_gap(fit.mesh, cli / "fit.ply")
    out["fit_scan_fitted_mm"] = fit.fitted_mm
    out["fit_scan_log_rows"] = len(fit.log)

    cams = json.loads((d / "cams.json").read_text())
    from PIL import Image

    masks = [np.asarray(Image.open(p).convert("L")) for p in sorted((d / "masks").glob("*.png"))]
    calls = []
    img = net.fit_images(
        template, d / "cams.json", masks, steps=12, register_steps=8, starts=2, progress=lambda *a: calls.append(list(a))
    )
    out["fit_images_progress"] = calls

    def boom(stage, done, total):
        raise RuntimeError(f"stopped at {stage} {done}/{total}")

    try:
        net.fit_images(template, d / "cams.json", masks, steps=2, register_steps=2, starts=1, progress=boom)
        out["progress_raise"] = "no exception"
    except RuntimeError as e:
        out["progress_raise"] = str(e)
    cli = d / "fit-images"
    out["fit_images_shape"] = float(np.abs(img.shape - np.load(cli / "shape.npy")).max())
    out["fit_images_registration"] = float(np.abs(img.registration - np.load(cli / "registration.npy")).max())
    out["fit_images_mesh_m"] = mesh_gap(img.mesh, cli / "fit.ply")
    report = json.loads((cli / "report.json").read_text())
    out["fit_images_iou"] = [v["iou"] for v in img.views]
    out["fit_images_cli_iou"] = [v["iou"] for v in report["views"]]
    out["fit_images_silhouettes"] = [list(s.shape) for s in img.silhouettes]
    out["fit_images_cameras"] = [[c["height"], c["width"]] for c in cams]
    # The same fit from the camera list as Python objects, and from bool masks.
    again = net.fit_images(template, cams, [m > 127 for m in masks], steps=12, register_steps=8, starts=2)
    out["fit_images_list_shape"] = float(np.abs(again.shape - img.shape).max())
    try:
        net.fit_images(template, cams, masks, steps=2, register_steps=2, coarse="fine")
        out["fit_images_bad_coarse"] = "accepted"
    except ValueError as e:
        out["fit_images_bad_coarse"] = str(e)
    print(json.dumps(out))


if __name__ == "__main__":
    {"tools": tools, "model": model}[sys.argv[1]](Path(sys.argv[2]))
