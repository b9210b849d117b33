"""A user pass inside the chain: tint the HDR scene colour before PostProcess (python examples/custom_hdr_pass.py).

It reads ``scene_color`` and writes ``scene_color`` again, so the graph gives it a new version with its own
buffer; PostProcessPass, added after it, reads the tinted version. The storage of its input (half or float)
reaches the kernel as -DSRC_CH/-DSRC_HALF from ``ctx.desc(...).build_defines``. Changing ``tint`` on a
compiled graph needs no rebuild: plan again and ``rebind`` (see ``main``).
"""
from __future__ import annotations

import numpy as np

from clfx.device import Runtime
from clfx.graph import F4, I32, Buf, Out, Pass, Read, RenderGraph, Resource, Step
from clfx.passes import configure_render_graph
from clfx.settings import GraphicsSettings

TINT = """
#include "clfx_image.h"
/* scene_color -> scene_color (a new version): rgb * tint, alpha kept */
__kernel void tint_hdr(__global const uchar* src, __global uchar* dst, int w, int h, float4 tint)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float4 c = clfx_load(src, y * w + x, SRC_CH, SRC_HALF);
    clfx_store(dst, y * w + x, (float4)(c.xyz * tint.xyz, c.w), 4, 0);
}
"""


class TintPass(Pass):
    """Multiply the scene-linear colour by ``tint`` (r, g, b)."""

    reads = (Read("scene_color", channels=(4,)),)
    writes = (Resource("scene_color", channels=4, dtype="float32"),)

    def __init__(self, tint=(1.0, 0.9, 0.8), name=None):
        super().__init__(name)
        self.tint = tint

    def steps(self, ctx):
        args = {"src": Buf("scene_color"), "dst": Out("scene_color"), "w": I32(ctx.width), "h": I32(ctx.height),
                "tint": F4(*self.tint, 1.0)}
        opts = ctx.desc("scene_color").build_defines("SRC")
        return [Step("tint_hdr", ctx.grid(), args, source=TINT, source_name="tint_hdr.cl", options=opts)]


def main(tint=(1.0, 0.9, 0.8), retint=None) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    graph = configure_render_graph(RenderGraph(), GraphicsSettings(), source="demo")
    tint_pass = graph.add_pass(TintPass(tint), before="PostProcessPass")
    compiled = graph.compile(Runtime.create(), 320, 180)   # plan (pure Python), then bind to the device
    print(compiled.plan_text())
    image = compiled.execute()["output"]
    if retint is None:
        return image
    tint_pass.tint = retint                     # a new number: re-plan and re-bind, no rebuild
    compiled.rebind(graph.plan(320, 180))
    return image, compiled.execute()["output"]


if __name__ == "__main__":
    img = main()
    print("tinted demo frame:", img.shape, img[..., :3].mean(axis=(0, 1)))
