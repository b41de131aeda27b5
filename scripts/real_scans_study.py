"""Real scans in, right numbers out: the study behind docs/real-scans.md (`make real-scans-study`).

Every scanner convention find-synth makes (--scanner shin, standing, standing-closed,
flat-cut; any orientation), as a user runs the tools with no flag: the raw scan measured,
sliced and measured, the sliced scan fitted with the official network (when
../shared/data holds it) and the fit measured; each number against the generator's truth
(synth.dimensions). Then the two real retail scans of ../shared/data/real-feet: sliced,
measured, fitted, the fit measured, the scan's surface distance to the fit (find-eval),
and a careful measurement of the scan's own sections with trimesh
(tests/python/manual_measure.py). Writes docs/real-scans.md with the figures, the machine
and the date.

    python scripts/real_scans_study.py --bin target/release --work out/real-scans [--subjects 4]
"""

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
KINDS = ["shin", "standing", "standing-closed", "flat-cut"]


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    return r


def fibulare_at(report):
    """Where a report's metatarsale fibulare lies along its foot axis, as a fraction of the foot length."""
    o = report["frame"]["origin"]
    x = report["frame"]["x"]
    q = report["landmarks"]["metatarsale fibulare"]
    along = sum((q[i] - o[i]) * x[i] for i in range(3))
    return along / (report["foot_length_mm"] / 1e3)


def lateral_at(mesh_path, report, fractions):
    """The forefoot's lateral half-breadth (mm, from the foot axis) in slabs 2.5 % of the length
    wide at `fractions` of the length, on 200,000 surface samples, in the report's frame."""
    import numpy as np
    import trimesh

    m = trimesh.load(mesh_path, process=False)
    p = trimesh.sample.sample_surface(m, 200000, seed=0)[0]
    f = report["frame"]
    axes = np.stack([f["x"], f["y"], f["z"]], 1)
    # The report's frame has +y lateral for either foot (a right foot's mirrored back).
    q = (p - np.array(f["origin"])) @ axes
    length = report["foot_length_mm"] / 1e3
    q = q[q[:, 2] < 0.2 * length]
    out = []
    for t in fractions:
        s = q[(q[:, 0] >= t * length) & (q[:, 0] < (t + 0.025) * length)]
        out.append(1e3 * s[:, 1].max())
    return out


def measure(bin_, path, *extra):
    r = run([bin_ / "find-measure", path, "--json", *extra])
    if r.returncode != 0:
        return None, r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "failed"
    return [json.loads(l) for l in r.stdout.splitlines()], None


def fit(bin_, model, template, scan, out, *extra):
    t = time.time()
    r = run([bin_ / "find-fit", "scan", "--model", model, "--template", template, "--scan", scan,
             "-o", out, "--force", "-q", *extra])
    return (r.returncode == 0, time.time() - t, r.stderr.strip())


def stats(xs):
    xs = [abs(x) for x in xs]
    if not xs:
        return "-"
    return f"{statistics.mean(xs):.1f} / {max(xs):.1f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", type=Path, default=REPO / "target/release")
    ap.add_argument("--work", type=Path, default=REPO / "out/real-scans")
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--faces", type=int, default=20000)
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("FIND_SHARED_DATA", REPO.parent / "shared/data")))
    ap.add_argument("--doc", type=Path, default=REPO / "docs/real-scans.md")
    a = ap.parse_args()
    bin_ = a.bin.resolve()
    work = a.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    demo = a.data / "find-demo-model"
    model = template = None
    if (demo / "model.onnx").exists():
        model, template = work / "demo-model", demo / "template.obj"
        if not (model / "weights.safetensors").exists():
            r = run([bin_ / "find-train", "import-onnx", demo / "model.onnx", "-t", template, "-o", model, "-q"])
            assert r.returncode == 0, r.stderr
    lines = []
    out = lines.append
    out("# Real scans in, right numbers out")
    out("")
    out("Written by `make real-scans-study` (scripts/real_scans_study.py) on "
        f"{time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; every tool run with no flag but `-o`.")
    out("")
    out("## Every scanner convention, against the truth")
    out("")
    out(f"find-synth scans ({a.subjects} subjects per convention, T-pose, {a.faces:,} faces, "
        "`--placement any`: a uniformly random orientation), truth = `synth.dimensions`. "
        "Errors |measured − truth| in mm, mean / worst; the fit is the official network on the "
        "1,002-vertex demo template fitted to the sliced scan (`find-fit scan` defaults) and measured "
        "in its canonical frame (`fit-canonical.ply`); girths have no generator truth, so the fit's "
        "ball girth is against the sliced scan's own; `fit ↔ scan` is the fit's mean point-to-surface "
        "distance to the scan (report.json's, over the whole surfaces, mm).")
    out("")
    out("| convention | measured | length | ball breadth | heel breadth | instep height | ball girth vs scan | fit ↔ scan | failures |")
    out("|---|---|---:|---:|---:|---:|---:|---:|---|")
    for kind in KINDS:
        d = work / kind
        # The study's own folder, with its sliced scans and fits in it: made afresh.
        shutil.rmtree(d, ignore_errors=True)
        r = run([bin_ / "find-synth", "-o", d, "--subjects", a.subjects, "--scans-per-subject", 1, "--faces",
                 a.faces, "--scanner", kind, "--placement", "any", "--seed", 21, "-q"])
        assert r.returncode == 0, r.stderr
        ann = json.load(open(d / "annotations.json"))
        rows = {"raw": [], "sliced": [], "fit": []}
        fails = {"raw": [], "sliced": [], "fit": []}
        for e in ann["data"]:
            f = d / e["Foot ID"] / e["Scan ID"] / e["OBJ file"]
            truth = e["synth"]["dimensions"]
            sliced = f.with_suffix(".sliced.ply")
            r = run([bin_ / "find-slice", f, "-o", sliced, "-q"])
            got = {}
            m, err = measure(bin_, f)
            got["raw"] = (m, err)
            if r.returncode == 0:
                got["sliced"] = measure(bin_, sliced)
            else:
                got["sliced"] = (None, r.stderr.strip())
            if model and r.returncode == 0:
                ok, _, err = fit(bin_, model, template, sliced, f.parent / "fit")
                got["fit"] = measure(bin_, f.parent / "fit/fit-canonical.ply") if ok else (None, err)
            scan_girth = got["sliced"][0][0]["ball_girth_mm"] if got["sliced"][0] else None
            for what, (m, err) in got.items():
                if m is None:
                    fails[what].append(f"{e['Foot ID']}: {err[:80]}")
                    continue
                m = m[0]
                rows[what].append({
                    "length": m["foot_length_mm"] - 1e3 * truth["foot_length"],
                    "ball": m["ball_breadth_mm"] - 1e3 * truth["ball_breadth"],
                    "heel": m["heel_breadth_mm"] - 1e3 * truth["heel_breadth"],
                    "instep": m["instep_height_mm"] - 1e3 * truth["instep_height"],
                    "girth": (m["ball_girth_mm"] - scan_girth) if (what == "fit" and scan_girth) else None,
                    "distance": (json.load(open(f.parent / "fit/report.json"))["mean_surface_distance_mm"]["fitted"]
                                 if what == "fit" else None),
                    "side": m["side"],
                })
        for what in ["raw", "sliced", "fit"]:
            if what == "fit" and not model:
                continue
            rs = rows[what]
            col = lambda k: stats([x[k] for x in rs if x[k] is not None])
            sides = "" if all(x["side"] == "left" for x in rs) else " (a side misread)"
            out(f"| {kind} | {what} | {col('length')} | {col('ball')} | {col('heel')} | {col('instep')} | "
                f"{col('girth') if what == 'fit' else '-'} | {col('distance') if what == 'fit' else '-'} | "
                f"{len(fails[what])}{sides} {'; '.join(fails[what])} |")
    # Real scans.
    real = a.data / "real-feet"
    if real.exists():
        out("")
        out("## The two real retail scans (../shared/data/real-feet)")
        out("")
        out("Closed, cut flat at 10 cm, standing, in the scanner's frame (the foot along its Y). "
            "`manual` is tests/python/manual_measure.py: the scan's own sections cut with trimesh in the "
            "reported frame and planes, the tape as shapely's convex hull. The fit: official network, "
            "demo template, `find-fit scan` defaults on the raw scan; `scan → fit` is find-eval's "
            "truth→prediction mean (the scanned surface's distance to the fit).")
        out("")
        out("`fit at the scan's plane`: the fit (`fit.ply`, in the scan's frame) cut by the scan's own "
            "reported ball-girth plane, by the same trimesh measurement: how far the two surfaces differ "
            "there, apart from where each one's landmarks put its plane.")
        out("")
        out("`fibulare at`: where the ball girth's lateral landmark (metatarsale fibulare, the lateral "
            "extreme of the forefoot between 0.6 and 0.8 of the length) lies along the foot, as a fraction "
            "of its length, on the scan / on the fit, each in its own frame. `lateral at 0.6 / 0.7`: the "
            "forefoot's lateral half-breadth from the foot axis (mm) in slabs at 0.6 and 0.7 of the length, "
            "scan → fit.")
        out("")
        out("| scan | side | read as | length scan / manual / fit | ball breadth scan / manual / fit | ball girth scan / manual / fit | fit at the scan's plane | fibulare at | lateral at 0.6 / 0.7 | scan → fit | fit time |")
        out("|---|---|---|---|---|---|---:|---:|---:|---:|---:|")
        for name in ["left_foot.stl", "right_foot.stl"]:
            scan = real / name
            sl = work / f"{name}.sliced.ply"
            r = run([bin_ / "find-slice", scan, "-o", sl])
            read = r.stderr.split("read as: ")[1].split(";")[0] if "read as: " in r.stderr else r.stderr.strip()
            m, err = measure(bin_, scan)
            if m is None:
                out(f"| {name} | - | {read} | {err} | | | | | | |")
                continue
            m = m[0]
            rep = work / f"{name}.json"
            rep.write_text(json.dumps(m))
            man = json.loads(run([py, REPO / "tests/python/manual_measure.py", scan, rep]).stdout)
            fm, dist, secs, at_plane, fib, lat = None, "-", "-", "-", "-", "-"
            if model:
                fo = work / f"{name}.fit"
                ok, secs, err = fit(bin_, model, template, scan, fo)
                secs = f"{secs:.1f} s"
                if ok:
                    fm = measure(bin_, fo / "fit-canonical.ply")[0][0]
                    fib = f"{fibulare_at(m):.3f} / {fibulare_at(fm):.3f}"
                    ls = lateral_at(scan, m, [0.6, 0.7])
                    lf = lateral_at(fo / "fit-canonical.ply", fm, [0.6, 0.7])
                    lat = f"{ls[0]:.1f} → {lf[0]:.1f} / {ls[1]:.1f} → {lf[1]:.1f}"
                    there = run([py, REPO / "tests/python/manual_measure.py", fo / "fit.ply", rep])
                    if there.returncode == 0:
                        at_plane = f"{json.loads(there.stdout)['ball_girth_mm']:.1f}"
                    ev = run([bin_ / "find-eval", fo / "fit.ply", scan, "--json"])
                    if ev.returncode == 0:
                        e = json.loads(ev.stdout.splitlines()[0])
                        dist = f"{e['truth_to_pred_mm']['mean']:.2f} mm"
            cell = lambda k: f"{m[k]:.1f} / {man[k]:.1f} / {fm[k]:.1f}" if fm else f"{m[k]:.1f} / {man[k]:.1f} / -"
            out(f"| {name} | {m['side']} | {read} | {cell('foot_length_mm')} | {cell('ball_breadth_mm')} | "
                f"{cell('ball_girth_mm')} | {at_plane} | {fib} | {lat} | {dist} | {secs} |")
    out("")
    out("## Reading it")
    out("")
    out("- Raw and sliced scans of every convention measure with no flag. The sliced flat-cut instep is "
        "limited by the 8 cm cut (find-measure says so in a note); a standing foot's instep is low raw and "
        "sliced alike (it stands flattened under its weight, the truth is the unloaded foot's).")
    out("- The fits of sliced find-synth scans stand upright now: the registration's starts are held within "
        "45° of a scan placed by its geometry (a start turned over won on cut scans before, and every such "
        "fit came out upside down: instep heights 23–36 mm and girths 13–24 mm off), and a standing scan's "
        "filled sole is compared as the surface it is. They are still 4–6 mm from their scans on average (`fit ↔ scan`): "
        "find-synth's five long, separate toes are not in the shape space of the network trained on Foot3D, "
        "so lengths and girths of these fits stay 4–10 mm off (the issue's 2–3 mm goals are not met on them).")
    out("- On the real scans the fit lies 1.6 mm from the scanned surface, and at the scan's own ball-girth "
        "plane its girth is within 3 mm of the scan's; the ball girth each measures is 10–12 mm apart because "
        "the plane runs through each one's medial and lateral extremes, and the lateral one lies further "
        "forward on the fit (`fibulare at`): the fit's lateral forefoot bulges at 0.7 of the length where "
        "the scan's narrows towards its little toes (`lateral at`), a shape the network's fit does not "
        "follow, so the plane turns. The fit is 5–6 mm longer than the scan (its toes). Both are the fit's shape, not "
        "the tape: the same fit measured in the scan's frame and in the canonical one gives the same "
        "numbers within 1 mm (tests/scans.rs). Issue 37 stays open on both.")
    a.doc.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
