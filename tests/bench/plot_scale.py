#!/usr/bin/python3
"""Plots bench_scale.sh's CSV: time and peak memory against active voxels, dmap and the
peers, log-log. Usage: plot_scale.py scale.csv scale.png"""
import csv
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows = list(csv.DictReader(open(sys.argv[1])))
n = [float(r["active_voxels"]) for r in rows]
col = lambda k, s=1.0: [float(r[k]) * s for r in rows]
fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
ax[0].loglog(n, col("dmap_convert_s"), "o-", label="dmap convert (float .vdb)")
ax[0].loglog(n, col("vdb_tool_convert_s"), "s--", label="vdb_tool -sphere")
ax[0].loglog(n, col("dmap_render_s"), "o-", label="dmap render 1920x1080")
ax[0].loglog(n, col("vdb_render_s"), "s--", label="vdb_render 1920x1080")
ax[0].set_ylabel("seconds (whole process)")
ax[1].loglog(n, col("dmap_convert_kb", 1e-6), "o-", label="dmap convert")
ax[1].loglog(n, col("vdb_tool_convert_kb", 1e-6), "s--", label="vdb_tool -sphere")
ax[1].loglog(n, col("dmap_render_kb", 1e-6), "o-", label="dmap render")
ax[1].loglog(n, col("vdb_render_kb", 1e-6), "s--", label="vdb_render")
ax[1].set_ylabel("peak RSS (GB)")
ax[2].semilogx(n, col("vdb_bytes_per_voxel"), "o-", label="float .vdb")
ax[2].semilogx(n, col("half_vdb_bytes_per_voxel"), "o-", label="half .vdb")
ax[2].semilogx(n, col("fp8_nvdb_bytes_per_voxel"), "o-", label="fp8 .nvdb (blosc)")
ax[2].set_ylabel("file bytes per active voxel")
for a in ax:
    a.set_xlabel("active voxels")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=8)
fig.suptitle("dmap and OpenVDB's tools from 1e5 to 1e9 active voxels (spheres, half-width 3)")
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=90)
