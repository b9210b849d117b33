"""GlarePass: glare from the frame's highlights - streaks, a simple star, lens ghosts, fog glow (glare.cl)."""
from __future__ import annotations

import math

from clfx.graph import F2, F32, I32, Buf, Out, Resource, Step
from clfx.passes.inplace import SceneColorPass
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings

#: fog glow's pyramid: at most this many levels (each half the one before), none under 2 px
FOG_LEVELS = 8


def fog_levels(width: int, height: int) -> list[tuple[int, int]]:
    """Sizes of fog glow's pyramid: the glare's size, then halves (``ceil``) while both sides stay 2 px or more."""
    levels = [(width, height)]
    while len(levels) < FOG_LEVELS:
        w, h = levels[-1]
        nxt = (-(-w // 2), -(-h // 2))
        if min(nxt) < 2:
            break
        levels.append(nxt)
    return levels


def fog_weights(size: float, n: int) -> list[float]:
    """Each level's share of fog glow: a^i normalised over the n levels, a = 0.35 + 0.6 size (the wider the glow,
    the more the coarse levels weigh); the shares sum to 1, so the glow keeps the highlights' energy."""
    a = 0.35 + 0.6 * size
    raw = [a ** i for i in range(n)]
    return [r / sum(raw) for r in raw]


def streak_angles(settings: GraphicsSettings) -> list[float]:
    """The streaks' directions in radians (image axes: x right, y down; angles counter-clockwise on screen)."""
    g = settings.glare
    if g.mode == "simple_star":
        first = math.pi / 4 if g.diagonal else 0.0
        return [first + k * math.pi / 2 for k in range(4)]
    return [math.radians(g.angle) + k * 2 * math.pi / g.streaks for k in range(g.streaks)]


class GlarePass(SceneColorPass):
    """``scene_color`` -> ``scene_color`` + ``glare.strength`` x glare of its highlights (``glare_hl``), in
    ``glare.mode``, at 1/``glare.factor()`` of the frame's size (``glare.quality``):

    * ``streaks``/``simple_star``: per streak, ``glare.iterations`` directional blurs of the highlights, each
      4x as long (``glare_a``/``glare_b``), averaged over the streaks (``glare_acc``);
    * ``ghosts``: the highlights at quarter size (``glare_q``), mirrored and scaled through the frame's centre;
    * ``fog_glow``: a pyramid of the highlights (``glare_fog{k}``) summed back with shares that add up to 1
      (``glare_up{k}``).

    Runs after lens distortion and before bloom (the lens's glare forms on what the lens shows)."""

    @property
    def enabled(self) -> bool:
        return self.settings.glare.mode != "none"

    def glare_size(self, width: int, height: int) -> tuple[int, int]:
        """The glare's buffers' size: the frame's over ``glare.factor()`` (rounded up)."""
        f = self.settings.glare.factor()
        return -(-width // f), -(-height // f)

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        mode = self.settings.glare.mode
        gw, gh = self.glare_size(width, height)
        res = [Resource("glare_hl", 4, "float32", size=(gw, gh))]
        if mode in ("streaks", "simple_star"):
            res += [Resource(n, 4, "float32", size=(gw, gh)) for n in ("glare_a", "glare_b", "glare_acc")]
        elif mode == "ghosts":
            res += [Resource("glare_q", 4, "float32", size=(-(-gw // 4), -(-gh // 4))),
                    Resource("glare_acc", 4, "float32", size=(gw, gh))]
        elif mode == "fog_glow":
            levels = fog_levels(gw, gh)
            res += [Resource(f"glare_fog{k}", 4, "float32", size=s) for k, s in enumerate(levels) if k]
            res += [Resource(f"glare_up{k}", 4, "float32", size=s) for k, s in enumerate(levels)]
        return tuple(res)

    def steps(self, ctx: PassContext) -> list[Step]:
        g = self.settings.glare
        fw, fh = ctx.width, ctx.height
        f = g.factor()
        w, h = self.glare_size(fw, fh)  # the glare's size, where everything but the composite runs
        src = ctx.desc("scene_color").build_defines("SRC")
        opts = src + ctx.output_desc("scene_color").build_defines("DST")
        size = {"w": I32(w), "h": I32(h)}

        def step(kernel: str, grid: tuple[int, int], args: dict) -> Step:
            return Step(kernel, grid, args, kernel_file="glare.cl", options=opts)

        steps = [step("glare_highlights", (w, h), {"src": Buf("scene_color"), "sw": I32(fw), "sh": I32(fh),
                                                   "dst": Out("glare_hl"), **size, "f": I32(f),
                                                   "threshold": F32(g.threshold), "smoothness": F32(g.smoothness),
                                                   "maximum": F32(g.maximum)})]
        glare, gw, gh = "glare_acc", w, h
        if g.mode in ("streaks", "simple_star"):
            angles = streak_angles(self.settings)
            for k, theta in enumerate(angles):
                cur = "glare_hl"
                for n in range(g.iterations):
                    nxt = "glare_a" if cur != "glare_a" else "glare_b"
                    reach = 4.0 ** n  # in frame pixels; the stride is in the glare's
                    # a pixel gathers from behind the streak's direction, so the light runs along it (y down:
                    # counter-clockwise on screen)
                    stp = (-math.cos(theta) * reach / f, math.sin(theta) * reach / f)
                    steps.append(step("glare_streak", (w, h), {"src": Out(cur), "dst": Out(nxt), **size,
                                                               "stride": F2(*stp), "wgt": F32(g.fade ** reach)}))
                    cur = nxt
                steps.append(step("glare_accumulate", (w, h), {"acc": Out("glare_acc"), "src": Out(cur), **size,
                                                               "weight": F32(1.0 / len(angles)),
                                                               "first": I32(int(k == 0))}))
        elif g.mode == "ghosts":
            qw, qh = -(-w // 4), -(-h // 4)
            steps.append(step("glare_downsample", (qw, qh), {"src": Out("glare_hl"), "sw": I32(w), "sh": I32(h),
                                                             "dst": Out("glare_q"), "dw": I32(qw), "dh": I32(qh),
                                                             "f": I32(4)}))
            steps.append(step("glare_ghosts", (w, h), {"hq": Out("glare_q"), "qw": I32(qw), "qh": I32(qh),
                                                       "dst": Out("glare_acc"), **size}))
        else:  # fog_glow
            levels = fog_levels(w, h)
            shares = fog_weights(g.size, len(levels))
            names = ["glare_hl"] + [f"glare_fog{k}" for k in range(1, len(levels))]
            for k in range(1, len(levels)):
                (sw, sh), (dw, dh) = levels[k - 1], levels[k]
                steps.append(step("glare_downsample", (dw, dh), {"src": Out(names[k - 1]), "sw": I32(sw),
                                                                 "sh": I32(sh), "dst": Out(names[k]), "dw": I32(dw),
                                                                 "dh": I32(dh), "f": I32(2)}))
            top = len(levels) - 1
            tw, th = levels[top]
            steps.append(step("glare_accumulate", (tw, th), {"acc": Out(f"glare_up{top}"), "src": Out(names[top]),
                                                             "w": I32(tw), "h": I32(th),
                                                             "weight": F32(shares[top]), "first": I32(1)}))
            for k in range(top - 1, -1, -1):
                (lw, lh), (dw, dh) = levels[k + 1], levels[k]
                steps.append(step("glare_upsample_add", (dw, dh), {"low": Out(f"glare_up{k + 1}"), "lw": I32(lw),
                                                                   "lh": I32(lh), "high": Out(names[k]),
                                                                   "dst": Out(f"glare_up{k}"), "w": I32(dw),
                                                                   "h": I32(dh), "weight": F32(shares[k])}))
            glare = "glare_up0"
        steps.append(step("glare_composite", (fw, fh), {"scene": Buf("scene_color"), "glare": Out(glare),
                                                        "gw": I32(gw), "gh": I32(gh), "dst": Out("scene_color"),
                                                        "w": I32(fw), "h": I32(fh), "strength": F32(g.strength)}))
        return steps
