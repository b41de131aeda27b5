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
    targets = sorted({t for e, t in rows if e == args.a} & {t for e, t in rows if e == args.b})
    pairs, left_out = [], []
    for t in targets:
        ra, rb = rows[(args.a, t)], rows[(args.b, t)]
        if args.key not in ra or args.key not in rb:
            left_out.append(t)
            continue
        pairs.append((t, ra[args.key], rb[args.key]))
    if len(pairs) < 2:
        sys.exit(f"paired: {len(pairs)} targets with '{args.key}' in both; need at least 2")
    d = [a - b for _, a, b in pairs]
    n = len(d)
    rng = random.Random(args.seed)
    means = sorted(sum(d[rng.randrange(n)] for _ in range(n)) / n for _ in range(args.resamples))
    lo, hi = means[int(0.025 * args.resamples)], means[min(args.resamples - 1, int(0.975 * args.resamples))]
    for t, a, b in pairs:
        print(f"{t}\t{a:.3f}\t{b:.3f}\t{a - b:+.3f}")
    below = sum(1 for x in d if x < 0)
    va, vb = [a for _, a, _ in pairs], [b for _, _, b in pairs]
    print(f"{args.a} − {args.b} ({args.key}, {n} targets): mean {sum(d) / n:+.3f} "
          f"[{lo:+.3f}, {hi:+.3f}] (bootstrap 95 %, {args.resamples} resamples, seed {args.seed}); "
          f"A below B on {below} of {n}; A {min(va):.2f}–{max(va):.2f}, B {min(vb):.2f}–{max(vb):.2f}")
    if left_out:
        print(f"left out (a fit without '{args.key}', e.g. failed): {', '.join(left_out)}")


if __name__ == "__main__":
    main()
