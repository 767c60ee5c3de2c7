#!/usr/bin/env bash
# The installed library: cmake --install into a scratch prefix, then a ten-line
# project (tests/consumer) found through find_package(dmap) converts a sphere and
# renders it; the same through pkg-config. Usage: consumer_test.sh BUILD_DIR
set -euo pipefail
build=$(cd "$1" && pwd)
src=$(cd "$(dirname "$0")" && pwd)/consumer
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >/dev/null
test -f "$work/prefix/include/dmap/core/levelset/narrowband.h"
test -f "$work/prefix/share/bash-completion/completions/dmap"
"$work/prefix/bin/dmap" --version
cmake -S "$src" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$work/build" -j2 >/dev/null
"$work/build/consumer" "$work/ball.vdb"
vdb_print "$work/ball.vdb" | grep -q "ball"
# pkg-config gives the flags a plain Makefile would use.
PKG_CONFIG_PATH="$work/prefix/lib/pkgconfig" pkg-config --cflags --libs dmap | grep -q -- "-ldmap_render"
echo "consumer: find_package(dmap) project built and ran; pkg-config dmap found"
