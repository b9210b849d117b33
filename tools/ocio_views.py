"""The demo scene through several OpenColorIO views, side by side and labelled (docs/ocio_views.png).

    python -m tools.ocio_views [-o docs/ocio_views.png] [--size 480x270] [--device pocl]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clfx.pipeline import FrameProcessor  # noqa: E402
from clfx.settings import GraphicsSettings  # noqa: E402
from clfx.sheet import write_contact_sheet  # noqa: E402

VIEWS = [("ocio://cg-config-latest", "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)"),
         ("ocio://cg-config-v2.2.0_aces-v1.3_ocio-v2.4", "sRGB - Display", "ACES 1.0 - SDR Video"),
         ("ocio://cg-config-latest", "sRGB - Display", "Un-tone-mapped")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", default="docs/ocio_views.png")
    ap.add_argument("--size", default="480x270")
    ap.add_argument("--device", default=None)
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    tiles = []
    for config, display, view in VIEWS:
        s = GraphicsSettings()
        s.bloom_enabled = True
        s.color_management.config, s.color_management.display, s.color_management.view = config, display, view
        img = FrameProcessor.create(a.device, s).demo(w, h).image
        tiles.append((f"{view} ({display})", img))
    write_contact_sheet(a.output, tiles, cols=len(tiles))
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
