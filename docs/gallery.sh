#!/usr/bin/env bash
# Regenerates the gallery (docs/gallery/*.png, shown in docs/gallery.md and
# the README): runs each shipped scene of the paper's experiments, the wax
# and the bar cut by heat with their surfaces, and renders three of its
# frames at 320 × 240.
# About 5 minutes on 2 cores. Usage: docs/gallery.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
floe=target/release/floe
work=target/gallery
mkdir -p docs/gallery
# scene, frames to show, render options
while read -r name frames options; do
  [ -z "$name" ] && continue
  echo "== $name" >&2
  "$floe" run "scenes/$name.toml" --out "$work/$name" --surface --force > /dev/null
  # shellcheck disable=SC2086
  "$floe" render "$work/$name" --size 320x240 --frames "$frames" $options > /dev/null
  for f in ${frames//,/ }; do
    cp "$work/$name/render/frame_$(printf %05d "$f").png" "docs/gallery/${name}_$(printf %03d "$f").png"
  done
done <<'LIST'
melting_cube 0,90,180 --style surface
cube_in_warm_water 0,90,180 --style surface
water_freezing_on_cube 0,90,180 --style surface
drop_on_cube 0,15,60 --style surface
wax_softening 0,120,240 --color temperature
bar_cut_by_heat 0,60,120 --style surface
LIST
ls -la docs/gallery >&2
