#!/usr/bin/env bash
# Before/after images of the demo scene for each screen-space effect (docs/screen_space/*.png).
# Usage: tools/demo_images.sh [OUTDIR] [WxH]   (any extra clfx flags can go in CLFX_FLAGS, e.g. "-d gpu")
set -euo pipefail
out=${1:-docs/screen_space}
size=${2:-640x360}
mkdir -p "$out"
run() { name=$1; shift; clfx -q demo --size "$size" -o "$out/$name.png" ${CLFX_FLAGS:-} "$@"; echo "$out/$name.png"; }
run base
run ssao --ssao
run ssao_buffer --ssao --ssao-visualization
run ssgi --ssgi
run ssr --ssr
run all --ssao --ssgi --ssr
