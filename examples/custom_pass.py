"""A user-defined pass: invert the display image after PostProcess (run: python examples/custom_pass.py)."""
from __future__ import annotations

import numpy as np

from clfx.device import Runtime
from clfx.graph import I32, Buf, Out, Pass, Read, RenderGraph, Resource, Step
from clfx.passes import configure_render_graph
from clfx.settings import GraphicsSettings

INVERT = """
#include "clfx_image.h"
/* output -> inverted */
__kernel void invert_rgb(__global const uchar* src, __global uchar* dst, int w, int h)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float4 c = clfx_load(src, y * w + x, 4, 0);
    clfx_store(dst, y * w + x, (float4)(1.0f - c.xyz, c.w), 4, 0);
}
"""


class InvertPass(Pass):
    reads = (Read("output"),)
    writes = (Resource("inverted", channels=4, dtype="float32"),)

    def steps(self, ctx):
        args = {"src": Buf("output"), "dst": Out("inverted"), "w": I32(ctx.width), "h": I32(ctx.height)}
        return [Step("invert_rgb", ctx.grid(), args, source=INVERT, source_name="invert_rgb.cl")]


def main() -> np.ndarray:
    graph = configure_render_graph(RenderGraph(), GraphicsSettings(), source="demo")
    graph.add_pass(InvertPass())
    graph.add_output("inverted")
    plan = graph.compile(Runtime.create(), 320, 180)
    return plan.execute()["inverted"]


if __name__ == "__main__":
    img = main()
    print("inverted demo frame:", img.shape, float(img[..., :3].mean()))
