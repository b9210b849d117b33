"""DepthOfFieldPass: signed circle of confusion and a fixed-cost scatter-as-gather bokeh blur (dof.cl)."""
from __future__ import annotations

import functools

import numpy as np

from clfx.camera import Camera
from clfx.errors import GraphError
from clfx.graph import F32, I32, U32, Buf, Const, Out, Pass, Read, Resource, Step
from clfx.passes.view import DEPTH
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings

#: millimetres per scene unit for the physical (thin-lens) mode: scene units are metres
MM_PER_UNIT = 1000.0


GOLDEN_ANGLE = 2.39996323
#: levels of the gather's pyramid (dof.cl DOF_LEVELS): half ... 1/32 resolution
DOF_LEVELS = 5


def level_sizes(width: int, height: int, levels: int = DOF_LEVELS) -> list[tuple[int, int]]:
    """Sizes of the pyramid's levels 0..levels-1 (half resolution first; repeated ceil halving, as dof.cl)."""
    sizes, w, h = [], width, height
    for _ in range(levels):
        w, h = (w + 1) // 2, (h + 1) // 2
        sizes.append((w, h))
    return sizes


#: below this disc radius (px) the composite gathers at full resolution (dof.cl dof_composite), from it on it
#: takes the half-resolution gather; a 1 px band between them blends the two
SMALL_R = 4.0

#: side of the tiles whose nearest CoC, dilated by the largest blur, gives each pixel's disc radius (dof.cl DOF_TILE)
DOF_TILE = 16


def _tiles(width: int, height: int) -> tuple[int, int]:
    return -(-width // DOF_TILE), -(-height // DOF_TILE)


#: highlights each tile lists for the exact scatter (dof.cl DOF_HL_CAP); entries of the disc-weight table per px
DOF_HL_CAP = 32
DOF_HL_TABLE_STEP = 8


def disc_weights(max_r: float) -> np.ndarray:
    """dof.cl's table for the highlight scatter: for R = k / 8 px (k = 0 .. 8 ceil(max_r) + 8), the sums over the
    pixel grid around a highlight of cover = clamp(R - d + 0.5, 0, 1) (A0) and of cover 2 (d / R)^2 (A2), d the
    distance between pixel centres (float2). Built once per ceil(max_r)."""
    return _disc_weights(int(np.ceil(max_r)))


@functools.lru_cache(maxsize=8)
def _disc_weights(reach: int) -> np.ndarray:
    n = DOF_HL_TABLE_STEP * (reach + 1) + 1
    m = reach + 2
    o = np.arange(-m, m + 1, dtype=np.float64)
    d = np.hypot(*np.meshgrid(o, o)).ravel()
    d = d[d < reach + 1.5]  # beyond the largest R + 0.5 every cover is 0
    out = np.zeros((n, 2))
    for k in range(n):  # one radius at a time: no (radii x pixels) array (max_r 64 would make it 70 MB)
        r = k / DOF_HL_TABLE_STEP
        cover = np.clip(r - d + 0.5, 0, 1)
        out[k] = cover.sum(), (cover * 2 * d * d).sum() / max(r, 1e-9) ** 2
    table = out.astype(np.float32)
    table.flags.writeable = False  # shared by every plan that asks
    return table


def golden_disc(n: int) -> np.ndarray:
    """``n`` unit-disc taps: angle ``i * golden angle``, radius ``rho = sqrt((i + 0.5) / n)``, as float4
    (x, y, rho, 2 rho^2): the gathers read a tap's radius and profile term instead of computing them."""
    i = np.arange(n, dtype=np.float64)
    r = np.sqrt((i + 0.5) / n)
    return np.stack([r * np.cos(i * GOLDEN_ANGLE), r * np.sin(i * GOLDEN_ANGLE), r, 2 * r * r], axis=-1).astype(np.float32)


def lens(settings: GraphicsSettings, camera: Camera | None) -> tuple[float, float, float]:
    """(f-stop, focal length mm, sensor height mm) for the physical mode: the camera's values where it has
    them (they describe the real shot), else the ``depth_of_field`` settings."""
    d = settings.depth_of_field
    f_stop = camera.f_stop if camera is not None and camera.f_stop else d.f_stop
    focal = camera.focal_length_mm if camera is not None and camera.focal_length_mm else d.focal_length
    sensor = camera.sensor_height_mm if camera is not None and camera.sensor_height_mm else d.sensor_height
    return float(f_stop), float(focal), float(sensor)


class DepthOfFieldPass(Pass):
    """scene_color, depth -> ``coc`` (signed px, kept as a resource for debugging) and a new scene_color.

    CoC from depth (``focus_distance``, ``focus_range``, ``max_blur_radius``), from a thin lens
    (``physical``: f-stop, focal length and sensor height, in mm, with scene units in metres; the camera's
    own values, and its focus distance, win when it has them), or from a screen-space band (``tilt_shift_*``, needs no depth).
    At a fixed cost per pixel whatever the blur: a tile pass gives each pixel its disc radius (its own CoC or a
    nearer layer's that may spread over it), a half-resolution gather takes ``quality.taps`` taps (16/32/48),
    each one texel of a pyramid level as wide as the taps' spacing, and a full-resolution composite keeps
    in-focus pixels exact and gathers nearly-in-focus ones (discs under 4 px) itself (``quality.small_taps``);
    isolated highlights are spread exactly as discs of their own energy; see dof.cl for the weights.
    ``visualize_coc`` and ``visualize_tilt_shift`` replace the image by the debug views. Alpha is passed through.
    """

    label = "depth of field"
    if_missing = ("use --tilt-shift (screen-space, no depth)", "--no-dof")

    def __init__(self, settings: GraphicsSettings, camera: Camera | None = None, dtype: str = "float32",
                 name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.camera = camera
        self.dtype = dtype

    @property
    def enabled(self) -> bool:
        return bool(self.settings.depth_of_field.enabled)

    @property
    def reads(self) -> tuple[Read, ...]:
        # tilt-shift needs no depth (the band is in screen space); otherwise a full-res float32 one
        depth = Read("depth", optional=True, channels=(1,)) if self.settings.depth_of_field.tilt_shift_enabled else DEPTH
        return (Read("scene_color", scale=1.0, channels=(4,)), depth)

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource("coc", 1, "float32"), Resource("scene_color", 4, self.dtype))

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        """The tiles' nearest CoC (float32), the packed half-resolution pyramid of (colour, CoC) and the
        half-resolution gather (float4: colour, disc radius), and the highlight layer's lists."""
        tiles = _tiles(width, height)
        res = (Resource("dof_tilemin", 1, "float32", size=tiles), Resource("dof_tilenear", 1, "float32", size=tiles))
        if not self.visualizing:
            texels = sum(w * h for w, h in level_sizes(width, height))
            res += (Resource("dof_levels", 4, "float32", size=(texels, 1)), Resource("dof_half", 4, "float32", 0.5))
        if self.highlight_scatter:
            tw, th = tiles
            res += (Resource("dof_base", 4, "float32"), Resource("dof_hl", 4, "float32", size=(2 * DOF_HL_CAP * tw * th, 1)),
                    Resource("dof_hlcount", 1, "float32", size=tiles), Resource("dof_hlnear", 1, "float32", size=tiles))
        return res

    @property
    def highlight_scatter(self) -> bool:
        """Isolated highlights spread as exact discs (``depth_of_field.highlight_scatter``; not in the debug views)."""
        return bool(self.settings.depth_of_field.highlight_scatter) and not self.visualizing

    @property
    def visualizing(self) -> bool:
        """A debug view (``visualize_coc``, ``visualize_tilt_shift``): one full-resolution kernel, no gather."""
        d = self.settings.depth_of_field
        return bool(d.visualize_coc or d.visualize_tilt_shift)

    @property
    def half_resolution(self) -> bool:
        """``depth_of_field.half_resolution``: the nearly-in-focus band from the half-resolution gather too (no
        small full-resolution gather in the composite)."""
        return bool(self.settings.depth_of_field.half_resolution) and not self.visualizing

    def steps(self, ctx: PassContext) -> list[Step]:
        s, d = self.settings, self.settings.depth_of_field
        scene = ctx.desc("scene_color")
        mode = 2 if d.tilt_shift_enabled else (1 if d.physical else 0)
        f_stop, focal_mm, sensor_mm = lens(s, self.camera)
        focal = focal_mm / MM_PER_UNIT
        focus = d.focus_distance
        if mode == 1 and self.camera is not None and getattr(self.camera, "focus_distance", None):
            focus = float(self.camera.focus_distance)  # the shot's own focus (camera sidecar)
        if mode == 1 and focus <= focal:
            raise GraphError(f"{self.name}: focus distance {focus} m must exceed the focal length "
                             f"{focal_mm} mm in physical mode")
        coc = {"depth": Buf("depth") if ctx.has("depth") else Out("coc"), "w": I32(ctx.width), "h": I32(ctx.height),
               "coc": Out("coc"), "mode": I32(mode), "focus": F32(focus), "range": F32(d.focus_range),
               "max_r": F32(d.max_blur_radius), "aperture_focal": F32(np.float32((focal / f_stop) * focal)),
               "focal": F32(focal), "px_per_unit": F32(ctx.height / (sensor_mm / MM_PER_UNIT)),
               "tilt_angle": F32(d.tilt_shift_angle), "tilt_center": F32(d.tilt_shift_center),
               "tilt_amount": F32(d.tilt_shift_blur_amount), "background": F32(s.background_depth)}
        visualize = 1 if d.visualize_coc else (2 if d.visualize_tilt_shift else 0)
        out = ctx.output_desc("scene_color")
        opts = scene.build_defines("SCENE") + out.build_defines("OUT")
        coc_step = Step("dof_coc", ctx.grid(), coc, kernel_file="dof.cl", options=opts)
        if visualize:
            return [coc_step, Step("dof_visualize", ctx.grid(), {"scene": Buf("scene_color"), "coc": Out("coc"),
                                                                 "w": I32(ctx.width), "h": I32(ctx.height),
                                                                 "out": Out("scene_color"), "max_r": F32(d.max_blur_radius),
                                                                 "visualize": I32(visualize)},
                                   kernel_file="dof.cl", options=opts)]
        hl = self.highlight_scatter
        src = Out("dof_base") if hl else Buf("scene_color")  # the picture the gather reads
        if hl:
            opts += ("-DSRC_CH=4", "-DSRC_HALF=0")
        wh = {"w": I32(ctx.width), "h": I32(ctx.height)}
        pyramid = [Step("dof_prefilter", size, {"src": src, "coc": Out("coc"), "levels": Out("dof_levels"), **wh,
                                                "level": I32(level)}, kernel_file="dof.cl", options=opts)
                   for level, size in enumerate(level_sizes(ctx.width, ctx.height))]
        tw, th = _tiles(ctx.width, ctx.height)
        reach = int(np.ceil((d.max_blur_radius + 1.0) / DOF_TILE))  # a disc reaches max_r + 1 px
        tile_steps = [Step("dof_tile_min", (tw, th), {"coc": Out("coc"), **wh, "tilemin": Out("dof_tilemin"),
                                                      "tw": I32(tw), "th": I32(th)}, kernel_file="dof.cl", options=opts),
                      Step("dof_tile_near", (tw, th), {"tilemin": Out("dof_tilemin"), "tw": I32(tw), "th": I32(th),
                                                       "reach": I32(reach), "tilenear": Out("dof_tilenear")},
                           kernel_file="dof.cl", options=opts)]
        hw, hh = (ctx.width + 1) // 2, (ctx.height + 1) // 2  # dof_half: scale 0.5, sides rounded up
        bokeh = {"bokeh_threshold": F32(d.bokeh_threshold), "bokeh_intensity": F32(d.bokeh_intensity),
                 "seed": U32(s.noise_seed)}
        gather = Step("dof_gather", (hw, hh), {"levels": Out("dof_levels"), "tilenear": Out("dof_tilenear"),
                                               "out": Out("dof_half"), **wh,
                                               "disc": Const(golden_disc(d.quality.taps), "bokeh disc"),
                                               "n_taps": I32(d.quality.taps), **bokeh},
                      kernel_file="dof.cl", options=opts)
        composite = Step("dof_composite", ctx.grid(), {
            "scene": src, "coc": Out("coc"), **wh, "half_img": Out("dof_half"), "out": Out("scene_color"),
            "small_disc": Const(golden_disc(d.quality.small_taps), "small bokeh disc"),
            "n_small": I32(d.quality.small_taps), "small_r": F32(SMALL_R),
            "half_only": I32(int(self.half_resolution)), **bokeh}, kernel_file="dof.cl", options=opts)
        hl_steps, scatter = [], []
        if hl:
            common = {"scene": Buf("scene_color"), "coc": Out("coc"), **wh, "base": Out("dof_base")}
            table = disc_weights(d.max_blur_radius)
            hl_steps = [
                Step("dof_highlight_split", ctx.grid(), {**common, "threshold": F32(d.bokeh_threshold)},
                     kernel_file="dof.cl", options=opts),
                Step("dof_highlight_list", (tw, th), {**common, "hl": Out("dof_hl"), "hlcount": Out("dof_hlcount"),
                                                      "tw": I32(tw), "th": I32(th),
                                                      "table": Const(table, "highlight disc weights"),
                                                      "table_n": I32(len(table)),
                                                      "bokeh_threshold": F32(d.bokeh_threshold),
                                                      "bokeh_intensity": F32(d.bokeh_intensity)},
                     kernel_file="dof.cl", options=opts),
                Step("dof_tile_near", (tw, th), {"tilemin": Out("dof_hlcount"), "tw": I32(tw), "th": I32(th),
                                                 "reach": I32(reach), "tilenear": Out("dof_hlnear")},
                     kernel_file="dof.cl", options=opts)]
            scatter = [Step("dof_scatter", ctx.grid(), {"out": Out("scene_color"), "coc": Out("coc"), **wh,
                                                        "hl": Out("dof_hl"), "hlcount": Out("dof_hlcount"),
                                                        "hlnear": Out("dof_hlnear"), "tw": I32(tw),
                                                        "reach_px": I32(int(np.ceil(d.max_blur_radius + 1.0)))},
                            kernel_file="dof.cl", options=opts)]
        steps = [coc_step, *hl_steps, *pyramid, *tile_steps, gather, composite]
        return steps + scatter
