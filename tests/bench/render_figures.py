#!/usr/bin/python3
"""Renders every bundled scene as docs/figures.md shows it and prints the table rows.

Usage: tests/bench/render_figures.py build/dmap [WORK_DIR]
Writes docs/figures/SCENE.png (256x256; Figure 5 at 640x128, Figure 10 at 320x256) and
prints one markdown row per object: render stage / whole process seconds (wall clock),
normal error mean / p95 / max (deg), hit error mean / max (voxels), irregular fraction,
all from the render report (`dmap render SCENE -o OUT.exr --png P.png --res WxH --report R.json`).
"""
import glob, json, os, subprocess, sys, time

dmap = sys.argv[1]
work = sys.argv[2] if len(sys.argv) > 2 else "/tmp/dmap_figures"
root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.makedirs(work, exist_ok=True)
sizes = {"fig5_r3": "640x128", "fig5_r30": "640x128", "fig10_brain": "320x256"}

def fmt(v, digits):
    return "–" if v is None else ("%." + str(digits) + "f") % v

for scene in sorted(glob.glob(os.path.join(root, "scenes", "fig*.json"))):
    name = os.path.splitext(os.path.basename(scene))[0]
    png = os.path.join(root, "docs", "figures", name + ".png")
    rep = os.path.join(work, name + ".json")
    t0 = time.monotonic()
    subprocess.run([dmap, "render", scene, "-o", os.path.join(work, name + ".exr"), "--png", png,
                    "--res", sizes.get(name, "256x256"), "--report", rep, "--quiet"], check=True)
    wall = time.monotonic() - t0
    r = json.load(open(rep))
    for i, o in enumerate(r["objects"]):
        n = o.get("normal_error_deg") or {}
        h = o.get("hit_error_voxels") or {}
        pic = "![%s](figures/%s.png)" % (name, name) if i == 0 else ""
        tm = "%.3f / %.2f" % (r["render_seconds"], wall) if i == 0 else ""
        normal = "–" if not n else "%s / %s / %s" % (fmt(n.get("mean"), 3), fmt(n.get("p95"), 3), fmt(n.get("max"), 2))
        hit = "–" if not h else "%s / %s" % (fmt(h.get("mean"), 4), fmt(h.get("max"), 3))
        print("| %s | %s | %s | %s | %s | %.3f |" % (pic, o["name"], tm, normal, hit, o["irregular_fraction"]))
