#!/usr/bin/env bash
# Does a scene that uses no AOV, no binary/Gaussian normals and no transparency pay
# for the code that supports them? The render stage of the normal build against a
# build with that code compiled out (-DDMAP_RENDER_PLAIN_ONLY=ON, which refuses
# scenes needing it), interleaved pairs (ab_render.py), on the render benchmark's
# sphere and cube (.vdb and fp8 .nvdb).
# Usage: tests/bench/bench_unused_paths.sh [BUILD_DIR] [PLAIN_BUILD_DIR] [PAIRS]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
full=$(realpath "${1:-$root/build}")/dmap
plainDir=${2:-$root/build-plain}
pairs=${3:-20}
cmake -S "$root" -B "$plainDir" -DCMAKE_BUILD_TYPE=Release -DDMAP_RENDER_PLAIN_ONLY=ON -DDMAP_BUILD_TESTS=OFF >/dev/null
cmake --build "$plainDir" -j2 --target dmap >/dev/null
plain=$(realpath "$plainDir")/dmap
dir=/tmp/dmap_bench_render
mkdir -p "$dir" && cd "$dir"
[ -f s.vdb ] || vdb_tool -sphere dim=512 radius=1 -write s.vdb >/dev/null
[ -f c.vdb ] || vdb_tool -platonic faces=6 dim=512 -write c.vdb >/dev/null
for g in s c; do [ -f ${g}_fp8.nvdb ] || "$full" convert $g.vdb -o ${g}_fp8.nvdb --encoding fp8 --quiet; done
# The plain build really lacks the code: it refuses an AOV.
if "$plain" render s.vdb -o /tmp/dmap_plain_check.exr --aov depth --quiet 2>/dev/null; then
  echo "bench_unused_paths: $plain rendered an AOV; not a plain build" >&2; exit 1
fi
for input in s.vdb c.vdb s_fp8.nvdb c_fp8.nvdb; do
  echo "== $input: A = full build, B = plain build"
  /usr/bin/python3 "$here/ab_render.py" -n "$pairs" --input "$input" "$full" "$plain"
done
# The control: the normal build against a copy of itself (the method's order effect and noise).
cp "$full" "$dir/dmap_copy"
for input in s.vdb c.vdb; do
  echo "== control $input: A = full build, B = its copy"
  /usr/bin/python3 "$here/ab_render.py" -n "$pairs" --input "$input" "$full" "$dir/dmap_copy"
done
