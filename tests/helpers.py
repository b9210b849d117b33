"""Small helpers shared by the tests: run a few passes on arrays and get the outputs back."""
from __future__ import annotations

import numpy as np

from clfx.graph import I32, Buf, Out, Pass, Read, RenderGraph, Resource, Step
from clfx.buffers import ImageDesc


def run_passes(runtime, passes, inputs: dict[str, np.ndarray], outputs=("output",), dtypes=None, frame=0,
               capture=()):
    """Build a graph with ``inputs`` as graph inputs, add ``passes``, compile at the first input's size, run."""
    dtypes = dtypes or {}
    g = RenderGraph()
    descs = {}
    first = next(iter(inputs.values()))
    h, w = first.shape[:2]
    for name, arr in inputs.items():
        a = np.asarray(arr)
        ch = 1 if a.ndim == 2 else (4 if a.shape[2] == 3 else a.shape[2])
        g.add_input(name, channels=ch, dtype=dtypes.get(name, "float32"))
        descs[name] = ImageDesc(a.shape[1], a.shape[0], ch, dtypes.get(name, "float32"))
    for p in passes:
        g.add_pass(p)
    for o in outputs:
        g.add_output(o)
    plan = g.compile(runtime, w, h, inputs=descs)
    return plan.execute(inputs, frame=frame, capture=capture), plan


def ramp_image(w: int, h: int, lo=0.0, hi=16.0, seed=0) -> np.ndarray:
    """An HDR test image: grey ramp rows (log-spaced up to ``hi``), then saturated and random colours."""
    rng = np.random.default_rng(seed)
    img = np.empty((h, w, 4), dtype=np.float32)
    ramp = np.concatenate([[0.0], np.geomspace(1e-4, hi, w - 1)]).astype(np.float32)
    img[0, :, :3] = ramp[:, None]
    sat = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]], dtype=np.float32)
    for y in range(1, h):
        if y < 7:
            img[y, :, :3] = ramp[:, None] * sat[y - 1]
        else:
            img[y, :, :3] = rng.uniform(lo, hi, size=(w, 3)) * rng.uniform(0, 1, size=(w, 1)) ** 2
    img[..., 3] = rng.uniform(0.2, 1.0, size=(h, w))
    return img


def plane_gbuffer(w: int, h: int, cam, planes, combine: str = "min", sky_depth=np.inf):
    """Depth and view-space normals of planes ``(n, c)`` (n . p + c = 0, view space) for a pinhole ``cam``.

    ``combine="min"`` shows the nearest plane along each pixel ray (a concave arrangement looks like a
    corner), ``"max"`` the farthest (a convex ridge). Rays that hit no plane in front are sky.
    """
    fx, fy, cx, cy = cam
    y, x = np.mgrid[0:h, 0:w]
    dirs = np.stack([(x + 0.5 - cx) / fx, -(y + 0.5 - cy) / fy, -np.ones((h, w))], axis=-1)
    best = np.full((h, w), np.inf if combine == "min" else -np.inf)
    normals = np.zeros((h, w, 4))
    for n, c in planes:
        n = np.asarray(n, np.float64) / np.linalg.norm(n)
        den = dirs @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -c / den  # the ray parameter is the linear view depth (dirs have z = -1)
        ok = np.isfinite(t) & (t > 0)
        better = ok & ((t < best) if combine == "min" else (t > best))
        best = np.where(better, t, best)
        facing = np.where((den < 0)[..., None], n, -n)  # towards the camera
        normals[..., :3] = np.where(better[..., None], facing, normals[..., :3])
    depth = np.where(np.isfinite(best), best, sky_depth)
    normals[~np.isfinite(best)] = 0.0
    return depth.astype(np.float32), normals.astype(np.float32)


# A user-defined pass with its kernel as source text: out = a + b (the README's custom-pass example).
ADD_SOURCE = """
#include "clfx_image.h"
__kernel void add_images(__global const uchar* a, __global const uchar* b, __global uchar* out, int w, int h)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    clfx_store(out, i, clfx_load(a, i, 4, 0) + clfx_load(b, i, 4, 0), 4, 0);
}
"""


class AddPass(Pass):
    def __init__(self, a: str, b: str, out: str, name: str | None = None, enabled: bool = True) -> None:
        super().__init__(name or f"Add:{out}")
        self.a, self.b, self.out = a, b, out
        self.reads = (Read(a), Read(b))
        self.writes = (Resource(out, 4, "float32"),)
        self._enabled = enabled

    @property
    def enabled(self) -> bool:
        return self._enabled

    def steps(self, ctx):
        args = {"a": Buf(self.a), "b": Buf(self.b), "out": Out(self.out), "w": I32(ctx.width), "h": I32(ctx.height)}
        return [Step("add_images", ctx.grid(), args, source=ADD_SOURCE, source_name="add_images.cl")]


def random_dag(seed: int) -> tuple[RenderGraph, set[str]]:
    """A random DAG of AddPasses over one input, with one or two outputs (and some read-modify-writes)."""
    rng = np.random.default_rng(seed)
    g = RenderGraph()
    g.add_input("in0")
    names = ["in0"]
    for k in range(int(rng.integers(3, 14))):
        a, b = rng.choice(names, 2)
        out = f"r{k}" if rng.random() < 0.8 or k == 0 else str(rng.choice(names[1:] or ["r0"]))
        g.add_pass(AddPass(str(a), str(b), out, name=f"P{k}"))
        if out not in names:
            names.append(out)
    outs = set(rng.choice(names[1:], size=min(2, len(names) - 1), replace=False))
    for o in outs:
        g.add_output(str(o))
    return g, {str(o) for o in outs}


def chain_graph(n: int) -> RenderGraph:
    """x -> t0 -> t1 ... -> t{n-1} (the output), each t_k = t_{k-1} + x: every transient dies after the next pass."""
    g = RenderGraph()
    g.add_input("x")
    prev = "x"
    for k in range(n):
        g.add_pass(AddPass(prev, "x", f"t{k}"))
        prev = f"t{k}"
    g.add_output(prev)
    return g


def pythonpath(root) -> str:
    """``PYTHONPATH`` for a subprocess that must import this checkout: ``root`` first, then whatever the test run
    itself was given (packages installed with ``--target``, as on a machine without an index)."""
    import os

    rest = os.environ.get("PYTHONPATH", "")
    return str(root) + (os.pathsep + rest if rest else "")
