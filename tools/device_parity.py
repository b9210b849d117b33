"""8-bit parity of the High chain between two OpenCL devices (a GPU against PoCL, say).

    python -m tools.device_parity gpu portable --size 1280x720

renders the demo scene through the whole High chain (tools.bench.high_chain_settings: GTAO, SSGI, SSR, bloom,
DoF, PostProcess; no dither) on each device, as 8-bit display values, and prints the largest difference in
8-bit levels and the share of values more than 1 level apart. Exit 1 when that share exceeds --max-share."""
from __future__ import annotations

import argparse
import sys

import numpy as np


def render(selector: str, w: int, h: int) -> tuple[str, np.ndarray]:
    from clfx.device import Runtime
    from clfx.pipeline import FrameProcessor
    from tools.bench import high_chain_settings

    rt = Runtime.create(selector)
    img = FrameProcessor(rt, high_chain_settings(), dither_bits=8).demo(w, h).image
    return rt.info.short(), np.round(np.clip(img, 0, 1) * 255).astype(np.int16)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("device_a")
    ap.add_argument("device_b")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--max-share", type=float, default=0.001,
                    help="the share of 8-bit values allowed to differ by more than one level")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    name_a, img_a = render(a.device_a, w, h)
    name_b, img_b = render(a.device_b, w, h)
    d = np.abs(img_a - img_b)
    share = float((d > 1).mean())
    print(f"High chain {w}x{h}, 8-bit: {name_a} vs {name_b}: largest difference {int(d.max())} levels, "
          f"{share:.4%} of values more than 1 level apart, {float((d > 0).mean()):.2%} differ at all")
    return 0 if share <= a.max_share else 1


if __name__ == "__main__":
    sys.exit(main())
