"""Shot analysis on the device: the luminance histogram of each frame (LuminanceHistogramPass) and
:func:`analyze`, which meters a whole shot into a :class:`clfx.shot.ShotAnalysis` (the formulas are in
clfx/shot.py)."""
from __future__ import annotations

import numpy as np

from clfx.errors import InputError
from clfx.graph import RenderGraph
from clfx.passes.histogram import LuminanceHistogramPass
from clfx.shot import HIST_BINS, HIST_HI, HIST_LO, AutoExposure, ShotAnalysis, detect_cuts, exposure_curve, metered_ev


class HistogramCounter:
    """Counts luminance histograms on ``runtime``'s device with
    :class:`~clfx.passes.histogram.LuminanceHistogramPass`, one plan per frame size, kept for the next frame
    of that size (a shot's frames share one)."""

    def __init__(self, runtime, bins: int = HIST_BINS, lo: float = HIST_LO, hi: float = HIST_HI) -> None:
        self.runtime, self.bins, self.lo, self.hi = runtime, bins, lo, hi
        self._plans: dict[tuple[int, int], object] = {}

    def __call__(self, colour: np.ndarray) -> np.ndarray:
        """The histogram (``bins`` int64 counts) of the log2 Rec.709 luminance of an (H, W, C>=3) float image."""
        img = np.asarray(colour, np.float32)
        if img.ndim != 3 or img.shape[2] < 3:
            raise ValueError(f"a colour image (H, W, 3 or 4) is needed; got shape {img.shape}")
        h, w = img.shape[:2]
        rgba = img[..., :4] if img.shape[2] >= 4 else np.concatenate([img, np.ones((h, w, 1), np.float32)], -1)
        plan = self._plans.get((w, h))
        if plan is None:
            g = RenderGraph()
            g.add_input("scene_color", channels=4)
            g.add_pass(LuminanceHistogramPass(self.bins, self.lo, self.hi))
            g.add_output("luma_histogram")
            plan = self._plans[(w, h)] = g.compile(self.runtime, w, h)
        out = plan.execute({"scene_color": np.ascontiguousarray(rgba)})["luma_histogram"]
        return np.ascontiguousarray(out, np.float32).reshape(-1)[:self.bins].view(np.uint32).astype(np.int64)


def luminance_histogram(runtime, colour: np.ndarray, bins: int = HIST_BINS, lo: float = HIST_LO,
                        hi: float = HIST_HI) -> np.ndarray:
    """One image's histogram (see :class:`HistogramCounter`, which a shot's frames share)."""
    return HistogramCounter(runtime, bins, lo, hi)(colour)


def analyze(runtime, frames: list[int], read, m: AutoExposure | None = None, progress=None,
            skip_missing: bool = False) -> ShotAnalysis:
    """Meter a shot: ``read(frame)`` gives (colour (H, W, C), depth (H, W) or None, camera-to-world 4x4 or None)
    for each frame number; ``progress(i, n)`` is told after each frame. A frame whose file is missing
    (``read`` raises FileNotFoundError) is an InputError, or with ``skip_missing`` listed as missing."""
    m = (m or AutoExposure()).check()
    if not frames:
        raise InputError("a shot analysis needs at least one frame")
    count = HistogramCounter(runtime)
    hists, depths, cams, present, missing = [], [], [], [], []
    size = None
    for i, f in enumerate(frames):
        try:
            colour, depth, cam = read(f)
        except FileNotFoundError as exc:
            if not skip_missing:
                raise InputError(f"frame {f}: {exc.args[0] if exc.args else exc}: no such file (missing input; "
                                 "--skip-missing skips it)") from None
            missing.append(f)
            continue
        present.append(f)
        if size is None:
            size = colour.shape[:2]
        elif colour.shape[:2] != size:
            raise InputError(f"frame {f} is {colour.shape[1]}x{colour.shape[0]}; the shot's first frame is "
                             f"{size[1]}x{size[0]}")
        hists.append(count(colour))
        if depth is not None:
            d = np.asarray(depth, np.float64)
            d = d[np.isfinite(d) & (d > 0) & (d < 1e9)]
            depths.append(float(np.median(d)) if d.size else None)
        else:
            depths.append(None)
        cams.append(None if cam is None else np.asarray(cam, np.float64))
        if progress is not None:
            progress(i + 1, len(frames))
    if not present:
        raise InputError(f"no frame of the shot could be read ({len(missing)} missing)")
    hist = np.stack(hists)
    metered = [metered_ev(h, m.low_percentile, m.high_percentile) for h in hist]
    cut_idx = detect_cuts(hist, depths, cams, m)
    return ShotAnalysis(present, hist, metered, [present[t] for t in cut_idx],
                        exposure_curve(metered, cut_idx, m), depths, m, missing)
