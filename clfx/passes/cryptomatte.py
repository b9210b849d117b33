"""CryptomattePass: the selection mask from a Cryptomatte layer's ranks and the ids of the selected names
(cryptomatte.cl; names are resolved against the layer's manifest by clfx.cryptomatte when the frame is read)."""
from __future__ import annotations

import numpy as np

from clfx.errors import GraphError
from clfx.graph import I32, Buf, Const, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext


class CryptomattePass(Pass):
    """``cryptomatte`` (the ranks stacked, (ranks * H, W) float4, float32) -> ``selection_mask`` (1 channel):
    the summed coverage of ``ids`` (their bits, uint32), clamped to [0, 1]. Anti-aliased: a pixel that an
    object covers in part gets that part."""

    label = "--matte"

    def __init__(self, ids, n_ranks: int, dst: str = "selection_mask", name: str | None = None) -> None:
        super().__init__(name or "CryptomattePass")
        self.ids = np.asarray(ids, dtype=np.uint32).reshape(-1)
        if self.ids.size == 0:
            raise GraphError("CryptomattePass needs at least one selected id")
        if n_ranks < 1:
            raise GraphError("CryptomattePass needs at least one rank")
        self.n_ranks, self.dst = int(n_ranks), dst
        self.reads = (Read("cryptomatte", scale=None, channels=(4,)),)
        self.writes = (Resource(dst, 1, "float32"),)

    def steps(self, ctx: PassContext) -> list[Step]:
        src, d = ctx.desc("cryptomatte"), ctx.desc(self.dst)
        if src.dtype != "float32" or (src.width, src.height) != (d.width, d.height * self.n_ranks):
            raise GraphError(f"{self.name}: cryptomatte must be {self.n_ranks} float32 planes of "
                             f"{d.width}x{d.height}; it is {src.width}x{src.height} {src.dtype}")
        args = {"ranks": Buf("cryptomatte"), "ids": Const(self.ids, "Cryptomatte ids"), "n_ids": I32(self.ids.size),
                "n_ranks": I32(self.n_ranks), "dst": Out(self.dst), "width": I32(d.width), "height": I32(d.height)}
        return [Step("cryptomatte_matte", (d.width, d.height), args, kernel_file="cryptomatte.cl",
                     options=d.build_defines("DST"))]
