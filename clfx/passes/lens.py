"""LensDistortionPass: a lens model or an ST map applied to the scene-linear frame (lens.cl); LensStmapPass
writes a model's ST map (``clfx stmap``)."""
from __future__ import annotations

import numpy as np

from clfx.errors import InputError, shown
from clfx.graph import F32, I4, I32, Buf, Const, Out, Pass, Resource, Step
from clfx.passes.inplace import SceneColorPass
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


def load_stmap(path: str) -> np.ndarray:
    """An ST map file's (R, G) as float32 (h, w, 2), refused in one line when it has no R and G or holds a value
    that is not finite (NaN and infinity have no source position)."""
    # (here: OpenImageIO loads when a map is read, not for clfx --help)
    from clfx.io import read_image_file

    f = read_image_file(path)
    found = f.find(["R", "G"])
    if found is None:
        raise InputError(f"{shown(path)}: an ST map needs R and G channels; it has {', '.join(f.channel_names())}")
    st = np.stack(found[1], axis=-1).astype(np.float32)
    bad = ~np.isfinite(st)
    if bad.any():
        y, x = (int(v[0]) for v in np.nonzero(bad.any(axis=-1)))
        raise InputError(f"{shown(path)}: the ST map holds {int(bad.any(axis=-1).sum())} pixels that are not finite "
                         f"(first at x {x}, y {y}); NaN or infinity has no source position")
    return st


def overscan_needed(st: np.ndarray) -> tuple[int, int, int, int]:
    """How far (whole pixels: left, top, right, bottom) beyond its frame an ST map (h, w, >= 2; Nuke's convention)
    reads: the overscan to render so that none of its output is black."""
    h, w = st.shape[:2]
    x, y = st[..., 0] * w, (1.0 - st[..., 1]) * h
    return tuple(int(np.ceil(max(0.0, float(v)))) for v in (-x.min(), -y.min(), x.max() - w, y.max() - h))


def _defines(lens) -> tuple[str, ...]:
    return (f"-DUNDISTORT={int(lens.direction == 'undistort')}", f"-DFILTER={int(lens.filter == 'bicubic')}")


class LensDistortionPass(SceneColorPass):
    """``scene_color`` -> ``scene_color`` through the ``lens`` settings' model (Brown-Conrady or 3DE's classic
    radial terms), distorting (``lens.direction = distort``: CG given the plate's lens) or undistorting, or
    through an ST map (``stmap``: the loaded ``lens.stmap``, float32 (h, w, 2)), with per-channel dispersion and
    a bilinear or bicubic filter; where the model reaches beyond the frame the output is 0. ``margins``: the frame
    is an overscan's data window reaching this far beyond its display window (left, top, right, bottom); the
    model is centred and normalised on the display window and reads the margins where it reaches beyond it
    (an ST map is then the display window's, read over the data window at its offset). Runs after depth of
    field and before bloom, with the screen-space lighting already composited (the lens bends the finished
    image)."""

    def __init__(self, settings: GraphicsSettings, stmap: np.ndarray | None = None,
                 margins: tuple[int, int, int, int] = (0, 0, 0, 0), name: str | None = None) -> None:
        super().__init__(settings, name)
        self.stmap = stmap
        self.margins = tuple(int(m) for m in margins)

    @property
    def enabled(self) -> bool:
        return bool(self.settings.lens.enabled or self.settings.lens.stmap or self.stmap is not None)

    def steps(self, ctx: PassContext) -> list[Step]:
        lens = self.settings.lens
        src, dst = ctx.desc("scene_color"), ctx.output_desc("scene_color")
        opts = src.build_defines("SRC") + dst.build_defines("DST") + _defines(lens)
        size = (ctx.width, ctx.height)
        left, top, right, bottom = self.margins
        dw, dh = ctx.width - left - right, ctx.height - top - bottom  # the display window
        win = I4(left, top, dw, dh)
        common = {"src": Buf("scene_color"), "dst": Out("scene_color"), "w": I32(ctx.width), "h": I32(ctx.height),
                  "win": win}
        st = self.stmap if self.stmap is not None else (load_stmap(lens.stmap) if lens.stmap else None)
        if st is not None:
            if st.shape[:2] != (dh, dw):
                raise InputError(f"the ST map is {st.shape[1]}x{st.shape[0]}; the frame is {dw}x{dh} "
                                 f"(a map holds one source position per pixel of the frame)")
            args = {"src": common["src"], "st": Const(st.reshape(-1), "ST map"), "dst": common["dst"],
                    "w": common["w"], "h": common["h"], "win": win, "dispersion": F32(lens.dispersion)}
            return [Step("lens_stmap_apply", size, args, kernel_file="lens.cl", options=opts)]
        k1, k2, k3, p1, p2 = lens.coefficients()
        args = {**common, "k1": F32(k1), "k2": F32(k2), "k3": F32(k3), "p1": F32(p1), "p2": F32(p2),
                "dispersion": F32(lens.dispersion)}
        return [Step("lens_distortion", size, args, kernel_file="lens.cl", options=opts)]


class LensStmapPass(Pass):
    """-> ``stmap`` (4 ch float32: R, G the source position in Nuke's convention, B 0, A 1): the ST map of the
    ``lens`` settings' model in ``direction`` (default the settings'), so that ``--stmap`` of it equals the
    model applied (without dispersion)."""

    reads = ()

    def __init__(self, settings: GraphicsSettings, direction: str | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.direction = direction or settings.lens.direction
        self.writes = (Resource("stmap", 4, "float32"),)

    def steps(self, ctx: PassContext) -> list[Step]:
        lens = self.settings.lens
        opts = ("-DSRC_CH=4", "-DSRC_HALF=0") + ctx.output_desc("stmap").build_defines("DST") + (
            f"-DUNDISTORT={int(self.direction == 'undistort')}", "-DFILTER=0")
        k1, k2, k3, p1, p2 = lens.coefficients()
        args = {"dst": Out("stmap"), "w": I32(ctx.width), "h": I32(ctx.height), "k1": F32(k1), "k2": F32(k2),
                "k3": F32(k3), "p1": F32(p1), "p2": F32(p2)}
        return [Step("lens_stmap_write", (ctx.width, ctx.height), args, kernel_file="lens.cl", options=opts)]
