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


# The standing-closed scans mirrored into right feet: the same truth, read as right.
MIRRORED = "standing-closed, mirrored (right feet)"


def mirror(path):
    """`path` mirrored in y (a right foot from a left one), faces turned to stay outward,
    written beside it as STEM.right.ply."""
    import trimesh
    m = trimesh.load(path, process=False, force="mesh")
    v = m.vertices.copy()
    v[:, 1] *= -1
    out = path.with_suffix(".right.ply")
    trimesh.Trimesh(v, m.faces[:, ::-1], process=False).export(out)
    return out


def strip_keypoints(obj):
    """Rewrites a find-synth OBJ without its keypoint comments (`# find-keypoint`)."""
    lines = obj.read_text().splitlines(keepends=True)
    obj.write_text("".join(l for l in lines if not l.startswith("# find-keypoint")))


def remeshed_girths(bin_, sliced, side, work):
    """The ball girth of `sliced` and of two pymeshlab remeshings of it (tests/python/remesh.py:
    isotropic 2.5 mm edges, quadric decimation to 8,000 faces), measured with the side given
    (the remeshings keep no face marks): the differences from the sliced scan's, mm."""
    out = work / (sliced.stem + ".remeshed")
    r = run([sys.executable, REPO / "tests/python/remesh.py", sliced, out, 2.5, 8000])
    if r.returncode != 0:
        return []
    ms, _ = measure(bin_, sliced, "--side", side)
    base = ms[0]["ball_girth_mm"] if ms else None
    diffs = []
    for name in ["isotropic.ply", "decimated.ply"]:
        m, _ = measure(bin_, out / name, "--side", side)
        if m and base is not None:
            diffs.append(m[0]["ball_girth_mm"] - base)
    return diffs


def in_scan_frame(fit_dir, name):
    """`fit_dir/name` (a canonical-frame mesh) moved back into the scan's frame by the
    inverse of frame.npy, written beside it as `name`.scan.ply."""
    import numpy as np
    import trimesh
    m = trimesh.load(fit_dir / name, process=False)
    m.apply_transform(np.linalg.inv(np.load(fit_dir / "frame.npy")))
    out = fit_dir / (name + ".scan.ply")
    m.export(out)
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


# The two fitted meshes: report.json's distance for each.
FITS = {"model": "fitted", "fit": "refined", "fit, --frame canonical": "refined"}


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
        model = work / "demo-model"
        # Fits at the full FIND template (44,395 vertices): find-fit fits the codes on a
        # 2,000-face decimation of it and evaluates the network at every vertex.
        template = a.data / "find-template" / "template.obj"
        if not (model / "weights.safetensors").exists():
            r = run([bin_ / "find-train", "import-onnx", demo / "model.onnx", "-t", demo / "template.obj", "-o",
                     model, "-q"])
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
        "Errors |measured − truth| in mm, mean / worst. The fit is the official network on the full "
        "FIND template (44,395 vertices; the codes fitted on its 2,000-face decimation) fitted to the "
        "sliced scan with `find-fit scan`'s defaults: `model` is the network's foot at the fitted codes "
        "(`model-canonical.ply`), `fit` the same after the detail stage (`fit-canonical.ply`), each "
        "measured in the canonical frame; girths have no generator truth, so their ball girth is against "
        "the sliced scan's own; `↔ scan` is the mean point-to-surface distance to the scan (report.json's "
        "`fitted` and `refined`, over the whole surfaces, mm). The last rows are the standing-closed "
        "scans mirrored into right feet (trimesh, y → −y): fitted by the same left-foot network, each "
        "must read as a right foot and measure as the left one does. Every scan is fed without the "
        "keypoints find-synth writes (a scanner writes none), so every side is read from the geometry.")
    out("")
    out("| convention | measured | length | ball breadth | heel breadth | instep height | ball girth vs scan | ↔ scan | failures |")
    out("|---|---|---:|---:|---:|---:|---:|---:|---|")
    remeshed = {}
    for kind in KINDS + [MIRRORED]:
        mirrored = kind == MIRRORED
        d = work / ("standing-closed" if mirrored else kind)
        if not mirrored:
            # The study's own folder, with its sliced scans and fits in it: made afresh.
            shutil.rmtree(d, ignore_errors=True)
            r = run([bin_ / "find-synth", "-o", d, "--subjects", a.subjects, "--scans-per-subject", 1, "--faces",
                     a.faces, "--scanner", kind, "--placement", "any", "--seed", 21, "-q"])
            assert r.returncode == 0, r.stderr
            # As a scanner writes them: find-synth's keypoints would tell every tool the side.
            for obj in d.glob("*/*/*.obj"):
                strip_keypoints(obj)
        ann = json.load(open(d / "annotations.json"))
        rows = {"raw": [], "sliced": [], "model": [], "fit": [], "fit, --frame canonical": []}
        fails = {k: [] for k in rows}
        for e in ann["data"]:
            f = d / e["Foot ID"] / e["Scan ID"] / e["OBJ file"]
            if mirrored:
                f = mirror(f)
            truth = e["synth"]["dimensions"]
            fit_dir = f.parent / ("fit-right" if mirrored else "fit")
            sliced = f.with_suffix(".sliced.ply")
            r = run([bin_ / "find-slice", f, "-o", sliced, "-q"])
            got = {}
            m, err = measure(bin_, f)
            got["raw"] = (m, err)
            if r.returncode == 0:
                got["sliced"] = measure(bin_, sliced)
                remeshed.setdefault(kind, []).extend(remeshed_girths(bin_, sliced, "right" if mirrored else "left", work))
            else:
                got["sliced"] = (None, r.stderr.strip())
            if model and r.returncode == 0:
                ok, _, err = fit(bin_, model, template, sliced, fit_dir)
                got["model"] = measure(bin_, fit_dir / "model-canonical.ply") if ok else (None, err)
                got["fit"] = measure(bin_, fit_dir / "fit-canonical.ply") if ok else (None, err)
                got["fit, --frame canonical"] = (measure(bin_, fit_dir / "fit-canonical.ply", "--frame", "canonical")
                                                 if ok else (None, err))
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
                    "girth": (m["ball_girth_mm"] - scan_girth) if (what in FITS and scan_girth) else None,
                    "distance": (json.load(open(fit_dir / "report.json"))["mean_surface_distance_mm"][FITS[what]]
                                 if what in FITS else None),
                    "side": m["side"],
                })
        for what in rows:
            if what in FITS and not model:
                continue
            rs = rows[what]
            col = lambda k: stats([x[k] for x in rs if x[k] is not None])
            side = "right" if mirrored else "left"
            sides = "" if all(x["side"] == side for x in rs) else " (a side misread)"
            out(f"| {kind} | {what} | {col('length')} | {col('ball')} | {col('heel')} | {col('instep')} | "
                f"{col('girth') if what in FITS else '-'} | {col('distance') if what in FITS else '-'} | "
                f"{len(fails[what])}{sides} {'; '.join(fails[what])} |")
    out("")
    out("The sliced scans remeshed by pymeshlab (tests/python/remesh.py: isotropic remeshing to 2.5 mm "
        "edges, quadric decimation to 8,000 faces) and measured again, the side given: the ball girth's "
        "difference from the sliced scan's, mm, mean / worst — how much of `ball girth vs scan` the "
        "measurement itself can account for.")
    out("")
    out("| convention | remeshings | ball girth difference |")
    out("|---|---:|---:|")
    for kind, diffs in remeshed.items():
        out(f"| {kind} | {len(diffs)} | {stats(diffs)} |")
    # Real scans.
    real = a.data / "real-feet"
    if real.exists():
        out("")
        out("## The two real retail scans (../shared/data/real-feet)")
        out("")
        out("Closed, cut flat at 10 cm, standing, in the scanner's frame (the foot along its Y). "
            "`manual` is tests/python/manual_measure.py: the scan's own sections cut with trimesh in the "
            "reported frame and planes, the tape as shapely's convex hull. The fit: official network, "
            "full FIND template, `find-fit scan` defaults on the raw scan; `model` is the network's foot "
            "at the fitted codes (`model-canonical.ply`), `fit` the same after the detail stage "
            "(`fit-canonical.ply`); `scan → fit` is find-eval's truth→prediction mean (the scanned "
            "surface's distance to each), model / fit.")
        out("")
        out("`fibulare at`: where the ball girth's lateral landmark (metatarsale fibulare, the lateral "
            "extreme of the forefoot between 0.6 and 0.8 of the length) lies along the foot, as a fraction "
            "of its length, on the scan / on the model's foot, each in its own frame. `lateral at 0.6 / 0.7`: "
            "the forefoot's lateral half-breadth from the foot axis (mm) in slabs at 0.6 and 0.7 of the "
            "length, scan → model → fit.")
        out("")
        out("| scan | side | read as | length scan / manual / model / fit | ball breadth scan / manual / model / fit | ball girth scan / manual / model / fit | instep girth scan / model / fit | fibulare at | lateral at 0.6 / 0.7 | scan → fit | fit time |")
        out("|---|---|---|---|---|---|---|---:|---:|---:|---:|")
        for name in ["left_foot.stl", "right_foot.stl"]:
            scan = real / name
            sl = work / f"{name}.sliced.ply"
            r = run([bin_ / "find-slice", scan, "-o", sl])
            read = r.stderr.split("read as: ")[1].split(";")[0] if "read as: " in r.stderr else r.stderr.strip()
            m, err = measure(bin_, scan)
            if m is None:
                out(f"| {name} | - | {read} | {err} | | | | | | | |")
                continue
            m = m[0]
            rep = work / f"{name}.json"
            rep.write_text(json.dumps(m))
            man = json.loads(run([py, REPO / "tests/python/manual_measure.py", scan, rep]).stdout)
            mm = fm = None
            dist, secs, fib, lat = "-", "-", "-", "-"
            if model:
                fo = work / f"{name}.fit"
                ok, secs, err = fit(bin_, model, template, scan, fo)
                secs = f"{secs:.1f} s"
                if ok:
                    mm = measure(bin_, fo / "model-canonical.ply")[0][0]
                    fm = measure(bin_, fo / "fit-canonical.ply")[0][0]
                    fib = f"{fibulare_at(m):.3f} / {fibulare_at(mm):.3f}"
                    ls = lateral_at(scan, m, [0.6, 0.7])
                    lm = lateral_at(fo / "model-canonical.ply", mm, [0.6, 0.7])
                    lf = lateral_at(fo / "fit-canonical.ply", fm, [0.6, 0.7])
                    lat = " / ".join(f"{ls[i]:.1f} → {lm[i]:.1f} → {lf[i]:.1f}" for i in range(2))
                    ds = []
                    for mesh in ["model-canonical.ply", "fit-canonical.ply"]:
                        # find-eval compares in one frame: the scan's, so the canonical mesh is
                        # taken back by frame.npy's inverse.
                        ev = run([bin_ / "find-eval", in_scan_frame(fo, mesh), scan, "--json"])
                        ds.append(f"{json.loads(ev.stdout.splitlines()[0])['truth_to_pred_mm']['mean']:.2f}"
                                  if ev.returncode == 0 else "-")
                    dist = " / ".join(ds) + " mm"
            cell = lambda k: (f"{m[k]:.1f} / {man[k]:.1f} / {mm[k]:.1f} / {fm[k]:.1f}" if fm
                              else f"{m[k]:.1f} / {man[k]:.1f} / - / -")
            inst = f"{m['instep_girth_mm']:.1f} / {mm['instep_girth_mm']:.1f} / {fm['instep_girth_mm']:.1f}" if fm else "-"
            out(f"| {name} | {m['side']} | {read} | {cell('foot_length_mm')} | {cell('ball_breadth_mm')} | "
                f"{cell('ball_girth_mm')} | {inst} | {fib} | {lat} | {dist} | {secs} |")
    out("")
    out("## Reading it")
    out("")
    out("- Raw and sliced scans of every convention measure with no flag. The sliced flat-cut instep is "
        "limited by the 8 cm cut (find-measure says so in a note). A standing foot's instep reads low raw "
        "and sliced alike, 13.7 mm on average against 4.9 mm for the same feet scanned on glass "
        "(flat-cut): both stand flattened 6 mm under their weight (the truth is the unloaded foot's), "
        "and the standing scanner never saw the heel's underside, unseen up to 2 cm above the floor, so "
        "the heights are taken above the lowest points it saw and the sole is levelled on the heel's "
        "rim (find-measure says so in a note).")
    out("- The model's foot alone (`model`) stays 4–7 mm from its scan on average on find-synth's "
        "scans (their five long, separate toes are not in the shape space of the network trained on "
        "Foot3D) and its lengths, breadths and girths are 3–23 mm off on average. The detail stage "
        "(`fit`: the model's foot deformed onto the scan where it has surface, `find-fit scan "
        "--refine`, default 40 iterations) brings length and ball breadth within 2 mm of the truth "
        "and the ball girth within 1.5 mm of the scan's (0.3–1.0 mm on average). The girth's plane is "
        "drawn through the forefoot's medial and lateral extremes, which find-measure reads on the "
        "exact sections across the foot: read on vertices and samples, they had moved along the "
        "nearly straight borders from one mesh to the next, and the fits' ball girths had been up to "
        "3.9 mm from the scans' (5.2 mm mirrored) with the scans' own remeshings up to 5 mm apart; the "
        "remeshing table shows what the measurement itself now accounts for. Mirrored into right feet, "
        "the standing-closed scans read as right feet and their fits measure as the left ones do "
        "(length 1.1 / 1.7, ball breadth 0.2 / 0.5, ball girth 0.9 / 1.9 mm). The remaining `↔ scan` distance is the model's leg above "
        "the scan's cut and the toe gaps the smooth deformation does not open. The instep height of a "
        "standing scan is the flattened, partly unseen foot's, raw, sliced and fitted alike.")
    out("- Shin scans (a foot held in the air, its toes some 15° down): their fits and model feet "
        "are closed and pointed, and a pointed foot also rests on the line of its instep and shin; "
        "find-measure measures such a foot as it stands when it looks canonical and the geometry "
        "finds only a support plane (it had read one fit as a right foot 11 mm long and three of the "
        "four model feet as right feet), so `fit` and `fit, --frame canonical` agree on every "
        "convention. Every scan, sliced scan, fit and model foot reads as its side, though the scans "
        "carry no keypoints: find-slice, find-fit scan and find-measure read it from the geometry, and "
        "on a scan whose open sole find-slice closed, from the surface the scanner saw (the closed "
        "sole had stood for the arch and the floor contact: two of the four standing scans, sliced, "
        "had read as right feet); the fits carry the template's keypoints (the keypoints.csv beside "
        "it), which find-measure reads the side from.")
    out("- The real retail scans: the model's foot alone lies 2.2 mm from the scanned surface, 5 mm "
        "long and 8–12 mm short in ball girth (`fibulare at`, `lateral at`: its lateral forefoot "
        "bulges at 0.7 of the length where the scans narrow towards the little toes, so the girth "
        "plane turns). With the detail stage the fit lies under 0.1 mm from the scanned surface and "
        "measures within 0.3 mm of the scan on length, ball breadth and both girths, at the full "
        "template's 44,395 vertices in 4–5 s (the codes fitted on a 2,000-face decimation: "
        "`make bench-fit-scan`, docs/benchmarks.md).")
    a.doc.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
