#!/usr/bin/env python3
"""Interleaved A/B timing of dmap builds on the render benchmark.

This VM's speed drifts by 5-10 % within minutes, and hyperfine runs one command's
runs back to back, so a change of a few per cent shows up as noise (two copies of
one binary have differed by 2 % that way). This runs the builds in alternating
order, pair after pair, and reports the median of the per-pair ratios of the
report's render stage, of the report's total, and of the process's wall time
(start-up and library loading included).

Usage: tests/bench/ab_render.py [-n PAIRS] [--input FILE] EXE_A EXE_B [EXE_C ...]
(run from the folder of tests/bench/bench_render.sh's files: s.vdb, c.vdb, ...).
AB_VIEW replaces the benchmark's camera and resolution flags, e.g.
AB_VIEW="--eye 2,-1,1.5 --look-at 0.1,0,0 --fov 35 --res 1600x900".
"""
import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time

VIEW = os.environ.get("AB_VIEW", "--eye 1.5,1.5,2.5 --look-at 0,0,0 --fov 44.8 --res 1920x1080").split() + ["--quiet"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=12, help="pairs (default 12)")
    ap.add_argument("--input", default="s.vdb", help="grid file (default s.vdb)")
    ap.add_argument("exes", nargs="+")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="dmap_ab_")

    def run(k):
        rep = os.path.join(tmp, "r%d.json" % k)
        w0 = time.perf_counter()
        subprocess.run([a.exes[k], "render", a.input, "-o", os.path.join(tmp, "o%d.exr" % k), "--report", rep] + VIEW,
                       check=True)
        wall = time.perf_counter() - w0
        r = json.load(open(rep))
        return r["render_seconds"], r["seconds"], wall

    for k in range(len(a.exes)):
        run(k)  # warm-up: page cache, warm free memory
    stage = [[] for _ in a.exes]
    total = [[] for _ in a.exes]
    wall = [[] for _ in a.exes]
    for i in range(a.n):
        order = range(len(a.exes)) if i % 2 == 0 else reversed(range(len(a.exes)))
        for k in order:
            s, t, w = run(k)
            stage[k].append(s)
            total[k].append(t)
            wall[k].append(w)
    for k, e in enumerate(a.exes):
        print("%-28s medians: render stage %6.1f ms, report total %6.1f ms, process wall %6.1f ms" %
              (e, 1e3 * statistics.median(stage[k]), 1e3 * statistics.median(total[k]), 1e3 * statistics.median(wall[k])))
    for k in range(1, len(a.exes)):
        rs = statistics.median(x / y for x, y in zip(stage[0], stage[k]))
        rt = statistics.median(x / y for x, y in zip(total[0], total[k]))
        rw = statistics.median(x / y for x, y in zip(wall[0], wall[k]))
        print("A / %s: median per-pair ratio, render stage %.3f, report total %.3f, process wall %.3f"
              " (above 1: faster than A)" % (a.exes[k], rs, rt, rw))


if __name__ == "__main__":
    main()
