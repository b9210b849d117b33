"""Small helpers shared by the tests: run a few passes on arrays and get the outputs back."""
from __future__ import annotations

import numpy as np

from clfx.graph import RenderGraph
from clfx.images import ImageDesc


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
