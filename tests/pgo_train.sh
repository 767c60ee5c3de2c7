#!/usr/bin/env bash
# Regenerates pgo/, the profile the Release build optimises the renderer and the
# grid readers with (profile-guided optimisation, GCC; see pgo/README.md).
#
# An instrumented build with the normal build's object layout runs the training
# renders; the counts it writes for the renderer (dmap_render) and the .nvdb
# reader (nvdb_file) are copied into pgo/, with the GCC version that wrote them. Rerun after changing the renderer's hot code: a stale
# profile costs speed (GCC ignores the profile of a function that changed), never
# correctness. Usage: tests/pgo_train.sh [SCRATCH_DIR]   (needs vdb_tool)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
tmp=${1:-/tmp/dmap-pgo-train}
rm -rf "$tmp"
mkdir -p "$tmp/data" "$tmp/out"
cmake -S "$src" -B "$tmp/build" -DCMAKE_BUILD_TYPE=Release -DDMAP_PGO=OFF -DDMAP_BUILD_TESTS=OFF \
  -DDMAP_USE_CCACHE=OFF -DCMAKE_CXX_FLAGS="-fprofile-generate -fno-profile-values -fprofile-update=atomic" \
  -DCMAKE_EXE_LINKER_FLAGS=-fprofile-generate >/dev/null
cmake --build "$tmp/build" -j2 --target dmap
D=$tmp/build/dmap

# Training set: the benchmark's grids (tests/bench_render.sh) as .vdb, float and
# fp8 .nvdb, from its view and two others, one supersampled with AOVs; then every
# bundled scene (analytic shapes, meshes, a mask, transparency, the normal
# estimators) through the main job.
cd "$tmp/data"
vdb_tool -sphere dim=512 radius=1 -write s.vdb >/dev/null
vdb_tool -platonic faces=6 dim=512 -write c.vdb >/dev/null
for g in s c; do
  for e in float fp8; do "$D" convert $g.vdb -o ${g}_$e.nvdb --encoding $e --quiet; done
done
V="--eye 1.5,1.5,2.5 --look-at 0,0,0 --fov 44.8 --res 1920x1080 --quiet"
for f in s.vdb c.vdb s_float.nvdb s_fp8.nvdb c_float.nvdb c_fp8.nvdb; do
  "$D" render $f -o "$tmp/out/a.exr" $V
done
"$D" render s.vdb -o "$tmp/out/b.exr" --eye -2,0.5,1 --look-at 0,0,0 --fov 50 --res 1280x720 --quiet
"$D" render c.vdb -o "$tmp/out/c.exr" --eye 0.3,-2.5,0.8 --look-at 0,0,0 --fov 40 --res 960x540 --samples 4 \
  --aov depth,normal,irregular --quiet
"$src/scenes/run-main-job.sh" "$tmp/build" "$tmp/out/main" >/dev/null

# Copy the profiles of the trained sources (object folder layout: see dmap_pgo()
# in CMakeLists.txt).
rm -rf "$src/pgo/dmap_render" "$src/pgo/dmap_vdbio"
mkdir -p "$src/pgo/dmap_render" "$src/pgo/dmap_vdbio"
cp "$tmp/build/render/CMakeFiles/dmap_render.dir/"*.gcda "$src/pgo/dmap_render/"
cp "$tmp/build/vdbio/CMakeFiles/dmap_vdbio.dir/nvdb_file.cpp.gcda" "$src/pgo/dmap_vdbio/"
"${CXX:-c++}" -dumpfullversion >"$src/pgo/gcc-version"
echo "pgo: profiles in $src/pgo (GCC $(cat "$src/pgo/gcc-version"))"
