#!/usr/bin/env python3
"""make paper: the paper's Tables 1-3 on a dataset find-synth generates, with our tools only.

Usage: paper.py OUT [--size quick|default|full] [--bin target/release] [--results docs/results.md]

1. find-synth: a Foot3D-like dataset (S subjects x K scans: A is the T-pose, the others
   random poses), sliced as FIND trains on it; a 2,000-face template with five toes.
   The last H Foot IDs are held out (never trained on); every one of their scans is a target.
2. Models: FIND trained on all training scans (pose supervision: identity sharing plus the
   contrastive pose loss, the paper's full model), on T-pose scans only, without the pose
   vector (--no-pose-code: no pose code, every pose trained on), without the contrastive
   loss (identity supervision, the pose code kept: not a row of the paper's), without the
   texture loss; PCA on all and on T-pose scans (find-train pca).
3. Table 1 and 3 (3D): every held-out scan fitted by every model (find-fit scan), measured by
   find-eval against the scan: surface distance (mm), FIND's chamfer (mm^2, its "um"),
   keypoint error (mm, 12 keypoints), soft IoU over the 50-view arc.
   Table 2 (2D): every held-out scan rendered as silhouettes from 2 and 5 random views over
   the upper hemisphere at 0.3 m (FIND's sample_views, seeded per scan; the 2-view arc would
   be two opposite side views, which say nothing about the foot's width), the full FIND
   model fitted to them (find-fit images), measured the same way. A fit
   that find-eval refuses (it left the scan's frame) is counted as failed, not averaged.
   Sil + CE and Sil + perceptual: find-parts builds the part model from the full FIND model
   (renders of its random feet, no labels); the held-out scans are also rendered in colour
   (find-render, their texture) from the same cameras, and fitted with the part loss
   (find-fit images --parts, weight 1 beside silhouette 5) or with the perceptual term alone
   (--perceptual --weight-parts 0), the RGB term off in both, as in the paper's Table 2.
4. Writes RESULTS (docs/results.md) with each table, the paper's numbers beside ours, the
   sizes, the commands and the times; OUT/metrics.jsonl holds every find-eval line.

Every step's outputs are kept in OUT and skipped when present, so a run can be resumed.
Nothing here tunes the data to make an ordering hold.
"""
import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

from paired import paired

SIZES = {
    # A few minutes: checks the pipeline, the numbers mean little.
    "quick": dict(subjects=4, scans=2, held=1, faces=4000, texture=128, width=32, steps=120, refine=30,
                  samples=1000, register=100, fit_steps=60, fit_samples=1000, fit_register=100,
                  img_steps=60, img_size=96, eval_samples=4000, eval_views=10, pca_iter=15,
                  parts=["--quick"]),
    # About an hour on 2 cores.
    "default": dict(subjects=15, scans=3, held=3, faces=10000, texture=256, width=64, steps=3000, refine=600,
                    samples=2000, register=200, fit_steps=150, fit_samples=1500, fit_register=200,
                    img_steps=150, img_size=128, eval_samples=10000, eval_views=50, pca_iter=40,
                    # find-parts at the 32-pixel size whose labels agree as well as its defaults' (docs/find-parts.md)
                    parts=["--size", 32, "--feet", 100, "--views", 10, "--steps", 600]),
    # The paper's sizes: 51 training scans (17 feet x 3), 8 held-out feet, 10,000-sample metrics.
    "full": dict(subjects=25, scans=3, held=8, faces=20000, texture=512, width=256, steps=2000, refine=300,
                 samples=5000, register=400, fit_steps=300, fit_samples=5000, fit_register=400,
                 img_steps=300, img_size=128, eval_samples=10000, eval_views=50, pca_iter=40,
                 parts=[]),
}

# The paper's numbers (Tables 1-3; chamfer in the paper's "mm", keypoints in mm).
PAPER_T1 = {
    ("PCA", "T-pose only"): (4.5, 15.0, 0.892),
    ("PCA", "All"): (4.3, 15.7, 0.892),
    ("FIND", "T-pose only"): (3.8, 6.4, 0.923),
    ("FIND", "All"): (3.5, 5.9, 0.931),
}
PAPER_T2 = {"Sil": (9.0, 14.4, 4.1, 7.7), "Sil + VGG": (8.9, 13.1, 4.0, 7.3), "Sil + CE": (6.8, 10.3, 4.0, 6.4)}
PAPER_T3 = {"Full model": (3.5, 5.9, 0.931), "- Pose vector": (3.6, 6.2, 0.926), "- Texture loss": (3.7, 6.8, 0.928)}

# The fewest paired targets whose bootstrap interval is read as supporting or contradicting an ordering.
MIN_PAIRED = 5

LOG = []
TIMES = None  # OUT/times.json: every timed run, kept across resumed runs


def run(cmd, done=None):
    """Runs a tool (skipped when `done` exists), timing it; fails loudly."""
    if done is not None and Path(done).exists():
        return 0.0
    t = time.time()
    print("+", " ".join(shlex.quote(str(c)) for c in cmd), flush=True)
    r = subprocess.run([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"paper: failed ({r.returncode}): {cmd[0]}")
    dt = time.time() - t
    sub = str(cmd[1]) if len(cmd) > 1 else ""
    plain = sub.replace("-", "").isalnum()  # a subcommand or a flag, not a path
    LOG.append((Path(str(cmd[0])).name + (" " + sub if plain else ""), dt))
    if TIMES is not None:
        TIMES.write_text(json.dumps(LOG))
    return dt


def parts_summary(pj):
    """The part model's own measures (parts.json), in words."""
    m = pj.get("measures", {})
    out = []
    for k in ("lift_agreement", "cross_foot_agreement", "pixel_agreement"):
        v = m.get(k)
        if isinstance(v, (int, float)):
            out.append(f"{k} {v:.2f}")
        elif isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
            out.append(f"{k} " + ", ".join(f"{x:.2f}" for x in v))
    return "; ".join(out) or "no agreement measures recorded"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--size", choices=SIZES, default="default")
    ap.add_argument("--bin", default="target/release")
    ap.add_argument("--results", default="docs/results.md")
    ap.add_argument("--python", default=".venv/bin/python", help="a Python with numpy and pillow (the figures)")
    a = ap.parse_args()
    z = SIZES[a.size]
    out, b = Path(a.out), Path(a.bin)
    tool = lambda n: b / n
    out.mkdir(parents=True, exist_ok=True)
    global TIMES
    TIMES = out / "times.json"
    if TIMES.exists():
        LOG.extend(tuple(x) for x in json.loads(TIMES.read_text()))
    raw, data, tmpl = out / "raw", out / "sliced", out / "template.ply"
    run([tool("find-synth"), "-o", raw, "--subjects", z["subjects"], "--scans-per-subject", z["scans"],
         "--faces", z["faces"], "--texture-size", z["texture"], "--seed", 0, "-q"], done=raw / "annotations.json")
    run([tool("find-synth"), "--slice", raw, "-o", data, "-q"], done=data / "annotations.json")
    run([tool("find-synth"), "--template", "-o", tmpl, "--faces", 2000, "-q"], done=tmpl)
    ann = json.load(open(data / "annotations.json"))
    feet = sorted({e["Foot ID"] for e in ann["data"]})
    held = feet[-z["held"]:]
    targets = [(e["Foot ID"], e["Scan ID"], e["OBJ file"]) for e in ann["data"] if e["Foot ID"] in held]
    train_scans = sum(1 for e in ann["data"] if e["Foot ID"] not in held)
    heldcsv = ",".join(held)

    common = ["--data", data, "-t", tmpl, "--exclude-feet", heldcsv, "--width", z["width"], "--steps", z["steps"],
              "--refine-steps", z["refine"], "--batch", 2, "--lr", "1e-3", "--refine-lr", "5e-3",
              "--samples", z["samples"], "--texture-samples", 500, "--register-steps", z["register"],
              "--weight-smooth", 100, "--seed", 0, "-q"]
    models = {
        "FIND all": ["--supervision", "pose"],
        "FIND T-pose only": ["--tpose-only"],
        # The paper's "- pose vector": no pose code at all, trained on every pose (identity
        # supervision, as there is no pose code for the contrastive loss).
        "FIND - pose vector": ["--no-pose-code"],
        # The pose code kept, the contrastive loss off: identity supervision only.
        "FIND - contrastive": ["--supervision", "identity"],
        "FIND - texture loss": ["--supervision", "pose", "--weight-texture", 0],
    }
    mdir = lambda name: out / "models" / name.replace(" ", "-").replace("--", "-no")
    for name, extra in models.items():
        m = mdir(name)
        run([tool("find-train"), "train", "-o", m] + common + extra, done=m / "weights.safetensors")
    pcas = {"PCA all": [], "PCA T-pose only": ["--tpose-only"]}
    for name, extra in pcas.items():
        m = mdir(name)
        run([tool("find-train"), "pca", "--data", data, "-t", tmpl, "-o", m, "--exclude-feet", heldcsv,
             "--register-steps", z["register"], "--iterations", z["pca_iter"], "-q"] + extra, done=m / "pca.json")

    # Figures: a latent sample sheet and the pose space of the full model.
    sweep = []
    directions = len(json.load(open(mdir("FIND all") / "latents.json"))["shape"]["stddev"])
    for k in range(min(3, directions)):
        for sgn in (-2.5, 2.5):
            sweep += ["--shape-sigma", ",".join(["0"] * k + [str(sgn)])]
    sheet = out / "latent-sheet.png"
    (out / "sheet").mkdir(exist_ok=True)
    run([tool("find-train"), "sample", "--model", mdir("FIND all"), "-t", tmpl, *sweep, "-o", out / "sheet" / "shape.ply",
         "--contact-sheet", sheet, "-q"], done=sheet)
    pose_fig, pose_info = out / "pose-space.png", None
    if Path(a.python).exists():
        r = subprocess.run([a.python, str(Path(__file__).with_name("pose_space.py")), str(mdir("FIND all")), str(pose_fig)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        pose_info = json.loads(r.stdout) if r.returncode == 0 else None
        if pose_info is None:
            sys.stderr.write(r.stderr)

    metrics = out / "metrics.jsonl"
    rows = {}
    if metrics.exists():
        for line in open(metrics):
            r = json.loads(line)
            rows[(r["experiment"], r["target"])] = r

    def evaluate(experiment, target, fit_ply, truth):
        if (experiment, target) in rows:
            return
        r = subprocess.run([str(tool("find-eval")), str(fit_ply), str(truth), "--json", "--samples",
                            str(z["eval_samples"]), "--views", str(z["eval_views"])],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if r.returncode == 1:
            v = {"failed": r.stderr.strip()}
            print("paper: counted as failed:", r.stderr.strip(), flush=True)
        elif r.returncode != 0:
            sys.stderr.write(r.stderr)
            raise SystemExit("paper: find-eval failed")
        else:
            v = json.loads(r.stdout)
        v["experiment"], v["target"] = experiment, target
        rows[(experiment, target)] = v
        with open(metrics, "a") as f:
            f.write(json.dumps(v) + "\n")

    def fit3d(name, truth, fit, experiment, tname):
        """One scan fitted by one model (find-fit scan), then measured."""
        cmd = [tool("find-fit"), "scan", "--model", mdir(name), "-t", tmpl, "--scan", truth, "-o", fit,
               "--register-steps", z["fit_register"], "--samples", z["fit_samples"], "--force", "-q"]
        if not name.startswith("PCA"):
            cmd += ["--steps", z["fit_steps"]]
        run(cmd, done=fit / "fit.ply")
        evaluate(experiment, tname, fit / "fit.ply", truth)

    # 3D: every held-out scan fitted by every model.
    for foot, scan, obj in targets:
        tname = f"{foot}-{scan}"
        for name in list(models) + list(pcas):
            fit3d(name, data / foot / scan / obj, out / "fits3d" / mdir(name).name / tname, name, tname)
    # Diagnostic: the first three training scans fitted the same way by the two "All" models,
    # to tell a model that cannot represent the feet from one that does not generalise.
    seen = [(e["Foot ID"], e["Scan ID"], e["OBJ file"]) for e in ann["data"] if e["Foot ID"] not in held][:3]
    for foot, scan, obj in seen:
        tname = f"{foot}-{scan}"
        for name in ("FIND all", "PCA all"):
            fit = out / "fits3d-train" / mdir(name).name / tname
            fit3d(name, data / foot / scan / obj, fit, name + " (training scans)", tname)
    # 2D: silhouettes of every held-out scan from 2 and 5 views on the arc, the full model.
    for foot, scan, obj in targets:
        truth = data / foot / scan / obj
        tname = f"{foot}-{scan}"
        for nv in (2, 5):
            d = out / "fits2d" / f"{nv}view" / tname
            masks, cams = d / "masks", d / "cams.json"
            if not cams.exists():
                d.mkdir(parents=True, exist_ok=True)
                seed = sum(map(ord, tname))
                run([tool("find-render"), truth, "--views", nv, "--view-set", "random", "--seed", seed,
                     "--size", z["img_size"], "--mode", "silhouette", "--write-cameras", cams, "-o", masks])
            run([tool("find-fit"), "images", "--model", mdir("FIND all"), "-t", tmpl, "--cameras", cams,
                 "--masks", masks, "-o", d / "fit", "--steps", z["img_steps"], "--force", "-q"],
                done=d / "fit" / "fit.ply")
            evaluate(f"Sil {nv} views", tname, d / "fit" / "fit.ply", truth)
    # 2D with the part model: Sil + CE and Sil + perceptual, from the same cameras, RGB term off.
    parts = out / "parts"
    run([tool("find-parts"), "build", "--model", mdir("FIND all"), "-t", tmpl, "-o", parts, "--seed", 0, "-q",
         "--force"] + z["parts"], done=parts / "vertex_logits.npy")
    for foot, scan, obj in targets:
        truth = data / foot / scan / obj
        tname = f"{foot}-{scan}"
        for nv in (2, 5):
            d = out / "fits2d" / f"{nv}view" / tname
            rgb = d / "rgb"
            run([tool("find-render"), truth, "--cameras", d / "cams.json", "--mode", "rgb", "-q", "-o", rgb],
                done=rgb / f"{nv - 1:03}.png")
            base = [tool("find-fit"), "images", "--model", mdir("FIND all"), "-t", tmpl, "--cameras", d / "cams.json",
                    "--masks", d / "masks", "--images", rgb, "--weight-rgb", 0, "--parts", parts,
                    "--steps", z["img_steps"], "--force", "-q"]
            for label, sub, extra in (("Sil + CE", "fit-ce", []),
                                      ("Sil + perceptual", "fit-perceptual", ["--perceptual", "--weight-parts", 0])):
                run(base + extra + ["-o", d / sub], done=d / sub / "fit.ply")
                evaluate(f"{label} {nv} views", tname, d / sub / "fit.ply", truth)

    def mean(exp, key):
        v = [rows[(exp, t)][key] for (e, t) in rows if e == exp and rows[(e, t)].get(key) is not None]
        return sum(v) / len(v) if v else float("nan")

    def cells(exp):
        return (mean(exp, "chamfer_mm"), mean(exp, "chamfer_sq_mm2"), mean(exp, "keypoint_mm"), mean(exp, "iou_soft"))

    def failed(exp):
        f = sum(1 for (e, t) in rows if e == exp and "failed" in rows[(e, t)])
        n = sum(1 for (e, t) in rows if e == exp)
        return f" ({f} of {n} fits failed)" if f else ""

    elapsed = sum(dt for _, dt in LOG)
    L = []
    L.append("# The paper's tables on our data (`make paper`)\n")
    L.append(f"Generated by `scripts/paper.py` (`make paper` with `PAPER_SIZE={a.size}`) on {time.strftime('%Y-%m-%d')}, "
             f"{platform.machine()} {os.cpu_count()} cores, {elapsed / 60:.1f} min of tool runs in all (kept across "
             "resumed runs in OUT/times.json; find-eval not counted). Every number is a mean over the held-out scans; units are in the "
             "column names. The paper's numbers are beside ours for orientation only: its data are Foot3D's real "
             "scans, ours find-synth's synthetic ones.\n")
    L.append(f"Sizes: {z['subjects']} feet x {z['scans']} scans at {z['faces']} faces (sliced), held out: feet "
             f"{heldcsv} ({len(targets)} scans, every pose), trained on the other {train_scans} scans; template 2,000 "
             f"faces (find-synth --template); FIND width {z['width']}, {z['steps']} stage-2 steps, {z['refine']} "
             f"stage-3 steps; scan fits {z['fit_steps']} steps; image fits {z['img_steps']} steps at "
             f"{z['img_size']} px; find-eval {z['eval_samples']} samples, {z['eval_views']} IoU views.\n")
    L.append("Columns: `surface mm` = find-eval's mean symmetric point-to-surface distance; `chamfer mm^2` = "
             "FIND's squared chamfer (the official code's \"um\"); `keypoint mm` over the 12 keypoints the "
             "template and the scans carry; `IoU` = FIND's soft IoU. The paper's Table 1 \"Chamfer, mm\" is "
             "not documented further; its code's quantity is our `chamfer mm^2`.\n")
    L.append("## Table 1: FIND against PCA (3D fits of held-out scans)\n")
    L.append("| model | trained on | surface mm | chamfer mm^2 | keypoint mm | IoU | paper: chamfer, keypoint, IoU |")
    L.append("|---|---|---:|---:|---:|---:|---|")
    for kind, on, exp in [("PCA", "T-pose only", "PCA T-pose only"), ("PCA", "All", "PCA all"),
                          ("FIND", "T-pose only", "FIND T-pose only"), ("FIND", "All", "FIND all")]:
        c = cells(exp)
        p = PAPER_T1[(kind, on)]
        L.append(f"| {kind} | {on}{failed(exp)} | {c[0]:.2f} | {c[1]:.2f} | {c[2]:.2f} | {c[3]:.3f} | {p[0]}, {p[1]}, {p[2]} |")
    L.append("\n## Table 2: fitting to silhouettes (the full model)\n")
    L.append("| loss | 2 views: surface mm | chamfer mm^2 | keypoint mm | 5 views: surface mm | chamfer mm^2 | keypoint mm | paper (2 views: chamfer, keypoint; 5 views) |")
    L.append("|---|---:|---:|---:|---:|---:|---:|---|")
    c2, c5 = cells("Sil 2 views"), cells("Sil 5 views")
    p = PAPER_T2["Sil"]
    L.append(f"| Sil{failed('Sil 2 views')}{failed('Sil 5 views')} | {c2[0]:.2f} | {c2[1]:.2f} | {c2[2]:.2f} | {c5[0]:.2f} | {c5[1]:.2f} | {c5[2]:.2f} | {p[0]}, {p[1]}; {p[2]}, {p[3]} |")
    for loss, paper in (("Sil + perceptual", "Sil + VGG"), ("Sil + CE", "Sil + CE")):
        a2, a5 = cells(f"{loss} 2 views"), cells(f"{loss} 5 views")
        p = PAPER_T2[paper]
        L.append(f"| {loss}{failed(loss + ' 2 views')}{failed(loss + ' 5 views')} | {a2[0]:.2f} | {a2[1]:.2f} | "
                 f"{a2[2]:.2f} | {a5[0]:.2f} | {a5[1]:.2f} | {a5[2]:.2f} | {paper}: {p[0]}, {p[1]}; {p[2]}, {p[3]} |")
    pj = json.load(open(parts / "parts.json"))
    L.append(f"\nThe part model: `find-parts build` on the full FIND model ({' '.join(map(str, z['parts'])) or 'defaults'}); "
             "the perceptual term stands in for the paper's VGG term (ImageNet weights cannot be downloaded here), "
             "from the same feature network. Targets' colour images are find-render's renders of the scans' "
             f"textures from the silhouettes' cameras; the RGB loss is off in these rows. parts.json: {parts_summary(pj)}.\n")
    L.append("## Table 3: ablations (3D fits of held-out scans)\n")
    L.append("| model | surface mm | chamfer mm^2 | keypoint mm | IoU | paper: chamfer, keypoint, IoU |")
    L.append("|---|---:|---:|---:|---:|---|")
    for label, exp in [("Full model", "FIND all"), ("- Pose vector", "FIND - pose vector"),
                       ("- Contrastive loss (ours)", "FIND - contrastive"), ("- Texture loss", "FIND - texture loss")]:
        c = cells(exp)
        p = PAPER_T3.get(label)
        paper = f"{p[0]}, {p[1]}, {p[2]}" if p else "not in the paper"
        L.append(f"| {label}{failed(exp)} | {c[0]:.2f} | {c[1]:.2f} | {c[2]:.2f} | {c[3]:.3f} | {paper} |")
    # The paper's orderings, checked and stated.
    L.append("\n## Diagnostic: training scans fitted the same way\n")
    L.append("The first three training scans, fitted by the two `All` models exactly as the held-out scans are: "
             "a model that fits these no better than the held-out ones is limited by what it can represent, not "
             "by generalisation.\n")
    L.append("| model | held-out surface mm | training surface mm | held-out keypoint mm | training keypoint mm |")
    L.append("|---|---:|---:|---:|---:|")
    for exp in ("FIND all", "PCA all"):
        h, t = cells(exp), cells(exp + " (training scans)")
        L.append(f"| {exp} | {h[0]:.2f} | {t[0]:.2f} | {h[2]:.2f} | {t[2]:.2f} |")
    L.append("\n## The paper's orderings on our data\n")
    # Each ordering: A, B, the find-eval field, and whether A should be below (or above) B.
    # The verdict is the means'; the paired difference over the same targets, with its
    # bootstrap 95 % interval (scripts/paired.py), says whether the targets support it.
    checks = [
        ("FIND below PCA in surface distance (All)", "FIND all", "PCA all", "chamfer_mm", "below"),
        ("FIND below PCA in keypoint error (All)", "FIND all", "PCA all", "keypoint_mm", "below"),
        ("FIND above PCA in IoU (All)", "FIND all", "PCA all", "iou_soft", "above"),
        ("FIND All at or below FIND T-pose only (surface)", "FIND all", "FIND T-pose only", "chamfer_mm", "below"),
        ("Full model at or below - pose vector (surface)", "FIND all", "FIND - pose vector", "chamfer_mm", "below"),
        ("Full model at or below - contrastive loss (surface)", "FIND all", "FIND - contrastive", "chamfer_mm", "below"),
        ("Full model at or below - texture loss (surface)", "FIND all", "FIND - texture loss", "chamfer_mm", "below"),
        ("5 views below 2 views (surface)", "Sil 5 views", "Sil 2 views", "chamfer_mm", "below"),
        ("Sil + CE below Sil at 2 views (surface)", "Sil + CE 2 views", "Sil 2 views", "chamfer_mm", "below"),
        ("Sil + CE below Sil at 2 views (keypoints)", "Sil + CE 2 views", "Sil 2 views", "keypoint_mm", "below"),
    ]
    col = {"chamfer_mm": 0, "keypoint_mm": 2, "iou_soft": 3}
    L.append("Each line: the verdict of the means, then A − B over the targets both fitted with its bootstrap "
             "95 % interval (`scripts/paired.py OUT/metrics.jsonl A B --key K`: 10,000 resamples, seed 0) and "
             "whether the interval supports the ordering (excludes 0 on its side), contradicts it (excludes 0 "
             f"on the other) or does not separate the two; with fewer than {MIN_PAIRED} targets it is not read.\n")
    for text, ea, eb, key, sense in checks:
        ma, mb = cells(ea)[col[key]], cells(eb)[col[key]]
        ok = (ma < mb if "at or below" not in text else ma <= mb) if sense == "below" else ma > mb
        r = paired(rows, ea, eb, key)
        if r is None:
            L.append(f"- {text}: **{'holds' if ok else 'does not hold'}** (fewer than 2 paired targets)")
            continue
        good = r["hi"] < 0 if sense == "below" else r["lo"] > 0
        bad = r["lo"] > 0 if sense == "below" else r["hi"] < 0
        # A bootstrap over a handful of targets has a few distinct means: no interval to judge by.
        said = ("too few targets to tell" if r["n"] < MIN_PAIRED else
                "supported" if good else "contradicted" if bad else "not separated")
        L.append(f"- {text}: **{'holds' if ok else 'does not hold'}**; {key} {r['mean']:+.3f} "
                 f"[{r['lo']:+.3f}, {r['hi']:+.3f}], A below B on {r['below']} of {r['n']}: {said}")
    L.append("\n## Figures\n")
    L.append(f"- Latent sample sheet: `{sheet}` (the full model at ±2.5σ along its first {min(3, directions)} shape directions).")
    if pose_info:
        L.append(f"- Pose space: `{pose_fig}`: the pose codes of the {pose_info['scans']} training scans on their first two "
                 f"principal directions ({pose_info['explained_2d'] * 100:.0f} % of the variance), coloured by pose label, "
                 f"marked by k-means cluster (k = {pose_info['clusters']}): cluster purity {pose_info['purity']:.2f} "
                 f"(labels: {', '.join(f'{k} {v}' for k, v in pose_info['labels'].items())}).")
    else:
        L.append(f"- Pose space: not drawn (no Python with numpy and pillow at {a.python}; `make venv`).")
    L.append("\n## Time per step\n")
    L.append("| step | runs | seconds |")
    L.append("|---|---:|---:|")
    agg = {}
    for k, dt in LOG:
        n, s = agg.get(k, (0, 0.0))
        agg[k] = (n + 1, s + dt)
    for k, (n, s) in sorted(agg.items(), key=lambda kv: -kv[1][1]):
        L.append(f"| `{k}` | {n} | {s:.0f} |")
    L.append("\nReproduce: `make paper` (default sizes), `make paper PAPER_SIZE=quick` (minutes), "
             "`make paper FULL=1` (the paper's sizes). Per-scan numbers: `OUT/metrics.jsonl`.\n")
    text = "\n".join(L) + "\n"
    # A hand-written section at the end of the results file survives a rerun.
    marker = "\n## Notes (hand-written)\n"
    old = Path(a.results).read_text() if Path(a.results).exists() else ""
    if marker in old:
        text += marker + old.split(marker, 1)[1]
    Path(a.results).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
