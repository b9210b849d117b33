#!/usr/bin/env bash
# The README's pictures of the demo scene, regenerated from today's kernels: docs/demo.png (the showcase, exactly
# the README's `clfx demo -o demo.png`) and docs/demo_plain.png (the defaults, --plain).
# Usage: tools/docs_pictures.sh   (extra clfx flags in CLFX_FLAGS, e.g. "-d gpu"; CLFX names the command, default clfx)
# tests/test_readme.py checks that the committed docs/demo.png still matches what `clfx demo` renders.
set -euo pipefail
cd "$(dirname "$0")/.."
${CLFX:-clfx} -q demo -o docs/demo.png ${CLFX_FLAGS:-}
${CLFX:-clfx} -q demo --plain -o docs/demo_plain.png ${CLFX_FLAGS:-}
echo "docs/demo.png docs/demo_plain.png"
