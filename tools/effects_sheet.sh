#!/usr/bin/env bash
# A contact sheet of the demo scene with each built-in effect, the two example custom effects and the outline:
# docs/effects/sheet.png (tiles kept in docs/effects/tiles/). Usage: tools/effects_sheet.sh [OUTDIR] [WxH]
# Extra clfx flags (e.g. "-d gpu") can go in CLFX_FLAGS; CLFX names the command (default: clfx).
set -euo pipefail
out=${1:-docs/effects}
size=${2:-320x180}
here=$(cd "$(dirname "$0")/.." && pwd)
tiles="$out/tiles"
mkdir -p "$tiles"
names=()
run() { name=$1; shift; ${CLFX:-clfx} -q demo --plain --size "$size" -o "$tiles/$name.png" ${CLFX_FLAGS:-} "$@"; names+=("$tiles/$name.png"); }
run none
run screen_shake --screen-shake 6 --frame 3
run mirror --mirror-mode Horizontal
run kaleidoscope --kaleidoscope-segments 6
run pixelate --pixelate 6
run wave --wave-distortion 4
run heat --heat-distortion 2
run vhs --vhs-distortion 0.8
run glitch --glitch-intensity 0.5 --frame 2
run chromatic_aberration --chromatic-aberration 6
run radial_blur --radial-blur 0.25
run sharpen --sharpen 1.5
run hue_rotation --hue-rotation 2.0
run saturation --effect-saturation 1.0
run invert --invert 1
run posterize --color-posterize 4
run crt_scanlines --crt-scanlines 0.5
run vignette --vignette-intensity 0.8
run film_grain --film-grain 0.25
run letterbox --letterbox 0.25
for mode in Cyberpunk Sunset Grayscale Sepia Matrix HotMetal; do run "grade_$mode" --color-grade-mode "$mode"; done
for look in retro vhs noir; do run "look_$look" --look "$look"; done
run custom_swirl --effect "$here/examples/effects/swirl.cl" --effect-param strength=4
run custom_duotone --effect "$here/examples/effects/duotone.cl"
run outline --outline --outline-width 3
python "$here/tools/contact_sheet.py" "$out/sheet.png" "${names[@]}" --cols 6
echo "$out/sheet.png"
