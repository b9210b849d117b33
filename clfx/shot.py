"""Shot analysis: per-frame luminance histograms, scene cuts and the exposure curve of a shot.

A shot is known whole before it is processed, so exposure can adapt looking ahead and behind, and a cut can
reset it instead of pumping across it. :func:`analyze` reads what it needs of each frame - the histogram of
its luminance (an OpenCL kernel, ``histogram.cl``; a small readback), the median depth and the camera where
they exist - and :class:`ShotAnalysis` holds the result; its JSON (``clfx analyze SHOT -o shot.json``) is
the source of truth for a run, so every chunking of the shot meters it alike.

* **Histogram**: ``HIST_BINS`` bins of log2 Rec.709 luminance over [``HIST_LO``, ``HIST_HI``) (bin 0 also
  holds black, negative and non-finite pixels).
* **Metering**: the mean log2 luminance of the pixels between the ``low_percentile`` and ``high_percentile``
  of the histogram (bin centres; a straddled bin counts with the share inside), as the metered EV.
* **Cuts**: frame t starts a new shot when the histograms of t - 1 and t differ by more than ``cut_histogram``
  (total variation of the normalised histograms, 0 .. 1), or the median depth changes by more than
  ``cut_depth`` stops (|log2 ratio|), or the camera moves more than ``cut_camera`` scene units.
* **Exposure**: per frame the target ``compensation + log2(0.18) - metered``, clamped to [min_ev, max_ev];
  the goal is the mean target over the frame and the next ``look_ahead`` frames of its shot; the exposure
  starts each shot at its first goal and then moves towards the goal by at most ``speed_up`` (brighter) or
  ``speed_down`` (darker) EV per second at ``fps``: it reaches a step's new level in |step| / speed seconds and
  never overshoots it. A shot of constant brightness keeps one exposure.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from clfx.errors import InputError

HIST_BINS = 128
HIST_LO, HIST_HI = -16.0, 16.0
SCHEMA = "clfx-shot-analysis/1"
_MIDDLE_GREY_EV = math.log2(0.18)


@dataclass
class MeteringSettings:
    """How a shot is metered, cut and exposed (the auto-exposure settings it was analysed with)."""

    low_percentile: float = 0.1
    high_percentile: float = 0.9
    compensation: float = 0.0
    min_ev: float = -10.0
    max_ev: float = 10.0
    speed_up: float = 3.0
    speed_down: float = 1.0
    look_ahead: int = 0
    fps: float = 24.0
    cut_histogram: float = 0.5
    cut_depth: float = 1.0
    cut_camera: float = 1.0

    def check(self) -> "MeteringSettings":
        if not 0.0 <= self.low_percentile < self.high_percentile <= 1.0:
            raise InputError(f"metering percentiles must satisfy 0 <= low < high <= 1; got {self.low_percentile}, "
                             f"{self.high_percentile}")
        if self.min_ev > self.max_ev:
            raise InputError(f"min_ev ({self.min_ev}) must not exceed max_ev ({self.max_ev})")
        if self.speed_up <= 0 or self.speed_down <= 0 or self.fps <= 0 or self.look_ahead < 0:
            raise InputError("speed_up, speed_down and fps must be positive and look_ahead not negative")
        return self


_PLANS: dict = {}


def luminance_histogram(runtime, colour: np.ndarray, bins: int = HIST_BINS, lo: float = HIST_LO,
                        hi: float = HIST_HI) -> np.ndarray:
    """The histogram (``bins`` int64 counts) of the log2 Rec.709 luminance of an (H, W, C>=3) float image,
    counted on ``runtime``'s device by :class:`~clfx.passes.histogram.LuminanceHistogramPass` (one plan per
    runtime and size, kept for the next frame)."""
    from clfx.graph import RenderGraph
    from clfx.passes.histogram import LuminanceHistogramPass

    img = np.asarray(colour, np.float32)
    if img.ndim != 3 or img.shape[2] < 3:
        raise ValueError(f"a colour image (H, W, 3 or 4) is needed; got shape {img.shape}")
    h, w = img.shape[:2]
    rgba = img[..., :4] if img.shape[2] >= 4 else np.concatenate([img, np.ones((h, w, 1), np.float32)], -1)
    key = (id(runtime), w, h, bins, lo, hi)
    plan = _PLANS.get(key)
    if plan is None:
        g = RenderGraph()
        g.add_input("scene_color", channels=4)
        g.add_pass(LuminanceHistogramPass(bins, lo, hi))
        g.add_output("luma_histogram")
        plan = _PLANS[key] = g.compile(runtime, w, h)
    out = plan.execute({"scene_color": np.ascontiguousarray(rgba)})["luma_histogram"]
    return np.ascontiguousarray(out, np.float32).reshape(-1)[:bins].view(np.uint32).astype(np.int64)


def metered_ev(hist: np.ndarray, low: float, high: float, lo: float = HIST_LO, hi: float = HIST_HI) -> float:
    """Mean log2 luminance of the pixels between the ``low`` and ``high`` quantiles of ``hist``."""
    h = np.asarray(hist, np.float64)
    total = h.sum()
    if total <= 0:
        return _MIDDLE_GREY_EV
    edges = np.concatenate([[0.0], np.cumsum(h)]) / total  # share of pixels below each bin's lower edge
    inside = np.clip(np.minimum(edges[1:], high) - np.maximum(edges[:-1], low), 0.0, None)
    centres = lo + (np.arange(len(h)) + 0.5) * (hi - lo) / len(h)
    return float((inside * centres).sum() / inside.sum()) if inside.sum() > 0 else _MIDDLE_GREY_EV


def histogram_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Total variation between two histograms normalised to 1: 0 the same, 1 nothing in common."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.sum() <= 0 or b.sum() <= 0:
        return 0.0 if a.sum() == b.sum() else 1.0
    return float(0.5 * np.abs(a / a.sum() - b / b.sum()).sum())


def detect_cuts(histograms: np.ndarray, depths: list[float | None], cameras: list[np.ndarray | None],
                m: MeteringSettings) -> list[int]:
    """Indices (into the frame list) of the frames that start a new shot, after the first: see the module text."""
    cuts = []
    for t in range(1, len(histograms)):
        cut = histogram_distance(histograms[t - 1], histograms[t]) > m.cut_histogram
        d0, d1 = depths[t - 1], depths[t]
        if d0 and d1 and d0 > 0 and d1 > 0:
            cut |= abs(math.log2(d1 / d0)) > m.cut_depth
        c0, c1 = cameras[t - 1], cameras[t]
        if c0 is not None and c1 is not None:
            cut |= float(np.linalg.norm(np.asarray(c1)[:3, 3] - np.asarray(c0)[:3, 3])) > m.cut_camera
        if cut:
            cuts.append(t)
    return cuts


def exposure_curve(metered: list[float], cuts: list[int], m: MeteringSettings) -> list[float]:
    """The exposure (EV added before the tonemap) of every frame: see the module text."""
    n = len(metered)
    target = np.clip(m.compensation + _MIDDLE_GREY_EV - np.asarray(metered, np.float64), m.min_ev, m.max_ev)
    starts = [0] + list(cuts)
    ends = list(cuts) + [n]
    out = np.zeros(n)
    up, down = m.speed_up / m.fps, m.speed_down / m.fps
    for s, e in zip(starts, ends):
        goal = np.array([target[t:min(t + m.look_ahead + 1, e)].mean() for t in range(s, e)])
        out[s] = goal[0]
        for k in range(1, e - s):
            step = goal[k] - out[s + k - 1]
            out[s + k] = out[s + k - 1] + min(max(step, -down), up)
    return [float(v) for v in out]


@dataclass
class ShotAnalysis:
    """What :func:`analyze` found; ``save``/``load`` write and read it as JSON (``SCHEMA``)."""

    frames: list[int]
    histograms: np.ndarray
    metered: list[float]
    cuts: list[int]  # frame numbers that start a new shot (the first frame does implicitly)
    exposure: list[float]
    median_depth: list[float | None] = field(default_factory=list)
    metering: MeteringSettings = field(default_factory=MeteringSettings)

    def exposure_of(self, frame: int) -> float:
        try:
            return self.exposure[self.frames.index(frame)]
        except ValueError:
            raise InputError(f"frame {frame} is not in the shot analysis (frames {self.frames[0]}-{self.frames[-1]})") from None

    def to_dict(self) -> dict:
        return {"schema": SCHEMA, "frames": self.frames, "cuts": self.cuts, "exposure_ev": self.exposure,
                "metered_ev": self.metered, "median_depth": self.median_depth,
                "metering": dataclasses.asdict(self.metering),
                "histogram": {"bins": int(self.histograms.shape[1]), "lo": HIST_LO, "hi": HIST_HI,
                              "counts": self.histograms.astype(int).tolist()}}

    def save(self, path: str | Path) -> None:
        from clfx.files import write_file_atomically

        write_file_atomically(Path(path), (json.dumps(self.to_dict(), indent=1) + "\n").encode())

    @classmethod
    def load(cls, path: str | Path) -> "ShotAnalysis":
        try:
            doc = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"shot analysis {path}: cannot be read ({exc})") from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
            raise InputError(f"shot analysis {path}: not a {SCHEMA} file")
        try:
            frames = [int(f) for f in doc["frames"]]
            hist = np.asarray(doc["histogram"]["counts"], np.int64)
            out = cls(frames, hist, [float(v) for v in doc["metered_ev"]], [int(c) for c in doc["cuts"]],
                      [float(v) for v in doc["exposure_ev"]], list(doc.get("median_depth", [])),
                      MeteringSettings(**doc.get("metering", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"shot analysis {path}: malformed ({exc})") from None
        if not (len(out.frames) == len(out.exposure) == len(out.metered) == len(hist)):
            raise InputError(f"shot analysis {path}: its per-frame lists differ in length")
        return out


def analyze(runtime, frames: list[int], read, m: MeteringSettings | None = None, progress=None) -> ShotAnalysis:
    """Meter a shot: ``read(frame)`` gives (colour (H, W, C), depth (H, W) or None, camera-to-world 4x4 or None)
    for each frame number; ``progress(i, n)`` is told after each frame."""
    m = (m or MeteringSettings()).check()
    if not frames:
        raise InputError("a shot analysis needs at least one frame")
    hists, depths, cams = [], [], []
    size = None
    for i, f in enumerate(frames):
        colour, depth, cam = read(f)
        if size is None:
            size = colour.shape[:2]
        elif colour.shape[:2] != size:
            raise InputError(f"frame {f} is {colour.shape[1]}x{colour.shape[0]}; the shot's first frame is "
                             f"{size[1]}x{size[0]}")
        hists.append(luminance_histogram(runtime, colour))
        if depth is not None:
            d = np.asarray(depth, np.float64)
            d = d[np.isfinite(d) & (d > 0) & (d < 1e9)]
            depths.append(float(np.median(d)) if d.size else None)
        else:
            depths.append(None)
        cams.append(None if cam is None else np.asarray(cam, np.float64))
        if progress is not None:
            progress(i + 1, len(frames))
    hist = np.stack(hists)
    metered = [metered_ev(h, m.low_percentile, m.high_percentile) for h in hist]
    cut_idx = detect_cuts(hist, depths, cams, m)
    return ShotAnalysis(list(frames), hist, metered, [frames[t] for t in cut_idx],
                        exposure_curve(metered, cut_idx, m), depths, m)
