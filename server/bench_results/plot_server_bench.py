#!/usr/bin/env python3
"""Latency curves of `morphd bench server` JSON files as one SVG (no plotting library needed).

  python3 server/bench_results/plot_server_bench.py OUT.svg LABEL=FILE.json [LABEL=FILE.json ...]

One panel per sampler key (ddpm60, ddim10, ddpm10_warm10 ...): p99 round trip (ms, from the intended send time) against
robots at 50 Hz, one line per arm (batched, unbatched) and per run; a point that misses the
capacity criteria (p99 > 10 ms, >= 0.1 % misses) is drawn hollow, a point with >= 0.1 %
degraded replies as a cross. Files written before `--runs` existed hold one run at the top
level; newer ones hold every run under `runs`. The 10 ms budget is the dashed line.
"""
import json
import sys

W, H = 560, 360  # one panel
ML, MR, MT, MB = 60, 20, 40, 50
P99_CAP = 20.0   # ms; higher (and misses, -1) are drawn at the top edge
COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


def runs_of(sampler):
    if sampler.get("runs"):
        return [(r.get("run", i), r["batched"], r["unbatched"]) for i, r in enumerate(sampler["runs"])]
    return [(0, sampler["batched"], sampler["unbatched"])]


def panel(out, x0, y0, key, series, criteria):
    xmax = 1
    for _, _, pts in series:
        for p in pts:
            xmax = max(xmax, p["robots"])
    xmax = xmax * 1.05

    def X(v):
        return x0 + ML + (W - ML - MR) * v / xmax

    def Y(ms):
        ms = P99_CAP if ms < 0 else min(ms, P99_CAP)
        return y0 + MT + (H - MT - MB) * (1 - ms / P99_CAP)

    out.append(f'<text x="{x0 + W / 2}" y="{y0 + 22}" text-anchor="middle" font-size="15">{key}: p99 round trip vs robots</text>')
    out.append(f'<rect x="{x0 + ML}" y="{y0 + MT}" width="{W - ML - MR}" height="{H - MT - MB}" fill="none" stroke="#444"/>')
    for ms in range(0, int(P99_CAP) + 1, 5):
        out.append(f'<text x="{x0 + ML - 6}" y="{Y(ms) + 4}" text-anchor="end" font-size="11">{ms}</text>')
        out.append(f'<line x1="{x0 + ML}" x2="{x0 + W - MR}" y1="{Y(ms)}" y2="{Y(ms)}" stroke="#eee"/>')
    step = max(1, int(xmax / 8 / 5 + 1) * 5)
    for v in range(0, int(xmax) + 1, step):
        out.append(f'<text x="{X(v)}" y="{y0 + H - MB + 16}" text-anchor="middle" font-size="11">{v}</text>')
    out.append(f'<text x="{x0 + W / 2}" y="{y0 + H - 12}" text-anchor="middle" font-size="12">robots at 50 Hz</text>')
    out.append(f'<text x="{x0 + 16}" y="{y0 + H / 2}" transform="rotate(-90 {x0 + 16} {y0 + H / 2})" text-anchor="middle" font-size="12">p99 ms</text>')
    budget = criteria.get("p99_ms", 10)
    out.append(f'<line x1="{x0 + ML}" x2="{x0 + W - MR}" y1="{Y(budget)}" y2="{Y(budget)}" stroke="#000" stroke-dasharray="5,4"/>')
    for i, (label, dash, pts) in enumerate(series):
        color = COLORS[i % len(COLORS)]
        pts = sorted(pts, key=lambda p: p["robots"])
        path = " ".join(f"{X(p['robots']):.1f},{Y(p['p99_ms']):.1f}" for p in pts)
        out.append(f'<polyline points="{path}" fill="none" stroke="{color}" stroke-width="1.5" {dash}/>')
        for p in pts:
            ok = 0 <= p["p99_ms"] <= budget and p["miss_fraction"] < criteria.get("max_miss_fraction", 0.001)
            x, y = X(p["robots"]), Y(p["p99_ms"])
            if p.get("degraded_fraction", 0) >= 0.001:
                out.append(f'<path d="M{x - 3},{y - 3}L{x + 3},{y + 3}M{x - 3},{y + 3}L{x + 3},{y - 3}" stroke="{color}"/>')
            else:
                fill = color if ok else "white"
                out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2.5" fill="{fill}" stroke="{color}"/>')
        ly = y0 + MT + 14 + 14 * i
        out.append(f'<line x1="{x0 + ML + 8}" x2="{x0 + ML + 28}" y1="{ly - 4}" y2="{ly - 4}" stroke="{color}" stroke-width="1.5" {dash}/>')
        out.append(f'<text x="{x0 + ML + 32}" y="{ly}" font-size="11">{label}</text>')


def main(argv):
    if len(argv) < 3 or any("=" not in a for a in argv[2:]):
        sys.exit(__doc__)
    files = [a.split("=", 1) for a in argv[2:]]
    data = [(label, json.load(open(path))) for label, path in files]
    keys = []
    for _, d in data:
        for k, v in d.items():  # ddpm60, ddim10, ddpm10_warm10 (--warm_start_steps), ...
            if isinstance(v, dict) and ("runs" in v or "batched" in v) and k not in keys:
                keys.append(k)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H * len(keys)}" font-family="sans-serif">',
           '<rect width="100%" height="100%" fill="white"/>']
    for ki, key in enumerate(keys):
        series = []
        criteria = {}
        for label, d in data:
            if key not in d:
                continue
            criteria = d.get("criteria", {})
            for run, b, u in runs_of(d[key]):
                srv = b.get("capacity_robots_server_misses")
                srv = f" (server misses only {srv})" if srv is not None else ""
                series.append((f"{label} batched run {run}: cap {b['capacity_robots']}{srv}", "", b["points"]))
                series.append((f"{label} unbatched run {run}: cap {u['capacity_robots']}",
                               'stroke-dasharray="2,2"', u["points"]))
        panel(out, 0, H * ki, key, series, criteria)
    out.append("</svg>")
    with open(argv[1], "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv)
