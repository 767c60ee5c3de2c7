#!/usr/bin/env python3
"""Plots a dmap sweep: error against seconds and error against bytes, one curve
per value of the first knob (points along the others), the Pareto front (no
other setting both faster or smaller and more accurate) ringed and joined.

Usage: sweep_plot.py DIR/sweep.csv DIR   (writes DIR/<error>_vs_<cost>.png)
Needs matplotlib (Debian: python3-matplotlib)."""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ERRORS = [("error_mean_voxels", "mean |distance error| (voxels)"),
          ("crossing_error_mean_voxels", "mean |exact distance| at the zero crossings (voxels)"),
          ("normal_error_mean_deg", "mean normal error (degrees)")]
COSTS = [("convert_seconds", "convert seconds"), ("render_seconds", "render seconds"),
         ("file_bytes", "file bytes")]
MEASURED = {"status", "file_bytes", "convert_peak_kb", "render_peak_kb"}


def number(s):
    try:
        v = float(s)
        return v if math.isfinite(v) else None
    except ValueError:
        return None


def pareto(points):
    """Indices of the points no other point beats on both cost and error."""
    front = []
    for i, (c, e) in enumerate(points):
        if not any((c2 <= c and e2 <= e) and (c2 < c or e2 < e) for j, (c2, e2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def main():
    path, out = sys.argv[1], sys.argv[2]
    with open(path) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    if not rows:
        return
    columns = list(rows[0].keys())
    knobs = columns[:columns.index("status")]
    rows = [r for r in rows if r["status"] == "0"]
    written = 0
    for ekey, elabel in ERRORS:
        for ckey, clabel in COSTS:
            pts = [(number(r.get(ckey, "")), number(r.get(ekey, "")), r) for r in rows]
            pts = [p for p in pts if p[0] is not None and p[1] is not None]
            if len(pts) < 2:
                continue
            fig, ax = plt.subplots(figsize=(6.4, 4.4))
            groups = {}
            for c, e, r in pts:
                groups.setdefault(r[knobs[0]], []).append((c, e, r))
            for value, g in groups.items():
                g.sort(key=lambda p: p[0])
                label = "%s=%s" % (knobs[0], value)
                ax.plot([p[0] for p in g], [p[1] for p in g], "o-", label=label)
                for c, e, r in g:
                    if len(knobs) > 1:
                        ax.annotate(",".join(r[k] for k in knobs[1:]), (c, e), fontsize=7,
                                    textcoords="offset points", xytext=(4, 3))
            front = pareto([(p[0], p[1]) for p in pts])
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=0.8, label="Pareto front")
            ax.scatter([pts[i][0] for i in front], [pts[i][1] for i in front], s=90, facecolors="none",
                       edgecolors="k")
            ax.set_xlabel(clabel)
            ax.set_ylabel(elabel)
            if all(p[1] > 0 for p in pts):
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
            ax.set_title("dmap sweep: %s" % " x ".join(knobs), fontsize=10)
            fig.tight_layout()
            fig.savefig(os.path.join(out, "%s_vs_%s.png" % (ekey, ckey)), dpi=110)
            plt.close(fig)
            written += 1
    print("sweep_plot: %d plot(s) in %s" % (written, out))


if __name__ == "__main__":
    main()
