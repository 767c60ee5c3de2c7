#!/usr/bin/env bash
# The error-against-time study (not a test): dmap sweep over the knobs that
# matter on the paper's small sphere, a 30-voxel sphere and the bunny, then
# docs/error-vs-time.md with a table per sweep and its plots in
# docs/figures/study/. Usage: tests/bench/study.sh [BUILD_DIR] [REPEAT]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
dmap=$(cd "${1:-$root/build}" && pwd)/dmap
repeat=${2:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
figs=$root/docs/figures/study
mkdir -p "$figs"

cat > "$work/r3.json" <<'EOF'
{"objects": [{"name": "ball", "source": {"sphere": {"center": [0, 0, 0], "radius": 3}}}],
 "camera": {"eye": [0, 0, 12], "look_at": [0, 0, 0], "fov": 40}, "image": {"width": 512, "height": 512}}
EOF
cat > "$work/r30.json" <<'EOF'
{"objects": [{"name": "ball", "source": {"sphere": {"center": [0, 0, 0], "radius": 30}}}],
 "camera": {"eye": [0, 0, 120], "look_at": [0, 0, 0], "fov": 40}, "image": {"width": 512, "height": 512}}
EOF
run() { # name input args...   (STUDY_DOCS_ONLY=1: keep the CSVs, regenerate the page)
  local name=$1 input=$2
  shift 2
  [ -n "${STUDY_DOCS_ONLY:-}" ] && return 0
  "$dmap" sweep "$input" -o "$work/$name" --repeat "$repeat" --quiet "$@"
  cp "$work/$name/sweep.csv" "$figs/$name.csv"
  for p in "$work/$name"/*.png; do [ -e "$p" ] && cp "$p" "$figs/${name}_$(basename "$p")"; done
  return 0
}
run sphere3_voxel_encoding "$work/r3.json" --render --vary voxel-size=1,0.5,0.25 --vary encoding=float,fp16,fp8
run sphere3_normals "$work/r3.json" --vary normals=distance,binary,gaussian7,gaussian13,gaussian19 --vary voxel-size=1,0.5
run sphere30_halfwidth "$work/r30.json" --render --vary half-width=1,2,3,5 --vary encoding=float,fp8
run bunny_resolution "$root/scenes/bunny.ply" --vary resolution=64,128,256 --vary encoding=float,fp8
run sphere30_threads "$work/r30.json" --render --vary threads=1,2
run sphere3_samples "$work/r3.json" --vary samples=1,4,16 --vary voxel-size=1,0.5

# Masks: a sphere of radius 10 mm voxelised at 1 mm and at 0.5 x 0.5 x 1.25 mm (NRRD),
# with the sphere as the reference, so every method is measured against the truth;
# and the AAL brain atlas, with no truth but its own voxels (boundary sign agreement).
/usr/bin/python3 - "$work" <<'PY'
import sys, numpy as np
work = sys.argv[1]
c, R = np.array([24.3, 23.7, 24.1]), 10.0
for name, sp in (("iso", (1.0, 1.0, 1.0)), ("aniso", (0.5, 0.5, 1.25))):
    n = [int(round(48 / s)) for s in sp]
    z, y, x = np.meshgrid(*[np.arange(k) * s for k, s in zip(n[::-1], sp[::-1])], indexing="ij")
    m = ((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2 < R * R).astype(np.uint8)
    m.tofile("%s/ball_%s.raw" % (work, name))
    open("%s/ball_%s.nhdr" % (work, name), "w").write(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: %d %d %d\nspacings: %g %g %g\nencoding: raw\ndata file: ball_%s.raw\n"
        % (n[0], n[1], n[2], sp[0], sp[1], sp[2], name))
    open("%s/ball_%s.json" % (work, name), "w").write(
        '{"objects": [{"name": "ball", "source": {"mask": {"path": "ball_%s.nhdr", "reference": '
        '{"sphere": {"center": [%r, %r, %r], "radius": %r}}}}}], "camera": {"eye": [24, 24, 70], "look_at": [24, 24, 24], '
        '"fov": 40}, "image": {"width": 512, "height": 512}}' % (name, c[0], c[1], c[2], R))
PY
run mask_sphere_iso_method "$work/ball_iso.json" --render --vary method=cesn,cesn-paper,naive,gaussian,edt
run mask_sphere_aniso_method "$work/ball_aniso.json" --render --vary method=cesn,cesn-paper,naive,gaussian,edt
if [ -f /usr/share/mricron/templates/aal.nii.gz ]; then
  run brain_method "$root/scenes/fig10_brain.json" --render --vary method=cesn,cesn-paper,naive,gaussian,edt
fi

/usr/bin/python3 - "$figs" "$repeat" > "$root/docs/error-vs-time.md" <<'PY'
import csv, os, sys
figs, repeat = sys.argv[1], sys.argv[2]
show = ["convert_seconds", "file_bytes", "memory_bytes", "error_max_voxels", "error_mean_voxels", "net_error_mean_voxels",
        "crossing_error_mean_voxels", "sign_agreement_boundary", "render_seconds", "normal_error_mean_deg",
        "normal_error_p95_deg", "hit_error_mean_voxels"]
titles = {
    "sphere3_voxel_encoding": "Sphere of radius 3 (world units): voxel size x encoding",
    "sphere3_normals": "Sphere of radius 3: normal estimator x voxel size",
    "sphere30_halfwidth": "Sphere of radius 30: band half-width x encoding",
    "bunny_resolution": "Stanford bunny (3,674 triangles): resolution x encoding",
    "sphere30_threads": "Sphere of radius 30: threads",
    "sphere3_samples": "Sphere of radius 3: samples per pixel x voxel size",
    "mask_sphere_iso_method": "Mask of a sphere of radius 10 mm at 1 mm: method (against the exact sphere)",
    "mask_sphere_aniso_method": "Mask of a sphere of radius 10 mm at 0.5 x 0.5 x 1.25 mm: method (against the exact sphere)",
    "brain_method": "AAL brain atlas (181 x 217 x 181, 1 mm): method (no exact surface: boundary sign agreement)",
}
def fmt(v):
    try:
        x = float(v)
    except ValueError:
        return v
    if x == int(x) and abs(x) >= 1: return "%d" % x
    return "%.3g" % x
print("# Error against run time\n")
print("Generated by `tests/bench/study.sh` (every figure the median of %s runs of `dmap sweep`;" % repeat)
print("times on a shared 2-core VM drift, so compare within a table, not across). Errors are")
print("measured against the exact source: distance errors over every active voxel, normal and hit")
print("errors over every shaded pixel. Plots: mean error against seconds and bytes, one curve per")
print("value of the first knob, the Pareto front ringed (docs/figures/study/).\n")
print("dmap's defaults: encoding float, half-width 3 voxels, distance normals, 1 sample.\n")
for name, title in titles.items():
    path = os.path.join(figs, name + ".csv")
    if not os.path.exists(path): continue
    rows = list(csv.DictReader(l for l in open(path) if not l.startswith("#")))
    cols = list(rows[0].keys())
    knobs = cols[:cols.index("status")]
    shown = [c for c in show if c in cols and any(r[c] for r in rows)]
    print("## %s\n" % title)
    print("| " + " | ".join(knobs + shown) + " |")
    print("|" + "---|" * (len(knobs) + len(shown)))
    for r in rows:
        print("| " + " | ".join([r[k] for k in knobs] + [fmt(r[c]) for c in shown]) + " |")
    print()
    for p in sorted(os.listdir(figs)):
        if p.startswith(name + "_") and p.endswith(".png") and ("vs_convert_seconds" in p or "vs_render_seconds" in p):
            print("![%s](figures/study/%s)" % (p[:-4], p))
    print()
PY
/usr/bin/python3 - "$figs" >> "$root/docs/error-vs-time.md" <<'PY'
import csv, os, sys
figs = sys.argv[1]
def load(name):
    return list(csv.DictReader(l for l in open(os.path.join(figs, name + ".csv")) if not l.startswith("#")))
f = lambda r, k: float(r[k])
def pareto(rows, cost, err):
    """Rows no other row beats on both cost and error (ties kept)."""
    pts = [r for r in rows if r.get(cost) and r.get(err)]
    return [r for r in pts if not any(f(o, cost) <= f(r, cost) and f(o, err) <= f(r, err) and
                                      (f(o, cost) < f(r, cost) or f(o, err) < f(r, err)) for o in pts)]
def row(rows, **k):
    return next(r for r in rows if all(r[a.replace("_", "-")] == v for a, v in k.items()))
rec = []  # (goal, use, measured)
rows = load("sphere3_voxel_encoding")
ok = [r for r in rows if f(r, "normal_error_mean_deg") <= 1.0]
best = min(ok, key=lambda r: f(r, "render_seconds"))
rec.append(("radius-3 sphere, <= 1 degree mean normal error at the least render time",
            "voxel size %s, %s" % (best["voxel-size"], best["encoding"]),
            "%.3f degrees, %.4f s" % (f(best, "normal_error_mean_deg"), f(best, "render_seconds"))))
for vs in ("1", "0.5", "0.25"):
    fl, e8 = row(rows, voxel_size=vs, encoding="float"), row(rows, voxel_size=vs, encoding="fp8")
    rec.append(("radius-3 sphere at voxel size %s: fp8 instead of float" % vs, "fp8 if the error below is acceptable",
                "%+.3f degrees mean normal error; grid memory %.0f %%, file %.0f %% of float's"
                % (f(e8, "normal_error_mean_deg") - f(fl, "normal_error_mean_deg"),
                   100.0 * f(e8, "memory_bytes") / f(fl, "memory_bytes"), 100.0 * f(e8, "file_bytes") / f(fl, "file_bytes"))))
rows = load("sphere30_halfwidth")
for enc in ("float", "fp8"):
    rs = [r for r in rows if r["encoding"] == enc]
    ok = [r for r in rs if f(r, "normal_error_mean_deg") <= 0.2]
    best = min(ok, key=lambda r: f(r, "render_seconds") + 1e-9 * f(r, "file_bytes"))
    rec.append(("radius-30 sphere, %s: <= 0.2 degree mean normal error at the least render time" % enc,
                "half-width %s" % best["half-width"],
                "%.3f degrees, %.4f s (half-width 1: %.2f degrees, the stencil leaves the band)"
                % (f(best, "normal_error_mean_deg"), f(best, "render_seconds"), f(row(rs, half_width="1"), "normal_error_mean_deg"))))
rows = load("bunny_resolution")
for res in ("64", "128", "256"):
    fl, e8 = row(rows, resolution=res, encoding="float"), row(rows, resolution=res, encoding="fp8")
    rec.append(("bunny at resolution %s: fp8 instead of float" % res, "fp8 where 0.012 voxel is enough",
                "max distance error %.4f voxels (float %.2g); file %.0f %% of float's"
                % (f(e8, "error_max_voxels"), f(fl, "error_max_voxels"), 100.0 * f(e8, "file_bytes") / f(fl, "file_bytes"))))
rows = load("sphere3_normals")
rs = [r for r in rows if r["voxel-size"] == "1"]
best = min(rs, key=lambda r: f(r, "normal_error_mean_deg"))
d = row(rs, normals="distance")
rec.append(("radius-3 sphere at 1 voxel: the least normal error", best["normals"] + " normals",
            "%.2f degrees in %.4f s; distance normals %.2f degrees in %.4f s; binary %.1f degrees"
            % (f(best, "normal_error_mean_deg"), f(best, "render_seconds"), f(d, "normal_error_mean_deg"), f(d, "render_seconds"),
               f(row(rs, normals="binary"), "normal_error_mean_deg"))))
rows = load("sphere3_samples")
rs = [r for r in rows if r["voxel-size"] == "1"]
rec.append(("radius-3 sphere: samples per pixel", "1 unless edges must be antialiased",
            "normal error %s degrees for 1/4/16 samples, render %s s" %
            ("/".join("%.3f" % f(row(rs, samples=n), "normal_error_mean_deg") for n in ("1", "4", "16")),
             "/".join("%.3f" % f(row(rs, samples=n), "render_seconds") for n in ("1", "4", "16")))))
for name, label in (("mask_sphere_iso_method", "1 mm"), ("mask_sphere_aniso_method", "0.5 x 0.5 x 1.25 mm")):
    rows = [r for r in load(name) if r["status"] == "0"]
    best = min(rows, key=lambda r: f(r, "crossing_error_mean_voxels"))
    rec.append(("sphere mask at %s: the surface closest to the truth" % label, "method " + best["method"],
                "zero crossings %.3f voxels from the exact sphere (%s); normals %.2f degrees; boundary signs %.4f"
                % (f(best, "crossing_error_mean_voxels"),
                   ", ".join("%s %.3f" % (r["method"], f(r, "crossing_error_mean_voxels")) for r in rows if r is not best),
                   f(best, "normal_error_mean_deg"), f(best, "sign_agreement_boundary"))))
if os.path.exists(os.path.join(figs, "brain_method.csv")):
    rows = [r for r in load("brain_method") if r["status"] == "0"]
    rec.append(("AAL brain: convert time and sign faithfulness per method", "cesn (no exact surface to rank by)",
                "; ".join("%s %.2f s, boundary signs %.4f" % (r["method"], f(r, "convert_seconds"), f(r, "sign_agreement_boundary"))
                          for r in rows)))
rows = load("sphere30_threads")
rec.append(("radius-30 sphere: threads", "all cores (the default)",
            "render %s s with 1/2 threads" % "/".join("%.4f" % f(row(rows, threads=t), "render_seconds") for t in ("1", "2"))))
print("## Recommendations (computed from the tables above)\n")
print("| goal | use | measured |")
print("|---|---|---|")
for g, u, m in rec:
    print("| %s | %s | %s |" % (g, u, m))
print()

# Each default against the Pareto front of its sweep (cost, error), the other knobs held.
print("## dmap's defaults and the Pareto front\n")
print("| knob | default | sweep (other knobs held) | cost / error | on the front? |")
print("|---|---|---|---|---|")
def judge(knob, default, name, sel, cost, err, why=""):
    rows = [r for r in load(name) if r["status"] == "0" and all(r[k] == v for k, v in sel.items())]
    front = pareto(rows, cost, err)
    d = next(r for r in rows if r[knob] == default)
    on = any(r is d for r in front)
    held = ", ".join("%s %s" % kv for kv in sel.items()) or "-"
    verdict = "yes" if on else "no: " + ", ".join(r[knob] for r in front) + " dominate it" + (why and "; " + why)
    print("| %s | %s | %s (%s) | %s / %s | %s |" % (knob, default, name, held, cost, err, verdict))
judge("encoding", "float", "sphere3_voxel_encoding", {"voxel-size": "0.5"}, "file_bytes", "error_mean_voxels")
judge("half-width", "3", "sphere30_halfwidth", {"encoding": "float"}, "render_seconds", "normal_error_mean_deg",
      "kept at 3: the corners of the normal stencil's cells lie up to 2.45 voxels from a hit, and at 2 they are "
      "clamped to the background (the sphere does not show it; a sharper surface can). For fp8 files 2 is the better "
      "choice where normals matter: the quantum scales with the width")
judge("half-width", "3", "sphere30_halfwidth", {"encoding": "fp8"}, "render_seconds", "normal_error_mean_deg",
      "as above: use --half-width 2 for fp8")
judge("normals", "distance", "sphere3_normals", {"voxel-size": "1"}, "render_total_seconds", "normal_error_mean_deg",
      "the Gaussians win only on shapes a few voxels across and need the binary field built (docs/rendering.md)")
judge("samples", "1", "sphere3_samples", {"voxel-size": "1"}, "render_seconds", "normal_error_mean_deg")
judge("method", "cesn", "mask_sphere_iso_method", {}, "convert_seconds", "crossing_error_mean_voxels")
judge("method", "cesn", "mask_sphere_aniso_method", {}, "convert_seconds", "crossing_error_mean_voxels",
      "anisotropic masks: see docs/accuracy.md's mask table")
PY
echo "study: docs/error-vs-time.md and $figs"
