#!/usr/bin/env python3
"""The lookahead curve as an SVG (no plotting library needed): the `nested` row of `nod eval
--by-source --nested [--max-lookahead-ms L] --json OUT` runs, one per lookahead.

    scripts/plot_lookahead.py OUT.svg 0=live.json 100=l100.json 250=l250.json whole=blend.json

Three panels against the lookahead: sync gain and pitch r (± SE over clips), and the two-sample
AUC (0.5: a classifier cannot tell the motion from the speakers').
"""
import json
import sys

# (key, title, the scale's floor)
PANELS = [("sync_gain", "sync gain", 0.0), ("r_pitch", "pitch r", 0.0),
          ("two_sample_auc", "AUC (0.5: like a person's)", 0.5)]
W, H, PAD = 240, 180, 40


def nested_row(path):
    with open(path) as f:
        table = json.load(f)
    return next(m for m in table["methods"] if m["name"] == "nested")


def main():
    out, pairs = sys.argv[1], [a.split("=", 1) for a in sys.argv[2:]]
    if len(pairs) < 2:
        sys.exit("plot_lookahead: give OUT.svg and at least two LABEL=JSON")
    rows = [(label, nested_row(path)) for label, path in pairs]
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{3 * W}" height="{H + 30}" '
             'font-family="sans-serif" font-size="11">']
    for p, (key, title, floor) in enumerate(PANELS):
        x0 = p * W
        vals = [r[key] for _, r in rows]
        ses = [r.get(key + "_se") or 0.0 for _, r in rows]
        lo = min(v - s for v, s in zip(vals, ses))
        hi = max(v + s for v, s in zip(vals, ses))
        lo, hi = min(lo, floor), hi + 0.1 * (hi - lo or 1.0)
        def y(v):
            return PAD / 2 + (H - PAD) * (1 - (v - lo) / (hi - lo))
        def x(i):
            return x0 + PAD + i * (W - 1.5 * PAD) / (len(rows) - 1)
        parts.append(f'<text x="{x0 + PAD}" y="12">{title}</text>')
        parts.append(f'<line x1="{x0 + PAD}" y1="{y(lo)}" x2="{x0 + W - PAD / 2}" y2="{y(lo)}" stroke="#999"/>')
        for t in (lo, (lo + hi) / 2, hi):
            parts.append(f'<text x="{x0 + 2}" y="{y(t) + 4}">{t:.2f}</text>')
        pts = " ".join(f"{x(i)},{y(v)}" for i, v in enumerate(vals))
        parts.append(f'<polyline points="{pts}" fill="none" stroke="#1f6feb" stroke-width="2"/>')
        for i, ((label, _), v, s) in enumerate(zip(rows, vals, ses)):
            parts.append(f'<line x1="{x(i)}" y1="{y(v - s)}" x2="{x(i)}" y2="{y(v + s)}" stroke="#1f6feb"/>')
            parts.append(f'<circle cx="{x(i)}" cy="{y(v)}" r="3" fill="#1f6feb"/>')
            parts.append(f'<text x="{x(i) - 10}" y="{H + 5}">{label}</text>')
    parts.append(f'<text x="{W}" y="{H + 25}">lookahead (ms); nested leave-one-source-out</text></svg>')
    with open(out, "w") as f:
        f.write("\n".join(parts) + "\n")


if __name__ == "__main__":
    main()
