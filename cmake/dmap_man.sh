#!/usr/bin/env bash
# Writes dmap's man page from its own --help (Debian's help2man): the top-level help,
# then each command's help and examples as its own section, so the page cannot drift.
# Usage: cmake/dmap_man.sh DMAP_EXE OUTPUT.1
set -euo pipefail
exe=$1 out=$2
inc=$(mktemp)
trap 'rm -f "$inc"' EXIT
{
  echo "[COMMANDS]"
  for cmd in convert render sweep info; do
    echo ".SS \"dmap $cmd\""
    echo ".nf"
    # roff: protect backslashes and lines starting with . or '
    "$exe" "$cmd" --help | sed -e 's/\\/\\e/g' -e "s/^\([.']\)/\\\\\&\1/"
    echo ".fi"
  done
  echo "[SEE ALSO]"
  echo "The guide (docs/guide.md), the scene format (docs/scene-format.md, docs/scene.schema.json)"
  echo "and the conventions (docs/conventions.md) in dmap's source tree."
} > "$inc"
help2man --no-info --name "sparse narrow-band distance maps (OpenVDB level sets) and their renderer" \
  --include "$inc" --output "$out" "$exe"
