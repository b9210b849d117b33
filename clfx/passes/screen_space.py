"""Screen-space lighting: SSAO, SSGI and SSR with their bilateral blurs, and normals from depth.

Every pass here reads the G-buffer's ``depth`` (1 channel, float32, linear view depth) and ``normals``
(4 channels, view space) and needs the frame's pinhole camera (:class:`clfx.camera.Camera`; it is scaled to
the frame if it was given for another size of the same aspect). The algorithms are those of
guide/passes.md section 4; each kernel's header comment states the exact rule, and tests/reference/
screen_space.py is the independent NumPy version the tests compare against.
"""
from __future__ import annotations

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from clfx.camera import Camera
from clfx.errors import GraphError
from clfx.graph import Pass, PassContext, Read, Resource, Step
from clfx.settings import GraphicsSettings

#: seed of the SSAO hemisphere kernel (fixed, so every run and device uses the same vectors)
SSAO_KERNEL_SEED = 0x55A0

_DEPTH = Read("depth", channels=(1,))
_NORMALS = Read("normals", channels=(4,))


def ssao_kernel(n: int, seed: int = SSAO_KERNEL_SEED) -> np.ndarray:
    """The SSAO hemisphere: ``n`` float4 vectors (xyz, w = 0) with z >= 0 in tangent space.

    Directions are uniform in the upper half cube, normalised, given a uniform random length, then scaled
    by lerp(0.1, 1, (i/n)^2) so most samples fall close to the shaded point.
    """
    rng = np.random.default_rng(seed)
    v = rng.uniform((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0), size=(n, 3))
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)
    v *= rng.uniform(0.0, 1.0, size=(n, 1))
    i = np.arange(n, dtype=np.float64) / n
    v *= (0.1 + 0.9 * i * i)[:, None]
    out = np.zeros((n, 4), np.float32)
    out[:, :3] = v
    return out


def camera_arg(camera, ctx: PassContext, who: str) -> np.ndarray:
    """The kernel's ``float4 cam = (fx, fy, cx, cy)`` for the frame the graph is compiled for.

    ``camera`` is a :class:`Camera` (scaled to the frame when its size differs) or a function
    ``(width, height) -> Camera`` (e.g. :func:`clfx.passes.demo.demo_camera`).
    """
    if camera is not None and not isinstance(camera, Camera):
        camera = camera(ctx.width, ctx.height)
    if camera is None:
        raise GraphError(f"{who} needs the camera (field of view or focal length) to place pixels in view space; "
                         f"pass camera= (CLI: --camera cam.json, --fov DEG, or --focal-length MM --sensor MM)")
    if (camera.width, camera.height) != (ctx.width, ctx.height):
        camera = camera.scaled(ctx.width, ctx.height, who)
    return cltypes.make_float4(camera.fx, camera.fy, camera.cx, camera.cy)


def is_full_res_depth(ctx: PassContext) -> bool:
    """The kernels read ``depth`` as a float32 array at the frame size (clfx_view.h)."""
    d = ctx.desc("depth")
    return d is not None and d.dtype == "float32" and (d.width, d.height) == (ctx.width, ctx.height)


def check_depth(ctx: PassContext, who: str) -> None:
    if not is_full_res_depth(ctx):
        raise GraphError(f"{who}: depth must be a full-resolution float32 image; got {ctx.desc('depth')}")


def _check_guides(ctx: PassContext, who: str) -> None:
    check_depth(ctx, who)
    n = ctx.desc("normals")
    if n is not None and (n.width, n.height) != (ctx.width, ctx.height):
        raise GraphError(f"{who}: normals must be full resolution; got {n}")


class _ScreenSpacePass(Pass):
    """Common part: the settings object (read when the graph compiles) and the camera."""

    switch = ""  # the GraphicsSettings flag that enables the pass

    def __init__(self, settings: GraphicsSettings, camera: Camera | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.camera = camera

    @property
    def enabled(self) -> bool:
        return bool(getattr(self.settings, self.switch))

    def _guides(self, ctx: PassContext) -> tuple[list, tuple[str, ...]]:
        _check_guides(ctx, self.name)
        opts = ctx.desc("normals").build_defines("NORMALS")
        return [ctx.buffer("depth"), ctx.buffer("normals"), np.int32(ctx.width), np.int32(ctx.height)], opts


class SsaoPass(_ScreenSpacePass):
    """Normal-oriented hemisphere SSAO: depth, normals -> ``ssao_raw`` (visibility, 1 channel float16).

    ``ssao_sample_count`` kernel vectors (:func:`ssao_kernel`), radius ``ssao_radius``, ``ssao_bias``,
    ``ssao_intensity``; sky pixels are 1. With ``ssao_half_resolution`` the buffer is half size, each pixel
    standing for the full-res pixel under its centre; PostProcess upsamples it depth-aware.
    """

    switch = "ssao_enabled"
    reads = (_DEPTH, _NORMALS)

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource("ssao_raw", 1, "float16", 0.5 if self.settings.ssao_half_resolution else 1.0),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        guides, opts = self._guides(ctx)
        kv = ssao_kernel(s.ssao_sample_count)
        self._kernel_buf = cl.Buffer(ctx.runtime.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                                     hostbuf=kv)
        out = ctx.output_desc("ssao_raw")
        args = guides + [self._kernel_buf, np.int32(len(kv)), ctx.output("ssao_raw"), np.int32(out.width),
                         np.int32(out.height), camera_arg(self.camera, ctx, self.name), np.float32(s.ssao_radius),
                         np.float32(s.ssao_bias), np.float32(s.ssao_intensity), np.float32(s.background_depth),
                         np.uint32(s.noise_seed)]
        return [Step("ssao_compute", (out.width, out.height), args, kernel_file="ssao.cl",
                     options=opts + out.build_defines("OUT"))]


class _BilateralBlurPass(_ScreenSpacePass):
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
        return (Read(self.src), _DEPTH, _NORMALS)

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource(self.dst, self.channels, self.dtype, self.scale()),)

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        return (Resource(f"{self.dst}_guide", 4, "float32", self.scale()),)

    def steps(self, ctx: PassContext) -> list[Step]:
        guides, opts = self._guides(ctx)
        src = ctx.desc(self.src)
        dst = ctx.output_desc(self.dst)
        if (src.width, src.height, src.channels, src.dtype) != (dst.width, dst.height, dst.channels, dst.dtype):
            raise GraphError(f"{self.name}: {self.src} is {src} but {self.dst} is {dst}; they must match")
        r = self.radius()
        sigma = max(0.5 * r, 0.5)
        guide = ctx.output(f"{self.dst}_guide")
        same = (src.width, src.height) == (ctx.width, ctx.height)
        opts += src.build_defines("SRC") + (f"-DBLUR_MODE={self.mode}", f"-DSAME_SIZE={int(same)}",
                                            f"-DNORMAL_POW={self.normal_pow}")
        size = (src.width, src.height)
        pack = [*guides, guide, np.int32(src.width), np.int32(src.height), np.float32(self.settings.background_depth)]
        blur = [ctx.buffer(self.src), np.int32(src.width), np.int32(src.height), guide, ctx.output(self.dst),
                np.int32(r), np.float32(1.0 / (2.0 * sigma * sigma)), np.float32(self.depth_k),
                np.int32(1 if self.depth_hard else 0)]
        return [Step("bilateral_pack_guide", size, pack, kernel_file="bilateral.cl", options=opts),
                Step("bilateral_blur", size, blur, kernel_file="bilateral.cl", options=opts)]


class SsaoBlurPass(_BilateralBlurPass):
    """Bilateral blur of ``ssao_raw`` -> ``ssao``: radius ``ssao_blur_radius`` px (sigma = radius / 2),
    depth weight exp(-|dz| / (0.05 z)), normal weight max(dot, 0)^8; sky pixels keep 1."""

    switch = "ssao_enabled"
    src, dst, mode, channels, dtype = "ssao_raw", "ssao", 0, 1, "float16"

    def radius(self) -> int:
        return self.settings.ssao_blur_radius

    def scale(self) -> float:
        return 0.5 if self.settings.ssao_half_resolution else 1.0


class SsgiPass(_ScreenSpacePass):
    """Screen-space GI at half resolution: scene_color, depth, normals -> ``ssgi_raw`` (RGB light, 4 ch).

    ``ssgi_ray_count`` cosine-weighted rays of ``ssgi_max_steps`` steps up to ``ssgi_radius``, hits within
    ``ssgi_thickness``; front-facing hits gather scene_color. Sky pixels are 0.
    """

    switch = "ssgi_enabled"
    reads = (Read("scene_color"), _DEPTH, _NORMALS)
    writes = (Resource("ssgi_raw", 4, "float32", 0.5),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        (depth, normals, fw, fh), opts = self._guides(ctx)
        opts += ctx.desc("scene_color").build_defines("SCENE")
        if (ctx.desc("scene_color").width, ctx.desc("scene_color").height) != (ctx.width, ctx.height):
            raise GraphError(f"{self.name}: scene_color must be full resolution")
        out = ctx.output_desc("ssgi_raw")
        args = [ctx.buffer("scene_color"), depth, normals, fw, fh, ctx.output("ssgi_raw"), np.int32(out.width),
                np.int32(out.height), camera_arg(self.camera, ctx, self.name), np.float32(s.ssgi_radius),
                np.float32(s.ssgi_thickness), np.int32(s.ssgi_ray_count), np.int32(s.ssgi_max_steps),
                np.float32(s.background_depth), np.uint32(s.noise_seed)]
        return [Step("ssgi_compute", (out.width, out.height), args, kernel_file="ssgi.cl",
                     options=opts + out.build_defines("OUT"))]


class SsgiBlurPass(_BilateralBlurPass):
    """5x5 bilateral blur of ``ssgi_raw`` -> ``ssgi`` at half resolution (sigma 1, depth exp(-|dz|/(0.05 z)),
    normal power 8); sky pixels 0."""

    switch = "ssgi_enabled"
    src, dst, mode = "ssgi_raw", "ssgi", 1

    def radius(self) -> int:
        return 2

    def scale(self) -> float:
        return 0.5


class SsrPass(_ScreenSpacePass):
    """Screen-space reflections: scene_color, depth, normals -> ``ssr_raw`` = (hit colour, confidence).

    ``ssr_stride`` px steps, at most ``ssr_max_steps`` and ``ssr_max_distance``; hits within
    ``ssr_thickness``, 6 bisection steps, back faces rejected; confidence fades between ``ssr_fade_start``
    and ``ssr_fade_end`` towards the screen edge and over the second half of ``ssr_max_distance``.
    """

    switch = "ssr_enabled"
    reads = (Read("scene_color"), _DEPTH, _NORMALS)
    writes = (Resource("ssr_raw", 4, "float32"),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        (depth, normals, fw, fh), opts = self._guides(ctx)
        if (ctx.desc("scene_color").width, ctx.desc("scene_color").height) != (ctx.width, ctx.height):
            raise GraphError(f"{self.name}: scene_color must be full resolution")
        opts += ctx.desc("scene_color").build_defines("SCENE") + ctx.output_desc("ssr_raw").build_defines("OUT")
        args = [ctx.buffer("scene_color"), depth, normals, fw, fh, ctx.output("ssr_raw"),
                camera_arg(self.camera, ctx, self.name), np.int32(s.ssr_max_steps), np.float32(s.ssr_stride),
                np.float32(s.ssr_max_distance), np.float32(s.ssr_thickness), np.float32(s.ssr_fade_start),
                np.float32(s.ssr_fade_end), np.float32(s.background_depth)]
        return [Step("ssr_compute", ctx.grid(), args, kernel_file="ssr.cl", options=opts)]


class SsrBlurPass(_BilateralBlurPass):
    """7x7 bilateral blur of ``ssr_raw`` -> ``ssr`` (sigma 1.5, taps within 5 % relative depth, normal power
    16, colour weighted by confidence); sky pixels 0."""

    switch = "ssr_enabled"
    src, dst, mode, depth_hard, normal_pow = "ssr_raw", "ssr", 2, True, 16

    def radius(self) -> int:
        return 3


class NormalsFromDepthPass(Pass):
    """View-space ``normals`` reconstructed from ``depth`` for inputs that have none (see normals.cl for
    the method and its quality: exact on planes, one-pixel errors at silhouettes)."""

    reads = (_DEPTH,)
    writes = (Resource("normals", 4, "float32"),)

    def __init__(self, settings: GraphicsSettings, camera: Camera | None = None, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.camera = camera

    def steps(self, ctx: PassContext) -> list[Step]:
        check_depth(ctx, self.name)
        out = ctx.output_desc("normals")
        args = [ctx.buffer("depth"), np.int32(ctx.width), np.int32(ctx.height), ctx.output("normals"),
                camera_arg(self.camera, ctx, self.name), np.float32(self.settings.background_depth)]
        return [Step("normals_from_depth", ctx.grid(), args, kernel_file="normals.cl",
                     options=out.build_defines("OUT"))]
