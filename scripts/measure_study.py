"""find-measure against find-synth's ground truth on many feet, as docs/find-measure.md
reports it (`make measure-study`).

    measure_study.py BIN_DIR OUT_DIR [SUBJECTS] [SCANS_PER_SUBJECT] [SEED] [PLACEMENT]

Generates SUBJECTS x SCANS_PER_SUBJECT scans (scan A is the T-pose, the others Foot3D's
poses) with find-synth, measures every scan with find-measure --json in one call (timed),
and prints, per measurement, the error distribution (measured - truth, mm) over all scans
and over the T-pose scans, against the dimensions of each foot's rest-posture surface
(`synth.dimensions`) and against the shape model's parameters (`synth.shape_params`), the toe-shape agreement, and the side found. With PLACEMENT
`loose`, the scans are first put in the canonical frame by find-synth --slice (FIND's
preprocessing), as a user's raw scans would be.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np

bin_dir, out = sys.argv[1], sys.argv[2]
subjects = sys.argv[3] if len(sys.argv) > 3 else "20"
scans = sys.argv[4] if len(sys.argv) > 4 else "3"
seed = sys.argv[5] if len(sys.argv) > 5 else "100"
placement = sys.argv[6] if len(sys.argv) > 6 else "canonical"
raw = os.path.join(out, "raw")
subprocess.run(
    [os.path.join(bin_dir, "find-synth"), "-o", raw, "--subjects", subjects, "--scans-per-subject", scans,
     "--faces", "20000", "--seed", seed, "--placement", placement, "--force", "--quiet"],
    check=True,
)
data = raw
if placement != "canonical":
    data = os.path.join(out, "sliced")
    subprocess.run([os.path.join(bin_dir, "find-synth"), "--slice", raw, "-o", data, "--force", "--quiet"], check=True)
entries = json.load(open(os.path.join(data, "annotations.json")))["data"]
paths = [os.path.join(data, e["Foot ID"], e["Scan ID"], e["OBJ file"]) for e in entries]
t = time.perf_counter()
run = subprocess.run([os.path.join(bin_dir, "find-measure"), "--json", *paths], capture_output=True, text=True)
seconds = time.perf_counter() - t
reports = {}
for line in run.stdout.splitlines():
    r = json.loads(line)
    reports[r["file"]] = r
if run.returncode != 0:
    print(run.stderr.strip(), file=sys.stderr)
pairs = [
    ("foot_length_mm", "foot_length"),
    ("ball_breadth_mm", "ball_breadth"),
    ("heel_breadth_mm", "heel_breadth"),
    ("instep_height_mm", "instep_height"),
    ("arch_height_mm", "arch_height"),
    ("ankle_width_mm", "ankle_width"),
]
print(f"{len(reports)} of {len(paths)} scans measured in {seconds:.2f} s (one find-measure process)")
for (label, keep), (truth_name, block) in [
    (t, b)
    for b in (("the rest-posture surface (synth.dimensions)", "dimensions"), ("the shape parameters (synth.shape_params)", "shape_params"))
    for t in (("all poses", lambda e: True), ("T-pose", lambda e: e["Scan ID"] == "A"))
]:
    rows = [(e, reports[p]) for e, p in zip(entries, paths) if p in reports and keep(e)]
    print(f"\n{label}: {len(rows)} scans; error = measured - truth, mm; truth: {truth_name}")
    print(f"{'measurement':<18} {'MAE':>6} {'bias':>6} {'SD':>6} {'p90 |e|':>8} {'max |e|':>8}")
    for key, truth in pairs:
        err = np.array([r[key] - e["synth"][block][truth] * 1e3 for e, r in rows if r.get(key) is not None])
        if len(err) == 0:
            continue
        a = np.abs(err)
        print(f"{key:<18} {a.mean():6.2f} {err.mean():+6.2f} {err.std():6.2f} {np.percentile(a, 90):8.2f} {a.max():8.2f}")
    shapes = [(e["synth"]["shape_params"]["toe_type"].lower(), r.get("toe_shape")) for e, r in rows]
    agree = sum(1 for t, m in shapes if t == m)
    print(f"toe shape: {agree} of {len(shapes)} agree with the truth; sides: "
          f"{sum(1 for _, r in rows if r['side'] == 'left')} left of {len(rows)}")
    wrong = [(t, m) for t, m in shapes if t != m]
    if wrong:
        print("  disagreements (truth, measured):", wrong[:10])

# Where the posed feet differ most in length: the pose changes the foot (curled toes are
# shorter), which the rest-posture truth does not.
rows = [(e, reports[p]) for e, p in zip(entries, paths) if p in reports]
worst = sorted(rows, key=lambda er: -abs(er[1]["foot_length_mm"] - er[0]["synth"]["dimensions"]["foot_length"] * 1e3))
print("\nlargest foot-length differences (measured - truth, mm; pose):")
for e, r in worst[:6]:
    print(f"  {r['foot_length_mm'] - e['synth']['dimensions']['foot_length'] * 1e3:+6.1f}  {', '.join(e['pose'])}")
still = [(e, r) for e, r in rows if not any("Toe" in p for p in e["pose"])]
if still:
    err = np.array([r["foot_length_mm"] - e["synth"]["dimensions"]["foot_length"] * 1e3 for e, r in still])
    print(f"foot length over the {len(still)} scans whose pose leaves the toes at rest: "
          f"MAE {np.abs(err).mean():.2f} mm, bias {err.mean():+.2f}, max {np.abs(err).max():.2f}")
