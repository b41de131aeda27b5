"""The pose space of a trained FIND model as a picture (the paper's pose-space figure).

Usage: pose_space.py MODEL OUT.png   (venv python: numpy and pillow)

The training scans' pose codes (MODEL/pose.npy, rows named in MODEL/codes.json) projected
onto their first two principal directions, each point coloured by the scan's pose label
(its first Foot3D label, e.g. T-Pose, Plantarflex) and drawn with the marker of its k-means
cluster (k = 4, on the full codes, seeded k-means++ restarts). Prints JSON: the number of
scans, the variance the two directions explain, and the clusters' purity (the fraction of
scans whose cluster's most common label is their own label).
"""
import json
import sys

import numpy as np
from PIL import Image, ImageDraw

model, out = sys.argv[1], sys.argv[2]
codes = json.load(open(f"{model}/codes.json"))
pose = np.load(f"{model}/pose.npy").astype(np.float64)
scans = [s for s in codes["scans"] if s.get("pose") is not None]
x = np.array([pose[s["pose"]] for s in scans])
labels = [(s.get("pose_labels") or ["(none)"])[0] for s in scans]

# PCA to 2-D.
c = x - x.mean(axis=0)
u, sv, vt = np.linalg.svd(c, full_matrices=False)
p = c @ vt[:2].T
explained = float((sv[:2] ** 2).sum() / max((sv ** 2).sum(), 1e-300))


def kmeans(data, k, seed=0, restarts=10, iters=100):
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(restarts):
        centres = [data[rng.integers(len(data))]]
        for _ in range(1, k):
            d2 = np.min([((data - m) ** 2).sum(axis=1) for m in centres], axis=0)
            centres.append(data[rng.choice(len(data), p=d2 / d2.sum()) if d2.sum() > 0 else rng.integers(len(data))])
        centres = np.array(centres)
        for _ in range(iters):
            assign = np.argmin(((data[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
            new = np.array([data[assign == j].mean(axis=0) if np.any(assign == j) else centres[j] for j in range(k)])
            if np.allclose(new, centres):
                break
            centres = new
        inertia = ((data - centres[assign]) ** 2).sum()
        if best is None or inertia < best[0]:
            best = (inertia, assign)
    return best[1]


k = min(4, len(x))
assign = kmeans(x, k)
purity = 0
for j in range(k):
    members = [labels[i] for i in range(len(x)) if assign[i] == j]
    if members:
        purity += max(members.count(m) for m in set(members))
purity /= len(x)

# Draw.
W, H, M = 900, 700, 60
img = Image.new("RGB", (W, H), "white")
d = ImageDraw.Draw(img)
lo, hi = p.min(axis=0), p.max(axis=0)
span = np.where(hi - lo > 0, hi - lo, 1.0)
xy = M + (p - lo) / span * np.array([W - 2 * M - 200, H - 2 * M])
xy[:, 1] = H - xy[:, 1]
palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
           "#bcbd22", "#17becf", "#000000", "#aec7e8", "#ffbb78"]
names = sorted(set(labels))
colour = {n: palette[i % len(palette)] for i, n in enumerate(names)}
r = 7
for (px, py), lab, j in zip(xy, labels, assign):
    f = colour[lab]
    if j == 0:
        d.ellipse([px - r, py - r, px + r, py + r], fill=f, outline="black")
    elif j == 1:
        d.rectangle([px - r, py - r, px + r, py + r], fill=f, outline="black")
    elif j == 2:
        d.polygon([(px, py - r), (px - r, py + r), (px + r, py + r)], fill=f, outline="black")
    else:
        d.polygon([(px, py - r), (px + r, py), (px, py + r), (px - r, py)], fill=f, outline="black")
d.text((M, 15), f"pose codes of {len(x)} training scans: first two principal directions "
       f"({explained * 100:.0f}% of the variance); marker = k-means cluster (k={k}), purity {purity:.2f}", fill="black")
for i, n in enumerate(names):
    y = M + 22 * i
    d.rectangle([W - 190, y, W - 176, y + 14], fill=colour[n], outline="black")
    d.text((W - 170, y), n, fill="black")
img.save(out)
print(json.dumps({"scans": len(x), "explained_2d": explained, "clusters": k, "purity": purity,
                  "labels": {n: labels.count(n) for n in names}}))
