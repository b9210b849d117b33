"""BloomPass: HDR bloom through a mip chain (Jimenez, Call of Duty: Advanced Warfare, 2014)."""
from __future__ import annotations

from clfx.graph import F32, I32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


def bloom_levels(width: int, height: int, mip_count: int) -> list[tuple[int, int]]:
    """Sizes of the bloom mips: level 0 at half resolution, each next level half of the one before
    (``ceil``), at most ``mip_count`` levels and no level smaller than 2 px on a side (level 0 always
    exists, even for a 1-2 px frame)."""
    w, h = max(1, -(-width // 2)), max(1, -(-height // 2))
    levels = [(w, h)]
    while len(levels) < mip_count:
        w, h = -(-w // 2), -(-h // 2)
        if min(w, h) < 2:
            break
        levels.append((w, h))
    return levels


class BloomPass(Pass):
    """scene_color -> ``bloom`` (half resolution, RGBA; PostProcess adds bloom * ``bloom_intensity``).

    1. ``bloom_mip0`` (half res): 13-tap downsample of scene_color with the soft-threshold prefilter
       (``bloom_threshold``, ``bloom_knee``) on every tap and the Karis average (1 / (1 + luma / 4) per box).
    2. ``bloom_mip1`` ... ``bloom_mip{N-1}``: 13-tap downsamples, N = ``bloom_mip_count`` clamped by
       :func:`bloom_levels`.
    3. Up the chain: ``bloom_up{k}`` = mip_k + tent(up_{k+1}) (3x3 tent of radius ``bloom_filter_radius``
       destination texels; up_{N-1} = mip_{N-1}), and ``bloom`` = (mip_0 + tent(up_1)) / N, so the levels add
       up to an average: a constant (above-threshold) frame blooms to its prefiltered value.

    Mips are the pass's internal transients (the graph plans and aliases them; ``capture=("bloom_mip3",)``
    exports one). ``dtype`` is the storage of mips and output (float16 halves the bandwidth; values above
    65504 saturate).
    """

    reads = (Read("scene_color", channels=(4,)),)

    def __init__(self, settings: GraphicsSettings, dtype: str = "float32", name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.dtype = dtype
        self.writes = (Resource("bloom", 4, dtype, 0.5),)

    @property
    def enabled(self) -> bool:
        return bool(self.settings.bloom_enabled)

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        levels = bloom_levels(width, height, self.settings.bloom_mip_count)
        mips = tuple(Resource(f"bloom_mip{k}", 4, self.dtype, size=s) for k, s in enumerate(levels))
        ups = tuple(Resource(f"bloom_up{k}", 4, self.dtype, size=levels[k]) for k in range(1, len(levels) - 1))
        return mips + ups

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        levels = bloom_levels(ctx.width, ctx.height, s.bloom_mip_count)
        n = len(levels)
        half = f"-DDST_HALF={int(self.dtype == 'float16')}"
        scene = ctx.desc("scene_color")
        mip_half = (f"-DSRC_HALF={int(self.dtype == 'float16')}",)

        def down(src, sw: int, sh: int, k: int, opts: tuple[str, ...]) -> Step:
            w, h = levels[k]
            args = {"src": src, "sw": I32(sw), "sh": I32(sh), "dst": Out(f"bloom_mip{k}"), "dw": I32(w),
                    "dh": I32(h), "threshold": F32(s.bloom_threshold), "knee": F32(s.bloom_knee),
                    "first": I32(int(k == 0))}
            return Step("bloom_downsample", (w, h), args, kernel_file="bloom.cl", options=opts + (half,))

        def up(low_name: str | None, k: int, dst: Out, scale: float) -> Step:
            w, h = levels[k]
            if low_name is None:
                low, (lw, lh) = Out(f"bloom_mip{k}"), (1, 1)
            else:
                low, (lw, lh) = Out(low_name), levels[k + 1]
            args = {"low": low, "lw": I32(lw), "lh": I32(lh), "high": Out(f"bloom_mip{k}"), "dst": dst, "dw": I32(w),
                    "dh": I32(h), "radius": F32(s.bloom_filter_radius), "scale": F32(scale),
                    "has_low": I32(int(low_name is not None))}
            return Step("bloom_upsample", (w, h), args, kernel_file="bloom.cl", options=mip_half + (half,))

        steps = [down(Buf("scene_color"), scene.width, scene.height, 0, (f"-DSRC_HALF={int(scene.dtype == 'float16')}",))]
        for k in range(1, n):
            steps.append(down(Out(f"bloom_mip{k - 1}"), *levels[k - 1], k, mip_half))
        for k in range(n - 2, 0, -1):
            low = f"bloom_mip{k + 1}" if k + 1 == n - 1 else f"bloom_up{k + 1}"
            steps.append(up(low, k, Out(f"bloom_up{k}"), 1.0))
        low0 = None if n == 1 else ("bloom_mip1" if n == 2 else "bloom_up1")
        steps.append(up(low0, 0, Out("bloom"), 1.0 / n))
        return steps
