"""The depth- and normal-guided blurs of the screen-space passes (bilateral.cl): SsaoBlurPass,
SsgiBlurPass and SsrBlurPass, each a guide pack and a blur of its pass's raw buffer."""
from __future__ import annotations

import numpy as np

from clfx.errors import GraphError
from clfx.graph import F32, I32, Buf, Const, Out, Read, Resource, Step
from clfx.passes.view import DEPTH, NORMALS, ScreenSpacePass
from clfx.plan import PassContext


class BilateralBlurPass(ScreenSpacePass):
    """Depth- and normal-guided blur of ``src`` into ``dst`` (same size); see bilateral.cl for the weights."""

    src = dst = ""
    mode = 0  # bilateral.cl BLUR_MODE
    depth_k = 0.05
    depth_hard = False
    normal_pow = 8  # a power of two
    channels, dtype = 4, "float32"

    def radius(self) -> int:
        raise NotImplementedError

    def scale(self) -> float:
        return 1.0

    @property
    def reads(self) -> tuple[Read, ...]:
        return (Read(self.src), DEPTH, NORMALS)

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource(self.dst, self.channels, self.dtype, self.scale()),)

    def separable(self) -> bool:
        return bool(self.settings.bilateral_separable)

    def edges(self) -> bool:
        """The edge blur (bilateral.cl's header): separable, with the weights between neighbours computed once."""
        return self.separable() and bool(self.settings.bilateral_edges)

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        if self.edges():
            return (Resource(f"{self.dst}_edges", 2, "float16", self.scale()),
                    Resource(f"{self.dst}_rows", self.channels, self.dtype, self.scale()))
        res = (Resource(f"{self.dst}_guide", 4, "float32", self.scale()),)
        if self.separable():  # the rows' result, which the columns pass reads
            res += (Resource(f"{self.dst}_rows", self.channels, self.dtype, self.scale()),)
        return res

    def steps(self, ctx: PassContext) -> list[Step]:
        guides, opts = self.guides(ctx)
        src = ctx.desc(self.src)
        dst = ctx.output_desc(self.dst)
        if (src.width, src.height, src.channels, src.dtype) != (dst.width, dst.height, dst.channels, dst.dtype):
            raise GraphError(f"{self.name}: {self.src} is {src} but {self.dst} is {dst}; they must match")
        r = self.radius()
        sigma = max(0.5 * r, 0.5)
        guide = Out(f"{self.dst}_guide")
        same = (src.width, src.height) == (ctx.width, ctx.height)
        opts += src.build_defines("SRC") + (f"-DBLUR_MODE={self.mode}", f"-DSAME_SIZE={int(same)}",
                                            f"-DNORMAL_POW={self.normal_pow}")
        size = (src.width, src.height)
        if self.edges():
            return self._edge_steps(guides, opts, src, r, sigma, size)
        pack = {**guides, "guide": guide, "w": I32(src.width), "h": I32(src.height),
                "background": F32(self.settings.background_depth)}
        blur = {"src": Buf(self.src), "w": I32(src.width), "h": I32(src.height), "guide": guide,
                "dst": Out(self.dst), "radius_x": I32(r), "radius_y": I32(r), "inv_two_sigma2": F32(1.0 / (2.0 * sigma * sigma)),
                "depth_k": F32(self.depth_k), "depth_hard": I32(1 if self.depth_hard else 0)}
        steps = [Step("bilateral_pack_guide", size, pack, kernel_file="bilateral.cl", options=opts)]
        if not self.separable():
            return steps + [Step("bilateral_blur", size, blur, kernel_file="bilateral.cl", options=opts)]
        rows = Out(f"{self.dst}_rows")
        along_x = {**blur, "dst": rows, "radius_y": I32(0)}
        along_y = {**blur, "src": rows, "radius_x": I32(0)}
        return steps + [Step("bilateral_blur", size, along_x, kernel_file="bilateral.cl", options=opts),
                        Step("bilateral_blur", size, along_y, kernel_file="bilateral.cl", options=opts)]

    def _edge_steps(self, guides: dict, opts: tuple, src, r: int, sigma: float, size: tuple) -> list[Step]:
        edges, rows = Out(f"{self.dst}_edges"), Out(f"{self.dst}_rows")
        gauss = np.exp(-np.arange(r + 1, dtype=np.float64) ** 2 / (2.0 * sigma * sigma)).astype(np.float32)
        weights = {**guides, "edges": edges, "w": I32(src.width), "h": I32(src.height),
                   "background": F32(self.settings.background_depth), "depth_k": F32(self.depth_k),
                   "depth_hard": I32(1 if self.depth_hard else 0)}
        blur = {"src": Buf(self.src), "w": I32(src.width), "h": I32(src.height), "edges": edges, "dst": rows,
                "radius": I32(r), "gauss": Const(gauss, "bilateral spatial weights")}
        return [Step("bilateral_edge_weights", size, weights, kernel_file="bilateral.cl", options=opts),
                Step("bilateral_edge_rows", size, blur, kernel_file="bilateral.cl", options=opts),
                Step("bilateral_edge_cols", size, {**blur, "src": rows, "dst": Out(self.dst)},
                     kernel_file="bilateral.cl", options=opts)]


class SsaoBlurPass(BilateralBlurPass):
    """Bilateral blur of ``ssao_raw`` -> ``ssao``: radius ``ssao_blur_radius`` px (sigma = radius / 2),
    depth weight exp(-|dz| / (0.05 z)), normal weight max(dot, 0)^8; sky pixels keep 1."""

    switch = "ssao_enabled"
    label = "SSAO"
    src, dst, mode, channels, dtype = "ssao_raw", "ssao", 0, 1, "float16"

    def radius(self) -> int:
        return self.settings.ssao_blur_radius

    def scale(self) -> float:
        return 0.5 if self.settings.ssao_half_resolution else 1.0


class SsgiBlurPass(BilateralBlurPass):
    """Bilateral denoise of ``ssgi_raw`` -> ``ssgi`` at half resolution: radius ``ssgi_blur_radius`` px (sigma =
    radius / 2), depth exp(-|dz|/(0.05 z)), normal power 8; sky pixels 0."""

    switch = "ssgi_enabled"
    label = "SSGI"
    src, dst, mode = "ssgi_raw", "ssgi", 1

    def radius(self) -> int:
        return self.settings.ssgi_blur_radius

    def scale(self) -> float:
        return 0.5


class SsrBlurPass(BilateralBlurPass):
    """7x7 bilateral blur of ``ssr_raw`` -> ``ssr`` (sigma 1.5, taps within 5 % relative depth, normal power
    16, colour weighted by confidence; a pixel of confidence 0 keeps it: a miss stays a miss); sky pixels 0."""

    switch = "ssr_enabled"
    label = "SSR"
    src, dst, mode, depth_hard, normal_pow = "ssr_raw", "ssr", 2, True, 16

    def radius(self) -> int:
        return 3

    def scale(self) -> float:
        return 0.5 if self.settings.ssr_half_resolution else 1.0
