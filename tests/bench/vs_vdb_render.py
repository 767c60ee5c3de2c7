#!/usr/bin/env python3
"""Interleaved whole-process timing of dmap render against vdb_render.

hyperfine (tests/bench/bench_render.sh) runs each command's runs back to back, so the
VM's drift of 20-40 % within minutes can land on one side. This alternates the
two programs, pair after pair (vdb_render first in even pairs, dmap first in odd
ones), and reports the median wall time of each and the median of the per-pair
ratios. The same files, resolution, sample count and view as bench_render.sh.

With --idle S every run is preceded by S seconds of idle: this VM hands memory
freed by the last process back to the host after ~2 s (free page reporting), so
that measures both programs with cold memory, as a user's single render meets it.

Usage: tests/bench/vs_vdb_render.py [-n PAIRS] [--idle S] [--input FILE ...] DMAP_EXE
(run from the folder of tests/bench/bench_render.sh's files: s.vdb, c.vdb, ...)
"""
import argparse
import os
import statistics
import subprocess
import tempfile
import time

DMAP_VIEW = ["--eye", "1.5,1.5,2.5", "--look-at", "0,0,0", "--fov", "44.8", "--res", "1920x1080", "--quiet"]
VDB_RENDER_VIEW = ["-translate", "1.5,1.5,2.5", "-lookat", "0,0,0", "-res", "1920x1080"]


IDLE = 0.0


def wall(cmd):
    if IDLE > 0:
        time.sleep(IDLE)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=10, help="pairs per input (default 10)")
    ap.add_argument("--input", nargs="+", default=["s.vdb", "c.vdb"], help="grid files (default s.vdb c.vdb)")
    ap.add_argument("--idle", type=float, default=0.0, help="seconds of idle before every run (cold memory)")
    ap.add_argument("dmap")
    a = ap.parse_args()
    global IDLE
    IDLE = a.idle
    tmp = tempfile.mkdtemp(prefix="dmap_vs_")
    for f in a.input:
        peer = ["vdb_render", f, os.path.join(tmp, "vr.exr")] + VDB_RENDER_VIEW
        ours = [a.dmap, "render", f, "-o", os.path.join(tmp, "d.exr")] + DMAP_VIEW
        wall(peer), wall(ours)  # warm-up: page cache
        tp, td = [], []
        for i in range(a.n):
            if i % 2 == 0:
                tp.append(wall(peer))
                td.append(wall(ours))
            else:
                td.append(wall(ours))
                tp.append(wall(peer))
        ratio = statistics.median(p / d for p, d in zip(tp, td))
        print("%-8s vdb_render median %.3f s, dmap median %.3f s, median per-pair ratio %.2fx (%d pairs; min %.2fx, max %.2fx)"
              % (f, statistics.median(tp), statistics.median(td), ratio, a.n,
                 min(p / d for p, d in zip(tp, td)), max(p / d for p, d in zip(tp, td))))


if __name__ == "__main__":
    main()
