#!/usr/bin/env python3
"""Paired differences between two experiments of a `make paper` run, on the targets both fitted.

Usage: paired.py OUT/metrics.jsonl A B [--key chamfer_mm] [--resamples 10000] [--seed 0]

Prints, for A − B on each target they share (a failed fit is left out, and said), the
difference, then the mean difference with its bootstrap 95 % interval (percentile, the
targets resampled with replacement, seeded), how many targets A is below B on, and each
experiment's per-target range. `--key` is a find-eval field: chamfer_mm (the tables'
`surface mm`), chamfer_sq_mm2, keypoint_mm, iou_soft. An interval that excludes 0 is an
ordering the targets support; one that straddles 0 is not.
"""
import argparse
import json
import random
import sys


def paired(rows, a, b, key="chamfer_mm", resamples=10000, seed=0):
    """A − B over the targets both have `key` for (`rows`: (experiment, target) → find-eval
    line): the per-target (target, a, b), the mean, its bootstrap 95 % interval, how many
    targets A is below B on, and the targets left out; None with fewer than 2 pairs."""
    targets = sorted({t for e, t in rows if e == a} & {t for e, t in rows if e == b})
    pairs = [(t, rows[(a, t)][key], rows[(b, t)][key]) for t in targets
             if key in rows[(a, t)] and key in rows[(b, t)]]
    left_out = [t for t in targets if t not in {p[0] for p in pairs}]
    if len(pairs) < 2:
        return None
    d = [x - y for _, x, y in pairs]
    n = len(d)
    rng = random.Random(seed)
    means = sorted(sum(d[rng.randrange(n)] for _ in range(n)) / n for _ in range(resamples))
    lo, hi = means[int(0.025 * resamples)], means[min(resamples - 1, int(0.975 * resamples))]
    return dict(pairs=pairs, mean=sum(d) / n, lo=lo, hi=hi, below=sum(1 for x in d if x < 0), n=n,
                left_out=left_out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("metrics")
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--key", default="chamfer_mm")
    ap.add_argument("--resamples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = {}
    for line in open(args.metrics):
        r = json.loads(line)
        rows[(r["experiment"], r["target"])] = r
    experiments = sorted({e for e, _ in rows})
    for name in (args.a, args.b):
        if name not in experiments:
            sys.exit(f"paired: no experiment '{name}' in {args.metrics}; there are: {', '.join(experiments)}")
    r = paired(rows, args.a, args.b, args.key, args.resamples, args.seed)
    if r is None:
        sys.exit(f"paired: fewer than 2 targets with '{args.key}' in both")
    for t, a, b in r["pairs"]:
        print(f"{t}\t{a:.3f}\t{b:.3f}\t{a - b:+.3f}")
    va, vb = [a for _, a, _ in r["pairs"]], [b for _, _, b in r["pairs"]]
    print(f"{args.a} − {args.b} ({args.key}, {r['n']} targets): mean {r['mean']:+.3f} "
          f"[{r['lo']:+.3f}, {r['hi']:+.3f}] (bootstrap 95 %, {args.resamples} resamples, seed {args.seed}); "
          f"A below B on {r['below']} of {r['n']}; A {min(va):.2f}–{max(va):.2f}, B {min(vb):.2f}–{max(vb):.2f}")
    if r["left_out"]:
        print(f"left out (a fit without '{args.key}', e.g. failed): {', '.join(r['left_out'])}")


if __name__ == "__main__":
    main()
