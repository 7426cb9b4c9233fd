#!/usr/bin/env python3
"""Plots eigen_bench's Figure-18 table as an SVG (no third-party modules).

Usage: plot_eigen_bench.py BENCH.json OUT.svg
BENCH.json is eigen_bench's --benchmark_out (JSON), run with repetitions; the
"min" aggregate of CPU time is plotted when present, else the plain runs.
X: patch size a; Y: seconds for SmallestEigenpairs; one line per m; solid =
smooth surface, dashed = bunny patch.
"""
import json
import re
import sys

COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]


def load(path):
    runs = json.load(open(path))["benchmarks"]
    has_min = any(r.get("aggregate_name") == "min" for r in runs)
    series = {}  # (source, m) -> {a: seconds}
    for r in runs:
        if has_min and r.get("aggregate_name") != "min":
            continue
        match = re.match(r"SmallestEigenpairs/(\w+)/(\d+)/(\d+)", r["name"])
        if not match:
            continue
        source, a, m = match.group(1), int(match.group(2)), int(match.group(3))
        if m == 200:
            continue  # the single 2000/200 point is in the table, not a line
        scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[r["time_unit"]]
        series.setdefault((source, m), {})[a] = r["cpu_time"] * scale
    return series


def main():
    series = load(sys.argv[1])
    width, height, left, bottom, top, right = 640, 420, 70, 50, 30, 150
    xs = sorted({a for s in series.values() for a in s})
    ymax = max(t for s in series.values() for t in s.values()) * 1.1
    x0, x1 = min(xs), max(xs)

    def px(a):
        return left + (a - x0) / (x1 - x0) * (width - left - right)

    def py(t):
        return height - bottom - t / ymax * (height - bottom - top)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{left}" y="18">SmallestEigenpairs, k = 8, single thread (CPU s)</text>']
    out.append(f'<line x1="{left}" y1="{py(0)}" x2="{width - right}" y2="{py(0)}" stroke="black"/>')
    out.append(f'<line x1="{left}" y1="{py(0)}" x2="{left}" y2="{top}" stroke="black"/>')
    for a in xs:
        out.append(f'<text x="{px(a)}" y="{py(0) + 18}" text-anchor="middle">{a}</text>')
    step = 0.1 if ymax < 1.5 else 0.5
    t = 0.0
    while t <= ymax:
        out.append(f'<line x1="{left - 4}" y1="{py(t)}" x2="{width - right}" y2="{py(t)}" '
                   f'stroke="#ddd"/>')
        out.append(f'<text x="{left - 8}" y="{py(t) + 4}" text-anchor="end">{t:.1f}</text>')
        t += step
    out.append(f'<text x="{(left + width - right) / 2}" y="{height - 12}" '
               f'text-anchor="middle">patch size a (points)</text>')
    ms = sorted({m for _, m in series})
    for (source, m), points in sorted(series.items()):
        color = COLORS[ms.index(m) % len(COLORS)]
        dash = ' stroke-dasharray="6,4"' if source != "surface" else ""
        path = " ".join(f"{px(a):.1f},{py(points[a]):.1f}" for a in sorted(points))
        out.append(f'<polyline points="{path}" fill="none" stroke="{color}" stroke-width="2"{dash}/>')
    for i, m in enumerate(ms):
        y = top + 20 + 18 * i
        out.append(f'<line x1="{width - right + 15}" y1="{y}" x2="{width - right + 40}" y2="{y}" '
                   f'stroke="{COLORS[i % len(COLORS)]}" stroke-width="2"/>')
        out.append(f'<text x="{width - right + 45}" y="{y + 4}">m = {m}</text>')
    y = top + 20 + 18 * len(ms) + 10
    out.append(f'<text x="{width - right + 15}" y="{y}">solid: surface</text>')
    out.append(f'<text x="{width - right + 15}" y="{y + 16}">dashed: bunny</text>')
    out.append("</svg>")
    open(sys.argv[2], "w").write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
