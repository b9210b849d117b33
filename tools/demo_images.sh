#!/usr/bin/env bash
# Before/after images of the demo scene for each effect (docs/screen_space/*.png): SSAO, SSGI, SSR,
# bloom, depth of field (near/mid/far, CoC view, tilt-shift) and all together.
# Usage: tools/demo_images.sh [OUTDIR] [WxH]   (extra clfx flags in CLFX_FLAGS, e.g. "-d gpu"; CLFX names the command, default clfx)
set -euo pipefail
out=${1:-docs/screen_space}
size=${2:-640x360}
mkdir -p "$out"
run() { name=$1; shift; ${CLFX:-clfx} -q demo --plain --size "$size" -o "$out/$name.png" ${CLFX_FLAGS:-} "$@"; echo "$out/$name.png"; }
run base
run ssao --ssao
run ssao_buffer --ssao --ssao-visualization
run ssgi --ssgi
run ssr --ssr
run all --ssao --ssgi --ssr
# bloom on the emissive sphere; depth of field focused on the near, mid and far spheres (view depth 4.3, 8.5, 14)
run bloom --bloom
run dof_near --dof --focus-distance 4.3 --focus-range 1.5 --max-blur-radius 8
run dof_mid --dof --focus-distance 8.5 --focus-range 1.5 --max-blur-radius 8
run dof_far --dof --focus-distance 14 --focus-range 2 --max-blur-radius 8
run dof_coc --dof --focus-distance 8.5 --focus-range 1.5 --max-blur-radius 8 --visualize-coc
run tilt_shift --dof --tilt-shift --tilt-shift-center 0.1 --max-blur-radius 8
run everything --ssao --ssgi --ssr --bloom --dof --focus-distance 8.5 --focus-range 3 --max-blur-radius 6
