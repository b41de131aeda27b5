"""A COLMAP model's projection, from its text files alone, against find-fit colmap's masks
(tests/fit.rs). usage: colmap_check.py MODEL_DIR SCALE WIDTH MESH_POS.npy TARGET_DIR

Projects the mesh's vertices with COLMAP's pinhole formula (x = R (SCALE X) + t: the model's world is SCALE times the mesh's; pixel
(fx x/z + cx, fy y/z + cy)), resized to WIDTH, and prints, per image in name order, the
fraction of projected vertices that land on the target's mask (or a pixel from it) and the difference between
the two bounding boxes (pixels)."""

import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

model, scale, width, pos, target = Path(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), sys.argv[4], Path(sys.argv[5])
cams = {}
for line in (model / "cameras.txt").read_text().splitlines():
    if line and not line.startswith("#"):
        f = line.split()
        cams[int(f[0])] = (int(f[2]), int(f[3]), [float(v) for v in f[4:]])
images = []
lines = iter((model / "images.txt").read_text().splitlines())
for line in lines:
    if not line.strip() or line.startswith("#"):
        continue
    f = line.split()
    images.append((" ".join(f[9:]), [float(v) for v in f[1:8]], int(f[8])))
    next(lines, None)
images.sort()
X = np.load(pos).astype(np.float64)
out = []
for k, (name, v, cid) in enumerate(images):
    w, h, p = cams[cid]
    fx, fy, cx, cy = p
    s = width / w
    hh = round(h * s)
    sy = hh / h
    qw, qx, qy, qz = v[:4]
    R = np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ])
    c = (R @ (X * scale).T).T + np.array(v[4:7])
    u = fx * s * c[:, 0] / c[:, 2] + cx * s
    vv = fy * sy * c[:, 1] / c[:, 2] + cy * sy
    mask = np.asarray(Image.open(target / "masks" / f"{k:03}.png").convert("L")) > 127
    assert mask.shape == (hh, width), (mask.shape, hh, width)
    iu = np.clip(np.floor(u).astype(int), 0, width - 1)
    iv = np.clip(np.floor(vv).astype(int), 0, hh - 1)
    # Within a pixel of the mask: vertices on the outline fall either side of it after the
    # resize and the threshold.
    grown = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            grown |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    on = grown[iv, iu].mean()
    rows, cols = np.nonzero(mask)
    box = [cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]
    pbox = [u.min(), vv.min(), u.max(), vv.max()]
    out.append({"name": name, "on_mask": float(on), "box_gap_px": float(np.abs(np.array(box) - np.array(pbox)).max())})
print(json.dumps(out))
