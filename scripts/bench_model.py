#!/usr/bin/env python3
"""`make bench-model`: the FIND network in candle (`lib/benches/model.rs`, release) and the
same network in PyTorch on the CPU, side by side in one run, with ratios (PyTorch time /
candle time: above 1 means candle is faster).

The network is the paper's config (`ModelConfig::paper()`): γ(x) = [x, sin(2π·xB), cos(2π·xB)]
with N = 10 frequencies (63 wide), a trunk of 4 × (Linear 256 + tanh) giving g, a
displacement head on [g, shape, pose] and a colour head on [g, texture], each
3 × (Linear 256 + tanh) then Linear → 3, displacement = 0.1·tanh, colour = ½(1 + tanh);
codes of 100, one per evaluation, concatenated to every point as the official code does.
Loss = mean(d²) + mean((c − ½)²). A training step is forward, backward and one Adam step
(lr 5e-5) over every weight and the three codes.

Each side and each point count runs in its own process (so that peak RSS is per size), the
two sides alternating for --rounds rounds, each side keeping the best of its rounds'
medians (the shared host's speed drifts); both use 2 threads unless --threads says otherwise.

Usage: scripts/bench_model.py [--points 1000,10000,100000] [--repeats 5] [--threads 2]
                              [--rounds 2] [--json out.json]
       scripts/bench_model.py --torch-worker N --repeats R --threads T   (one PyTorch run)
PyTorch comes from scripts/requirements-bench.txt (not the test venv).
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def rss_mib():
    cur = peak = float("nan")
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                cur = int(line.split()[1]) / 1024
            elif line.startswith("VmHWM:"):
                peak = int(line.split()[1]) / 1024
    return cur, peak


def reset_peak():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def median_time(repeats, fn):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def torch_worker(n, repeats, threads):
    import torch
    from torch import nn

    torch.set_num_threads(threads)
    torch.manual_seed(1)

    class Find(nn.Module):
        def __init__(self, frequencies=10, width=256, trunk=4, head=3, code=100):
            super().__init__()
            m = 3 * frequencies
            b = torch.zeros(3, m)
            for k in range(1, frequencies + 1):
                for j in range(3):
                    b[j, 3 * (k - 1) + j] = k
            self.register_buffer("b", b)
            enc = 3 + 2 * m
            self.trunk = nn.ModuleList([nn.Linear(enc if i == 0 else width, width) for i in range(trunk)])

            def mlp(first):
                return nn.ModuleList([nn.Linear(first if i == 0 else width, width) for i in range(head)]
                                     + [nn.Linear(width, 3)])

            self.disp = mlp(width + 2 * code)
            self.col = mlp(width + code)

        def head(self, layers, h):
            for layer in layers[:-1]:
                h = torch.tanh(layer(h))
            return layers[-1](h)

        def forward(self, x, shape, pose, tex):
            a = (x @ self.b) * (2 * math.pi)
            h = torch.cat([x, torch.sin(a), torch.cos(a)], 1)
            for layer in self.trunk:
                h = torch.tanh(layer(h))
            n = x.shape[0]
            d_in = torch.cat([h, shape.expand(n, -1), pose.expand(n, -1)], 1)
            c_in = torch.cat([h, tex.expand(n, -1)], 1)
            d = 0.1 * torch.tanh(self.head(self.disp, d_in))
            c = 0.5 * (torch.tanh(self.head(self.col, c_in)) + 1)
            return d, c

    net = Find()
    params = sum(p.numel() for p in net.parameters())
    g = torch.Generator().manual_seed(1)
    code = lambda: (torch.rand(1, 100, generator=g) * 0.2 - 0.1)
    s, p, t = code(), code(), code()
    x = torch.rand(n, 3, generator=g) * 0.3 - 0.15

    def loss(s, p, t):
        d, c = net(x, s, p, t)
        return (d ** 2).mean() + ((c - 0.5) ** 2).mean()

    r = min(repeats, 3) if n >= 100_000 else repeats
    base, _ = rss_mib()
    reset_peak()
    fwd = median_time(r, lambda: net(x, s, p, t)[0].sum().item())

    def fb():
        net.zero_grad(set_to_none=True)
        loss(s, p, t).backward()

    fwd_bwd = median_time(r, fb)
    _, peak_fb = rss_mib()
    codes = [s.clone().requires_grad_(True), p.clone().requires_grad_(True), t.clone().requires_grad_(True)]
    opt = torch.optim.Adam(list(net.parameters()) + codes, lr=5e-5)

    def step():
        opt.zero_grad(set_to_none=True)
        l = loss(*codes)
        l.backward()
        opt.step()
        return l.item()

    train = median_time(r, step)
    _, peak = rss_mib()
    print(json.dumps({
        "side": "pytorch", "points": n, "threads": torch.get_num_threads(), "params": params,
        "repeats": r, "torch": torch.__version__,
        "forward_ms": fwd * 1e3, "forward_backward_ms": fwd_bwd * 1e3, "train_step_ms": train * 1e3,
        "base_rss_mib": base, "peak_rss_forward_backward_mib": peak_fb, "peak_rss_mib": peak,
    }))


def best_of(runs):
    """One side's figures over its rounds: the fastest median of each timing, the largest peak."""
    out = dict(runs[0])
    for key in ("forward_ms", "forward_backward_ms", "train_step_ms"):
        out[key] = min(r[key] for r in runs)
    for key in ("peak_rss_mib", "peak_rss_forward_backward_mib"):
        out[key] = max(r[key] for r in runs)
    out["rounds"] = len(runs)
    return out


def run_json(cmd, env):
    out = subprocess.run(cmd, env=env, cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", default="1000,10000,100000")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds per size (best of)")
    ap.add_argument("--torch-worker", type=int)
    ap.add_argument("--json")
    ap.add_argument("--cargo", default=os.environ.get("CARGO", "cargo"))
    a = ap.parse_args()
    if a.torch_worker:
        torch_worker(a.torch_worker, a.repeats, a.threads)
        return
    import importlib.util
    if importlib.util.find_spec("torch") is None:
        sys.exit(f"bench_model: PyTorch is not installed for {sys.executable}; "
                 "run `make bench-venv` and use .venv-bench/bin/python (scripts/requirements-bench.txt)")
    env = dict(os.environ, RAYON_NUM_THREADS=str(a.threads), OMP_NUM_THREADS=str(a.threads))
    subprocess.run([a.cargo, "bench", "-q", "-p", "find", "--bench", "model", "--locked", "--no-run"],
                   cwd=ROOT, check=True)
    # The host is shared and its speed drifts by up to 2x within minutes: each size runs in
    # `--rounds` alternating rounds (ours, theirs, ours, theirs, ...) and each side keeps, per
    # figure, the best of its rounds' medians (peak memory: the largest round).
    rows = []
    for n in [int(v) for v in a.points.split(",")]:
        ours_r, theirs_r = [], []
        for _ in range(a.rounds):
            ours_r.append(run_json([a.cargo, "bench", "-q", "-p", "find", "--bench", "model", "--locked", "--",
                                    "--points", str(n), "--repeats", str(a.repeats)], env))
            theirs_r.append(run_json([sys.executable, __file__, "--torch-worker", str(n), "--repeats",
                                      str(a.repeats), "--threads", str(a.threads)], env))
        rows.append((best_of(ours_r), best_of(theirs_r)))
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"\n## FIND network (paper config, {rows[0][0]['params']:,} parameters), f32 CPU, "
          f"{a.threads} threads; candle vs PyTorch {rows[0][1]['torch']}; load {load:.1f}; {platform.node()}; "
          f"best of {a.rounds} alternating rounds of {a.repeats}-repeat medians")
    print("| points | work | candle (ms) | PyTorch (ms) | ratio |")
    print("|---:|---|---:|---:|---:|")
    for ours, theirs in rows:
        for key, name in [("forward_ms", "forward"), ("forward_backward_ms", "forward + backward"),
                          ("train_step_ms", "training step (fwd + bwd + Adam)")]:
            print(f"| {ours['points']:,} | {name} | {ours[key]:.1f} | {theirs[key]:.1f} | "
                  f"{theirs[key] / ours[key]:.2f}× |")
    print("\n| points | candle peak RSS (MiB) | PyTorch peak RSS (MiB) | candle base | PyTorch base |")
    print("|---:|---:|---:|---:|---:|")
    for ours, theirs in rows:
        print(f"| {ours['points']:,} | {ours['peak_rss_mib']:.0f} | {theirs['peak_rss_mib']:.0f} | "
              f"{ours['base_rss_mib']:.0f} | {theirs['base_rss_mib']:.0f} |")
    if a.json:
        Path(a.json).write_text(json.dumps([{"candle": o, "pytorch": t} for o, t in rows], indent=1))


if __name__ == "__main__":
    main()
