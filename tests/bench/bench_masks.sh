#!/bin/sh
# Benchmark (not a test): the knee-sized mask of docs/masks.md (304 x 300 x 91, 1 mm) through
# `dmap convert --method M` for cesn, naive and gaussian, side by side with hyperfine, then
# one run per method with --report for the per-stage times. Usage:
#   tests/bench/bench_masks.sh [path/to/dmap] [runs]
# Results: docs/performance.md, section "Masks".
set -eu
DMAP=${1:-build/dmap}
RUNS=${2:-5}
DMAP=$(readlink -f "$DMAP")
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
/usr/bin/python3 - <<'PY'
import numpy as np
z, y, x = np.mgrid[0:91, 0:300, 0:304].astype(np.float32); x -= 152; y -= 150; zz = (z - 45) * 3.0
shaft = np.sqrt(x * x * 0.5 + zz * zz * 0.05) - 40
c1 = np.sqrt((x - 30) ** 2 + (y - 90) ** 2 * 1.5 + zz * zz * 0.3) - 55
c2 = np.sqrt((x + 30) ** 2 + (y - 90) ** 2 * 1.5 + zz * zz * 0.3) - 55
d = np.minimum(shaft, np.minimum(c1, c2)); d[np.abs(y) > 140] = 1
(d < 0).astype(np.uint8).tofile('knee.raw')
PY
ARGS="knee.raw --dims 304,300,91 --spacing 1,1,1 --quiet"
hyperfine --warmup 1 --runs "$RUNS" --export-markdown bench.md \
    -n cesn "$DMAP convert $ARGS --method cesn -o cesn.vdb" \
    -n naive "$DMAP convert $ARGS --method naive -o naive.vdb" \
    -n gaussian "$DMAP convert $ARGS --method gaussian -o gaussian.vdb"
cat bench.md
for m in cesn naive gaussian; do
    "$DMAP" convert $ARGS --method $m -o $m.vdb --report $m.json
done
/usr/bin/python3 - <<'PY'
import json
for m in ("cesn", "naive", "gaussian"):
    g = json.load(open(m + ".json"))["grids"][0]
    st = g["stages"]; mk = g["mask"]
    print(m, "| iterations", mk.get("iterations"), "| nodes", mk.get("nodes"), "| triangles", mk.get("triangles"),
          "| sign", mk.get("sign_method"), mk.get("sign_agreement"), "(boundary)", mk.get("sign_agreement_all"), "(all) | active", g["active_voxels"])
    print("   ", ", ".join("%s %.3f" % (k, v) for k, v in st.items() if "/" not in k),
          "| mesh path:", ", ".join("%s %.3f" % (k, v) for k, v in st.items() if "/" in k))
PY
